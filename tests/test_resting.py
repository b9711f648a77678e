"""Debris at rest in a moving camera's way (core.resting): when the camera's known path
comes within the protected radius of a fragment at rest, and the push that slides it out in
time; the control step pushes it aside along the floor, and leaves it be when the camera
holds still, in live mode (no known path) and when it was inside at first sight."""

import numpy as np
import pytest

from camdodge_addon.core import control, step_settings
from camdodge_addon.core.camera import CameraModel
from camdodge_addon.core.resting import rest_escape, rest_prospect

G = np.array([0.0, 0.0, -9.81])


def dolly(speed=1.0, seconds=3.0, fps=24):
    """(times, positions) of a camera driving along +Y from the origin at ``speed``."""
    times = np.arange(0.0, seconds + 1e-9, 1.0 / fps)
    return times, np.stack([np.zeros_like(times), speed * times, np.zeros_like(times)], axis=1)


def test_the_path_meets_a_point_at_rest_when_it_first_comes_within_the_radius():
    times, path = dolly(speed=1.0)
    points = np.array([[0.2, 2.0, 0.0], [0.4, 2.0, 0.4], [0.0, 0.3, 0.0], [9.0, 9.0, 9.0]])
    tau, miss = rest_prospect(points, 0.5, times, path)
    # 0.2 m off the path: in once 2 - t = sqrt(0.5^2 - 0.2^2)
    assert tau[0] == pytest.approx(2.0 - np.sqrt(0.25 - 0.04), abs=1e-9)
    assert miss[0] == pytest.approx(0.2, abs=1e-9)
    assert np.isinf(tau[1]) and miss[1] == pytest.approx(np.hypot(0.4, 0.4))  # passes by
    assert tau[2] == 0.0  # inside now
    assert np.isinf(tau[3]) and np.isinf(miss[3])  # nowhere near the path: not measured


def test_the_path_holds_its_last_point_and_a_cut_jumps():
    # Held after the last sample: a camera stopping 0.4 m short of a point meets it there.
    times = np.array([0.0, 1.0])
    path = np.array([[0.0, 0.0, 0.0], [0.0, 1.6, 0.0]])
    tau, miss = rest_prospect(np.array([[0.0, 2.0, 0.0]]), 0.5, times, path)
    assert tau[0] == pytest.approx(1.0 - 0.1 / 1.6) and miss[0] == pytest.approx(0.4)
    # A cut: the first camera holds until the second is active, which is beside the point.
    times = np.array([0.0, 0.5, 1.0])
    path = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 1.8, 0.0]])
    tau, _ = rest_prospect(np.array([[0.0, 2.0, 0.0]]), 0.5, times, path, [True, False])
    assert tau[0] == pytest.approx(1.0)
    tau, _ = rest_prospect(np.array([[0.0, 2.0, 0.0]]), 0.5, times, path, [True, True])
    assert tau[0] == pytest.approx(0.5 + 0.5 * 1.5 / 1.8)


def test_the_push_that_slides_it_out_in_time_overcomes_friction_first():
    need = rest_escape(np.array([0.2, 0.6]), 0.5, np.array([1.0, 1.0]), 2.45, 1 / 24)
    np.testing.assert_allclose(need, [2.45 + 2.0 * 0.3, 2.45])
    # at the floor of tau: the lack over one frame
    assert rest_escape(0.4, 0.5, 0.0, 0.0, 0.5) == pytest.approx(2.0 * 0.1 / 0.25)


def _settings(count=1):
    return step_settings.StepSettings(
        k=3.0, safety_radius=0.45, camera_speed=1.0, gravity=G, ground_z=0.0,
        radii=np.full(count, 0.1), masses=np.ones(count), dt=1 / 24,
        rest_friction=np.full(count, 2.45),
    )  # fmt: skip


def _low_camera(y=0.0):
    """A camera 30 cm over the floor at (0, y), looking along +Y."""
    matrix = np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0.0], [0, 1.0, 0, 0.3], [0, 0, 0, 1.0]])
    matrix[1, 3] = y
    return CameraModel(matrix_world=matrix, resolution_x=1920, resolution_y=1080)


def test_a_camera_driving_into_debris_at_rest_pushes_it_aside_along_the_floor():
    step = control.ControlStep(_settings(), 1)
    at_rest = np.array([[0.15, 2.0, 0.01]])  # on the floor, 15 cm right of the dolly's line
    still = np.zeros((1, 3))
    times, path = dolly(speed=1.0)
    path[:, 2] = 0.3
    camera = _low_camera()
    candidate, tau = step.candidates(at_rest, still, path[0], 3.0, camera=camera,
                                     rest_path=(times, path, None))  # fmt: skip
    radius = 0.45 + 0.1
    offset = np.hypot(0.15, 0.29)  # from the lens's line, 30 cm up
    assert candidate[0] and tau[0] == pytest.approx(2.0 - np.sqrt(radius**2 - offset**2))
    push = step.push(at_rest, still, candidate, tau, camera)
    # to the right (the nearest side edge; down is blocked), along the floor, at least
    # friction plus what covers the lack in time
    assert push[0, 0] > 0.0 and push[0, 1] == 0.0 and push[0, 2] == 0.0
    assert push[0, 0] >= 2.45 + 2.0 * (radius - offset) / tau[0] ** 2 - 1e-9
    # Out of the way: no longer a candidate, nor pushed.
    aside = np.array([[0.7, 2.0, 0.01]])
    candidate, tau = step.candidates(aside, still, path[0], 3.0, camera=camera,
                                     rest_path=(times, path, None))  # fmt: skip
    assert not candidate[0]


@pytest.mark.parametrize(
    "case", ["still camera", "no path known", "inside at first sight", "switched off"]
)
def test_debris_at_rest_is_left_be_without_a_camera_coming_at_it(case):
    """Left be: before a camera that holds still, without a path (live mode before the
    camera moves), when already inside at first sight (its hit is behind it) and with
    ``rest_in_way`` off (the paper's method)."""
    settings = _settings()
    settings.rest_in_way = case != "switched off"
    step = control.ControlStep(settings, 1)
    times, path = dolly(speed=0.0 if case == "still camera" else 1.0)
    path[:, 2] = 0.3
    point = [0.15, 0.2, 0.01] if case == "inside at first sight" else [0.15, 2.0, 0.01]
    rest_path = None if case == "no path known" else (times, path, None)
    candidate, _ = step.candidates(np.array([point]), np.zeros((1, 3)), path[0], 3.0,
                                   camera=_low_camera(), rest_path=rest_path)  # fmt: skip
    assert not candidate[0]


@pytest.mark.parametrize("speed, expected", [(1.0, True), (0.0, False)])
def test_the_danger_set_gives_motors_to_debris_at_rest_in_the_camera_s_way(speed, expected):
    """A plain bake in which a fragment lies on the floor 2 m ahead of a low camera: it
    gets motors when the camera dollies at it, none when the camera holds still."""
    from camdodge_addon.core import danger

    fps, frames = 24, 72
    positions = np.tile([0.15, 2.0, 0.01], (frames, 1, 1))
    times = np.arange(frames) / fps
    track = np.stack([np.zeros(frames), speed * times, np.full(frames, 0.3)], axis=1)
    settings = _settings()
    found = danger.danger_set(positions, track, settings, fps, 10, radius_factor=1.0,
                              speed_factor=1.0)  # fmt: skip
    assert found[0] == expected
