"""Measure a baked shot: hits, near-clip intrusions, effort, exits, pile-up, candidates.

Everything is read from the scene itself (the baked cache, the camera's animation and the
motors' keys), so a shot saved to .blend and reopened evaluates the same.
"""

import bpy
import numpy as np

from ..blender import compat, fields, motors, recordings, world
from ..blender.bodies import chosen_objects
from ..blender.effectors import field_tracks
from ..blender.shot import Shot
from ..blender.states import read_states
from ..core import metrics, shortfall
from ..core.replay import replay_candidates
from ..core.step_settings import rooms_below
from ..errors import CamDodgeError
from ..settings import DodgeOptions


def keyed_delta_v(scene, fragments, frames, positions=None):
    """(F,N,3) velocity the actuators' keys add over the step into each frame (m/s).

    Force fields push every body within their reach: with the shot's ``positions`` (F,N,3)
    that spill onto neighbours is counted too (``fields.spill_delta_v``); without, each
    field's push is put on its own fragment.
    """
    delta_v = np.zeros((len(frames), len(fragments), 3))
    field_bank = fields.FieldBank.find(scene)
    if field_bank is not None and positions is not None:
        masses = np.array([f.rigid_body.mass for f in fragments])
        substeps = scene.rigidbody_world.substeps_per_frame
        return fields.spill_delta_v(scene, field_bank, fragments, frames, positions, masses,
                                    substeps)  # fmt: skip
    if field_bank is not None:
        column = {f.name: i for i, f in enumerate(fragments)}
        dt = 1.0 / world.simulation_fps(scene)
        keyed = field_bank.keyed_fields(frames)
        for fragment, (strength, _, _, axis) in zip(field_bank.fragments, keyed, strict=True):
            if fragment.name in column:
                push = (strength * dt / fragment.rigid_body.mass * dt)[:, None] * axis
                delta_v[:, column[fragment.name]] += push
        return delta_v
    bank = motors.MotorBank.find(scene)
    if bank is None:
        return delta_v
    column = {f.name: i for i, f in enumerate(fragments)}
    dt = 1.0 / world.simulation_fps(scene)
    # The value keyed at frame f is the push over the step into f (blender/motors.py).
    key_frames = np.asarray(frames, dtype=float)
    for fragment, row in zip(bank.fragments, bank.motors, strict=True):
        if fragment.name not in column:
            continue
        mass = fragment.rigid_body.mass
        for empty in row:
            size = compat.step_curve(compat.find_fcurve(empty, motors.IMPULSE_PATH), key_frames)
            sign = -np.sign(
                compat.step_curve(compat.find_fcurve(empty, motors.VELOCITY_PATH), key_frames)
            )
            switch = compat.find_fcurve(empty, motors.ENABLED_PATH)  # None: older files
            if switch is not None and len(switch.keyframe_points):
                size = size * (compat.step_curve(switch, key_frames) >= 0.5)
            direction = motors.motor_direction(empty)
            delta_v[:, column[fragment.name]] += (size * sign / mass * dt)[:, None] * direction
    return delta_v


def shot_summary(shot, positions, delta_v, options, plain_positions=None):
    """``core.metrics.summarize`` of ``positions`` (F,N,3) against the shot's camera track,
    by the one rule every method is measured by (evaluate's; the dodge's exits per edge)."""
    track = shot.track
    return metrics.summarize(
        positions, shot.radii, track.matrices, track.geometry, shot.fps,
        options.safety_radius, delta_v=delta_v, plain_positions=plain_positions,
        room_below=rooms_below(
            shot.step_settings(options, 0.0), track.positions, track.models
        ),
    )  # fmt: skip


def _unavoided(scene, shot, positions, options, step_settings, replay, delta_v):
    """What a dodged shot still could not avoid, and why (``core.shortfall``), from the
    prediction's replay: keys unavoided, unavoided_reasons, unavoided_needed_max_mps2,
    unavoided_why. None each on a shot that is not dodged (nothing tried to avoid it)."""
    bank = fields.find_bank(scene)
    if bank is None:
        return dict.fromkeys(("unavoided", "unavoided_reasons", "unavoided_needed_max_mps2",
                              "unavoided_why"))  # fmt: skip
    track = shot.track
    hits, _ = track.hits(positions, shot.radii, options.safety_radius)
    clip, _ = track.clip_intrusions(positions, shot.radii)
    steered = {f.name for f in bank.fragments}
    has_motor = np.array([f.name in steered for f in shot.fragments])
    s = step_settings
    cap_accel = shortfall.cap_acceleration(s.cap, s.cap_mode, s.masses)
    summary = shortfall.unavoided(
        hits | clip,
        needed=replay.needed,
        cap_accel=shortfall.reach_acceleration(cap_accel, s.cap_policy),
        at_cap=shortfall.first_push_at_cap(delta_v * shot.fps, cap_accel),
        unactuated=np.isfinite(replay.needed) & ~has_motor,
        inside_at_start=replay.inside_at_start,
        push_off=s.k == 0 or s.cap == 0,
    )
    return {
        "unavoided": summary["count"],
        "unavoided_reasons": summary["reasons"],
        "unavoided_needed_max_mps2": summary["needed_max_mps2"],
        "unavoided_why": shortfall.describe(summary),
    }


def peak_pushes(accelerations):
    """Each pushed fragment's peak added acceleration (``accelerations`` (F,N,3) m/s^2):
    keys peak_accel_median_mps2 and peak_accel_max_mps2 over the fragments pushed (None
    when none is)."""
    peaks = np.linalg.norm(accelerations, axis=2).max(axis=0) if len(accelerations) else []
    peaks = np.asarray(peaks)[np.asarray(peaks) > 0.0]
    return {
        "peak_accel_median_mps2": float(np.median(peaks)) if peaks.size else None,
        "peak_accel_max_mps2": float(peaks.max()) if peaks.size else None,
    }


def exit_mix(exits, asked):
    """exit_shares_asked (the setting's shares summing to 1, None when none is asked) and
    exit_shares_achieved: of the steered fragments leaving by an edge, the share by each
    (right, left, top, bottom; None when none left by one)."""
    from ..core.escape import checked_exit_shares

    counts = np.array([exits.get(k, 0) for k in ("right", "left", "top", "bottom")], float)
    shares = checked_exit_shares(asked)
    return {
        "exit_shares_asked": None if shares is None else [round(float(v), 4) for v in shares],
        "exit_shares_achieved": [round(float(v), 4) for v in counts / counts.sum()]
        if counts.sum()
        else None,
    }


def evaluate(scene=None, *, camera=None, objects=None, plain_positions=None, **settings):
    """Metrics of the scene's current (baked) shot as a JSON-ready dict.

    The debris is every active rigid body of the world, or ``objects`` (or, with
    ``selected_only``, the selected ones), as for ``dodge``.

    ``settings`` override the dodge settings used for the prediction replay and the protected
    sphere (safety_radius, mode, camera_speed, ...). ``plain_positions`` (F,N,3), the same
    shot without control, adds the drift of never-steered fragments. Keys: fragments,
    frames, hits, clip_intrusions, candidates_per_frame, touched, effort_dv,
    nearest_edge_share, pile_up_max, untouched_drift_max_m, steered_exits, camera_speed,
    and on a dodged shot what could not be avoided and why (unavoided, unavoided_reasons,
    unavoided_needed_max_mps2, unavoided_why; ``core.shortfall``), each pushed fragment's
    peak added acceleration (peak_accel_median_mps2, peak_accel_max_mps2), the exit mix
    asked and achieved (exit_shares_asked, exit_shares_achieved), cameras and cuts
    (camera cuts followed from the timeline markers: hits and near-clip intrusions
    count against the camera active at each frame; ``camera=`` measures against that
    camera alone).
    """
    scene = scene or bpy.context.scene
    options = DodgeOptions.from_group(scene.camdodge.dodge, **settings)
    if scene.rigidbody_world is None:
        raise CamDodgeError(
            "Nothing to evaluate: the scene has no rigid body world (no CamDodge fragments "
            "nor other rigid bodies)"
        )
    cache = scene.rigidbody_world.point_cache
    if scene.frame_start < cache.frame_start or scene.frame_end > cache.frame_end:
        # Past the cache the bodies freeze: metrics there would describe no real motion.
        raise CamDodgeError(
            f"Frame range {scene.frame_start}-{scene.frame_end} is outside the simulation "
            f"cache {cache.frame_start}-{cache.frame_end}: bake the whole range first"
        )
    objects = chosen_objects(scene, objects, options.selected_only)
    # This session's recording of the cached bake, when the cache still holds it: the bodies
    # and the camera without reading the cache back frame by frame.
    recording = recordings.last_bake(scene)
    shot = Shot.open(scene, camera, objects=objects, recording=recording)
    positions, linear = read_states(shot, recording=recording)
    track = shot.track
    delta_v = keyed_delta_v(scene, shot.fragments, shot.frames, positions)
    summary = shot_summary(shot, positions, delta_v, options, plain_positions)
    if track.active is not None:  # camera cuts: against the camera active at each frame
        hit, first_hit = track.hits(positions, shot.radii, options.safety_radius)
        summary["hits"] = int(hit.sum())
        summary["first_hit_frame"] = int(first_hit[hit].min()) if hit.any() else None
        summary["clip_intrusions"] = int(track.clip_intrusions(positions, shot.radii)[0].sum())
        summary["camera_max_speed_mps"] = track.top_speed(shot.fps)
    summary["cameras"], summary["cuts"] = track.camera_count, track.cut_count
    camera_speed = options.resolve_camera_speed(summary["camera_max_speed_mps"])
    step_settings = shot.step_settings(options, camera_speed)
    summary["candidates_per_frame"], replay = replay_candidates(
        positions,
        track.positions if track.active is None else track.stacked_positions(),
        delta_v,
        step_settings,
        shot.fps,
        shot.substeps,
        first_free=shot.first_free(),
        linear=linear,
        cam_models=track.models,
        active=track.active,
        # the artist's force fields, as the controller follows them
        fields=field_tracks(scene, shot.frames[0], shot.frames[-1])[0],
        frames=shot.frames,
        field_fps=world.scene_fps(scene),
    )
    summary.update(_unavoided(scene, shot, positions, options, step_settings, replay, delta_v))
    summary.update(peak_pushes(delta_v * shot.fps))
    summary.update(exit_mix(summary["steered_exits"], options.exit_shares))
    summary["camera_speed"] = camera_speed
    summary["frame_start"] = int(shot.frames[0])
    return summary
