"""Camera dodge: steer endangered fragments toward the nearest frame edge, then verify.

The controlled pass is an ordinary rigid-body bake with a ``frame_change_pre`` handler
active. In the handler of frame f the fragments still show frame f-1; the controller reads
them in bulk, estimates velocities from the last two positions (corrected for gravity and
for the push it applied), runs the bpy-free core (``collision_prospect``, ``steering_forces``)
and keys the motors of the fragments in danger for the step into frame f. The keys stay, so
a plain bake with the handler idle reproduces the pass. The verify is such a bake, a true
re-simulation from the keys alone (every bake here is, see ``explosion.bake``), and its
largest difference to the pass is reported (``rebake_max_deviation_m``).

Live mode runs the same controller while the timeline plays on an unbaked cache; it reads the
camera where it is now (a user may be moving it) and never looks at its future keys.
"""

import dataclasses

import bpy
import numpy as np

from . import actuators, explosion
from .camera import resolve_camera
from .core import metrics
from .core.prospect import ProspectTracker, collision_prospect
from .core.steering import steering_forces
from .errors import CamDodgeError
from .explosion import scene_fps
from .properties import as_kwargs
from .state import MatrixReader
from .track import camera_track, current_camera_model, frame_geometry, measured_camera_speed

MODES = ("SPHERE", "CONE", "PATH")
CAP_MODES = ("ACCELERATION", "FORCE")
# Fragments whose lowest point is this close to the ground count as landed (metres).
GROUND_TOLERANCE_M = 0.02
# How much the plain bake's danger set over-reaches (radius, camera speed): the steered run
# differs from the plain one (pushed fragments knock into others). On the three shipped shots
# 1.5 and 1.25 give every fragment that became a candidate in the steered pass a motor,
# with a third fewer motors than 2 and 1.5 (fragments without one are warned about).
DANGER_RADIUS_FACTOR = 1.5
DANGER_SPEED_FACTOR = 1.25
# Camera speed assumed in live mode when the camera is not animated (m/s).
LIVE_DEFAULT_CAMERA_SPEED = 2.0

# scene name -> Controller steering that scene right now (the dodge pass or live mode).
_active_controllers = {}


# The DodgeSettings fields the panel holds (scene.camdodge.dodge).
SCENE_SETTINGS = (
    "k",
    "camera_speed",
    "safety_radius",
    "mode",
    "paper_bookkeeping",
    "cap",
    "cap_mode",
    "scale_by_mass",
    "use_impact_point",
    "edge_weights",
)


@dataclasses.dataclass
class DodgeSettings:
    """The dodge's knobs; ``from_scene`` reads them from ``scene.camdodge.dodge``."""

    k: float = 3.0
    camera_speed: float = 0.0  # m/s; 0 = the camera's measured top speed over the shot
    safety_radius: float = 0.35  # m; the protected sphere around the camera
    margin: float = 0.1  # m; extra radius the prediction keeps clear beyond the sphere
    mode: str = "CONE"
    paper_bookkeeping: bool = False
    cap: float = 60.0
    cap_mode: str = "ACCELERATION"
    scale_by_mass: bool = True
    use_impact_point: bool = False
    edge_weights: tuple = (1.0, 1.0, 1.0, 1.0)
    frame_start: int | None = None
    frame_end: int | None = None
    actuate: str = "DANGER"  # DANGER: fragments a plain bake shows near the camera; ALL
    path_margin_rate: float = 0.5  # m/s; PATH mode margin growth for later camera edits

    @classmethod
    def from_scene(cls, scene, **overrides):
        values = as_kwargs(scene.camdodge.dodge, SCENE_SETTINGS)
        unknown = set(overrides) - {f.name for f in dataclasses.fields(cls)}
        if unknown:
            raise CamDodgeError(f"Unknown dodge setting(s): {', '.join(sorted(unknown))}")
        values.update(overrides)
        settings = cls(**values)
        settings.validate()
        return settings

    def validate(self):
        if self.mode not in MODES:
            raise CamDodgeError(f"Unknown mode '{self.mode}'; use one of {', '.join(MODES)}")
        if self.cap_mode not in CAP_MODES:
            raise CamDodgeError(f"Unknown cap mode '{self.cap_mode}'; use {' or '.join(CAP_MODES)}")
        if self.actuate not in ("DANGER", "ALL"):
            raise CamDodgeError("actuate must be 'DANGER' or 'ALL'")
        for name in ("k", "camera_speed", "safety_radius", "margin", "cap", "path_margin_rate"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise CamDodgeError(
                    f"Dodge setting {name} must be a finite number >= 0, not {value}"
                )
        if self.safety_radius <= 0:
            raise CamDodgeError("Safety radius must be greater than 0")
        weights = np.asarray(self.edge_weights, dtype=float)
        if weights.shape != (4,) or not np.all(np.isfinite(weights)) or np.any(weights < 0):
            raise CamDodgeError("Edge weights must be four numbers >= 0 (right, left, top, bottom)")
        if not np.any(weights > 0):
            raise CamDodgeError("At least one edge weight must be greater than 0")


@dataclasses.dataclass
class DodgeResult:
    """What a dodge did; ``to_dict`` gives the keys of the CLI's metrics.json."""

    fragments: int = 0
    frames: int = 0
    actuated: int = 0
    camera_speed: float = 0.0
    candidates_per_frame: list = dataclasses.field(default_factory=list)
    touched: int = 0
    effort_dv: float = 0.0
    hits_before: int = 0
    hits_after: int = 0
    clip_before: int = 0
    clip_after: int = 0
    rebake_max_deviation_m: float = float("nan")
    plain_bake_seconds: float = 0.0
    control_seconds: float = 0.0
    verify_seconds: float = 0.0
    warnings: list = dataclasses.field(default_factory=list)

    def to_dict(self):
        return dataclasses.asdict(self)


# --- scene queries ---------------------------------------------------------------------------


def shot_fragments(scene):
    """The scene's CamDodge fragments that are rigid bodies, in a stable order."""
    world = scene.rigidbody_world
    if world is None or world.collection is None:
        return []
    return sorted(
        (o for o in world.collection.objects if o.camdodge.role == "FRAGMENT" and o.rigid_body),
        key=lambda o: o.name,
    )


def shot_gravity(scene):
    """The gravity Bullet applies (m/s^2), as a 3-vector."""
    if not scene.use_gravity:
        return np.zeros(3)
    weight = scene.rigidbody_world.effector_weights.gravity
    return np.array(scene.gravity, dtype=float) * weight


def bounding_radii(fragments):
    """Bounding-sphere radius of each fragment about its origin (its centre of mass)."""
    radii = np.empty(len(fragments))
    for i, obj in enumerate(fragments):
        mesh = obj.data
        co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
        mesh.vertices.foreach_get("co", co)
        scale = max(abs(s) for s in obj.matrix_world.to_scale())
        radii[i] = float(np.sqrt((co.reshape(-1, 3) ** 2).sum(1).max())) * scale if len(co) else 0
    return radii


def _validate_shot(scene, camera, settings):
    world = scene.rigidbody_world
    if world is None:
        raise CamDodgeError("The scene has no rigid body world; run Explode first")
    if not world.enabled:
        raise CamDodgeError("The rigid body world is disabled; enable it to dodge")
    fragments = shot_fragments(scene)
    if not fragments:
        raise CamDodgeError(
            "No CamDodge fragments with rigid bodies in the scene; run Explode first"
        )
    camera = resolve_camera(scene, camera)
    cache = world.point_cache
    start = scene.frame_start if settings.frame_start is None else settings.frame_start
    end = scene.frame_end if settings.frame_end is None else settings.frame_end
    if end <= start + 2:
        raise CamDodgeError(f"Frame range {start}-{end} is too short (needs at least 3 frames)")
    if start < cache.frame_start or end > cache.frame_end:
        raise CamDodgeError(
            f"Frame range {start}-{end} is outside the simulation cache "
            f"{cache.frame_start}-{cache.frame_end}"
        )
    return fragments, camera, start, end


# --- the controller ----------------------------------------------------------------------------


class Controller:
    """Steers ``fragments`` of ``scene`` through ``bank``, one simulated frame at a time."""

    def __init__(
        self,
        scene,
        camera,
        fragments,
        bank,
        settings,
        *,
        frame_range,
        camera_speed,
        live=False,
        camera_path=None,
    ):
        self.scene = scene
        self.camera = camera
        self.fragments = fragments
        self.bank = bank
        self.settings = settings
        self.live = live
        self.frame_start, self.frame_end = frame_range
        self.camera_speed = camera_speed
        self.camera_path = camera_path  # (frames (F,), positions (F,3)) or None
        self.reader = MatrixReader(scene.rigidbody_world.collection.objects, fragments)
        self.masses = np.array([o.rigid_body.mass for o in fragments])
        self.radii = bounding_radii(fragments)
        self.gravity = shot_gravity(scene)
        self.fps = scene_fps(scene)
        self.dt = 1.0 / self.fps
        substeps = scene.rigidbody_world.substeps_per_frame
        # Bullet's semi-implicit substeps: end velocity = mean velocity + a*dt*(n-1)/(2n).
        self.end_velocity_factor = (substeps - 1) / (2 * substeps)
        self.ground_z = scene.camdodge.explosion.ground_z
        blast = scene.camdodge.explosion.start_frame
        # The hand-off keeps fragments kinematic through blast+1 (explosion.py); the first
        # free step, into blast+2, is the first one steered.
        self.kinematic_end = max(blast + 1, self.frame_start + 1)
        row_of = {f.name: i for i, f in enumerate(bank.fragments)}
        self.bank_rows = np.array([row_of.get(o.name, -1) for o in fragments])
        self.reset()

    def reset(self):
        n = len(self.fragments)
        self.tracker = ProspectTracker(n, paper_bookkeeping=self.settings.paper_bookkeeping)
        self.grounded = np.zeros(n, dtype=bool)
        self.last_frame = None
        self.last_positions = None
        self.candidates_per_frame = {}
        # frame f -> (N,3) acceleration keyed at f, acting on the step from f-1 into f
        self.pushes = {}
        self.unactuated = np.zeros(n, dtype=bool)
        self.bank.reset_keys()

    def on_frame_change_pre(self, scene):
        frame = scene.frame_current
        if frame <= self.frame_start or frame == self.last_frame:
            if frame <= self.frame_start:
                self.reset()
                self.last_frame = frame
                self.last_positions = self.reader.positions()
            return
        if self.last_frame is None or frame != self.last_frame + 1 or frame > self.frame_end:
            return  # a jump: Bullet does not simulate it, so neither do we
        positions = self.reader.positions()  # the state of frame - 1
        velocities = (positions - self.last_positions) * self.fps
        if frame - 1 > self.kinematic_end:  # the last step was dynamic: correct to end velocity
            pushed = self.pushes.get(frame - 1, 0.0)  # what acted on the step into frame-1
            velocities += (self.gravity + pushed) * self.dt * self.end_velocity_factor
        self.last_frame, self.last_positions = frame, positions
        if frame - 1 < self.kinematic_end:
            return
        self.control(frame, positions, velocities)

    def control(self, frame, positions, velocities):
        """Decide the push over the step into ``frame`` from the state of frame-1; key it.

        A motor value keyed at ``frame`` acts on the step from frame-1 into ``frame``
        (actuators.py), so the push starts at once. Returns the (N,3) accelerations.
        """
        s = self.settings
        lowest = positions[:, 2] - self.radii
        self.grounded |= lowest <= self.ground_z + GROUND_TOLERANCE_M
        camera = current_camera_model(self.camera, self.scene)
        horizon = max((self.frame_end - (frame - 1)) * self.dt, self.dt)
        camera_path = None
        mode = s.mode
        if mode == "PATH":
            if self.camera_path is None:
                mode = "CONE"  # live: the future of a camera in a user's hands is unknown
            else:
                frames, points = self.camera_path
                ahead = frames >= frame - 1
                camera_path = ((frames[ahead] - (frame - 1)) * self.dt, points[ahead])
        candidate, tau_c = self.tracker.update(
            positions,
            velocities,
            camera.matrix_world[:3, 3],
            grounded=self.grounded,
            camera_speed=self.camera_speed,
            gravity=self.gravity,
            ground_z=self.ground_z,
            safety_radius=s.safety_radius + s.margin,
            fragment_radius=self.radii,
            mode=mode,
            horizon=horizon,
            camera_path=camera_path,
            path_margin_rate=s.path_margin_rate,
        )
        self.candidates_per_frame[frame - 1] = int(candidate.sum())
        accel = np.zeros_like(positions)
        if candidate.any():
            steer = steering_forces(
                positions,
                candidate,
                tau_c,
                camera,
                k=s.k,
                masses=self.masses,
                scale_by_mass=s.scale_by_mass,
                cap=s.cap,
                cap_mode=s.cap_mode,
                use_impact_point=s.use_impact_point,
                velocities=velocities,
                gravity=self.gravity,
                edge_weights=s.edge_weights,
                min_tau=self.dt,
            )
            forces = np.where((self.bank_rows >= 0)[:, None], steer.forces, 0.0)
            self.unactuated |= candidate & (self.bank_rows < 0)
            accel = forces / self.masses[:, None]
        rows = self.bank_rows >= 0
        bank_forces = np.zeros((len(self.bank.fragments), 3))
        bank_forces[self.bank_rows[rows]] = accel[rows] * self.masses[rows, None]
        self.bank.write(frame, bank_forces)
        self.pushes[frame] = accel
        return accel

    def effort(self):
        """(total added velocity in m/s, fragments touched)."""
        if not self.pushes:
            return 0.0, 0
        pushes = np.stack(list(self.pushes.values()))  # (F,N,3)
        dv = np.linalg.norm(pushes, axis=2) * self.dt
        return float(dv.sum()), int((dv.sum(0) > 0).sum())


@bpy.app.handlers.persistent
def frame_change_pre(scene, depsgraph=None):
    """Dispatch to the controller steering this scene, if any; tiny and exception-safe."""
    controller = _active_controllers.get(scene.name)
    if controller is None:
        if scene.camdodge.dodge.live and scene.rigidbody_world is not None:
            controller = _start_live_from_handler(scene)
        if controller is None:
            return
    controller.on_frame_change_pre(scene)


@bpy.app.handlers.persistent
def on_load_post(*_args):
    """A new file: no controller of the old one may survive (live mode resumes lazily)."""
    _active_controllers.clear()
    actuators.forget_session_motors()


# --- trajectories and metrics ------------------------------------------------------------------


def shot_metrics(positions, radii, cam_positions, cam_matrices, geometry, protect_radius):
    hits, _ = metrics.camera_hits(positions, radii, cam_positions, protect_radius)
    clip, _ = metrics.clip_intrusions(positions, radii, cam_matrices, geometry)
    return int(hits.sum()), int(clip.sum())


def danger_set(
    positions, radii, cam_positions, frames, fps, gravity, ground_z, settings, camera_speed
):
    """Fragments a plain bake shows could come near the camera, by the chosen prediction.

    Tested at every frame of the plain trajectories with a wider radius and a faster camera
    (DANGER_RADIUS_FACTOR, DANGER_SPEED_FACTOR): the controlled run differs (pushed
    fragments knock into others), so the set errs on the large side.
    """
    n = positions.shape[1]
    danger = np.zeros(n, dtype=bool)
    dt = 1.0 / fps
    end = frames[-1]
    landed = np.zeros(n, dtype=bool)
    for i in range(1, len(frames)):
        velocities = (positions[i] - positions[i - 1]) * fps
        landed |= positions[i, :, 2] - radii <= ground_z + GROUND_TOLERANCE_M
        mode = "CONE" if settings.mode == "PATH" else settings.mode
        candidate, _ = collision_prospect(
            positions[i],
            velocities,
            cam_positions[i],
            camera_speed=camera_speed * DANGER_SPEED_FACTOR,
            gravity=gravity,
            ground_z=ground_z,
            safety_radius=DANGER_RADIUS_FACTOR * (settings.safety_radius + settings.margin),
            fragment_radius=radii,
            mode=mode,
            horizon=max((end - frames[i]) * dt, dt),
        )
        danger |= candidate & ~landed
    return danger


# --- the public functions ----------------------------------------------------------------------


class _PositionRecorder:
    """Records the fragments' positions at ``frames`` while a bake steps through them.

    Saves reading the baked cache back afterwards (a frame_set per frame): in
    ``frame_change_post`` the fragments show the frame just simulated.
    """

    def __init__(self, scene, fragments, frames, camera=None):
        self.reader = MatrixReader(scene.rigidbody_world.collection.objects, fragments)
        self.first = int(frames[0])
        self.positions = np.full((len(frames), len(fragments), 3), np.nan)
        self.camera = camera
        self.camera_models = [None] * len(frames)

    def __call__(self, scene, depsgraph=None):
        index = scene.frame_current - self.first
        if 0 <= index < len(self.positions):
            self.positions[index] = self.reader.positions()
            if self.camera is not None:
                self.camera_models[index] = current_camera_model(self.camera, scene)

    def complete(self):
        return not np.isnan(self.positions).any()

    def camera_track(self):
        """(positions, matrices, models) as ``track.camera_track``, or None if incomplete."""
        if self.camera is None or any(m is None for m in self.camera_models):
            return None
        matrices = np.array([m.matrix_world for m in self.camera_models], dtype=float)
        return matrices[:, :3, 3].copy(), matrices, self.camera_models


def _baked_positions(scene, fragments, frames, progress, camera=None):
    """Bake and return (seconds, positions (F,N,3) at ``frames``, the recorder)."""
    recorder = _PositionRecorder(scene, fragments, frames, camera)
    bpy.app.handlers.frame_change_post.append(recorder)
    try:
        seconds = _bake(scene, progress)
    finally:
        bpy.app.handlers.frame_change_post.remove(recorder)
    if recorder.complete():
        return seconds, recorder.positions, recorder
    return seconds, _positions(scene, fragments, frames), recorder


def _bake(scene, progress):
    """Simulate and bake the whole cache anew (it starts before the blast); returns seconds.

    No frames are stepped by hand first: a frame_set of the cache start and start+1 before
    the bake made it start from a half-rebuilt world (a shot 3 m off the true one when the
    artist stood at a later frame), and saved no time once the bake really simulates.
    """
    return explosion.bake(scene, progress=progress).seconds


def _cache_range(scene):
    cache = scene.rigidbody_world.point_cache
    return cache.frame_start, cache.frame_end


def _positions(scene, fragments, frames):
    positions, _ = explosion.read_transforms(fragments, frames, scene=scene)
    return positions


# What dodge_steps yields before each stage (the modal operator's progress).
DODGE_STEPS = (
    "Baking the plain shot",
    "Finding the fragments in danger",
    "Baking the steered pass",
    "Re-simulating from the keys to verify",
)


def dodge(scene=None, *, camera=None, verify=True, progress=True, **settings):
    """Steer the scene's fragments clear of the camera and bake the result.

    Keyword settings override ``scene.camdodge.dodge``: k, camera_speed (m/s, 0 = measured),
    safety_radius (m), margin (m), mode ("SPHERE", "CONE", "PATH"), paper_bookkeeping, cap,
    cap_mode ("ACCELERATION", "FORCE"), scale_by_mass, use_impact_point, edge_weights
    (right, left, top, bottom), frame_start, frame_end, actuate ("DANGER", "ALL").

    Bakes the plain shot first when it is not baked (the "before"), makes motors for the
    fragments in danger, bakes the controlled pass, then (``verify``) re-simulates from the
    keys alone, a second full bake, and reports the largest difference and its seconds.
    Returns a DodgeResult and stores a summary in ``scene.camdodge.results``. Dodging again
    replaces the earlier dodge.
    """
    steps = dodge_steps(scene, camera=camera, verify=verify, progress=progress, **settings)
    try:
        while True:
            next(steps)
    except StopIteration as done:
        return done.value


def dodge_steps(scene=None, *, camera=None, verify=True, progress=True, **settings):
    """``dodge`` one stage at a time: a generator yielding each stage's label (DODGE_STEPS)
    before it runs and returning the DodgeResult. Checks its input before the first yield;
    closing it early (Esc in the modal operator) puts the plain shot back.
    """
    scene = scene or bpy.context.scene
    options = DodgeSettings.from_scene(scene, **settings)
    fragments, camera, start, end = _validate_shot(scene, camera, options)
    stop_live(scene)
    result = DodgeResult(fragments=len(fragments), frames=end - start + 1)
    frames = np.arange(start, end + 1)
    fps = scene_fps(scene)
    had_dodge = bool(actuators.actuator_objects(scene))
    was_baked = scene.rigidbody_world.point_cache.is_baked
    yield DODGE_STEPS[0]
    try:
        actuators.remove_actuators(scene)
        track = None
        if had_dodge or not was_baked:
            result.plain_bake_seconds, plain, recorder = _baked_positions(
                scene, fragments, frames, progress, camera
            )
            track = recorder.camera_track()
        else:
            plain = _positions(scene, fragments, frames)
        yield DODGE_STEPS[1]
        cam_positions, cam_matrices, models = track or camera_track(scene, camera, frames)
        geometry = frame_geometry(models)
        radii = bounding_radii(fragments)
        camera_speed = options.camera_speed or measured_camera_speed(cam_positions, fps)
        result.camera_speed = camera_speed
        gravity = shot_gravity(scene)
        ground_z = scene.camdodge.explosion.ground_z
        if options.actuate == "ALL":
            danger = np.ones(len(fragments), dtype=bool)
        else:
            danger = danger_set(
                plain, radii, cam_positions, frames, fps, gravity, ground_z, options, camera_speed
            )
        result.actuated = int(danger.sum())
        result.hits_before, result.clip_before = shot_metrics(
            plain, radii, cam_positions, cam_matrices, geometry, options.safety_radius
        )
        start_inside = np.linalg.norm(plain[0] - cam_positions[0], axis=1) < (
            options.safety_radius + radii
        )
        if start_inside.any():
            result.warnings.append(
                f"{int(start_inside.sum())} fragment(s) start inside the camera's protected "
                "sphere (is the camera inside the object?): they cannot be steered clear"
            )
        controller = _arm(
            scene,
            camera,
            fragments,
            danger,
            options,
            camera_speed,
            axes=push_axes(cam_matrices),
            camera_path=(frames, cam_positions),
        )
        yield DODGE_STEPS[2]
        _active_controllers[scene.name] = controller
        try:
            result.control_seconds, controlled, _ = _baked_positions(
                scene, fragments, frames, progress
            )
        finally:
            _active_controllers.pop(scene.name, None)
        if controller.unactuated.any():
            result.warnings.append(
                f"{int(controller.unactuated.sum())} fragment(s) became candidates without a "
                "motor (knocked into danger by others); dodge with actuate='ALL' if they hit"
            )
        if verify:
            yield DODGE_STEPS[3]
            result.verify_seconds = _bake(scene, progress)
            # Read back from the baked cache: what plays and renders, checked against what
            # the steered pass showed while it ran.
            rebaked = _positions(scene, fragments, frames)
            result.rebake_max_deviation_m = float(np.abs(rebaked - controlled).max())
            controlled = rebaked
        result.hits_after, result.clip_after = shot_metrics(
            controlled, radii, cam_positions, cam_matrices, geometry, options.safety_radius
        )
        history = [controller.candidates_per_frame.get(int(f), 0) for f in frames]
        result.candidates_per_frame = history
        result.effort_dv, result.touched = controller.effort()
    except BaseException:
        # Leave the plain shot, never a half-built dodge (also on Esc: GeneratorExit).
        _active_controllers.pop(scene.name, None)
        actuators.remove_actuators(scene)
        if was_baked:
            _bake(scene, progress=False)
        else:
            explosion.free_bake(scene)
        raise
    _store_results(scene, result)
    return result


def push_axes(cam_matrices, tolerance_deg=0.5):
    """Motor directions for a shot: the camera's right and up when it never turns.

    Every push is along the camera's right or up axis, so a camera whose view direction
    stays put needs two motors per fragment instead of three (world X, Y, Z).
    """
    rotations = np.asarray(cam_matrices, dtype=float)[:, :3, :3]
    forward = -rotations[:, :, 2] / np.linalg.norm(rotations[:, :, 2], axis=1, keepdims=True)
    if np.min(forward @ forward[0]) < np.cos(np.radians(tolerance_deg)):
        return np.array(actuators.WORLD_AXES)
    right = rotations[0, :, 0] / np.linalg.norm(rotations[0, :, 0])
    up = np.cross(forward[0], right)  # exactly orthogonal even for a sheared camera matrix
    return np.array([right, -up if up @ rotations[0, :, 1] < 0 else up])


def _arm(scene, camera, fragments, danger, options, camera_speed, axes=None, **controller_options):
    """Motors for the fragments in ``danger`` and the controller that drives them."""
    bank = actuators.MotorBank.create(
        scene,
        [f for f, d in zip(fragments, danger, strict=True) if d],
        actuators.WORLD_AXES if axes is None else axes,
    )
    return Controller(
        scene,
        camera,
        fragments,
        bank,
        options,
        frame_range=_cache_range(scene),
        camera_speed=camera_speed,
        **controller_options,
    )


def _store_results(scene, result):
    out = scene.camdodge.results
    out.valid = True
    out.fragments = result.fragments
    history = result.candidates_per_frame
    nonzero = [c for c in history if c]
    out.candidates_start = nonzero[0] if nonzero else 0
    out.candidates_end = history[-1] if history else 0
    out.hits_before, out.hits_after = result.hits_before, result.hits_after
    out.clip_before, out.clip_after = result.clip_before, result.clip_after
    out.touched = result.touched
    out.effort_dv = result.effort_dv
    dev = result.rebake_max_deviation_m
    out.rebake_max_deviation_m = dev if np.isfinite(dev) else -1.0


def clear_dodge(scene=None, *, bake=True, progress=True):
    """Remove every actuator, key and handler effect; re-bake the plain shot (``bake``)."""
    scene = scene or bpy.context.scene
    stop_live(scene)
    removed = actuators.remove_actuators(scene)
    scene.camdodge.results.valid = False
    world = scene.rigidbody_world
    if world is not None and removed:
        explosion.free_bake(scene)
        if bake and world.enabled and shot_fragments(scene):
            _bake(scene, progress)
    return removed


# --- live mode ---------------------------------------------------------------------------------


def start_live(scene=None, *, camera=None, **settings):
    """Steer live while the timeline plays on an unbaked cache (the camera may be moved).

    Motors are made up front (constraints cannot be added mid-simulation) for every fragment
    the blast sends into the camera's reach sphere (``launch_danger``): with a top camera
    speed, that is every fragment the camera could possibly meet. Returns the controller.
    """
    scene = scene or bpy.context.scene
    options = DodgeSettings.from_scene(scene, **settings)
    fragments, camera, start, end = _validate_shot(scene, camera, options)
    stop_live(scene)
    actuators.remove_actuators(scene)
    explosion.free_bake(scene)
    cam_positions, _, _ = camera_track(scene, camera, np.arange(start, end + 1))
    camera_speed = options.camera_speed or measured_camera_speed(cam_positions, scene_fps(scene))
    camera_speed = camera_speed or LIVE_DEFAULT_CAMERA_SPEED
    danger = launch_danger(scene, fragments, cam_positions[0], options, camera_speed)
    controller = _arm(scene, camera, fragments, danger, options, camera_speed, live=True)
    _active_controllers[scene.name] = controller
    scene.camdodge.dodge.live = True
    return controller


def launch_velocities(scene, fragments):
    """Positions and velocities right after the blast, from the hand-off keys; None if absent.

    The explosion keys each fragment at the blast frame S (rest) and S+1 (rest + v/fps), so
    the launch state is known before anything is simulated.
    """
    from . import compat

    blast = scene.camdodge.explosion.start_frame
    positions = np.empty((len(fragments), 3))
    velocities = np.empty((len(fragments), 3))
    for i, obj in enumerate(fragments):
        for axis in range(3):
            fcurve = compat.find_fcurve(obj, "location", axis)
            if fcurve is None:
                return None
            before, after = fcurve.evaluate(blast), fcurve.evaluate(blast + 1)
            positions[i, axis] = after
            velocities[i, axis] = (after - before) * scene_fps(scene)
    return positions, velocities


def launch_danger(scene, fragments, camera_position, settings, camera_speed):
    """Fragments the blast sends into the camera's reach sphere (the paper's t = 0 test).

    With a top camera speed, the sphere holds every place the camera can get to before a
    fragment lands, so these are all the fragments it could meet, wherever it is driven;
    the margin is doubled for fragments knocked off course by others. All fragments when
    the launch is not known (a force-field launch, or a simulation made elsewhere).
    """
    launch = launch_velocities(scene, fragments)
    if launch is None:
        return np.ones(len(fragments), dtype=bool)
    positions, velocities = launch
    cache = scene.rigidbody_world.point_cache
    candidate, _ = collision_prospect(
        positions,
        velocities,
        camera_position,
        camera_speed=camera_speed * 1.5,
        gravity=shot_gravity(scene),
        ground_z=scene.camdodge.explosion.ground_z,
        safety_radius=2 * (settings.safety_radius + settings.margin),
        fragment_radius=bounding_radii(fragments),
        mode="SPHERE",
        horizon=max((cache.frame_end - cache.frame_start) / scene_fps(scene), 1e-3),
    )
    return candidate


def _start_live_from_handler(scene):
    """Resume live mode in a file saved with it on (motors are already there)."""
    bank = actuators.MotorBank.find(scene)
    camera = scene.camera
    if bank is None or camera is None:
        return None
    options = DodgeSettings.from_scene(scene)
    speed = options.camera_speed or LIVE_DEFAULT_CAMERA_SPEED
    controller = Controller(
        scene,
        camera,
        shot_fragments(scene),
        bank,
        options,
        frame_range=_cache_range(scene),
        camera_speed=speed,
        live=True,
    )
    _active_controllers[scene.name] = controller
    return controller


def stop_live(scene=None, *, remove=True):
    """Switch live mode off and (``remove``) delete its motors and keys."""
    scene = scene or bpy.context.scene
    was_live = scene.camdodge.dodge.live
    controller = _active_controllers.pop(scene.name, None)
    if was_live:
        scene.camdodge.dodge.live = False
        if remove:
            actuators.remove_actuators(scene)
            if scene.rigidbody_world is not None:
                explosion.free_bake(scene)
    return controller is not None or was_live
