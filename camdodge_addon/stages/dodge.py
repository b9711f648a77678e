"""Camera dodge: steer endangered fragments toward the nearest frame edge, then verify.

The steered pass is an ordinary rigid-body bake with the controller (``controller.py``)
active in ``frame_change_pre``: it keys the motors of the fragments in danger as the bake
steps. The keys stay, so a plain bake with the handler idle reproduces the pass. The verify
is such a bake, a true re-simulation from the keys alone (every bake here is, see
``blender.world.bake``), and its largest difference to the pass is reported
(``rebake_max_deviation_m``).
"""

import dataclasses

import bpy
import numpy as np

from .. import session
from ..blender import motors, world
from ..blender.camera import current_camera_model
from ..blender.journal import Journal
from ..blender.shot import CameraTrack, Shot, shot_fragments
from ..blender.world import MatrixReader
from ..core import control, metrics
from ..settings import DodgeOptions
from .controller import Controller
from .live import stop_live

# How much the plain bake's danger set over-reaches (radius, camera speed): the steered run
# differs from the plain one (pushed fragments knock into others). On the three shipped shots
# 1.5 and 1.25 give every fragment that became a candidate in the steered pass a motor,
# with a third fewer motors than 2 and 1.5 (fragments without one are warned about).
DANGER_RADIUS_FACTOR = 1.5
DANGER_SPEED_FACTOR = 1.25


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
    # the part of effort_dv pushed at the floor tau = tau_floor_frames (impact near or now)
    effort_at_floor_dv: float = 0.0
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


def shot_metrics(positions, radii, cam_positions, cam_matrices, geometry, protect_radius):
    hits, _ = metrics.camera_hits(positions, radii, cam_positions, protect_radius)
    clip, _ = metrics.clip_intrusions(positions, radii, cam_matrices, geometry)
    return int(hits.sum()), int(clip.sum())


class _PositionRecorder:
    """Records the fragments' positions at ``frames`` while a bake steps through them.

    Saves reading the baked cache back afterwards (a frame_set per frame): in
    ``frame_change_post`` the fragments show the frame just simulated.
    """

    def __init__(self, shot, with_camera=False):
        self.reader = MatrixReader(shot.scene.rigidbody_world.collection.objects, shot.fragments)
        self.first = int(shot.frames[0])
        self.positions = np.full((len(shot.frames), len(shot.fragments), 3), np.nan)
        self.camera = shot.camera if with_camera else None
        self.camera_models = [None] * len(shot.frames)

    def __call__(self, scene, depsgraph=None):
        index = scene.frame_current - self.first
        if 0 <= index < len(self.positions):
            self.positions[index] = self.reader.positions()
            if self.camera is not None:
                self.camera_models[index] = current_camera_model(self.camera, scene)

    def complete(self):
        return not np.isnan(self.positions).any()

    def camera_track(self):
        """The camera as the bake showed it (a CameraTrack), or None if incomplete."""
        if self.camera is None or any(m is None for m in self.camera_models):
            return None
        matrices = np.array([m.matrix_world for m in self.camera_models], dtype=float)
        return CameraTrack(matrices[:, :3, 3].copy(), matrices, self.camera_models)


def _baked_positions(shot, progress, with_camera=False):
    """Bake (a true simulation); returns (seconds, positions (F,N,3) at the shot's frames,
    the recorder)."""
    recorder = _PositionRecorder(shot, with_camera)
    bpy.app.handlers.frame_change_post.append(recorder)
    try:
        seconds = world.bake(shot.scene, progress=progress).seconds
    finally:
        bpy.app.handlers.frame_change_post.remove(recorder)
    if recorder.complete():
        return seconds, recorder.positions, recorder
    return seconds, _positions(shot), recorder


def _positions(shot):
    return world.read_transforms(shot.fragments, shot.frames, scene=shot.scene)[0]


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
    options = DodgeOptions.from_group(scene.camdodge.dodge, **settings)
    shot = Shot.open(scene, camera, options.frame_start, options.frame_end)
    stop_live(scene)
    result = DodgeResult(fragments=len(shot.fragments), frames=len(shot.frames))
    had_dodge = bool(motors.actuator_objects(scene))
    was_baked = scene.rigidbody_world.point_cache.is_baked
    yield DODGE_STEPS[0]
    # Whatever happens half-way (an error, Esc: GeneratorExit), the plain shot comes back.
    journal = Journal()
    journal.add(lambda: _restore_plain(scene, was_baked))
    try:
        motors.remove_actuators(scene)
        if had_dodge or not was_baked:
            result.plain_bake_seconds, plain, recorder = _baked_positions(
                shot, progress, with_camera=True
            )
            shot.track = recorder.camera_track() or shot.track
        else:
            plain = _positions(shot)
        yield DODGE_STEPS[1]
        track = shot.track
        camera_speed = options.resolve_camera_speed(shot.measured_camera_speed())
        result.camera_speed = camera_speed
        step_settings = control.StepSettings.from_options(
            options,
            camera_speed=camera_speed,
            gravity=shot.gravity,
            ground_z=shot.ground_z,
            radii=shot.radii,
            masses=shot.masses,
            dt=1.0 / shot.fps,
        )
        if options.k == 0 or options.cap == 0:  # the push is off: no motor would ever act
            danger = np.zeros(len(shot.fragments), dtype=bool)
        elif options.actuate == "ALL":
            danger = np.ones(len(shot.fragments), dtype=bool)
        else:
            danger = control.danger_set(
                plain,
                track.positions,
                step_settings,
                shot.fps,
                shot.substeps,
                radius_factor=DANGER_RADIUS_FACTOR,
                speed_factor=DANGER_SPEED_FACTOR,
            )
        result.actuated = int(danger.sum())
        result.hits_before, result.clip_before = shot_metrics(
            plain,
            shot.radii,
            track.positions,
            track.matrices,
            track.geometry,
            options.safety_radius,
        )
        start_inside = np.linalg.norm(plain[0] - track.positions[0], axis=1) < (
            options.safety_radius + shot.radii
        )
        if start_inside.any():
            result.warnings.append(
                f"{int(start_inside.sum())} fragment(s) start inside the camera's protected "
                "sphere (is the camera inside the object?): they cannot be steered clear"
            )
        bank = motors.MotorBank.create(
            scene,
            [f for f, d in zip(shot.fragments, danger, strict=True) if d],
            control.push_axes(track.matrices),
        )
        controller = Controller(
            shot,
            bank,
            options,
            camera_speed=camera_speed,
            camera_path=(shot.frames, track.positions),
        )
        yield DODGE_STEPS[2]
        session.attach(scene, controller)
        try:
            result.control_seconds, controlled, _ = _baked_positions(shot, progress)
        finally:
            session.detach(scene)
        if controller.unactuated.any():
            result.warnings.append(
                f"{int(controller.unactuated.sum())} fragment(s) became candidates without a "
                "motor (knocked into danger by others); dodge with actuate='ALL' if they hit"
            )
        if verify:
            yield DODGE_STEPS[3]
            result.verify_seconds = world.bake(scene, progress=progress).seconds
            # Read back from the baked cache: what plays and renders, checked against what
            # the steered pass showed while it ran.
            rebaked = _positions(shot)
            result.rebake_max_deviation_m = float(np.abs(rebaked - controlled).max())
            controlled = rebaked
        result.hits_after, result.clip_after = shot_metrics(
            controlled, shot.radii, track.positions, track.matrices, track.geometry,
            options.safety_radius,
        )  # fmt: skip
        history = [controller.candidates_per_frame.get(int(f), 0) for f in shot.frames]
        result.candidates_per_frame = history
        result.effort_dv, result.touched = controller.effort()
        result.effort_at_floor_dv = controller.floor_dv
    except BaseException:
        journal.rollback()
        raise
    _store_results(scene, result)
    return result


def _restore_plain(scene, was_baked):
    """Never a half-built dodge: no controller, no motors, the plain shot (re-simulated)."""
    session.detach(scene)
    motors.remove_actuators(scene)
    if was_baked:
        world.bake(scene, progress=False)
    else:
        world.free_bake(scene)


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
    """Remove every actuator, key and handler effect; re-simulate the plain shot (``bake``)."""
    scene = scene or bpy.context.scene
    stop_live(scene)
    removed = motors.remove_actuators(scene)
    scene.camdodge.results.valid = False
    rigid_world = scene.rigidbody_world
    if rigid_world is not None and removed:
        world.free_bake(scene)
        if bake and rigid_world.enabled and shot_fragments(scene):
            world.bake(scene, progress=progress)
    return removed
