"""Hits on the camera's protected sphere and intrusions into its near-clip region.

Fragments move in a straight line relative to the camera between two baked frames, so a
fast fragment crossing the sphere or the clip box between frames is still counted
(conventions: ``metrics``).
"""

import numpy as np

from .camera import camera_space as _camera_space
from .metric_inputs import (
    _cam_matrices,
    _cam_positions,
    _first_frame,
    _geometry,
    _positions,
    _positive,
    _radii,
)

# Golden-section iterations for the closest approach of a segment to the clip box: the
# bracket shrinks by 0.618 per step, so 48 steps reach about 1e-10 of a frame.
_GOLDEN_STEPS = 48
_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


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
