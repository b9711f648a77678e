"""Camera dodge on the paper's shot at test size: it works, re-bakes exactly, and is clean."""

import numpy as np
import pytest
from helpers_scene import build_paper_shot, scene_signature

FRAMES = 48


def _dodge_settings():
    import paper_cube

    return dict(paper_cube.SHOT["dodge"])


def _trajectories(scene, fragments):
    from camdodge_addon.blender import world

    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    return world.read_transforms(fragments, frames, scene=scene)[0]


@pytest.fixture
def shot(scene):
    return build_paper_shot(count=125, frame_end=FRAMES)


def test_dodge_clears_the_camera_and_rebakes_exactly(shot):
    from camdodge_addon.stages import dodge

    scene, fragments = shot
    result = dodge.dodge(scene, progress=False, verify=True, **_dodge_settings())
    assert result.hits_before > 0, "the plain shot must threaten the camera, or this proves nothing"
    assert result.clip_before > 0
    assert result.hits_after == 0
    assert result.clip_after == 0
    assert result.rebake_max_deviation_m == 0.0  # the keys reproduce the pass to the bit
    history = np.array(result.candidates_per_frame)
    assert len(history) == FRAMES + 1  # frames 0..FRAMES: the scene starts with the cache
    assert history.max() > 0 and history[-1] < history.max()  # candidates fall over time
    assert 0 < result.touched < len(fragments)  # only fragments in danger are nudged
    assert 0 < result.actuated < len(fragments)
    results = scene.camdodge.results
    assert results.valid and results.hits_after == 0 and results.hits_before == result.hits_before
    assert scene.rigidbody_world.point_cache.is_baked


def test_an_error_in_the_steered_pass_fails_the_dodge_and_gives_the_plain_shot_back(
    shot, monkeypatch
):
    """Blender only prints an error raised in a frame handler and bakes on: a pass that
    failed to steer one frame would otherwise be kept as the dodge's, silently."""
    from camdodge_addon.blender import motors
    from camdodge_addon.errors import CamDodgeError
    from camdodge_addon.stages import dodge
    from camdodge_addon.stages.controller import Controller

    scene, fragments = shot
    plain = _trajectories(scene, fragments)
    steer = Controller.control

    def fails_at_frame_9(self, frame, positions, velocities):
        if frame == 9:
            raise FloatingPointError("a push of NaN")
        return steer(self, frame, positions, velocities)

    monkeypatch.setattr(Controller, "control", fails_at_frame_9)
    with pytest.raises(CamDodgeError, match=r"steered pass failed at frame 9 \(FloatingPointError"):
        dodge.dodge(scene, progress=False, **_dodge_settings())
    assert not motors.actuator_objects(scene)
    assert scene.rigidbody_world.point_cache.is_baked
    np.testing.assert_array_equal(_trajectories(scene, fragments), plain)


def test_dodging_twice_equals_once_and_clear_restores_the_plain_bake(shot):
    from camdodge_addon.blender import motors
    from camdodge_addon.stages import dodge

    scene, fragments = shot
    plain = _trajectories(scene, fragments)
    first = dodge.dodge(scene, progress=False, verify=False, **_dodge_settings())
    once = _trajectories(scene, fragments)
    assert np.abs(once - plain).max() > 0.05  # the dodge changed the shot
    motor_names = sorted(o.name for o in motors.actuator_objects(scene))
    second = dodge.dodge(scene, progress=False, verify=False, **_dodge_settings())
    # Nothing stacks, and the second dodge is the first to the bit.
    assert sorted(o.name for o in motors.actuator_objects(scene)) == motor_names
    np.testing.assert_array_equal(_trajectories(scene, fragments), once)
    assert (second.actuated, second.touched, second.effort_dv) == (
        first.actuated,
        first.touched,
        first.effort_dv,
    )
    assert dodge.clear_dodge(scene, progress=False)
    assert motors.actuator_objects(scene) == []
    np.testing.assert_array_equal(_trajectories(scene, fragments), plain)
    assert not scene.camdodge.results.valid


def test_pushes_only_airborne_fragments_and_leaves_everything_else_alone(shot):
    """Landed debris is not pushed here: none comes to rest on this camera's path (debris
    at rest a camera drives into is, tests/test_resting.py); the artist's bodies, force
    field weights and everything else are left as they were."""
    import bpy

    from camdodge_addon.blender import world
    from camdodge_addon.blender.geometry import bounding_radii
    from camdodge_addon.core import step_settings
    from camdodge_addon.stages import dodge
    from camdodge_addon.stages import evaluate as evaluation

    scene, fragments = shot
    # A user's own rigid body, far from the blast: nothing of the dodge may reach it.
    bpy.ops.mesh.primitive_cube_add(size=0.3, location=(6.0, 6.0, 3.0))
    bystander = bpy.context.object
    scene.rigidbody_world.collection.objects.link(bystander)
    bystander.rigid_body.mass = 2.0
    world.bake(scene, progress=False)
    weights = scene.rigidbody_world.effector_weights
    weights_before = (weights.gravity, weights.all, weights.force, weights.collection)
    body_before = (
        bystander.rigid_body.type,
        bystander.rigid_body.mass,
        bystander.rigid_body.friction,
    )
    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    bystander_plain = world.read_transforms([bystander], frames, scene=scene)[0]

    dodge.dodge(scene, progress=False, verify=False, **_dodge_settings())
    np.testing.assert_array_equal(
        world.read_transforms([bystander], frames, scene=scene)[0], bystander_plain
    )
    assert (weights.gravity, weights.all, weights.force, weights.collection) == weights_before
    assert (
        bystander.rigid_body.type,
        bystander.rigid_body.mass,
        bystander.rigid_body.friction,
    ) == body_before

    positions = _trajectories(scene, fragments)
    delta_v = evaluation.keyed_delta_v(scene, fragments, frames)  # over the step into frame i
    radii = bounding_radii(fragments)
    ground = scene.camdodge.explosion.ground_z
    touched_ground = positions[:, :, 2] - radii <= ground + step_settings.GROUND_TOLERANCE_M
    landed_before = np.cumsum(touched_ground, axis=0) > 0  # landed at or before frame i
    pushed = np.linalg.norm(delta_v, axis=2) > 0
    assert pushed.any()
    # A push keyed at frame i-1 was decided from the state of frame i-2.
    assert not (pushed[2:] & landed_before[:-2]).any()


def test_live_mode_steers_a_camera_moved_by_hand(scene):
    """The paper's game case: nobody knows where the camera goes; it still is not hit."""
    import bpy

    from camdodge_addon.blender import world
    from camdodge_addon.blender.geometry import bounding_radii
    from camdodge_addon.core import intrusions
    from camdodge_addon.stages.live import start_live, stop_live

    scene, fragments = build_paper_shot(count=125, frame_end=FRAMES, bake=False)
    camera = scene.camera
    scene.frame_set(scene.frame_start)
    start = np.array(camera.matrix_world.translation)
    camera.animation_data_clear()  # the user drives it: no keys to peek at
    fps = scene.render.fps

    live_controllers = []

    def run(live):
        rng = np.random.default_rng(5)
        world.free_bake(scene)
        camera.location = start
        if live:
            live_controllers.append(
                start_live(
                    scene,
                    camera_speed=1.5,
                    **{k: v for k, v in _dodge_settings().items() if k != "camera_speed"},
                )
            )

        def user_moves_camera(scene_, depsgraph=None):
            # Forward at about 1 m/s with a random sideways wobble, never faster than 1.5 m/s.
            step = np.array([rng.uniform(-0.6, 0.6), 1.0, rng.uniform(-0.4, 0.4)])
            step *= min(1.0, 1.5 / np.linalg.norm(step))
            camera.location = np.array(camera.location) + step / fps

        bpy.app.handlers.frame_change_pre.append(user_moves_camera)
        positions, cameras = [], []
        try:
            cache = scene.rigidbody_world.point_cache
            for frame in range(cache.frame_start, scene.frame_end + 1):
                scene.frame_set(frame)
                positions.append([np.array(f.matrix_world.translation) for f in fragments])
                cameras.append(np.array(camera.matrix_world.translation))
        finally:
            bpy.app.handlers.frame_change_pre.remove(user_moves_camera)
        radii = bounding_radii(fragments)
        hits, _ = intrusions.camera_hits(np.array(positions), radii, np.array(cameras), 0.35)
        return int(hits.sum())

    assert run(live=False) > 0
    assert run(live=True) == 0
    # Live mode takes the same escape as the dodge: the least push, out by more edges than
    # the top one the nearest-edge rule sends nearly all of this shot's debris through.
    (controller,) = live_controllers
    assert controller.step.settings.escape == "LEAST_PUSH"
    edges = controller.step.escape.memory.edge
    assert len(set(edges[edges >= 0].tolist())) > 1
    assert scene.camdodge.dodge.live
    assert stop_live(scene)
    assert not scene.camdodge.dodge.live
    from camdodge_addon.blender import motors

    assert motors.actuator_objects(scene) == []  # switching live off cleans its motors up


def test_live_mode_with_nothing_flying_at_the_camera_steers_nothing_and_cleans_up(scene):
    """Live mode steers only the fragments the blast sends toward the camera's reach; with
    none (a camera far away) it runs with no motor to key, and Stop Live leaves nothing."""
    from camdodge_addon.blender import motors
    from camdodge_addon.stages.live import start_live, stop_live

    scene, fragments = build_paper_shot(count=27, frame_end=24, bake=False)
    scene.camera.animation_data_clear()
    scene.camera.location = (0.0, 500.0, 0.0)
    objects_before = len(scene.objects)
    controller = start_live(scene, camera_speed=1.0, safety_radius=0.35)
    assert controller.fragments == [] and controller.bank.fragments == []
    start = np.array(fragments[0].matrix_world.translation)
    for frame in range(scene.rigidbody_world.point_cache.frame_start, 12):
        scene.frame_set(frame)
    assert np.linalg.norm(np.array(fragments[0].matrix_world.translation) - start) > 0.1
    assert controller.failure is None  # (its handler raised at every frame, printed only)
    steered = sorted(controller.pushes)  # every frame stepped, through the last
    assert controller.last_frame == 11 and steered == list(range(steered[0], 12))
    assert not any(np.any(push) for push in controller.pushes.values())
    assert stop_live(scene)
    assert motors.actuator_objects(scene) == [] and len(scene.objects) == objects_before


def test_live_mode_that_fails_half_way_leaves_the_plain_shot(scene, monkeypatch):
    import bpy

    from camdodge_addon import tags
    from camdodge_addon.blender import motors, recordings
    from camdodge_addon.stages import controller as controller_module
    from camdodge_addon.stages.live import start_live

    scene, fragments = build_paper_shot(count=27, frame_end=24)  # baked
    scene.frame_set(12)
    plain = np.array(fragments[0].matrix_world.translation)
    objects_before = len(scene.objects)

    def broken(*_args, **_kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(controller_module.Controller, "__init__", broken)
    with pytest.raises(RuntimeError, match="boom"):
        start_live(scene, camera_speed=1.0, safety_radius=0.35)
    assert not scene.camdodge.dodge.live
    assert motors.actuator_objects(scene) == [] and len(scene.objects) == objects_before
    assert not [c for c in bpy.data.collections if c.get(tags.READING_POOL) is not None]
    assert scene.rigidbody_world.point_cache.is_baked
    assert recordings.last_bake(scene) is not None  # baked again, by a true simulation
    scene.frame_set(12)
    np.testing.assert_allclose(np.array(fragments[0].matrix_world.translation), plain, atol=1e-6)


BAD_DODGE = {  # each case's own message (what to do about it, for people)
    "no_world": "The scene has no rigid body world: run Explode, or make your objects rigid "
    "bodies (Object > Rigid Body > Add Active)",
    "no_camera": "The scene has no camera: set Scene > Camera or pass camera=",
    "disabled_world": "The rigid body world is disabled; enable it to dodge",
    "bad_mode": "Unknown prediction 'TELEPORT': use one of CONE, SPHERE, PATH",
    "negative_k": "Dodge setting k must be a finite number >= 0, not -1.0",
    "bad_range": "Frame range 0-500 is outside the simulation cache 0-24",
}


@pytest.mark.parametrize("case", BAD_DODGE)
def test_bad_input_is_refused_and_leaves_the_scene_as_it_was(scene, case):
    from camdodge_addon.errors import CamDodgeError
    from camdodge_addon.stages import dodge

    settings = {}
    if case == "no_world":
        import paper_cube

        paper_cube.build(__import__("bpy").context)
    else:
        scene, _ = build_paper_shot(count=27, frame_end=24)
    if case == "no_camera":
        scene.camera = None
    elif case == "disabled_world":
        scene.rigidbody_world.enabled = False
    elif case == "bad_mode":
        settings["mode"] = "TELEPORT"
    elif case == "negative_k":
        settings["k"] = -1.0
    elif case == "bad_range":
        settings["frame_end"] = 500
    before = scene_signature(scene)
    with pytest.raises(CamDodgeError) as error:
        dodge.dodge(scene, progress=False, **settings)
    assert str(error.value) == BAD_DODGE[case]
    assert scene_signature(scene) == before


def test_operators_dodge_and_clear(shot):
    import bpy

    scene, _ = shot
    assert bpy.ops.camdodge.dodge() == {"FINISHED"}
    assert scene.camdodge.results.valid and scene.camdodge.results.hits_after == 0
    assert bpy.ops.camdodge.clear_dodge() == {"FINISHED"}
    camera = scene.camera
    scene.camera = None
    assert not bpy.ops.camdodge.dodge.poll()
    scene.camera = camera
