"""Launch velocities and spins for a blast, and the hand-off's first-frame rotation.

bpy-free and vectorized over all fragments. The default is a *self-similar* expansion:
each fragment's velocity is proportional to its offset from the blast centre,
``v = speed * (x - c) / d_ref`` with ``d_ref`` the largest distance from the centre, so
the outermost fragment flies at ``speed``. Neighbours then separate at once instead of
overtaking each other (BLENDER_NOTES: packed fragments shot along rays with unrelated
speeds interpenetrate in the first frame and lose most of their speed to depenetration).

Quaternions (``core.rotations``) are ``(w, x, y, z)`` like Blender's.
"""

import numpy as np

from .rotations import quaternion_multiply, quaternions_from_rotation_vectors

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


def handoff_rotations(rest_quaternions, angular_velocities, fps):
    """Orientations one frame after rest for world-frame angular velocities (rad/s)."""
    step = quaternions_from_rotation_vectors(np.asarray(angular_velocities) / float(fps))
    return quaternion_multiply(step, rest_quaternions)
