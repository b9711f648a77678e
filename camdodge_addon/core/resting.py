"""Debris at rest in a moving camera's way (METHOD.md section 1).

A fragment at rest on the ground is harmless to a camera that holds still, and the
prediction drops it for good (``ControlStep.grounded``). A camera whose known path comes
within the protected radius of it later drives into it: such a fragment is a candidate from
the time its rest point is first in that path's way, and it is pushed aside over the floor,
its friction overcome, before the camera gets there. The path is the camera's own keys,
which the steered pass knows; live mode, which does not know the camera's future, takes the
camera on as it moves now (``stages.controller``). Only numpy is imported.
"""

import numpy as np


def rest_prospect(points, radius, times, path, joined=None):
    """(tau_c (R,), miss (R,)): seconds from now until the camera's path first comes
    within ``radius`` (R,) m of each point at rest ``points`` (R,3), inf for none (0 for a
    point inside now), and the closest it comes (m; inf for points outside the reach of the
    path's bounding box, not measured).

    ``times`` (K,) s from now, ascending, and ``path`` (K,3) the camera's positions then,
    linear in between and held after the last; ``joined`` (K-1,) bool: whether the camera
    moves on from sample j to j+1 (False at a camera cut: the one of sample j holds until
    the next one is active), None for all.
    """
    points = np.asarray(points, dtype=np.float64)
    radius = np.broadcast_to(np.asarray(radius, dtype=np.float64), (len(points),))
    times = np.asarray(times, dtype=np.float64)
    path = np.asarray(path, dtype=np.float64)
    tau_c = np.full(len(points), np.inf)
    miss = np.full(len(points), np.inf)
    if not len(points) or not len(path):
        return tau_c, miss
    # Screen: only points within reach of the path's bounding box can be met.
    reach = float(radius.max())
    near = ((points >= path.min(axis=0) - reach) & (points <= path.max(axis=0) + reach)).all(1)
    rows = np.flatnonzero(near)
    if not rows.size:
        return tau_c, miss
    # Segment j: C_j + W_j s for s in [0, span_j]; the last sample held for ever after.
    span = np.append(np.diff(times), np.inf)
    velocity = np.zeros_like(path)
    if len(path) > 1:
        moving = np.ones(len(path) - 1, dtype=bool) if joined is None else np.asarray(joined)
        velocity[:-1] = np.where(moving[:, None], np.diff(path, axis=0) / span[:-1, None], 0.0)
    offset = points[rows, None, :] - path[None, :, :]  # (R,K,3)
    r2 = radius[rows, None] ** 2
    a = np.einsum("kj,kj->k", velocity, velocity)[None, :]
    b = -2.0 * np.einsum("rkj,kj->rk", offset, velocity)
    c = np.einsum("rkj,rkj->rk", offset, offset) - r2
    with np.errstate(divide="ignore", invalid="ignore"):
        closest = np.where(a > 0.0, np.clip(-b / (2.0 * a), 0.0, span[None, :]), 0.0)
        gap2 = c + r2 + (b + a * closest) * closest
        disc = b * b - 4.0 * a * c
        first = (-b - np.sqrt(disc)) / (2.0 * a)
    enters = (a > 0.0) & (disc >= 0.0) & (first >= 0.0) & (first <= span[None, :])
    entry = np.where(c <= 0.0, 0.0, np.where(enters, first, np.inf)) + times[None, :]
    tau_c[rows] = entry.min(axis=1)
    miss[rows] = np.sqrt(np.maximum(gap2.min(axis=1), 0.0))
    return tau_c, miss


def rest_escape(miss, radius, tau_c, friction, min_tau):
    """(R,) the least push (m/s^2) that slides debris at rest out of the camera's way in
    time: its friction overcome, and the ``radius`` - ``miss`` metres it lacks covered from
    rest by ``tau_c`` s (at least ``min_tau``): 2 d / tau^2 on top of ``friction``."""
    lack = np.maximum(np.asarray(radius) - np.asarray(miss), 0.0)
    tau = np.maximum(np.asarray(tau_c, dtype=np.float64), min_tau)
    return np.asarray(friction) + 2.0 * lack / (tau * tau)
