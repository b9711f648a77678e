"""The motor actuator delivers exactly the force asked, to its fragment only."""

import numpy as np
from helpers_scene import floating_fragments


def test_keyed_motors_push_with_the_asked_force_and_nothing_else(scene):
    from camdodge_addon.blender import motors, world

    fragments = floating_fragments(scene)
    rigid_world = scene.rigidbody_world
    weights_before = (rigid_world.effector_weights.gravity, rigid_world.effector_weights.all)
    masses = np.array([f.rigid_body.mass for f in fragments])
    fragments[1].rigid_body.mass = 3.0  # the push must not depend on who else is heavy
    masses[1] = 3.0
    pushed = fragments[:2]
    bank = motors.MotorBank.create(scene, pushed)
    forces = np.array([[2.0, -1.0, 0.5], [0.0, 0.0, -6.0]])
    bank.write(8, forces)
    bank.write(16, np.zeros((2, 3)))
    world.bake(scene, progress=False)
    frames = np.arange(4, 22)
    positions, _ = world.read_transforms(fragments, frames, scene=scene)
    fps = scene.render.fps
    accel = (positions[2:] - 2 * positions[1:-1] + positions[:-2]) * fps**2  # at frames[1:-1]
    gravity = np.array([0.0, 0.0, -9.81])
    mid = frames[1:-1]
    # Keys at 8 and 16: full push on the steps 7->8 .. 15->16; the second difference at f
    # spans the steps into f and f+1, so it sees the whole push for f in 8..14.
    during = (mid >= 8) & (mid <= 14)
    after = mid >= 17
    expected = forces / masses[:2, None]
    np.testing.assert_allclose(
        accel[during][:, :2] - gravity, np.broadcast_to(expected, (during.sum(), 2, 3)), atol=2e-3
    )
    np.testing.assert_allclose(accel[after] - gravity, 0.0, atol=2e-3)
    np.testing.assert_allclose(accel[mid <= 5] - gravity, 0.0, atol=2e-3)
    # The edges of the window: the push starts on the step into 8 and ends after 15 -> 16.
    np.testing.assert_allclose(accel[mid == 7][0, :2] - gravity, 0.55 * expected, atol=2e-3)
    # Fragments without motors only feel gravity, all along.
    np.testing.assert_allclose(accel[:, 2:] - gravity, 0.0, atol=2e-3)
    assert (
        rigid_world.effector_weights.gravity,
        rigid_world.effector_weights.all,
    ) == weights_before


def test_keyed_forces_read_back_and_remove_restores_the_scene(scene):
    from camdodge_addon.blender import motors

    fragments = floating_fragments(scene)
    names_before = sorted(o.name for o in scene.objects)
    collections_before = sorted(c.name for c in bpy_collections())
    bank = motors.MotorBank.create(scene, fragments[:3])
    assert len(motors.actuator_objects(scene)) == 3 * 3 + 1  # motors and the anchor
    forces = np.array([[1.0, 0.0, -2.0], [0.0, 4.0, 0.0], [0.0, 0.0, 0.0]])
    assert bank.write(5, forces) == 3  # only non-zero components get keys
    assert bank.write(6, forces) == 0  # unchanged values cost nothing
    np.testing.assert_allclose(bank.keyed_forces(5.0), forces)
    np.testing.assert_allclose(bank.keyed_forces(4.0), 0.0)
    found = motors.MotorBank.find(scene)
    assert [f.name for f in found.fragments] == [f.name for f in fragments[:3]]
    np.testing.assert_allclose(found.keyed_forces(7.0), forces)
    assert motors.remove_actuators(scene)
    assert sorted(o.name for o in scene.objects) == names_before
    assert sorted(c.name for c in bpy_collections()) == collections_before
    assert not motors.remove_actuators(scene)


def test_removing_when_there_is_nothing_to_remove_frees_no_data(scene, monkeypatch):
    """Every dodge removes the last one's actuators first. Even an empty
    ``bpy.data.batch_remove`` tags the whole dependency graph for a rebuild (the next frame
    change then took 60 ms instead of 4 at 512 fragments), so none is made for nothing."""
    import bpy

    from camdodge_addon.blender import motors

    fragments = floating_fragments(scene)
    removed = []

    class Data:
        def __getattr__(self, name):
            return getattr(bpy.data, name)

        def batch_remove(self, ids):
            removed.append(len(ids))
            bpy.data.batch_remove(ids)

    class Bpy:
        data = Data()

        def __getattr__(self, name):
            return getattr(bpy, name)

    monkeypatch.setattr(motors, "bpy", Bpy())
    assert not motors.remove_actuators(scene)
    assert removed == []
    motors.MotorBank.create(scene, fragments[:1])
    assert motors.remove_actuators(scene)
    assert removed and all(removed)  # the motors and anchor, then their meshes and actions
    assert not motors.actuator_objects(scene)


def test_a_push_keys_its_direction_only_when_it_flips(scene):
    from camdodge_addon.blender import compat, motors

    fragments = floating_fragments(scene)
    bank = motors.MotorBank.create(scene, fragments[:1])
    schedule = {5: 2.0, 6: 3.0, 7: 0.0, 8: -1.0, 9: -4.0, 10: 0.0, 11: 5.0}
    for frame, size in schedule.items():
        bank.write(frame, np.array([[size, 0.0, 0.0]]))
    for frame, size in schedule.items():
        np.testing.assert_allclose(bank.keyed_forces(float(frame)), [[size, 0.0, 0.0]])
    x_motor = bank.motors[0][0]
    keyed = compat.find_fcurve(x_motor, motors.VELOCITY_PATH).keyframe_points
    idle = [scene.frame_start - 1, scene.frame_start]
    # The idle keys at the scene's start, then one at each flip: 8 (to -X) and 11 (back).
    assert [int(k.co[0]) for k in keyed] == [*idle, 8, 11]
    impulses = compat.find_fcurve(x_motor, motors.IMPULSE_PATH).keyframe_points
    assert [int(k.co[0]) for k in impulses] == [*idle, *schedule]
    # A bank found in a file knows no direction yet: its first push keys one.
    found = motors.MotorBank.find(scene)
    found.write(12, np.array([[5.0, 0.0, 0.0]]))
    assert [int(k.co[0]) for k in keyed][-1] == 12
    np.testing.assert_allclose(found.keyed_forces(12.0), [[5.0, 0.0, 0.0]])
    # A value holds until the next key (the keys take the idle keys' CONSTANT interpolation,
    # never set per key: Blender gives a new key its neighbour's from the third key on).
    found.write(20, np.array([[-1.0, 0.0, 0.0]]))
    np.testing.assert_allclose(found.keyed_forces(16.0), [[5.0, 0.0, 0.0]])
    np.testing.assert_allclose(found.keyed_forces(20.0), [[-1.0, 0.0, 0.0]])
    # Switched on while it pushes only: on at 5, off at 7, on at 8, off at 10, on from 11.
    switch = compat.find_fcurve(x_motor, motors.ENABLED_PATH).keyframe_points
    assert {k.interpolation for k in (*keyed, *impulses, *switch)} == {"CONSTANT"}
    assert [(int(k.co[0]), k.co[1]) for k in switch][2:6] == [(5, 1), (7, 0), (8, 1), (10, 0)]
    # Back to idle: the idle keys alone, the pushes gone on every frame.
    for _ in range(2):
        found.reset_keys()
        for row in found.motors:
            for host in row:
                for path in (motors.IMPULSE_PATH, motors.VELOCITY_PATH, motors.ENABLED_PATH):
                    points = compat.find_fcurve(host, path).keyframe_points
                    assert [int(k.co[0]) for k in points] == idle
        for frame in range(scene.frame_start, 14):
            np.testing.assert_allclose(found.keyed_forces(float(frame)), 0.0)
        found.write(6, np.array([[0.0, -2.0, 0.0]]))  # keys again after a reset
        np.testing.assert_allclose(found.keyed_forces(7.0), [[0.0, -2.0, 0.0]])


def bpy_collections():
    import bpy

    return bpy.data.collections
