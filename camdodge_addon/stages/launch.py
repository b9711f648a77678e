"""The launch: keys that give each fragment its exact velocity at the blast frame.

How the launch works (method ``HANDOFF``, the default): each fragment is *kinematic*
(animated) until just after the blast, and its animation moves it by ``v / fps`` over the
blast frame; when it turns dynamic Bullet carries on with the velocity it had as an
animated body. Mass plays no part, so the velocities are exact. Timeline, for blast frame
``S``: location keyed at ``S`` (rest) and ``S + 1`` (rest + v/fps), rotation likewise for
the spin, ``rigid_body.kinematic`` keyed True at ``S + 1`` and False from ``S + 2``. So a
fragment is at rest up to frame ``S`` and at ``rest + k * v / fps`` (plus gravity from
``S + 1`` on) at frame ``S + k``. The ``FIELD`` method instead holds each fragment
kinematic at its rest (one held location key) and fires a FORCE field for one frame:
velocities are then ``strength / (mass * fps**2)`` along the rays from the centre, so they
depend on mass and ignore randomness, upward bias and spin.
"""

import bpy
import numpy as np

from .. import tags
from ..blender import compat, motors
from ..core import blast, rotations

FIELD_NAME = "CamDodge Blast Field"


def clear_launch_keys(obj):
    for index in range(3):
        compat.remove_fcurve(obj, "location", index)
        compat.remove_fcurve(obj, "rotation_euler", index)
    for index in range(4):
        compat.remove_fcurve(obj, "rotation_quaternion", index)


def set_rests(objects, locations, quaternions):
    """Put each object at its rest pose and remember it (the Euler angles in one go)."""
    current = np.array([tuple(o.rotation_euler) for o in objects]).reshape(-1, 3)
    eulers = rotations.quaternions_to_euler_xyz(quaternions, compatible_with=current)
    for obj, location, quaternion, euler in zip(
        objects, locations, quaternions, eulers, strict=True
    ):
        obj[tags.REST_LOCATION] = list(map(float, location))
        obj[tags.REST_ROTATION] = list(map(float, quaternion))
        obj.location = location
        if obj.rotation_mode == "QUATERNION":
            obj.rotation_quaternion = quaternion
        elif obj.rotation_mode == "XYZ":
            obj.rotation_euler = euler


def write_handoff_keys(fragments, rest_loc, rest_quat, velocities, omegas, start, fps, warnings):
    """Location/rotation keys at start, start+1 and the kinematic switch after them."""
    moved = rest_loc + velocities / fps
    turned = blast.handoff_rotations(rest_quat, omegas, fps)
    rest_euler = rotations.quaternions_to_euler_xyz(rest_quat)
    turned_euler = rotations.quaternions_to_euler_xyz(turned, compatible_with=rest_euler)
    # Keep quaternion keys on the short arc.
    turned_quat = turned * np.where(np.sum(turned * rest_quat, axis=1) < 0.0, -1.0, 1.0)[:, None]
    key_frames = (start, start + 1)
    skipped_spin = []
    set_rests(fragments, rest_loc, rest_quat)
    for i, obj in enumerate(fragments):
        clear_launch_keys(obj)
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


def write_field_launch(scene, world, fragments, rest_loc, rest_quat, center, speed, start, fps):
    """Kinematic hold until the blast, then one frame of a FORCE field at the centre.

    Returns the velocities the field gives (strength / (mass * fps^2) along each ray), with
    the strength chosen so a fragment of the mean mass gets ``speed``.
    """
    set_rests(fragments, rest_loc, rest_quat)
    for obj, location in zip(fragments, rest_loc, strict=True):
        clear_launch_keys(obj)
        # A held location key: without a transform key the depsgraph does not order the
        # fragment's animation before the world's step, and in some processes the kinematic
        # flag then switched one frame late (measured: 4 of 12 runs on 4.2, one fragment).
        for axis in range(3):
            fcurve = compat.ensure_fcurve(obj, "location", axis)
            compat.set_keys(fcurve, [start], [location[axis]], interpolation="CONSTANT")
        fcurve = compat.ensure_fcurve(obj, "rigid_body.kinematic", 0)
        compat.set_keys(fcurve, (start, start + 1), (1.0, 0.0), interpolation="CONSTANT")
    masses = np.array([o.rigid_body.mass for o in fragments])
    strength = float(speed * masses.mean() * fps * fps)
    blast_field = tags.find_helper(scene.objects, tags.BLAST_FIELD)
    if blast_field is None:
        # A tiny passive body alone on the actuators' collision layer, with a keyed transform:
        # only then does the world's step wait for the field's keyed strength (on a plain
        # empty it acted one frame off in some processes; see blender/motors.py).
        blast_field = bpy.data.objects.new(FIELD_NAME, motors.tetrahedron(FIELD_NAME, 0.002))
        blast_field[tags.HELPER] = tags.BLAST_FIELD
        blast_field.hide_render = True
        if hasattr(blast_field, "camdodge"):
            blast_field.camdodge.role = "HELPER"
        scene.collection.objects.link(blast_field)
        motors.add_passive_body(blast_field, world)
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
