"""core.steering (and the bpy-free parts of core.camera): edges, directions, magnitudes."""

import numpy as np
import pytest

from camdodge_addon.core.camera import CameraModel, camera_axes, frame_aspect, project_to_frame
from camdodge_addon.core.steering import (
    EDGE_BOTTOM,
    EDGE_LEFT,
    EDGE_NONE,
    EDGE_RIGHT,
    EDGE_TOP,
    nearest_edge,
    steering_forces,
)

# Camera at the origin looking along world +Y, up = world +Z, right = world +X.
LOOK_ALONG_Y = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)


def camera(**kwargs):
    options = dict(matrix_world=LOOK_ALONG_Y, resolution_x=1920, resolution_y=1080)
    options.update(kwargs)
    return CameraModel(**options)


def test_camera_axes_and_centre_projection():
    cam = camera()
    right, up, forward = camera_axes(cam)
    np.testing.assert_allclose(right, [1, 0, 0])
    np.testing.assert_allclose(up, [0, 0, 1])
    np.testing.assert_allclose(forward, [0, 1, 0])
    x, y, depth = project_to_frame(np.array([[0.0, 7.0, 0.0]]), cam)
    assert (x[0], y[0], depth[0]) == pytest.approx((0.0, 0.0, 7.0))
    assert frame_aspect(cam) == pytest.approx(16 / 9)


def test_projection_edges_of_a_50mm_full_frame_camera():
    # 36 mm sensor, 50 mm lens, 16:9: the right edge at depth d is at x = d * 18 / 50.
    cam = camera()
    depth = 10.0
    half_width = depth * 18.0 / 50.0
    half_height = half_width * 9.0 / 16.0
    points = np.array([[half_width, depth, 0.0], [0.0, depth, -half_height]])
    x, y, _ = project_to_frame(points, cam)
    np.testing.assert_allclose(x, [1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(y, [0.0, -1.0], atol=1e-12)
    # Orthographic: ortho_scale is the wide side.
    ortho = camera(type="ORTHO", ortho_scale=8.0)
    x, y, _ = project_to_frame(np.array([[4.0, 3.0, 4.0 * 9 / 16]]), ortho)
    np.testing.assert_allclose([x[0], y[0]], [1.0, 1.0], atol=1e-12)


def test_nearest_edge_uses_equal_units():
    x = np.array([0.7, 0.7, -0.9, 0.1, 0.0, 1.5])
    y = np.array([0.6, 0.6, 0.0, -0.8, 0.95, 0.0])
    # Square frame: x distance 0.3 beats y distance 0.4.
    assert nearest_edge(x[:1], y[:1], 1.0).tolist() == [EDGE_RIGHT]
    # 2:1 frame: the right edge is 2 * 0.3 = 0.6 away in height units, the top 0.4.
    edges = nearest_edge(x, y, 2.0)
    assert edges.tolist() == [EDGE_TOP, EDGE_TOP, EDGE_LEFT, EDGE_BOTTOM, EDGE_TOP, EDGE_RIGHT]
    assert edges.dtype == np.int8


def test_nearest_edge_weights_bias_and_disable():
    x, y = np.array([0.7]), np.array([0.6])
    assert nearest_edge(x, y, 1.0, (1, 1, 1, 1)).tolist() == [EDGE_RIGHT]
    assert nearest_edge(x, y, 1.0, (0.5, 1, 1, 1)).tolist() == [EDGE_TOP]  # 0.6 vs 0.4
    assert nearest_edge(x, y, 1.0, (0, 1, 0, 1)).tolist() == [EDGE_BOTTOM]  # 1.6 beats 1.7
    assert nearest_edge(x, y, 1.0, (0, 2, 0, 1)).tolist() == [EDGE_LEFT]  # 0.85 beats 1.6
    assert nearest_edge(x, y, 1.0, (0, 1, 0, 0)).tolist() == [EDGE_LEFT]
    # Outside the frame: keep going out through the edge already crossed.
    assert nearest_edge(np.array([1.2]), np.array([0.9]), 1.0).tolist() == [EDGE_RIGHT]
    with pytest.raises(ValueError, match="at least one frame edge"):
        nearest_edge(x, y, 1.0, (0, 0, 0, 0))
    with pytest.raises(ValueError, match="four finite non-negative"):
        nearest_edge(x, y, 1.0, (1, 1, 1))


def test_left_bottom_weights_disabled_pick_remaining_edges():
    # Lower-left quadrant point with left and bottom disabled must go right or up.
    edges = nearest_edge(np.array([-0.8, -0.2]), np.array([-0.3, -0.9]), 1.0, (1, 0, 1, 0))
    assert edges.tolist() == [EDGE_TOP, EDGE_RIGHT]


def _fragments():
    # 0: right of centre, 1: below centre, 2: not a candidate, 3: behind the camera, left.
    positions = np.array([[1.0, 5.0, 0.1], [0.05, 5.0, -1.0], [0.0, 5.0, 0.0], [-0.5, -1.0, 0.2]])
    candidate = np.array([True, True, False, True])
    tau = np.array([0.5, 2.0, np.inf, 0.01])
    return positions, candidate, tau


def test_forces_direction_magnitude_and_mass_scaling():
    positions, candidate, tau = _fragments()
    masses = np.array([2.0, 0.5, 1.0, 3.0])
    result = steering_forces(positions, candidate, tau, camera(), k=3.0, masses=masses, cap=None)
    assert result.edge.tolist() == [EDGE_RIGHT, EDGE_BOTTOM, EDGE_NONE, EDGE_LEFT]
    # Acceleration k / max(tau, 1/24) along right, down, (none), left.
    np.testing.assert_allclose(result.accel[0], [6.0, 0, 0])
    np.testing.assert_allclose(result.accel[1], [0, 0, -1.5])
    np.testing.assert_allclose(result.accel[2], [0, 0, 0])
    np.testing.assert_allclose(result.accel[3], [-3.0 * 24.0, 0, 0])
    np.testing.assert_allclose(result.forces, result.accel * masses[:, None])


def test_paper_force_without_mass_scaling_and_caps():
    positions, candidate, tau = _fragments()
    masses = np.array([2.0, 0.5, 1.0, 3.0])
    paper = steering_forces(
        positions, candidate, tau, camera(), k=3.0, masses=masses, scale_by_mass=False, cap=None
    )
    np.testing.assert_allclose(np.linalg.norm(paper.forces, axis=1), [6.0, 1.5, 0.0, 72.0])
    np.testing.assert_allclose(paper.accel, paper.forces / masses[:, None])
    # Acceleration cap 10 m/s^2: fragment 3 (72 N / 3 kg = 24 m/s^2) is capped to 30 N.
    capped = steering_forces(positions, candidate, tau, camera(), k=3.0, masses=masses,
                             scale_by_mass=False, cap=10.0)  # fmt: skip
    np.testing.assert_allclose(np.linalg.norm(capped.accel, axis=1), [3.0, 3.0, 0.0, 10.0])
    # Force cap 5 N with mass scaling: |F| = m k / tau capped at 5.
    capped = steering_forces(positions, candidate, tau, camera(), k=3.0, masses=masses,
                             cap=5.0, cap_mode="FORCE")  # fmt: skip
    np.testing.assert_allclose(np.linalg.norm(capped.forces, axis=1), [5.0, 0.75, 0.0, 5.0])
    # Default acceleration cap 60 m/s^2 and default mass 1 kg.
    default = steering_forces(positions, candidate, tau, camera(), k=3.0)
    np.testing.assert_allclose(np.linalg.norm(default.forces, axis=1), [6.0, 1.5, 0.0, 60.0])


def test_impact_point_chooses_edge_from_prediction():
    # Right of centre now but flying to the left: the impact point decides LEFT.
    positions = np.array([[1.2, 5.0, 0.0]])
    velocities = np.array([[-2.0, -5.0, 0.0]])
    args = (positions, np.array([True]), np.array([0.9]), camera())
    assert steering_forces(*args, k=1.0).edge.tolist() == [EDGE_RIGHT]
    result = steering_forces(
        *args, k=1.0, use_impact_point=True, velocities=velocities, gravity=np.zeros(3)
    )
    assert result.edge.tolist() == [EDGE_LEFT]
    # With gravity the predicted point drops below centre: bottom wins for a centred throw.
    result = steering_forces(
        np.array([[0.0, 5.0, 0.0]]), np.array([True]), np.array([0.9]), camera(), k=1.0,
        use_impact_point=True, velocities=np.array([[0.0, -5.0, 0.0]]),
        gravity=np.array([0.0, 0.0, -9.81]),
    )  # fmt: skip
    assert result.edge.tolist() == [EDGE_BOTTOM]
    with pytest.raises(ValueError, match="use_impact_point needs"):
        steering_forces(*args, k=1.0, use_impact_point=True)


def test_tilted_camera_pushes_along_its_own_axes():
    # Camera rolled 90 degrees about its view axis (+Y): its right is world +Z, so a point
    # at world +Z is at the image's right and is pushed along world +Z.
    roll = np.eye(4)
    roll[:3, :3] = np.column_stack(([0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]))
    cam = camera(matrix_world=roll, resolution_x=1000, resolution_y=1000)
    result = steering_forces(np.array([[0.0, 5.0, 0.8]]), np.array([True]), np.array([1.0]),
                             cam, k=2.0)  # fmt: skip
    assert result.edge.tolist() == [EDGE_RIGHT]
    np.testing.assert_allclose(result.forces[0], [0.0, 0.0, 2.0])


def test_motor_axes_span_every_push_of_a_camera_that_keeps_its_orientation():
    from camdodge_addon.core.danger import WORLD_AXES, live_axes, push_axes

    # A slanted camera: yawed 30 degrees and pitched down 20, somewhere in the world.
    yaw, pitch = np.radians(30.0), np.radians(-20.0)
    forward = np.array([np.sin(yaw) * np.cos(pitch), np.cos(yaw) * np.cos(pitch), np.sin(pitch)])
    right = np.array([np.cos(yaw), -np.sin(yaw), 0.0])
    up = np.cross(right, forward)
    matrix = np.eye(4)
    matrix[:3, :3] = np.column_stack((right, up, -forward))
    matrix[:3, 3] = (2.0, -5.0, 1.5)
    cam = camera(matrix_world=matrix, resolution_x=1000, resolution_y=1000)
    points = np.array([[0.3, 0.2, 0.1], [-0.4, 0.1, -0.2], [0.1, -0.5, 0.3]]) @ matrix[:3, :3].T
    points += matrix[:3, 3] + 5.0 * forward
    pushes = steering_forces(points, np.ones(3, bool), np.ones(3), cam, k=2.0).forces
    assert np.all(np.linalg.norm(pushes, axis=1) > 0.1)
    axes = live_axes(matrix)
    np.testing.assert_allclose(axes @ axes.T, np.eye(3), atol=1e-12)  # orthonormal
    np.testing.assert_allclose(np.linalg.det(axes), 1.0, atol=1e-12)
    parts = pushes @ axes.T  # what each motor pushes
    np.testing.assert_allclose(parts @ axes, pushes, atol=1e-12)  # exact, any push
    np.testing.assert_allclose(parts[:, 2], 0.0, atol=1e-12)  # the view axis' motor idles
    assert np.all(np.abs(parts[:, :2]).max(axis=1) > 0.1)
    # In world X, Y, Z the same pushes need more motor values (the up push all three).
    world_parts = np.abs(pushes @ np.array(WORLD_AXES).T) > 1e-9
    assert world_parts.sum() > (np.abs(parts) > 1e-9).sum() and world_parts.all(axis=1).any()
    np.testing.assert_allclose(push_axes(matrix[None]), axes[:2])
    turned = matrix.copy()
    turned[:3, :3] = np.column_stack((forward, up, right))  # looking along -right
    np.testing.assert_allclose(push_axes(np.stack([matrix, turned])), WORLD_AXES)


def test_orthographic_camera_and_no_candidates():
    cam = camera(type="ORTHO", ortho_scale=4.0)
    positions = np.array([[0.0, 3.0, 1.0], [0.0, -3.0, -0.1]])  # the second is behind: ortho ok
    result = steering_forces(positions, np.array([True, True]), np.array([1.0, 1.0]), cam, k=1.0)
    assert result.edge.tolist() == [EDGE_TOP, EDGE_BOTTOM]
    none = steering_forces(positions, np.zeros(2, bool), np.full(2, np.inf), cam, k=1.0)
    assert none.edge.tolist() == [EDGE_NONE, EDGE_NONE] and not none.forces.any()


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(positions=np.zeros((4, 2))), "positions must have shape"),
        (dict(candidate=np.ones(3, bool)), "candidate and tau_c must have shape"),
        (dict(cap_mode="SPEED"), "cap_mode"),
        (dict(k=np.nan), "k must be a finite number"),
        (dict(min_tau=0.0), "min_tau"),
        (dict(masses=np.array([1.0, -1.0, 1.0, 1.0])), "masses must be finite and positive"),
        (dict(masses=np.ones(3)), "masses must be a scalar"),
        (dict(positions=np.full((4, 3), np.nan)), "NaN"),
        (dict(cap=-1.0), "cap must be"),
    ],
)
def test_bad_input_raises_value_error(change, message):
    positions, candidate, tau = _fragments()
    arguments = dict(positions=positions, candidate=candidate, tau_c=tau, k=1.0)
    arguments.update(change)
    with pytest.raises(ValueError, match=message):
        steering_forces(
            arguments.pop("positions"), arguments.pop("candidate"), arguments.pop("tau_c"),
            camera(), **arguments,
        )  # fmt: skip


def test_camera_model_validation():
    with pytest.raises(ValueError, match="PERSP or ORTHO"):
        camera(type="PANO")
    with pytest.raises(ValueError, match="sensor_fit"):
        camera(sensor_fit="DIAGONAL")
    with pytest.raises(ValueError, match="lens_mm must be a positive"):
        camera(lens_mm=0.0)
    with pytest.raises(ValueError, match="4x4"):
        camera(matrix_world=np.eye(3))


def test_control_step_floor_of_tau_and_what_was_pushed_at_it():
    """The push is k / max(tau_c, tau_floor_frames frames); the step marks the candidates
    pushed at that floor (the paper's row reports the share of its effort there)."""
    from camdodge_addon.core.control import ControlStep
    from camdodge_addon.core.step_settings import StepSettings

    positions, candidate, tau = _fragments()  # tau: 0.5, 2.0, -, 0.01 s
    pushes = {}
    for frames in (1.0, 2.0):
        settings = StepSettings(
            k=3.0, safety_radius=0.35, camera_speed=1.0, gravity=np.zeros(3), ground_z=-10.0,
            radii=np.full(4, 0.05), masses=np.ones(4), dt=1.0 / 24.0, cap=None,
            tau_floor_frames=frames,
        )  # fmt: skip
        step = ControlStep(settings, 4)
        pushes[frames] = np.linalg.norm(
            step.push(positions, None, candidate, tau, camera()), axis=1
        )
        assert step.floored.tolist() == [False, False, False, True]
    np.testing.assert_allclose(pushes[1.0], [6.0, 1.5, 0.0, 72.0])
    np.testing.assert_allclose(pushes[2.0], [6.0, 1.5, 0.0, 36.0])


def test_a_low_camera_blocks_the_edge_into_the_floor():
    """With no room under the protected sphere, a fragment just below the view axis leaves
    through a side or the top, never down into the ground; with room it goes down."""
    from camdodge_addon.core.steering import ground_blocked

    low = LOOK_ALONG_Y.copy()
    low[2, 3] = 0.3
    camera = globals()["camera"](matrix_world=low)
    below_axis = np.array([[0.0, 3.0, 0.25]])  # nearest edge: the bottom one
    free = steering_forces(below_axis, [True], [0.5], camera, k=1.0)
    assert free.edge[0] == 3 and free.forces[0, 2] < 0
    blocked = ground_blocked(camera, room_below=0.3 - 0.45)
    assert blocked.tolist() == [False, False, False, True]
    steered = steering_forces(below_axis, [True], [0.5], camera, k=1.0, blocked=blocked)
    assert steered.edge[0] != 3 and steered.forces[0, 2] >= 0.0
    np.testing.assert_allclose(np.linalg.norm(steered.forces), np.linalg.norm(free.forces))
    roomy = ground_blocked(camera, room_below=2.0)
    assert not roomy.any()


def test_an_orthographic_slab_reaching_underground_blocks_the_edge_into_the_floor():
    """An orthographic frame 2.25 m tall on a lens 1 m up reaches 12 cm into the floor:
    debris pushed out under it would land and slide into the slab, so the bottom edge is
    closed though the protected sphere has 65 cm of room under it (a slab whose bottom is
    less than a fragment's diameter over the floor too); a perspective lens at that height
    keeps every edge."""
    from camdodge_addon.core import control, step_settings

    level = LOOK_ALONG_Y.copy()
    level[2, 3] = 1.0
    settings = step_settings.StepSettings(
        k=1.0, safety_radius=0.35, camera_speed=0.0, gravity=np.array([0.0, 0.0, -9.81]),
        ground_z=0.0, radii=np.array([0.1]), masses=np.array([1.0]), dt=1 / 24,
        clip_margin=0.1,
    )  # fmt: skip
    ortho = camera(matrix_world=level, type="ORTHO", ortho_scale=4.0, clip_start=0.16)
    perspective = camera(matrix_world=level)
    assert step_settings.room_below(settings, level[:3, 3]) == pytest.approx(0.65)
    assert step_settings.room_below(settings, perspective) == pytest.approx(0.65)
    # the slab's bottom grown by the margin, less a fragment's diameter (0.2 m: debris
    # pushed under the slab must pass between it and the floor)
    room = step_settings.room_below(settings, ortho)
    assert room == pytest.approx(1.0 - 2.0 * 9 / 16 - 0.1 - 0.2)
    higher = level.copy()
    higher[2, 3] = 1.3  # the slab's bottom 17.5 cm over the floor: too little room still
    higher_ortho = camera(matrix_world=higher, type="ORTHO", ortho_scale=4.0, clip_start=0.16)
    room = step_settings.room_below(settings, higher_ortho)
    assert room == pytest.approx(1.3 - 1.125 - 0.1 - 0.2)
    step = control.ControlStep(settings, 1)
    below_axis = np.array([[0.0, 3.0, 0.7]])  # nearest edge of both frames: the bottom one
    for model, down in ((perspective, True), (ortho, False)):
        push = step.push(below_axis, np.zeros((1, 3)), np.array([True]), np.array([0.5]), model)
        assert (push[0, 2] < 0) == down, model.type


def _min_distance(offset, velocity, gravity, push, times):
    """Closest distance to the lens of the arc pushed by the constant acceleration ``push``."""
    t = times[:, None]
    arc = offset + velocity * t + 0.5 * (gravity + push) * t**2
    return np.linalg.norm(arc, axis=1).min()


def test_the_escape_need_just_clears_the_sphere():
    """escape_along: the least steady push along a direction that keeps the arc out of the
    sphere; a touch more clears it (closest distance > R), a touch less does not."""
    from camdodge_addon.core.steering import escape_along

    velocity, radius = np.array([[0.0, -4.0, 0.0]]), np.array([0.5])
    times = np.linspace(0.0, 1.5, 30001)
    # In front of the lens and coming at it; under gravity from higher up (it drops 1.23 m
    # by the time it passes the lens).
    for offset, gravity in (([[0.1, 2.0, 0.3]], np.zeros(3)),
                            ([[0.1, 2.0, 1.5]], np.array([0.0, 0.0, -9.81]))):  # fmt: skip
        offset = np.array(offset)
        tau = np.array([0.3])  # entry time (need not be exact: the pass is sampled after it)
        right_up = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
        needs = escape_along(offset, velocity, gravity, right_up, radius, tau, 1 / 24)[0]
        directions = (right_up[0], -right_up[0], right_up[1], -right_up[1])
        for need, direction in zip(needs, directions, strict=True):
            assert _min_distance(offset[0], velocity[0], gravity, 1.02 * need * direction,
                                 times) > radius[0]  # fmt: skip
            assert _min_distance(offset[0], velocity[0], gravity, 0.95 * need * direction,
                                 times) < radius[0]  # fmt: skip
    # Already clear of the sphere along its whole pass: no push needed.
    wide = escape_along(np.array([[2.0, 2.0, 0.0]]), velocity, np.zeros(3), right_up, radius,
                        tau, 1 / 24)  # fmt: skip
    np.testing.assert_allclose(wide, 0.0)


def test_a_capped_push_too_weak_through_the_nearest_edge_leaves_by_another():
    """Debris dropping onto the lens from above, seen at the top of the frame: its nearest
    edge is the top, but a cap below g cannot hold it up, so it goes aside; pushed at the
    need (above k / tau) it misses. With no cap in the way it keeps the top edge."""
    cam = camera()
    gravity = np.array([0.0, 0.0, -9.81])
    positions = np.array([[0.05, 0.3, 1.2]])  # above the lens and a little in front
    velocities = np.array([[0.0, 0.0, 0.0]])  # at the top of its arc
    tau = np.array([0.4])  # it reaches the 0.4 m sphere after about 0.4 s
    common = dict(k=0.3, velocities=velocities, gravity=gravity, clear_radius=0.4)
    capped = steering_forces(positions, [True], tau, cam, cap=6.0, **common)
    assert capped.edge[0] == EDGE_RIGHT  # the right side needs least (it is right of centre)
    push = capped.accel[0]
    assert np.linalg.norm(push) > 0.3 / tau[0] and np.linalg.norm(push) <= 6.0
    times = np.linspace(0.0, 1.0, 10001)
    # (the least push: it grazes the 0.4 m sphere, to the sampling's 0.1 mm)
    assert _min_distance(positions[0], velocities[0], gravity, push, times) > 0.4 - 1e-4
    # A near-clip box candidate keeps its nearest edge (the box is left that way or not
    # at all), floored at the need through it up to the cap.
    kept = steering_forces(positions, [True], tau, cam, cap=6.0, keep_edge=[True], **common)
    assert kept.edge[0] == EDGE_TOP and np.linalg.norm(kept.accel[0]) == pytest.approx(6.0)
    # The paper's law alone (no escape floor) pushes up, too little, and it still hits.
    plain = steering_forces(positions, [True], tau, cam, k=0.3, cap=6.0)
    assert plain.edge[0] == EDGE_TOP
    assert _min_distance(positions[0], velocities[0], gravity, plain.accel[0], times) < 0.4
    # Without a cap the top is feasible and stays the choice.
    free = steering_forces(positions, [True], tau, cam, cap=None, **common)
    assert free.edge[0] == EDGE_TOP
    assert _min_distance(positions[0], velocities[0], gravity, free.accel[0], times) > 0.4 - 1e-4


def test_a_push_near_its_cap_carries_the_chain_in_contact_ahead_of_it():
    """A cube pushed up into the cube on top of it gains half its push alone (artists'
    shots): the neighbours in contact ahead of a push above 0.3 of its cap, moving with it,
    get the same push, and the chain ahead of them; beside, behind, moving apart or under a
    gentler push nothing is carried, and a neighbour with its own push keeps it."""
    from camdodge_addon.core import control, step_settings

    side = 0.135  # cubes of 13.5 cm: bounding radius 0.117 m, face neighbours 0.135 m apart
    positions = np.array([
        [0.0, 0.0, 0.0],  # 0: pushed up at 47 m/s^2 (cap 60)
        [0.0, 0.0, side],  # 1: on top of it: carried
        [0.0, 0.0, 2 * side],  # 2: on top of 1: carried (the chain)
        [side, 0.0, 0.0],  # 3: beside 0: not ahead
        [0.0, 0.0, -side],  # 4: under 0: behind
        [0.0, 0.0, 3 * side],  # 5: on top of 2 but flying off at 2 m/s
        [2.0, 0.0, 0.0],  # 6: pushed itself, sideways
        [2.0, 0.0, side],  # 7: on 6, across its push: not ahead of it
    ])  # fmt: skip
    velocities = np.zeros((8, 3))
    velocities[:, 1] = -8.0  # all flying at the lens together
    velocities[5, 2] = 2.0
    settings = step_settings.StepSettings(
        k=3.0, safety_radius=0.35, camera_speed=0.0, gravity=np.array([0.0, 0.0, -9.81]),
        ground_z=-10.0, radii=np.full(8, side * 3**0.5 / 2), masses=np.ones(8), dt=1 / 24,
    )  # fmt: skip
    push = np.zeros((8, 3))
    push[0] = [0.0, 0.0, 47.0]
    push[6] = [40.0, 0.0, 0.0]
    carried = control.carry_contacts(settings, positions, velocities, push.copy())
    expected = push.copy()
    expected[1] = expected[2] = push[0]
    np.testing.assert_array_equal(carried, expected)
    # 0.3 of the cap and below: the next steps have room to make up what the chain takes.
    gentle = np.zeros((8, 3))
    gentle[0] = [0.0, 0.0, 17.0]
    np.testing.assert_array_equal(
        control.carry_contacts(settings, positions, velocities, gentle.copy()), gentle
    )
    # 24 m/s^2 (0.4 of the cap: artists' seed 99, a piece pushed down into its clump) is
    # carried: with two in the way it gains a third of it, too little to make up.
    firm = np.zeros((8, 3))
    firm[0] = [0.0, 0.0, 24.0]
    carried = control.carry_contacts(settings, positions, velocities, firm.copy())
    np.testing.assert_array_equal(carried[[0, 1, 2]], np.tile(firm[0], (3, 1)))


def test_a_carried_neighbour_keeps_to_its_own_force_cap():
    """With the cap on the force, a neighbour four times as heavy is carried at the
    acceleration its own cap allows, not at the lighter pusher's."""
    from camdodge_addon.core import control, step_settings

    positions = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.135]])
    velocities = np.tile([0.0, -8.0, 0.0], (2, 1))
    settings = step_settings.StepSettings(
        k=3.0, safety_radius=0.35, camera_speed=0.0, gravity=np.array([0.0, 0.0, -9.81]),
        ground_z=-10.0, radii=np.full(2, 0.117), masses=np.array([1.0, 4.0]), dt=1 / 24,
        cap=60.0, cap_mode="FORCE",
    )  # fmt: skip
    push = np.array([[0.0, 0.0, 47.0], [0.0, 0.0, 0.0]])
    carried = control.carry_contacts(settings, positions, velocities, push.copy())
    np.testing.assert_allclose(carried, [[0.0, 0.0, 47.0], [0.0, 0.0, 15.0]])
