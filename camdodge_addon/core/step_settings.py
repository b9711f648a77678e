"""What a control step knows of the dodge settings and the shot (``StepSettings``), and the
shot-level questions the step, the danger screening and the replay share: velocities at a
step's end, a fragment's lowest point, landed or not, the room under the lens, sliding.
"""

from dataclasses import dataclass

import numpy as np

from .camera import camera_axes
from .extent import REST_TOLERANCE_M, at_rest, component_rows, lowest_depths
from .nearclip import box_room_below, ground_under, near_clip_box

# Fragments whose lowest point is this close to the ground touch it (metres).
GROUND_TOLERANCE_M = REST_TOLERANCE_M
UNKNOWN = object()  # an argument not given (None has a meaning of its own)


def end_velocities(previous, positions, fps, *, gravity, substeps, pushes=0.0):
    """(N,3) velocities at the end of a step from the positions before and after it.

    ``pushes``: (N,3) accelerations (or 0) that acted over the step besides gravity.
    """
    dt = 1.0 / fps
    factor = (substeps - 1) / (2 * substeps)
    mean = (np.asarray(positions) - np.asarray(previous)) * fps
    return mean + (np.asarray(gravity) + pushes) * dt * factor


def extents(settings, linear):
    """(N,) depth of each fragment's lowest point below its centre (0 without support points
    or matrices: the centre stands for the fragment)."""
    if settings.support is None or linear is None:
        return np.zeros(len(settings.radii))
    return np.maximum(lowest_depths(linear, settings.support, rows=settings.support_rows), 0.0)


def landed(positions, velocities, depths, ground_z):
    """(N,) bool: the fragment has come to rest on the ground (its real lowest point on it,
    nearly still). Flying low is not landed."""
    return at_rest(positions, velocities, depths, ground_z)


def landed_before_step(positions, depths, ground_z, first_control, fps):
    """(F,N) bool: had the fragment landed before the step into frame i was decided?

    The controller's own rule (``ControlStep.candidates``, ``landed``): come to rest on the
    ground, its lowest point ``depths`` (N,) below its centre, nearly still; from the state
    it first steers from (frame index ``first_control``, the last kinematic frame) on, a
    fragment once landed stays landed for good. The step into frame i is decided from the
    state of frame i - 1, so row i holds whether it had landed by frame i - 1 (row 0 and
    the rows up to ``first_control``: False, no step was decided yet).
    """
    positions = np.asarray(positions, dtype=float)
    frames, count = positions.shape[:2]
    result = np.zeros((frames, count), dtype=bool)
    grounded = np.zeros(count, dtype=bool)
    for i in range(max(first_control, 1), frames - 1):
        velocities = (positions[i] - positions[i - 1]) * fps
        grounded |= landed(positions[i], velocities, depths, ground_z)
        result[i + 1] = grounded
    return result


@dataclass
class StepSettings:
    """What a control step needs of the dodge settings and of the shot (SI units)."""

    k: float
    safety_radius: float  # the protected sphere plus the prediction's margin
    camera_speed: float
    gravity: np.ndarray
    ground_z: float  # the ground plane's height, or the shot's colliders (core.ground)
    radii: np.ndarray
    masses: np.ndarray
    dt: float
    mode: str = "CONE"
    paper_bookkeeping: bool = False
    cap: float = 60.0
    cap_mode: str = "ACCELERATION"
    escape: str = "LEAST_PUSH"  # or the paper's NEAREST_EDGE (core.escape)
    cap_policy: str = "NEVER_HIT"  # past the cap up to core.escape's ceiling, or STRICT
    exit_shares: tuple | None = None  # the exit mix (right, left, top, bottom), or None
    scale_by_mass: bool = True
    use_impact_point: bool = False
    edge_weights: tuple = (1.0, 1.0, 1.0, 1.0)
    path_margin_rate: float = 0.5
    support: np.ndarray | None = None  # (N,K,3) support points about the centres, or None
    tau_floor_frames: float = 1.0  # the push is k / max(tau_c, this many frames)
    #: (N,) m/s^2 friction's slowing of a fragment sliding on after landing (core.slide);
    #: None: a landed fragment is harmless
    slide_deceleration: np.ndarray | None = None
    protected_radius: float = 0.35  # the protected sphere itself (the metrics' hits)
    clip_margin: float = 0.1  # the prediction's margin around the near-clip box
    #: push candidates at least what clears the sphere along their push (core.steering)
    escape_floor: bool = True
    #: slide debris at rest out of the way of a camera that drives on (core.resting)
    rest_in_way: bool = True
    #: (N,) m/s^2 the whole of friction's hold on a fragment at rest on the ground (what a
    #: push must overcome to slide it out of a moving camera's way, core.resting); None: 0
    rest_friction: np.ndarray | None = None

    def __post_init__(self):
        # ``support`` by component, read every step (core.extent.component_rows)
        self.support_rows = None if self.support is None else component_rows(self.support)

    @classmethod
    def from_options(cls, options, **shot):
        """From settings.DodgeOptions and the shot's values (camera_speed, gravity, ...)."""
        names = (
            "k", "mode", "paper_bookkeeping", "cap", "cap_mode", "escape", "cap_policy",
            "exit_shares", "scale_by_mass",
            "use_impact_point", "edge_weights", "path_margin_rate", "tau_floor_frames",
            "escape_floor", "rest_in_way",
        )  # fmt: skip
        values = {name: getattr(options, name) for name in names}
        return cls(
            safety_radius=options.safety_radius + options.margin,
            protected_radius=options.safety_radius,
            clip_margin=options.margin,
            **values,
            **shot,
        )

    def clip_box(self, camera):
        """The camera's NearClipBox when it reaches past the protected sphere, else None.

        A box inside the sphere needs no test of its own: grown by the same reach it stays
        inside the sphere's region, so the candidates (and every shot whose near clip is
        inside the sphere) stay as they were."""
        if camera is None:
            return None
        box = near_clip_box(camera)
        return box if box.reach > self.protected_radius else None


def off_the_floor(camera):
    """(4,) bool: the frame edges (right, left, top, bottom) whose push is more up or down
    than along the floor (over 30 degrees from it), which cannot slide debris at rest."""
    right, up, _ = camera_axes(camera)
    return np.abs(np.array((right[2], -right[2], up[2], -up[2]))) > 0.5


def room_below(settings, camera, box=UNKNOWN):
    """Metres from the bottom of what the camera protects down to the ground under the lens
    (the ground plane, or the colliders' top below the lens; inf over nothing): its
    protected sphere, or its near-clip box where that reaches past the sphere and lower (an
    orthographic frame's slab, grown by the clip margin: debris pushed out under a slab
    whose bottom edge is underground lands and slides into it). ``camera``: a CameraModel,
    or the lens position (3,) for the sphere alone; ``box``: its ``StepSettings.clip_box``
    when known."""
    matrix = getattr(camera, "matrix_world", None)
    lens = np.asarray(camera if matrix is None else np.asarray(matrix)[:3, 3], dtype=float)
    room = lens[2] - settings.safety_radius - ground_under(settings, lens)
    if box is UNKNOWN:
        box = None if matrix is None else settings.clip_box(camera)
    return room if box is None else min(room, box_room_below(settings, box))


def rooms_below(settings, cam_positions, models=None):
    """(F,) ``room_below`` of the lens at each of ``cam_positions`` (F,3), or of each of the
    CameraModels ``models`` (F,) when given (their near-clip boxes too)."""
    cameras = cam_positions if models is None else models
    return np.array([room_below(settings, camera) for camera in cameras])


def sliding(settings, camera_position):
    """The friction each fragment slides with after landing (``core.slide``) when the
    camera is so low that its protected sphere reaches into the ground (debris sliding on
    the floor can enter it); None for a camera above that (landed debris is harmless)."""
    if settings.slide_deceleration is None:
        return None
    if room_below(settings, camera_position) >= 0.0:
        return None
    return settings.slide_deceleration
