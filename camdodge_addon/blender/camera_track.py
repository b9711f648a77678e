"""The shot's camera over its frames: ``CameraTrack``, and reading it once for a shot.

From a bake's recording when it holds every camera followed, else from the cameras (their
keys, or one frame loop for all with the world paused).
"""

from dataclasses import dataclass

import numpy as np

from ..core import cuts, intrusions
from ..core.camera import frame_geometry
from .camera import camera_tracks, measured_camera_speed
from .frames import world_paused


@dataclass
class CameraTrack:
    """The active camera over the shot's frames; with camera cuts also every camera's own
    track (``views``, active or not) and which is active at each frame (``active``)."""

    positions: np.ndarray  # (F,3)
    matrices: np.ndarray  # (F,4,4)
    models: list  # CameraModel per frame
    geometry: object = None  # core.camera.FrameGeometry
    views: list | None = None  # [CameraTrack] per camera followed (cuts), else None
    active: np.ndarray | None = None  # (F,) index into views (cuts), else None

    def __post_init__(self):
        if self.geometry is None:
            self.geometry = frame_geometry(self.models)

    @classmethod
    def from_models(cls, models):
        matrices = np.array([m.matrix_world for m in models], dtype=float)
        return cls(matrices[:, :3, 3].copy(), matrices, models)

    @classmethod
    def following(cls, models_per_camera, active):
        """The active camera at each frame from each camera's models (K lists of F)."""
        if len(models_per_camera) == 1:
            return cls.from_models(models_per_camera[0])
        views = [cls.from_models(models) for models in models_per_camera]
        active = np.asarray(active, dtype=int)
        chosen = [views[a].models[i] for i, a in enumerate(active)]
        track = cls.from_models(chosen)
        track.views, track.active = views, active
        return track

    @property
    def cut_count(self):
        return 0 if self.active is None else cuts.cut_count(self.active)

    @property
    def camera_count(self):
        return 1 if self.views is None else len(self.views)

    def stacked_positions(self):
        """(K,F,3) every followed camera's positions (K = 1 without cuts)."""
        return np.stack([v.positions for v in self.views or [self]])

    def hits(self, positions, radii, protect_radius):
        """(hit (N,), first frame (N,)) against the camera active at each frame."""
        if self.active is None:
            return intrusions.camera_hits(positions, radii, self.positions, protect_radius)
        return cuts.cut_camera_hits(positions, radii, self.stacked_positions(), self.active,
                                    protect_radius)  # fmt: skip

    def clip_intrusions(self, positions, radii):
        """(intrudes (N,), first frame (N,)) into the active camera's near-clip region, each
        camera with its own lens and clip start."""
        if self.active is None:
            return intrusions.clip_intrusions(positions, radii, self.matrices, self.geometry)
        matrices = np.stack([v.matrices for v in self.views])
        geometries = [v.geometry for v in self.views]
        return cuts.cut_clip_intrusions(positions, radii, matrices, geometries, self.active)

    def top_speed(self, fps):
        """The camera's top speed (m/s), each camera's while active (a cut is no speed)."""
        if self.active is None:
            return measured_camera_speed(self.positions, fps)
        return measured_camera_speed(self.stacked_positions(), fps, self.active)


def read_camera_track(scene, cameras, active, frames, recording=None):
    """The ``CameraTrack`` of ``cameras`` (the active one at each frame: ``active``) over
    ``frames``: from ``recording`` when it holds every camera, else read from the scene
    (its frame is kept, and an unbaked world is not simulated on the way)."""
    if recording is not None:
        models = [recording.camera_models_at(c, frames) for c in cameras]
        if all(m is not None for m in models):
            return CameraTrack.following(models, active)
    with world_paused(scene):
        models = camera_tracks(scene, cameras, frames)
    return CameraTrack.following(models, active)
