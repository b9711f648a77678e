"""Which frame edge a fragment's predicted flight leaves the frame by, and when.

The exit mix (``exit_shares``) asks for shares of the steered debris leaving through each
edge, as ``core.frame_exits.exit_edges`` counts them in the baked shot: the first move from
inside the visible frustum (the frame's pyramid, or box, beyond the near clip) to outside
it, named by the face crossed first. Here the same along the predicted free flight
``P + V t + g t^2 / 2`` from now until it lands or the horizon, against the camera as it is
now (a moving camera's next steps predict again). Only numpy is imported.
"""

import numpy as np

from .camera import project_to_frame

EXIT_SAMPLES = 48
EXIT_NONE = -1  # does not leave the frame by an edge before it lands (or never in it)
EXIT_NEAR = 4  # leaves past the near clip inside the frame (toward or past the lens)


def predicted_exits(points, velocities, gravity, camera, until, samples=EXIT_SAMPLES, track=None):
    """(edge (R,) int8, seconds (R,)) of each arc's first exit from the frame: 0 right,
    1 left, 2 top, 3 bottom, EXIT_NEAR, or EXIT_NONE (seconds inf) when it stays in the
    frame (or never is in it) until ``until`` (R,) s, its landing or the horizon.

    ``points``, ``velocities`` (R,3), ``gravity`` (3,), ``camera`` a CameraModel. Sampled
    at ``samples`` times; the face crossed is the one the segment from the last sample
    inside to the first outside crosses first (``frustum_planes``), as ``core.metrics.
    exit_edges`` names a baked shot's exits. ``track``: the
    camera's known way on, (times (K,) s from now, positions (K,3)), or None (it holds
    still): it moves along it, its orientation kept (a dolly in, a truck)."""
    points = np.asarray(points, dtype=np.float64)
    count = len(points)
    if not count:
        return np.zeros(0, dtype=np.int8), np.zeros(0)
    until = np.broadcast_to(np.asarray(until, dtype=np.float64), (count,))
    t = until[:, None] * np.linspace(0.0, 1.0, samples)[None, :]  # (R, S)
    arcs = points[:, None] + velocities[:, None] * t[..., None] + 0.5 * gravity * t[..., None] ** 2
    if track is not None and len(track[0]) > 1:
        times, where = (np.asarray(v, dtype=np.float64) for v in track)
        moved = np.stack([np.interp(t, times, where[:, k]) - where[0, k] for k in range(3)], -1)
        arcs = arcs - moved
    planes = frustum_planes(arcs.reshape(-1, 3), camera).reshape(count, samples, 5)
    inside = (planes <= 0.0).all(axis=2)
    leaving = inside[:, :-1] & ~inside[:, 1:]
    left = leaving.any(axis=1)
    step = np.argmax(leaving, axis=1) + 1  # the first sample outside
    rows = np.arange(count)
    before, after = planes[rows, step - 1], planes[rows, step]
    with np.errstate(divide="ignore", invalid="ignore"):
        along = np.where(after > 0.0, np.clip(-before / (after - before), 0.0, 1.0), np.inf)
    edge = np.where(left, np.argmin(along, axis=1), EXIT_NONE).astype(np.int8)
    return edge, np.where(left, t[rows, step], np.inf)


def frustum_planes(points, camera):
    """(R,5) the visible frustum's plane values at ``points`` (R,3), <= 0 inside: right,
    left, top, bottom (the frame's x and y past +-1, times the depth in perspective), near
    (the clip distance less the depth); each linear in the point, as ``core.metrics``'s, so
    the face a segment crosses first is the one whose value turns positive soonest."""
    x, y, depth = project_to_frame(points, camera)
    scale = np.ones_like(depth) if camera.type == "ORTHO" else depth
    clip = max(float(camera.clip_start), 0.0)
    return np.stack(
        ((x - 1.0) * scale, (-x - 1.0) * scale, (y - 1.0) * scale, (-y - 1.0) * scale,
         clip - depth), axis=1,
    )  # fmt: skip
