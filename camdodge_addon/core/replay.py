"""The candidates of a baked shot, replayed as the controller's prediction saw them (the
evaluation's Fig. 7 and the danger set's check)."""

import numpy as np

from . import cuts, effectors
from .control import ControlStep
from .step_settings import end_velocities


def replay_candidates(
    positions, cam_positions, delta_v, settings, fps, substeps, first_free, linear=None,
    cam_models=None, active=None, fields=(), frames=None, field_fps=None,
):  # fmt: skip
    """Candidates per frame as the controller's prediction sees the trajectories (F,N,3).

    ``delta_v`` (F,N,3): the velocity the pushes added over the step into each frame.
    ``first_free``: index of the first frame after a free step (the launch hand-off before
    it is kinematic), one for all or (N,) per fragment. The count at frame i is the
    controller's decision for the step into frame i + 1, made from the state of frame i.
    ``linear`` (F,N,3,3): world matrices without translation (real lowest points).
    ``cam_models``: the CameraModel per frame (the near-clip box). Returns the counts per
    frame and the ControlStep (its ``needed`` and ``inside_at_start``).
    Camera cuts: ``cam_positions`` (K,F,3) every camera's track and ``active`` (F,) the
    active one, predicted per camera window as the controller does (``core.cuts``).
    ``fields``: the artist's force fields (core.effectors.FieldTrack), followed as the
    controller follows them, with ``frames`` (F,) the frame numbers and ``field_fps`` the
    scene's frame rate.
    """
    frames_at = None if frames is None else np.asarray(frames, dtype=int)
    frames = len(positions)
    step = ControlStep(settings, positions.shape[1])
    dt = 1.0 / fps
    history = [0] * frames
    first_free = np.broadcast_to(np.asarray(first_free), (positions.shape[1],))
    velocities = None
    for i in range(max(int(first_free.min()), 1), frames):
        pushes = delta_v[i] / dt
        if fields:  # the fields' push over the step into frame i, on the bodies free then
            pushed = effectors.accelerations(
                fields, frames_at[i], positions[i - 1], velocities, settings.masses, field_fps
            )  # fmt: skip
            pushes = pushes + np.where((first_free <= i)[:, None], pushed, 0.0)
        velocities = end_velocities(
            positions[i - 1],
            positions[i],
            fps,
            gravity=settings.gravity,
            substeps=substeps,
            pushes=pushes,
        )
        state = positions[i], velocities
        if fields:  # the push still to come, from the step into the next frame on
            state = effectors.pending(
                fields, frames_at[i] + 1, *state, settings.masses, field_fps, dt, substeps
            )  # fmt: skip
        windows = None
        if active is not None:
            camera = cam_positions[active[i], i]
            path = settings.mode == "PATH"
            windows = cuts.prospect_views(active, i, dt, cam_positions, path=path)[1]
        else:
            camera = cam_positions[i]
        candidate, _ = step.candidates(
            *state, camera, max((frames - 1 - i) * dt, dt),
            linear=None if linear is None else linear[i], free=first_free <= i,
            camera=None if cam_models is None else cam_models[i],
            windows=windows,
        )  # fmt: skip
        history[i] = int(candidate.sum())
    return history, step
