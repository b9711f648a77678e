"""Baselines: the invisible wall and the repelling field, measured on short bakes."""

import math

import numpy as np
import pytest

FPS = 24
FRAMES = 24
CELL = 0.1  # 27 fragments of 0.1 m filling a 0.3 m cube


def _camera(scene, location, lens=24.0):
    import bpy

    data = bpy.data.cameras.new("Camera")
    data.lens = lens
    camera = bpy.data.objects.new("Camera", data)
    camera.rotation_euler = (math.pi / 2, 0.0, 0.0)  # looking down +Y
    camera.location = location
    scene.collection.objects.link(camera)
    scene.camera = camera
    return camera


def _shot_at_camera(scene, gravity=True):
    """27 fragments 1.6 m in front of a camera, blown straight at it at up to 6 m/s."""
    from camdodge_addon.stages import explode
    from tests.helpers_scene import make_grid_fragments

    scene.frame_start, scene.frame_end = 1, FRAMES
    scene.render.fps = FPS
    if not gravity:
        scene.gravity = (0.0, 0.0, 0.0)
    fragments = make_grid_fragments(n=3, size=0.3, center=(0.0, 0.0, 1.5))
    camera = _camera(scene, (0.0, -1.6, 1.5))
    explode.explode(
        fragments, speed=6.0, center=(0.0, 0.4, 1.5), up_bias=0.0, spin=1.0, randomness=0.0
    )
    return fragments, camera


def _bake_positions(scene, fragments):
    from camdodge_addon.blender import world

    world.bake(scene, progress=False)
    positions, _ = world.read_transforms(fragments, range(1, FRAMES + 1), scene)
    return positions


def _camera_local(positions, camera):
    from camdodge_addon.core import frame_exits

    matrices = np.repeat(np.array(camera.matrix_world)[None], positions.shape[0], axis=0)
    return frame_exits.camera_space(positions, matrices), matrices


# ---------------------------------------------------------------------------------------
# Wall


def test_wall_is_an_invisible_kinematic_passive_body_covering_the_frame(scene):
    from camdodge_addon.stages import baselines

    fragments, camera = _shot_at_camera(scene)
    wall = baselines.add_wall(scene, distance=0.6)
    assert wall.name in scene.rigidbody_world.collection.objects
    assert wall.rigid_body.type == "PASSIVE" and wall.rigid_body.kinematic
    assert wall.hide_render and wall.display_type == "WIRE"
    assert wall.parent == camera
    assert wall.camdodge.role == "HELPER" and wall["camdodge_baseline"] == "wall"
    # 24 mm lens, 36 mm sensor, 16:9: the frame at 0.6 m is 0.9 m x 0.50625 m; plus 10%.
    assert wall.dimensions.x == pytest.approx(0.99, abs=1e-5)
    assert wall.dimensions.y == pytest.approx(0.556875, abs=1e-5)
    assert wall.dimensions.z == pytest.approx(baselines.WALL_THICKNESS_M, abs=1e-6)
    # Front face 0.6 m in front of the lens, along the view axis (+Y here).
    scene.frame_set(1)
    front = np.array(wall.matrix_world.translation) - np.array(camera.matrix_world.translation)
    assert front[1] - baselines.WALL_THICKNESS_M / 2 == pytest.approx(0.6, abs=1e-6)
    assert abs(front[0]) < 1e-6 and abs(front[2]) < 1e-6


def test_wall_stops_fragments_in_front_of_the_camera_and_they_pile_up(scene):
    from camdodge_addon.core import metrics
    from camdodge_addon.stages import baselines

    fragments, camera = _shot_at_camera(scene, gravity=False)
    plain = _bake_positions(scene, fragments)
    wall = baselines.add_wall(scene, distance=0.6)
    walled = _bake_positions(scene, fragments)

    half_w, half_h = wall.dimensions.x / 2, wall.dimensions.y / 2
    for positions, blocked in ((plain, False), (walled, True)):
        local, matrices = _camera_local(positions, camera)
        behind_wall_rect = (np.abs(local[..., 0]) < half_w) & (np.abs(local[..., 1]) < half_h)
        depths = local[..., 2][behind_wall_rect]
        pile = metrics.pile_up(positions, matrices, 0.6, 1.0, 1.0, FPS)
        if blocked:
            # Centres stay at least half a fragment beyond the wall's front face.
            assert depths.min() >= 0.6 + CELL / 2 - 0.01
            assert pile["max_count"] >= 3
        else:
            assert depths.min() < 0.0  # the plain bake flies through the camera
            assert pile["max_count"] == 0


def test_wall_follows_a_moving_camera(scene):
    from camdodge_addon.stages import baselines

    fragments, camera = _shot_at_camera(scene)
    camera.keyframe_insert("location", frame=1)
    camera.location.x = 2.0
    camera.keyframe_insert("location", frame=FRAMES)
    wall = baselines.add_wall(scene)
    _bake_positions(scene, fragments)
    for frame in (1, FRAMES // 2, FRAMES):
        scene.frame_set(frame)
        offset = np.array(wall.matrix_world.translation) - np.array(camera.location)
        assert offset == pytest.approx([0.0, 0.6 + baselines.WALL_THICKNESS_M / 2, 0.0], abs=1e-5)


def test_wall_rejects_bad_input_and_leaves_the_scene_unchanged(scene):
    from camdodge_addon.errors import CamDodgeError
    from camdodge_addon.stages import baselines
    from tests.helpers_scene import scene_signature

    _shot_at_camera(scene)
    before = scene_signature(scene)
    with pytest.raises(CamDodgeError, match="near clip"):
        baselines.add_wall(scene, distance=0.05)
    with pytest.raises(CamDodgeError, match="width, height"):
        baselines.add_wall(scene, size=(1.0, -1.0))
    assert scene_signature(scene) == before
    baselines.add_wall(scene)
    with pytest.raises(CamDodgeError, match="already has"):
        baselines.add_wall(scene)


def test_baselines_need_a_rigid_body_world_and_a_camera(scene):
    from camdodge_addon.errors import CamDodgeError
    from camdodge_addon.stages import baselines

    with pytest.raises(CamDodgeError, match="no camera"):
        baselines.add_wall(scene)
    _camera(scene, (0.0, 0.0, 0.0))
    with pytest.raises(CamDodgeError, match="Explode first"):
        baselines.add_repel_field(scene)


# ---------------------------------------------------------------------------------------
# Repelling field


def test_repel_strength_helpers_match_blender_conventions():
    from camdodge_addon.errors import CamDodgeError
    from camdodge_addon.stages import baselines

    assert baselines.repel_strength_for(30.0, 2.0, 24.0) == pytest.approx(1440.0)
    assert baselines.sphere_falloff(1.0, 2.0) == pytest.approx(0.25)
    assert baselines.sphere_falloff([0.0, 3.0], 2.0, distance_max=2.0) == pytest.approx([1, 0])
    with pytest.raises(CamDodgeError):
        baselines.repel_strength_for(30.0, 0.0, 24.0)


def _single_fragment(scene, distance, speed=0.0):
    """One 8 kg fragment ``distance`` m in front of a camera, no gravity, launched away from
    it at ``speed``."""
    from camdodge_addon.stages import explode
    from tests.helpers_scene import make_grid_fragments

    scene.frame_start, scene.frame_end = 1, 12
    scene.render.fps = FPS
    scene.gravity = (0.0, 0.0, 0.0)
    fragments = make_grid_fragments(n=1, size=0.2, center=(0.0, distance, 1.5))
    _camera(scene, (0.0, 0.0, 1.5))
    explode.explode(
        fragments,
        speed=speed,
        center=(0.0, distance - 1.0, 1.5),
        spin=0.0,
        randomness=0.0,
        up_bias=0.0,
        add_ground=False,
    )
    return fragments


def test_repel_field_pushes_away_with_the_tuned_acceleration(scene):
    from camdodge_addon.blender import world
    from camdodge_addon.stages import baselines

    fragments = _single_fragment(scene, 1.0)
    field = baselines.add_repel_field(scene)
    assert field.field.type == "FORCE" and field.field.strength > 0
    assert field.parent == scene.camera and field["camdodge_baseline"] == "repel"
    # Tuned for the median mass (8 kg here) at 1 m: strength = a * m * fps / falloff(1 m).
    assert field.field.strength == pytest.approx(
        baselines.REPEL_ACCELERATION_MPS2 * 8.0 * FPS / 0.25, rel=1e-6
    )
    world.bake(scene, progress=False)
    positions, _ = world.read_transforms(fragments, range(1, 13), scene)
    y = positions[:, 0, 1]
    assert np.all(np.diff(y) >= 0.0) and y[-1] > 2.0  # pushed away from the camera
    # From the second dynamic frame on: a = 4 * 30 / (1 + r)^2 m/s^2, while r < 2 m.
    measured = np.diff(y, 2) * FPS**2
    expected = 4.0 * baselines.REPEL_ACCELERATION_MPS2 / (1.0 + y[1:-1]) ** 2
    flying = np.arange(1, 11) >= 2
    inside = y[2:] < 2.0  # whole step inside distance_max
    check = flying & inside
    assert check.sum() >= 3
    assert measured[check] == pytest.approx(expected[check], rel=0.02)


@pytest.mark.parametrize("speed", [0.0, 2.0])
def test_repel_delta_v_adds_up_to_the_velocity_bullet_gives(scene, speed):
    """Every push counted, the first free step's too: the field's added velocity summed over
    the shot equals the lone body's measured gain (its speed once out of reach, less the
    plain bake's), at rest and launched away at 2 m/s, with Blender's 10 substeps."""
    from camdodge_addon.blender import world
    from camdodge_addon.stages import baselines

    fragments = _single_fragment(scene, 1.0, speed=speed)
    world.bake(scene, progress=False)
    plain, _ = world.read_transforms(fragments, range(1, 13), scene)
    field = baselines.add_repel_field(scene)
    world.bake(scene, progress=False)
    positions, _ = world.read_transforms(fragments, range(1, 13), scene)
    assert positions[-2, 0, 1] > 2.3  # the last step is out of the field's reach
    added = baselines.repel_delta_v(
        positions,
        np.repeat([[0.0, 0.0, 1.5]], 12, axis=0),
        [8.0],
        field.field.strength,
        FPS,
        first_dynamic=2,  # blast frame 1: kinematic through frame 2, free into frame 3
        plain_positions=plain,
        substeps=scene.rigidbody_world.substeps_per_frame,
    )
    gained = (np.diff(positions[-2:, 0], axis=0) - np.diff(plain[-2:, 0], axis=0))[0] * FPS
    assert gained[1] > 5.0
    assert added[:, 0].sum(axis=0) == pytest.approx(gained, rel=0.02, abs=1e-3)
    # The first free step gains about 3x the formula at the hand-off position (the module
    # docstring's quirk), and nothing before it.
    assert np.all(added[:2] == 0.0)
    formula = field.field.strength * baselines.sphere_falloff(1.0 + speed / FPS, 2.0) / 8 / FPS
    assert 2.7 < added[2, 0, 1] / (formula / FPS) < 3.1


def test_repel_field_leaves_fragments_beyond_its_reach_alone(scene):
    from camdodge_addon.blender import world
    from camdodge_addon.stages import baselines

    fragments = _single_fragment(scene, 3.0)
    baselines.add_repel_field(scene, distance_max=2.0)
    world.bake(scene, progress=False)
    positions, _ = world.read_transforms(fragments, range(1, 13), scene)
    assert positions[:, 0] == pytest.approx(np.array([[0.0, 3.0, 1.5]] * 12), abs=1e-6)


def test_repel_field_turns_fragments_away_from_the_camera(scene):
    from camdodge_addon.stages import baselines

    fragments, camera = _shot_at_camera(scene, gravity=False)
    plain = _bake_positions(scene, fragments)
    baselines.add_repel_field(scene)
    repelled = _bake_positions(scene, fragments)
    eye = np.array(camera.location)
    plain_closest = np.linalg.norm(plain - eye, axis=-1).min(axis=0)
    repelled_closest = np.linalg.norm(repelled - eye, axis=-1).min(axis=0)
    assert (plain_closest < 0.44).sum() >= 5  # the plain bake hits the camera
    assert repelled_closest.min() > 0.8
    assert np.all(repelled_closest > plain_closest + 0.3)
    # Flying at the camera at 3.5-6 m/s, all are sent back: depth speed > 0 at the end.
    local, _ = _camera_local(repelled, camera)
    assert np.all(np.diff(local[-3:, :, 2], axis=0) > 0.0)


def test_repel_field_joins_a_world_that_limits_fields_to_a_collection(scene):
    import bpy

    from camdodge_addon.errors import CamDodgeError
    from camdodge_addon.stages import baselines

    _shot_at_camera(scene)
    weights = scene.rigidbody_world.effector_weights
    only = bpy.data.collections.new("Fields")
    weights.collection = only
    field = baselines.add_repel_field(scene)
    assert field.name in only.objects
    baselines.remove_baselines(scene)
    assert len(only.objects) == 0 and weights.collection == only
    weights.force = 0.0
    with pytest.raises(CamDodgeError, match="Field Weights"):
        baselines.add_repel_field(scene)
    assert weights.force == 0.0


# ---------------------------------------------------------------------------------------
# Removal


def test_remove_baselines_restores_the_scene(scene):
    import bpy

    from camdodge_addon.stages import baselines
    from tests.helpers_scene import scene_signature

    _shot_at_camera(scene)
    # Animated values (the launch's kinematic keys) show once the frame is evaluated; the
    # field operator evaluates it, so compare evaluated states.
    scene.frame_set(scene.frame_current)
    before = scene_signature(scene)
    meshes = sorted(m.name for m in bpy.data.meshes)
    baselines.add_wall(scene)
    baselines.add_repel_field(scene, shape="PLANE")
    assert scene_signature(scene) != before
    assert baselines.remove_baselines(scene) == 2
    assert scene_signature(scene) == before
    assert sorted(m.name for m in bpy.data.meshes) == meshes
    assert baselines.remove_baselines(scene) == 0
    # Names come back exactly when added again.
    assert baselines.add_wall(scene).name == baselines.WALL_NAME
