"""Evaluation metrics over baked trajectories and the camera track (METHOD.md section 3).

Everything here is plain numpy, vectorized over frames x fragments. Conventions:

- ``positions`` is ``(F, N, 3)``: the world-space centre of each of N fragments at each of
  F baked frames; ``radii`` is ``(N,)``, each fragment's bounding-sphere radius in metres.
- Frame numbers returned are indices into the F axis (0 = first baked frame); add the
  scene's first frame to get Blender frame numbers.
- ``cam_matrices`` is ``(F, 4, 4)``: the camera's world matrix per frame. As in Blender the
  camera looks down its local -Z with +X right and +Y up. Object scale on the camera does
  not change what it sees, so the rotation columns are normalized before use.
- Camera space is written ``(x, y, depth)``: x right, y up, depth = distance in front of the
  camera plane (negative behind it).
- Between two baked frames a fragment is taken to move in a straight line relative to the
  camera (camera-space linear interpolation), so fast fragments that cross a region between
  frames are still counted.
"""

import numpy as np

from ..errors import CamDodgeError
from .camera import FrameGeometry
from .camera import camera_space as _camera_space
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

# Golden-section iterations for the closest approach of a segment to the clip box: the
# bracket shrinks by 0.618 per step, so 48 steps reach about 1e-10 of a frame.
_GOLDEN_STEPS = 48
_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


# ---------------------------------------------------------------------------------------
# Validation


def _float_array(value, name):
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise CamDodgeError(f"{name} must be numeric ({exc})") from None
    return array


def _finite(array, name):
    if not np.all(np.isfinite(array)):
        bad = int(np.count_nonzero(~np.isfinite(array)))
        raise CamDodgeError(f"{name} contains {bad} NaN or infinite value(s)")
    return array


def _positions(positions, name="positions"):
    array = _float_array(positions, name)
    if array.ndim != 3 or array.shape[2] != 3:
        raise CamDodgeError(f"{name} must have shape (frames, fragments, 3), got {array.shape}")
    if array.shape[0] < 1:
        raise CamDodgeError(f"{name} needs at least one frame")
    return _finite(array, name)


def _per_fragment(value, count, name):
    array = _finite(_float_array(value, name), name)
    if array.shape != (count,):
        raise CamDodgeError(f"{name} must have shape ({count},), got {array.shape}")
    return array


def _radii(radii, count):
    array = _per_fragment(radii, count, "radii")
    if np.any(array < 0):
        raise CamDodgeError("radii must not be negative")
    return array


def _mask(mask, count, name):
    array = np.asarray(mask)
    if array.shape != (count,):
        raise CamDodgeError(f"{name} must have shape ({count},), got {array.shape}")
    if array.dtype != bool:
        raise CamDodgeError(f"{name} must be a boolean array, got dtype {array.dtype}")
    return array


def _positive(value, name, allow_zero=False):
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise CamDodgeError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(number) or number < 0 or (number == 0 and not allow_zero):
        limit = ">= 0" if allow_zero else "> 0"
        raise CamDodgeError(f"{name} must be finite and {limit}, got {value!r}")
    return number


def _cam_positions(cam_positions, frames):
    array = _finite(_float_array(cam_positions, "cam_positions"), "cam_positions")
    if array.shape != (frames, 3):
        raise CamDodgeError(f"cam_positions must have shape ({frames}, 3), got {array.shape}")
    return array


def _cam_matrices(cam_matrices, frames):
    array = _finite(_float_array(cam_matrices, "cam_matrices"), "cam_matrices")
    if array.shape != (frames, 4, 4):
        raise CamDodgeError(f"cam_matrices must have shape ({frames}, 4, 4), got {array.shape}")
    if np.any(np.linalg.norm(array[:, :3, :3], axis=1) < 1e-12):
        raise CamDodgeError("cam_matrices has a frame with a zero-length rotation axis")
    return array


def _per_frame(value, frames, name, allow_zero):
    array = _finite(_float_array(value, f"frame_geometry.{name}"), f"frame_geometry.{name}")
    if array.ndim == 0:
        array = np.full(frames, float(array))
    if array.shape != (frames,):
        raise CamDodgeError(
            f"frame_geometry.{name} must be a scalar or have shape ({frames},), got {array.shape}"
        )
    if np.any(array < 0) or (not allow_zero and np.any(array == 0)):
        raise CamDodgeError(f"frame_geometry.{name} must be {'>= 0' if allow_zero else '> 0'}")
    return array


def _geometry(frame_geometry, frames):
    """Per-frame arrays (half_width, half_height, clip_start), each (F,)."""
    if not isinstance(frame_geometry, FrameGeometry):
        raise CamDodgeError(
            f"frame_geometry must be a FrameGeometry, got {type(frame_geometry).__name__}"
        )
    return (
        _per_frame(frame_geometry.half_width, frames, "half_width", allow_zero=False),
        _per_frame(frame_geometry.half_height, frames, "half_height", allow_zero=False),
        _per_frame(frame_geometry.clip_start, frames, "clip_start", allow_zero=True),
    )


# ---------------------------------------------------------------------------------------
# Camera space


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


def _first_frame(event_by_frame):
    """(any (N,), first index (N,) or -1) over a (F, N) boolean array."""
    happened = event_by_frame.any(axis=0)
    first = np.where(happened, np.argmax(event_by_frame, axis=0), -1)
    return happened, first.astype(np.int64)


# ---------------------------------------------------------------------------------------
# Hits and clip intrusions


def camera_hits(positions, radii, cam_positions, protect_radius):
    """Fragments whose bounding sphere enters the camera's protected sphere.

    Tested at every frame and along the straight segment between consecutive frames
    (relative to the linearly interpolated camera), so a fragment that jumps through the
    sphere between two frames counts. Touching counts as entering.

    Returns ``(hit (N,) bool, first_hit_frame (N,) int)``; the first hit frame is the first
    frame index at or after the moment of entry (a hit between frames f and f+1 reports
    f+1), -1 for no hit.
    """
    positions = _positions(positions)
    frames, count = positions.shape[:2]
    radii = _radii(radii, count)
    cam_positions = _cam_positions(cam_positions, frames)
    protect_radius = _positive(protect_radius, "protect_radius")

    reach = protect_radius + radii
    relative = positions - cam_positions[:, None, :]
    hit_by_frame = np.linalg.norm(relative, axis=-1) <= reach

    if frames > 1:
        start = relative[:-1]
        step = relative[1:] - start
        step_sq = np.einsum("fni,fni->fn", step, step)
        along = -np.einsum("fni,fni->fn", start, step) / np.maximum(step_sq, 1e-300)
        along = np.clip(along, 0.0, 1.0)
        closest = start + along[..., None] * step
        hit_by_frame[1:] |= np.linalg.norm(closest, axis=-1) <= reach
    return _first_frame(hit_by_frame)


def _clip_box_distance(local, half_x, half_y, clip_start):
    """Distance from camera-space points to the near-clip box (0 inside)."""
    dx = np.maximum(np.abs(local[..., 0]) - half_x, 0.0)
    dy = np.maximum(np.abs(local[..., 1]) - half_y, 0.0)
    depth = local[..., 2]
    dz = np.maximum(np.maximum(-depth, depth - clip_start), 0.0)
    return np.sqrt(dx * dx + dy * dy + dz * dz)


def clip_intrusions(positions, radii, cam_matrices, frame_geometry):
    """Fragments whose bounding sphere intersects the near-clip region inside the frame.

    The region is the box between the camera plane and the clip_start plane, as wide and
    tall as the frame at clip_start (perspective) or as the ortho frame: it contains the
    slab of the frustum a fragment must cross to be drawn cut open. Tested at every frame
    and, exactly, along the camera-space segment between consecutive frames (the distance
    to the box along a segment is convex, so a golden-section search finds its minimum).

    Returns ``(intrudes (N,) bool, first_frame (N,) int)``, same frame convention as
    ``camera_hits``.
    """
    positions = _positions(positions)
    frames, count = positions.shape[:2]
    radii = _radii(radii, count)
    matrices = _cam_matrices(cam_matrices, frames)
    half_width, half_height, clip_start = _geometry(frame_geometry, frames)
    local = _camera_space(positions, matrices)

    if frame_geometry.ortho:
        half_x, half_y = half_width, half_height
    else:
        half_x, half_y = half_width * clip_start, half_height * clip_start

    distance = _clip_box_distance(local, half_x[:, None], half_y[:, None], clip_start[:, None])
    by_frame = distance <= radii

    if frames > 1:
        by_frame[1:] |= _segments_touch_clip_box(local, radii, half_x, half_y, clip_start)
    return _first_frame(by_frame)


def _segments_touch_clip_box(local, radii, half_x, half_y, clip_start):
    """(F-1, N): does the segment from frame f to f+1 come within the radius of the box?"""
    start, end = local[:-1], local[1:]
    segments = np.zeros(start.shape[:2], dtype=bool)

    # Cheap reject: the segment's bounding box, grown by the radius, must overlap the
    # largest box of the two frames. Only the survivors get the exact search.
    grown_lo = np.minimum(start, end) - radii[None, :, None]
    grown_hi = np.maximum(start, end) + radii[None, :, None]
    box_x = np.maximum(half_x[:-1], half_x[1:])[:, None]
    box_y = np.maximum(half_y[:-1], half_y[1:])[:, None]
    box_z = np.maximum(clip_start[:-1], clip_start[1:])[:, None]
    maybe = (
        (grown_lo[..., 0] <= box_x)
        & (grown_hi[..., 0] >= -box_x)
        & (grown_lo[..., 1] <= box_y)
        & (grown_hi[..., 1] >= -box_y)
        & (grown_lo[..., 2] <= box_z)
        & (grown_hi[..., 2] >= 0.0)
    )
    frame_index, fragment_index = np.nonzero(maybe)
    if frame_index.size == 0:
        return segments

    p0 = start[frame_index, fragment_index]
    p1 = end[frame_index, fragment_index]
    # Box extents interpolate with the segment: the set {(s, q) : q in box(s)} stays convex.
    box0 = np.stack([half_x[frame_index], half_y[frame_index], clip_start[frame_index]], -1)
    box1 = np.stack(
        [half_x[frame_index + 1], half_y[frame_index + 1], clip_start[frame_index + 1]], -1
    )

    def distance_at(s):
        s = s[:, None]
        point = p0 + s * (p1 - p0)
        box = box0 + s * (box1 - box0)
        return _clip_box_distance(point, box[:, 0], box[:, 1], box[:, 2])

    low = np.zeros(len(p0))
    high = np.ones(len(p0))
    for _ in range(_GOLDEN_STEPS):
        left = high - _GOLDEN * (high - low)
        right = low + _GOLDEN * (high - low)
        keep_left = distance_at(left) <= distance_at(right)
        high = np.where(keep_left, right, high)
        low = np.where(keep_left, low, left)
    closest = np.minimum(distance_at(0.5 * (low + high)), distance_at(low))
    segments[frame_index, fragment_index] = closest <= radii[fragment_index]
    return segments


# ---------------------------------------------------------------------------------------
# Effort, exits, pile-up, drift, camera speed


def effort(delta_v):
    """Velocity the controller added: ``delta_v`` is (F, N, 3), m/s added at each frame.

    Returns ``dict(total_dv=float m/s (sum of |dv| over frames and fragments),
    touched=int (fragments with any nonzero push), per_fragment=(N,) sum of |dv|)``.
    """
    delta_v = _positions(delta_v, "delta_v")
    magnitude = np.linalg.norm(delta_v, axis=-1)
    per_fragment = magnitude.sum(axis=0)
    return {
        "total_dv": float(per_fragment.sum()),
        "touched": int(np.count_nonzero((magnitude > 0).any(axis=0))),
        "per_fragment": per_fragment,
    }


#: The effort rule of the comparison: pushes on fragments in the air count, pushes on debris
#: that has landed (the controller's rule, ``core.control.landed_before_step``) do not.
EFFORT_RULE = "airborne"


def effort_by_rule(delta_v, landed):
    """Effort and fragments touched by one rule for every method, and over every push.

    ``delta_v`` (F, N, 3): the velocity a method added over the step into each frame (m/s);
    ``landed`` (F, N) bools: the fragment had landed before that step (the controller's
    rule, ``core.control.landed_before_step``). CamDodge pushes landed debris only out of
    the way of a camera that drives into it (``core.resting``); a field pushes everything in
    reach, so the pushes on debris lying on the ground are split off, for every method.

    Returns ``dict(effort_dv, touched)`` over airborne pushes only (the comparison's rule,
    ``EFFORT_RULE``) and ``effort_all_dv, touched_all`` over every push.
    """
    delta_v = _positions(delta_v, "delta_v")
    landed = np.asarray(landed)
    if landed.shape != delta_v.shape[:2] or landed.dtype != bool:
        raise CamDodgeError(
            f"landed must be a boolean array of shape {delta_v.shape[:2]}, got {landed.shape}"
        )
    everything = effort(delta_v)
    airborne = effort(np.where(landed[..., None], 0.0, delta_v))
    return {
        "effort_dv": airborne["total_dv"],
        "touched": airborne["touched"],
        "effort_all_dv": everything["total_dv"],
        "touched_all": everything["touched"],
    }


def clearance(positions, radii, cam_positions):
    """The largest protected radius (m) the run keeps clear: the smallest gap between any
    fragment's bounding sphere and the camera, over every frame and, as ``camera_hits``
    measures, along the straight segment between frames.

    ``camera_hits`` with a protected radius below it finds no hit, at or above it at least
    one; negative when a fragment's sphere reaches the camera's centre.
    """
    positions = _positions(positions)
    frames, count = positions.shape[:2]
    radii = _radii(radii, count)
    relative = positions - _cam_positions(cam_positions, frames)[:, None, :]
    distance = np.linalg.norm(relative, axis=-1).min(axis=0)
    if frames > 1:
        start = relative[:-1]
        step = relative[1:] - start
        step_sq = np.einsum("fni,fni->fn", step, step)
        along = -np.einsum("fni,fni->fn", start, step) / np.maximum(step_sq, 1e-300)
        closest = start + np.clip(along, 0.0, 1.0)[..., None] * step
        distance = np.minimum(distance, np.linalg.norm(closest, axis=-1).min(axis=0))
    return float((distance - radii).min())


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


def pile_up(positions, cam_matrices, radius_m, max_depth_m, speed_threshold_mps, fps):
    """Fragments lingering just in front of the camera: the invisible wall's flaw.

    A fragment piles up in a frame when it is in front of the camera (0 < depth <=
    max_depth_m), within radius_m of the view axis, and its depth changes slower than
    speed_threshold_mps: it neither comes at the lens nor leaves it, as debris held by a
    wall carried with the camera does, even while it slides down the wall. Rates are
    central differences of the camera-space depth (one-sided at the ends).

    Returns ``dict(max_count=int (most fragments piled in one frame),
    fragment_frames=int (fragment-frames piled in total), per_frame=(F,) int counts)``.
    """
    positions = _positions(positions)
    frames = positions.shape[0]
    matrices = _cam_matrices(cam_matrices, frames)
    radius_m = _positive(radius_m, "radius_m")
    max_depth_m = _positive(max_depth_m, "max_depth_m")
    speed_threshold_mps = _positive(speed_threshold_mps, "speed_threshold_mps")
    fps = _positive(fps, "fps")
    if frames < 2:
        raise CamDodgeError("pile_up needs at least 2 frames to measure speeds")

    local = _camera_space(positions, matrices)
    depth = local[..., 2]
    near_axis = np.hypot(local[..., 0], local[..., 1]) <= radius_m
    in_region = (depth > 0.0) & (depth <= max_depth_m) & near_axis
    depth_rate = np.gradient(depth, 1.0 / fps, axis=0)
    slow = np.abs(depth_rate) < speed_threshold_mps
    per_frame = np.count_nonzero(in_region & slow, axis=1)
    return {
        "max_count": int(per_frame.max()),
        "fragment_frames": int(per_frame.sum()),
        "per_frame": per_frame,
    }


def drift(positions_a, positions_b, untouched_mask):
    """How far never-steered fragments moved between two runs (e.g. controlled vs plain).

    Returns ``dict(max_m, mean_m, fragments)``, the largest and mean distance over all
    frames of the untouched fragments, and their number (0.0 and 0 when there are none).
    """
    positions_a = _positions(positions_a, "positions_a")
    positions_b = _positions(positions_b, "positions_b")
    if positions_a.shape != positions_b.shape:
        raise CamDodgeError(
            f"positions_a {positions_a.shape} and positions_b {positions_b.shape} differ in shape"
        )
    untouched = _mask(untouched_mask, positions_a.shape[1], "untouched_mask")
    deviation = np.linalg.norm(positions_a[:, untouched] - positions_b[:, untouched], axis=-1)
    if deviation.size == 0:
        return {"max_m": 0.0, "mean_m": 0.0, "fragments": int(untouched.sum())}
    return {
        "max_m": float(deviation.max()),
        "mean_m": float(deviation.mean()),
        "fragments": int(untouched.sum()),
    }


def camera_speeds(cam_positions, fps):
    """Camera speed between consecutive frames: ``(speeds (F-1,) m/s, max speed m/s)``."""
    array = _finite(_float_array(cam_positions, "cam_positions"), "cam_positions")
    if array.ndim != 2 or array.shape[1] != 3:
        raise CamDodgeError(f"cam_positions must have shape (frames, 3), got {array.shape}")
    fps = _positive(fps, "fps")
    speeds = np.linalg.norm(np.diff(array, axis=0), axis=-1) * fps
    return speeds, float(speeds.max()) if speeds.size else 0.0


# ---------------------------------------------------------------------------------------
# Summary


def summarize(
    positions,
    radii,
    cam_matrices,
    frame_geometry,
    fps,
    protect_radius,
    delta_v=None,
    plain_positions=None,
    nearest_edge_at_start=None,
    room_below=None,
    pile_up_radius_m=0.5,
    pile_up_max_depth_m=2.0,
    pile_up_speed_threshold_mps=0.5,
):
    """All metrics of one baked run, as a JSON-ready dict.

    ``delta_v`` (F, N, 3) is what the controller added (None: an uncontrolled run, nothing
    touched). A fragment is steered from the first frame it got a nonzero push. Its nearest
    edge is ``nearest_edge_at_start`` (N,) if given, else the edge nearest to its projected
    position at that frame, leaving out edges into the ground when ``room_below`` (F,) m,
    the room under the protected sphere per frame, is negative (the steering's rule).
    ``plain_positions`` is the same shot baked without control, for the drift of
    never-steered fragments (None: drift not measured, reported as None).

    Keys: fragments, frames, hits, clip_intrusions, touched, effort_dv, nearest_edge_share,
    pile_up_max, untouched_drift_max_m, plus first_hit_frame, pile_up_fragment_frames,
    steered_exits (counts per exit name) and camera_max_speed_mps.
    """
    positions = _positions(positions)
    frames, count = positions.shape[:2]
    matrices = _cam_matrices(cam_matrices, frames)
    half_width, half_height, _ = _geometry(frame_geometry, frames)
    cam_positions = matrices[:, :3, 3]

    hit, first_hit = camera_hits(positions, radii, cam_positions, protect_radius)
    intrudes, _ = clip_intrusions(positions, radii, matrices, frame_geometry)
    piled = pile_up(
        positions,
        matrices,
        pile_up_radius_m,
        pile_up_max_depth_m,
        pile_up_speed_threshold_mps,
        fps,
    )
    _, camera_max_speed = camera_speeds(cam_positions, fps)

    if delta_v is None:
        pushed = np.zeros((frames, count), dtype=bool)
        total_dv = 0.0
    else:
        spent = effort(delta_v)
        if spent["per_fragment"].shape != (count,) or np.shape(delta_v)[0] != frames:
            raise CamDodgeError(
                f"delta_v must have shape ({frames}, {count}, 3), got {np.shape(delta_v)}"
            )
        pushed = np.linalg.norm(np.asarray(delta_v, dtype=np.float64), axis=-1) > 0
        total_dv = spent["total_dv"]
    steered, steer_start = _first_frame(pushed)
    steer_start = np.maximum(steer_start, 0)

    if nearest_edge_at_start is None:
        x, y, _ = _normalized(
            _camera_space(positions, matrices), half_width, half_height, frame_geometry.ortho
        )
        everyone = np.arange(count)
        nearest = nearest_edge(
            x[steer_start, everyone],
            y[steer_start, everyone],
            half_width[steer_start],
            half_height[steer_start],
            blocked=_ground_blocked(matrices[steer_start], room_below, steer_start),
        )
    else:
        nearest = np.asarray(nearest_edge_at_start)
    exit_code, share = exit_edges(
        positions, matrices, frame_geometry, steered, steer_start, nearest
    )

    drift_max = None
    if plain_positions is not None:
        drift_max = drift(positions, plain_positions, ~steered)["max_m"]

    return {
        "fragments": int(count),
        "frames": int(frames),
        "hits": int(hit.sum()),
        "clip_intrusions": int(intrudes.sum()),
        "touched": int(steered.sum()),
        "effort_dv": float(total_dv),
        "nearest_edge_share": share,
        "pile_up_max": piled["max_count"],
        "untouched_drift_max_m": drift_max,
        "first_hit_frame": int(first_hit[hit].min()) if hit.any() else None,
        "pile_up_fragment_frames": piled["fragment_frames"],
        "steered_exits": {
            name: int(np.count_nonzero(steered & (exit_code == code)))
            for code, name in EXIT_NAMES.items()
        },
        "camera_max_speed_mps": camera_max_speed,
    }
