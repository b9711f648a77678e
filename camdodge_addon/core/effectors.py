"""The artist's force fields as the prediction sees them, bpy-free.

Blender pushes each active body with every FORCE and WIND field in reach: a central force,
on every substep, of strength x weights x falloff / fps newtons along the field's
direction, less flow x falloff x the body's velocity (a drag, newtons per m/s), with the
field's strength taken once per frame; the value at frame f acts on the step into f, as a
motor's key does (docs/METHOD.md, section 1; tests/test_effectors.py measures it against
bakes). FORCE pushes along the body's offset from the field's origin, WIND along the
field's Z axis.

The prediction is ballistic (gravity alone), so a field that is still pushing (an artist's
blast keyed on for a few frames) makes the debris arrive earlier than predicted. Two things
follow the fields here:

- ``accelerations``: what the fields gave over the last step, for the velocity estimate
  (``step_settings.end_velocities``, like a push of our own);
- ``pending``: the push still to come over the steps ahead (at most ``LOOKAHEAD_S``),
  folded into the state the prediction starts from: the velocity it will add, and the
  position moved back so that the ballistic path from the folded state is the true path
  once the push is over (exact for a push that ends inside the lookahead). For a push a
  that lasts on, the folded path is off by a (t - T)^2 / 2 at time t for a lookahead T,
  ignoring it by a t^2 / 2: exact at T, and no worse than ignoring it from T / 2 on.

Modelled: FORCE fields of shape POINT, WIND fields of shape POINT or PLANE, SPHERE
falloff (power, minimum and maximum distance), the Z direction, the world's effector
weights and flow (its drag on the body's velocity). The field's place is taken where it is
when the shot is read. Other fields (other types, shapes or falloffs, the gravitation
option) are not predicted (``supported`` says why).
"""

from dataclasses import dataclass

import numpy as np

#: The push of the fields over this many seconds ahead is folded into the prediction: an
#: artist's blast of a few frames whole, a wind that blows on only so far (0.5 s made the
#: prediction late for debris a steady wind brings in, measured: docs/METHOD.md).
LOOKAHEAD_S = 0.2


@dataclass(frozen=True)
class FieldTrack:
    """One field over the shot's frames (SI units, world space)."""

    kind: str  # "FORCE" or "WIND"
    origin: np.ndarray  # (3,) the field object's location
    axis: np.ndarray  # (3,) its unit Z axis (WIND's direction, the Z-direction's side)
    first_frame: int  # the frame of strengths[0]
    strengths: np.ndarray  # (F,) strength x the world's weights, per frame from first_frame
    shape: str = "POINT"  # "POINT": distance from the origin; "PLANE": along the axis
    power: float = 0.0  # SPHERE falloff: (1 + distance - min_distance) ** -power
    min_distance: float | None = None  # full strength closer than this (None: off)
    max_distance: float | None = None  # no push farther than this (None: off)
    z_direction: str = "BOTH"  # "POSITIVE" / "NEGATIVE": only on that side of its XY plane
    flow: float = 0.0  # the drag: newtons per m/s of the body's velocity, times the falloff

    def strength_at(self, frame):
        """The field's weighted strength at ``frame`` (0 outside the frames read)."""
        index = int(frame) - self.first_frame
        if 0 <= index < len(self.strengths):
            return float(self.strengths[index])
        return 0.0


def supported(kind, shape, falloff_type, use_gravity_falloff=False):
    """None when a field of this kind is predicted, else why not (a short phrase)."""
    if kind not in ("FORCE", "WIND"):
        return f"a {kind.lower()} field"
    if kind == "FORCE" and shape != "POINT":
        return f"a force field of shape {shape.lower()}"
    if kind == "WIND" and shape not in ("POINT", "PLANE"):
        return f"a wind field of shape {shape.lower()}"
    if falloff_type != "SPHERE":
        return f"{falloff_type.lower()} falloff"
    if use_gravity_falloff:
        return "gravitation falloff"
    return None


def _falloff(field, positions):
    """(N,) the field's falloff at ``positions`` (N,3), and the FORCE direction (N,3)."""
    offset = positions - field.origin
    along = offset @ field.axis
    distance = np.abs(along) if field.shape == "PLANE" else np.linalg.norm(offset, axis=1)
    start = field.min_distance or 0.0
    falloff = (1.0 + np.maximum(distance - start, 0.0)) ** -field.power
    if field.min_distance is not None:
        falloff = np.where(distance < field.min_distance, 1.0, falloff)
    if field.max_distance is not None:
        falloff = np.where(distance > field.max_distance, 0.0, falloff)
    if field.z_direction == "POSITIVE":
        falloff = np.where(along < 0.0, 0.0, falloff)
    elif field.z_direction == "NEGATIVE":
        falloff = np.where(along > 0.0, 0.0, falloff)
    if field.kind == "FORCE":
        length = np.linalg.norm(offset, axis=1, keepdims=True)
        direction = np.divide(offset, length, out=np.zeros_like(offset), where=length > 0.0)
    else:
        direction = np.broadcast_to(field.axis, offset.shape)
    return falloff, direction


def accelerations(fields, frame, positions, velocities, masses, fps):
    """(N,3) m/s^2 the ``fields`` give the bodies over the step into ``frame``, from their
    ``positions`` and ``velocities`` (N,3) and ``masses`` (N,); ``fps`` the scene's."""
    positions = np.asarray(positions, dtype=np.float64)
    return _accelerations(fields, _Falloffs(positions), frame, velocities, masses, fps)


class _Falloffs:
    """Each field's ``_falloff`` at ``positions``, worked out once however many steps ask."""

    def __init__(self, positions):
        self.positions = positions
        self._by_field = {}

    def of(self, field):
        if id(field) not in self._by_field:
            self._by_field[id(field)] = _falloff(field, self.positions)
        return self._by_field[id(field)]


def _accelerations(fields, falloffs, frame, velocities, masses, fps):
    total = np.zeros_like(falloffs.positions)
    for field in fields:
        strength = field.strength_at(frame)
        if strength == 0.0 and field.flow == 0.0:
            continue
        falloff, direction = falloffs.of(field)
        total += direction * (strength * falloff / fps)[:, None]
        if field.flow and velocities is not None:
            total -= np.asarray(velocities) * (field.flow * falloff)[:, None]
    return total / np.asarray(masses, dtype=np.float64)[:, None]


def active_frames(fields, first, last):
    """(bool) whether any field pushes over the steps into frames ``first``..``last``."""
    return any(
        field.strength_at(frame) != 0.0 or field.flow != 0.0
        for field in fields
        for frame in range(int(first), int(last) + 1)
    )


def pending(fields, frame, positions, velocities, masses, fps, dt, substeps):
    """(positions, velocities) (N,3) with the fields' push over the steps into ``frame``
    and the frames after it (LOOKAHEAD_S in all) folded in.

    A push a_k over step k from now (k = 0 for the step into ``frame``) adds a_k dt to the
    velocity and, with Bullet's n semi-implicit substeps, a_k dt^2 (n + 1) / (2n) to the
    position over its own step. The folded state (p', v') with v' = v + sum a_k dt and
    p' = p - sum a_k dt^2 (k + (n - 1) / (2n)) then follows, under gravity alone, the path
    the bodies take once the push is over. The fields are evaluated where the bodies are now.
    """
    steps = max(int(round(LOOKAHEAD_S / dt)), 1)
    if not fields or not active_frames(fields, frame, frame + steps - 1):
        return positions, velocities
    gain = np.zeros_like(positions, dtype=np.float64)
    shift = np.zeros_like(gain)
    lag = (substeps - 1) / (2 * substeps)
    falloffs = _Falloffs(np.asarray(positions, dtype=np.float64))  # the same every step
    for k in range(steps):
        push = _accelerations(fields, falloffs, frame + k, velocities, masses, fps)
        if not push.any():
            continue
        gain += push * dt
        shift -= push * (dt * dt * (k + lag))
    return positions + shift, velocities + gain
