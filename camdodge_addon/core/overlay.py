"""What the viewport overlay draws, as plain geometry (no bpy, no gpu): tested here, drawn by
``ui/overlay.py``.

At one frame of the shot: the camera's protected sphere (three great circles), for an
orthographic camera the near-clip slab (the box between the lens plane and ``clip_start``
within the frame), the fragments by what the dodge did to them (threatened, steered,
unavoided), and each steered fragment's path over the shot with the frames where its push
starts and ends. Lines are returned as (M, 2, 3) segments, points as (K, 3).
"""

from dataclasses import dataclass

import numpy as np

from .camera import camera_axes, frame_half_extents

#: Object.camdodge.dodge_state values, in the order a fragment can reach them.
STATES = ("NONE", "THREATENED", "STEERED", "UNAVOIDED")


@dataclass
class OverlayGeometry:
    sphere_center: np.ndarray  # (3,)
    sphere_radius: float
    sphere: np.ndarray  # (M, 2, 3) segments of three great circles
    near_clip: np.ndarray  # (12, 2, 3) the orthographic near-clip box, or (0, 2, 3)
    threatened: np.ndarray  # (K, 3) positions now of the threatened, not steered, fragments
    steered: np.ndarray  # (K, 3)
    unavoided: np.ndarray  # (K, 3)
    paths: np.ndarray  # (S, 2, 3) each steered fragment's path over the shot
    push_starts: np.ndarray  # (P, 3) where each steered fragment's push starts
    push_ends: np.ndarray  # (P, 3) and where it ends


def circle_segments(center, radius, normal_axes, segments=48):
    """(len(normal_axes) * segments, 2, 3): a circle in the plane of each pair of axes."""
    angles = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    rings = []
    for u, v in normal_axes:
        points = center + radius * (np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v)
        rings.append(np.stack((points[:-1], points[1:]), axis=1))
    return np.concatenate(rings)


def sphere_segments(center, radius, segments=48):
    """Three great circles of the sphere, in the world's XY, XZ and YZ planes."""
    x, y, z = np.eye(3)
    return circle_segments(np.asarray(center, float), float(radius), ((x, y), (x, z), (y, z)),
                           segments)  # fmt: skip


_BOX_EDGES = ((0, 1), (1, 3), (3, 2), (2, 0), (4, 5), (5, 7), (7, 6), (6, 4),
              (0, 4), (1, 5), (2, 6), (3, 7))  # fmt: skip


def near_clip_box(camera):
    """(12, 2, 3) the edges of an orthographic camera's near-clip slab (what the lens plane
    and ``clip_start`` cut out of the frame), or (0, 2, 3) for a perspective camera (its
    near-clip region is inside the protected sphere)."""
    if camera.type != "ORTHO":
        return np.zeros((0, 2, 3))
    right, up, forward = camera_axes(camera)
    half_w, half_h = frame_half_extents(camera, camera.clip_start)
    eye = camera.matrix_world[:3, 3]
    corners = np.array([
        eye + forward * depth + right * sx * half_w + up * sy * half_h
        for depth in (0.0, camera.clip_start) for sy in (-1, 1) for sx in (-1, 1)
    ])  # fmt: skip
    return np.array([(corners[a], corners[b]) for a, b in _BOX_EDGES])


def push_windows(pushes, frames):
    """(N,) first and last frame with a push, -1 where none: from ``pushes`` (F, N, 3), the
    accelerations keyed at ``frames`` (F,)."""
    pushing = np.linalg.norm(pushes, axis=2) > 0.0  # (F, N)
    frames = np.asarray(frames)
    any_push = pushing.any(axis=0)
    first = np.where(any_push, frames[np.argmax(pushing, axis=0)], -1)
    last = np.where(any_push, frames[len(frames) - 1 - np.argmax(pushing[::-1], axis=0)], -1)
    return first, last


def fragment_states(threatened, steered, unavoided):
    """(N,) state names: UNAVOIDED over STEERED over THREATENED over NONE."""
    states = np.full(len(threatened), "NONE", dtype=object)
    states[np.asarray(threatened, bool)] = "THREATENED"
    states[np.asarray(steered, bool)] = "STEERED"
    states[np.asarray(unavoided, bool)] = "UNAVOIDED"
    return states


def overlay_geometry(index, frames, positions, camera_positions, protect_radius, states,
                     push_start, push_end, camera=None):  # fmt: skip
    """The overlay at ``frames[index]``.

    positions (F, N, 3): the fragments over the shot's ``frames`` (F,); camera_positions
    (F, 3); protect_radius: the protected sphere's radius (safety radius plus margin, m);
    states (N,): STATES names; push_start, push_end (N,): frames (-1: never pushed);
    camera: the CameraModel at that frame, for an orthographic near-clip slab.
    """
    frames = np.asarray(frames)
    positions = np.asarray(positions, float)
    states = np.asarray(states, dtype=object)
    now = positions[index]
    steered = states == "STEERED"
    segments = np.stack((positions[:-1, steered], positions[1:, steered]), axis=2)  # (F-1,K,2,3)
    starts, ends = [], []
    for n in np.flatnonzero(steered):
        starts.append(positions[int(np.searchsorted(frames, push_start[n])), n])
        ends.append(positions[int(np.searchsorted(frames, push_end[n])), n])
    center = np.asarray(camera_positions, float)[index]
    return OverlayGeometry(
        sphere_center=center,
        sphere_radius=float(protect_radius),
        sphere=sphere_segments(center, protect_radius),
        near_clip=np.zeros((0, 2, 3)) if camera is None else near_clip_box(camera),
        threatened=now[states == "THREATENED"],
        steered=now[steered],
        unavoided=now[states == "UNAVOIDED"],
        paths=segments.reshape(-1, 2, 3),
        push_starts=np.array(starts).reshape(-1, 3),
        push_ends=np.array(ends).reshape(-1, 3),
    )
