"""Camera dodge: steer endangered fragments out of the frame (by the escape), then verify.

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

from .. import session, tags
from ..blender import fields, motors, recordings, world
from ..blender.bodies import chosen_objects, moving_at_cache_start_warning, shot_fragments
from ..blender.journal import Journal
from ..blender.shot import Shot
from ..blender.states import read_states
from ..core import shortfall
from ..core.camera import project_to_frame
from ..core.danger import danger_set, launch_danger_set, push_axes
from ..errors import CamDodgeError
from ..settings import DodgeOptions
from . import marks
from .controller import Controller
from .evaluate import exit_mix, keyed_delta_v, shot_summary
from .live import back_to_plain, launch_velocities, stop_live

# How much the plain bake's danger set over-reaches (radius, camera speed): the steered run
# differs from the plain one (pushed fragments knock into others). On the three shipped shots
# 1.5 and 1.25 give every fragment that became a candidate in the steered pass a motor,
# with a third fewer motors than 2 and 1.5 (fragments without one are warned about).
DANGER_RADIUS_FACTOR = 1.5
DANGER_SPEED_FACTOR = 1.25
# A fragment knocked into danger without motors gets them and the pass runs again, at most
# this many passes in all (then a warning names them).
MAX_PASSES = 3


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
    hits_before: int | None = 0  # None: no plain bake was needed, the "before" is not measured
    hits_after: int = 0
    clip_before: int | None = 0
    clip_after: int = 0
    rebake_max_deviation_m: float = float("nan")
    plain_bake_seconds: float = 0.0
    control_seconds: float = 0.0  # the steered pass (all of them, see reruns)
    verify_seconds: float = 0.0
    reruns: int = 0  # passes run again for fragments knocked into danger without motors
    # still hitting or cut open after the dodge, and why (core.shortfall.REASONS -> count)
    unavoided: int = 0
    unavoided_reasons: dict = dataclasses.field(default_factory=dict)
    unavoided_needed_max_mps2: float | None = None  # the largest need above the cap
    unavoided_cap_mps2: float | None = None  # and that cap
    # the escape (settings.DodgeOptions.escape): how often a fragment's push changed edge
    escape_changes: int = 0
    # pushed past the cap to clear the camera (cap_policy NEVER_HIT), hardest first:
    # [dict(name, peak_mps2, frames=(first, last), frame_xy=(x, y) at the first, -1..1)]
    rescued: list = dataclasses.field(default_factory=list)
    cameras: int = 1  # cameras followed (timeline markers' camera cuts)
    cuts: int = 0  # camera cuts in the frame range
    exits: dict = dataclasses.field(default_factory=dict)  # steered fragments per frame edge
    # the exit mix (exit_shares) summing to 1, None when none is asked; of the steered
    # fragments leaving by an edge, the share by each (right, left, top, bottom)
    exit_shares_asked: list | None = None
    exit_shares_achieved: list | None = None
    warnings: list = dataclasses.field(default_factory=list)

    def to_dict(self):
        return dataclasses.asdict(self)


def shot_metrics(positions, radii, track, protect_radius):
    """(hits, near-clip intrusions, (N,) bool: the fragments doing either) against the
    camera active at each frame."""
    hits, _ = track.hits(positions, radii, protect_radius)
    clip, _ = track.clip_intrusions(positions, radii)
    return int(hits.sum()), int(clip.sum()), hits | clip


def _baked_states(shot, progress):
    """Bake (a true simulation); returns (seconds, centres (F,N,3), linear parts (F,N,3,3)
    at the shot's frames, the bake's recording)."""
    baked = world.bake(shot.scene, progress=progress)
    centres, linear = read_states(shot, recording=baked.recording)
    return baked.seconds, centres, linear, baked.recording


# What dodge_steps yields before each stage (the modal operator's progress).
DODGE_STEPS = (
    "Baking the plain shot",
    "Finding the fragments in danger",
    "Baking the steered pass",
    "Re-simulating from the keys to verify",
)


def dodge(scene=None, *, camera=None, objects=None, progress=True, **settings):
    """Steer the scene's debris clear of the camera and bake the result.

    The debris is every active rigid body of the scene's rigid body world, whoever made it
    (CamDodge's Explode, Blender's Add Active, another add-on), or only ``objects``
    (``selected_only=True``: the selected ones). Their objects and settings are left as
    they were; Clear Dodge gives the plain shot back.

    Keyword settings (settings.DodgeOptions: k, camera_speed, safety_radius, mode, cap, ...,
    verify) override the panel's ``scene.camdodge.dodge``.

    Bakes the plain shot first when it is not baked (the "before"), makes motors for the
    fragments in danger, bakes the controlled pass, then (``verify``, off by default: the
    pass is deterministic, which the tests check) re-simulates from the keys alone, a second
    full bake, and reports the largest difference and its seconds.
    Returns a DodgeResult and stores a summary in ``scene.camdodge.results``. Dodging again
    replaces the earlier dodge.
    """
    steps = dodge_steps(scene, camera=camera, objects=objects, progress=progress, **settings)
    try:
        while True:
            next(steps)
    except StopIteration as done:
        return done.value


def dodge_steps(scene=None, *, camera=None, objects=None, progress=True, **settings):
    """``dodge`` one stage at a time: a generator yielding each stage's label (DODGE_STEPS)
    before it runs and returning the DodgeResult. Checks its input before the first yield;
    closing it early (Esc in the modal operator) puts the plain shot back.
    """
    scene = scene or bpy.context.scene
    options = DodgeOptions.from_group(scene.camdodge.dodge, **settings)
    objects = chosen_objects(scene, objects, options.selected_only)
    # The camera track from the cached bake's recording; without one, from the plain bake's
    # below when there is one (no frame loop over the scene for it), else from the scene.
    recording = recordings.last_bake(scene)
    shot = Shot.open(
        scene, camera, options.frame_start, options.frame_end, objects=objects,
        recording=recording, with_track=recording is not None,
    )  # fmt: skip
    stop_live(scene)
    result = DodgeResult(fragments=len(shot.fragments), frames=len(shot.frames))
    unsteady_start = moving_at_cache_start_warning(scene)
    if unsteady_start:
        result.warnings.append(unsteady_start)
    had_dodge = bool(motors.actuator_objects(scene))
    was_baked = scene.rigidbody_world.point_cache.is_baked
    yield DODGE_STEPS[0]
    # Whatever happens half-way (an error, Esc: GeneratorExit), the plain shot comes back.
    journal = Journal()
    journal.add(lambda: back_to_plain(scene, was_baked))
    try:
        motors.remove_actuators(scene)
        # The danger set: AUTO takes the plain shot in the cache when there is one (it also
        # gives the before), else the launch state when CamDodge keyed it (no plain bake
        # first); a shot launched otherwise is baked plain first. PLAIN and LAUNCH force one.
        plain_cached = was_baked and not had_dodge
        # Dodging a dodged shot again takes the danger set from where the last dodge did.
        last_source = scene.get(tags.DANGER_SOURCE) if had_dodge else None
        from_plain = options.danger_from == "PLAIN" or (
            options.danger_from == "AUTO" and (plain_cached or last_source == "PLAIN")
        )
        # (read only when used: 3 F-curves a fragment, 15 ms at 512)
        launch = None if from_plain else launch_velocities(scene, shot.fragments)
        plain = plain_linear = None
        if plain_cached:
            plain, plain_linear = read_states(shot, recording=recording)
        elif launch is None:
            result.plain_bake_seconds, plain, plain_linear, recording = _baked_states(
                shot, progress
            )
        if shot.track is None:
            shot = shot.with_camera_track(recording)
        yield DODGE_STEPS[1]
        track = shot.track
        camera_speed = options.resolve_camera_speed(shot.measured_camera_speed())
        result.camera_speed = camera_speed
        result.cameras, result.cuts = track.camera_count, track.cut_count
        step_settings = shot.step_settings(options, camera_speed)
        danger = _danger(shot, options, step_settings, plain, plain_linear, launch)
        if plain is not None:
            result.hits_before, result.clip_before, _ = shot_metrics(
                plain, shot.radii, track, options.safety_radius
            )
            start = plain[0]
        else:  # no plain bake was needed: the "before" is not measured
            result.hits_before = result.clip_before = None
            start = np.array([o[tags.REST_LOCATION] for o in shot.fragments])  # Explode's
        start_inside = np.linalg.norm(start - track.positions[0], axis=1) < (
            options.safety_radius + shot.radii
        )
        if start_inside.any():
            result.warnings.append(
                f"{int(start_inside.sum())} fragment(s) start inside the camera's protected "
                "sphere (is the camera inside the object?): they cannot be steered clear"
            )
        controller = _arm(shot, danger, options, camera_speed, track)
        result.warnings.extend(controller.warnings)  # (force fields it cannot predict)
        yield DODGE_STEPS[2]
        for attempt in range(MAX_PASSES):
            if attempt:
                controller = _arm(shot, danger, options, camera_speed, track)
            session.attach(scene, controller)
            try:
                seconds, controlled, _, _ = _baked_states(shot, progress)
            finally:
                session.detach(scene)
            if controller.failure is not None:
                frame, error = controller.failure
                raise CamDodgeError(
                    f"The steered pass failed at frame {frame} ({type(error).__name__}: "
                    f"{error}); the plain shot is back"
                ) from error
            result.control_seconds += seconds
            missed = controller.unactuated
            if not missed.any() or attempt == MAX_PASSES - 1:
                break
            # Knocked into danger by others: give them motors too and steer once more.
            danger = danger | missed
            result.reruns += 1
            motors.remove_actuators(scene)
        result.actuated = int(danger.sum())
        if controller.unactuated.any():
            result.warnings.append(
                f"{int(controller.unactuated.sum())} fragment(s) became candidates without a "
                "motor (knocked into danger by others); dodge with actuate='ALL' if they hit"
            )
        # A FIELDS pass is not bit-identical to a re-simulation of its keys (docs/METHOD.md):
        # always re-simulate, so the cache holds what the keys give.
        if options.verify or options.actuator == "FIELDS":
            yield DODGE_STEPS[3]
            # What the re-simulation showed, checked against what the steered pass showed.
            result.verify_seconds, rebaked, _, _ = _baked_states(shot, progress)
            result.rebake_max_deviation_m = float(np.abs(rebaked - controlled).max())
            controlled = rebaked
        result.hits_after, result.clip_after, failed = shot_metrics(
            controlled, shot.radii, track, options.safety_radius
        )
        _note_unavoided(result, controller.unavoided(failed))
        marks.store(shot.fragments, controller.ever_candidate, controller.pushes, failed)
        history = [controller.candidates_per_frame.get(int(f), 0) for f in shot.frames]
        result.candidates_per_frame = history
        result.effort_dv, result.touched = controller.effort()
        result.escape_changes = controller.escape_changes()
        _note_rescued(result, shot, controller, options)
        result.effort_at_floor_dv = controller.floor_dv
        if options.actuator == "FIELDS":  # their spill onto neighbours counts too
            result.effort_dv, result.touched = fields.effort(shot, controlled)
        # Where the steered debris left the frame, measured as evaluate measures it.
        keyed = keyed_delta_v(scene, shot.fragments, shot.frames, controlled)
        result.exits = shot_summary(shot, controlled, keyed, options)["steered_exits"]
        mix = exit_mix(result.exits, options.exit_shares)
        result.exit_shares_asked = mix["exit_shares_asked"]
        result.exit_shares_achieved = mix["exit_shares_achieved"]
    except BaseException:
        journal.rollback()
        raise
    scene[tags.DANGER_SOURCE] = "PLAIN" if launch is None else "LAUNCH"
    _store_results(scene, result)
    return result


def _note_rescued(result, shot, controller, options):
    """The fragments pushed past the cap, where they were in the frame, and a warning."""
    rescues = controller.rescues()
    for rescue in rescues:
        first, _ = rescue["frames"]
        index = int(np.clip(first - 1 - shot.frames[0], 0, len(shot.frames) - 1))
        x, y, _ = project_to_frame(np.array([rescue["position"]]), shot.track.models[index])
        rescue["name"] = shot.fragments[rescue.pop("index")].name
        rescue["frame_xy"] = (round(float(x[0]), 3), round(float(y[0]), 3))
        del rescue["position"]
    result.rescued = rescues
    if rescues:
        peak = rescues[0]["peak_mps2"]
        frames = [r["frames"] for r in rescues]
        result.warnings.append(
            f"{len(rescues)} fragment(s) pushed past the cap of {options.cap:g} to clear the "
            f"camera (cap_policy NEVER_HIT): up to {peak:.3g} m/s^2 ({peak / 9.80665:.2g} g), "
            f"frames {min(f[0] for f in frames)}-{max(f[1] for f in frames)}"
        )


def _note_unavoided(result, summary):
    result.unavoided = summary["count"]
    result.unavoided_reasons = summary["reasons"]
    result.unavoided_needed_max_mps2 = summary["needed_max_mps2"]
    result.unavoided_cap_mps2 = summary["cap_mps2"]
    if summary["count"]:
        result.warnings.append(shortfall.describe(summary))


def _danger(shot, options, step_settings, plain, plain_linear, launch):
    """(N,) bool: the fragments that get motors, from the plain bake or the launch state."""
    count = len(shot.fragments)
    if options.k == 0 or options.cap == 0:  # the push is off: no motor would ever act
        return np.zeros(count, dtype=bool)
    if options.actuate == "ALL":
        return np.ones(count, dtype=bool)
    factors = dict(radius_factor=DANGER_RADIUS_FACTOR, speed_factor=DANGER_SPEED_FACTOR)
    if launch is None:
        cameras = shot.track.stacked_positions()  # every camera followed, active or not
        return danger_set(
            plain, cameras, step_settings, shot.fps, shot.substeps, **factors,
            linear=plain_linear, cam_models=shot.track.models, first_free=shot.first_free(),
        )  # fmt: skip
    positions, velocities = launch  # at the blast frame + 1, from the hand-off keys
    index = int(np.clip(shot.blast_frame + 1 - shot.frames[0], 0, len(shot.frames) - 1))
    horizon = max((shot.frames[-1] - shot.frames[index]) / shot.fps, 1.0 / shot.fps)
    camera = shot.track.stacked_positions()[:, index]
    return launch_danger_set(
        positions, velocities, camera, step_settings, horizon, **factors,
        camera=shot.track.models[index],
    )  # fmt: skip


def _arm(shot, danger, options, camera_speed, track):
    """Motors for the fragments in ``danger`` and the controller that drives them."""
    bank = fields.bank_class(options.actuator).create(
        shot.scene,
        [f for f, d in zip(shot.fragments, danger, strict=True) if d],
        # Pushes follow every camera followed: the one active now or one cut to later.
        push_axes(np.concatenate([v.matrices for v in track.views or [track]])),
    )
    return Controller(
        shot, bank, options, camera_speed=camera_speed, camera_path=(shot.frames, track.positions)
    )


EDGES = ("right", "left", "top", "bottom")  # the Results panel's exits, in this order


def _store_results(scene, result):
    out = scene.camdodge.results
    out.valid = True
    out.fragments = result.fragments
    history = result.candidates_per_frame
    nonzero = [c for c in history if c]
    out.candidates_start = nonzero[0] if nonzero else 0
    out.candidates_end = history[-1] if history else 0
    unknown = -1  # the panel shows "not measured"
    out.hits_before = unknown if result.hits_before is None else result.hits_before
    out.clip_before = unknown if result.clip_before is None else result.clip_before
    out.hits_after, out.clip_after = result.hits_after, result.clip_after
    out.touched = result.touched
    out.unavoided = result.unavoided
    out.unavoided_why = shortfall.describe({
        "count": result.unavoided, "reasons": result.unavoided_reasons,
        "needed_max_mps2": result.unavoided_needed_max_mps2,
        "cap_mps2": result.unavoided_cap_mps2,
    })  # fmt: skip
    out.cameras, out.cuts = result.cameras, result.cuts
    out.effort_dv = result.effort_dv
    out.exits = [result.exits.get(edge, 0) for edge in EDGES]
    out.warnings = "\n".join(result.warnings)
    dev = result.rebake_max_deviation_m
    out.rebake_max_deviation_m = dev if np.isfinite(dev) else -1.0


def clear_dodge(scene=None, *, bake=True, progress=True):
    """Remove every actuator, key and handler effect; re-simulate the plain shot (``bake``)."""
    scene = scene or bpy.context.scene
    if scene.get(tags.KEYFRAMED):
        raise CamDodgeError(
            "The shot is keyframes now (Bake to Keyframes): there is no simulation to clear "
            "the dodge from; undo the bake to keyframes to get it back"
        )
    stop_live(scene)
    marks.clear(scene)
    removed = motors.remove_actuators(scene)
    scene.camdodge.results.valid = False
    scene.pop(tags.DANGER_SOURCE, None)
    rigid_world = scene.rigidbody_world
    if rigid_world is not None and removed:
        world.free_bake(scene)
        if bake and rigid_world.enabled and shot_fragments(scene):
            world.bake(scene, progress=progress)
    return removed
