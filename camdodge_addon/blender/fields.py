"""Force-field actuators: one keyed WIND field per steered fragment (``actuator="FIELDS"``).

The alternative to the motors (``motors.py``) for artists who want to see, select, key and
delete what pushes their debris. Same interface as ``motors.MotorBank`` (create, find,
write, reset_keys, keyed_forces, fragments), so the controller drives either.

Each field is a WIND field with shape POINT (it pushes along its own Z axis, whatever the
body's offset), flow 0 (no drag), a SPHERE falloff of power 0 and a max distance: it pushes
with ``strength / fps`` newtons (BLENDER_NOTES.md) every body whose centre lies within
``distance_max`` of the field, nothing beyond. Blender takes a field's location and strength
once per frame, so on each frame it pushes, the controller's state decides where the field
sits: at the fragment's predicted mid-step position, with a reach of half the step it
travels plus a quarter of its radius (``reach``); its strength, direction (rotation) and reach are
keyed on that frame and its strength is keyed back to 0 when the push ends. A zero-strength
field costs about a tenth of an active one (BLENDER_NOTES.md). Neighbours that come inside
the reach are pushed too: ``spill_delta_v`` measures that from the trajectories, and the
evaluation counts it as effort.

Timing: like the motors, each field lives on a tiny passive body alone on the actuators'
collision layer with a keyed transform, so the world's step waits for the field's keys and a
key written in ``frame_change_pre`` of f acts on the step into f.
"""

import bpy
import numpy as np

from .. import tags
from . import compat, motors
from .world import simulation_fps

FIELD_MESH_NAME = "CamDodge Field Host"
COLLECTION_PREFIX = "CamDodge Fields"
STRENGTH_PATH = "field.strength"
REACH_PATH = "field.distance_max"
# The reach of a field: half the step its fragment's centre travels, times REACH_SLACK
# (velocity-estimate error), plus the fragment's radius times RADIUS_FACTOR. Blender tests
# the body's centre only, so the whole radius is not needed; a smaller reach spills less
# onto neighbours (measured on the shipped shots, docs/RESULTS.md).
RADIUS_FACTOR = 0.25
REACH_SLACK = 1.1
# Fields live on tiny passive bodies (as the motors do) so their keys act on time; plain
# empties passed the 5% test in 3 of 3 processes but were not measured over many.
PASSIVE_HOSTS = True


def bank_class(actuator):
    """The bank for settings.DodgeOptions.actuator: MOTORS or FIELDS."""
    return FieldBank if actuator == "FIELDS" else motors.MotorBank


def find_bank(scene):
    """The actuators already in ``scene`` (motors or fields), or None."""
    return motors.MotorBank.find(scene) or FieldBank.find(scene)


def field_objects(scene):
    """Every field CamDodge made to push fragments in ``scene``."""
    return [o for o in motors.actuator_objects(scene) if o[tags.ACTUATOR] == tags.FIELD]


def collection_name(scene):
    """The fields' collection, named after the shot (its scene)."""
    return f"{COLLECTION_PREFIX} {scene.name}"


def _ensure_collection(scene):
    name = collection_name(scene)
    collection = bpy.data.collections.get(name)
    if collection is None:
        collection = bpy.data.collections.new(name)
        collection[tags.ACTUATOR] = tags.FIELDS_COLLECTION
    if collection.name not in scene.collection.children:
        scene.collection.children.link(collection)
    collection.hide_render = True
    return collection


def _add_field_settings(obj):
    """Give ``obj`` force-field settings (a new object has none; the toggle creates them)."""
    import _bpy

    view_layer = bpy.context.view_layer
    active = view_layer.objects.active
    view_layer.objects.active = obj
    try:
        # The C entry behind bpy.ops: no view-layer update per call (see motors._delete_objects).
        _bpy.ops.call("OBJECT_OT_forcefield_toggle", {}, "EXEC_DEFAULT")
    finally:
        view_layer.objects.active = active


def _rotation_taking_z_to(direction):
    from mathutils import Vector

    return Vector(direction).to_track_quat("Z", "Y").to_euler()


def _z_axes(euler):
    """(F,3) world Z axes of XYZ Euler rotations (F,3)."""
    x, y, z = euler[:, 0], euler[:, 1], euler[:, 2]
    return np.stack(
        [
            np.cos(z) * np.sin(y) * np.cos(x) + np.sin(z) * np.sin(x),
            np.sin(z) * np.sin(y) * np.cos(x) - np.cos(z) * np.sin(x),
            np.cos(y) * np.cos(x),
        ],
        axis=1,
    )


def _keyed_velocity(fragment, frame, fps):
    """Velocity over the step into ``frame`` from the fragment's location keys (0 if none)."""
    out = np.zeros(3)
    for axis in range(3):
        fcurve = compat.find_fcurve(fragment, "location", axis)
        if fcurve is not None:
            out[axis] = (fcurve.evaluate(frame) - fcurve.evaluate(frame - 1)) * fps
    return out


def reach(radius, speed, dt):
    """The field's max distance: a quarter of the fragment's radius plus half its step."""
    return RADIUS_FACTOR * radius + REACH_SLACK * 0.5 * speed * dt


class FieldBank:
    """Fields for ``fragments`` (M objects): ``write(frame, forces)`` keys (M,3) newtons."""

    def __init__(self, scene, fragments):
        self.scene = scene
        self.fragments = list(fragments)
        self.fields = []  # (M,) field objects, row for row with fragments
        self.radii = np.zeros(len(self.fragments))
        self.rests = None  # (M,) where each fragment is when the world is built
        self.fps = simulation_fps(scene)
        self._curves = []  # per field: {path or (path, index): fcurve}
        self._pushing = np.zeros(len(self.fragments), dtype=bool)
        self._previous = None  # (frame, positions (M,3)) seen at the last write

    @classmethod
    def create(cls, scene, fragments, axes=None):
        """One field per fragment in the shot's field collection; ``axes`` is not needed
        (a field pushes any way) and accepted for the MotorBank interface."""
        from .geometry import bounding_radii

        bank = cls(scene, fragments)
        world = scene.rigidbody_world
        collection = _ensure_collection(scene)
        weights_collection = world.effector_weights.collection
        host_mesh = motors.tetrahedron(FIELD_MESH_NAME, 0.002)
        bank.radii = np.asarray(bounding_radii(bank.fragments), dtype=float)
        # Before anything is added; kept: reset_keys runs inside frame handlers, where no
        # frame may be read back.
        rests = bank.rests = motors.rest_locations(scene, bank.fragments)
        for fragment, radius, rest in zip(bank.fragments, bank.radii, rests, strict=True):
            name = f"CamDodge Field {fragment.name}"
            obj = bpy.data.objects.new(name, host_mesh if PASSIVE_HOSTS else None)
            obj[tags.ACTUATOR] = tags.FIELD
            obj[tags.MOTOR_FRAGMENT] = fragment.name
            obj.hide_render = True
            if hasattr(obj, "camdodge"):
                obj.camdodge.role = "HELPER"
            obj.location = rest
            collection.objects.link(obj)
            if PASSIVE_HOSTS:
                motors.add_passive_body(obj, world)
            _add_field_settings(obj)
            field = obj.field
            field.type = "WIND"
            field.shape = "POINT"
            field.flow = 0.0
            field.noise = 0.0
            field.falloff_type = "SPHERE"
            field.falloff_power = 0.0
            field.use_max_distance = True
            field.distance_max = float(reach(radius, 0.0, 0.0))
            field.strength = 0.0
            field.apply_to_location = True
            field.apply_to_rotation = False
            if weights_collection is not None and obj.name not in weights_collection.objects:
                weights_collection.objects.link(obj)
            bank.fields.append(obj)
        bank._bind_curves(reset=True)
        return bank

    @classmethod
    def find(cls, scene):
        """The bank already in ``scene`` (from an earlier pass or a saved file), or None."""
        from .geometry import bounding_radii

        found = []
        for obj in field_objects(scene):
            fragment = scene.objects.get(obj.get(tags.MOTOR_FRAGMENT, ""))
            if fragment is not None:
                found.append((fragment, obj))
        if not found:
            return None
        bank = cls(scene, [fragment for fragment, _ in found])
        bank.fields = [obj for _, obj in found]
        bank.radii = np.asarray(bounding_radii(bank.fragments), dtype=float)
        bank._bind_curves(reset=False)
        return bank

    def _paths(self):
        yield STRENGTH_PATH, 0
        yield REACH_PATH, 0
        for axis in range(3):
            yield "location", axis
        for axis in range(3):
            yield "rotation_euler", axis

    def _bind_curves(self, reset):
        self._curves = []
        start = self.scene.frame_start
        if reset and self.rests is None:
            self.rests = motors.rest_locations(self.scene, self.fragments)
        rests = self.rests
        for i, (obj, radius) in enumerate(zip(self.fields, self.radii, strict=True)):
            curves = {key: compat.ensure_fcurve(obj, *key) for key in self._paths()}
            if reset:
                rest = rests[i]
                values = {(STRENGTH_PATH, 0): 0.0, (REACH_PATH, 0): reach(radius, 0.0, 0.0)}
                for axis in range(3):
                    values["location", axis] = rest[axis]
                    values["rotation_euler", axis] = 0.0
                for key, fcurve in curves.items():
                    compat.set_keys(fcurve, [start], [values[key]], "CONSTANT")
            self._curves.append(curves)
        self._pushing = np.zeros(len(self.fragments), dtype=bool)
        self._previous = None

    def reset_keys(self):
        """Back to idle: one zero-strength key per field, as right after ``create``."""
        self._bind_curves(reset=True)

    def _key(self, row, key, frame, value):
        point = self._curves[row][key].keyframe_points.insert(frame, value, options={"FAST"})
        point.interpolation = "CONSTANT"

    def _state(self, frame):
        """Positions of the bank's fragments now (the end of frame-1) and their velocity."""
        positions = np.array([f.matrix_world.translation for f in self.fragments], dtype=float)
        if self._previous is not None and self._previous[0] == frame - 1:
            velocities = (positions - self._previous[1]) * self.fps
        else:  # the first push: the step before is the launch's hand-off, read from its keys
            velocities = np.array([_keyed_velocity(f, frame - 1, self.fps) for f in self.fragments])
        self._previous = (frame, positions)
        return positions, velocities

    def write(self, frame, forces):
        """Key world-space ``forces`` (M,3) in newtons at ``frame``: the push over the step into
        it. A pushing field is placed at its fragment's predicted mid-step position; an idle
        one gets a zero strength key once. Returns the number of fields keyed."""
        forces = np.asarray(forces, dtype=np.float64)
        positions, velocities = self._state(frame)
        gravity = np.asarray(self.scene.gravity, dtype=float)
        if not self.scene.use_gravity:
            gravity = np.zeros(3)
        dt = 1.0 / self.fps
        # The step's mid-point: the body sweeps +-v dt / 2 around it.
        velocities = velocities + gravity * dt / 2  # the finite difference lags half a step
        centres = positions + velocities * dt / 2 + gravity * dt * dt / 8
        sizes = np.linalg.norm(forces, axis=1)
        pushing = sizes > 1e-9
        keyed = 0
        for row in np.flatnonzero(pushing | self._pushing):
            if not pushing[row]:
                self._key(row, (STRENGTH_PATH, 0), frame, 0.0)
                keyed += 1
                continue
            direction = forces[row] / sizes[row]
            speed = float(np.linalg.norm(velocities[row]))
            self._key(row, (STRENGTH_PATH, 0), frame, float(sizes[row] * self.fps))
            self._key(row, (REACH_PATH, 0), frame, float(reach(self.radii[row], speed, dt)))
            euler = _rotation_taking_z_to(direction)
            for axis in range(3):
                self._key(row, ("location", axis), frame, float(centres[row, axis]))
                self._key(row, ("rotation_euler", axis), frame, float(euler[axis]))
            keyed += 1
        self._pushing = pushing
        return keyed

    def keyed_forces(self, frame):
        """(M,3) world forces the keys give at ``frame`` on each field's own fragment."""
        out = np.zeros((len(self.fragments), 3))
        for row, curves in enumerate(self._curves):
            strength = curves[STRENGTH_PATH, 0].evaluate(frame)
            euler = np.array([[curves["rotation_euler", a].evaluate(frame) for a in range(3)]])
            out[row] = strength / self.fps * _z_axes(euler)[0]
        return out

    def keyed_fields(self, frames):
        """Per field, the keyed (strength (F,), centre (F,3), reach (F,), Z axis (F,3))."""
        frames = np.asarray(frames, dtype=float)
        step = compat.step_curve  # the keys read in bulk (CONSTANT interpolation)
        out = []
        for curves in self._curves:
            strength = step(curves[STRENGTH_PATH, 0], frames)
            reach_m = step(curves[REACH_PATH, 0], frames)
            centre = np.stack([step(curves["location", a], frames) for a in range(3)], 1)
            rotation = [step(curves["rotation_euler", a], frames) for a in range(3)]
            euler = np.stack(rotation, 1)
            out.append((strength, centre, reach_m, _z_axes(euler)))
        return out


def spill_delta_v(scene, bank, fragments, frames, positions, masses, substeps):
    """(F,N,3) velocity every field adds to every fragment over the step into each frame.

    What Blender applies: each substep, a body whose centre is within the field's reach gets
    strength / fps newtons along the field's Z. The body's path over a step is taken straight
    between the two frames, sampled at the start of each of Bullet's substeps.
    """
    frames = np.asarray(frames)
    fps = simulation_fps(scene)
    delta_v = np.zeros((len(frames), len(fragments), 3))
    if len(frames) < 2:
        return delta_v
    fractions = np.arange(substeps) / substeps  # (S,)
    start, end = positions[:-1], positions[1:]  # steps into frames[1:]
    for strength, centre, reach_m, axis in bank.keyed_fields(frames):
        for i in np.flatnonzero(strength[1:] > 0):
            f = i + 1
            path = start[i][None] + fractions[:, None, None] * (end[i] - start[i])[None]  # S,N,3
            inside = np.linalg.norm(path - centre[f], axis=2) <= reach_m[f]
            share = inside.mean(axis=0)  # (N,) fraction of the substeps pushed
            accel = strength[f] / fps / masses  # (N,) m/s^2
            delta_v[f] += (share * accel / fps)[:, None] * axis[f][None]
    return delta_v


def effort(shot, positions):
    """(total added velocity m/s, fragments touched) the fields of ``shot`` gave, spill included."""
    from ..core import metrics

    bank = FieldBank.find(shot.scene)
    if bank is None:
        return 0.0, 0
    delta_v = spill_delta_v(
        shot.scene, bank, shot.fragments, shot.frames, positions, shot.masses, shot.substeps
    )
    summary = metrics.effort(delta_v)
    return summary["total_dv"], summary["touched"]
