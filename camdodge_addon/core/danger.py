"""Which fragments get motors, and along which axes, bpy-free.

- ``danger_set``: the fragments a plain bake shows could come near the camera, by the
  controller's own prediction (``core.control``) widened in radius and camera speed, and
  those that come to rest in the way of a camera that drives on (``core.resting``).
- ``launch_danger_set``: the same from the launch state alone (no plain bake first).
- ``push_axes`` and ``live_axes``: the motors' directions (two per fragment when the camera
  never turns, every push lies in its image plane).
"""

from dataclasses import replace

import numpy as np

from .nearclip import clip_candidates
from .prospect import collision_prospect
from .resting import rest_prospect
from .step_settings import end_velocities, extents, landed, sliding

WORLD_AXES = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def danger_set(
    positions, cam_positions, settings, fps, substeps, *, radius_factor, speed_factor,
    linear=None, cam_models=None, first_free=0,
):  # fmt: skip
    """Fragments a plain bake (F,N,3) shows could come near the camera, by the prediction.

    Tested at every frame with a wider radius and a faster camera: the steered run differs
    from the plain one (pushed fragments knock into others), so the set errs on the large
    side. PATH is screened as CONE (the plain bake's camera is the one the pass will see).
    ``linear`` (F,N,3,3): the fragments' world matrices without translation (their real
    lowest points); None: the centres. ``cam_models``: the CameraModel per frame, for the
    near-clip box (its margin widened as the radius); None: the protected sphere only.
    ``first_free``: index of each fragment's first frame after a free step (one for all
    or (N,)); before it a body is still animated, so resting on a ledge before its
    launch is not landing. ``cam_positions``: (F,3), or (K,F,3) for the cameras of a shot
    with cuts: each is screened at every frame, active then or not.
    """
    wide = _widened(settings, radius_factor, speed_factor)
    cam_positions = np.asarray(cam_positions, dtype=float)
    stack = cam_positions if cam_positions.ndim == 3 else cam_positions[None]
    count = positions.shape[1]
    first_free = np.broadcast_to(np.asarray(first_free), (count,))
    danger = np.zeros(count, dtype=bool)
    grounded = np.zeros(count, dtype=bool)
    dt = 1.0 / fps
    for i in range(1, len(positions)):
        velocities = end_velocities(
            positions[i - 1], positions[i], fps, gravity=wide.gravity, substeps=substeps
        )
        depths = extents(wide, None if linear is None else linear[i])
        now = landed(positions[i], velocities, depths, wide.ground_z) & (first_free <= i)
        # Come to rest in the way of a camera that drives on (core.resting): tested where
        # it first rests (debris knocked on after that is the pass's rerun to find).
        if wide.rest_in_way:
            danger |= _in_the_way(wide, positions[i], now & ~grounded, stack[:, i:], dt)
        grounded |= now
        horizon = max((len(positions) - 1 - i) * dt, dt)
        box = wide.clip_box(None if cam_models is None else cam_models[i])
        danger |= clip_candidates(wide, box, positions[i], velocities, depths, horizon,
                                  ~grounded)[0]  # fmt: skip
        for track in stack:
            candidate = _screened(wide, positions[i], velocities, track[i], depths, horizon)
            danger |= candidate & ~grounded
    return danger


def _in_the_way(wide, positions, resting, tracks, dt):
    """(N,) bool: the ``resting`` fragments that a camera's track ahead (K,T,3), a frame
    ``dt`` apart, comes within the widened protected radius of."""
    rows = np.flatnonzero(resting)
    found = np.zeros(len(positions), dtype=bool)
    if not rows.size:
        return found
    times = np.arange(tracks.shape[1]) * dt
    for track in tracks:
        tau, _ = rest_prospect(positions[rows], wide.safety_radius + wide.radii[rows], times, track)
        found[rows] |= np.isfinite(tau)
    return found


def _widened(settings, radius_factor, speed_factor):
    return replace(
        settings,
        safety_radius=radius_factor * settings.safety_radius,
        camera_speed=speed_factor * settings.camera_speed,
        clip_margin=radius_factor * settings.clip_margin,
        mode="CONE" if settings.mode == "PATH" else settings.mode,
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
    camera=None,
):
    """Fragments the launch state (N,3 positions and velocities) sends near the camera.

    The same prediction and the same widening as ``danger_set``, from one state instead of
    a whole plain bake: no bake is needed first. Fragments knocked into danger later by
    collisions are missed; the dodge finds them as candidates without motors and runs the
    pass again with motors for them. ``linear`` (N,3,3): their world matrices without
    translation (real lowest points); None: the centres. ``camera``: the CameraModel then,
    for the near-clip box. ``camera_position``: (3,), or (K,3) for every camera of a shot
    with cuts (any may be met).
    """
    wide = _widened(settings, radius_factor, speed_factor)
    depths = extents(wide, linear)
    box = wide.clip_box(camera)
    danger, _ = clip_candidates(wide, box, positions, velocities, depths, horizon, True)
    for position in np.atleast_2d(np.asarray(camera_position, dtype=float)):
        danger |= _screened(wide, positions, velocities, position, depths, horizon)
    return danger


def _screened(wide, positions, velocities, camera_position, depths, horizon):
    """(N,) bool: the widened prediction's candidates for one camera position."""
    candidate, _ = collision_prospect(
        positions,
        velocities,
        camera_position,
        camera_speed=wide.camera_speed,
        gravity=wide.gravity,
        ground_z=wide.ground_z,
        safety_radius=wide.safety_radius,
        fragment_radius=wide.radii,
        fragment_extent=depths,
        mode=wide.mode,
        horizon=horizon,
        slide_deceleration=sliding(wide, camera_position),
    )
    return candidate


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


def live_axes(cam_matrix):
    """Three motor directions for live mode: the camera's right, up and view axes at start.

    Live mode's camera may turn, so its motors must push any way; along the camera's own
    axes, a push needs only two of them as long as the camera keeps its orientation (a
    third fewer keys a frame than world X, Y and Z, which every push in a slanted image
    plane needs all of)."""
    right, up = push_axes(np.asarray(cam_matrix, dtype=float)[None])
    return np.array([right, up, np.cross(right, up)])
