"""Launch velocities and spins for a blast, and the rotation maths the hand-off needs.

bpy-free and vectorized over all fragments. The default is a *self-similar* expansion:
each fragment's velocity is proportional to its offset from the blast centre,
``v = speed * (x - c) / d_ref`` with ``d_ref`` the largest distance from the centre, so
the outermost fragment flies at ``speed``. Neighbours then separate at once instead of
overtaking each other (BLENDER_NOTES: packed fragments shot along rays with unrelated
speeds interpenetrate in the first frame and lose most of their speed to depenetration).

Quaternions are ``(w, x, y, z)`` like Blender's.
"""

import numpy as np

# Distance share below which a decaying profile (falloff > 0.5) stops growing: keeps the
# fragments next to the centre from getting unbounded speeds.
_MIN_DISTANCE_SHARE = 0.25


def speed_profile(distance_share, falloff):
    """Speed factor at ``distance / d_ref``: 0 self-similar (linear), 0.5 uniform, 1 inverse.

    The factor is ``share ** (1 - 2 * falloff)``; for falloff above 0.5 the share is clipped
    at 0.25 so the factor stays at most 4.
    """
    share = np.asarray(distance_share, dtype=np.float64)
    exponent = 1.0 - 2.0 * float(falloff)
    if exponent < 0.0:
        share = np.maximum(share, _MIN_DISTANCE_SHARE)
    with np.errstate(divide="ignore"):
        return np.where(share > 0.0, share**exponent, 0.0 if exponent > 0.0 else 1.0)


def random_unit_vectors(rng, count):
    vectors = rng.normal(size=(count, 3))
    norms = np.linalg.norm(vectors, axis=1, keepdims=True)
    return vectors / np.maximum(norms, 1e-12)


def launch_velocities(
    positions,
    center,
    *,
    speed,
    falloff=0.0,
    randomness=0.0,
    up_bias=0.0,
    seed=0,
    reference_distance=None,
):
    """Velocities (N, 3) in m/s for fragments at ``positions`` (N, 3) blasted from ``center``.

    ``randomness`` adds to each velocity a random vector, uniform in a ball whose radius is
    that share of the fragment's own radial speed (self-similar noise: small near the
    centre, where neighbours are slow). ``up_bias * speed`` is added along +Z for all, which
    shifts the whole burst and so never makes neighbours collide.
    """
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    center = np.asarray(center, dtype=np.float64).reshape(3)
    rng = np.random.default_rng(seed)
    count = len(positions)
    offsets = positions - center
    distances = np.linalg.norm(offsets, axis=1)
    if reference_distance is None:
        reference_distance = float(distances.max()) if count else 0.0
    if reference_distance <= 0.0:
        reference_distance = 1.0
    # A fragment exactly at the centre gets a random direction (seeded, so reproducible).
    fallback = random_unit_vectors(rng, count)
    directions = np.where(
        distances[:, None] > 1e-9, offsets / np.maximum(distances, 1e-9)[:, None], fallback
    )
    radial_speed = speed * speed_profile(distances / reference_distance, falloff)
    velocities = directions * radial_speed[:, None]
    if randomness > 0.0:
        in_ball = random_unit_vectors(rng, count) * rng.random(count)[:, None] ** (1.0 / 3.0)
        velocities += in_ball * (randomness * radial_speed)[:, None]
    velocities[:, 2] += up_bias * speed
    return velocities


def spin_velocities(count, spin, *, seed=0):
    """Angular velocities (N, 3) in rad/s: random axes, magnitudes uniform in [0.5, 1.5] x spin."""
    # A different stream from the launch velocities so changing spin leaves them alone.
    rng = np.random.default_rng([int(seed), 1])
    axes = random_unit_vectors(rng, count)
    return axes * (spin * rng.uniform(0.5, 1.5, count))[:, None]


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


def handoff_rotations(rest_quaternions, angular_velocities, fps):
    """Orientations one frame after rest for world-frame angular velocities (rad/s)."""
    step = quaternions_from_rotation_vectors(np.asarray(angular_velocities) / float(fps))
    return quaternion_multiply(step, rest_quaternions)
