"""Quaternions, Euler angles and rotation matrices, vectorized: the rotation maths CamDodge needs.

bpy-free. Quaternions are ``(w, x, y, z)`` like Blender's; matrices are row-major.
"""

import numpy as np


def quaternions_from_rotation_vectors(rotation_vectors):
    """Unit quaternions (N, 4) rotating by |r| radians about r/|r|."""
    rotation_vectors = np.asarray(rotation_vectors, dtype=np.float64).reshape(-1, 3)
    angles = np.linalg.norm(rotation_vectors, axis=1)
    half = 0.5 * angles
    # sin(half)/angle, with its limit 1/2 at zero angle.
    scale = np.where(angles > 1e-12, np.sin(half) / np.maximum(angles, 1e-12), 0.5)
    return np.column_stack([np.cos(half), rotation_vectors * scale[:, None]])


def quaternion_multiply(a, b):
    """Hamilton products a*b of (N, 4) quaternions: rotation b first, then a."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    aw, ax, ay, az = a.T
    bw, bx, by, bz = b.T
    return np.column_stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def euler_xyz_to_quaternions(eulers):
    """Quaternions (N, 4) of Blender 'XYZ' Euler angles (X applied first, then Y, then Z)."""
    eulers = np.asarray(eulers, dtype=np.float64).reshape(-1, 3)
    half = 0.5 * eulers
    cx, cy, cz = np.cos(half).T
    sx, sy, sz = np.sin(half).T
    return np.column_stack(
        [
            cx * cy * cz + sx * sy * sz,
            sx * cy * cz - cx * sy * sz,
            cx * sy * cz + sx * cy * sz,
            cx * cy * sz - sx * sy * cz,
        ]
    )


def quaternions_to_matrices(quaternions):
    """Rotation matrices (N, 3, 3) of (N, 4) quaternions (normalized first)."""
    q = np.asarray(quaternions, dtype=np.float64).reshape(-1, 4)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack(
        [
            np.column_stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)]),
            np.column_stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)]),
            np.column_stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]),
        ],
        axis=1,
    )


def quaternions_to_euler_xyz(quaternions, compatible_with=None):
    """'XYZ' Euler angles (N, 3) of (N, 4) quaternions.

    With ``compatible_with`` (N, 3), each angle is shifted by whole turns to lie closest to
    it, so that interpolating from those angles takes the short way round.
    """
    m = quaternions_to_matrices(quaternions)
    # R = Rz * Ry * Rx: row 2 is (-sin y, cos y sin x, cos y cos x).
    y = np.arcsin(np.clip(-m[:, 2, 0], -1.0, 1.0))
    x = np.arctan2(m[:, 2, 1], m[:, 2, 2])
    z = np.arctan2(m[:, 1, 0], m[:, 0, 0])
    eulers = np.column_stack([x, y, z])
    if compatible_with is not None:
        reference = np.asarray(compatible_with, dtype=np.float64).reshape(-1, 3)
        eulers += 2 * np.pi * np.round((reference - eulers) / (2 * np.pi))
    return eulers


def matrices_to_quaternions(matrices):
    """Unit quaternions (N, 4), w >= 0, of the rotation parts of (N, 3, 3) or (N, 4, 4) matrices.

    Scale is divided out of the columns first (Shepperd's method, stable for all angles).
    """
    m = np.asarray(matrices, dtype=np.float64)[..., :3, :3]
    shape = m.shape[:-2]
    m = m.reshape(-1, 3, 3)
    m = m / np.maximum(np.linalg.norm(m, axis=1, keepdims=True), 1e-12)
    trace = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    diagonal = np.stack([m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    q = np.empty((len(m), 4))
    case = np.where(trace > diagonal.max(axis=1), 3, diagonal.argmax(axis=1))
    # Largest of w, x, y, z is computed from the diagonal, the others from off-diagonals.
    i = case == 3
    s = np.sqrt(np.maximum(1.0 + trace[i], 1e-12)) * 2
    q[i] = np.column_stack(
        [0.25 * s, (m[i, 2, 1] - m[i, 1, 2]) / s, (m[i, 0, 2] - m[i, 2, 0]) / s,
         (m[i, 1, 0] - m[i, 0, 1]) / s]
    )  # fmt: skip
    i = case == 0
    s = np.sqrt(np.maximum(1.0 + m[i, 0, 0] - m[i, 1, 1] - m[i, 2, 2], 1e-12)) * 2
    q[i] = np.column_stack(
        [(m[i, 2, 1] - m[i, 1, 2]) / s, 0.25 * s, (m[i, 0, 1] + m[i, 1, 0]) / s,
         (m[i, 0, 2] + m[i, 2, 0]) / s]
    )  # fmt: skip
    i = case == 1
    s = np.sqrt(np.maximum(1.0 + m[i, 1, 1] - m[i, 0, 0] - m[i, 2, 2], 1e-12)) * 2
    q[i] = np.column_stack(
        [(m[i, 0, 2] - m[i, 2, 0]) / s, (m[i, 0, 1] + m[i, 1, 0]) / s, 0.25 * s,
         (m[i, 1, 2] + m[i, 2, 1]) / s]
    )  # fmt: skip
    i = case == 2
    s = np.sqrt(np.maximum(1.0 + m[i, 2, 2] - m[i, 0, 0] - m[i, 1, 1], 1e-12)) * 2
    q[i] = np.column_stack(
        [(m[i, 1, 0] - m[i, 0, 1]) / s, (m[i, 0, 2] + m[i, 2, 0]) / s,
         (m[i, 1, 2] + m[i, 2, 1]) / s, 0.25 * s]
    )  # fmt: skip
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q *= np.where(q[:, :1] < 0.0, -1.0, 1.0)
    return q.reshape(*shape, 4)
