"""The metrics' inputs, checked: arrays of the shapes the conventions of ``metrics`` give,
finite, with a CamDodgeError naming what is wrong; and the first frame of an event."""

import numpy as np

from ..errors import CamDodgeError
from .camera import FrameGeometry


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


def _first_frame(event_by_frame):
    """(any (N,), first index (N,) or -1) over a (F, N) boolean array."""
    happened = event_by_frame.any(axis=0)
    first = np.where(happened, np.argmax(event_by_frame, axis=0), -1)
    return happened, first.astype(np.int64)
