"""After landing: debris that slides on toward the camera (METHOD.md section 1).

A fragment whose flight ends on the ground before it meets the camera is not harmless when
it lands moving fast: low debris skims over the floor, and a camera a few decimetres above
the floor is hit by what slides. From its landing, a fragment is taken to slide in a
straight line, slowed by Coulomb friction ``deceleration`` (m/s^2) until it stops:

    P(t) = P_L + u (s t - a t^2 / 2),  0 <= t <= s / a,  at rest after,

with P_L and s u the landing position and horizontal velocity. Walls, bounces and rolling
are not modelled. The path is tested at samples no farther apart than a quarter of the
protected radius, and the entry time is the sample before the first one inside (early: the
safe side). numpy only, vectorized over fragments and samples.
"""

import numpy as np

#: Slower than this at landing (m/s): it stops where it lands.
MIN_SLIDE_SPEED_MPS = 0.05
#: Samples along a slide, at most.
MAX_SAMPLES = 64


def slide_samples(positions, velocities, gravity, tau_ground, horizon, deceleration, spacing,
                  near=None):  # fmt: skip
    """Points along each fragment's slide: (rows (R,), points (R,T,3), when (R,T) s from
    now), for the fragments that land before ``horizon`` and slide.

    ``spacing`` (N,) m: samples no farther apart along a slide; ``near(rows (R,), start
    (R,3), direction (R,2), distance (R,))`` -> (R,) bool, or None: a screen of the straight
    tracks worth sampling (the rest are dropped). The other arguments as ``slide_entry``'s.
    """
    n = len(positions)
    empty = np.zeros(0, dtype=np.intp), np.zeros((0, 2, 3)), np.zeros((0, 2))
    land = np.asarray(tau_ground, dtype=np.float64)
    lead = land[:, None]
    landing = positions + velocities * lead + 0.5 * np.asarray(gravity) * lead**2
    glide = velocities[:, :2] + np.asarray(gravity)[:2] * lead
    speed = np.linalg.norm(glide, axis=1)
    decel_all = np.broadcast_to(np.asarray(deceleration, dtype=np.float64), (n,))
    rows = np.flatnonzero((speed > MIN_SLIDE_SPEED_MPS) & (land < horizon) & np.isfinite(decel_all))
    if not rows.size:
        return empty
    speed, decel = speed[rows], decel_all[rows]
    direction = glide[rows] / speed[:, None]
    with np.errstate(divide="ignore"):
        stop = np.where(decel > 0.0, speed / decel, np.inf)
    length = np.minimum(stop, horizon - land[rows])  # seconds of slide to test
    distance = speed * length - 0.5 * decel * length**2
    if near is not None:
        keep = near(rows, landing[rows], direction, distance)
        if not keep.any():
            return empty
        rows, speed, decel, direction = rows[keep], speed[keep], decel[keep], direction[keep]
        length, distance = length[keep], distance[keep]
    spacing = np.broadcast_to(np.asarray(spacing, dtype=np.float64), (n,))[rows]
    samples = int(np.clip(np.ceil((distance / spacing).max()) + 1, 2, MAX_SAMPLES))
    t = length[:, None] * np.linspace(0.0, 1.0, samples)[None, :]  # (R,T) since landing
    travelled = speed[:, None] * t - 0.5 * decel[:, None] * t**2
    points = np.repeat(landing[rows, None, :], samples, axis=1)
    points[..., :2] += direction[:, None, :] * travelled[..., None]
    return rows, points, land[rows, None] + t


def track_distance(start, direction, distance, point):
    """(R,) how close each straight slide track (from ``start`` (R,3) along the unit
    ``direction`` (R,2) for ``distance`` (R,) m) comes to ``point`` (3,)."""
    offset = point - start
    along = np.clip(np.einsum("ij,ij->i", offset[:, :2], direction), 0.0, distance)
    nearest = start.copy()
    nearest[:, :2] += direction * along[:, None]
    return np.linalg.norm(point - nearest, axis=1)


def first_entry(count, rows, inside, when):
    """(count,) the time of the sample before each row's first sample ``inside`` (R,T)
    (early: the safe side), inf for rows never inside and for the others."""
    entry = np.full(count, np.inf)
    hit = inside.any(axis=1)
    before = np.maximum(np.argmax(inside, axis=1) - 1, 0)
    entry[rows[hit]] = when[hit, before[hit]]
    return entry


def slide_entry(
    positions, velocities, gravity, tau_ground, horizon, camera_at, reach, radius, deceleration,
    window=(0.0, np.inf),
):  # fmt: skip
    """(N,) seconds from now to entering the camera's region while sliding, inf for none.

    ``positions``/``velocities`` (N,3) now; ``tau_ground`` (N,) s to landing; ``horizon``
    (s): no later than this; ``camera_at(t)`` -> (T,3) or (3,) where the camera is at times
    ``t`` (T,) s; ``reach(t)`` -> (T,) m the region's growth at t (its camera-speed term);
    ``radius`` (N,) m the protected radius plus the fragment's; ``deceleration`` (N,)
    m/s^2 the friction's (0: slides on to the horizon, inf: stops where it lands);
    ``window`` (start, end) s: the camera counts only then (a camera cut).
    """
    n = len(positions)
    radius = np.broadcast_to(np.asarray(radius, dtype=np.float64), (n,))
    # Screen: only a slide whose straight track passes within the largest reach of any
    # place the camera is at over it is sampled (most debris slides nowhere near).
    ends = np.linspace(0.0, horizon, 17)
    spots = np.asarray(camera_at(ends), dtype=np.float64).reshape(-1, 3)
    sweep = float(np.max(reach(ends))) + np.max(np.linalg.norm(spots - spots[0], axis=1))

    def near(rows, start, direction, distance):
        return track_distance(start, direction, distance, spots[0]) <= radius[rows] + sweep

    rows, points, when = slide_samples(
        positions, velocities, gravity, tau_ground, horizon, deceleration, 0.25 * radius, near
    )
    if not rows.size:
        return np.full(n, np.inf)
    samples = points.shape[1]
    cameras = np.asarray(camera_at(when.ravel()), dtype=np.float64).reshape(-1, 3)
    cameras = np.broadcast_to(cameras.reshape(-1, samples, 3) if len(cameras) > 1 else cameras,
                              points.shape)  # fmt: skip
    gap = np.linalg.norm(points - cameras, axis=2)
    limit = radius[rows, None] + np.asarray(reach(when.ravel())).reshape(when.shape)
    inside = (gap <= limit) & (when >= window[0]) & (when <= window[1])
    return first_entry(n, rows, inside, when)
