"""The force-field actuator (actuator="FIELDS"): the asked push, to its fragment, removable."""

import numpy as np
from helpers_scene import build_paper_shot, floating_fragments
from test_round_trips import BakeWatch, true_resimulation

FRAMES = 48
PAPER_DODGE = {"mode": "CONE", "k": 3.0, "camera_speed": 1.0, "safety_radius": 0.35}


class _Stepper:
    """Keys the bank from frame_change_pre as the controller does (the field follows)."""

    def __init__(self, bank, schedule):
        self.bank, self.schedule = bank, schedule

    def __call__(self, scene, *_args):
        frame = scene.frame_current
        if frame in self.schedule:
            self.bank.write(frame, self.schedule[frame])


def test_keyed_fields_push_with_the_asked_force_within_5_percent(scene):
    import bpy

    from camdodge_addon.blender import fields, world

    fragments = floating_fragments(scene)
    masses = np.array([f.rigid_body.mass for f in fragments])
    fragments[1].rigid_body.mass = 3.0
    masses[1] = 3.0
    bank = fields.FieldBank.create(scene, fragments[:2])
    forces = np.array([[2.0, -1.0, 0.5], [0.0, 0.0, -6.0]])
    # Written every frame, as the controller does: the bank follows its fragments from the
    # positions it sees (the first write after the launch reads the hand-off keys).
    schedule = {f: np.zeros((2, 3)) for f in range(4, 8)}
    schedule.update({f: forces for f in range(8, 16)})
    schedule[16] = np.zeros((2, 3))
    stepper = _Stepper(bank, schedule)
    bpy.app.handlers.frame_change_pre.append(stepper)
    try:
        world.bake(scene, progress=False)  # raises if it played a cache back
    finally:
        bpy.app.handlers.frame_change_pre.remove(stepper)
    pushed_positions = world.read_transforms(fragments, np.arange(4, 22), scene=scene)[0]
    # The keys stay: a true re-simulation from them alone gives the same shot.
    again = true_resimulation(scene, fragments)[3:21]
    np.testing.assert_allclose(again, pushed_positions, atol=1e-4)
    fps = scene.render.fps
    accel = (pushed_positions[2:] - 2 * pushed_positions[1:-1] + pushed_positions[:-2]) * fps**2
    gravity = np.array([0.0, 0.0, -9.81])
    mid = np.arange(4, 22)[1:-1]
    during = (mid >= 8) & (mid <= 14)
    expected = forces / masses[:2, None]
    got = accel[during][:, :2] - gravity
    error = np.linalg.norm(got - expected, axis=2) / np.linalg.norm(expected, axis=1)
    assert error.max() < 0.05, error
    np.testing.assert_allclose(accel[mid >= 17] - gravity, 0.0, atol=2e-3)
    np.testing.assert_allclose(accel[mid <= 5] - gravity, 0.0, atol=2e-3)
    # Fragments without fields (1 m away) only feel gravity.
    np.testing.assert_allclose(accel[:, 2:] - gravity, 0.0, atol=2e-3)
    np.testing.assert_allclose(bank.keyed_forces(10.0), forces, atol=1e-5)
    np.testing.assert_allclose(bank.keyed_forces(16.0), 0.0)


def _positions(scene, fragments):
    from camdodge_addon.blender import world

    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    return world.read_transforms(fragments, frames, scene=scene)[0]


def _user_field(scene):
    """An artist's own wind field, far from the shot, keyed: CamDodge must leave it alone."""
    import bpy

    bpy.ops.object.effector_add(type="WIND", location=(50.0, 50.0, 50.0))
    field = bpy.context.active_object
    field.name = "My Wind"
    field.field.strength = 0.0
    field.keyframe_insert("location", frame=1)
    return field


def test_fields_dodge_the_paper_shot_and_clear_dodge_gives_the_plain_shot_back(scene):
    import bpy

    from camdodge_addon import api
    from camdodge_addon.blender import fields, motors

    scene, fragments = build_paper_shot(count=125, frame_end=FRAMES)
    mine = _user_field(scene)
    plain = true_resimulation(scene, fragments)
    objects_before = sorted(o.name for o in bpy.data.objects)
    collections_before = sorted(c.name for c in bpy.data.collections)
    with BakeWatch(scene).watching() as watch:
        result = api.dodge(scene, progress=False, actuator="FIELDS", **PAPER_DODGE)
    watch.assert_resimulated(2)
    assert result.hits_before > 0 and result.hits_after == 0 and result.clip_after == 0
    # The pass itself may differ from its re-simulation (docs/METHOD.md): the dodge keeps the
    # re-simulation, so the cache is what the keys give.
    assert np.isfinite(result.rebake_max_deviation_m) and result.verify_seconds > 0
    cached = _positions(scene, fragments)
    made = fields.field_objects(scene)
    assert len(made) == result.actuated > 0
    assert motors.actuator_objects(scene) == made  # no motor, no anchor
    assert all(o.name == f"CamDodge Field {o['camdodge_fragment']}" for o in made)
    collection = bpy.data.collections[fields.collection_name(scene)]
    assert sorted(o.name for o in collection.objects) == sorted(o.name for o in made)
    measured = api.evaluate(scene, **PAPER_DODGE)
    assert (measured["hits"], measured["clip_intrusions"]) == (0, 0)
    # The spill onto neighbours counts: at least the push the fields gave their own fragments.
    assert measured["effort_dv"] >= 0.99 * result.effort_dv > 0
    dodged = true_resimulation(scene, fragments)
    assert np.abs(dodged - cached).max() < 1e-4
    assert np.abs(dodged - plain).max() > 0.05
    with BakeWatch(scene).watching() as watch:
        assert api.clear_dodge(scene, progress=False)
    watch.assert_resimulated(1)
    assert fields.field_objects(scene) == []
    assert sorted(o.name for o in bpy.data.objects) == objects_before
    assert sorted(c.name for c in bpy.data.collections) == collections_before
    assert mine.name in scene.objects and mine.field.type == "WIND"
    assert mine.animation_data.action is not None
    assert np.abs(_positions(scene, fragments) - plain).max() < 1e-4
    assert np.abs(true_resimulation(scene, fragments) - plain).max() < 1e-4
