"""Force actuators: saturated MOTOR constraints on the steered fragments (two or three each).

Why motors and not force fields (measured, docs/METHOD.md section 3):
Blender evaluates every force field for every body on every substep, so one field per
fragment made a 512-fragment bake 13x slower. A MOTOR constraint between a far passive
anchor and the fragment, with its target velocity saturated at +-1e4 m/s, pushes with
exactly ``motor_lin_max_impulse`` newtons along the constraint's X axis, costs about 20 us
per motor per frame whatever the body count, and touches nothing else in the shot.

Each fragment gets two motors along the camera's right and up axes when the camera never
turns (every push lies in its image plane), else three along world X, Y and Z
(``core.danger.push_axes``). The sign of the push is the sign of the
keyed target velocity (-1e4 pushes along +X), its size the keyed max impulse, and the
constraint is keyed off while it does not push (Bullet skips a disabled constraint; the shot
is the same to the bit). Keys are
CONSTANT and written only when a value changes, directly on the F-curves: setting the
property through RNA resets the simulation cache (and from a handler while the world
simulates, crashes Blender); keys do not, and they stay so that a later plain bake
reproduces the pass. What idle motors still cost a bake is their helper bodies and their
F-curves: at 512 fragments 176 of them make a bake about 5-10% slower, wherever they sit
(measured in paired rounds; the pushes of a dodged shot cost about as much again).

Timing, measured (tests/test_actuators.py): a value keyed at frame f pushes over the step
from f-1 to f, so a key written in ``frame_change_pre`` of f acts at once. That holds only
because each motor lives on a tiny passive body of the rigid body world with a keyed
transform: the world's step then waits for that object's animation. On a plain empty the
dependency graph does not order the two, and the key reached Bullet one step late in most
processes and on time in about 1 in 30 (measured over 40 processes each way).
"""

import bpy
import numpy as np

from .. import tags
from ..core import danger
from ..errors import CamDodgeError
from . import compat

ANCHOR_NAME = "CamDodge Anchor"
HOST_MESH_NAME = "CamDodge Motor Host"
COLLECTION_NAME = "CamDodge Actuators"
IMPULSE_PATH = "rigid_body_constraint.motor_lin_max_impulse"
VELOCITY_PATH = "rigid_body_constraint.motor_lin_target_velocity"
ENABLED_PATH = "rigid_body_constraint.enabled"
SATURATED_VELOCITY = 1e4
_FAST = {"FAST"}  # keyframe_points.insert: no handle recalculation per key
WORLD_AXES = danger.WORLD_AXES
# The anchor lives alone on the last collision layer, far below the shot.
ANCHOR_LAYER = 19
ANCHOR_LOCATION = (0.0, 0.0, -10000.0)
BROKEN_MOTORS = (
    "A CamDodge motor lost its anchor or its fragment (deleted by hand), and Blender can "
    "crash if the motors change now: save the file, restart Blender, reopen it and use "
    "Clear Dodge"
)
# Scenes (by pointer) whose motors were made in this session, so that Bullet may still hold
# them; motors read from a file were never handed to a Bullet world with a deleted body.
_scenes_with_live_bullet_motors = set()


def actuator_objects(scene):
    """Every object CamDodge made to push fragments in ``scene`` (motors, anchor, fields)."""
    return [obj for obj in scene.objects if tags.is_actuator(obj)]


def _ensure_collection(scene):
    collection = bpy.data.collections.get(COLLECTION_NAME)
    if collection is None:
        collection = bpy.data.collections.new(COLLECTION_NAME)
    if collection.name not in scene.collection.children:
        scene.collection.children.link(collection)
    collection.hide_render = True
    # Hide with the eye (the layer collection), not hide_viewport: objects disabled in the
    # viewport are not evaluated, and then their keyed motor settings would never apply.
    layer = _find_layer_collection(bpy.context.view_layer.layer_collection, collection.name)
    if layer is not None:
        layer.hide_viewport = True
    return collection


def _find_layer_collection(layer, name):
    if layer.name == name:
        return layer
    for child in layer.children:
        found = _find_layer_collection(child, name)
        if found is not None:
            return found
    return None


def motor_direction(host):
    """The world direction a motor host pushes along (+X of its constraint)."""
    direction = host.get(tags.MOTOR_DIRECTION)
    if direction is None:  # made before motors had free directions: world X, Y, Z
        direction = WORLD_AXES[host.get(tags.MOTOR_AXIS, 0)]
    return np.asarray(direction, dtype=float)


def _rotation_taking_x_to(direction):
    """Euler rotation turning a constraint's local +X (the motor's axis) onto ``direction``."""
    from mathutils import Vector

    return Vector(direction).to_track_quat("X", "Z").to_euler()


def tetrahedron(name, size):
    mesh = bpy.data.meshes.new(name)
    h = size / 2
    mesh.from_pydata(
        [(-h, -h, 0), (h, -h, 0), (0, h, 0), (0, 0, h)],
        [],
        [(0, 1, 2), (0, 1, 3), (1, 2, 3), (2, 0, 3)],
    )
    return mesh


def add_passive_body(obj, world):
    """Make ``obj`` a passive body alone on the actuators' collision layer."""
    world.collection.objects.link(obj)  # creates the rigid body data at once
    body = obj.rigid_body
    body.type = "PASSIVE"
    body.collision_collections = [i == ANCHOR_LAYER for i in range(20)]


def _make_anchor(scene, collection, rigidbody_world):
    anchor = bpy.data.objects.new(ANCHOR_NAME, tetrahedron(ANCHOR_NAME, 1.0))
    anchor.location = ANCHOR_LOCATION
    anchor[tags.ACTUATOR] = tags.ANCHOR
    anchor.hide_render = True
    collection.objects.link(anchor)
    add_passive_body(anchor, rigidbody_world)
    return anchor


def _idle_keys(impulse, velocity, enabled, start):
    """A motor's F-curves back to idle: no push (+axis), switched off, two CONSTANT keys
    each (at ``start`` and the frame before). From its third key on, a key inserted into an
    F-curve takes its neighbour's interpolation (Blender 4.2 to 5.0, tested), so ``write``
    never sets it: an RNA write per key, about a third of a key's cost in a frame handler."""
    frames = [start - 1, start]
    compat.set_keys(impulse, frames, [0.0, 0.0], "CONSTANT")
    compat.set_keys(velocity, frames, [-SATURATED_VELOCITY] * 2, "CONSTANT")
    compat.set_keys(enabled, frames, [0.0, 0.0], "CONSTANT")


class MotorBank:
    """Motors for ``fragments`` (M objects): ``write(frame, forces)`` keys (M,3) newtons."""

    def __init__(self, scene, fragments):
        self.scene = scene
        self.fragments = list(fragments)
        self.anchor = None
        self.motors = []  # (M, K) nested list of motor hosts, K = len(axes)
        self.axes = np.array(WORLD_AXES)  # (K, 3) world directions of the motors
        self._impulse_curves = []
        self._velocity_curves = []
        self._last = None

    @classmethod
    def create(cls, scene, fragments, axes=WORLD_AXES):
        """Create anchor and motors in ``scene``; the rigid body world must exist.

        ``axes``: orthonormal world directions (K,3), one motor per fragment for each. World
        X, Y, Z push any way; two axes spanning the camera's image plane are enough when the
        camera never turns (every push is along its right or up axis), a third fewer motors.
        """
        axes = np.asarray(axes, dtype=float)
        bank = cls(scene, fragments)
        bank.axes = axes
        rest = rest_locations(scene, bank.fragments)  # before anything is added
        _scenes_with_live_bullet_motors.add(scene.as_pointer())
        world = scene.rigidbody_world
        collection = _ensure_collection(scene)
        if world.constraints is None:
            world.constraints = bpy.data.collections.new("RigidBodyConstraints")
        bank.anchor = _make_anchor(scene, collection, world)
        host_mesh = tetrahedron(HOST_MESH_NAME, 0.002)
        for fragment, rest_location in zip(bank.fragments, rest, strict=True):
            row = []
            for axis, direction in enumerate(axes):
                name = f"CamDodge Motor {fragment.name} {'XYZ'[axis]}"
                host = bpy.data.objects.new(name, host_mesh)
                host[tags.ACTUATOR] = tags.MOTOR
                host[tags.MOTOR_FRAGMENT] = fragment.name
                host[tags.MOTOR_AXIS] = axis  # the order survives renaming in the outliner
                host[tags.MOTOR_DIRECTION] = [float(v) for v in direction]
                host.hide_render = True
                # The pivot must sit on the fragment's centre of mass when the world is built
                # (in the rest pose), or the push would also twist it.
                host.location = rest_location
                host.rotation_euler = _rotation_taking_x_to(direction)
                collection.objects.link(host)
                add_passive_body(host, world)
                # A keyed transform ties the host's animation (the motor keys included) to
                # the simulation step: without it Blender may apply a key one step late.
                compat.set_keys(
                    compat.ensure_fcurve(host, "location", 0), [0.0], [host.location.x], "CONSTANT"
                )
                world.constraints.objects.link(host)  # creates the constraint data
                constraint = host.rigid_body_constraint
                constraint.type = "MOTOR"
                constraint.object1 = bank.anchor
                constraint.object2 = fragment
                constraint.use_motor_lin = True
                constraint.use_motor_ang = False
                constraint.motor_lin_target_velocity = -SATURATED_VELOCITY
                constraint.motor_lin_max_impulse = 0.0
                constraint.enabled = False  # on only while it pushes (``write``)
                constraint.disable_collisions = True
                row.append(host)
            bank.motors.append(row)
        bank._bind_curves(reset=True)
        return bank

    @classmethod
    def find(cls, scene):
        """The bank already in ``scene`` (from an earlier pass or a saved file), or None."""
        anchor = next((o for o in actuator_objects(scene) if o[tags.ACTUATOR] == tags.ANCHOR), None)
        if anchor is None:
            return None
        # The constraint names the fragment even after either object was renamed by hand.
        by_fragment = {}
        for obj in actuator_objects(scene):
            constraint = obj.rigid_body_constraint
            if obj[tags.ACTUATOR] == tags.MOTOR and constraint is not None:
                fragment = constraint.object2 or scene.objects.get(obj[tags.MOTOR_FRAGMENT])
                if fragment is not None:
                    by_fragment.setdefault(fragment.name, (fragment, []))[1].append(obj)
        bank = cls(scene, [fragment for fragment, _ in by_fragment.values()])
        bank.anchor = anchor
        bank.motors = [
            sorted(hosts, key=lambda o: (o.get(tags.MOTOR_AXIS, 0), o.name))
            for _, hosts in by_fragment.values()
        ]
        directions = {}
        for hosts in bank.motors:
            for host in hosts:
                directions.setdefault(host.get(tags.MOTOR_AXIS, 0), motor_direction(host))
        bank.axes = np.array([directions[k] for k in sorted(directions)]).reshape(-1, 3)
        bank._bind_curves(reset=False)
        return bank

    def _bind_curves(self, reset):
        # Each motor's three F-curves, row-major (fragment, axis), and their key insertion
        # bound once: a frame handler keys hundreds of them at 4,096 fragments.
        self._impulse_curves, self._velocity_curves, self._enabled_curves = [], [], []
        for empty in (host for row in self.motors for host in row):
            impulse = compat.ensure_fcurve(empty, IMPULSE_PATH)
            velocity = compat.ensure_fcurve(empty, VELOCITY_PATH)
            enabled = compat.ensure_fcurve(empty, ENABLED_PATH)
            if reset:
                _idle_keys(impulse, velocity, enabled, self.scene.frame_start)
            self._impulse_curves.append(impulse)
            self._velocity_curves.append(velocity)
            self._enabled_curves.append(enabled)
        self._impulse_inserts = [c.keyframe_points.insert for c in self._impulse_curves]
        self._velocity_inserts = [c.keyframe_points.insert for c in self._velocity_curves]
        self._enabled_inserts = [c.keyframe_points.insert for c in self._enabled_curves]
        shape = (len(self.fragments), len(self.axes))
        self._last = np.zeros(shape) if reset else np.full(shape, np.nan)
        # The sign the velocity keys hold (+1: pushes along +axis), 0 when not known.
        self._sign = np.ones(shape) if reset else np.zeros(shape)
        # Motors with keys besides the idle ones (unknown for a bank found in a file: all).
        self._keyed = np.zeros(shape, dtype=bool) if reset else np.ones(shape, dtype=bool)
        # Whether the enabled keys hold the motor on (not known for a bank found in a file:
        # its first write keys them all).
        self._on = np.zeros(shape) if reset else np.full(shape, np.nan)

    def reset_keys(self):
        """Back to idle: its idle keys, as right after ``create``. Only the motors
        keyed since are rewritten (all of them for a bank found in a file): a rewind in
        live mode must not stall on thousands of idle ones."""
        for motor in np.flatnonzero(self._keyed).tolist():
            _idle_keys(
                self._impulse_curves[motor], self._velocity_curves[motor],
                self._enabled_curves[motor], self.scene.frame_start,
            )  # fmt: skip
        self._last[:] = 0.0
        self._sign[:] = 1.0
        self._keyed[:] = False
        self._on[:] = 0.0

    def write(self, frame, forces):
        """Key world-space ``forces`` (M,3) in newtons at ``frame``: the push over the step into it.

        Each force is split along the motors' axes (exact for a force in their span). Only
        changed values get a key, the direction (the velocity's sign) only when it flips,
        and the constraint's ``enabled`` only when the push starts or stops: idle motors
        cost nothing to write, a steady push one key a frame (a key costs about 5 us,
        hundreds change a frame at 4,096 fragments in live mode). A motor is switched off
        while it does not push: Bullet then skips it (an idle one on costs its solver rows
        every substep; off, the same shot to the bit, measured), 3-5% of a bake at 512.
        """
        forces = np.asarray(forces, dtype=np.float64) @ self.axes.T  # (M, K) per motor
        # ~np.isclose(rtol=1e-6, atol=1e-9) in a third of its time; NaN (a found bank's
        # unknown last value) counts as changed
        changed = ~(np.abs(forces - self._last) <= 1e-9 + 1e-6 * np.abs(self._last))
        signs = np.where(forces >= 0.0, 1.0, -1.0)
        flipped = changed & (forces != 0.0) & (signs != self._sign)  # no push: no direction
        changed_at = np.flatnonzero(changed)
        sizes = np.abs(forces.ravel()[changed_at]).tolist()
        for motor, size in zip(changed_at.tolist(), sizes, strict=True):
            self._impulse_inserts[motor](frame, size, options=_FAST)  # CONSTANT: _idle_keys
        flipped_at = np.flatnonzero(flipped)
        velocities = (-SATURATED_VELOCITY * signs.ravel()[flipped_at]).tolist()
        for motor, velocity in zip(flipped_at.tolist(), velocities, strict=True):
            self._velocity_inserts[motor](frame, velocity, options=_FAST)
        on = (forces != 0.0).astype(float)
        toggled = changed & (on != self._on)
        toggled_at = np.flatnonzero(toggled)
        for motor, value in zip(toggled_at.tolist(), on.ravel()[toggled_at].tolist(), strict=True):
            self._enabled_inserts[motor](frame, value, options=_FAST)
        self._last[changed] = forces[changed]
        self._sign[flipped] = signs[flipped]
        self._on[toggled] = on[toggled]
        self._keyed |= changed
        return int(changed.sum())

    def keyed_forces(self, frame):
        """(M,3) world forces the keys give at ``frame``: what a plain re-bake will apply."""
        out = np.zeros(len(self._impulse_curves))
        for motor, (impulse, velocity, enabled) in enumerate(
            zip(self._impulse_curves, self._velocity_curves, self._enabled_curves, strict=True)
        ):
            on = not len(enabled.keyframe_points) or enabled.evaluate(frame) >= 0.5
            out[motor] = impulse.evaluate(frame) * -np.sign(velocity.evaluate(frame)) * on
        return out.reshape(len(self.fragments), len(self.axes)) @ self.axes


def rest_locations(scene, fragments):
    """Where each body's centre of mass is when the world is built: explode's rest pose
    for its fragments, else the body's origin at the cache start (Bullet puts a Blender
    body's centre of mass on its object origin, whatever the mesh: measured)."""
    from .world import read_matrices

    rest = [f.get(tags.REST_LOCATION) for f in fragments]  # written by stages.explode
    others = [f for f, r in zip(fragments, rest, strict=True) if r is None]
    if others:
        start = scene.rigidbody_world.point_cache.frame_start
        origins = iter(read_matrices(others, [start], scene)[0, :, :3, 3])
        rest = [tuple(r) if r is not None else tuple(next(origins)) for r in rest]
    return [tuple(r) for r in rest]


def remove_actuators(scene):
    """Delete every motor, the anchor, every field (blender/fields.py) and their keys; True
    when anything was removed."""
    objects = actuator_objects(scene)
    world = scene.rigidbody_world
    if scene.as_pointer() in _scenes_with_live_bullet_motors and _has_broken_constraints(objects):
        # Bullet still holds those motors on the freed body: removing them, a bake, undo,
        # even opening another file can then crash Blender (4.2 and 5.0, measured: some
        # runs). A fresh Blender session builds its world from the file and is safe.
        raise CamDodgeError(BROKEN_MOTORS)
    actions = {o.animation_data.action for o in objects if o.animation_data} - {None}
    meshes = {o.data for o in objects} - {None}
    _delete_objects(scene, objects)
    world = scene.rigidbody_world
    # One batch: each single remove scans every datablock's users (O(n^2) over thousands).
    # Even an empty batch tags the whole dependency graph for a rebuild (the next frame
    # change then took 60 ms instead of 4 at 512 fragments), and every dodge asks first.
    unused = [d for d in (*actions, *meshes) if d.users == 0]
    if unused:
        bpy.data.batch_remove(unused)
    collection = bpy.data.collections.get(COLLECTION_NAME)
    if collection is not None and not collection.all_objects:
        bpy.data.collections.remove(collection)
    _remove_empty_field_collections()
    if world is not None and world.constraints is not None and not world.constraints.objects:
        constraints = world.constraints
        world.constraints = None
        if constraints.users == 0:
            bpy.data.collections.remove(constraints)
    return bool(objects)


def _remove_empty_field_collections():
    """Delete CamDodge's field collections (blender/fields.py) that hold no object any more."""
    for collection in list(bpy.data.collections):
        if collection.get(tags.ACTUATOR) == tags.FIELDS_COLLECTION and not collection.all_objects:
            bpy.data.collections.remove(collection)


def forget_session_motors():
    """After a file load no Bullet world holds motors of this session (load_post)."""
    _scenes_with_live_bullet_motors.clear()


def has_broken_motors(scene):
    """Whether a motor of ``scene`` lost its anchor or its fragment (deleted by hand)."""
    return _has_broken_constraints(actuator_objects(scene))


def _has_broken_constraints(objects):
    for obj in objects:
        constraint = obj.rigid_body_constraint
        if constraint is not None and (constraint.object1 is None or constraint.object2 is None):
            return True
    return False


def _delete_objects(scene, objects):
    """Delete the actuators, taking each constraint out of the Bullet world first.

    Bullet keeps pointers to the constraints of its world: ``bpy.data.objects.remove`` on a
    motor it still holds crashed Blender 4.2 at a later bake, and removing the whole world
    first crashed 5.0. Blender's ``rigidbody.constraint_remove`` takes the constraint out
    properly. It is called through ``_bpy.ops.call``, the C entry behind ``bpy.ops``:
    the Python wrapper updates the view layer before and after every call, which made it
    O(objects) per motor (130 ms each at 700 objects); this way the graph is updated once.
    The objects themselves go in one ``bpy.data.batch_remove``: removing them one by one
    scans every datablock's users each time, 20 s for live mode's 3,600 helpers at 1,728
    fragments; membership is tested against sets for the same reason (``name in
    collection`` walks it).
    """
    import _bpy

    if not objects:  # (every dodge asks first: the update below costs 50 ms at 512 fragments)
        return
    view_layer = bpy.context.view_layer
    gone = {o.as_pointer() for o in objects}
    active = view_layer.objects.active
    if active is not None and active.as_pointer() in gone:
        active = None
    in_view_layer = {o.as_pointer() for o in view_layer.objects}
    try:
        for obj in objects:
            if obj.rigid_body_constraint is not None and obj.as_pointer() in in_view_layer:
                view_layer.objects.active = obj
                _bpy.ops.call("RIGIDBODY_OT_constraint_remove", {}, "EXEC_DEFAULT")
    finally:
        view_layer.objects.active = active
    world = scene.rigidbody_world
    if world is not None and world.collection is not None:
        bodies = {o.as_pointer() for o in world.collection.objects}
        for obj in objects:
            if obj.as_pointer() in bodies:
                world.collection.objects.unlink(obj)
    bpy.data.batch_remove(objects)
    view_layer.update()
