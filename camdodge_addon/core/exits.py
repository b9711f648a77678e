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
    at ``samples`` times; the face crossed is the one whose violation is largest at the
    first sample outside, in frame units (x and y beyond +-1; the near face by depth
    before the clip plane, over the depth at the last sample inside). ``track``: the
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
    x, y, depth = (v.reshape(count, samples) for v in project_to_frame(arcs.reshape(-1, 3), camera))
    clip = max(float(camera.clip_start), 0.0)
    inside = (depth > clip) & (np.abs(x) <= 1.0) & (np.abs(y) <= 1.0)
    leaving = inside[:, :-1] & ~inside[:, 1:]
    left = leaving.any(axis=1)
    step = np.argmax(leaving, axis=1) + 1  # the first sample outside
    rows = np.arange(count)
    last_depth = np.maximum(depth[rows, step - 1], 1e-9)
    faces = np.stack(
        (x[rows, step] - 1.0, -x[rows, step] - 1.0, y[rows, step] - 1.0, -y[rows, step] - 1.0,
         (clip - depth[rows, step]) / last_depth), axis=1,
    )  # fmt: skip
    edge = np.where(left, np.argmax(faces, axis=1), EXIT_NONE).astype(np.int8)
    return edge, np.where(left, t[rows, step], np.inf)
