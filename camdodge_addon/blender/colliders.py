"""The shot's passive colliders as the prediction's ground (``core.ground.HeightField``).

Read once per shot: every passive, static rigid body the debris can collide with (it shares
a collision collection with one of the fragments), except the fragments themselves and
CamDodge's actuators and baselines, as world-space triangles of the shape Bullet gives it:
the bounding box for Box, the evaluated mesh otherwise (a convex hull's vertical spans are
its mesh's for a convex mesh; a concave one is taken as its surfaces, the side that lets a
fragment fly on a little longer).
"""

import bpy
import numpy as np
from mathutils import Vector

from .. import tags
from ..core import ground
from . import compat

#: The field covers the colliders no further than this from the debris (m) in X and Y.
REACH_M = 30.0


def _animated(obj):
    if obj.rigid_body.kinematic:
        return True
    fcurve = compat.find_fcurve(obj, "rigid_body.kinematic")
    return fcurve is not None and len(fcurve.keyframe_points) > 0


def _layers(obj):
    return np.array(obj.rigid_body.collision_collections, dtype=bool)


def passive_colliders(scene, fragments):
    """The passive, static, enabled rigid bodies the fragments can collide with."""
    world = scene.rigidbody_world
    own = {o.as_pointer() for o in fragments}
    debris_layers = np.zeros(20, dtype=bool)
    for obj in fragments:
        debris_layers |= _layers(obj)
    colliders = []
    for obj in world.collection.objects:
        body = obj.rigid_body
        if body is None or body.type != "PASSIVE" or not body.enabled or obj.type != "MESH":
            continue
        if obj.as_pointer() in own or tags.is_actuator(obj) or obj.get(tags.BASELINE) is not None:
            continue
        if _animated(obj) or not (_layers(obj) & debris_layers).any():
            continue
        colliders.append(obj)
    return colliders


def _world(points, matrix):
    matrix = np.array(matrix, dtype=np.float64)
    return points @ matrix[:3, :3].T + matrix[:3, 3]


def collider_triangles(obj, depsgraph=None):
    """(T,3,3) world-space triangles of the shape Bullet gives ``obj`` (``depsgraph``: for
    a mesh with modifiers)."""
    if obj.rigid_body.collision_shape == "BOX":
        corners = np.array([tuple(c) for c in obj.bound_box], dtype=np.float64)
        box = ground.box_triangles(corners.min(axis=0), corners.max(axis=0))
        return _world(box, obj.matrix_world)
    # The mesh itself when no modifier changes it: evaluating the depsgraph may step the
    # rigid body world (and outdate its cache).
    evaluated = obj.evaluated_get(depsgraph) if obj.modifiers else None
    mesh = obj.data if evaluated is None else evaluated.to_mesh()
    try:
        mesh.calc_loop_triangles()
        co = np.empty(len(mesh.vertices) * 3, dtype=np.float64)
        mesh.vertices.foreach_get("co", co)
        corners = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int64)
        mesh.loop_triangles.foreach_get("vertices", corners)
    finally:
        if evaluated is not None:
            evaluated.to_mesh_clear()
    return _world(co.reshape(-1, 3), obj.matrix_world)[corners.reshape(-1, 3)]


def _level_top(obj):
    """The height of ``obj``'s top when it is level (a box Bullet keeps upright, or a mesh
    whose every vertex lies at one height), else None; read without building its field."""
    matrix = np.array(obj.matrix_world, dtype=np.float64)
    if obj.rigid_body.collision_shape == "BOX":
        upright = np.allclose(matrix[2, :2], 0.0) and np.allclose(matrix[:2, 2], 0.0)
        if not upright:
            return None
        corners = np.array([tuple(c) for c in obj.bound_box], dtype=np.float64)
        return float((corners @ matrix[2, :3] + matrix[2, 3]).max())
    if obj.modifiers:
        return None
    co = np.empty(len(obj.data.vertices) * 3, dtype=np.float64)
    obj.data.vertices.foreach_get("co", co)
    heights = co.reshape(-1, 3) @ matrix[2, :3] + matrix[2, 3]
    return float(heights[0]) if len(heights) and np.ptp(heights) <= ground.MERGE_GAP_M else None


def level_height(colliders):
    """The one height of the colliders' tops when every one is level (``_level_top``) and
    they all lie at it: a floor, whose field ``ground.from_solids`` would find flat at that
    height (each cell one layer). None otherwise."""
    tops = [_level_top(obj) for obj in colliders]
    if not tops or None in tops or np.ptp(tops) > ground.MERGE_GAP_M:
        return None
    return tops[0]


def ground_field(scene, fragments, debris_box, colliders=None):
    """The colliders' HeightField over the debris' reach, or None when there are none.

    ``debris_box``: ((x0, y0), (x1, y1)) of the debris now; the field covers the colliders
    within REACH_M of it. ``colliders``: ``passive_colliders`` when already read."""
    if colliders is None:
        colliders = passive_colliders(scene, fragments)
    if not colliders:
        return None
    modified = any(obj.modifiers for obj in colliders)
    depsgraph = bpy.context.evaluated_depsgraph_get() if modified else None
    solids = [collider_triangles(obj, depsgraph) for obj in colliders]
    every = np.concatenate([s.reshape(-1, 3) for s in solids if len(s)] or [np.zeros((0, 3))])
    if not len(every):
        return None
    low = np.maximum(every[:, :2].min(axis=0), np.asarray(debris_box[0]) - REACH_M)
    high = np.minimum(every[:, :2].max(axis=0), np.asarray(debris_box[1]) + REACH_M)
    if (high < low).any():
        return None
    return ground.from_solids(solids, bounds=(low, high))


def shot_gravity(scene):
    """The gravity Bullet applies (m/s^2), as a 3-vector."""
    if not scene.use_gravity:
        return np.zeros(3)
    weight = scene.rigidbody_world.effector_weights.gravity
    return np.array(scene.gravity, dtype=float) * weight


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
    solids = passive_colliders(scene, fragments)
    if not solids or level_height(solids) is not None:
        return plane  # a floor: no field to build (a tenth of a second at the default grid)
    corners = np.concatenate([
        np.array([obj.matrix_world @ Vector(c) for c in obj.bound_box]) for obj in fragments
    ])  # fmt: skip
    box = (corners[:, :2].min(axis=0), corners[:, :2].max(axis=0))
    field = ground_field(scene, fragments, box, solids)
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


def friction_decelerations(scene, fragments, gravity):
    """(slide (N,), rest (N,)) m/s^2 from Bullet's combined friction (the product of the two
    bodies') times gravity. slide: what slows each fragment while it slides on the ground,
    against the slipperiest passive collider, halved for rolling and bouncing debris (the
    safe side: it slides farther); rest: the whole of friction's hold on it at rest,
    against the grippiest one (what a push sliding it aside must overcome)."""
    own = np.array([o.rigid_body.friction for o in fragments], dtype=float)
    passive = [o.rigid_body.friction for o in passive_colliders(scene, fragments)]
    g = float(np.linalg.norm(gravity))
    slide = SLIDE_FRICTION_SHARE * (own * min(passive, default=1.0) * g)
    return slide, own * max(passive, default=1.0) * g
