"""Camera cuts, bpy-free: which camera is active at each frame, and what that means for the
prediction, the camera's speed and the hits.

Blender switches the scene's camera from timeline markers bound to cameras: at frame f the
active camera is the one of the last marker at or before f (the first one listed wins a tie),
before the first marker the camera of the earliest marker; markers whose camera is hidden
from the render are skipped (``BKE_scene_camera_switch_find``; measured with ``frame_set``).
Between frames f and f+1 the camera of frame f is still the active one (a subframe of f
shows it), so the motion from f into f+1 belongs to the camera of f.

A shot's cameras come as stacks: ``(K, F, ...)`` per camera and frame (each camera's own
track over every frame, active or not) and ``active`` (F,) the index of the active one.
"""

from dataclasses import dataclass

import numpy as np

from ..errors import CamDodgeError
from .intrusions import camera_hits, clip_intrusions
from .metrics import camera_speeds


def active_cameras(marker_frames, marker_cameras, frames):
    """(F,) index of the active camera at each of ``frames``, Blender's rule.

    ``marker_frames`` (M,) and ``marker_cameras`` (M,) int: the markers bound to a camera
    (hidden cameras already left out), in the scene's marker order.
    """
    marker_frames = np.asarray(marker_frames, dtype=np.int64)
    marker_cameras = np.asarray(marker_cameras, dtype=np.int64)
    frames = np.asarray(frames, dtype=np.int64)
    if marker_frames.shape != marker_cameras.shape or marker_frames.ndim != 1:
        raise CamDodgeError("marker frames and cameras must be two (M,) arrays")
    if not marker_frames.size:
        raise CamDodgeError("no marker is bound to a camera")
    # Sort by frame, ties kept in list order: the last marker at or before f with the
    # smallest list position among those on its frame.
    order = np.lexsort((-np.arange(marker_frames.size), marker_frames))
    sorted_frames, sorted_cameras = marker_frames[order], marker_cameras[order]
    index = np.searchsorted(sorted_frames, frames, side="right") - 1
    first = marker_cameras[np.lexsort((np.arange(marker_frames.size), marker_frames))[0]]
    return np.where(index >= 0, sorted_cameras[np.maximum(index, 0)], first)


def runs(active):
    """[(first index, last index, camera)] of each stretch of frames with one camera."""
    active = np.asarray(active)
    if not active.size:
        return []
    starts = np.flatnonzero(np.r_[True, active[1:] != active[:-1]])
    ends = np.r_[starts[1:] - 1, active.size - 1]
    return [(int(a), int(b), int(active[a])) for a, b in zip(starts, ends, strict=True)]


def cut_count(active):
    """How many times the active camera changes over the frames."""
    return max(len(runs(active)) - 1, 0)


def active_rows(stack, active):
    """(F, ...) the active camera's row of a (K, F, ...) stack at each frame."""
    stack = np.asarray(stack)
    return stack[np.asarray(active), np.arange(stack.shape[1])]


def segment_speed(cam_positions, active, fps):
    """The top speed (m/s) of the cameras while active: the step from f into f+1 is taken on
    the camera of f, from its own track, so the jump at a cut is no speed."""
    cam_positions = np.asarray(cam_positions, dtype=np.float64)
    if cam_positions.shape[1] < 2:
        return 0.0
    speeds = np.stack([camera_speeds(track, fps)[0] for track in cam_positions])  # (K,F-1)
    return float(active_rows(speeds, np.asarray(active)[:-1]).max())


@dataclass(frozen=True)
class Window:
    """One camera's stretch of the horizon, seen from a state: active from ``start`` to
    ``end`` seconds from now (``end`` inf: to the horizon), over frame indices ``first`` to
    ``last`` (the cut frame after it included)."""

    camera: int
    first: int
    last: int
    start: float
    end: float


def windows(active, index, dt):
    """[Window] of each camera active from frame index ``index`` (now) to the last frame.

    The camera of frame j is active from j to j+1; a window is closed at both ends (the cut
    instant counts for both cameras, as the hit count does)."""
    ahead = runs(np.asarray(active)[index:])
    found = []
    for number, (a, b, camera) in enumerate(ahead):
        final = number == len(ahead) - 1
        end = np.inf if final else (b + 1) * dt
        last = index + (b if final else b + 1)
        found.append(Window(camera=camera, first=index + a, last=last, start=a * dt, end=end))
    return found


def prospect_views(active, index, dt, cam_positions, path=False):
    """([Window], [collision_prospect arguments]) for the state at frame index ``index``:
    each camera window with the camera where it is when its window opens (CONE, SPHERE) or,
    ``path``, its own path over the window (PATH)."""
    found = windows(active, index, dt)
    views = []
    for window in found:
        view = {
            "camera_position": cam_positions[window.camera, window.first],
            "window": (window.start, window.end),
        }
        if path:
            rows = np.arange(window.first, window.last + 1)
            view["camera_path"] = ((rows - index) * dt, cam_positions[window.camera, rows])
        views.append(view)
    return found, views


def _per_run(active, test):
    """OR of ``test(camera, first, stop)`` (N,) over the runs, each over the frames of its
    run and the frame after (the step into the cut belongs to the outgoing camera); the
    first frame of each fragment's event, -1 for none."""
    active = np.asarray(active)
    frames = active.size
    hit, first = None, None
    for a, b, camera in runs(active):
        stop = min(b + 2, frames)
        run_hit, run_first = test(camera, a, stop)
        run_first = np.where(run_hit, run_first + a, -1)
        if hit is None:
            hit, first = run_hit.copy(), run_first
            continue
        first = np.where(hit, first, run_first)
        hit |= run_hit
    return hit, first


def cut_camera_hits(positions, radii, cam_positions, active, protect_radius):
    """``intrusions.camera_hits`` against the active camera: (hit (N,), first frame (N,))."""

    def test(camera, a, stop):
        return camera_hits(positions[a:stop], radii, cam_positions[camera, a:stop],
                           protect_radius)  # fmt: skip

    return _per_run(active, test)


def cut_clip_intrusions(positions, radii, cam_matrices, geometries, active):
    """``intrusions.clip_intrusions`` against the active camera, each camera with its own
    frame geometry (lens, clip start): (intrudes (N,), first frame (N,))."""

    def test(camera, a, stop):
        return clip_intrusions(
            positions[a:stop], radii, cam_matrices[camera, a:stop],
            _geometry_slice(geometries[camera], a, stop),
        )  # fmt: skip

    return _per_run(active, test)


def _geometry_slice(geometry, a, stop):
    def part(value):
        value = np.asarray(value)
        return value[a:stop] if value.ndim else value

    return type(geometry)(
        half_width=part(geometry.half_width),
        half_height=part(geometry.half_height),
        clip_start=part(geometry.clip_start),
        ortho=geometry.ortho,
    )
