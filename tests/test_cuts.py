"""core.cuts and the cut-aware prediction, bpy-free: Blender's camera switch rule, camera
windows, speed per segment, hits and near-clip intrusions against the active camera, the
push toward the camera a fragment would hit."""

import numpy as np
import pytest

from camdodge_addon.core import control, cuts, step_settings
from camdodge_addon.core.camera import CameraModel, frame_geometry
from camdodge_addon.core.prospect import collision_prospect
from camdodge_addon.core.steering import steering_forces
from camdodge_addon.core.tracker import ProspectTracker
from camdodge_addon.errors import CamDodgeError

NO_GRAVITY = np.zeros(3)
# Blender's camera looking along +Y (rotation X 90 degrees) and one looking along +X.
LOOK_Y = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])
LOOK_X = np.array([[0.0, 0, -1, 0], [-1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, 1]])


def test_active_camera_follows_blenders_rule():
    # Markers listed out of order: the last one at or before the frame wins.
    active = cuts.active_cameras([10, 4, 8], [2, 0, 1], np.arange(1, 13))
    assert active.tolist() == [0, 0, 0, 0, 0, 0, 0, 1, 1, 2, 2, 2]
    # Before the first marker: the earliest marker's camera (not the scene's).
    assert cuts.active_cameras([5], [3], [1, 5, 9]).tolist() == [3, 3, 3]
    # Two markers on one frame: the first listed wins, at the frame and after it.
    assert cuts.active_cameras([6, 6], [1, 0], [2, 6, 7]).tolist() == [1, 1, 1]
    with pytest.raises(CamDodgeError):
        cuts.active_cameras([], [], [1])


def test_runs_cuts_and_windows():
    active = np.array([0, 0, 1, 1, 1, 0])
    assert cuts.runs(active) == [(0, 1, 0), (2, 4, 1), (5, 5, 0)]
    assert cuts.cut_count(active) == 2 and cuts.cut_count([1, 1, 1]) == 0
    found = cuts.windows(active, 1, 0.1)
    assert [(w.camera, w.first, w.last) for w in found] == [(0, 1, 2), (1, 2, 5), (0, 5, 5)]
    assert [w.start for w in found] == pytest.approx([0.0, 0.1, 0.4])
    assert [w.end for w in found[:2]] == pytest.approx([0.1, 0.4]) and found[2].end == np.inf


def test_the_jump_at_a_cut_is_no_speed():
    fps = 10.0
    moving = np.array([[0.1 * f, 0.0, 0.0] for f in range(4)])  # 1 m/s
    still = np.tile([10.0, 0.0, 0.0], (4, 1))
    active = np.array([0, 0, 1, 1])
    assert cuts.segment_speed(np.stack([moving, still]), active, fps) == pytest.approx(1.0)
    jumping = cuts.active_rows(np.stack([moving, still]), active)
    assert np.linalg.norm(np.diff(jumping, axis=0), axis=1).max() * fps > 90  # what it hides
    assert cuts.segment_speed(np.stack([still, still + 1]), active, fps) == 0.0


def _prospect(window, mode="SPHERE", speed=0.0):
    return collision_prospect(
        [[0.0, 10.0, 1.5]], [[0.0, -5.0, 0.0]], [0.0, 0.0, 1.5], camera_speed=speed,
        gravity=NO_GRAVITY, ground_z=-100.0, safety_radius=0.5, mode=mode, window=window,
    )  # fmt: skip


def test_a_window_limits_the_prediction_to_when_the_camera_is_active():
    # Straight at the camera at 5 m/s from 10 m: inside its 0.5 m sphere from 1.9 to 2.1 s.
    assert _prospect(None)[1][0] == pytest.approx(1.9)
    assert not _prospect((0.0, 1.0))[0][0]  # the camera is cut away before it arrives
    assert _prospect((2.0, 3.0))[1][0] == pytest.approx(2.0)  # cut to while inside
    assert not _prospect((2.2, 3.0))[0][0]  # cut to after it flew through
    # CONE: the reach grows from the window's start: |10 - 5 tau| = 1 (tau - 1) + 0.5.
    assert _prospect((0.0, np.inf), "CONE", 1.0)[1][0] == pytest.approx(9.5 / 6)
    assert _prospect((1.0, np.inf), "CONE", 1.0)[1][0] == pytest.approx(10.5 / 6)
    with pytest.raises(CamDodgeError, match="window"):
        _prospect((1.0, 0.5))


def test_path_windows_follow_each_cameras_own_path():
    # Camera path from the window start at 1 s: it holds (0, 0, 1.5).
    path = (np.array([1.0, 2.0]), np.array([[0.0, 0.0, 1.5], [0.0, 0.0, 1.5]]))
    candidate, tau = collision_prospect(
        [[0.0, 10.0, 1.5]], [[0.0, -5.0, 0.0]], [0.0, 0.0, 1.5], camera_speed=0.0,
        gravity=NO_GRAVITY, ground_z=-100.0, safety_radius=0.5, mode="PATH",
        camera_path=path, path_margin_rate=0.0, window=(1.0, 2.0),
    )  # fmt: skip
    assert candidate[0] and tau[0] == pytest.approx(1.9)


def test_the_tracker_takes_the_earliest_entry_over_the_camera_windows():
    cameras = np.array([[0.0, 0.0, 1.5], [5.0, 0.0, 1.5]])
    views = [
        {"camera_position": cameras[0], "window": (0.0, 1.0)},
        {"camera_position": cameras[1], "window": (1.0, np.inf)},
    ]
    positions = np.array([[0.0, 10.0, 1.5], [5.0, 10.0, 1.5], [0.0, 3.0, 1.5]])
    velocities = np.tile([0.0, -5.0, 0.0], (3, 1))
    tracker = ProspectTracker(3)
    candidate, tau = tracker.update(
        positions, velocities, cameras[0], windows=views, camera_speed=0.0,
        gravity=NO_GRAVITY, ground_z=-100.0, safety_radius=0.5, mode="SPHERE",
    )  # fmt: skip
    # 0: at camera 0 after its window closed; 1: at camera 1 in its window; 2: camera 0 soon.
    assert candidate.tolist() == [False, True, True]
    assert tau[1:] == pytest.approx([1.9, 0.5])
    assert tracker.window.tolist() == [-1, 1, 0]


def test_prospect_views_place_each_camera_at_its_window():
    stack = np.zeros((2, 5, 3))
    stack[1, :, 0] = np.arange(5)  # camera 1 moves 1 m per frame
    found, views = cuts.prospect_views([0, 0, 1, 1, 1], 0, 0.1, stack, path=True)
    assert views[1]["camera_position"].tolist() == [2.0, 0.0, 0.0]
    assert views[1]["window"] == pytest.approx((0.2, np.inf))
    times, points = views[1]["camera_path"]
    assert times == pytest.approx([0.2, 0.3, 0.4]) and points[:, 0].tolist() == [2, 3, 4]
    assert views[0]["camera_path"][0] == pytest.approx([0.0, 0.1, 0.2])  # to the cut frame


def test_hits_count_against_the_camera_active_then():
    cam = np.zeros((2, 4, 3))
    cam[1] = [10.0, 0.0, 0.0]
    active = np.array([0, 0, 1, 1])
    at_0, at_1, far = [0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 50.0, 0.0]
    fragments = [
        [at_0, far, far, far],  # at camera 0 while it is active: a hit at frame 0
        [at_1, at_1, far, far],  # where camera 1 is, but before the cut to it: none
        [far, far, far, at_0],  # where camera 0 is, after the cut away from it: none
        [far, far, far, at_1],  # at camera 1 while it is active: a hit at frame 3
        # Into camera 0 over the step into the cut frame: camera 0 is active until then and
        # the sphere is entered before it (the hit is reported at frame 2, as always).
        [far, far, at_0, far],
    ]
    positions = np.array(fragments).transpose(1, 0, 2)  # (F, N, 3)
    hit, first = cuts.cut_camera_hits(positions, np.full(5, 0.1), cam, active, 0.3)
    assert hit.tolist() == [True, False, False, True, True]
    assert first.tolist() == [0, -1, -1, 3, 2]


def _model(matrix, clip_start, lens=28.0):
    return CameraModel(matrix_world=matrix, lens_mm=lens, clip_start=clip_start)


def test_clip_intrusions_use_the_active_cameras_own_clip():
    near, far = [0.0, 0.3, 0.0], [0.0, 5.0, 0.0]
    positions = np.array([[far, near], [far, near], [near, near], [near, near]])
    radii = np.full(2, 0.01)
    a = [_model(LOOK_Y, 0.1)] * 4  # 0.3 m ahead is beyond its clip
    b = [_model(LOOK_Y, 0.5, lens=50.0)] * 4  # 0.3 m ahead is inside its clip region
    matrices = np.stack([np.stack([m.matrix_world for m in a])] * 2)
    geometries = [frame_geometry(a), frame_geometry(b)]
    found, first = cuts.cut_clip_intrusions(positions, radii, matrices, geometries,
                                            np.array([0, 0, 1, 1]))  # fmt: skip
    assert found.tolist() == [True, True] and first.tolist() == [2, 2]
    found, _ = cuts.cut_clip_intrusions(positions, radii, matrices, geometries,
                                        np.zeros(4, dtype=int))  # fmt: skip
    assert not found.any()
    assert frame_geometry(a[:2] + b[:2]).clip_start.tolist() == [0.1, 0.1, 0.5, 0.5]


def test_the_push_goes_toward_the_edge_of_the_camera_it_would_hit():
    settings = step_settings.StepSettings(
        k=1.0, safety_radius=0.5, camera_speed=0.0, gravity=NO_GRAVITY, ground_z=-100.0,
        radii=np.full(2, 0.1), masses=np.ones(2), dt=1 / 24,
    )  # fmt: skip
    step = control.ControlStep(settings, 2)
    positions = np.array([[1.8, 3.0, 0.0], [3.0, -1.8, 0.1]])  # near each one's right edge
    tau = np.array([0.5, 0.5])
    cameras = [_model(LOOK_Y, 0.1), _model(LOOK_X, 0.1)]
    accel = step.push(positions, np.zeros((2, 3)), np.array([True, True]), tau, cameras,
                      np.array([0, 1]))  # fmt: skip
    for row, camera in enumerate(cameras):
        alone = steering_forces(positions, np.arange(2) == row, tau, camera, k=1.0,
                                masses=np.ones(2), min_tau=settings.dt, cap=60.0)  # fmt: skip
        assert accel[row] == pytest.approx(alone.accel[row])
    assert accel[0] == pytest.approx([2.0, 0.0, 0.0])  # camera 0's right: +X
    assert accel[1] == pytest.approx([0.0, -2.0, 0.0])  # camera 1 looks +X: its right is -Y
