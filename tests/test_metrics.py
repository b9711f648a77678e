"""Metrics on hand-made trajectories whose answers are known (numpy only, no Blender)."""

import json

import numpy as np
import pytest

from camdodge_addon.core import frame_exits, intrusions, metrics
from camdodge_addon.core.camera import FrameGeometry
from camdodge_addon.errors import CamDodgeError

FPS = 24.0


def camera_track(frames, location=(0.0, 0.0, 0.0), rotation=None, step=(0.0, 0.0, 0.0)):
    """(F, 4, 4) camera matrices: fixed rotation, moving by `step` per frame."""
    matrices = np.tile(np.eye(4), (frames, 1, 1))
    if rotation is not None:
        matrices[:, :3, :3] = rotation
    matrices[:, :3, 3] = np.asarray(location) + np.arange(frames)[:, None] * np.asarray(step)
    return matrices


def yawed_rotation():
    """Blender camera rotation (90, 0, -90) degrees XYZ: looks along world +X, Z up."""
    rx = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], dtype=float)
    rz = np.array([[0, 1, 0], [-1, 0, 0], [0, 0, 1]], dtype=float)
    return rz @ rx


def line(frames, start, step):
    """(F, 3) positions moving in a straight line by `step` per frame."""
    return np.asarray(start, dtype=float) + np.arange(frames)[:, None] * np.asarray(step, float)


def stack(*tracks):
    return np.stack(tracks, axis=1)


# --- camera space ---------------------------------------------------------------------


def test_yawed_camera_looks_along_world_x_with_right_towards_minus_y():
    rotation = yawed_rotation()
    np.testing.assert_allclose(rotation @ [0, 0, -1], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(rotation @ [1, 0, 0], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(rotation @ [0, 1, 0], [0, 0, 1], atol=1e-12)


def test_frame_coordinates_under_yawed_scaled_camera():
    matrices = camera_track(1, location=(1.0, 2.0, 0.0), rotation=yawed_rotation())
    matrices[:, :3, :3] *= 2.0  # object scale must not change the view
    points = np.array([[[6.0, 1.0, 0.3], [0.0, 2.0, 0.0]]])  # 5 m ahead; 1 m behind
    geometry = FrameGeometry(half_width=0.5, half_height=0.3, clip_start=0.1)
    x, y, depth = frame_exits.frame_coordinates(points, matrices, geometry)
    np.testing.assert_allclose([x[0, 0], y[0, 0], depth[0, 0]], [0.4, 0.2, 5.0])
    assert depth[0, 1] == pytest.approx(-1.0)
    assert np.isnan(x[0, 1]) and np.isnan(y[0, 1])


def test_nearest_edge_compares_distances_in_the_same_units():
    # Normalized (0.5, 0.5) is halfway to both edges, but the top edge is nearer in metres
    # on a wide frame.
    edges = frame_exits.nearest_edge(
        [0.9, 0.5, 0.0, -0.1, np.nan], [0.0, 0.5, -0.5, 0.0, 0.0], 1.0, 0.3
    )
    assert edges.tolist() == [
        frame_exits.EDGE_RIGHT,
        frame_exits.EDGE_TOP,
        frame_exits.EDGE_BOTTOM,
        frame_exits.EDGE_TOP,  # 0.3 m to top/bottom beats 0.9 m to the left edge
        -1,
    ]
    assert frame_exits.nearest_edge([-0.95], [0.0], 1.0, 0.3).tolist() == [frame_exits.EDGE_LEFT]


# --- hits -----------------------------------------------------------------------------


def test_camera_hits_straight_through_near_miss_and_jump_between_frames():
    frames = 21
    cam = np.zeros((frames, 3))
    through = line(frames, (0.0, 0.0, -2.0), (0.0, 0.0, 0.2))  # reaches the eye at frame 10
    near_miss = line(frames, (0.5, 0.0, -2.0), (0.0, 0.0, 0.2))  # 2x the protect radius
    # Jumps 1 m per frame, 0.2 m off axis: -0.5 m at frame 10, +0.5 m at frame 11.
    jumper = line(frames, (0.2, 0.0, -10.5), (0.0, 0.0, 1.0))
    positions = stack(through, near_miss, jumper)
    radii = np.array([0.1, 0.0, 0.1])
    protect = 0.25

    gap = np.linalg.norm(positions - cam[:, None], axis=-1) - (protect + radii)
    assert gap[:, 2].min() > 0.15  # the jumper is clear of the sphere at every frame

    hit, first = intrusions.camera_hits(positions, radii, cam, protect)
    assert hit.tolist() == [True, False, True]
    # |z| <= 0.35 first at frame 9 (z = -0.2); the jumper is inside between 10 and 11.
    assert first.tolist() == [9, -1, 11]


def test_camera_hits_follow_the_moving_camera_in_time():
    frames = 10
    cam = line(frames, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    # A fragment riding 1 m ahead of the camera crosses every place the camera has been,
    # but never at the same time: no hit.
    escort = cam + [1.0, 0.0, 0.0]
    # A fragment standing still while the camera sweeps through it between two frames.
    standing = np.tile([4.5, 0.1, 0.0], (frames, 1))
    hit, first = intrusions.camera_hits(stack(escort, standing), [0.1, 0.1], cam, 0.3)
    assert hit.tolist() == [False, True]
    assert first.tolist() == [-1, 5]


# --- clip intrusions ------------------------------------------------------------------

PERSP = FrameGeometry(half_width=0.5, half_height=0.3, clip_start=0.1)


def test_clip_intrusion_inside_frame_versus_outside_frame():
    frames = 8
    matrices = camera_track(frames)
    # Depth 1.05, 0.75, 0.45, 0.15, -0.15, ...: no sample is in the 0.1 m slab, the
    # segment from frame 3 to 4 crosses it.
    on_axis = line(frames, (0.0, 0.0, -1.05), (0.0, 0.0, 0.3))
    # Same path 0.3 m to the side: the slab is only 0.05 m wide there (0.5 * 0.1).
    beside = line(frames, (0.3, 0.0, -1.05), (0.0, 0.0, 0.3))
    # Sphere poking across the clip plane from 0.105 m.
    poking = np.tile([0.0, 0.0, -0.105], (frames, 1))
    # Parked 0.5 m ahead: seen whole.
    parked = np.tile([0.0, 0.0, -0.5], (frames, 1))
    # Sweeping across the view axis 0.2 m behind the camera: never in the slab.
    behind = line(frames, (-1.0, 0.0, 0.2), (0.3, 0.0, 0.0))
    positions = stack(on_axis, beside, poking, parked, behind)
    radii = np.full(5, 0.01)

    intrudes, first = intrusions.clip_intrusions(positions, radii, matrices, PERSP)
    assert intrudes.tolist() == [True, False, True, False, False]
    assert first.tolist() == [4, -1, 0, -1, -1]


def test_clip_intrusion_under_yawed_moving_camera():
    frames = 6
    matrices = camera_track(frames, (0.0, 0.0, 1.0), yawed_rotation(), step=(0.5, 0.0, 0.0))
    # Standing still on the view axis: the camera drives into it between frames 3 and 4.
    standing = np.tile([1.8, 0.0, 1.0], (frames, 1))
    # Standing 0.2 m to the camera's right (world -Y): outside the 0.05 m slab.
    aside = np.tile([1.8, -0.2, 1.0], (frames, 1))
    intrudes, first = intrusions.clip_intrusions(
        stack(standing, aside), [0.01, 0.01], matrices, PERSP
    )
    assert intrudes.tolist() == [True, False]
    assert first.tolist() == [4, -1]


def test_clip_intrusion_with_ortho_camera_uses_metric_half_extents():
    frames = 8
    matrices = camera_track(frames)
    crossing = line(frames, (1.5, 0.0, -1.05), (0.0, 0.0, 0.3))
    radii = [0.01]
    ortho = FrameGeometry(half_width=2.0, half_height=1.5, clip_start=0.1, ortho=True)
    assert intrusions.clip_intrusions(crossing[:, None], radii, matrices, ortho)[0].tolist() == [
        True
    ]
    # The same path is far outside a perspective camera's slab.
    assert intrusions.clip_intrusions(crossing[:, None], radii, matrices, PERSP)[0].tolist() == [
        False
    ]


# --- effort, drift, camera speed ------------------------------------------------------


def test_effort_sums_speed_changes_and_counts_touched_fragments():
    delta_v = np.zeros((6, 3, 3))
    delta_v[2, 0] = [3.0, 4.0, 0.0]
    delta_v[5, 0] = [0.0, 0.0, 1.0]
    delta_v[1, 2] = [1e-3, 0.0, 0.0]
    result = metrics.effort(delta_v)
    assert result["total_dv"] == pytest.approx(6.001)
    assert result["touched"] == 2
    np.testing.assert_allclose(result["per_fragment"], [6.0, 0.0, 0.001])


def test_drift_measures_only_untouched_fragments():
    frames = 5
    plain = np.zeros((frames, 3, 3))
    controlled = plain.copy()
    controlled[:, 1] += 3.0  # steered: its big deviation must be ignored
    controlled[3, 0] = [0.0, 0.02, 0.0]
    result = metrics.drift(controlled, plain, np.array([True, False, True]))
    assert result["max_m"] == pytest.approx(0.02)
    assert result["mean_m"] == pytest.approx(0.02 / (frames * 2))
    assert result["fragments"] == 2
    none_left = metrics.drift(controlled, plain, np.zeros(3, dtype=bool))
    assert none_left == {"max_m": 0.0, "mean_m": 0.0, "fragments": 0}


def test_camera_speeds():
    cam = line(5, (0.0, 0.0, 0.0), (0.0, 0.1, 0.0))
    cam[4] = cam[3] + [0.0, 0.0, 0.5]
    speeds, top = metrics.camera_speeds(cam, FPS)
    np.testing.assert_allclose(speeds, [2.4, 2.4, 2.4, 12.0])
    assert top == pytest.approx(12.0)


# --- exits ----------------------------------------------------------------------------


def test_exit_edges_under_yawed_camera():
    frames = 12
    matrices = camera_track(frames, rotation=yawed_rotation())
    ahead = (5.0, 0.0, 0.0)  # 5 m in front, frame centre; edges 2.5 m right, 1.5 m up
    right = line(frames, ahead, (0.0, -0.5, 0.0))  # world -Y is the camera's right
    top = line(frames, ahead, (0.0, 0.0, 0.5))
    into_camera = line(frames, ahead, (-1.0, 0.0, 0.0))
    unsteered = line(frames, ahead, (0.0, 0.5, 0.0))
    parked = np.tile(ahead, (frames, 1))
    gone_before_start = line(frames, ahead, (0.0, 0.5, 0.0))  # leaves left at frame 6
    positions = stack(right, top, into_camera, unsteered, parked, gone_before_start)

    steered = np.array([True, True, True, False, True, True])
    start = np.array([0, 2, 0, 0, 0, 8])
    nearest = np.array([0, 2, 3, 0, 2, 1])
    codes, share = frame_exits.exit_edges(positions, matrices, PERSP, steered, start, nearest)
    assert codes.dtype == np.int8
    assert codes.tolist() == [
        frame_exits.EDGE_RIGHT,
        frame_exits.EDGE_TOP,
        frame_exits.EXIT_NEAR,
        frame_exits.EXIT_NOT_STEERED,
        frame_exits.EXIT_STAYED,
        frame_exits.EXIT_NEVER_IN_FRAME,
    ]
    # Three steered fragments left; two of them through their nearest edge.
    assert share == pytest.approx(2.0 / 3.0)


def test_exit_edge_is_the_face_crossed_first_not_the_largest_overshoot():
    matrices = camera_track(2)
    depth = 4.0
    half_x, half_y = 0.5 * depth, 0.3 * depth
    # Normalized (0.95, 0) -> (1.2, 3.0): crosses x = 1 at s = 0.2, y = 1 only at s = 1/3.
    corner = np.array([[0.95 * half_x, 0.0, -depth], [1.2 * half_x, 3.0 * half_y, -depth]])
    # Normalized (0, -0.9) -> (-3, -1.5): bottom at s = 1/6 before left at s = 1/3.
    other = np.array([[0.0, -0.9 * half_y, -depth], [-3.0 * half_x, -1.5 * half_y, -depth]])
    codes, share = frame_exits.exit_edges(
        stack(corner, other),
        matrices,
        PERSP,
        np.array([True, True]),
        np.array([0, 0]),
        np.array([0, 1]),
    )
    assert codes.tolist() == [frame_exits.EDGE_RIGHT, frame_exits.EDGE_BOTTOM]
    assert share == pytest.approx(0.5)


def test_exit_edges_with_ortho_camera():
    frames = 8
    matrices = camera_track(frames)
    sideways = line(frames, (0.0, 0.0, -10.0), (0.5, 0.0, 0.0))  # reaches x = 3.5 m
    args = (np.array([True]), np.array([0]), np.array([frame_exits.EDGE_RIGHT]))
    ortho = FrameGeometry(half_width=2.0, half_height=1.0, clip_start=0.1, ortho=True)
    codes, share = frame_exits.exit_edges(sideways[:, None], matrices, ortho, *args)
    assert codes.tolist() == [frame_exits.EDGE_RIGHT] and share == 1.0
    # Seen in perspective the right edge is 5 m out at that depth: still in the frame.
    codes, share = frame_exits.exit_edges(sideways[:, None], matrices, PERSP, *args)
    assert codes.tolist() == [frame_exits.EXIT_STAYED] and share is None


# --- pile-up --------------------------------------------------------------------------


def test_pile_up_counts_slow_fragments_just_in_front_of_a_moving_camera():
    frames = 20
    step = (0.0, 0.0, -0.1)  # the camera flies forward at 2.4 m/s
    matrices = camera_track(frames, step=step)
    cam = matrices[:, :3, 3]
    stuck = cam + [0.0, 0.0, -1.0]  # stopped 1 m in front, carried along (a wall)
    overtaken = np.tile([0.0, 0.0, -1.0], (frames, 1))  # world-still: 2.4 m/s relative
    off_axis = cam + [2.0, 0.0, -1.0]
    behind = cam + [0.0, 0.0, 1.0]
    # Flies in at 24 m/s relative and sticks 1.5 m ahead from frame 10 on; the central
    # difference still sees half that speed at frame 10, so it counts from frame 11.
    arriving = cam + [0.2, 0.0, -1.5]
    arriving[:10, 2] -= np.arange(10, 0, -1) * 1.0
    positions = stack(stuck, overtaken, off_axis, behind, arriving)

    result = metrics.pile_up(positions, matrices, 0.5, 2.0, 0.5, FPS)
    assert result["max_count"] == 2
    assert result["fragment_frames"] == frames + 9
    assert result["per_frame"].tolist() == [1] * 11 + [2] * 9


def test_pile_up_counts_debris_sliding_down_a_wall_but_not_debris_flying_past():
    frames = 20
    matrices = camera_track(frames, step=(0.0, 0.0, -0.1))
    cam = matrices[:, :3, 3]
    # Held 0.8 m in front of the lens while it slides down at 0.8 m/s (in camera space: the
    # test camera looks along -Z with +Y up), from 0.3 m above the axis to 0.3 m below.
    sliding = cam + [0.0, 0.0, -0.8]
    sliding[:, 1] += np.linspace(0.3, -0.3, frames)
    # Passing the lens sideways at 1 m/s while coming closer at 1.9 m/s: not held.
    passing = cam + [0.0, 0.0, -1.9]
    passing[:, 0] += np.linspace(-0.4, 0.4, frames)
    passing[:, 2] += np.linspace(0.0, 1.5, frames)
    result = metrics.pile_up(stack(sliding, passing), matrices, 0.5, 2.0, 0.5, FPS)
    assert result["per_frame"].tolist() == [1] * frames


# --- summary --------------------------------------------------------------------------


def test_summarize_reports_a_small_shot_as_json():
    frames = 12
    matrices = camera_track(frames)
    through = line(frames, (0.0, 0.0, -3.3), (0.0, 0.0, 0.3))  # hits, crosses the slab
    steered_right = line(frames, (0.4, 0.0, -3.0), (0.3, 0.0, 0.0))  # nearest: right
    steered_near = line(frames, (0.0, 0.0, -2.75), (0.0, 0.0, 0.5))  # steered too late
    far = np.tile([0.0, 5.0, -20.0], (frames, 1))
    positions = stack(through, steered_right, steered_near, far)
    delta_v = np.zeros((frames, 4, 3))
    delta_v[1, 1] = [0.3 * FPS, 0.0, 0.0]
    delta_v[2, 2] = [0.0, 0.0, 2.0]
    plain = positions.copy()
    plain[:, 3, 0] += 0.01  # the untouched far fragment drifted 1 cm

    summary = metrics.summarize(
        positions,
        np.full(4, 0.05),
        matrices,
        PERSP,
        FPS,
        protect_radius=0.3,
        delta_v=delta_v,
        plain_positions=plain,
    )
    json.dumps(summary)
    assert summary["fragments"] == 4 and summary["frames"] == frames
    assert summary["hits"] == 2  # through and steered_near
    assert summary["clip_intrusions"] == 2
    assert summary["touched"] == 2
    assert summary["effort_dv"] == pytest.approx(0.3 * FPS + 2.0)
    assert summary["nearest_edge_share"] == pytest.approx(0.5)
    assert summary["steered_exits"]["right"] == 1 and summary["steered_exits"]["near"] == 1
    assert summary["pile_up_max"] == 0
    assert summary["untouched_drift_max_m"] == pytest.approx(0.01)
    assert summary["first_hit_frame"] == 5  # steered_near: 0.25 m ahead at frame 5
    assert summary["camera_max_speed_mps"] == 0.0

    plain_run = metrics.summarize(positions, np.full(4, 0.05), matrices, PERSP, FPS, 0.3)
    assert plain_run["touched"] == 0 and plain_run["effort_dv"] == 0.0
    assert plain_run["nearest_edge_share"] is None
    assert plain_run["untouched_drift_max_m"] is None


# --- validation -----------------------------------------------------------------------


def test_bad_inputs_raise_clear_errors():
    frames = 3
    positions = np.zeros((frames, 2, 3))
    cam = np.zeros((frames, 3))
    matrices = camera_track(frames)
    with pytest.raises(CamDodgeError, match=r"shape \(frames, fragments, 3\)"):
        intrusions.camera_hits(np.zeros((frames, 2)), [0.1, 0.1], cam, 0.3)
    bad = positions.copy()
    bad[1, 0, 2] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        intrusions.camera_hits(bad, [0.1, 0.1], cam, 0.3)
    with pytest.raises(CamDodgeError, match=r"radii must have shape \(2,\)"):
        intrusions.camera_hits(positions, [0.1], cam, 0.3)
    with pytest.raises(CamDodgeError, match="negative"):
        intrusions.camera_hits(positions, [0.1, -0.1], cam, 0.3)
    with pytest.raises(CamDodgeError, match="protect_radius"):
        intrusions.camera_hits(positions, [0.1, 0.1], cam, 0.0)
    with pytest.raises(CamDodgeError, match=r"cam_positions must have shape \(3, 3\)"):
        intrusions.camera_hits(positions, [0.1, 0.1], cam[:2], 0.3)
    with pytest.raises(CamDodgeError, match=r"cam_matrices must have shape \(3, 4, 4\)"):
        intrusions.clip_intrusions(positions, [0.1, 0.1], matrices[:, :3], PERSP)
    with pytest.raises(CamDodgeError, match=r"half_width must be a scalar or have shape \(3,\)"):
        intrusions.clip_intrusions(
            positions, [0.1, 0.1], matrices, FrameGeometry([0.5, 0.5], 0.3, 0.1)
        )
    with pytest.raises(CamDodgeError, match="half_height must be > 0"):
        intrusions.clip_intrusions(positions, [0.1, 0.1], matrices, FrameGeometry(0.5, 0.0, 0.1))
    with pytest.raises(CamDodgeError, match="must be a FrameGeometry"):
        intrusions.clip_intrusions(positions, [0.1, 0.1], matrices, (0.5, 0.3, 0.1))
    with pytest.raises(CamDodgeError, match="boolean"):
        frame_exits.exit_edges(positions, matrices, PERSP, [1, 0], [0, 0], [0, 0])
    with pytest.raises(CamDodgeError, match="outside 0..2"):
        frame_exits.exit_edges(
            positions, matrices, PERSP, np.array([True, False]), np.array([3, 0]), [0, 0]
        )
    with pytest.raises(CamDodgeError, match="at least 2 frames"):
        metrics.pile_up(positions[:1], matrices[:1], 0.5, 2.0, 0.5, FPS)
    with pytest.raises(CamDodgeError, match="differ in shape"):
        metrics.drift(positions, positions[:2], np.array([True, True]))
    with pytest.raises(CamDodgeError, match="fps"):
        metrics.camera_speeds(cam, -24)
    with pytest.raises(CamDodgeError, match=r"delta_v must have shape \(3, 2, 3\)"):
        metrics.summarize(positions, [0.1, 0.1], matrices, PERSP, FPS, 0.3, np.zeros((3, 1, 3)))


# ---------------------------------------------------------------------------------------
# One effort rule for every method, the clearance, the controller's landed rule


def test_effort_by_rule_splits_off_pushes_on_landed_debris():
    from camdodge_addon.core import metrics

    delta_v = np.zeros((4, 3, 3))
    delta_v[1, 0] = [0.0, 3.0, 4.0]  # 5 m/s to fragment 0 in the air
    delta_v[2, 1] = [1.0, 0.0, 0.0]  # 1 m/s to fragment 1 in the air
    delta_v[3, 1] = [2.0, 0.0, 0.0]  # 2 m/s to fragment 1 after it landed
    delta_v[3, 2] = [0.0, 0.0, 7.0]  # 7 m/s to fragment 2, lying on the ground
    landed = np.zeros((4, 3), dtype=bool)
    landed[3, 1:] = True
    spent = metrics.effort_by_rule(delta_v, landed)
    assert spent == {"effort_dv": 6.0, "touched": 2, "effort_all_dv": 15.0, "touched_all": 3}
    with pytest.raises(CamDodgeError, match="landed"):
        metrics.effort_by_rule(delta_v, landed[:3])


def test_landed_before_step_is_the_controllers_rule():
    from camdodge_addon.core import step_settings

    depths = np.array([0.1, 0.1])
    # Fragment 0 falls, touches down at frame 2 and lies still from frame 3 on; fragment 1
    # skims 1 cm over the ground at speed: flying low is not landing.
    z = np.array([[1.0, 0.2], [0.5, 0.11], [0.11, 0.11], [0.11, 0.11], [0.11, 0.11]])
    positions = np.zeros((5, 2, 3))
    positions[..., 2] = z
    positions[:, 1, 1] = np.arange(5) * 0.5  # 12 m/s along y at 24 fps
    landed = step_settings.landed_before_step(positions, depths, 0.0, first_control=1, fps=24.0)
    # Touching down while still falling fast (frame 2) is not resting; at frame 3 it rests,
    # and the step into frame 4 is the first decided from a landed state.
    assert landed[:, 0].tolist() == [False, False, False, False, True]
    assert not landed[:, 1].any()


def test_clearance_is_the_largest_protected_radius_without_a_hit():
    from camdodge_addon.core import intrusions

    cam = np.zeros((3, 3))
    positions = np.array([[[2.0, 0.5, 0.0]], [[0.0, 0.5, 0.0]], [[-2.0, 0.5, 0.0]]])
    radii = np.array([0.1])
    # Its centre passes 0.5 m from the camera at frame 1; between frames 0 and 2 too.
    assert intrusions.clearance(positions, radii, cam) == pytest.approx(0.4)
    # Jumping past the camera between frames counts: the segment comes within 0.3 m.
    jump = np.array([[[1.0, 0.3, 0.0]], [[-1.0, 0.3, 0.0]], [[-3.0, 0.3, 0.0]]])
    value = intrusions.clearance(jump, radii, cam)
    assert value == pytest.approx(0.2)
    for positions_, gap in ((positions, 0.4), (jump, value)):
        below, _ = intrusions.camera_hits(positions_, radii, cam, gap - 1e-9)
        at, _ = intrusions.camera_hits(positions_, radii, cam, gap + 1e-9)
        assert not below.any() and at.all()
