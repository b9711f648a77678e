"""The near-clip box: the region a fragment must not cross, or it is drawn cut open.

Everything between the lens and the near-clip plane inside the frame is cut open. For a
perspective camera that slab is a small frustum near the lens, inside the protected sphere
for the usual clip distances; for an orthographic camera it is as wide as the frame. This
module predicts when a fragment's arc enters that slab (``clip_box_prospect``) and how hard
a sideways push would have to be to keep it out (``escape_acceleration``);
``clip_candidates`` screens a step's fragments against it (the control step, the least
push's check and the danger screening all call it).

In camera space (x right, y up, depth in front) the box is ``|x| <= half_x``,
``|y| <= half_y``, ``0 <= depth <= clip_start`` (the metrics' clip box,
``core.intrusions.clip_intrusions``), here grown by a reach ``G(tau) = radius + speed * tau``
on every side: the fragment's bounding radius and margin, and how far a camera moving at
``speed`` could have come by then. The orientation is the camera's at this step. Each side
is a quadratic inequality in tau along the fragment's parabola, so the earliest time inside
all six is 0 or one of their roots: found exactly, for all fragments at once.

Only numpy is imported.
"""

from dataclasses import dataclass

import numpy as np

from .camera import camera_axes, frame_half_extents
from .ground import HeightField
from .prospect import ground_time
from .slide import first_entry, slide_samples, track_distance

# A time is inside when every side's value is at most this (m): roots are exact to rounding.
_INSIDE_TOLERANCE_M = 1e-9


@dataclass(frozen=True)
class NearClipBox:
    """The near-clip box of one camera at one step (SI units).

    origin: (3,) camera position. axes: (3,3) rows right, up, forward (world unit vectors).
    half_x, half_y: half the frame's width and height at the clip plane (m; an orthographic
    frame's own, lens shift to its farthest edges). clip_start: the box's depth (m).
    """

    origin: np.ndarray
    axes: np.ndarray
    half_x: float
    half_y: float
    clip_start: float

    @property
    def reach(self):
        """Distance from the lens to the box's farthest corner (m)."""
        return float(np.sqrt(self.half_x**2 + self.half_y**2 + self.clip_start**2))

    def local(self, points):
        """(N,3) world points in camera space (x, y, depth)."""
        return (np.asarray(points, dtype=np.float64) - self.origin) @ self.axes.T


def near_clip_box(camera):
    """The NearClipBox of a ``core.camera.CameraModel``."""
    right, up, forward = camera_axes(camera)
    clip = max(float(camera.clip_start), 0.0)
    half_x, half_y = frame_half_extents(camera, clip)
    return NearClipBox(camera.position, np.stack((right, up, forward)), half_x, half_y, clip)


def _sides(box, offset, velocity, accel, radius, speed):
    """Coefficients (alpha, beta, gamma), each (N, 6), of the six sides' values
    ``alpha tau^2 + beta tau + gamma`` (<= 0 inside) along the arcs, in camera space."""
    half = np.array([box.half_x, box.half_y, box.clip_start])
    # Side pairs per axis: +x <= half_x, -x <= half_x; the same for y; depth <= clip and
    # -depth <= 0. Growing by G(tau) = radius + speed * tau moves every side out.
    sign = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
    axis = np.array([0, 0, 1, 1, 2, 2])
    limit = np.array([half[0], half[0], half[1], half[1], half[2], 0.0])
    radius = np.asarray(radius, dtype=np.float64).reshape(-1, 1)
    alpha = 0.5 * sign * accel[axis][None, :] * np.ones((len(offset), 1))
    beta = sign * velocity[:, axis] - speed
    gamma = sign * offset[:, axis] - limit - radius
    return alpha, beta, gamma


def _roots(alpha, beta, gamma):
    """(..., 2) real roots of alpha t^2 + beta t + gamma (NaN or inf where there are none);
    the stable form also gives a linear side's single root."""
    with np.errstate(invalid="ignore", divide="ignore"):
        disc = np.sqrt(beta * beta - 4.0 * alpha * gamma)
        q = -0.5 * (beta + np.copysign(disc, beta))
        return np.stack((q / alpha, gamma / q), axis=-1)


def clip_box_prospect(positions, velocities, box, *, gravity, tau_ground, radius, speed=0.0):
    """When each fragment's arc enters the grown near-clip box, if it does before landing.

    positions, velocities: (N,3) world (m, m/s); box: NearClipBox; gravity (3,) m/s^2;
    tau_ground: (N,) seconds until it lands (``core.prospect.ground_time``), the end of the
    look-ahead; radius: (N,) or scalar reach of each fragment (bounding radius + margin, m);
    speed: how fast the camera may move (m/s), growing the box by speed * tau.
    Returns (candidate (N,) bool, tau_c (N,) s: 0 already inside, +inf never).
    """
    offset = box.local(positions)
    velocity = np.asarray(velocities, dtype=np.float64) @ box.axes.T
    accel = box.axes @ np.asarray(gravity, dtype=np.float64)
    alpha, beta, gamma = _sides(box, offset, velocity, accel, radius, speed)
    roots = _roots(alpha, beta, gamma).reshape(len(offset), -1)  # (N, 12)
    tau_ground = np.broadcast_to(np.asarray(tau_ground, dtype=np.float64), (len(offset),))
    times = np.concatenate((np.zeros((len(offset), 1)), roots), axis=1)  # (N, 13)
    usable = np.isfinite(times) & (times >= 0.0) & (times <= tau_ground[:, None])
    times = np.where(usable, times, 0.0)
    values = alpha[:, None, :] * times[..., None] ** 2 + beta[:, None, :] * times[..., None]
    values += gamma[:, None, :]  # (N, 13, 6)
    inside = usable & (values <= _INSIDE_TOLERANCE_M).all(axis=-1)
    tau_c = np.where(inside, times, np.inf).min(axis=1)
    return np.isfinite(tau_c), tau_c


def escape_acceleration(
    positions, velocities, box, tau_c, *, gravity, radius, speed=0.0, min_tau, closed=None
):  # fmt: skip
    """(N,) the smallest constant sideways acceleration (m/s^2) that, from now, keeps each
    fragment out of the grown box when its arc would enter it: ``2 d / tau^2`` for the
    sideways distance d from its predicted entry point out past the nearest side (in the
    image plane) that is open, tau = max(tau_c, min_tau). ``closed`` (4,) bool or None:
    the sides (right, left, top, bottom) a push may not leave by (the floor in the way,
    ``core.steering.ground_blocked``; all closed counts them all). inf where tau_c is inf
    (never enters: 0 is not meant, it is not a candidate)."""
    tau_c = np.asarray(tau_c, dtype=np.float64)
    lead = np.where(np.isfinite(tau_c), tau_c, 0.0)[:, None]
    gravity = np.asarray(gravity, dtype=np.float64)
    ahead = np.asarray(positions) + np.asarray(velocities) * lead + 0.5 * gravity * lead**2
    local = box.local(ahead)
    grow = np.asarray(radius, dtype=np.float64) + speed * lead[:, 0]
    across, up = box.half_x + grow, box.half_y + grow
    x, y = local[:, 0], local[:, 1]
    sides = np.stack((across - x, across + x, up - y, up + y), axis=1)  # right, left, ...
    if closed is not None and not np.all(closed):
        sides = np.where(closed, np.inf, sides)
    distance = np.maximum(sides.min(axis=1), 0.0)
    tau = np.maximum(lead[:, 0], min_tau)
    return np.where(np.isfinite(tau_c), 2.0 * distance / tau**2, np.inf)


def clip_slide_prospect(
    positions, velocities, box, *, gravity, tau_ground, horizon, radius, deceleration, speed=0.0
):  # fmt: skip
    """When each fragment, landed, slides into the grown near-clip box (``core.slide``'s
    straight slide slowed by friction ``deceleration`` (N,) m/s^2): an orthographic slab
    down to the floor takes in what slides across the floor in front of the lens. The
    arguments as ``clip_box_prospect``'s, ``horizon`` (s) the end of the look-ahead.
    Returns (candidate (N,) bool, tau_c (N,) s: the sample before the entry, +inf never)."""
    n = len(positions)
    radius = np.broadcast_to(np.asarray(radius, dtype=np.float64), (n,))
    reach = box.reach + speed * horizon

    def near(rows, start, direction, distance):  # the track passes within the box's reach
        return track_distance(start, direction, distance, box.origin) <= radius[rows] + reach

    rows, points, when = slide_samples(
        positions, velocities, gravity, tau_ground, horizon, deceleration, 0.25 * radius, near
    )
    if not rows.size:
        return np.zeros(n, dtype=bool), np.full(n, np.inf)
    local = box.local(points.reshape(-1, 3)).reshape(points.shape)
    grow = radius[rows, None] + speed * when
    inside = (np.abs(local[..., 0]) <= box.half_x + grow) & (
        np.abs(local[..., 1]) <= box.half_y + grow
    )
    inside &= (local[..., 2] >= -grow) & (local[..., 2] <= box.clip_start + grow)
    tau_c = first_entry(n, rows, inside, when)
    return np.isfinite(tau_c), tau_c


def clip_candidates(settings, box, positions, velocities, depths, horizon, tested, fragments=None):
    """(candidate, tau_c), each (N,), for the near-clip box ``box`` (None: none at all);
    only the ``tested`` (N,) fragments are predicted, the others are not candidates.
    ``fragments`` (N,) or None: the fragment of each row (its radius and friction)."""
    count = len(positions)
    candidate = np.zeros(count, dtype=bool)
    tau_c = np.full(count, np.inf)
    idx = np.flatnonzero(np.broadcast_to(tested, (count,)))
    if box is None or not idx.size:
        return candidate, tau_c
    depths = np.broadcast_to(depths, (count,))[idx]
    of = idx if fragments is None else np.asarray(fragments)[idx]
    tau_ground = ground_time(
        positions[idx], velocities[idx], gravity=settings.gravity, ground_z=settings.ground_z,
        fragment_radius=depths, horizon=horizon,
    )  # fmt: skip
    radius = settings.radii[of] + settings.clip_margin
    candidate[idx], tau_c[idx] = clip_box_prospect(
        positions[idx], velocities[idx], box, gravity=settings.gravity, tau_ground=tau_ground,
        radius=radius, speed=settings.camera_speed,
    )  # fmt: skip
    if settings.slide_deceleration is not None and box_room_below(settings, box) < 0.0:
        # A slab down to the floor: what lands before it may slide on into it.
        rest = np.flatnonzero(~candidate[idx])
        slid, tau_slide = clip_slide_prospect(
            positions[idx[rest]], velocities[idx[rest]], box, gravity=settings.gravity,
            tau_ground=tau_ground[rest], horizon=horizon, radius=radius[rest],
            deceleration=settings.slide_deceleration[of[rest]], speed=settings.camera_speed,
        )  # fmt: skip
        candidate[idx[rest]], tau_c[idx[rest]] = slid, tau_slide
    return candidate, tau_c


def box_room_below(settings, box):
    """Metres from the NearClipBox ``box``'s lowest corner, grown by the clip margin, down
    to the ground under its lens, less the largest fragment's diameter: debris pushed out
    under the slab must pass between it and the ground, and debris sliding on the ground
    reaches that high."""
    lowest = box.origin[2] - clip_box_depth(box) - settings.clip_margin
    largest = float(np.max(settings.radii)) if np.size(settings.radii) else 0.0
    return lowest - ground_under(settings, box.origin) - 2.0 * largest


def ground_under(settings, lens):
    """The ground's height (m) under the point ``lens`` (3,), for ``settings.ground_z``."""
    ground = settings.ground_z
    if isinstance(ground, HeightField):
        lens = np.asarray(lens, dtype=float)
        ground = float(ground.support_height(lens[None], np.array([lens[2]]))[0])
    return ground


def clip_box_depth(box):
    """How far the NearClipBox ``box`` reaches below its lens (m)."""
    right_z, up_z, forward_z = box.axes[:, 2]
    return abs(right_z) * box.half_x + abs(up_z) * box.half_y - min(forward_z * box.clip_start, 0.0)
