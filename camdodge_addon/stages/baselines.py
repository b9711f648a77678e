"""The obvious fixes CamDodge is compared with: an invisible wall and a repelling field.

Both ride on the camera (parented to it), so they follow any camera move, keyed or live.
They are baselines for the evaluation, not features: each shows a flaw the dodge avoids.

- ``add_wall``: a thin invisible box, a PASSIVE rigid body marked "Animated" (kinematic),
  in front of the lens. Blender moves a kinematic body to its evaluated world transform
  (parent included) every step, so the wall tracks the camera. Debris hits it in mid-air,
  bounces back or piles up on it: the wall's flaw.
- ``add_repel_field``: a FORCE field (positive strength pushes away from the field's origin,
  measured on Bullet bodies) at the camera with an inverse-square falloff cut off at
  ``distance_max``. It pushes everything near the camera, steered or not, and straight
  back along the line of sight instead of out of the frame: a lot of added velocity.
- ``remove_baselines``: deletes what the two made, leaving the scene as before.

Blender facts used here (measured on 4.2 and 5.0.1, see tests/test_baselines.py):
- A FORCE field on a rigid body gives an acceleration of
  ``strength * falloff / (mass * fps)`` (BLENDER_NOTES), and the SPHERE falloff with power
  p is ``(1 + r) ** -p`` for distance r (1 at r = 0), 0 beyond ``distance_max``. Quirk: in
  a body's first dynamic frame after the launch hand-off it gains about 3x that (measured:
  3.0x with 1 substep, 2.9x with 10, at rest or moving, as if that step got the push of the
  two kinematic frames before it too). From the next frame on the formula holds to 1%.
  ``repel_delta_v`` therefore measures that first push from the trajectories.
- The rigid body world's ``effector_weights`` scale every field: when its collection is set,
  only fields in that collection act, so the field is linked there too (and goes with
  ``remove_baselines``). The world's own weights are never changed: a world whose
  All or Force weight is 0 is refused, since the field would do nothing.
- Adding or removing a body changes the simulation: a baked cache no longer matches the
  scene, so both ``add_*`` and ``remove_baselines`` free it. Bake again afterwards.
"""

import bpy
import numpy as np

from .. import tags
from ..blender.camera import camera_model, resolve_camera
from ..blender.world import free_bake, simulation_fps
from ..core import camera as core_camera
from ..errors import CamDodgeError

WALL_NAME = "CamDodge Baseline Wall"
REPEL_NAME = "CamDodge Baseline Repel"

WALL_THICKNESS_M = 0.05
# The wall reaches a little past the frame so debris at the frame's edge meets it too.
WALL_FRAME_MARGIN = 1.1

# The artist's tuning of the repelling field. Raising the field until fragments flying at
# the camera turn back looks like debris bouncing off an invisible bubble; about 3 g on a
# typical fragment 1 m from the lens is where it still reads as a gust. It then grows to 4x
# that (12 g) at the lens with the inverse-square falloff. The evaluation may pass its own
# strength.
REPEL_ACCELERATION_MPS2 = 30.0
REPEL_TUNING_DISTANCE_M = 1.0
REPEL_FALLOFF_POWER = 2.0
REPEL_SHAPES = ("POINT", "LINE", "PLANE")


def repel_strength_for(acceleration, mass, fps):
    """Field strength giving ``acceleration`` m/s^2 to a body of ``mass`` kg at ``fps``,
    with falloff 1 (scale by ``1 / sphere_falloff(r, power)`` for a distance r)."""
    for name, value in (("acceleration", acceleration), ("mass", mass), ("fps", fps)):
        if not np.isfinite(value) or value <= 0.0:
            raise CamDodgeError(f"{name} must be a number > 0, got {value}")
    return float(acceleration) * float(mass) * float(fps)


def sphere_falloff(distance, power, distance_max=None):
    """Blender's SPHERE falloff factor at ``distance`` m: ``(1 + r) ** -power``, 0 beyond
    ``distance_max`` (when given). Works on arrays."""
    distance = np.asarray(distance, dtype=np.float64)
    factor = (1.0 + distance) ** -float(power)
    if distance_max is not None:
        factor = np.where(distance > distance_max, 0.0, factor)
    return factor


def repel_delta_v(
    positions,
    cam_positions,
    masses,
    strength,
    fps,
    *,
    first_dynamic,
    plain_positions,
    substeps,
    distance_max=2.0,
    power=REPEL_FALLOFF_POWER,
):
    """Velocity (F, N, 3) m/s the repelling field adds over the step into each frame, from
    the field's bake (F, N, 3), the same shot baked without it (``plain_positions``), the
    camera track (F, 3) and masses (N,): for ``metrics.effort_by_rule``.

    ``first_dynamic``: index of the first frame after a free step (the launch hand-off is
    kinematic before it). Steps after it: ``strength * falloff(r) / (mass * fps)`` m/s^2
    for 1/fps s away from the camera, averaged over the ``substeps`` along the straight path
    between the frames (Blender evaluates the field per substep; on a lone body the sum
    matches the measured gain within 2%, tests/test_baselines.py). The first free step is
    measured, not modelled: the body gains about 3x the formula then (see the module
    docstring). Its push is the gain in
    velocity over the plain bake at the end of that step, from the mean velocities of the
    next step less the formula's share of it (``(n+1)/(2n)`` for n substeps), along the
    direction away from the camera, where the field reached the fragment.
    """
    positions = np.asarray(positions, dtype=np.float64)
    plain = np.asarray(plain_positions, dtype=np.float64)
    cam_positions = np.asarray(cam_positions, dtype=np.float64)
    masses = np.asarray(masses, dtype=np.float64)
    if positions.ndim != 3 or positions.shape[2] != 3:
        raise CamDodgeError(f"positions must be (frames, fragments, 3), got {positions.shape}")
    frames, count = positions.shape[:2]
    if plain.shape != positions.shape:
        raise CamDodgeError(f"plain_positions must be {positions.shape}, got {plain.shape}")
    if cam_positions.shape != (frames, 3):
        raise CamDodgeError(f"cam_positions must be ({frames}, 3), got {cam_positions.shape}")
    if masses.shape != (count,) or np.any(masses <= 0.0):
        raise CamDodgeError(f"masses must be ({count},) values > 0, got shape {masses.shape}")
    if not 1 <= first_dynamic < frames:
        raise CamDodgeError(f"first_dynamic must be in 1..{frames - 1}, got {first_dynamic}")
    delta_v = np.zeros((frames, count, 3))
    # Step into frame i (i >= 1): Blender evaluates the field once per substep, so it is
    # averaged over the substeps' middles along the straight path between the frames.
    relative = positions - cam_positions[:, None, :]
    for part in (np.arange(substeps) + 0.5) / substeps:
        offset = relative[:-1] + part * (relative[1:] - relative[:-1])
        distance = np.linalg.norm(offset, axis=-1)
        away = offset / np.maximum(distance, 1e-9)[..., None]
        acceleration = strength * sphere_falloff(distance, power, distance_max) / (masses * fps)
        delta_v[1:] += away * (acceleration / (fps * substeps))[..., None]
    delta_v[:first_dynamic] = 0.0
    first = first_dynamic
    if first + 1 < frames:
        gain = (positions[first + 1] - positions[first]) - (plain[first + 1] - plain[first])
        gain = gain * fps - delta_v[first + 1] * (substeps + 1) / (2.0 * substeps)
        start = positions[first - 1] - cam_positions[first - 1]
        reach = np.linalg.norm(start, axis=-1)
        direction = start / np.maximum(reach, 1e-9)[:, None]
        along = np.maximum(np.einsum("ni,ni->n", gain, direction), 0.0)
        along = np.where(sphere_falloff(reach, power, distance_max) > 0.0, along, 0.0)
        delta_v[first] = direction * along[:, None]
    return delta_v


def _require_world(scene):
    world = scene.rigidbody_world
    if world is None or world.collection is None:
        raise CamDodgeError("The scene has no rigid body world with bodies: run Explode first")
    if not world.enabled:
        raise CamDodgeError(
            "The scene's rigid body world is disabled: enable it (Scene > Rigid Body World)"
        )
    return world


def _baseline_objects(scene, kind=None):
    return [
        o
        for o in scene.objects
        if o.get(tags.BASELINE) is not None and (kind is None or o.get(tags.BASELINE) == kind)
    ]


def _refuse_duplicate(scene, kind):
    existing = _baseline_objects(scene, kind)
    if existing:
        raise CamDodgeError(
            f"The scene already has a '{kind}' baseline ('{existing[0].name}'): "
            "call remove_baselines first"
        )


def _mark(obj, kind):
    obj[tags.BASELINE] = kind
    # Keeps explode from taking the wall for a user's ground, and tells tools it is ours.
    obj[tags.HELPER] = f"BASELINE_{kind.upper()}"
    if hasattr(obj, "camdodge"):
        obj.camdodge.role = "HELPER"


def _parent_to_camera(obj, camera):
    """Parent so the child follows the camera's location and rotation but not its scale."""
    obj.parent = camera
    scale = np.array(camera.matrix_world.to_scale())
    inverse = np.diag([*(1.0 / np.where(np.abs(scale) > 1e-12, scale, 1.0)), 1.0])
    obj.matrix_parent_inverse = inverse.tolist()


def frame_half_extents(scene, camera, distance):
    """Half width and height (m) of the camera's frame at ``distance`` m in front of it,
    after sensor fit, render aspect and lens shift (the frame's farthest edges)."""
    return core_camera.frame_half_extents(camera_model(camera, scene), distance)


def _box_mesh(name, half_x, half_y, half_z):
    verts = [
        (x, y, z) for z in (-half_z, half_z) for y in (-half_y, half_y) for x in (-half_x, half_x)
    ]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    mesh.update()
    return mesh


def add_wall(scene=None, camera=None, *, distance=0.6, size=None):
    """Add an invisible passive wall ``distance`` m in front of the camera; returns it.

    The wall's front face is at ``distance``; it is ``WALL_THICKNESS_M`` thick and, unless
    ``size=(width, height)`` in metres is given, covers the frame at that distance with a
    10% margin. It follows the camera (parented, kinematic). Bake afterwards.

    Measured on the paper's shot (512 fragments): the frame-sized wall at 0.6 m still let 7
    fragments reach the camera's 0.35 m sphere around its edges, 1.5 m x 1 m let 3 through,
    3 m x 3 m none; pass ``size`` for a wall that shields the camera, not just the frame.
    """
    scene = scene or bpy.context.scene
    camera = resolve_camera(scene, camera)
    world = _require_world(scene)
    _refuse_duplicate(scene, "wall")
    if not np.isfinite(distance) or distance <= camera.data.clip_start:
        raise CamDodgeError(
            f"Wall distance must be beyond the camera's near clip ({camera.data.clip_start:g} m),"
            f" got {distance}"
        )
    if size is None:
        half_width, half_height = frame_half_extents(scene, camera, distance)
        half_width *= WALL_FRAME_MARGIN
        half_height *= WALL_FRAME_MARGIN
    else:
        size = np.asarray(size, dtype=np.float64).reshape(-1)
        if size.shape != (2,) or not np.all(np.isfinite(size)) or np.any(size <= 0.0):
            raise CamDodgeError(f"Wall size must be (width, height) in metres > 0, got {size}")
        half_width, half_height = size / 2.0

    if world.point_cache.is_baked:
        free_bake(scene)
    mesh = _box_mesh(WALL_NAME, half_width, half_height, WALL_THICKNESS_M / 2.0)
    wall = bpy.data.objects.new(WALL_NAME, mesh)
    try:
        _mark(wall, "wall")
        wall.hide_render = True
        wall.display_type = "WIRE"
        scene.collection.objects.link(wall)
        _parent_to_camera(wall, camera)
        # The camera looks down its local -Z.
        wall.location = (0.0, 0.0, -(distance + WALL_THICKNESS_M / 2.0))
        world.collection.objects.link(wall)
        body = wall.rigid_body
        body.type = "PASSIVE"
        body.kinematic = True
        body.collision_shape = "BOX"
        body.friction = 0.5
        body.restitution = 0.1
    except Exception:
        bpy.data.objects.remove(wall)
        bpy.data.meshes.remove(mesh)
        raise
    return wall


def _typical_mass(world):
    masses = [
        o.rigid_body.mass
        for o in world.collection.objects
        if o.rigid_body is not None and o.rigid_body.type == "ACTIVE"
    ]
    if not masses:
        raise CamDodgeError(
            "The rigid body world has no active bodies to repel: run Explode first, "
            "or pass a strength"
        )
    return float(np.median(masses))


def add_repel_field(
    scene=None,
    camera=None,
    *,
    strength=None,
    distance_max=2.0,
    shape="POINT",
    acceleration=REPEL_ACCELERATION_MPS2,
):
    """Add a repelling FORCE field at the camera (parented to it); returns the field empty.

    ``strength=None`` derives it from ``acceleration``: that many m/s^2 on a fragment of the
    world's median mass at ``REPEL_TUNING_DISTANCE_M`` from the lens (the artist's tuning,
    see ``REPEL_ACCELERATION_MPS2``). The falloff is inverse-square, ``(1 + r) ** -2``, and 0
    beyond ``distance_max`` m. Bake afterwards.
    """
    scene = scene or bpy.context.scene
    camera = resolve_camera(scene, camera)
    world = _require_world(scene)
    _refuse_duplicate(scene, "repel")
    if shape not in REPEL_SHAPES:
        raise CamDodgeError(f"Unknown field shape '{shape}': use one of {', '.join(REPEL_SHAPES)}")
    if not np.isfinite(distance_max) or distance_max <= 0.0:
        raise CamDodgeError(f"distance_max must be a number > 0 (metres), got {distance_max}")
    weights = world.effector_weights
    if weights.all <= 0.0 or weights.force <= 0.0:
        raise CamDodgeError(
            "The rigid body world's field weights (All or Force) are 0, so no field acts on "
            "it: raise them in Scene > Rigid Body World > Field Weights"
        )
    if strength is None:
        falloff = sphere_falloff(REPEL_TUNING_DISTANCE_M, REPEL_FALLOFF_POWER)
        strength = (
            repel_strength_for(acceleration, _typical_mass(world), simulation_fps(scene)) / falloff
        )
    elif not np.isfinite(strength) or strength <= 0.0:
        raise CamDodgeError(f"Repel strength must be a number > 0, got {strength}")

    if world.point_cache.is_baked:
        free_bake(scene)
    field_object = bpy.data.objects.new(REPEL_NAME, None)
    try:
        _mark(field_object, "repel")
        field_object.empty_display_type = "SPHERE"
        field_object.empty_display_size = 0.1
        scene.collection.objects.link(field_object)
        _parent_to_camera(field_object, camera)
        field_object.location = (0.0, 0.0, 0.0)
        # A new empty has no field settings until the toggle operator makes them.
        with bpy.context.temp_override(
            scene=scene, object=field_object, active_object=field_object
        ):
            bpy.ops.object.forcefield_toggle()
        settings = field_object.field
        settings.type = "FORCE"
        settings.shape = shape
        settings.strength = float(strength)
        settings.flow = 0.0  # no drag: a pure push
        settings.falloff_type = "SPHERE"
        settings.falloff_power = REPEL_FALLOFF_POWER
        settings.use_min_distance = False
        settings.use_max_distance = True
        settings.distance_max = float(distance_max)
        if weights.collection is not None:
            weights.collection.objects.link(field_object)
    except Exception:
        bpy.data.objects.remove(field_object)
        raise
    return field_object


def remove_baselines(scene=None):
    """Delete every baseline object (and its mesh) from the scene; returns how many."""
    scene = scene or bpy.context.scene
    baselines = _baseline_objects(scene)
    if not baselines:
        return 0
    world = scene.rigidbody_world
    if world is not None and world.point_cache.is_baked:
        free_bake(scene)
    for obj in baselines:
        data = obj.data
        bpy.data.objects.remove(obj)
        if isinstance(data, bpy.types.Mesh) and data.users == 0:
            bpy.data.meshes.remove(data)
    return len(baselines)
