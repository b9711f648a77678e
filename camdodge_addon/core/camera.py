"""A bpy-free camera: where points land in the frame, with Blender's own maths.

``project_to_frame`` reproduces ``bpy_extras.object_utils.world_to_camera_view`` (which
builds on ``Camera.view_frame``, i.e. ``BKE_camera_view_frame_ex``): perspective and
orthographic lenses, sensor fit AUTO/HORIZONTAL/VERTICAL, lens shift, any resolution and
pixel aspect. Blender computes the frame in float32; this module in float64, so the two
agree to about 1e-6 relative.
"""

from dataclasses import dataclass

import numpy as np

from ..errors import CamDodgeError

CAMERA_TYPES = ("PERSP", "ORTHO")
SENSOR_FITS = ("AUTO", "HORIZONTAL", "VERTICAL")


@dataclass(frozen=True)
class CameraModel:
    """Everything that decides where a world point appears in the rendered frame.

    matrix_world: (4,4) camera object's world matrix (scale is ignored, as Blender does).
    type: "PERSP" or "ORTHO". lens_mm: focal length (mm, PERSP). ortho_scale: frame width
    of the larger side (m, ORTHO). sensor_width/sensor_height: mm. sensor_fit: "AUTO",
    "HORIZONTAL" or "VERTICAL". shift_x/shift_y: lens shift in units of the larger frame
    side. resolution_x/y: pixels (percentage already applied or not: only the ratio
    matters). pixel_aspect_x/y: pixel shape. clip_start/clip_end: m.
    """

    matrix_world: np.ndarray
    type: str = "PERSP"
    lens_mm: float = 50.0
    ortho_scale: float = 6.0
    sensor_width: float = 36.0
    sensor_height: float = 24.0
    sensor_fit: str = "AUTO"
    shift_x: float = 0.0
    shift_y: float = 0.0
    resolution_x: int = 1920
    resolution_y: int = 1080
    pixel_aspect_x: float = 1.0
    pixel_aspect_y: float = 1.0
    clip_start: float = 0.1
    clip_end: float = 1000.0

    def __post_init__(self):
        matrix = np.array(self.matrix_world, dtype=np.float64)
        if matrix.shape != (4, 4) or not np.isfinite(matrix).all():
            raise CamDodgeError(f"matrix_world must be a finite 4x4 matrix, got {matrix.shape}")
        object.__setattr__(self, "matrix_world", matrix)
        if self.type not in CAMERA_TYPES:
            raise CamDodgeError(
                f"camera type must be PERSP or ORTHO (panoramic is not supported), "
                f"got {self.type!r}"
            )
        if self.sensor_fit not in SENSOR_FITS:
            raise CamDodgeError(f"sensor_fit must be one of {SENSOR_FITS}, got {self.sensor_fit!r}")
        positive = (
            "lens_mm", "ortho_scale", "sensor_width", "sensor_height", "resolution_x",
            "resolution_y", "pixel_aspect_x", "pixel_aspect_y",
        )  # fmt: skip
        for name in positive:
            value = float(getattr(self, name))
            if not (np.isfinite(value) and value > 0.0):
                raise CamDodgeError(f"camera {name} must be a positive number, got {value}")
        for name in ("shift_x", "shift_y", "clip_start", "clip_end"):
            if not np.isfinite(float(getattr(self, name))):
                raise CamDodgeError(f"camera {name} must be finite")
        if np.abs(np.linalg.det(self.matrix_world[:3, :3])) < 1e-12:
            raise CamDodgeError("camera matrix_world is singular (zero scale?)")
        # read many times a control step
        object.__setattr__(self, "_axes", _unit_axes(matrix))

    @property
    def position(self):
        """(3,) camera location in world space (m)."""
        return self.matrix_world[:3, 3].copy()

    @property
    def aspect(self):
        """Frame width / height in equal units (resolution times pixel aspect)."""
        return frame_aspect(self)


def frame_aspect(camera):
    """Rendered frame width over height, in equal units: (res_x * pa_x) / (res_y * pa_y)."""
    return (camera.resolution_x * camera.pixel_aspect_x) / (
        camera.resolution_y * camera.pixel_aspect_y
    )


def camera_axes(camera):
    """World-space unit vectors (right, up, forward) of the camera, each (3,).

    right = local +X, up = local +Y, forward = local -Z (the view direction).
    """
    axes = getattr(camera, "_axes", None)  # worked out once, when the model is made
    return _unit_axes(camera.matrix_world) if axes is None else axes


def _unit_axes(matrix):
    rotation = matrix[:3, :3]
    right = rotation[:, 0] / np.linalg.norm(rotation[:, 0])
    up = rotation[:, 1] / np.linalg.norm(rotation[:, 1])
    back = rotation[:, 2] / np.linalg.norm(rotation[:, 2])
    return right, up, -back


def camera_space(positions, matrices):
    """World positions (F, N, 3) to camera space (x right, y up, depth in front), (F, N, 3).

    ``matrices`` (F, 4, 4): the camera's world matrix per frame. Scale on the camera does not
    change what it sees, so the rotation's axis columns are normalized (as Blender's
    ``world_to_camera_view`` does with ``Matrix.normalized()``).
    """
    matrices = np.asarray(matrices, dtype=np.float64)
    rotation = matrices[:, :3, :3]
    rotation = rotation / np.linalg.norm(rotation, axis=1, keepdims=True)
    offset = np.asarray(positions, dtype=np.float64) - matrices[:, None, :3, 3]
    local = np.einsum("fij,fni->fnj", rotation, offset)  # R^T (p - t)
    local[..., 2] *= -1.0  # looking down -Z: depth grows in front of the camera
    return local


def world_to_camera_local(points, camera):
    """(N,3) world points (m) in the camera's unscaled local frame (camera looks down -Z)."""
    local = camera_space(np.asarray(points, dtype=np.float64)[None], camera.matrix_world[None])[0]
    local[:, 2] *= -1.0
    return local


def _frame_factors(camera):
    """(x_scale, y_scale, x_shift, y_shift) with x_ndc = x_plane / x_scale - x_shift, where
    x_plane is x/depth (PERSP) or x (ORTHO) in camera space; mirrors BKE_camera_view_frame_ex."""
    aspect_x = camera.resolution_x * camera.pixel_aspect_x
    aspect_y = camera.resolution_y * camera.pixel_aspect_y
    fit = camera.sensor_fit
    if fit == "AUTO":
        fit = "HORIZONTAL" if aspect_x >= aspect_y else "VERTICAL"
    if fit == "HORIZONTAL":
        ratio_x, ratio_y = 1.0, aspect_y / aspect_x
    else:
        ratio_x, ratio_y = aspect_x / aspect_y, 1.0
    if camera.type == "ORTHO":
        half = 0.5 * camera.ortho_scale
        shift_x = camera.shift_x * camera.ortho_scale
        shift_y = camera.shift_y * camera.ortho_scale
    else:
        # Blender uses sensor_height only for an explicit VERTICAL fit (AUTO uses the width).
        sensor = camera.sensor_height if camera.sensor_fit == "VERTICAL" else camera.sensor_width
        half = 0.5 * sensor / camera.lens_mm  # half frame on the plane at depth 1
        shift_x = camera.shift_x * 2.0 * half
        shift_y = camera.shift_y * 2.0 * half
    x_scale, y_scale = half * ratio_x, half * ratio_y
    return x_scale, y_scale, shift_x / x_scale, shift_y / y_scale


def frame_half_extents(camera, distance):
    """Half width and height (m) of the frame ``distance`` m in front of the camera, to its
    farthest edges (lens shift moves the frame off the view axis); ORTHO ignores distance."""
    x_scale, y_scale, x_shift, y_shift = _frame_factors(camera)
    depth = 1.0 if camera.type == "ORTHO" else float(distance)
    return (1.0 + abs(x_shift)) * x_scale * depth, (1.0 + abs(y_shift)) * y_scale * depth


def project_to_frame(points, camera):
    """Project world points into the camera frame.

    points: (N,3) world positions (m). Returns (x, y, depth), each (N,): x and y are
    normalized frame coordinates, -1 at the left/bottom edge and +1 at the right/top edge
    (``world_to_camera_view`` gives u = (x+1)/2, v = (y+1)/2), depth is the distance along
    the view axis (m, positive in front). For a perspective camera, points at depth 0 get
    x = y = 0 (as Blender returns (0.5, 0.5, 0)); behind the camera the formula continues
    (mirrored), exactly as Blender's does.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise CamDodgeError(f"points must have shape (N, 3), got {points.shape}")
    local = world_to_camera_local(points, camera)
    depth = -local[:, 2]
    x_scale, y_scale, x_shift, y_shift = _frame_factors(camera)
    if camera.type == "ORTHO":
        x = local[:, 0] / x_scale - x_shift
        y = local[:, 1] / y_scale - y_shift
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            x = local[:, 0] / (depth * x_scale) - x_shift
            y = local[:, 1] / (depth * y_scale) - y_shift
        at_eye = depth == 0.0
        x[at_eye] = 0.0
        y[at_eye] = 0.0
    return x, y, depth


@dataclass
class FrameGeometry:
    """The shape of the camera's frame, per frame or constant (what the metrics measure).

    Perspective (``ortho=False``): ``half_width`` and ``half_height`` are the frame's half
    extents at unit depth, i.e. the tangents of the half field-of-view angles after sensor
    fit and render aspect (pixel aspect included) are applied. Orthographic: the half
    extents in metres. ``clip_start`` is the near-clip distance in metres. Each may be a
    scalar or an ``(F,)`` array (an animated lens or clip).

    Lens shift is ignored: the frame is taken as centred on the view axis. With a shifted
    camera, measure edges from the shifted frame before calling these functions.
    """

    half_width: float | np.ndarray
    half_height: float | np.ndarray
    clip_start: float | np.ndarray
    ortho: bool = False


def frame_geometry(models):
    """FrameGeometry of per-frame CameraModels, measured through ``project_to_frame``.

    Half extents come from projecting camera-space points one unit right and up at unit
    depth, so sensor fit, pixel aspect and ortho scale follow the projection exactly.
    """
    probe = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, -1.0], [0.0, 1.0, -1.0]])
    half_width, half_height = [], []
    for model in models:
        m = np.asarray(model.matrix_world, dtype=float)
        x, y, _ = project_to_frame(probe @ m[:3, :3].T + m[:3, 3], model)
        half_width.append(1.0 / (x[1] - x[0]))
        half_height.append(1.0 / (y[2] - y[0]))
    first = models[0]
    return FrameGeometry(
        half_width=np.array(half_width),
        half_height=np.array(half_height),
        clip_start=np.array([model.clip_start for model in models]),
        ortho=first.type == "ORTHO",
    )
