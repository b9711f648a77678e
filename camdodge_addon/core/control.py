"""One control step, bpy-free: velocity estimate, collision prospect and steering push.

The controller of the steered pass and of live mode, the danger screening of a plain bake
and the replay of a baked shot's candidates all call these, so they see the same thing:

- ``end_velocities``: Bullet stores no velocities, so they come from the last two positions.
  A finite difference is the mean velocity over the step; Bullet's n semi-implicit substeps
  end it faster by a*dt*(n-1)/(2n) for the acceleration a of that step (gravity plus push).
- ``ControlStep``: per step, which fragments have come to rest (``core.extent``), which
  are collision candidates (``core.prospect``) and the push each candidate gets
  (``core.steering``).

A fragment's lowest point is its real extent below its centre in its current orientation
(``core.extent.lowest_depths`` from its world matrix and support points); without support
points the centre stands for it (the longest flight: the safe side).
"""

from dataclasses import dataclass, field

import numpy as np

from . import cuts
from .extent import REST_TOLERANCE_M, at_rest, lowest_depths
from .prospect import collision_prospect
from .steering import steering_forces
from .tracker import ProspectTracker

# Fragments whose lowest point is this close to the ground touch it (metres).
GROUND_TOLERANCE_M = REST_TOLERANCE_M
WORLD_AXES = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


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
    return np.maximum(lowest_depths(linear, settings.support), 0.0)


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
    support: np.ndarray | None = None  # (N,K,3) support points about the centres, or None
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

    def candidates(
        self, positions, velocities, camera_position, horizon, camera_path=None, *,
        linear=None, free=None, windows=None,
    ):  # fmt: skip
        """(candidate (N,) bool, tau_c (N,) s) for the state at one step.

        ``linear`` (N,3,3): the fragments' world matrices without translation, for their
        real lowest points; ``free`` (N,) bool: fragments already moving freely (others,
        still animated, are neither tested nor dropped). ``windows``: camera cuts, the
        prospect per camera window (``core.cuts.prospect_views``); ``self.tracker.window``
        then says whose window each candidate enters first.
        """
        s = self.settings
        depths = extents(s, linear)
        rest = landed(positions, velocities, depths, s.ground_z)
        if free is not None:
            rest &= free
        self.grounded |= rest
        mode = s.mode
        if mode == "PATH" and camera_path is None and windows is None:
            mode = "CONE"  # the future of a camera in a user's hands is unknown
        return self.tracker.update(
            positions,
            velocities,
            camera_position,
            grounded=self.grounded,
            skip=None if free is None else ~free,
            camera_speed=s.camera_speed,
            gravity=s.gravity,
            ground_z=s.ground_z,
            safety_radius=s.safety_radius,
            fragment_radius=s.radii,
            fragment_extent=depths,
            mode=mode,
            horizon=horizon,
            camera_path=camera_path,
            path_margin_rate=s.path_margin_rate,
            windows=windows,
        )

    def push(self, positions, velocities, candidate, tau_c, camera, which=None):
        """(N,3) accelerations (m/s^2) steering the candidates toward the nearest edge.

        ``camera``: a CameraModel, or (camera cuts) a list of them with ``which`` (N,) the
        one each candidate would hit: it is pushed toward that camera's nearest edge."""
        s = self.settings
        floor = s.dt * s.tau_floor_frames
        self.floored = candidate & (np.asarray(tau_c) < floor)
        forces = np.zeros_like(positions, dtype=float)
        cameras = [camera] if which is None else camera
        which = np.zeros(len(candidate), dtype=int) if which is None else np.asarray(which)
        for number, model in enumerate(cameras):
            chosen = candidate & (which == number)
            if not chosen.any():
                continue
            forces += steering_forces(
                positions,
                chosen,
                tau_c,
                model,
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
            ).forces
        return forces / np.asarray(s.masses, dtype=float)[:, None]


def danger_set(
    positions, cam_positions, settings, fps, substeps, *, radius_factor, speed_factor,
    linear=None,
):  # fmt: skip
    """Fragments a plain bake (F,N,3) shows could come near the camera, by the prediction.

    Tested at every frame with a wider radius and a faster camera: the steered run differs
    from the plain one (pushed fragments knock into others), so the set errs on the large
    side. PATH is screened as CONE (the plain bake's camera is the one the pass will see).
    ``linear`` (F,N,3,3): the fragments' world matrices without translation (their real
    lowest points); None: the centres. ``cam_positions``: (F,3), or (K,F,3) for the cameras
    of a shot with cuts: each is screened at every frame, active then or not.
    """
    wide = _widened(settings, radius_factor, speed_factor)
    cam_positions = np.asarray(cam_positions, dtype=float)
    stack = cam_positions if cam_positions.ndim == 3 else cam_positions[None]
    count = positions.shape[1]
    danger = np.zeros(count, dtype=bool)
    grounded = np.zeros(count, dtype=bool)
    dt = 1.0 / fps
    for i in range(1, len(positions)):
        velocities = end_velocities(
            positions[i - 1], positions[i], fps, gravity=wide.gravity, substeps=substeps
        )
        depths = extents(wide, None if linear is None else linear[i])
        grounded |= landed(positions[i], velocities, depths, wide.ground_z)
        for track in stack:
            candidate, _ = collision_prospect(
                positions[i],
                velocities,
                track[i],
                camera_speed=wide.camera_speed,
                gravity=wide.gravity,
                ground_z=wide.ground_z,
                safety_radius=wide.safety_radius,
                fragment_radius=wide.radii,
                fragment_extent=depths,
                mode=wide.mode,
                horizon=max((len(positions) - 1 - i) * dt, dt),
            )
            danger |= candidate & ~grounded
    return danger


def _widened(settings, radius_factor, speed_factor):
    return StepSettings(
        **{
            **settings.__dict__,
            "safety_radius": radius_factor * settings.safety_radius,
            "camera_speed": speed_factor * settings.camera_speed,
            "mode": "CONE" if settings.mode == "PATH" else settings.mode,
        }
    )


def launch_danger_set(
    positions,
    velocities,
    camera_position,
    settings,
    horizon,
    *,
    radius_factor,
    speed_factor,
    linear=None,
):
    """Fragments the launch state (N,3 positions and velocities) sends near the camera.

    The same prediction and the same widening as ``danger_set``, from one state instead of
    a whole plain bake: no bake is needed first. Fragments knocked into danger later by
    collisions are missed; the dodge finds them as candidates without motors and runs the
    pass again with motors for them. ``linear`` (N,3,3): their world matrices without
    translation (real lowest points); None: the centres. ``camera_position``: (3,), or
    (K,3) for every camera of a shot with cuts (any may be met).
    """
    wide = _widened(settings, radius_factor, speed_factor)
    danger = np.zeros(len(positions), dtype=bool)
    for camera in np.atleast_2d(np.asarray(camera_position, dtype=float)):
        candidate, _ = collision_prospect(
            positions,
            velocities,
            camera,
            camera_speed=wide.camera_speed,
            gravity=wide.gravity,
            ground_z=wide.ground_z,
            safety_radius=wide.safety_radius,
            fragment_radius=wide.radii,
            fragment_extent=extents(wide, linear),
            mode=wide.mode,
            horizon=horizon,
        )
        danger |= candidate
    return danger


def replay_candidates(
    positions, cam_positions, delta_v, settings, fps, substeps, first_free, linear=None,
    active=None,
):  # fmt: skip
    """Candidates per frame as the controller's prediction sees the trajectories (F,N,3).

    ``delta_v`` (F,N,3): the velocity the pushes added over the step into each frame.
    ``first_free``: index of the first frame after a free step (the launch hand-off before
    it is kinematic), one for all or (N,) per fragment. The count at frame i is the
    controller's decision for the step into frame i + 1, made from the state of frame i.
    ``linear`` (F,N,3,3): world matrices without translation (real lowest points).
    Camera cuts: ``cam_positions`` (K,F,3) every camera's track and ``active`` (F,) the
    active one, predicted per camera window as the controller does (``core.cuts``).
    """
    frames = len(positions)
    step = ControlStep(settings, positions.shape[1])
    dt = 1.0 / fps
    history = [0] * frames
    first_free = np.broadcast_to(np.asarray(first_free), (positions.shape[1],))
    for i in range(max(int(first_free.min()), 1), frames):
        velocities = end_velocities(
            positions[i - 1],
            positions[i],
            fps,
            gravity=settings.gravity,
            substeps=substeps,
            pushes=delta_v[i] / dt,
        )
        windows = None
        if active is not None:
            camera = cam_positions[active[i], i]
            path = settings.mode == "PATH"
            windows = cuts.prospect_views(active, i, dt, cam_positions, path=path)[1]
        else:
            camera = cam_positions[i]
        candidate, _ = step.candidates(
            positions[i], velocities, camera, max((frames - 1 - i) * dt, dt),
            linear=None if linear is None else linear[i], free=first_free <= i,
            windows=windows,
        )  # fmt: skip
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
