"""The camera over a shot: per-frame models, positions, matrices and frame geometry."""

import numpy as np

from .camera import camera_model, camera_models_for_frames
from .core import metrics
from .core.camera import project_to_frame


def camera_track(scene, camera, frames):
    """Camera positions (F,3), world matrices (F,4,4) and CameraModels at ``frames``.

    The world matrix is the evaluated one (parents, constraints, drivers included). The
    scene's frame is restored afterwards.
    """
    models = camera_models_for_frames(camera, scene, frames)
    matrices = np.array([m.matrix_world for m in models], dtype=float)
    return matrices[:, :3, 3].copy(), matrices, models


def current_camera_model(camera, scene):
    """The camera as the scene shows it now, without asking for a depsgraph evaluation.

    For frame-change handlers: in ``frame_change_pre`` the original object still holds the
    previous frame's evaluated transform (or where a user just moved it), the same moment
    the fragments show. Evaluating the depsgraph from inside a handler would step the world.
    """
    return camera_model(camera, scene, evaluate=False)


def frame_geometry(models):
    """metrics.FrameGeometry for per-frame camera models, measured through the projection.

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
    return metrics.FrameGeometry(
        half_width=np.array(half_width),
        half_height=np.array(half_height),
        clip_start=first.clip_start,
        ortho=first.type == "ORTHO",
    )


def measured_camera_speed(cam_positions, fps):
    """The camera's top speed over the track in m/s (0 for a still camera)."""
    if len(cam_positions) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(cam_positions, axis=0), axis=1).max() * fps)
