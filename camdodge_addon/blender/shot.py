"""The shot as the dodge, live mode and the evaluation see it, read from the scene once.

``Shot.open(scene)`` checks the scene (a world, fragments, a camera, a frame range inside
the cache) and gathers what every stage needs: fragments, frames, fps, gravity, ground,
radii, masses, substeps, the blast frame; the camera track is read on first use.
"""

import math
from dataclasses import dataclass, field, replace

import numpy as np
from mathutils import Vector

from .. import tags
from ..core import control, cuts, extent, metrics
from ..core.camera import frame_geometry
from ..errors import CamDodgeError
from . import colliders, compat, recordings
from .camera import camera_tracks, measured_camera_speed, shot_cameras
from .frames import world_paused
from .recordings import MatrixReader
from .world import read_matrices, simulation_fps

# What a body of the world is to the dodge when it is not one to steer (CamDodge's own).
_NOT_DEBRIS_ROLES = ("HELPER", "SOURCE")


def _is_camdodge_helper(obj):
    return (
        tags.is_actuator(obj)
        or obj.get(tags.HELPER) is not None
        or obj.get(tags.BASELINE) is not None
        or obj.camdodge.role in _NOT_DEBRIS_ROLES
    )


def kinematic_at(obj, frame):
    """Whether ``obj`` is animated (kinematic) at ``frame``: its keyed Animated switch, or
    the switch itself when it is not keyed."""
    fcurve = compat.find_fcurve(obj, "rigid_body.kinematic")
    if fcurve is None or not len(fcurve.keyframe_points):
        return bool(obj.rigid_body.kinematic)
    return fcurve.evaluate(frame) >= 0.5


def world_bodies(scene):
    """Every active, enabled rigid body of the scene's world (meshes), whoever made it,
    except CamDodge's helpers (motors, anchors, grounds, fields, baselines)."""
    world = scene.rigidbody_world
    if world is None or world.collection is None:
        return []
    bodies = []
    for obj in world.collection.objects:
        body = obj.rigid_body
        if body is None or body.type != "ACTIVE" or not body.enabled or obj.type != "MESH":
            continue
        if not _is_camdodge_helper(obj):
            bodies.append(obj)
    return bodies


def shot_fragments(scene, objects=None):
    """The debris to protect the camera from, in a stable order: every active (dynamic)
    rigid body of the world that is not still animated at the cache's end, or only those
    of ``objects`` (each must be such a body). CamDodge's own helpers never are."""
    bodies = world_bodies(scene)
    if scene.rigidbody_world is not None and bodies:
        end = scene.rigidbody_world.point_cache.frame_end
        bodies = [o for o in bodies if not kinematic_at(o, end)]
    if objects is not None:
        wanted = list(objects)
        pointers = {o.as_pointer() for o in bodies}
        for obj in wanted:
            if getattr(obj, "as_pointer", None) is None or obj.as_pointer() not in pointers:
                name = getattr(obj, "name", obj)
                raise CamDodgeError(
                    f"'{name}' is not an active rigid body of the scene's rigid body world "
                    "that moves freely by the end of the cache (Physics > Rigid Body, Type "
                    "Active, Animated off at the end)"
                )
        chosen = {o.as_pointer() for o in wanted}
        bodies = [o for o in bodies if o.as_pointer() in chosen]
    return sorted(bodies, key=lambda o: o.name)


def chosen_objects(scene, objects=None, selected_only=False):
    """``objects``, or with ``selected_only`` the selected bodies of the world, or None
    (every body)."""
    if objects is not None or not selected_only:
        return objects
    selected = [o for o in world_bodies(scene) if o.select_get()]
    if not selected:
        raise CamDodgeError(
            "Selected Only is on, but no active rigid body of the scene's world is selected"
        )
    return selected


def check_bodies(fragments):
    """Refuse what the dodge cannot steer truly, with what to do about it."""
    for obj in fragments:
        if obj.parent is not None:
            raise CamDodgeError(
                f"Rigid body '{obj.name}' is parented to '{obj.parent.name}': Blender "
                "simulates rigid bodies in world space and a parent makes the shot play "
                "differently from its simulation; clear the parent (Object > Parent > Clear "
                "and Keep Transformation) or leave it out with Selected Only / objects="
            )
        if obj.data is None or not len(obj.data.vertices):
            raise CamDodgeError(f"Rigid body '{obj.name}' has no vertices")


def shot_gravity(scene):
    """The gravity Bullet applies (m/s^2), as a 3-vector."""
    if not scene.use_gravity:
        return np.zeros(3)
    weight = scene.rigidbody_world.effector_weights.gravity
    return np.array(scene.gravity, dtype=float) * weight


def _local_vertices(obj):
    mesh = obj.data
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def centre_offsets(fragments):
    """(N,3) where each fragment's centre sits in its object space: the origin for
    CamDodge's fragments (made at their centre of mass), else the middle of the mesh's
    bounding box when the origin is off it (Bullet turns a body about its origin, but the
    camera sees the mesh)."""
    offsets = np.zeros((len(fragments), 3))
    for i, obj in enumerate(fragments):
        if obj.camdodge.role == "FRAGMENT":
            continue
        co = _local_vertices(obj)
        if len(co):
            middle = 0.5 * (co.min(axis=0) + co.max(axis=0))
            if np.linalg.norm(middle) > 1e-3:
                offsets[i] = middle
    return offsets


def bounding_radii(fragments, offsets=None):
    """Bounding-sphere radius of each fragment about its centre (its origin, or ``offsets``
    in object space), in world units."""
    radii = np.empty(len(fragments))
    for i, obj in enumerate(fragments):
        co = _local_vertices(obj)
        if offsets is not None:
            co = co - offsets[i]
        scale = max(abs(s) for s in obj.matrix_world.to_scale())
        radii[i] = float(np.sqrt((co**2).sum(1).max())) * scale if len(co) else 0
    return radii


def support_sets(fragments, offsets):
    """(N,K,3) support points of each fragment about its centre, in object space."""
    return extent.pack_points(
        [extent.support_points(_local_vertices(o) - offsets[i]) for i, o in enumerate(fragments)]
    )


def kinematic_ends(scene, fragments, start, end):
    """(N,) the last frame each body is still animated (kinematic): the first free step
    goes into the next one. At least start+1 (Blender builds the world at start+1); for
    CamDodge's fragments at least the blast frame + 1 (the launch hand-off)."""
    blast = scene.camdodge.explosion.start_frame
    ends = np.full(len(fragments), start + 1, dtype=int)
    for i, obj in enumerate(fragments):
        if obj.camdodge.role == "FRAGMENT":
            ends[i] = max(ends[i], blast + 1)
        fcurve = compat.find_fcurve(obj, "rigid_body.kinematic")
        if fcurve is not None and len(fcurve.keyframe_points):
            last = _last_animated_frame(fcurve, start, end)
            if last is not None:
                ends[i] = max(ends[i], last)
    return ends


def _last_animated_frame(fcurve, start, end):
    """The last frame in [start, end] at which the keyed Animated switch is on, or None.

    Past its last key an F-curve with constant extrapolation and no modifiers holds that
    key's value, so only the frames up to the first one past it are read (Explode's
    hand-off: four instead of the whole range, 20 ms at 512 fragments)."""
    scan_end = end
    if fcurve.extrapolation == "CONSTANT" and not len(fcurve.modifiers):
        past_keys = math.floor(max(key.co.x for key in fcurve.keyframe_points)) + 1
        if past_keys < end:
            if fcurve.evaluate(past_keys) >= 0.5:
                return end
            scan_end = past_keys - 1  # (read just now: off)
    animated = [f for f in range(start, scan_end + 1) if fcurve.evaluate(f) >= 0.5]
    return animated[-1] if animated else None


# The F-curves that move an object (keyed transform channels).
_TRANSFORM_PATHS = frozenset((
    "location", "rotation_euler", "rotation_quaternion", "rotation_axis_angle", "scale",
    "delta_location", "delta_rotation_euler", "delta_rotation_quaternion", "delta_scale",
))  # fmt: skip


def moving_at_cache_start(scene):
    """The rigid bodies that their keys (or a parent's) move over the cache's first frame.

    Blender builds the simulation while it evaluates the frame after the cache start, and
    nothing orders that build after the objects' own transforms: each such body is built
    where it stood at the first frame or already at the second, which varies from bake to
    bake (docs/RELIABILITY.md: 12 bakes of one such shot gave 5 different shots; the same
    shot keyed one frame later, 12 times the same). Explode's fragments stand still there
    (it starts the cache a frame before the blast)."""
    world = scene.rigidbody_world
    if world is None or world.collection is None:
        return []
    start = world.point_cache.frame_start
    moved = {}  # object pointer -> whether its keys move it over the first frame

    def moves(obj):
        key = obj.as_pointer()
        if key not in moved:
            fcurves = compat.fcurve_collection(obj)
            moved[key] = bool(fcurves) and any(
                f.data_path in _TRANSFORM_PATHS and not f.mute
                and f.evaluate(start) != f.evaluate(start + 1)
                for f in fcurves
            )  # fmt: skip
            moved[key] = moved[key] or (obj.parent is not None and moves(obj.parent))
        return moved[key]

    return [obj for obj in world.collection.objects if moves(obj)]


def moving_at_cache_start_warning(scene):
    """The artist's warning for ``moving_at_cache_start``, or None when none moves."""
    moving = moving_at_cache_start(scene)
    if not moving:
        return None
    start = scene.rigidbody_world.point_cache.frame_start
    return (
        f"{len(moving)} rigid bodies are keyed to move from frame {start} to {start + 1}, the "
        f"cache's first step (e.g. '{moving[0].name}'): Blender builds the simulation while "
        "it moves them, so two bakes of this shot can differ (and two plays of it in Live "
        "Dodge), and a re-bake may not keep the dodge's result. Hold them still until frame "
        f"{start + 1} (start their motion a frame later or the cache a frame earlier)"
    )


def centres(matrices, offsets):
    """(..., N, 3) world centres from world matrices (..., N, 4, 4) and object-space
    ``offsets`` (N,3)."""
    return np.einsum("...nij,nj->...ni", matrices[..., :3, :3], offsets) + matrices[..., :3, 3]


def smallest_pool(shot):
    """The smallest collection's objects holding every fragment: their own collection when
    they share one (Explode's, an artist's "Debris"), else the rigid body world's. A bulk
    read walks the whole pool, and the world's also holds every motor's helper body (8,424
    objects beside 4,096 fragments in live mode: 7.7 ms a read against 0.9)."""
    import bpy

    world_objects = shot.scene.rigidbody_world.collection.objects
    wanted = {obj.as_pointer() for obj in shot.fragments}
    best, best_size = world_objects, len(world_objects)
    # Each collection once (Object.users_collection walks every collection per object:
    # 6 s for 4,096 fragments).
    for collection in (*bpy.data.collections, shot.scene.collection):
        objects = collection.objects
        size = len(objects)
        if len(wanted) <= size < best_size and wanted <= {o.as_pointer() for o in objects}:
            best, best_size = objects, size
    return best


def is_reading_pool(pool):
    """Whether ``pool`` is the objects of a reading collection of live mode's
    (``stages.live.reading_pool``): linked to no scene, only CamDodge links into it."""
    import bpy

    owner = getattr(pool, "id_data", None)
    return isinstance(owner, bpy.types.Collection) and tags.READING_POOL in owner


class StateReader:
    """The fragments' centres and linear parts (rotation and scale) read in bulk."""

    def __init__(self, shot, pool=None):
        pool = pool if pool is not None else smallest_pool(shot)
        self.reader = MatrixReader(pool, shot.fragments, private=is_reading_pool(pool))
        self.offsets = shot.offsets
        self._at_origins = self.offsets is None or not np.any(self.offsets)

    def state(self):
        """(centres (N,3), linear (N,3,3)), picked straight from the read buffer (no full
        4x4 copy: a frame handler reads them cold, 1-2 ms at 4,096)."""
        columns = self.reader.columns()
        translation = columns[:, 3, :3].astype(np.float64)
        linear = columns[:, :3, :3].transpose(0, 2, 1).astype(np.float64, order="C")
        if self._at_origins:  # Explode's fragments: the centre of mass is the origin
            return translation, linear
        return np.einsum("nij,nj->ni", linear, self.offsets) + translation, linear

    def positions(self):
        return self.state()[0]


def read_states(shot, frames=None, recording=None):
    """(centres (F,N,3), linear (F,N,3,3)) of the fragments at ``frames`` (the shot's).

    From ``recording`` (a bake's) or this session's recording of the cached bake when the
    cache still holds it; else read back from the cache frame by frame."""
    frames = shot.frames if frames is None else frames
    recording = recording or recordings.last_bake(shot.scene)  # (one place to look it up)
    matrices = None if recording is None else recording.matrices_of(shot.fragments, frames)
    if matrices is None:
        matrices = read_matrices(shot.fragments, frames, scene=shot.scene)
    return centres(matrices, shot.offsets), matrices[..., :3, :3].copy()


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
            return metrics.camera_hits(positions, radii, self.positions, protect_radius)
        return cuts.cut_camera_hits(positions, radii, self.stacked_positions(), self.active,
                                    protect_radius)  # fmt: skip

    def clip_intrusions(self, positions, radii):
        """(intrudes (N,), first frame (N,)) into the active camera's near-clip region, each
        camera with its own lens and clip start."""
        if self.active is None:
            return metrics.clip_intrusions(positions, radii, self.matrices, self.geometry)
        matrices = np.stack([v.matrices for v in self.views])
        geometries = [v.geometry for v in self.views]
        return cuts.cut_clip_intrusions(positions, radii, matrices, geometries, self.active)

    def top_speed(self, fps):
        """The camera's top speed (m/s), each camera's while active (a cut is no speed)."""
        if self.active is None:
            return measured_camera_speed(self.positions, fps)
        return measured_camera_speed(self.stacked_positions(), fps, self.active)


def _world_boxes_z(objects):
    """(bottoms, tops) of the objects' world bounding boxes (m)."""
    lows, highs = [], []
    for obj in objects:
        corners = np.array([obj.matrix_world @ Vector(c) for c in obj.bound_box])
        lows.append(corners[:, 2].min())
        highs.append(corners[:, 2].max())
    return np.array(lows), np.array(highs)


#: The share of Coulomb friction's deceleration a sliding fragment is predicted with.
SLIDE_FRICTION_SHARE = 0.5

NO_GROUND_Z = -1.0e6  # a shot with nothing under its debris: it never lands


def shot_ground(scene, fragments):
    """The prediction's ground: the passive colliders as a ``core.ground.HeightField``
    (steps, a table, a wall, a ledge and the floor beyond it), or, when their tops all lie
    at one height (a floor) or there are none, one height as before (``plane_ground``)."""
    plane = plane_ground(scene, fragments)
    if not fragments:
        return plane
    solids = colliders.passive_colliders(scene, fragments)
    if not solids or colliders.level_height(solids) is not None:
        return plane  # a floor: no field to build (a tenth of a second at the default grid)
    corners = np.concatenate([
        np.array([obj.matrix_world @ Vector(c) for c in obj.bound_box]) for obj in fragments
    ])  # fmt: skip
    box = (corners[:, :2].min(axis=0), corners[:, :2].max(axis=0))
    field = colliders.ground_field(scene, fragments, box, solids)
    if field is None or field.flat_height() is not None:
        return plane
    return field


def plane_ground(scene, fragments):
    """One ground height: the one Explode set for CamDodge's shots, else the top of the
    highest passive collider below the debris (a floor), else none."""
    if any(o.camdodge.role == "FRAGMENT" for o in fragments):
        return float(scene.camdodge.explosion.ground_z)
    world = scene.rigidbody_world
    own = {o.as_pointer() for o in fragments}
    passive = [
        o
        for o in world.collection.objects
        if o.rigid_body is not None
        and o.rigid_body.type == "PASSIVE"
        and o.as_pointer() not in own
        and not tags.is_actuator(o)
        and o.get(tags.BASELINE) is None
    ]
    if not passive or not fragments:
        return NO_GROUND_Z
    tops = _world_boxes_z(passive)[1]
    below = tops[tops <= _world_boxes_z(fragments)[0].min() + 1e-3]
    return float(below.max()) if len(below) else NO_GROUND_Z


@dataclass
class Shot:
    scene: object
    camera: object
    fragments: list
    frames: np.ndarray  # the frames measured and steered (scene range or the caller's)
    fps: float
    gravity: np.ndarray
    ground_z: object  # a height (m) or core.ground.HeightField (shot_ground)
    radii: np.ndarray
    masses: np.ndarray
    substeps: int
    blast_frame: int
    offsets: np.ndarray = None  # (N,3) centres in object space (zeros: the origins)
    support: np.ndarray = None  # (N,K,3) support points about the centres, object space
    kinematic_ends: np.ndarray = None  # (N,) last animated frame of each body
    # The cameras followed (the markers' cameras with cuts, else ``camera`` alone) and the
    # active one at each frame (index into ``cameras``); ``camera`` is the first active.
    cameras: list = None
    active: np.ndarray = None
    _track: CameraTrack | None = field(default=None, repr=False)
    _slide_deceleration: np.ndarray | None = field(default=None, repr=False)
    _friction_deceleration: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def open(cls, scene, camera=None, frame_start=None, frame_end=None, objects=None):
        """The scene's shot, checked (CamDodgeError with advice on what is missing).

        The debris is every active rigid body of the world (``shot_fragments``), or only
        ``objects``. The camera: ``camera`` alone all along when given; else the cameras
        the timeline markers switch to (camera cuts, ``camera.shot_cameras``), or the
        scene's camera."""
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
        cameras, active = shot_cameras(scene, np.arange(start, end + 1), camera)
        if end <= start + 2:
            raise CamDodgeError(f"Frame range {start}-{end} is too short (needs at least 3 frames)")
        if start < cache.frame_start or end > cache.frame_end:
            raise CamDodgeError(
                f"Frame range {start}-{end} is outside the simulation cache "
                f"{cache.frame_start}-{cache.frame_end}"
            )
        offsets = centre_offsets(fragments)
        return cls(
            scene=scene,
            camera=cameras[int(active[0])],
            cameras=cameras,
            active=active,
            fragments=fragments,
            frames=np.arange(start, end + 1),
            fps=simulation_fps(scene),
            gravity=shot_gravity(scene),
            ground_z=shot_ground(scene, fragments),
            radii=bounding_radii(fragments, offsets),
            masses=np.array([o.rigid_body.mass for o in fragments]),
            substeps=world.substeps_per_frame,
            blast_frame=scene.camdodge.explosion.start_frame,
            offsets=offsets,
            support=support_sets(fragments, offsets),
            kinematic_ends=kinematic_ends(scene, fragments, cache.frame_start, cache.frame_end),
        )

    def subset(self, keep):
        """The same shot for some of its fragments (``keep``: (N,) bool), e.g. the ones live
        mode has motors for: its per-frame work then scales with those alone."""
        keep = np.asarray(keep, dtype=bool)

        def pick(values):
            return None if values is None else values[keep]

        return replace(
            self,
            fragments=[f for f, k in zip(self.fragments, keep, strict=True) if k],
            radii=self.radii[keep],
            masses=self.masses[keep],
            offsets=pick(self.offsets),
            support=pick(self.support),
            kinematic_ends=pick(self.kinematic_ends),
            _slide_deceleration=pick(self._slide_deceleration),
            _friction_deceleration=pick(self._friction_deceleration),
        )

    def first_free(self):
        """(N,) index into ``frames`` of each body's first state after a free step."""
        return self.kinematic_ends + 1 - int(self.frames[0])

    @property
    def track(self):
        """The camera over ``frames`` (read once; the scene's frame is kept, and an unbaked
        world is not simulated on the way)."""
        if self._track is None:
            with world_paused(self.scene):
                models = camera_tracks(self.scene, self.cameras, self.frames)
            self._track = CameraTrack.following(models, self.active)
        return self._track

    @track.setter
    def track(self, value):
        self._track = value

    def step_settings(self, options, camera_speed):
        """core.control.StepSettings: the dodge settings ``options`` on this shot."""
        return control.StepSettings.from_options(
            options,
            camera_speed=camera_speed,
            gravity=self.gravity,
            ground_z=self.ground_z,
            radii=self.radii,
            masses=self.masses,
            dt=1.0 / self.fps,
            support=self.support,
            slide_deceleration=self.slide_deceleration(),
            rest_friction=self.friction_deceleration(),
        )

    def slide_deceleration(self):
        """(N,) m/s^2 friction slows each fragment by while it slides on the ground, against
        the slipperiest passive collider, halved for rolling and bouncing debris (the safe
        side: it slides farther)."""
        if self._slide_deceleration is None:
            self._slide_deceleration = SLIDE_FRICTION_SHARE * self._friction_against(min)
        return self._slide_deceleration

    def friction_deceleration(self):
        """(N,) m/s^2 the whole of friction's hold on each fragment at rest, against the
        grippiest passive collider: what a push sliding it aside must overcome."""
        if self._friction_deceleration is None:
            self._friction_deceleration = self._friction_against(max)
        return self._friction_deceleration

    def _friction_against(self, choose):
        """Bullet's combined friction (the product of the two bodies') times gravity, with
        the passive colliders' friction ``choose``-n (min or max) for the ground's."""
        own = np.array([o.rigid_body.friction for o in self.fragments], dtype=float)
        passive = colliders.passive_colliders(self.scene, self.fragments)
        ground = choose((o.rigid_body.friction for o in passive), default=1.0)
        return own * ground * float(np.linalg.norm(self.gravity))

    def track_from(self, recording):
        """Take the camera track from a bake's recording when it holds every camera."""
        if recording is None:
            return
        models = [recording.camera_models_at(c, self.frames) for c in self.cameras]
        if all(m is not None for m in models):
            self.track = CameraTrack.following(models, self.active)

    def measured_camera_speed(self):
        return self.track.top_speed(self.fps)
