"""The shot's bodies: which rigid bodies are the debris, and when each turns free.

Every active, enabled mesh body of the world is debris unless it is one of CamDodge's
helpers; a body still animated (kinematic) at the cache's end is not. Keys that move a body
over the cache's first step make its bakes differ (``moving_at_cache_start``).
"""

import math

import numpy as np

from .. import tags
from ..errors import CamDodgeError
from . import compat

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
