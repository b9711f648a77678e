"""Where debris sits in the frame and which frame edge it leaves by (the exits metric).

Camera space and the conventions are those of ``metrics``. ``exit_edges`` follows each
steered fragment from its steer start to the frame it leaves the visible frustum, and
names the edge (or the near plane, a failure); ``nearest_edge`` is the steering's rule.
"""

import numpy as np

from ..errors import CamDodgeError
from .camera import camera_space as _camera_space
from .metric_inputs import _cam_matrices, _first_frame, _geometry, _mask, _positions
from .steering import edges_into_ground
from .steering import nearest_edge as _steering_edge

EDGE_RIGHT = 0
EDGE_LEFT = 1
EDGE_TOP = 2
EDGE_BOTTOM = 3
#: Left the visible frustum through its near face: passed the near-clip plane (and so the
#: camera plane) while inside the frame. A failure, not an exit.
EXIT_NEAR = 4
#: Steered, and still inside the frame at the last frame.
EXIT_STAYED = -1
#: Not steered: no exit is recorded.
EXIT_NOT_STEERED = -2
#: Steered, but never inside the visible frustum from its steer start to the end.
EXIT_NEVER_IN_FRAME = -3

EXIT_NAMES = {
    EDGE_RIGHT: "right",
    EDGE_LEFT: "left",
    EDGE_TOP: "top",
    EDGE_BOTTOM: "bottom",
    EXIT_NEAR: "near",
    EXIT_STAYED: "stayed",
    EXIT_NEVER_IN_FRAME: "never_in_frame",
}


def camera_space(positions, cam_matrices):
    """World positions (F, N, 3) to camera space (F, N, 3) as (x right, y up, depth)."""
    positions = _positions(positions)
    matrices = _cam_matrices(cam_matrices, positions.shape[0])
    return _camera_space(positions, matrices)


def frame_coordinates(positions, cam_matrices, frame_geometry):
    """Normalized frame coordinates: (x, y, depth), each (F, N).

    x and y are in [-1, 1] inside the frame (right and top edges at +1). For a perspective
    camera, points on or behind the camera plane (depth <= 0) get NaN x and y.
    """
    positions = _positions(positions)
    frames = positions.shape[0]
    matrices = _cam_matrices(cam_matrices, frames)
    half_width, half_height, _ = _geometry(frame_geometry, frames)
    local = _camera_space(positions, matrices)
    return _normalized(local, half_width, half_height, frame_geometry.ortho)


def _normalized(local, half_width, half_height, ortho):
    depth = local[..., 2]
    if ortho:
        scale = np.ones_like(depth)
    else:
        scale = np.where(depth > 0, depth, np.nan)
    x = local[..., 0] / (scale * half_width[:, None])
    y = local[..., 1] / (scale * half_height[:, None])
    return x, y, depth


def nearest_edge(x, y, half_width, half_height, blocked=None):
    """The frame edge nearest to normalized coordinates (x, y), as an EDGE_* code (int8).

    The steering's own measure (``core.steering.nearest_edge``): distances in the same units
    on both axes, so a wide frame's side edges are not favoured. NaN coordinates (behind a
    perspective camera) give -1. ``blocked`` (N,4): edges a point may not leave through
    (into the ground under a low camera, ``core.steering.ground_blocked``).
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    aspect = np.asarray(half_width, dtype=np.float64) / np.asarray(half_height, dtype=np.float64)
    x, y, aspect = np.broadcast_arrays(x, y, aspect)
    unknown = np.isnan(x) | np.isnan(y)
    edge = _steering_edge(np.where(unknown, 0.0, x), np.where(unknown, 0.0, y), aspect,
                          blocked=blocked)  # fmt: skip
    return np.where(unknown, np.int8(-1), edge).astype(np.int8)


def _frustum_violations(local, half_width, half_height, clip_start, ortho):
    """(F, N, 5) signed plane values of the visible frustum, <= 0 inside.

    Faces in EDGE_* order (right, left, top, bottom), then the near face (EXIT_NEAR). The
    perspective side planes pass through the eye; ortho side planes are fixed offsets.
    """
    x, y, depth = local[..., 0], local[..., 1], local[..., 2]
    reach = np.ones_like(depth) if ortho else depth
    half_x = half_width[:, None] * reach
    half_y = half_height[:, None] * reach
    return np.stack(
        [x - half_x, -x - half_x, y - half_y, -y - half_y, clip_start[:, None] - depth], axis=-1
    )


def _ground_blocked(matrices, room_below, frame):
    """(N,4) the edges into the ground at each fragment's ``frame`` (None: no room given)."""
    if room_below is None:
        return None
    rotation = np.asarray(matrices, dtype=np.float64)[:, :3, :3]
    rotation = rotation / np.linalg.norm(rotation, axis=1, keepdims=True)
    room = np.asarray(room_below, dtype=np.float64)[frame]
    return edges_into_ground(rotation[:, 2, 0], rotation[:, 2, 1], room)


def exit_edges(
    positions, cam_matrices, frame_geometry, steered_mask, steer_start_frame, nearest_edge_at_start
):
    """The frame edge each steered fragment leaves through, and the nearest-edge share.

    The visible frustum is the frame's pyramid (or ortho box) beyond the clip_start plane.
    A steered fragment's exit is its first move, at or after its steer start frame, from
    inside that frustum to outside it; the face it crosses first along the camera-space
    segment between the two frames names the exit: EDGE_RIGHT (0), EDGE_LEFT (1),
    EDGE_TOP (2), EDGE_BOTTOM (3), or EXIT_NEAR (4) when it passes the near-clip plane inside
    the frame (towards or past the camera: a failure). Other codes: EXIT_STAYED (-1, still in
    the frame at the end), EXIT_NOT_STEERED (-2), EXIT_NEVER_IN_FRAME (-3, steered but not
    in the frame at any frame from its steer start on). Fragment centres are used.

    Returns ``(exit_edge (N,) int8, share)``: share is the fraction of steered fragments
    that left the frustum (codes 0-4) which left through ``nearest_edge_at_start``; None when
    none left.
    """
    positions = _positions(positions)
    frames, count = positions.shape[:2]
    matrices = _cam_matrices(cam_matrices, frames)
    half_width, half_height, clip_start = _geometry(frame_geometry, frames)
    steered = _mask(steered_mask, count, "steered_mask")
    start = np.asarray(steer_start_frame)
    nearest = np.asarray(nearest_edge_at_start)
    for name, array in (("steer_start_frame", start), ("nearest_edge_at_start", nearest)):
        if array.shape != (count,) or not np.issubdtype(array.dtype, np.integer):
            raise CamDodgeError(f"{name} must be an integer array of shape ({count},)")
    if np.any(steered & ((start < 0) | (start >= frames))):
        raise CamDodgeError(f"steer_start_frame of a steered fragment is outside 0..{frames - 1}")

    local = _camera_space(positions, matrices)
    planes = _frustum_violations(local, half_width, half_height, clip_start, frame_geometry.ortho)
    inside = np.all(planes <= 0.0, axis=-1)

    exit_code = np.full(count, EXIT_NOT_STEERED, dtype=np.int8)
    exit_code[steered] = np.where(inside[-1, steered], EXIT_STAYED, EXIT_NEVER_IN_FRAME)

    if frames > 1:
        leaving = inside[:-1] & ~inside[1:]
        leaving &= np.arange(frames - 1)[:, None] >= start[None, :]
        leaving &= steered[None, :]
        left, step = _first_frame(leaving)
        fragments = np.nonzero(left)[0]
        before = planes[step[fragments], fragments]  # (M, 5), all <= 0
        after = planes[step[fragments] + 1, fragments]
        crossed = after > 0.0
        # Plane values are linear along the segment (exactly for ortho and fixed geometry):
        # the face reached first is the one whose value turns positive soonest.
        along = np.where(
            crossed, np.clip(-before / np.maximum(after - before, 1e-300), 0.0, 1.0), np.inf
        )
        exit_code[fragments] = np.argmin(along, axis=-1).astype(np.int8)

    exited = steered & (exit_code >= 0)
    share = None
    if np.any(exited):
        share = float(np.count_nonzero(exit_code[exited] == nearest[exited]) / exited.sum())
    return exit_code, share
