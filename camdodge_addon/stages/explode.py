"""The blast: fragments become Bullet rigid bodies with exact launch velocities.

``explode`` sets up the rigid body world, the fragments' bodies, an optional ground and
the launch; ``blender.world.bake`` then fills the world's point cache. The velocity maths
is in ``core.blast`` (no bpy).

How the launch is keyed: ``stages/launch.py``.

Blender facts and quirks met here (same on 4.2.23 and 5.0.1 unless noted):
- The world is rebuilt from the objects' own transforms at ``point_cache.frame_start + 1``;
  an animated step ending at that frame is lost. So the cache starts at least one frame
  before the blast: ``frame_start = min(scene.frame_start, S - 1)`` (it may be 0 or less).
- Blender builds that world only when it evaluates the cache's first frame and then the
  next one (``BKE_rigidbody_rebuild_world``: ``ctime == startframe + 1`` and the last
  simulated frame is ``startframe``). Play starts at the current frame and loops back to the
  scene's first frame, so a cache starting before the scene was never built by Play: the
  fragments turned dynamic showed the state Blender last stored, their rest, and stayed
  there. So the scene's first frame is moved back to the cache's (``keep_scene_at_cache``),
  and the world is built at once when the artist stands on the frame after it
  (``world.ready_to_play``).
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
"""

import time
from dataclasses import dataclass, field

import bpy
import numpy as np

from .. import tags
from ..blender import world as rb_world
from ..blender.journal import Journal
from ..core import blast
from ..errors import CamDodgeError
from ..settings import ExplosionOptions
from . import launch

GROUND_NAME = "CamDodge Ground"
FALLBACK_DENSITY = 1000.0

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
    # The scene's first frame before Explode moved it back to the cache's, else None.
    scene_start_was: int | None = None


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


def _default_blast_frame(scene):
    """The scene's first frame, or the blast of the explosion already there when an earlier
    Explode moved that first frame back to the frame before its blast."""
    world = scene.rigidbody_world
    if world is not None and hasattr(scene, "camdodge"):
        blast = scene.camdodge.explosion.start_frame
        if scene.frame_start == world.point_cache.frame_start == blast - 1:
            return blast
    return scene.frame_start


def _validate_frames(scene, start_frame, frame_end):
    start = _default_blast_frame(scene) if start_frame is None else int(start_frame)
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
    masses = np.array([float(o.get(tags.MASS, 0.0) or 0.0) for o in fragments])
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
        stored_location = obj.get(tags.REST_LOCATION)
        stored_rotation = obj.get(tags.REST_ROTATION)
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
        and tags.helper_kind(o) is None
    ]


def _make_ground(scene, world, ground_z, journal):
    ground = tags.find_helper(scene.objects, tags.GROUND)
    if ground is None:
        half = 100.0
        # A 1 m thick slab whose top face is the ground: Bullet's box margin stays inside.
        # Blender centres a BOX shape on the origin, so the slab is centred on it too.
        verts = [(x, y, z) for z in (-0.5, 0.5) for y in (-half, half) for x in (-half, half)]
        faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
        mesh = bpy.data.meshes.new(GROUND_NAME)
        mesh.from_pydata(verts, [], faces)
        ground = bpy.data.objects.new(GROUND_NAME, mesh)
        ground[tags.HELPER] = tags.GROUND
        if hasattr(ground, "camdodge"):
            ground.camdodge.role = "HELPER"
        scene.collection.objects.link(ground)
        journal.created(ground)
    ground.location = (0.0, 0.0, ground_z - 0.5)
    if ground.name not in world.collection.objects:
        world.collection.objects.link(ground)
    body = ground.rigid_body
    body.type = "PASSIVE"
    body.collision_shape = "BOX"
    body.friction = 0.7
    body.restitution = 0.1
    return ground


def remove_helper(scene, kind):
    """Delete the helper ``kind`` CamDodge made (tags.GROUND, tags.BLAST_FIELD), if any."""
    helper = tags.find_helper(scene.objects, kind)
    if helper is not None:
        data = helper.data
        bpy.data.objects.remove(helper)
        if data is not None and data.users == 0:
            bpy.data.meshes.remove(data)


def _setup_bodies(scene, fragments, world, masses, collision_shape, journal):
    collection = world.collection
    members = {o.as_pointer() for o in collection.objects}
    added = [o for o in fragments if o.as_pointer() not in members]
    for obj in added:
        collection.objects.link(obj)
    if added:
        journal.add(lambda: rb_world.remove_bodies(scene, added))
    for obj, mass in zip(fragments, masses, strict=True):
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


def explode(
    fragments,
    *,
    center=None,
    start_frame=None,
    ground_z=None,
    frame_end=None,
    scene=None,
    journal=None,
    **settings,
):
    """Make ``fragments`` a rigid-body explosion at ``start_frame``; returns ExplosionResult.

    ``settings``: the ExplosionOptions fields (speed, falloff, randomness, up_bias, spin,
    seed, method, collision_shape, add_ground, substeps, iterations), defaults from there.
    ``center`` defaults to the fragments' centre of mass (the source's centre); ``speed`` is
    the launch speed in m/s of the fragment farthest from the centre (see core.blast).
    ``start_frame`` defaults to the scene's first frame, ``ground_z`` to the panel's ground
    height (or, without a ground of ours, the top of your passive objects below the
    fragments). Running it again on the same fragments replaces its keys and settings. Call
    ``bake`` afterwards to fill the cache. What it made is noted in ``journal`` (a failure
    takes it back either way).
    """
    began = time.perf_counter()
    scene = scene or bpy.context.scene
    fragments = _validate_fragments(fragments)
    settings.pop("use_cursor_center", None)  # the panel's way to give ``center``
    options = ExplosionOptions.from_values(settings)
    world = scene.rigidbody_world
    if world is not None and not world.enabled:
        raise CamDodgeError(
            "The scene's rigid body world is disabled: enable it (Scene > Rigid Body World)"
        )
    start, cache_start, end = _validate_frames(scene, start_frame, frame_end)
    fps = rb_world.simulation_fps(scene)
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
        rb_world.free_bake(scene)

    with Journal() as own:
        world = rb_world.ensure_world(scene, own)
        world.substeps_per_frame = int(options.substeps)
        world.solver_iterations = int(options.iterations)
        rb_world.set_cache_range(world.point_cache, cache_start, end)
        scene_start_was = keep_scene_at_cache(scene, cache_start, own)
        if abs(world.time_scale - 1.0) > 1e-6 and options.method == "FIELD":
            # Exact Velocity keys its hand-off per simulated second (simulation_fps); a
            # field's push over a frame did not scale with Speed (measured: 53% of the
            # speed at 0.5, 39% at 0.25).
            warnings.append(
                f"Rigid body world Speed is {world.time_scale:g}, not 1: a Force Field "
                "launch's speeds are only right at Speed 1; use Exact Velocity"
            )
        _setup_bodies(scene, fragments, world, masses, options.collision_shape, own)
        ground_z = _ground(scene, world, fragments, options.add_ground, ground_z, own, warnings)
        lowest = _world_z_extents(fragments)[0]
        below = int((lowest < ground_z - 1e-6).sum())
        if below:
            warnings.append(
                f"{below} of {len(fragments)} fragments start below the ground height "
                f"{ground_z:g} m: the ground pushes them out at the first frame; set Ground "
                f"Height (Explosion > Advanced) to the object's base, {lowest.min():.3g} m, "
                "or move the object up"
            )

        if options.method == "HANDOFF":
            remove_helper(scene, tags.BLAST_FIELD)
            velocities = blast.launch_velocities(
                rest_loc,
                center,
                speed=options.speed,
                falloff=options.falloff,
                randomness=options.randomness,
                up_bias=options.up_bias,
                seed=options.seed,
            )
            omegas = blast.spin_velocities(len(fragments), options.spin, seed=options.seed)
            launch.write_handoff_keys(
                fragments, rest_loc, rest_quat, velocities, omegas, start, fps, warnings
            )
        else:
            velocities = launch.write_field_launch(
                scene, world, fragments, rest_loc, rest_quat, center, options.speed, start, fps
            )
            omegas = np.zeros_like(velocities)
            warnings.append(
                "Force-field launch: velocities depend on mass; randomness, upward bias and "
                "spin are not applied"
            )

        if hasattr(scene, "camdodge"):
            scene.camdodge.explosion.ground_z = ground_z
            scene.camdodge.explosion.start_frame = start
    if journal is not None:  # the caller's run may still take it all back
        journal.add(own.rollback)
    rb_world.ready_to_play(scene)

    return ExplosionResult(
        fragments=fragments,
        velocities=velocities,
        angular_velocities=omegas,
        center=np.asarray(center, dtype=np.float64),
        start_frame=start,
        warnings=warnings,
        method=options.method,
        masses=masses,
        ground_z=ground_z,
        frame_start=cache_start,
        frame_end=end,
        seconds=time.perf_counter() - began,
        scene_start_was=scene_start_was,
    )


def keep_scene_at_cache(scene, cache_start, journal):
    """Start the scene at the cache's first frame when the cache starts before it (a blast
    at the scene's first frame), so that Play and each loop of the timeline go through the
    frame where Bullet builds the simulation (see the module's notes). Returns the scene's
    first frame as it was when it moved, else None."""
    if cache_start >= scene.frame_start:
        return None
    artist_start = scene.frame_start
    journal.add(lambda: setattr(scene, "frame_start", artist_start))
    scene.frame_start = cache_start
    return artist_start


def _ground(scene, world, fragments, add_ground, ground_z, journal, warnings):
    """Our ground slab at ``ground_z``, or the top of the artist's passive objects below."""
    panel_z = scene.camdodge.explosion.ground_z if hasattr(scene, "camdodge") else 0.0
    if add_ground:
        ground_z = panel_z if ground_z is None else ground_z
        _make_ground(scene, world, float(ground_z), journal)
        return float(ground_z)
    remove_helper(scene, tags.GROUND)
    if ground_z is not None:
        return float(ground_z)
    tops = _world_z_extents(_user_passive_objects(world, fragments))[1]
    below = tops[tops <= _world_z_extents(fragments)[0].min() + 1e-6]
    if len(below):
        return float(below.max())
    warnings.append("No passive ground found below the fragments")
    return float(panel_z)
