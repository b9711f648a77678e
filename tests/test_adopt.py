"""Any shot (issue 'any shot', item 1): an artist's own rigid-body shot, made with Blender's
operators only, is dodged, measured and cleared like CamDodge's own.

Each shot: hits in the plain bake, none after the dodge, a true re-simulation (BakeWatch,
true_resimulation) equal to the dodge, the artist's data unchanged, and Clear Dodge giving
back exactly the plain bake.
"""

import numpy as np
import pytest
from helpers_adopt import build_low_camera_shot, build_user_shot
from test_round_trips import BakeWatch, true_resimulation

TOLERANCE_M = 1e-4


class SimulationWatch(BakeWatch):
    """BakeWatch for caches that start on the scene's first frame, which a shot visits
    often outside bakes (the playback of a valid cache shows there too): counts the true
    simulations, the visits that found the cache outdated. A bake that played back adds
    none, so the count falls short."""

    def assert_resimulated(self, bakes):
        assert sum(self.starts) == bakes, f"expected {bakes} true simulation(s): {self.starts}"


def _user_data(scene):
    """Everything of the artist's that the dodge must leave as it was."""
    import bpy

    bodies = []
    for obj in bpy.data.objects:
        body = obj.rigid_body
        if body is not None and not obj.get("camdodge_actuator"):
            bodies.append((
                obj.name, body.type, body.mass, body.kinematic, body.collision_shape,
                body.friction, body.restitution, body.enabled, tuple(obj.location),
                tuple(obj.scale), tuple(obj.rotation_euler), tuple(obj.users_collection),
                obj.parent, tuple(m.name for m in obj.material_slots),
            ))  # fmt: skip
    fields = [
        (o.name, o.field.type, o.field.strength, tuple(o.location))
        for o in bpy.data.objects
        if o.field is not None and o.field.type != "NONE"
    ]
    world = scene.rigidbody_world
    return {
        "bodies": sorted(bodies, key=lambda b: b[0]),
        "fields": fields,
        "collections": sorted(c.name for c in bpy.data.collections),
        "world": sorted(o.name for o in world.collection.objects),
        "constraints": world.constraints,
        "camera": scene.camera.name,
        "markers": [(m.name, m.frame, m.camera and m.camera.name) for m in scene.timeline_markers],
        "cameras": sorted(
            (
                o.name,
                tuple(o.location),
                tuple(o.rotation_euler),
                o.data.lens,
                o.data.clip_start,
                o.data.type,
                o.hide_render,
                o.animation_data is not None,
            )
            for o in bpy.data.objects
            if o.type == "CAMERA"
        ),  # fmt: skip
    }


def _positions(scene, objects):
    from camdodge_addon.blender import world

    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    return world.read_transforms(objects, frames, scene=scene)[0]


def _dodge_and_check(scene, debris, after_dodge=None, **dodge_kwargs):
    """The whole round trip on an adopted shot; returns (plain metrics, dodge result).

    ``after_dodge(scene, result)``: more checks on the dodged shot, before Clear Dodge."""
    from camdodge_addon import api

    api.bake(scene, progress=False)
    before = _user_data(scene)
    plain = _positions(scene, debris)
    plain_metrics = api.evaluate(scene, **dodge_kwargs)
    assert plain_metrics["fragments"] == len(debris)
    assert plain_metrics["hits"] > 0, "the artist's shot must endanger the camera"
    with SimulationWatch(scene).watching() as watch:
        result = api.dodge(scene, progress=False, verify=True, **dodge_kwargs)
    watch.assert_resimulated(2)  # the steered pass and the verify
    assert result.fragments == len(debris)
    assert result.hits_before == plain_metrics["hits"]
    assert result.clip_before == plain_metrics["clip_intrusions"]
    assert result.hits_after == 0 and result.clip_after == 0, result
    # 0 (to the rounding of a centre off the origin: the same bake read twice)
    assert result.rebake_max_deviation_m < 1e-12
    dodged = _positions(scene, debris)
    assert np.abs(dodged - plain).max() > 0.05  # it was steered
    assert np.abs(true_resimulation(scene, debris) - dodged).max() < TOLERANCE_M
    measured = api.evaluate(scene, **dodge_kwargs)
    assert (measured["hits"], measured["clip_intrusions"]) == (0, 0)
    assert measured["touched"] == result.touched > 0
    if after_dodge is not None:
        after_dodge(scene, result)
    with SimulationWatch(scene).watching() as watch:
        assert api.clear_dodge(scene, progress=False)
    watch.assert_resimulated(1)
    assert np.abs(_positions(scene, debris) - plain).max() == 0.0  # exactly the plain shot
    assert _user_data(scene) == before
    return plain_metrics, result


@pytest.mark.parametrize("kind", ["field", "handoff"])
def test_an_artists_shot_is_dodged_and_cleared_exactly(scene, kind):
    scene, debris = build_user_shot(kind)
    plain, result = _dodge_and_check(scene, debris)
    print(f"{kind}: hits {result.hits_before} -> {result.hits_after}, clip "
          f"{result.clip_before} -> {result.clip_after}, pushed {result.touched}")  # fmt: skip


@pytest.mark.parametrize("velocity", [(0.0, -6.0, 0.8), (0.0, -5.0, 0.5)])
def test_a_low_camera_is_dodged_with_the_debris_skimming_the_floor(scene, velocity):
    """30 cm over the floor: debris sliding on after it lands is predicted (core.slide), and
    no push drives it down into the floor under the lens (steering.ground_blocked)."""
    scene, debris = build_low_camera_shot(velocity)
    plain, result = _dodge_and_check(scene, debris)
    assert result.unavoided == 0
    print(f"low camera {velocity}: hits {result.hits_before} -> {result.hits_after}, clip "
          f"{result.clip_before} -> {result.clip_after}, pushed {result.touched}")  # fmt: skip


@pytest.mark.parametrize("world_speed", [0.5, 0.25])
def test_a_slow_motion_world_is_dodged_in_simulated_time(scene, world_speed):
    """A world Speed below 1 (slow motion): each frame simulates world_speed / fps seconds,
    and the prediction, the velocities and the pushes are in simulated time, as Bullet's
    (blender.world.simulation_fps). With frames taken for seconds, the dodge pushed late
    and too little: 4 hits were left at Speed 0.25 on the paper's shot."""
    scene, debris = build_user_shot("handoff")
    scene.rigidbody_world.time_scale = world_speed
    plain, result = _dodge_and_check(scene, debris)
    assert result.unavoided == 0
    print(f"speed {world_speed}: hits {result.hits_before} -> {result.hits_after}, clip "
          f"{result.clip_before} -> {result.clip_after}, pushed {result.touched}")  # fmt: skip


def test_a_world_at_speed_zero_is_refused_and_left_as_it_was(scene):
    from camdodge_addon import api
    from camdodge_addon.errors import CamDodgeError

    scene, debris = build_user_shot("handoff")
    scene.rigidbody_world.time_scale = 0.0
    before = _user_data(scene)
    for action in (api.dodge, api.evaluate, api.start_live):
        with pytest.raises(CamDodgeError, match="Speed is 0, so nothing moves"):
            action(scene)
    with pytest.raises(CamDodgeError, match="Speed is 0, so nothing moves"):
        api.explode(debris, scene=scene)
    assert _user_data(scene) == before
    assert not [o for o in scene.objects if o.get("camdodge_actuator")]


def test_bodies_keyed_to_move_over_the_caches_first_step_are_named(scene):
    """Blender builds the simulation while it evaluates the frame after the cache start,
    and nothing orders that after the bodies' keys: a body keyed to move over that first
    step is built where it stood at one frame or the other, bake by bake (12 plain bakes of
    the first shot here gave 5 different shots, docs/RELIABILITY.md). The dodge says so and
    what to do; the same motion a frame later (the test shots') is not named."""
    import bpy

    from camdodge_addon import api
    from camdodge_addon.blender.bodies import moving_at_cache_start

    for last_animated, warned in ((2, True), (3, False)):
        bpy.ops.wm.read_homefile(use_empty=True)
        scene, cubes = build_user_shot("handoff", handoff_frame=last_animated)
        assert len(moving_at_cache_start(scene)) == (len(cubes) if warned else 0)
        result = api.dodge(scene, progress=False)
        said = [w for w in result.warnings if "two bakes of this shot can differ" in w]
        assert len(said) == warned, result.warnings
        if warned:
            assert f"{len(cubes)} rigid bodies are keyed to move from frame 1 to 2" in said[0]
        live = api.start_live(scene)
        assert [w for w in live.warnings if "two bakes of this shot can differ" in w] == said
        api.stop_live(scene)
    # A parent's keys move its children too.
    mover = bpy.data.objects.new("Dolly", None)
    scene.collection.objects.link(mover)
    mover.keyframe_insert("location", frame=1)
    mover.location.x += 0.5
    mover.keyframe_insert("location", frame=2)
    cubes[0].parent = mover
    assert moving_at_cache_start(scene) == [cubes[0]]


def test_origins_off_centre_and_scaled_bodies(scene):
    """Origins moved off the meshes (Bullet turns them about the origin) and scaled cubes."""
    import bpy

    scene, debris = build_user_shot("handoff")
    bpy.context.scene.cursor.location = (0.0, 3.0, 0.0)
    for i, obj in enumerate(debris):
        for o in bpy.context.view_layer.objects:
            o.select_set(False)
        obj.select_set(True)
        bpy.context.view_layer.objects.active = obj
        if i % 2:
            bpy.ops.object.origin_set(type="ORIGIN_CURSOR")
        else:
            obj.scale = (1.3, 0.8, 1.1)
    from camdodge_addon.blender.shot import Shot

    shot = Shot.open(scene)
    offsets = np.linalg.norm(shot.offsets, axis=1)
    assert (offsets[1::2] > 0.5).all() and (offsets[0::2] == 0).all()
    assert (shot.radii < 0.2).all()  # about the meshes' centres, not the far origins
    _dodge_and_check(scene, debris)


def test_objects_restricts_the_debris_and_others_are_untouched(scene):
    from camdodge_addon import api

    scene, debris = build_user_shot("handoff")
    api.bake(scene, progress=False)
    plain = _positions(scene, debris)
    chosen = debris[::2]
    result = api.dodge(scene, objects=chosen, progress=False)
    assert result.fragments == len(chosen)
    from camdodge_addon.blender import motors

    steered = {host.rigid_body_constraint.object2.name for host in motors.actuator_objects(scene)
               if host.rigid_body_constraint is not None}  # fmt: skip
    assert steered and steered <= {o.name for o in chosen}
    # Selected Only reads the selection.
    for obj in scene.objects:
        obj.select_set(obj in debris[:3])
    metrics = api.evaluate(scene, selected_only=True)
    assert metrics["fragments"] == 3
    api.clear_dodge(scene, progress=False)
    assert np.abs(_positions(scene, debris) - plain).max() == 0.0


def test_what_cannot_be_dodged_is_refused_and_left_as_it_was(scene):
    import bpy

    from camdodge_addon import api
    from camdodge_addon.errors import CamDodgeError

    scene, debris = build_user_shot("handoff")
    api.bake(scene, progress=False)
    floor = bpy.data.objects["Floor"]
    with pytest.raises(CamDodgeError, match="'Floor' is not an active rigid body"):
        api.dodge(scene, objects=[floor], progress=False)
    debris[5].parent = debris[6]
    before = _user_data(scene)
    with pytest.raises(CamDodgeError, match="parented to"):
        api.dodge(scene, progress=False)
    assert _user_data(scene) == before
    assert not [o for o in scene.objects if o.get("camdodge_actuator")]
    # Without the parented body it dodges.
    result = api.dodge(scene, objects=[o for o in debris if o.parent is None and o is not
                                       debris[6]], progress=False)  # fmt: skip
    assert result.hits_after == 0


def test_no_active_bodies_says_what_to_do(scene):
    import bpy

    from camdodge_addon import api
    from camdodge_addon.errors import CamDodgeError

    bpy.ops.rigidbody.world_add()
    bpy.ops.object.camera_add()
    scene.camera = bpy.context.object
    with pytest.raises(CamDodgeError, match="Add Active"):
        api.dodge(scene, progress=False)
    assert not bpy.ops.camdodge.dodge.poll()


def test_the_shot_cli_dodges_a_files_own_shot_as_is(scene, tmp_path):
    """``shot.py --blend FILE --as-is``: no fracture, no explosion; the file's shot is
    baked, dodged and measured; a batch entry takes ``as_is = true`` too."""
    import json

    import bpy
    from test_cli import run_cli

    scene, debris = build_user_shot("handoff")
    blend = tmp_path / "mine.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    out = tmp_path / "out"
    done = run_cli("--blend", blend, "--as-is", "--verify", "--out", out, "--quiet")
    assert done.returncode == 0, done.stderr[-2000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["fragments"] == 64 and metrics["shot"] == "mine"
    assert metrics["hits_before"] > 0 and metrics["hits"] == 0
    assert metrics["clip_intrusions"] == 0 and metrics["rebake_max_deviation_m"] == 0.0
    assert sorted(metrics["end_positions"]) == sorted(o.name for o in debris)
    bad = run_cli("--blend", blend, "--as-is", "--object", "Debris.000", "--out", tmp_path / "x")
    assert bad.returncode == 2 and "--as-is goes with --blend" in bad.stderr
    batch = tmp_path / "b.toml"
    batch.write_text(f'[[shot]]\nblend = "{blend}"\nas_is = true\nno_dodge = true\n')
    import batchfile

    plans = batchfile.plan_batch(batch, tmp_path / "batch")
    assert plans[0].as_is and not plans[0].dodge and not plans[0].object_name
