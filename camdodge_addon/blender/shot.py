"""The shot as the dodge, live mode and the evaluation see it, read from the scene once.

``Shot.open(scene)`` checks the scene (a world, fragments, a camera, a frame range inside
the cache) and gathers what every stage needs: fragments, frames, fps, gravity, ground,
radii, masses, substeps, the blast frame; the camera track is read on first use.
"""

from dataclasses import dataclass, field

import numpy as np

from ..core.camera import frame_geometry
from ..errors import CamDodgeError
from .camera import camera_track, measured_camera_speed, resolve_camera
from .world import scene_fps


def shot_fragments(scene):
    """The scene's CamDodge fragments that are rigid bodies, in a stable order."""
    world = scene.rigidbody_world
    if world is None or world.collection is None:
        return []
    return sorted(
        (o for o in world.collection.objects if o.camdodge.role == "FRAGMENT" and o.rigid_body),
        key=lambda o: o.name,
    )


def shot_gravity(scene):
    """The gravity Bullet applies (m/s^2), as a 3-vector."""
    if not scene.use_gravity:
        return np.zeros(3)
    weight = scene.rigidbody_world.effector_weights.gravity
    return np.array(scene.gravity, dtype=float) * weight


def bounding_radii(fragments):
    """Bounding-sphere radius of each fragment about its origin (its centre of mass)."""
    radii = np.empty(len(fragments))
    for i, obj in enumerate(fragments):
        mesh = obj.data
        co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
        mesh.vertices.foreach_get("co", co)
        scale = max(abs(s) for s in obj.matrix_world.to_scale())
        radii[i] = float(np.sqrt((co.reshape(-1, 3) ** 2).sum(1).max())) * scale if len(co) else 0
    return radii


@dataclass
class CameraTrack:
    positions: np.ndarray  # (F,3)
    matrices: np.ndarray  # (F,4,4)
    models: list  # CameraModel per frame
    geometry: object = None  # core.camera.FrameGeometry

    def __post_init__(self):
        if self.geometry is None:
            self.geometry = frame_geometry(self.models)

    @classmethod
    def from_models(cls, models):
        matrices = np.array([m.matrix_world for m in models], dtype=float)
        return cls(matrices[:, :3, 3].copy(), matrices, models)


@dataclass
class Shot:
    scene: object
    camera: object
    fragments: list
    frames: np.ndarray  # the frames measured and steered (scene range or the caller's)
    fps: float
    gravity: np.ndarray
    ground_z: float
    radii: np.ndarray
    masses: np.ndarray
    substeps: int
    blast_frame: int
    _track: CameraTrack | None = field(default=None, repr=False)

    @classmethod
    def open(cls, scene, camera=None, frame_start=None, frame_end=None):
        """The scene's shot, checked (CamDodgeError with advice on what is missing)."""
        world = scene.rigidbody_world
        if world is None:
            raise CamDodgeError("The scene has no rigid body world; run Explode first")
        if not world.enabled:
            raise CamDodgeError("The rigid body world is disabled; enable it to dodge")
        fragments = shot_fragments(scene)
        if not fragments:
            raise CamDodgeError(
                "No CamDodge fragments with rigid bodies in the scene; run Explode first"
            )
        camera = resolve_camera(scene, camera)
        cache = world.point_cache
        start = scene.frame_start if frame_start is None else frame_start
        end = scene.frame_end if frame_end is None else frame_end
        if end <= start + 2:
            raise CamDodgeError(f"Frame range {start}-{end} is too short (needs at least 3 frames)")
        if start < cache.frame_start or end > cache.frame_end:
            raise CamDodgeError(
                f"Frame range {start}-{end} is outside the simulation cache "
                f"{cache.frame_start}-{cache.frame_end}"
            )
        return cls(
            scene=scene,
            camera=camera,
            fragments=fragments,
            frames=np.arange(start, end + 1),
            fps=scene_fps(scene),
            gravity=shot_gravity(scene),
            ground_z=scene.camdodge.explosion.ground_z,
            radii=bounding_radii(fragments),
            masses=np.array([o.rigid_body.mass for o in fragments]),
            substeps=world.substeps_per_frame,
            blast_frame=scene.camdodge.explosion.start_frame,
        )

    @property
    def track(self):
        """The camera over ``frames`` (read once; the scene's frame is kept)."""
        if self._track is None:
            self._track = CameraTrack(*camera_track(self.scene, self.camera, self.frames))
        return self._track

    @track.setter
    def track(self, value):
        self._track = value

    def measured_camera_speed(self):
        return measured_camera_speed(self.track.positions, self.fps)
