"""Low flight is not grounded (issue 'any shot', item 3): the real lowest point, and rest."""

import numpy as np
import pytest

from camdodge_addon.core import control, extent, step_settings
from camdodge_addon.core.prospect import collision_prospect

G = np.array([0.0, 0.0, -9.81])
CUBE = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * 0.175


def _rotation_x(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def test_the_issue_reproduction_is_a_candidate():
    """A 0.35 m cube (bounding radius 0.303) 0.30 m over the floor, flying at the camera:
    its centre passes 0.095 m from it. The bounding radius made it 'landed' at once."""
    args = ([[0, 1.2, 0.30]], [[0, -6, 1.0]], [0, 0, 0.4])
    options = dict(camera_speed=0, gravity=G, ground_z=0, safety_radius=0.45, horizon=2)
    options["fragment_radius"] = 0.303
    candidate, tau = collision_prospect(*args, mode="CONE", **options)
    assert candidate[0] and 0.0 < tau[0] < 0.2
    # With its real extent (0.175 m below the centre, upright) it is a candidate too ...
    candidate, tau_real = collision_prospect(*args, mode="CONE", fragment_extent=0.175, **options)
    assert candidate[0] and tau_real[0] == pytest.approx(tau[0])
    # ... and the bounding radius as its extent is exactly what hid it.
    candidate, _ = collision_prospect(*args, mode="CONE", fragment_extent=0.303, **options)
    assert not candidate[0]


def test_lowest_depth_follows_the_rotation_and_scale():
    points = extent.pack_points([CUBE, CUBE[:4] * 2.0])
    upright = np.stack([np.eye(3), np.eye(3)])
    np.testing.assert_allclose(extent.lowest_depths(upright, points), [0.175, 0.35])
    # On an edge (45 degrees about x) the cube reaches 0.175 * sqrt(2) below its centre.
    tilted = np.stack([_rotation_x(np.pi / 4), np.diag([1.0, 1.0, 3.0])])
    depths = extent.lowest_depths(tilted, points)
    assert depths[0] == pytest.approx(0.175 * np.sqrt(2))
    assert depths[1] == pytest.approx(0.35 * 3.0)  # a scale of 3 along z
    # Never below the bounding sphere.
    assert depths[0] <= np.linalg.norm(CUBE, axis=1).max() + 1e-12


def test_support_points_keep_the_extremes_of_a_large_mesh():
    rng = np.random.default_rng(5)
    sphere = rng.normal(size=(5000, 3))
    sphere /= np.linalg.norm(sphere, axis=1, keepdims=True)
    support = extent.support_points(sphere)
    assert len(support) <= extent.SUPPORT_POINTS
    rotations = np.stack([_rotation_x(a) for a in np.linspace(0, np.pi, 7)])
    depths = extent.lowest_depths(rotations, np.repeat(support[None], 7, axis=0))
    # Inside the hull (never more than the truth), and close to it.
    assert (depths <= 1.0 + 1e-12).all() and (depths > 0.9).all()


def test_grounded_only_at_rest_on_the_ground():
    positions = np.array([[0, 0, 0.18], [0, 0, 0.18], [0, 0, 0.30], [0, 0, 0.18]])
    velocities = np.array([[0, 0, 0.0], [4.0, 0, 0], [0, 0, 0.0], [0.1, 0.1, 0]])
    depths = np.array([0.175, 0.175, 0.175, 0.175])
    rest = step_settings.landed(positions, velocities, depths, ground_z=0.0)
    # at rest on it; skimming it fast; low but in the air; creeping to a stop
    assert rest.tolist() == [True, False, False, True]


def test_the_control_step_keeps_low_debris_in_play():
    """The controller's step: a low fragment skimming at a low camera is a candidate, and
    it is dropped only once it has come to rest."""
    settings = step_settings.StepSettings(
        k=3.0, safety_radius=0.45, camera_speed=0.0, gravity=G, ground_z=0.0,
        radii=np.array([0.303]), masses=np.array([1.0]), dt=1 / 24,
        support=extent.pack_points([CUBE]),
    )  # fmt: skip
    step = control.ControlStep(settings, 1)
    linear = np.eye(3)[None]
    candidate, _ = step.candidates(
        np.array([[0, 1.2, 0.30]]), np.array([[0, -6, 1.0]]), np.array([0, 0, 0.4]), 2.0,
        linear=linear,
    )  # fmt: skip
    assert candidate[0] and not step.grounded[0]
    step.candidates(np.array([[0, 3, 0.175]]), np.zeros((1, 3)), np.array([0, 0, 0.4]), 2.0,
                    linear=linear)  # fmt: skip
    assert step.grounded[0]


def test_fragments_not_yet_free_are_skipped_not_dropped():
    settings = step_settings.StepSettings(
        k=3.0, safety_radius=0.45, camera_speed=0.0, gravity=G, ground_z=0.0,
        radii=np.array([0.1]), masses=np.array([1.0]), dt=1 / 24,
    )  # fmt: skip
    step = control.ControlStep(settings, 1)
    state = (np.array([[0, 1.5, 1.0]]), np.array([[0, -6.0, 0.0]]), np.array([0, 0, 1.0]), 2.0)
    candidate, _ = step.candidates(*state, free=np.array([False]))
    assert not candidate[0] and not step.grounded[0]
    candidate, _ = step.candidates(*state, free=np.array([True]))
    assert candidate[0]
