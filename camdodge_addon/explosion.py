"""The blast: fragments become Bullet rigid bodies with exact launch velocities, then baked.

``explode`` sets up the rigid body world, the fragments' bodies, an optional ground and
the launch; ``bake`` fills the world's point cache; ``read_transforms`` reads the result for
many frames at once. The velocity maths is in ``core.blast`` (no bpy).

How the launch works (method ``HANDOFF``, the default): each fragment is *kinematic*
(animated) until just after the blast, and its animation moves it by ``v / fps`` over the
blast frame; when it turns dynamic Bullet carries on with the velocity it had as an
animated body. Mass plays no part, so the velocities are exact. Timeline, for blast frame
``S``: location keyed at ``S`` (rest) and ``S + 1`` (rest + v/fps), rotation likewise for
the spin, ``rigid_body.kinematic`` keyed True at ``S + 1`` and False from ``S + 2``. So a
fragment is at rest up to frame ``S`` and at ``rest + k * v / fps`` (plus gravity from
``S + 1`` on) at frame ``S + k``. The ``FIELD`` method instead fires a FORCE field for one
frame: velocities are then ``strength / (mass * fps**2)`` along the rays from the centre, so
they depend on mass and ignore randomness, upward bias and spin.

Blender facts and quirks met here (same on 4.2.23 and 5.0.1 unless noted):
- The world is rebuilt from the objects' own transforms at ``point_cache.frame_start + 1``;
  an animated step ending at that frame is lost. So the cache starts at least one frame
  before the blast: ``frame_start = min(scene.frame_start, S - 1)`` (it may be 0 or less).
- ``bpy.ops.rigidbody.world_add`` makes a world without a collection; we make the
  collection ("RigidBodyWorld", as Blender names it) ourselves.
- Linking an object into ``rigidbody_world.collection`` gives it ``rigid_body`` data at
  once (no depsgraph update needed): 512 objects take about 1 ms, against about 160 ms for
  ``bpy.ops.rigidbody.objects_add`` on a selection. There is no bulk ``foreach_set`` on
  rigid body settings, so they are set per object (about 3 ms for 512).
- Blender's defaults damp the motion (linear damping 0.04, angular 0.1): we set linear
  damping 0 so the launch speed is kept in flight.
- Collision shapes are centred on the object's origin, not on its bounding box: the
  ground slab is built around its origin.
- Bullet integrates semi-implicitly: after the hand-off, gravity has acted for half a
  substep more than a continuous parabola predicts (about 0.02 m/s at 24 fps, 10 substeps).
- ``bpy.ops.ptcache.bake`` bakes just the rigid body world with a context override
  ``point_cache=world.point_cache``; it works in background mode and its frames are saved
  in the .blend. Run with ``'INVOKE_DEFAULT'`` in the UI it is a job with a progress bar
  that Esc cancels (the frames done so far stay cached, the cache is not marked baked).
"""

import time
from dataclasses import dataclass, field

import bpy
import numpy as np

from . import compat
from .core import blast
from .errors import CamDodgeError
from .progress import Progress
from .state import MatrixReader

GROUND_NAME = "CamDodge Ground"
FIELD_NAME = "CamDodge Blast Field"
WORLD_COLLECTION_NAME = "RigidBodyWorld"
HELPER_KEY = "camdodge_helper"  # custom property naming a helper's job
REST_LOCATION_KEY = "camdodge_rest_location"
REST_ROTATION_KEY = "camdodge_rest_rotation"
FALLBACK_DENSITY = 1000.0

METHODS = ("HANDOFF", "FIELD")
COLLISION_SHAPES = ("CONVEX_HULL", "BOX")

# Fragments fly freely: no air drag on the launch, a little on spin so tumbling settles.
FRAGMENT_LINEAR_DAMPING = 0.0
FRAGMENT_ANGULAR_DAMPING = 0.02
FRAGMENT_FRICTION = 0.5
FRAGMENT_RESTITUTION = 0.1
# Small next to fragment sizes (Blender's 0.04 m is a third of a 1/8 m fragment).
FRAGMENT_MARGIN = 0.002


@dataclass
class ExplosionResult:
    fragments: list
    velocities: np.ndarray  # (N, 3) m/s requested launch velocities
    angular_velocities: np.ndarray  # (N, 3) rad/s
    center: np.ndarray  # (3,)
    start_frame: int
    warnings: list = field(default_factory=list)
    method: str = "HANDOFF"
    masses: np.ndarray | None = None
    ground_z: float = 0.0
    frame_start: int = 1  # the point cache's range
    frame_end: int = 250
    seconds: float = 0.0


@dataclass
class BakeResult:
    seconds: float
    frames: int


def scene_fps(scene):
    """Frames per second of the scene (fps / fps_base)."""
    return scene.render.fps / scene.render.fps_base


def _validate_fragments(fragments):
    if fragments is None:
        raise CamDodgeError("No fragments given: fracture an object first")
    fragments = list(fragments)
    if not fragments:
        raise CamDodgeError("No fragments given: fracture an object first")
    not_objects = [f for f in fragments if not isinstance(f, bpy.types.Object)]
    if not_objects:
        raise CamDodgeError(f"Fragments must be objects, got {type(not_objects[0]).__name__}")
    not_meshes = [o.name for o in fragments if o.type != "MESH"]
    if not_meshes:
        raise CamDodgeError(
            f"{len(not_meshes)} fragment(s) are not meshes (e.g. '{not_meshes[0]}'): "
            "only mesh objects can be rigid-body fragments"
        )
    if len({o.as_pointer() for o in fragments}) != len(fragments):
        raise CamDodgeError("The same fragment is listed twice")
    parented = [o.name for o in fragments if o.parent is not None]
    if parented:
        raise CamDodgeError(
            f"Fragment '{parented[0]}' has a parent: rigid-body fragments must be unparented"
        )
    linked = [o.name for o in fragments if o.library is not None]
    if linked:
        raise CamDodgeError(f"Fragment '{linked[0]}' is linked from a library and cannot change")
    return fragments


def _validate_frames(scene, start_frame, frame_end):
    start = scene.frame_start if start_frame is None else int(start_frame)
    end = scene.frame_end if frame_end is None else int(frame_end)
    # The hand-off needs S..S+2, and at least one frame of free flight after it.
    if end < start + 3:
        raise CamDodgeError(
            f"Invalid frame range: the shot ends at frame {end}, but a blast at frame {start} "
            f"needs the simulation to run to frame {start + 3} or later"
        )
    cache_start = min(scene.frame_start, start - 1)
    return start, cache_start, end


def _mesh_volumes(objects):
    """Absolute volumes in m^3 (world scale) of closed meshes; setup-time only."""
    import bmesh

    volumes = np.zeros(len(objects))
    for i, obj in enumerate(objects):
        bm = bmesh.new()
        bm.from_mesh(obj.data)
        volumes[i] = abs(bm.calc_volume()) * abs(np.prod(obj.scale))
        bm.free()
    return volumes


def _fragment_masses(fragments, warnings):
    masses = np.array([float(o.get("camdodge_mass", 0.0) or 0.0) for o in fragments])
    missing = masses <= 0.0
    if missing.any():
        stored = np.array([o.camdodge.volume if hasattr(o, "camdodge") else 0.0 for o in fragments])
        volumes = np.where(stored > 0.0, stored, 0.0)
        need_mesh = missing & (volumes <= 0.0)
        if need_mesh.any():
            without_volume = [o for o, m in zip(fragments, need_mesh, strict=True) if m]
            volumes[need_mesh] = _mesh_volumes(without_volume)
        masses[missing] = volumes[missing] * FALLBACK_DENSITY
        warnings.append(
            f"{int(missing.sum())} fragment(s) had no 'camdodge_mass': used mesh volume "
            f"x {FALLBACK_DENSITY:g} kg/m^3"
        )
    # Open or flat meshes have no volume; Bullet needs a positive mass.
    return np.maximum(masses, 1e-3)


def _rest_transforms(fragments):
    """Rest location (N, 3) and rotation quaternions (N, 4), as stored by an earlier explode."""
    locations = np.empty((len(fragments), 3))
    quaternions = np.empty((len(fragments), 4))
    for i, obj in enumerate(fragments):
        stored_location = obj.get(REST_LOCATION_KEY)
        stored_rotation = obj.get(REST_ROTATION_KEY)
        if stored_location is not None and stored_rotation is not None:
            locations[i] = tuple(stored_location)
            quaternions[i] = tuple(stored_rotation)
        else:
            locations[i] = tuple(obj.location)
            quaternions[i] = tuple(obj.matrix_basis.to_quaternion())
    return locations, quaternions


def _rest_matrix(obj):
    """World matrix from the object's own transform: ``matrix_world`` is stale until the
    depsgraph runs, and shows the simulated pose for a rigid body."""
    if obj.parent is None:
        return np.array(obj.matrix_basis)
    return np.array(obj.parent.matrix_world @ obj.matrix_parent_inverse @ obj.matrix_basis)


def _world_z_extents(objects):
    """(lowest, highest) world Z of each object's bounding box (setup-time)."""
    if not objects:
        return np.zeros(0), np.zeros(0)
    corners = np.array([[c[:] for c in o.bound_box] for o in objects])  # (N, 8, 3) local
    matrices = np.array([_rest_matrix(o) for o in objects])  # (N, 4, 4)
    world_z = np.einsum("nj,nkj->nk", matrices[:, 2, :3], corners) + matrices[:, 2, 3:4]
    return world_z.min(axis=1), world_z.max(axis=1)


def _find_helper(scene, kind):
    for obj in scene.objects:
        if obj.get(HELPER_KEY) == kind:
            return obj
    return None


def _user_passive_objects(world, own):
    collection = world.collection if world is not None else None
    if collection is None:
        return []
    own_pointers = {o.as_pointer() for o in own}
    return [
        o
        for o in collection.objects
        if o.rigid_body is not None
        and o.rigid_body.type == "PASSIVE"
        and o.as_pointer() not in own_pointers
        and o.get(HELPER_KEY) is None
    ]


def _ensure_world(scene, created):
    world = scene.rigidbody_world
    if world is None:
        with bpy.context.temp_override(scene=scene):
            bpy.ops.rigidbody.world_add()
        world = scene.rigidbody_world
        created["world"] = True
    if world.collection is None:
        collection = bpy.data.collections.new(WORLD_COLLECTION_NAME)
        world.collection = collection
        created["collection"] = collection
    return world


def _make_ground(scene, world, ground_z, created):
    ground = _find_helper(scene, "GROUND")
    if ground is None:
        half = 100.0
        # A 1 m thick slab whose top face is the ground: Bullet's box margin stays inside.
        # Blender centres a BOX shape on the origin, so the slab is centred on it too.
        verts = [(x, y, z) for z in (-0.5, 0.5) for y in (-half, half) for x in (-half, half)]
        faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
        mesh = bpy.data.meshes.new(GROUND_NAME)
        mesh.from_pydata(verts, [], faces)
        ground = bpy.data.objects.new(GROUND_NAME, mesh)
        ground[HELPER_KEY] = "GROUND"
        if hasattr(ground, "camdodge"):
            ground.camdodge.role = "HELPER"
        scene.collection.objects.link(ground)
        created["objects"].append(ground)
    ground.location = (0.0, 0.0, ground_z - 0.5)
    if ground.name not in world.collection.objects:
        world.collection.objects.link(ground)
    body = ground.rigid_body
    body.type = "PASSIVE"
    body.collision_shape = "BOX"
    body.friction = 0.7
    body.restitution = 0.1
    return ground


def _remove_helper(scene, kind):
    helper = _find_helper(scene, kind)
    if helper is not None:
        data = helper.data
        bpy.data.objects.remove(helper)
        if data is not None and data.users == 0:
            bpy.data.meshes.remove(data)


def _setup_bodies(fragments, world, masses, collision_shape, created):
    collection = world.collection
    members = {o.as_pointer() for o in collection.objects}
    for obj, mass in zip(fragments, masses, strict=True):
        if obj.as_pointer() not in members:
            collection.objects.link(obj)
            created["linked"].append(obj)
        body = obj.rigid_body
        body.enabled = True
        body.type = "ACTIVE"
        body.collision_shape = collision_shape
        body.mass = float(mass)
        body.friction = FRAGMENT_FRICTION
        body.restitution = FRAGMENT_RESTITUTION
        body.linear_damping = FRAGMENT_LINEAR_DAMPING
        body.angular_damping = FRAGMENT_ANGULAR_DAMPING
        body.use_margin = True
        body.collision_margin = FRAGMENT_MARGIN


def _clear_launch_keys(obj):
    for index in range(3):
        compat.remove_fcurve(obj, "location", index)
        compat.remove_fcurve(obj, "rotation_euler", index)
    for index in range(4):
        compat.remove_fcurve(obj, "rotation_quaternion", index)


def _set_rest(obj, location, quaternion):
    obj[REST_LOCATION_KEY] = list(map(float, location))
    obj[REST_ROTATION_KEY] = list(map(float, quaternion))
    obj.location = location
    if obj.rotation_mode == "QUATERNION":
        obj.rotation_quaternion = quaternion
    elif obj.rotation_mode == "XYZ":
        obj.rotation_euler = blast.quaternions_to_euler_xyz(
            np.asarray(quaternion)[None], compatible_with=np.array(obj.rotation_euler)[None]
        )[0]


def _write_handoff_keys(fragments, rest_loc, rest_quat, velocities, omegas, start, fps, warnings):
    """Location/rotation keys at start, start+1 and the kinematic switch after them."""
    moved = rest_loc + velocities / fps
    turned = blast.handoff_rotations(rest_quat, omegas, fps)
    rest_euler = blast.quaternions_to_euler_xyz(rest_quat)
    turned_euler = blast.quaternions_to_euler_xyz(turned, compatible_with=rest_euler)
    # Keep quaternion keys on the short arc.
    turned_quat = turned * np.where(np.sum(turned * rest_quat, axis=1) < 0.0, -1.0, 1.0)[:, None]
    key_frames = (start, start + 1)
    skipped_spin = []
    for i, obj in enumerate(fragments):
        _clear_launch_keys(obj)
        _set_rest(obj, rest_loc[i], rest_quat[i])
        for axis in range(3):
            fcurve = compat.ensure_fcurve(obj, "location", axis)
            compat.set_keys(fcurve, key_frames, (rest_loc[i, axis], moved[i, axis]))
        if obj.rotation_mode == "XYZ":
            for axis in range(3):
                fcurve = compat.ensure_fcurve(obj, "rotation_euler", axis)
                compat.set_keys(fcurve, key_frames, (rest_euler[i, axis], turned_euler[i, axis]))
        elif obj.rotation_mode == "QUATERNION":
            for axis in range(4):
                fcurve = compat.ensure_fcurve(obj, "rotation_quaternion", axis)
                compat.set_keys(fcurve, key_frames, (rest_quat[i, axis], turned_quat[i, axis]))
        else:
            skipped_spin.append(obj.name)
        fcurve = compat.ensure_fcurve(obj, "rigid_body.kinematic", 0)
        compat.set_keys(fcurve, (start + 1, start + 2), (1.0, 0.0), interpolation="CONSTANT")
    if skipped_spin:
        warnings.append(
            f"No spin for {len(skipped_spin)} fragment(s) with rotation mode other than XYZ "
            f"Euler or Quaternion (e.g. '{skipped_spin[0]}')"
        )


def _write_field_launch(scene, world, fragments, rest_loc, rest_quat, center, speed, start, fps):
    """Kinematic hold until the blast, then one frame of a FORCE field at the centre.

    Returns the velocities the field gives (strength / (mass * fps^2) along each ray), with
    the strength chosen so a fragment of the mean mass gets ``speed``.
    """
    for i, obj in enumerate(fragments):
        _clear_launch_keys(obj)
        _set_rest(obj, rest_loc[i], rest_quat[i])
        fcurve = compat.ensure_fcurve(obj, "rigid_body.kinematic", 0)
        compat.set_keys(fcurve, (start, start + 1), (1.0, 0.0), interpolation="CONSTANT")
    masses = np.array([o.rigid_body.mass for o in fragments])
    strength = float(speed * masses.mean() * fps * fps)
    blast_field = _find_helper(scene, "BLAST_FIELD")
    if blast_field is None:
        # A tiny passive body alone on the actuators' collision layer, with a keyed transform:
        # only then does the world's step wait for the field's keyed strength (on a plain
        # empty it acted one frame off in some processes; see actuators.py).
        from .actuators import _add_passive_body, _tetrahedron

        blast_field = bpy.data.objects.new(FIELD_NAME, _tetrahedron(FIELD_NAME, 0.002))
        blast_field[HELPER_KEY] = "BLAST_FIELD"
        blast_field.hide_render = True
        if hasattr(blast_field, "camdodge"):
            blast_field.camdodge.role = "HELPER"
        scene.collection.objects.link(blast_field)
        _add_passive_body(blast_field, world)
    if blast_field.field is None or blast_field.field.type == "NONE":
        # A new object has no field settings; the toggle operator creates them.
        with bpy.context.temp_override(scene=scene, object=blast_field, active_object=blast_field):
            bpy.ops.object.forcefield_toggle()
    blast_field.location = center
    blast_field.field.type = "FORCE"
    blast_field.field.shape = "POINT"
    blast_field.field.falloff_type = "SPHERE"
    blast_field.field.falloff_power = 0.0
    blast_field.field.use_max_distance = False
    blast_field.field.flow = 0.0
    weights_collection = world.effector_weights.collection
    if weights_collection is not None and blast_field.name not in weights_collection.objects:
        weights_collection.objects.link(blast_field)
    compat.set_keys(
        compat.ensure_fcurve(blast_field, "location", 0), [start], [center[0]], "CONSTANT"
    )
    fcurve = compat.ensure_fcurve(blast_field, "field.strength", 0)
    # The step into frame f uses the field and the kinematic flag as evaluated at f, so the
    # push acts during start -> start+1, the body's first dynamic step.
    compat.set_keys(
        fcurve, (start, start + 1, start + 2), (0.0, strength, 0.0), interpolation="CONSTANT"
    )
    offsets = rest_loc - center
    directions = offsets / np.maximum(np.linalg.norm(offsets, axis=1, keepdims=True), 1e-9)
    return directions * (strength / (masses * fps * fps))[:, None]


def explode(
    fragments,
    *,
    center=None,
    speed=6.0,
    falloff=0.0,
    randomness=0.05,
    up_bias=0.2,
    spin=4.0,
    start_frame=None,
    seed=0,
    method="HANDOFF",
    collision_shape="CONVEX_HULL",
    add_ground=True,
    ground_z=None,
    substeps=10,
    iterations=10,
    frame_end=None,
    scene=None,
):
    """Make ``fragments`` a rigid-body explosion at ``start_frame``; returns ExplosionResult.

    ``center`` defaults to the fragments' centre of mass (the source's centre). ``speed`` is
    the launch speed in m/s of the fragment farthest from the centre (see core.blast).
    Running it again on the same fragments replaces its keys and settings. Call ``bake``
    afterwards to fill the cache.
    """
    began = time.perf_counter()
    scene = scene or bpy.context.scene
    fragments = _validate_fragments(fragments)
    if method not in METHODS:
        raise CamDodgeError(f"Unknown launch method '{method}': use one of {', '.join(METHODS)}")
    if collision_shape not in COLLISION_SHAPES:
        raise CamDodgeError(
            f"Unknown collision shape '{collision_shape}': use one of {', '.join(COLLISION_SHAPES)}"
        )
    values = dict(speed=speed, falloff=falloff, randomness=randomness, spin=spin)
    for name, value in values.items():
        if not np.isfinite(value) or value < 0.0:
            raise CamDodgeError(f"{name} must be a number >= 0, got {value}")
    if not np.isfinite(up_bias):
        raise CamDodgeError(f"up_bias must be a number, got {up_bias}")
    if int(substeps) < 1 or int(iterations) < 1:
        raise CamDodgeError("substeps and iterations must be at least 1")
    world = scene.rigidbody_world
    if world is not None and not world.enabled:
        raise CamDodgeError(
            "The scene's rigid body world is disabled: enable it (Scene > Rigid Body World)"
        )
    start, cache_start, end = _validate_frames(scene, start_frame, frame_end)
    fps = scene_fps(scene)
    if center is not None:
        center = np.asarray(center, dtype=np.float64).reshape(-1)
        if center.shape != (3,) or not np.all(np.isfinite(center)):
            raise CamDodgeError("center must be three finite numbers (x, y, z)")

    warnings = []
    masses = _fragment_masses(fragments, warnings)
    rest_loc, rest_quat = _rest_transforms(fragments)
    if center is None:
        center = (rest_loc * masses[:, None]).sum(axis=0) / masses.sum()
    if world is not None and world.point_cache.is_baked:
        free_bake(scene)

    created = {"world": False, "collection": None, "objects": [], "linked": []}
    try:
        world = _ensure_world(scene, created)
        world.substeps_per_frame = int(substeps)
        world.solver_iterations = int(iterations)
        cache = world.point_cache
        # Order matters: frame_end is clamped to >= frame_start and vice versa.
        if cache_start > cache.frame_end:
            cache.frame_end = end
            cache.frame_start = cache_start
        else:
            cache.frame_start = cache_start
            cache.frame_end = end
        if abs(world.time_scale - 1.0) > 1e-6:
            warnings.append(
                f"Rigid body world speed is {world.time_scale:g}, not 1: launch velocities "
                "are in simulation time"
            )

        _setup_bodies(fragments, world, masses, collision_shape, created)

        if add_ground:
            if ground_z is None:
                ground_z = scene.camdodge.explosion.ground_z if hasattr(scene, "camdodge") else 0.0
            _make_ground(scene, world, float(ground_z), created)
        else:
            _remove_helper(scene, "GROUND")
            if ground_z is None:
                passive = _user_passive_objects(world, fragments)
                tops = _world_z_extents(passive)[1]
                lowest_fragment = _world_z_extents(fragments)[0].min()
                below = tops[tops <= lowest_fragment + 1e-6]
                if len(below):
                    ground_z = float(below.max())
                else:
                    ground_z = (
                        scene.camdodge.explosion.ground_z if hasattr(scene, "camdodge") else 0.0
                    )
                    warnings.append("No passive ground found below the fragments")
        ground_z = float(ground_z)
        if _world_z_extents(fragments)[0].min() < ground_z - 1e-6:
            warnings.append(f"Some fragments start below the ground height {ground_z:g} m")

        if method == "HANDOFF":
            _remove_helper(scene, "BLAST_FIELD")
            velocities = blast.launch_velocities(
                rest_loc,
                center,
                speed=speed,
                falloff=falloff,
                randomness=randomness,
                up_bias=up_bias,
                seed=seed,
            )
            omegas = blast.spin_velocities(len(fragments), spin, seed=seed)
            _write_handoff_keys(
                fragments, rest_loc, rest_quat, velocities, omegas, start, fps, warnings
            )
        else:
            velocities = _write_field_launch(
                scene, world, fragments, rest_loc, rest_quat, center, speed, start, fps
            )
            omegas = np.zeros_like(velocities)
            warnings.append(
                "Force-field launch: velocities depend on mass; randomness, upward bias and "
                "spin are not applied"
            )

        if hasattr(scene, "camdodge"):
            scene.camdodge.explosion.ground_z = ground_z
            scene.camdodge.explosion.start_frame = start
    except Exception:
        _undo_created(scene, created)
        raise

    return ExplosionResult(
        fragments=fragments,
        velocities=velocities,
        angular_velocities=omegas,
        center=np.asarray(center, dtype=np.float64),
        start_frame=start,
        warnings=warnings,
        method=method,
        masses=masses,
        ground_z=ground_z,
        frame_start=cache_start,
        frame_end=end,
        seconds=time.perf_counter() - began,
    )


def _undo_created(scene, created):
    """Best-effort removal of what a failed explode made (bugs only: input is checked first)."""
    collection = created["collection"] or (
        scene.rigidbody_world.collection if scene.rigidbody_world else None
    )
    for obj in created["linked"]:
        if collection is not None and obj.name in collection.objects:
            collection.objects.unlink(obj)
    for obj in created["objects"]:
        bpy.data.objects.remove(obj)
    if created["world"] and scene.rigidbody_world is not None:
        with bpy.context.temp_override(scene=scene):
            bpy.ops.rigidbody.world_remove()
    if created["collection"] is not None:
        bpy.data.collections.remove(created["collection"])


def prepare_bake(scene, frame_start=None, frame_end=None):
    """Validate and return the world's point cache, freed, outdated and with its range set.

    Nothing is changed on bad input. Every bake starts here (``bake`` and the UI's bake job),
    so none of them can play stale frames back (see ``free_bake``).
    """
    world = scene.rigidbody_world
    if world is None:
        raise CamDodgeError("The scene has no rigid body world: run Explode first")
    if not world.enabled:
        raise CamDodgeError(
            "The scene's rigid body world is disabled: enable it (Scene > Rigid Body World)"
        )
    if world.collection is None or len(world.collection.objects) == 0:
        raise CamDodgeError("The rigid body world has no bodies to simulate: run Explode first")
    cache = world.point_cache
    start = cache.frame_start if frame_start is None else int(frame_start)
    end = cache.frame_end if frame_end is None else int(frame_end)
    if end <= start:
        raise CamDodgeError(f"Invalid frame range {start}..{end}: the end must be after the start")
    if (cache.frame_start, cache.frame_end) != (start, end):
        if start > cache.frame_end:
            cache.frame_end = end
            cache.frame_start = start
        else:
            cache.frame_start = start
            cache.frame_end = end
    free_bake(scene)
    return cache


class _ResimulationProbe:
    """Tells whether a bake simulated or played frames back (``frame_change_post``).

    A true simulation starts from an outdated, emptied cache: at the bake's first frame
    (the cache start) ``is_outdated`` still reads True. A playback finds every frame cached.
    """

    def __init__(self, cache, progress_meter=None, frames=0):
        self.cache = cache
        self.first_seen = None
        self.meter = progress_meter
        self.frames = frames
        self.done = 0

    def __call__(self, scene, *_args):
        if self.first_seen is None:
            self.first_seen = (scene.frame_current, self.cache.is_outdated)
        self.done += 1
        if self.meter is not None:
            self.meter.update(min(self.done, self.frames))

    @property
    def resimulated(self):
        return self.first_seen is not None and self.first_seen == (self.cache.frame_start, True)


def bake(scene=None, *, frame_start=None, frame_end=None, progress=True):
    """Simulate the rigid body world from the current scene and bake it (blocking).

    Always a true simulation, never a playback of frames cached before: the cache is freed
    and marked outdated first, and the bake checks that it started from an empty cache.
    The frames are saved with the .blend. Frame range defaults to the cache's (set by
    ``explode``). For a cancellable bake with a progress bar in the UI, use the
    ``camdodge.bake`` operator, which runs Blender's bake job on the same prepared cache.
    """
    scene = scene or bpy.context.scene
    cache = prepare_bake(scene, frame_start, frame_end)
    frames = cache.frame_end - cache.frame_start + 1
    original_frame = scene.frame_current
    began = time.perf_counter()
    with Progress("Baking rigid bodies", frames, quiet=not progress) as meter:
        probe = _ResimulationProbe(cache, meter, frames)
        bpy.app.handlers.frame_change_post.append(probe)
        try:
            with bpy.context.temp_override(scene=scene, point_cache=cache):
                bpy.ops.ptcache.bake(bake=True)
        finally:
            bpy.app.handlers.frame_change_post.remove(probe)
    seconds = time.perf_counter() - began
    # Always: the bake puts frame_current back but leaves animated objects (the camera) where
    # its last frame had them.
    scene.frame_set(original_frame)
    if not cache.is_baked:
        raise CamDodgeError("The rigid body bake did not complete")
    if not probe.resimulated:
        raise CamDodgeError(
            "The rigid body bake played cached frames back instead of simulating "
            f"(first frame seen: {probe.first_seen}); free the bake and try again"
        )
    return BakeResult(seconds=seconds, frames=frames)


def free_bake(scene=None):
    """Free the rigid body world's baked cache and mark it outdated (no-op without a world).

    Blender's own Free Bake only clears the "baked" flag: the frames stay in memory, and a
    bake right after it plays them back whatever the keys now say (the dodge's motor keys,
    written while a bake runs, are such a change Blender never notices). Writing a world
    setting to its own value marks the cache outdated, so the next bake, ours or Blender's,
    and the timeline simulate anew from the current scene.
    """
    scene = scene or bpy.context.scene
    world = scene.rigidbody_world
    if world is None:
        return
    cache = world.point_cache
    if cache.is_baked:
        with bpy.context.temp_override(scene=scene, point_cache=cache):
            bpy.ops.ptcache.free_bake()
    world.substeps_per_frame = world.substeps_per_frame  # marks the cache outdated
    if not cache.is_outdated:
        raise CamDodgeError("Could not mark the rigid body cache outdated; bake refused")


def read_transforms(objects, frames, scene=None):
    """World positions (F, N, 3) and rotations (F, N, 4, w first) of ``objects`` at ``frames``.

    Each frame is set in the given order and all objects' matrices are read with one
    ``foreach_get`` on ``bpy.data.objects``. An unbaked cache only simulates when frames
    advance by one from its start, so pass consecutive frames from there in that case; a
    baked cache can be read in any order. The scene's frame is restored afterwards.
    """
    scene = scene or bpy.context.scene
    objects = list(objects)
    frames = [int(f) for f in np.asarray(frames).ravel()]
    reader = MatrixReader(bpy.data.objects, objects)
    matrices = np.empty((len(frames), len(objects), 4, 4), dtype=np.float64)
    original_frame, original_subframe = scene.frame_current, scene.frame_subframe
    try:
        for k, frame in enumerate(frames):
            scene.frame_set(frame)
            matrices[k] = reader.matrices()
    finally:
        scene.frame_set(original_frame, subframe=original_subframe)
    positions = matrices[:, :, :3, 3].copy()
    quaternions = blast.matrices_to_quaternions(matrices)
    return positions, quaternions
