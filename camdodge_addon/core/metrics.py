"""Evaluation metrics over baked trajectories and the camera track (METHOD.md section 3).

Here: effort, pile-up, drift, camera speed and ``summarize``, all of one run; hits and
near-clip intrusions in ``hits``, frame edges and exits in ``frame_exits``, checked
inputs in ``metric_inputs``.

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
from .camera import camera_space as _camera_space
from .frame_exits import EXIT_NAMES, _ground_blocked, _normalized, exit_edges, nearest_edge
from .intrusions import camera_hits, clip_intrusions
from .metric_inputs import (
    _cam_matrices,
    _finite,
    _first_frame,
    _float_array,
    _geometry,
    _mask,
    _positions,
    _positive,
)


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
#: that has landed (the controller's rule, ``core.step_settings.landed_before_step``) do not.
EFFORT_RULE = "airborne"


def effort_by_rule(delta_v, landed):
    """Effort and fragments touched by one rule for every method, and over every push.

    ``delta_v`` (F, N, 3): the velocity a method added over the step into each frame (m/s);
    ``landed`` (F, N) bools: the fragment had landed before that step (the controller's
    rule, ``core.step_settings.landed_before_step``). CamDodge pushes landed debris only out of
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
