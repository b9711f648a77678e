"""Launch velocities, spins and rotation maths of core.blast (numpy only)."""

import numpy as np
import pytest

from camdodge_addon.core import blast, rotations


def grid(n=3, pitch=1.0):
    axis = (np.arange(n) - (n - 1) / 2) * pitch
    return np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)


def test_self_similar_velocity_is_proportional_to_offset():
    positions = grid() + (1.0, 2.0, 3.0)
    v = blast.launch_velocities(positions, (1.0, 2.0, 3.0), speed=6.0)
    offsets = positions - (1.0, 2.0, 3.0)
    # The farthest fragment (a corner, sqrt(3) m away) flies at exactly the speed.
    np.testing.assert_allclose(v, 6.0 * offsets / np.sqrt(3.0), atol=1e-12)
    assert np.linalg.norm(v, axis=1).max() == pytest.approx(6.0)


def test_uniform_and_decaying_falloff():
    positions = np.array([[0.5, 0, 0], [1.0, 0, 0], [0, 2.0, 0], [0, 0, 0.1]])
    uniform = blast.launch_velocities(positions, (0, 0, 0), speed=3.0, falloff=0.5)
    np.testing.assert_allclose(np.linalg.norm(uniform, axis=1), 3.0)
    decaying = blast.launch_velocities(positions, (0, 0, 0), speed=3.0, falloff=1.0)
    # 1/d from the reference distance 2 m, capped at 4x for the fragment 0.1 m away.
    np.testing.assert_allclose(np.linalg.norm(decaying, axis=1), [12.0, 6.0, 3.0, 12.0])
    np.testing.assert_allclose(decaying[0] / 12.0, [1, 0, 0])


def test_up_bias_and_randomness_bounds_and_seed():
    positions = grid()
    plain = blast.launch_velocities(positions, (0, 0, 0), speed=4.0)
    up = blast.launch_velocities(positions, (0, 0, 0), speed=4.0, up_bias=0.5)
    np.testing.assert_allclose(up - plain, np.tile([0, 0, 2.0], (27, 1)), atol=1e-12)
    noisy = blast.launch_velocities(positions, (0, 0, 0), speed=4.0, randomness=0.1, seed=3)
    noise = np.linalg.norm(noisy - plain, axis=1)
    assert np.all(noise <= 0.1 * np.linalg.norm(plain, axis=1) + 1e-12)
    assert noise.max() > 0.02 * 4.0
    again = blast.launch_velocities(positions, (0, 0, 0), speed=4.0, randomness=0.1, seed=3)
    other = blast.launch_velocities(positions, (0, 0, 0), speed=4.0, randomness=0.1, seed=4)
    np.testing.assert_array_equal(noisy, again)
    assert not np.allclose(noisy, other)


def test_fragment_at_centre_gets_a_direction_but_no_self_similar_speed():
    v = blast.launch_velocities([[0, 0, 0], [1, 0, 0]], (0, 0, 0), speed=2.0, falloff=0.5)
    assert np.linalg.norm(v[0]) == pytest.approx(2.0)
    v = blast.launch_velocities([[0, 0, 0], [1, 0, 0]], (0, 0, 0), speed=2.0)
    np.testing.assert_allclose(v[0], 0.0)


def test_spin_magnitudes_and_reproducibility():
    w = blast.spin_velocities(1000, 4.0, seed=1)
    speeds = np.linalg.norm(w, axis=1)
    assert speeds.min() >= 2.0 and speeds.max() <= 6.0
    assert abs(np.mean(w, axis=0)).max() < 0.3  # random axes
    np.testing.assert_array_equal(w, blast.spin_velocities(1000, 4.0, seed=1))
    np.testing.assert_allclose(blast.spin_velocities(5, 0.0), 0.0)


def rotation_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def rotation_x(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def rotation_y(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def test_quaternion_round_trips():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q *= np.sign(q[:, :1])
    m = rotations.quaternions_to_matrices(q)
    np.testing.assert_allclose(rotations.matrices_to_quaternions(m), q, atol=1e-9)
    # Scaled 4x4 matrices give the same rotation.
    m4 = np.zeros((200, 4, 4))
    m4[:, :3, :3] = m * np.array([2.0, 0.5, 3.0])
    m4[:, 3, 3] = 1
    np.testing.assert_allclose(rotations.matrices_to_quaternions(m4), q, atol=1e-9)
    euler = rotations.quaternions_to_euler_xyz(q)
    np.testing.assert_allclose(np.abs(np.sum(rotations.euler_xyz_to_quaternions(euler) * q, 1)), 1)


def test_euler_convention_matches_blender_xyz():
    # Blender 'XYZ': R = Rz @ Ry @ Rx.
    x, y, z = 0.3, -0.7, 2.0
    expected = rotation_z(z) @ rotation_y(y) @ rotation_x(x)
    q = rotations.euler_xyz_to_quaternions([x, y, z])
    np.testing.assert_allclose(rotations.quaternions_to_matrices(q)[0], expected, atol=1e-12)
    np.testing.assert_allclose(rotations.quaternions_to_euler_xyz(q)[0], [x, y, z], atol=1e-12)


def test_handoff_rotation_is_world_frame_spin():
    rest = rotations.euler_xyz_to_quaternions([[0.2, 0.0, 3.1]])
    turned = blast.handoff_rotations(rest, [[0.0, 0.0, 2.4]], fps=24)
    delta = (
        rotations.quaternions_to_matrices(turned)[0] @ rotations.quaternions_to_matrices(rest)[0].T
    )
    np.testing.assert_allclose(delta, rotation_z(0.1), atol=1e-12)
    # Compatible Euler angles cross +-pi without a jump.
    euler = rotations.quaternions_to_euler_xyz(turned, compatible_with=[[0.2, 0.0, 3.1]])
    np.testing.assert_allclose(euler[0], [0.2, 0.0, 3.2], atol=1e-9)
