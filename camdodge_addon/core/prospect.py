"""Collision prospect: which fragments can meet the camera, and how soon (METHOD.md section 1).

Every fragment flies a parabola ``P(tau) = P + V*tau + 0.5*g*tau**2`` (metres, seconds, Z-up
world) until its ground time ``tau_G``. A fragment is a *candidate* when that arc enters the
region the camera may occupy; ``tau_c`` is the earliest such time. Squaring the distance test
gives a quartic in tau per fragment; its earliest root in ``[0, tau_G]`` is found exactly and
for all fragments at once (``core.quartic``):

1. the critical points of the quartic (roots of its derivative, a cubic, in closed form)
   split the interval into pieces on which it is monotone;
2. the first piece whose end is inside the region holds the entry time, bracketed;
3. a safeguarded Newton-type iteration in that bracket polishes it to better than 1e-9 s.

Only numpy is imported. All inputs are plain arrays; nothing here knows about Blender.
"""

import numpy as np

from ..errors import CamDodgeError
from .ground import HeightField
from .quartic import earliest_entry
from .slide import slide_entry

MODES = ("SPHERE", "CONE", "PATH")

DEFAULT_HORIZON_S = 10.0
"""Prediction horizon (s) when no horizon is given and a fragment never lands."""

DEFAULT_PATH_MARGIN_RATE_MPS = 0.5
"""PATH mode: the protected radius grows by this much per second of look-ahead (m/s)."""

ZERO_GRAVITY_MPS2 = 1e-9
"""Gravity shorter than this (m/s^2) is treated as zero: straight-line flight."""


# --------------------------------------------------------------------------- validation


def _finite_array(name, value, shape_tail=None, *, n=None):
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise CamDodgeError(f"{name} must be numeric, got {type(value).__name__}") from exc
    if shape_tail is not None:
        expected = ((n,) if n is not None else (None,)) + shape_tail
        ok = array.ndim == len(expected) and all(
            e is None or a == e for a, e in zip(array.shape, expected, strict=True)
        )
        if not ok:
            shown = tuple("N" if e is None else e for e in expected)
            raise CamDodgeError(f"{name} must have shape {shown}, got {array.shape}")
    if not np.isfinite(array).all():
        raise CamDodgeError(f"{name} contains NaN or infinite values")
    return array


def _finite_scalar(name, value, *, minimum=None):
    try:
        number = float(value)
    except (TypeError, ValueError) as exc:
        raise CamDodgeError(f"{name} must be a number, got {value!r}") from exc
    if not np.isfinite(number):
        raise CamDodgeError(f"{name} must be finite, got {number}")
    if minimum is not None and number < minimum:
        raise CamDodgeError(f"{name} must be >= {minimum}, got {number}")
    return number


def _check_vec3(name, value):
    array = _finite_array(name, value)
    if array.shape != (3,):
        raise CamDodgeError(f"{name} must be a 3-vector, got shape {array.shape}")
    return array


def _per_fragment(name, value, n, *, minimum=None):
    """A scalar or an (N,) array, returned as a float or an (N,) float64 array."""
    array = _finite_array(name, value)
    if array.ndim == 0:
        number = float(array)
        if minimum is not None and number < minimum:
            raise CamDodgeError(f"{name} must be >= {minimum}, got {number}")
        return number
    if array.shape != (n,):
        raise CamDodgeError(f"{name} must be a scalar or have shape ({n},), got {array.shape}")
    if minimum is not None and (array < minimum).any():
        raise CamDodgeError(f"{name} must be >= {minimum} everywhere")
    return array


def _slide_decelerations(value, n):
    """(N,) friction decelerations, >= 0; inf allowed (a fragment that stops on landing)."""
    array = np.broadcast_to(np.asarray(value, dtype=np.float64), (n,))
    if np.isnan(array).any() or (array < 0.0).any():
        raise CamDodgeError("slide_deceleration must be >= 0 (inf: no slide), without NaN")
    return array


def _camera_path(camera_path, camera_position):
    """Validated (times (K,), positions (K,3)), with the current camera prepended at tau=0
    when the path starts in the future."""
    if camera_path is None:
        raise CamDodgeError("mode 'PATH' needs camera_path=(times_s (M,), positions (M,3))")
    try:
        times, points = camera_path
    except (TypeError, ValueError) as exc:
        raise CamDodgeError("camera_path must be a pair (times_s (M,), positions (M,3))") from exc
    times = _finite_array("camera_path times", times, ())
    times = times.reshape(-1) if times.ndim == 0 else times
    if times.ndim != 1 or times.size == 0:
        raise CamDodgeError(
            f"camera_path times must have shape (M,) with M >= 1, got {times.shape}"
        )
    points = _finite_array("camera_path positions", points, (3,), n=times.size)
    if times.size > 1 and not (np.diff(times) > 0).all():
        raise CamDodgeError("camera_path times must be strictly increasing")
    if times[0] > 0.0:
        times = np.concatenate(([0.0], times))
        points = np.concatenate((camera_position[None, :], points))
    return times, points


# --------------------------------------------------------------------------- ground time


def ground_time(positions, velocities, *, gravity, ground_z, fragment_radius=0.0, horizon=None):
    """Seconds until each fragment's lowest point reaches the ground plane ``z = ground_z``.

    positions (N,3) m, velocities (N,3) m/s, gravity (3,) m/s^2 (only its Z component moves a
    fragment toward a Z-up ground), ground_z m, fragment_radius m (scalar or (N,)): the lowest
    point is the centre's z minus the radius. A fragment already at or below the ground gets 0.
    A fragment that never lands (zero or upward gravity, rising for ever) gets the horizon;
    ``horizon=None`` means ``DEFAULT_HORIZON_S`` for those, and no cap for the others. With a
    horizon given the result is ``min(landing, horizon)``. Returns (N,) float64 seconds.
    ``ground_z`` may be the shot's colliders as a ``core.ground.HeightField`` (its exact
    landing time, at most the horizon).
    """
    positions = np.asarray(positions, dtype=np.float64)
    velocities = np.asarray(velocities, dtype=np.float64)
    if isinstance(ground_z, HeightField):
        until = DEFAULT_HORIZON_S if horizon is None else horizon
        return ground_z.landing_time(positions, velocities, gravity, fragment_radius, until)
    gz = float(np.asarray(gravity, dtype=np.float64)[2])
    return _ground_time(
        np.ascontiguousarray(positions[:, 2]),
        np.ascontiguousarray(velocities[:, 2]),
        gz,
        ground_z,
        fragment_radius,
        horizon,
    )


def _ground_time(z, vz, gz, ground_z, fragment_radius, horizon):
    if abs(gz) < ZERO_GRAVITY_MPS2:
        gz = 0.0
    height = z - (fragment_radius + ground_z)
    # 0.5*gz*t^2 + vz*t + height = 0: the first positive root.
    with np.errstate(invalid="ignore", divide="ignore"):
        if gz < 0.0:  # the usual case: exactly one positive root for height > 0
            disc = vz * vz
            disc -= (2.0 * gz) * height
            landing = np.sqrt(disc)
            landing += vz
            landing *= 1.0 / -gz
        else:  # zero or upward gravity: lands only when falling fast enough
            disc = vz * vz - (2.0 * gz) * height
            landing = (2.0 * height) / (np.sqrt(np.maximum(disc, 0.0)) - vz)
            landing[(vz >= 0.0) | (disc < 0.0)] = np.inf
    landing[height <= 0.0] = 0.0
    cap = DEFAULT_HORIZON_S if horizon is None else float(horizon)
    if horizon is None:
        if gz >= 0.0:
            landing[np.isinf(landing)] = cap
        return landing
    return np.minimum(landing, cap)


# --------------------------------------------------------------------------- public API


def collision_prospect(
    positions,
    velocities,
    camera_position,
    *,
    camera_speed,
    gravity,
    ground_z,
    safety_radius,
    fragment_radius=0.0,
    fragment_extent=0.0,
    mode="SPHERE",
    horizon=None,
    camera_path=None,
    path_margin_rate=None,
    window=None,
    slide_deceleration=None,
):
    """Which fragments can meet the camera before they land, and when.

    Arguments (SI units, Z-up world):
        positions, velocities: (N,3) fragment centres (m) and velocities (m/s) at this step.
        camera_position: (3,) camera location now (m).
        camera_speed: camera top speed V_cam (m/s, >= 0); unused in PATH mode.
        gravity: (3,) gravity vector (m/s^2), any direction.
        ground_z: ground plane height (m), or the shot's colliders as a
            ``core.ground.HeightField``. Ground time uses each fragment's lowest point.
        safety_radius: camera protection radius r_safe (m): camera body + near clip distance.
        fragment_radius: fragment bounding radius (m), scalar or (N,); added to safety_radius.
        fragment_extent: how far the fragment reaches below its centre in its current
            orientation (m, scalar or (N,), ``core.extent.lowest_depths``): its lowest point
            lands. 0 (the default) lands the centre, the longest flight; never pass the
            bounding radius, with which debris flying low would look landed already.
        mode: "SPHERE" (paper: |P(tau)-C| <= V_cam*tau_G + r), "CONE" (|P(tau)-C| <= V_cam*tau
            + r) or "PATH" (|P(tau)-C(tau)| <= r + path_margin_rate*tau along camera_path),
            with r = safety_radius + fragment_radius, tau in [0, tau_G].
        horizon: look no further than this many seconds (tau_G = min(landing, horizon));
            None: landing time, or DEFAULT_HORIZON_S for fragments that never land.
        camera_path: PATH mode only, (times_s (M,), positions (M,3)): future camera samples,
            times in seconds relative to now, strictly increasing; linear in between, held
            before the first and after the last sample. A path starting after now gets the
            current camera_position prepended at tau = 0.
        path_margin_rate: PATH margin growth (m/s); None = DEFAULT_PATH_MARGIN_RATE_MPS.
        window: (start_s, end_s) or None: the camera counts only from start to end seconds
            from now (a camera cut, ``core.cuts``); ``camera_position`` is then where it is
            at ``start``, and the CONE and SPHERE reach grows from there, V_cam*(tau-start).
        slide_deceleration: (N,) or scalar m/s^2, or None: after landing a fragment slides on
            in a straight line, slowed by this friction, and may still meet the camera
            (``core.slide``; the reach grows as the CONE's over the slide, PATH follows the
            path). None: a landed fragment is harmless.

    Returns (candidate, tau_c): (N,) bool and (N,) float64 seconds from now, the earliest
    entry time (0 for a fragment already inside, +inf for non-candidates).
    Raises CamDodgeError (a ValueError) for NaN/inf input, bad shapes, or an unknown mode.
    """
    positions = _finite_array("positions", positions, (3,))
    n = positions.shape[0]
    return checked_prospect(
        positions,
        _finite_array("velocities", velocities, (3,), n=n),
        camera_position,
        camera_speed=camera_speed,
        gravity=gravity,
        ground_z=ground_z,
        safety_radius=safety_radius,
        fragment_radius=_per_fragment("fragment_radius", fragment_radius, n, minimum=0.0),
        fragment_extent=_per_fragment("fragment_extent", fragment_extent, n),
        mode=mode,
        horizon=horizon,
        camera_path=camera_path,
        path_margin_rate=path_margin_rate,
        window=window,
        slide_deceleration=slide_deceleration,
    )


def checked_prospect(
    positions,
    velocities,
    camera_position,
    *,
    camera_speed,
    gravity,
    ground_z,
    safety_radius,
    fragment_radius,
    fragment_extent,
    mode="SPHERE",
    horizon=None,
    camera_path=None,
    path_margin_rate=None,
    window=None,
    slide_deceleration=None,
):
    """``collision_prospect`` for per-fragment arguments already checked: ``positions`` and
    ``velocities`` finite float64 (N,3), ``fragment_radius`` (>= 0) and ``fragment_extent``
    floats or finite float64 (N,). ``ProspectTracker.update`` checks them once a control
    step (a frame handler's cost is its count of numpy calls); the rest is checked here."""
    if mode not in MODES:
        raise CamDodgeError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    n = positions.shape[0]
    camera_position = _check_vec3("camera_position", camera_position)
    gravity = _check_vec3("gravity", gravity)
    field = ground_z if isinstance(ground_z, HeightField) else None
    if field is None:
        ground_z = _finite_scalar("ground_z", ground_z)
    safety_radius = _finite_scalar("safety_radius", safety_radius, minimum=0.0)
    if mode != "PATH":
        camera_speed = _finite_scalar("camera_speed", camera_speed, minimum=0.0)
    if horizon is not None:
        horizon = _finite_scalar("horizon", horizon, minimum=0.0)
    if mode == "PATH":
        path_times, path_points = _camera_path(camera_path, camera_position)
        margin = DEFAULT_PATH_MARGIN_RATE_MPS if path_margin_rate is None else path_margin_rate
        margin = _finite_scalar("path_margin_rate", margin, minimum=0.0)
    start, end = 0.0, np.inf
    if window is not None:
        start, end = (_finite_scalar("window start", window[0], minimum=0.0),
                      float(window[1]))  # fmt: skip
        if not end >= start:
            raise CamDodgeError(f"window must be (start, end) with end >= start, got {window}")
    if np.linalg.norm(gravity) < ZERO_GRAVITY_MPS2:
        gravity = np.zeros(3)

    # Component rows (3, N): arithmetic on contiguous rows is much faster than on (N,3) columns.
    position_t = np.ascontiguousarray(positions.T)
    velocity_t = np.ascontiguousarray(velocities.T)
    radius = safety_radius + fragment_radius

    def radius_rows(rows):
        return radius if np.isscalar(radius) else radius[rows]

    def entry(rows, tau_ground):
        sub_radius = radius if np.isscalar(radius) or rows is None else radius[rows]
        if rows is None:
            rows = slice(None)
        tau_end = np.minimum(tau_ground, end)
        if mode == "PATH":
            return _path_prospect(positions[rows], velocities[rows], gravity, sub_radius,
                                  tau_end, path_times, path_points, margin, start)  # fmt: skip
        return _reach_prospect(
            position_t[:, rows], velocity_t[:, rows], camera_position, gravity, sub_radius,
            tau_end, camera_speed, cone=(mode == "CONE"), start=start,
        )  # fmt: skip

    if field is None:
        tau_ground = _ground_time(
            position_t[2], velocity_t[2], gravity[2], ground_z, fragment_extent, horizon
        )
        tau_c = entry(None, tau_ground)
    else:
        # A later landing only widens every region: screen with a bound, then land exactly
        # the fragments that could meet the camera before it.
        cap = DEFAULT_HORIZON_S if horizon is None else horizon
        tau_ground = field.bound_time(positions, velocities, gravity, fragment_extent, cap)
        tau_c = entry(None, tau_ground)
        rows = np.flatnonzero(np.isfinite(tau_c))
        if rows.size:
            extent = fragment_extent if np.isscalar(fragment_extent) else fragment_extent[rows]
            landing = field.landing_time(
                positions[rows], velocities[rows], gravity, extent, tau_ground[rows]
            )
            tau_c[rows] = entry(rows, landing)
            tau_ground[rows] = landing
    if slide_deceleration is not None:
        rows = np.flatnonzero(~np.isfinite(tau_c))
        if rows.size:
            if mode == "PATH":

                def camera_at(t):  # noqa: E306
                    return np.stack([np.interp(t, path_times, path_points[:, k]) for k in range(3)],
                                    axis=-1)  # fmt: skip

                growth = margin
            else:

                def camera_at(t):  # noqa: E306
                    return camera_position

                growth = camera_speed
            tau_c[rows] = slide_entry(
                positions[rows], velocities[rows], gravity, tau_ground[rows],
                DEFAULT_HORIZON_S if horizon is None else horizon, camera_at,
                lambda t: growth * np.maximum(t - start, 0.0), radius_rows(rows),
                _slide_decelerations(slide_deceleration, n)[rows],
                window=(start, end),
            )  # fmt: skip
    return np.isfinite(tau_c), tau_c


def _reach_prospect(
    position_t, velocity_t, camera, gravity, radius, tau_ground, speed, cone, start=0.0
):
    """tau_c for the SPHERE or CONE reach region of a camera at ``camera`` (rows (3, N) in),
    searched over [start, tau_ground]; the reach grows from ``start``."""
    offset_t = position_t - camera[:, None]
    # einsum over contiguous component rows: the fastest dot products numpy offers here.
    a0 = np.einsum("ij,ij->j", offset_t, offset_t)  # |D|^2, becomes a0 below
    a2 = np.einsum("ij,ij->j", velocity_t, velocity_t)  # |V|^2, becomes a2
    a1 = np.einsum("ij,ij->j", offset_t, velocity_t)  # D.V, becomes a1
    a3 = np.einsum("i,ij->j", gravity, velocity_t)  # einsum, not BLAS: no thread start-up
    a2 += np.einsum("i,ij->j", gravity, offset_t)
    a4 = 0.25 * float(gravity @ gravity)
    if cone:
        # (V (tau - start) + r)^2 = (V tau + r')^2 with r' = r - V start; V tau + r' stays
        # positive over the window, so the squared test is exact.
        radius = radius - speed * start
        a2 -= speed * speed
        a1 -= speed * radius
        a0 -= radius * radius
    else:
        a0 -= (speed * (tau_ground - start) + radius) ** 2
    a1 *= 2.0
    return earliest_entry(a4, a3, a2, a1, a0, start, tau_ground)


def _path_prospect(
    positions, velocities, gravity, radius, tau_ground, times, points, margin, start=0.0
):
    """tau_c against a piecewise-linear camera path: one quartic per fragment and segment."""
    n = positions.shape[0]
    # Segment j covers [times[j], times[j+1]] (the last one holds its point for ever).
    seg_start = times
    seg_end = np.append(times[1:], np.inf)
    seg_velocity = np.zeros_like(points)
    if times.size > 1:
        seg_velocity[:-1] = np.diff(points, axis=0) / np.diff(times)[:, None]
    # Relative position P + V tau + g tau^2/2 - (C_j + W_j (tau - t_j)) = D + U tau + g tau^2/2.
    seg_anchor = points - seg_velocity * seg_start[:, None]  # C_j - W_j t_j
    offset = positions[:, None, :] - seg_anchor[None, :, :]  # (N, S, 3)
    rel_velocity = velocities[:, None, :] - seg_velocity[None, :, :]
    radius = np.broadcast_to(radius, (n,))[:, None]
    lo = np.broadcast_to(np.maximum(seg_start, start)[None, :], offset.shape[:2])
    hi = np.minimum(seg_end[None, :], tau_ground[:, None])
    dd = np.einsum("nsk,nsk->ns", offset, offset)
    uu = np.einsum("nsk,nsk->ns", rel_velocity, rel_velocity)
    du = np.einsum("nsk,nsk->ns", offset, rel_velocity)
    a4 = 0.25 * float(gravity @ gravity)
    a3 = rel_velocity @ gravity
    a2 = uu + offset @ gravity - margin * margin
    a1 = 2.0 * (du - margin * radius)
    a0 = dd - radius * radius
    shape = dd.shape
    flat = [
        np.ascontiguousarray(np.broadcast_to(a, shape)).ravel() for a in (a3, a2, a1, a0, lo, hi)
    ]
    tau = earliest_entry(a4, *flat).reshape(shape)
    return tau.min(axis=1) if shape[1] else np.full(n, np.inf)
