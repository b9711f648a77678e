"""One control step, bpy-free: velocity estimate, collision prospect and steering push.

The controller of the steered pass and of live mode, the danger screening of a plain bake
and the replay of a baked shot's candidates all call these, so they see the same thing:

- ``end_velocities``: Bullet stores no velocities, so they come from the last two positions.
  A finite difference is the mean velocity over the step; Bullet's n semi-implicit substeps
  end it faster by a*dt*(n-1)/(2n) for the acceleration a of that step (gravity plus push).
- ``ControlStep``: per step, which fragments are landed, which are collision candidates
  (``core.prospect``) and the push each candidate gets (``core.steering``).
"""

from dataclasses import dataclass, field

import numpy as np

from .prospect import ProspectTracker, collision_prospect
from .steering import steering_forces

# Fragments whose lowest point is this close to the ground count as landed (metres).
GROUND_TOLERANCE_M = 0.02
WORLD_AXES = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def end_velocities(previous, positions, fps, *, gravity, substeps, pushes=0.0):
    """(N,3) velocities at the end of a step from the positions before and after it.

    ``pushes``: (N,3) accelerations (or 0) that acted over the step besides gravity.
    """
    dt = 1.0 / fps
    factor = (substeps - 1) / (2 * substeps)
    mean = (np.asarray(positions) - np.asarray(previous)) * fps
    return mean + (np.asarray(gravity) + pushes) * dt * factor


def landed(positions, radii, ground_z):
    """(N,) bool: the fragment's lowest point is at the ground."""
    return positions[:, 2] - radii <= ground_z + GROUND_TOLERANCE_M


def landed_before_step(positions, radii, ground_z, first_control):
    """(F,N) bool: had the fragment landed before the step into frame i was decided?

    The controller's own rule (``ControlStep.candidates``): from the state it first steers
    from (frame index ``first_control``, the last kinematic frame) on, a fragment that was
    once ``landed`` stays landed for good. The step into frame i is decided from the state
    of frame i - 1, so row i holds whether it had landed by frame i - 1 (row 0 and the rows
    up to ``first_control``: False, no step was decided yet).
    """
    positions = np.asarray(positions, dtype=float)
    frames, count = positions.shape[:2]
    result = np.zeros((frames, count), dtype=bool)
    grounded = np.zeros(count, dtype=bool)
    for i in range(max(first_control, 0), frames - 1):
        grounded |= landed(positions[i], radii, ground_z)
        result[i + 1] = grounded
    return result


@dataclass
class StepSettings:
    """What a control step needs of the dodge settings and of the shot (SI units)."""

    k: float
    safety_radius: float  # the protected sphere plus the prediction's margin
    camera_speed: float
    gravity: np.ndarray
    ground_z: float
    radii: np.ndarray
    masses: np.ndarray
    dt: float
    mode: str = "CONE"
    paper_bookkeeping: bool = False
    cap: float = 60.0
    cap_mode: str = "ACCELERATION"
    scale_by_mass: bool = True
    use_impact_point: bool = False
    edge_weights: tuple = (1.0, 1.0, 1.0, 1.0)
    path_margin_rate: float = 0.5
    tau_floor_frames: float = 1.0  # the push is k / max(tau_c, this many frames)

    @classmethod
    def from_options(cls, options, **shot):
        """From settings.DodgeOptions and the shot's values (camera_speed, gravity, ...)."""
        names = (
            "k", "mode", "paper_bookkeeping", "cap", "cap_mode", "scale_by_mass",
            "use_impact_point", "edge_weights", "path_margin_rate", "tau_floor_frames",
        )  # fmt: skip
        values = {name: getattr(options, name) for name in names}
        return cls(safety_radius=options.safety_radius + options.margin, **values, **shot)


@dataclass
class ControlStep:
    """The state one shot's control carries from step to step (the candidates' history)."""

    settings: StepSettings
    count: int
    tracker: ProspectTracker = field(init=False)
    grounded: np.ndarray = field(init=False)
    #: (N,) bool: the candidates whose last push was at the floor (tau_c below the floor)
    floored: np.ndarray = field(init=False)

    def __post_init__(self):
        self.tracker = ProspectTracker(
            self.count, paper_bookkeeping=self.settings.paper_bookkeeping
        )
        self.grounded = np.zeros(self.count, dtype=bool)
        self.floored = np.zeros(self.count, dtype=bool)

    def candidates(self, positions, velocities, camera_position, horizon, camera_path=None):
        """(candidate (N,) bool, tau_c (N,) s) for the state at one step."""
        s = self.settings
        self.grounded |= landed(positions, s.radii, s.ground_z)
        mode = s.mode
        if mode == "PATH" and camera_path is None:
            mode = "CONE"  # the future of a camera in a user's hands is unknown
        return self.tracker.update(
            positions,
            velocities,
            camera_position,
            grounded=self.grounded,
            camera_speed=s.camera_speed,
            gravity=s.gravity,
            ground_z=s.ground_z,
            safety_radius=s.safety_radius,
            fragment_radius=s.radii,
            mode=mode,
            horizon=horizon,
            camera_path=camera_path,
            path_margin_rate=s.path_margin_rate,
        )

    def push(self, positions, velocities, candidate, tau_c, camera):
        """(N,3) accelerations (m/s^2) steering the candidates toward the nearest edge."""
        s = self.settings
        floor = s.dt * s.tau_floor_frames
        self.floored = candidate & (np.asarray(tau_c) < floor)
        if not candidate.any():
            return np.zeros_like(positions)
        steer = steering_forces(
            positions,
            candidate,
            tau_c,
            camera,
            k=s.k,
            masses=s.masses,
            scale_by_mass=s.scale_by_mass,
            cap=s.cap,
            cap_mode=s.cap_mode,
            use_impact_point=s.use_impact_point,
            velocities=velocities,
            gravity=s.gravity,
            edge_weights=s.edge_weights,
            min_tau=floor,
        )
        return steer.forces / np.asarray(s.masses, dtype=float)[:, None]


def danger_set(positions, cam_positions, settings, fps, substeps, *, radius_factor, speed_factor):
    """Fragments a plain bake (F,N,3) shows could come near the camera, by the prediction.

    Tested at every frame with a wider radius and a faster camera: the steered run differs
    from the plain one (pushed fragments knock into others), so the set errs on the large
    side. PATH is screened as CONE (the plain bake's camera is the one the pass will see).
    """
    wide = StepSettings(
        **{
            **settings.__dict__,
            "safety_radius": radius_factor * settings.safety_radius,
            "camera_speed": speed_factor * settings.camera_speed,
            "mode": "CONE" if settings.mode == "PATH" else settings.mode,
        }
    )
    count = positions.shape[1]
    danger = np.zeros(count, dtype=bool)
    grounded = np.zeros(count, dtype=bool)
    dt = 1.0 / fps
    for i in range(1, len(positions)):
        velocities = end_velocities(
            positions[i - 1], positions[i], fps, gravity=wide.gravity, substeps=substeps
        )
        grounded |= landed(positions[i], wide.radii, wide.ground_z)
        candidate, _ = collision_prospect(
            positions[i],
            velocities,
            cam_positions[i],
            camera_speed=wide.camera_speed,
            gravity=wide.gravity,
            ground_z=wide.ground_z,
            safety_radius=wide.safety_radius,
            fragment_radius=wide.radii,
            mode=wide.mode,
            horizon=max((len(positions) - 1 - i) * dt, dt),
        )
        danger |= candidate & ~grounded
    return danger


def replay_candidates(positions, cam_positions, delta_v, settings, fps, substeps, first_free):
    """Candidates per frame as the controller's prediction sees the trajectories (F,N,3).

    ``delta_v`` (F,N,3): the velocity the pushes added over the step into each frame.
    ``first_free``: index of the first frame after a free step (the launch hand-off before
    it is kinematic). The count at frame i is the controller's decision for the step into
    frame i + 1, made from the state of frame i.
    """
    frames = len(positions)
    step = ControlStep(settings, positions.shape[1])
    dt = 1.0 / fps
    history = [0] * frames
    for i in range(max(first_free, 1), frames):
        velocities = end_velocities(
            positions[i - 1],
            positions[i],
            fps,
            gravity=settings.gravity,
            substeps=substeps,
            pushes=delta_v[i] / dt,
        )
        camera = cam_positions[i]
        candidate, _ = step.candidates(
            positions[i], velocities, camera, max((frames - 1 - i) * dt, dt)
        )
        history[i] = int(candidate.sum())
    return history


def push_axes(cam_matrices, tolerance_deg=0.5):
    """Motor directions for a shot: the camera's right and up when it never turns.

    Every push is along the camera's right or up axis, so a camera whose view direction
    stays put needs two motors per fragment instead of three (world X, Y, Z).
    """
    rotations = np.asarray(cam_matrices, dtype=float)[:, :3, :3]
    forward = -rotations[:, :, 2] / np.linalg.norm(rotations[:, :, 2], axis=1, keepdims=True)
    if np.min(forward @ forward[0]) < np.cos(np.radians(tolerance_deg)):
        return np.array(WORLD_AXES)
    right = rotations[0, :, 0] / np.linalg.norm(rotations[0, :, 0])
    up = np.cross(forward[0], right)  # exactly orthogonal even for a sheared camera matrix
    return np.array([right, -up if up @ rotations[0, :, 1] < 0 else up])
