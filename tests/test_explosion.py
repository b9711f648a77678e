"""The rigid-body blast in Blender: exact launch velocities, bake, save/reopen, bad input."""

import bpy
import numpy as np
import pytest

from camdodge_addon import api
from camdodge_addon.blender import compat
from camdodge_addon.core import rotations
from camdodge_addon.errors import CamDodgeError
from tests.helpers_scene import make_grid_fragments, scene_signature

FPS = 24
SUBSTEPS = 10


def measured_velocities(result, scene, after=2):
    """Finite-difference velocities (N, 3) ``after`` frames into free flight, gravity-corrected,
    per simulated second (a frame is the world's Speed / FPS of them).

    Free flight starts at start_frame + 1. Bullet applies gravity half a substep early
    (semi-implicit Euler), which the correction includes.
    """
    s = result.start_frame
    a, b = s + 1 + after, s + 2 + after
    positions, _ = api.read_transforms(result.fragments, [a, b], scene=scene)
    sim_fps = FPS / scene.rigidbody_world.time_scale
    measured = (positions[1] - positions[0]) * sim_fps
    flight_time = (a + 0.5 - (s + 1)) / sim_fps + 0.5 / (sim_fps * SUBSTEPS)
    expected = result.velocities + np.array(scene.gravity) * flight_time
    return measured, expected


def relative_errors(measured, expected, scale):
    return np.linalg.norm(measured - expected, axis=1) / scale


def key_count(obj):
    fcurves = compat.fcurve_collection(obj)
    return 0 if fcurves is None else sum(len(fc.keyframe_points) for fc in fcurves)


@pytest.mark.parametrize("world_speed", [1.0, 0.5])
def test_loose_fragments_fly_at_the_requested_velocities_and_spins(scene, world_speed):
    """Velocities and spins per simulated second, also in a slow-motion world (Speed 0.5:
    half a second simulated per second of playback)."""
    scene.frame_end = 12
    if world_speed != 1.0:
        bpy.ops.rigidbody.world_add()
        scene.rigidbody_world.time_scale = world_speed
    fragments = make_grid_fragments(n=3, size=0.6, center=(0, 0, 3), gap=0.6)
    result = api.explode(fragments, speed=5.0, randomness=0.1, up_bias=0.3, spin=6.0, seed=2)
    assert scene.rigidbody_world.time_scale == world_speed
    assert not result.warnings
    assert result.start_frame == 1 and result.frame_start == 0
    assert scene.rigidbody_world.point_cache.frame_start == 0
    assert all(o.rigid_body.type == "ACTIVE" for o in fragments)
    np.testing.assert_allclose([o.rigid_body.mass for o in fragments], 0.2**3 * 1000, rtol=1e-6)
    api.bake(scene, progress=False)
    assert scene.rigidbody_world.point_cache.is_baked

    measured, expected = measured_velocities(result, scene)
    errors = relative_errors(measured, expected, np.linalg.norm(result.velocities, axis=1))
    assert errors.max() < 0.02, errors.max()
    # Spin: rotation over one free-flight frame equals angular velocity / fps.
    s = result.start_frame
    _, q = api.read_transforms(fragments, [s + 3, s + 4], scene=scene)
    step = rotations.quaternion_multiply(q[1], q[0] * [1, -1, -1, -1])
    step *= np.sign(step[:, :1])
    rotation_vectors = (
        2
        * np.arctan2(np.linalg.norm(step[:, 1:], axis=1), step[:, 0])[:, None]
        * step[:, 1:]
        / np.linalg.norm(step[:, 1:], axis=1, keepdims=True)
    )
    spin_measured = rotation_vectors * FPS / world_speed
    spin_errors = np.linalg.norm(spin_measured - result.angular_velocities, axis=1)
    # Angular damping 0.02 per second: a fraction of a percent after three frames.
    assert spin_errors.max() < 0.02 * np.linalg.norm(result.angular_velocities, axis=1).max()
    # Before the blast the fragments sit still at their rest positions.
    positions, _ = api.read_transforms(fragments, [0, 1], scene=scene)
    np.testing.assert_allclose(positions[0], positions[1], atol=1e-6)
    np.testing.assert_allclose(positions[1], [tuple(o.location) for o in fragments], atol=1e-5)


def test_packed_cube_self_similar_expansion_keeps_its_velocities(scene):
    scene.frame_end = 10
    fragments = make_grid_fragments(n=3, size=1.0, center=(0, 0, 2))
    result = api.explode(fragments, speed=6.0, start_frame=3)
    assert result.start_frame == 3 and result.frame_start == 1
    np.testing.assert_allclose(result.center, (0, 0, 2), atol=1e-9)
    api.bake(scene, progress=False)
    measured, expected = measured_velocities(result, scene, after=3)
    errors = relative_errors(measured, expected, np.linalg.norm(result.velocities, axis=1))
    assert errors.max() < 0.02, errors.max()


def test_existing_world_and_user_bodies_are_kept_and_their_ground_used(scene):
    bpy.ops.rigidbody.world_add()
    world = scene.rigidbody_world
    world.collection = bpy.data.collections.new("MyBodies")
    floor_mesh = bpy.data.meshes.new("Floor")
    floor_mesh.from_pydata(
        [(x, y, z) for z in (-0.25, 0.25) for y in (-5, 5) for x in (-5, 5)],
        [],
        [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)],
    )
    floor = bpy.data.objects.new("Floor", floor_mesh)
    floor.location = (0, 0, 0.25)  # top at z = 0.5
    scene.collection.objects.link(floor)
    world.collection.objects.link(floor)
    floor.rigid_body.type = "PASSIVE"
    floor.rigid_body.friction = 0.9
    ball = bpy.data.objects.new("Ball", bpy.data.meshes.new("Ball"))
    scene.collection.objects.link(ball)
    world.collection.objects.link(ball)
    ball.rigid_body.mass = 7.0
    world_pointer = world.as_pointer()

    fragments = make_grid_fragments(n=2, size=0.4, center=(0, 0, 2))
    result = api.explode(fragments, add_ground=False, substeps=12, iterations=15)
    world = scene.rigidbody_world
    assert world.as_pointer() == world_pointer and world.collection.name == "MyBodies"
    assert {"Floor", "Ball"} <= {o.name for o in world.collection.objects}
    assert floor.rigid_body.type == "PASSIVE" and floor.rigid_body.friction == pytest.approx(0.9)
    assert ball.rigid_body.mass == pytest.approx(7.0) and key_count(ball) == 0
    assert "CamDodge Ground" not in bpy.data.objects
    assert result.ground_z == pytest.approx(0.5)
    assert scene.camdodge.explosion.ground_z == pytest.approx(0.5)
    assert (world.substeps_per_frame, world.solver_iterations) == (12, 15)


def test_ground_plane_top_is_at_ground_height(scene):
    scene.frame_end = 40
    fragments = make_grid_fragments(n=1, size=0.2, center=(0, 0, 1.0))
    api.explode(fragments, speed=0.0, up_bias=0.0, spin=0.0, randomness=0.0, ground_z=0.3)
    ground = bpy.data.objects["CamDodge Ground"]
    assert ground.camdodge.role == "HELPER" and ground.rigid_body.type == "PASSIVE"
    assert scene.camdodge.explosion.ground_z == pytest.approx(0.3)
    api.bake(scene, progress=False)
    positions, _ = api.read_transforms(fragments, [40], scene=scene)
    # The 0.2 m cube rests on the ground: its centre 0.1 m above it.
    assert positions[0, 0, 2] == pytest.approx(0.4, abs=0.01)


def test_fragments_below_the_ground_are_counted_and_the_fix_named(scene):
    # Blender's default cube straddles z = 0, where the ground goes by default.
    fragments = make_grid_fragments(n=2, size=2.0, center=(0, 0, 0))
    result = api.explode(fragments, speed=1.0)
    below = [w for w in result.warnings if "below the ground" in w]
    assert len(below) == 1
    assert below[0].startswith("4 of 8 fragments start below the ground height 0 m")  # the lower
    assert "Ground Height (Explosion > Advanced) to the object's base, -1 m" in below[0]
    resting = make_grid_fragments(n=2, size=2.0, center=(5, 0, 1.0), name="Resting")
    assert not any("below the ground" in w for w in api.explode(resting, speed=1.0).warnings)


def test_re_explode_replaces_keys_and_settings(scene):
    scene.frame_end = 20
    fragments = make_grid_fragments(n=2, size=0.5, center=(0, 0, 2))
    rest = np.array([tuple(o.location) for o in fragments])
    api.explode(fragments, speed=4.0, start_frame=2)
    counts = [key_count(o) for o in fragments]
    assert counts == [2 * 6 + 2] * len(fragments)  # location, rotation: 2 keys; kinematic: 2
    api.bake(scene, progress=False)
    scene.frame_set(15)  # the animated location now holds rest + v/fps, not the rest
    objects_before = sorted(o.name for o in bpy.data.objects)
    actions_before = len(bpy.data.actions)
    second = api.explode(fragments, speed=8.0, start_frame=5, seed=1)
    assert [key_count(o) for o in fragments] == counts
    assert sorted(o.name for o in bpy.data.objects) == objects_before
    assert len(bpy.data.actions) == actions_before
    assert not scene.rigidbody_world.point_cache.is_baked
    fcurve = compat.find_fcurve(fragments[0], "location", 0)
    frames = [p.co[0] for p in fcurve.keyframe_points]
    assert frames == [5.0, 6.0]
    # Keys start from the true rest positions, not from where the last launch left them.
    np.testing.assert_allclose(second.center, rest.mean(axis=0), atol=1e-6)
    assert fcurve.keyframe_points[0].co[1] == pytest.approx(rest[0, 0], abs=1e-6)
    # Switching to the force field replaces the hand-off keys by one held rest key and
    # keeps one field helper.
    api.explode(fragments, speed=3.0, method="FIELD", start_frame=5)
    api.explode(fragments, speed=3.0, method="FIELD", start_frame=5)
    fcurve = compat.find_fcurve(fragments[0], "location", 0)
    assert [tuple(p.co) for p in fcurve.keyframe_points] == [(5.0, pytest.approx(rest[0, 0]))]
    assert [o.name for o in bpy.data.objects].count("CamDodge Blast Field") == 1
    np.testing.assert_allclose([tuple(o.location) for o in fragments], rest, atol=1e-6)


def test_force_field_launch_depends_on_mass(scene):
    scene.frame_end = 10
    fragments = make_grid_fragments(n=2, size=0.4, center=(0, 0, 3), gap=1.0)
    fragments[0]["camdodge_mass"] = 4 * fragments[1]["camdodge_mass"]
    result = api.explode(fragments, speed=5.0, method="FIELD", start_frame=2)
    assert any("mass" in w for w in result.warnings)
    speeds = np.linalg.norm(result.velocities, axis=1)
    assert speeds[0] == pytest.approx(speeds[1] / 4)
    api.bake(scene, progress=False)
    s = result.start_frame
    positions, _ = api.read_transforms(fragments, [s + 2, s + 3], scene=scene)
    measured = (positions[1] - positions[0]) * FPS
    # The push acts during the blast frame; gravity from then on.
    expected = result.velocities + np.array(scene.gravity) * ((2.5 / FPS) + 0.5 / (FPS * 10))
    assert relative_errors(measured, expected, speeds).max() < 0.02


def test_a_force_field_launch_in_a_slow_motion_world_says_it_is_only_right_at_speed_1(scene):
    bpy.ops.rigidbody.world_add()
    scene.rigidbody_world.time_scale = 0.5
    fragments = make_grid_fragments(n=2, size=0.4, center=(0, 0, 3), gap=1.0)
    field = api.explode(fragments, speed=5.0, method="FIELD", start_frame=2)
    assert any("only right at Speed 1; use Exact Velocity" in w for w in field.warnings)
    exact = api.explode(fragments, speed=5.0, start_frame=2)
    assert not any("Speed" in w for w in exact.warnings)


def test_saved_bake_survives_reopen(scene, tmp_path):
    scene.frame_end = 16
    fragments = make_grid_fragments(n=2, size=0.5, center=(0, 0, 2))
    api.explode(fragments, speed=5.0)
    names = [o.name for o in fragments]
    api.bake(scene, progress=False)
    before, quats_before = api.read_transforms(fragments, [16, 9], scene=scene)
    path = str(tmp_path / "shot.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=path)
    scene = bpy.context.scene
    assert scene.rigidbody_world.point_cache.is_baked
    reopened = [bpy.data.objects[n] for n in names]
    # Late frame first: a baked cache reads in any order.
    after, quats_after = api.read_transforms(reopened, [16, 9], scene=scene)
    np.testing.assert_allclose(after, before, atol=1e-6)
    np.testing.assert_allclose(quats_after, quats_before, atol=1e-6)
    assert np.linalg.norm(after[0] - after[1], axis=1).min() > 0.5  # it does move


def test_read_transforms_matches_objects_and_restores_frame(scene):
    scene.frame_end = 10
    fragments = make_grid_fragments(n=2, size=0.5, center=(1, 2, 3))
    api.explode(fragments, speed=3.0, spin=5.0)
    api.bake(scene, progress=False)
    scene.frame_set(4)
    order = fragments[::-1]
    positions, quats = api.read_transforms(order, [7, 2, 7], scene=scene)
    assert positions.shape == (3, 8, 3) and quats.shape == (3, 8, 4)
    assert positions.dtype == np.float64
    assert scene.frame_current == 4
    scene.frame_set(7)
    np.testing.assert_allclose(
        positions[0], [tuple(o.matrix_world.translation) for o in order], atol=1e-6
    )
    expected = np.array([tuple(o.matrix_world.to_quaternion()) for o in order])
    np.testing.assert_allclose(np.abs(np.sum(quats[2] * expected, axis=1)), 1.0, atol=1e-6)
    np.testing.assert_allclose(positions[0], positions[2])


def non_mesh(scene):
    empty = bpy.data.objects.new("Empty", None)
    scene.collection.objects.link(empty)
    return empty


@pytest.mark.parametrize(
    "case", ["no_fragments", "non_mesh", "frame_range", "disabled_world", "bad_method"]
)
def test_bad_input_raises_and_leaves_the_scene_unchanged(scene, case):
    scene.frame_end = 30
    fragments = make_grid_fragments(n=2, size=0.5)
    kwargs = {}
    if case == "no_fragments":
        fragments = []
    elif case == "non_mesh":
        fragments = fragments + [non_mesh(scene)]
    elif case == "frame_range":
        kwargs = {"start_frame": 29}
    elif case == "disabled_world":
        bpy.ops.rigidbody.world_add()
        scene.rigidbody_world.enabled = False
    elif case == "bad_method":
        kwargs = {"method": "MAGIC"}
    before = scene_signature(scene)
    with pytest.raises(CamDodgeError) as info:
        api.explode(fragments, **kwargs)
    assert len(str(info.value)) > 20
    assert scene_signature(scene) == before


def test_bake_bad_input(scene):
    with pytest.raises(CamDodgeError, match="no rigid body world"):
        api.bake(scene)
    fragments = make_grid_fragments(n=2, size=0.5)
    api.explode(fragments)
    before = scene_signature(scene)
    with pytest.raises(CamDodgeError, match="Invalid frame range"):
        api.bake(scene, frame_start=10, frame_end=5)
    scene.rigidbody_world.enabled = False
    before = scene_signature(scene)
    with pytest.raises(CamDodgeError, match="disabled"):
        api.bake(scene)
    assert scene_signature(scene) == before


def test_operators_explode_and_bake(scene):
    assert not bpy.ops.camdodge.explode.poll()
    assert not bpy.ops.camdodge.bake.poll()
    scene.frame_end = 12
    fragments = make_grid_fragments(n=2, size=0.5, center=(0, 0, 2))
    settings = scene.camdodge.explosion
    settings.speed = 4.0
    settings.randomness = 0.0
    settings.start_frame = 2
    settings.collision_shape = "BOX"
    settings.ground_z = -1.0
    assert bpy.ops.camdodge.explode() == {"FINISHED"}
    assert all(o.rigid_body.collision_shape == "BOX" for o in fragments)
    assert bpy.data.objects["CamDodge Ground"].location.z == pytest.approx(-1.5)
    assert bpy.ops.camdodge.bake() == {"FINISHED"}
    assert scene.rigidbody_world.point_cache.is_baked
    positions, _ = api.read_transforms(fragments, [2, 3], scene=scene)
    speeds = np.linalg.norm(positions[1] - positions[0], axis=1) * FPS
    # A top corner: 4 m/s along (1, 1, 1)/sqrt(3), plus 0.2 x 4 m/s upward.
    top_corner = np.hypot(4.0 * np.sqrt(2 / 3), 4.0 / np.sqrt(3) + 0.8)
    assert speeds.max() == pytest.approx(top_corner, rel=0.02)
    assert bpy.ops.camdodge.free_bake() == {"FINISHED"}
    assert not scene.rigidbody_world.point_cache.is_baked
    # An error is reported and cancels (a disabled world), no traceback.
    scene.rigidbody_world.enabled = False
    with pytest.raises(RuntimeError, match="disabled"):
        bpy.ops.camdodge.explode()
