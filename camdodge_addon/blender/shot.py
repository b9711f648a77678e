"""The shot as the dodge, live mode and the evaluation see it: a plain record, read once.

``Shot.open(scene)`` checks the scene (a world, fragments, a camera, a frame range inside
the cache) and gathers, in this one place, what every stage needs: the bodies and when they
turn free (``bodies``), their shapes (``geometry``), gravity, ground and friction
(``colliders``), the camera track (``camera_track``). The stages take the record and read
only the bodies' states again (``states``), which change with every bake.
"""

from dataclasses import dataclass, replace

import numpy as np

from ..core.step_settings import StepSettings
from ..errors import CamDodgeError
from . import colliders
from .bodies import check_bodies, kinematic_ends, shot_fragments
from .camera import shot_cameras
from .camera_track import CameraTrack, read_camera_track
from .geometry import bounding_radii, centre_offsets, support_sets
from .world import simulation_fps


@dataclass
class Shot:
    scene: object
    camera: object  # the first active camera
    fragments: list
    frames: np.ndarray  # the frames measured and steered (scene range or the caller's)
    fps: float
    gravity: np.ndarray
    ground_z: object  # a height (m) or core.ground.HeightField (colliders.shot_ground)
    radii: np.ndarray
    masses: np.ndarray
    substeps: int
    blast_frame: int
    offsets: np.ndarray  # (N,3) centres in object space (zeros: the origins)
    support: np.ndarray  # (N,K,3) support points about the centres, object space
    kinematic_ends: np.ndarray  # (N,) last animated frame of each body
    # The cameras followed (the markers' cameras with cuts, else ``camera`` alone) and the
    # active one at each frame (index into ``cameras``).
    cameras: list
    active: np.ndarray
    track: CameraTrack | None  # None: not read (``open``'s with_track)
    slide_deceleration: np.ndarray  # (N,) m/s^2 (colliders.friction_decelerations)
    friction_deceleration: np.ndarray  # (N,) m/s^2

    @classmethod
    def open(
        cls, scene, camera=None, frame_start=None, frame_end=None, objects=None, recording=None,
        with_track=True,
    ):  # fmt: skip
        """The scene's shot, checked (CamDodgeError with advice on what is missing).

        The debris is every active rigid body of the world (``shot_fragments``), or only
        ``objects``. The camera: ``camera`` alone all along when given; else the cameras
        the timeline markers switch to (camera cuts, ``camera.shot_cameras``), or the
        scene's camera. Its track comes from ``recording`` (a bake's) when that holds every
        camera, else from the scene; ``with_track=False`` leaves it None (live mode resumed
        in a frame handler follows the camera frame by frame and may not step frames)."""
        world = scene.rigidbody_world
        if world is None:
            raise CamDodgeError(
                "The scene has no rigid body world: run Explode, or make your objects rigid "
                "bodies (Object > Rigid Body > Add Active)"
            )
        if not world.enabled:
            raise CamDodgeError("The rigid body world is disabled; enable it to dodge")
        fragments = shot_fragments(scene, objects)
        if not fragments:
            raise CamDodgeError(
                "No active rigid bodies in the scene's rigid body world to dodge: run "
                "Explode, or make your debris rigid bodies (Object > Rigid Body > Add Active)"
            )
        check_bodies(fragments)
        cache = world.point_cache
        start = scene.frame_start if frame_start is None else frame_start
        end = scene.frame_end if frame_end is None else frame_end
        frames = np.arange(start, end + 1)
        cameras, active = shot_cameras(scene, frames, camera)
        if end <= start + 2:
            raise CamDodgeError(f"Frame range {start}-{end} is too short (needs at least 3 frames)")
        if start < cache.frame_start or end > cache.frame_end:
            raise CamDodgeError(
                f"Frame range {start}-{end} is outside the simulation cache "
                f"{cache.frame_start}-{cache.frame_end}"
            )
        offsets = centre_offsets(fragments)
        gravity = colliders.shot_gravity(scene)
        slide, rest = colliders.friction_decelerations(scene, fragments, gravity)
        shot = cls(
            scene=scene,
            camera=cameras[int(active[0])],
            cameras=cameras,
            active=active,
            fragments=fragments,
            frames=frames,
            fps=simulation_fps(scene),
            gravity=gravity,
            ground_z=colliders.shot_ground(scene, fragments),
            radii=bounding_radii(fragments, offsets),
            masses=np.array([o.rigid_body.mass for o in fragments]),
            substeps=world.substeps_per_frame,
            blast_frame=scene.camdodge.explosion.start_frame,
            offsets=offsets,
            support=support_sets(fragments, offsets),
            kinematic_ends=kinematic_ends(scene, fragments, cache.frame_start, cache.frame_end),
            track=None,
            slide_deceleration=slide,
            friction_deceleration=rest,
        )
        return shot.with_camera_track(recording) if with_track else shot

    def subset(self, keep):
        """The same shot for some of its fragments (``keep``: (N,) bool), e.g. the ones live
        mode has motors for: its per-frame work then scales with those alone."""
        keep = np.asarray(keep, dtype=bool)
        return replace(
            self,
            fragments=[f for f, k in zip(self.fragments, keep, strict=True) if k],
            radii=self.radii[keep],
            masses=self.masses[keep],
            offsets=self.offsets[keep],
            support=self.support[keep],
            kinematic_ends=self.kinematic_ends[keep],
            slide_deceleration=self.slide_deceleration[keep],
            friction_deceleration=self.friction_deceleration[keep],
        )

    def with_camera_track(self, recording=None):
        """This shot with its camera track (opened ``with_track=False``): from ``recording``
        when that holds every camera, else read from the scene."""
        track = read_camera_track(self.scene, self.cameras, self.active, self.frames, recording)
        return replace(self, track=track)

    def first_free(self):
        """(N,) index into ``frames`` of each body's first state after a free step."""
        return self.kinematic_ends + 1 - int(self.frames[0])

    def step_settings(self, options, camera_speed):
        """core.step_settings.StepSettings: the dodge settings ``options`` on this shot."""
        return StepSettings.from_options(
            options,
            camera_speed=camera_speed,
            gravity=self.gravity,
            ground_z=self.ground_z,
            radii=self.radii,
            masses=self.masses,
            dt=1.0 / self.fps,
            support=self.support,
            slide_deceleration=self.slide_deceleration,
            rest_friction=self.friction_deceleration,
        )

    def measured_camera_speed(self):
        return self.track.top_speed(self.fps)
