"""Measure a baked shot: hits, near-clip intrusions, effort, exits, pile-up, candidates.

Everything is read from the scene itself (the baked cache, the camera's animation and the
motors' keys), so a shot saved to .blend and reopened evaluates the same.
"""

import bpy
import numpy as np

from . import actuators, compat, explosion
from .camera import resolve_camera
from .core import metrics
from .core.prospect import ProspectTracker
from .dodge import (
    GROUND_TOLERANCE_M,
    DodgeSettings,
    bounding_radii,
    shot_fragments,
    shot_gravity,
)
from .errors import CamDodgeError
from .explosion import scene_fps
from .track import camera_track, frame_geometry


def keyed_delta_v(scene, fragments, frames):
    """(F,N,3) velocity the motors' keys add over the step into each frame (m/s)."""
    delta_v = np.zeros((len(frames), len(fragments), 3))
    bank = actuators.MotorBank.find(scene)
    if bank is None:
        return delta_v
    column = {f.name: i for i, f in enumerate(fragments)}
    dt = 1.0 / scene_fps(scene)
    # The value keyed at frame f is the push over the step into f (actuators.py).
    key_frames = np.asarray(frames, dtype=float)
    for fragment, row in zip(bank.fragments, bank.motors, strict=True):
        if fragment.name not in column:
            continue
        mass = fragment.rigid_body.mass
        for empty in row:
            size = _step_curve(compat.find_fcurve(empty, actuators.IMPULSE_PATH), key_frames)
            sign = -np.sign(
                _step_curve(compat.find_fcurve(empty, actuators.VELOCITY_PATH), key_frames)
            )
            direction = actuators.motor_direction(empty)
            delta_v[:, column[fragment.name]] += (size * sign / mass * dt)[:, None] * direction
    return delta_v


def _step_curve(fcurve, frames):
    """Values of a CONSTANT-interpolated F-curve at ``frames``, from its keys in bulk."""
    if fcurve is None or not len(fcurve.keyframe_points):
        return np.zeros(len(frames))
    co = np.empty(2 * len(fcurve.keyframe_points), dtype=np.float32)
    fcurve.keyframe_points.foreach_get("co", co)
    key_frames, key_values = co[0::2].astype(float), co[1::2].astype(float)
    order = np.argsort(key_frames, kind="stable")
    key_frames, key_values = key_frames[order], key_values[order]
    index = np.searchsorted(key_frames, frames, side="right") - 1
    return key_values[np.clip(index, 0, None)]


def replay_candidates(
    positions,
    radii,
    cam_positions,
    delta_v,
    fps,
    gravity,
    ground_z,
    settings,
    camera_speed,
    first_free_index,
):
    """Candidates per frame as the controller's prediction sees these trajectories."""
    frames, count = positions.shape[:2]
    tracker = ProspectTracker(count, paper_bookkeeping=settings.paper_bookkeeping)
    grounded = np.zeros(count, dtype=bool)
    dt = 1.0 / fps
    history = [0] * frames
    mode = "CONE" if settings.mode == "PATH" else settings.mode
    for i in range(max(first_free_index, 1), frames):
        velocities = (positions[i] - positions[i - 1]) * fps
        velocities += 0.5 * (gravity * dt + delta_v[i])
        grounded |= positions[i, :, 2] - radii <= ground_z + GROUND_TOLERANCE_M
        candidate, _ = tracker.update(
            positions[i],
            velocities,
            cam_positions[i],
            grounded=grounded,
            camera_speed=camera_speed,
            gravity=gravity,
            ground_z=ground_z,
            safety_radius=settings.safety_radius + settings.margin,
            fragment_radius=radii,
            mode=mode,
            horizon=max((frames - 1 - i) * dt, dt),
        )
        history[i] = int(candidate.sum())
    return history


def evaluate(scene=None, *, camera=None, plain_positions=None, **settings):
    """Metrics of the scene's current (baked) shot as a JSON-ready dict.

    ``settings`` override the dodge settings used for the prediction replay and the protected
    sphere (safety_radius, mode, camera_speed, ...). ``plain_positions`` (F,N,3), the same
    shot without control, adds the drift of never-steered fragments. Keys: fragments,
    frames, hits, clip_intrusions, candidates_per_frame, touched, effort_dv,
    nearest_edge_share, pile_up_max, untouched_drift_max_m, steered_exits, camera_speed.
    """
    scene = scene or bpy.context.scene
    options = DodgeSettings.from_scene(scene, **settings)
    fragments = shot_fragments(scene)
    if not fragments:
        raise CamDodgeError("Nothing to evaluate: no CamDodge fragments with rigid bodies")
    camera = resolve_camera(scene, camera)
    cache = scene.rigidbody_world.point_cache
    if scene.frame_start < cache.frame_start or scene.frame_end > cache.frame_end:
        # Past the cache the bodies freeze: metrics there would describe no real motion.
        raise CamDodgeError(
            f"Frame range {scene.frame_start}-{scene.frame_end} is outside the simulation "
            f"cache {cache.frame_start}-{cache.frame_end}: bake the whole range first"
        )
    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    positions, _ = explosion.read_transforms(fragments, frames, scene=scene)
    cam_positions, cam_matrices, models = camera_track(scene, camera, frames)
    radii = bounding_radii(fragments)
    fps = scene_fps(scene)
    delta_v = keyed_delta_v(scene, fragments, frames)
    summary = metrics.summarize(
        positions,
        radii,
        cam_matrices,
        frame_geometry(models),
        fps,
        options.safety_radius,
        delta_v=delta_v,
        plain_positions=plain_positions,
    )
    camera_speed = options.camera_speed or summary["camera_max_speed_mps"]
    blast = scene.camdodge.explosion.start_frame
    summary["candidates_per_frame"] = replay_candidates(
        positions,
        radii,
        cam_positions,
        delta_v,
        fps,
        shot_gravity(scene),
        scene.camdodge.explosion.ground_z,
        options,
        camera_speed,
        first_free_index=int(blast + 2 - frames[0]),
    )
    summary["camera_speed"] = camera_speed
    summary["frame_start"] = int(frames[0])
    return summary
