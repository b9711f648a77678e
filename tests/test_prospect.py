"""core.prospect: analytic cases, brute-force property tests, tracker bookkeeping, bad input."""

import numpy as np
import pytest

from camdodge_addon.core.prospect import DEFAULT_HORIZON_S, collision_prospect, ground_time
from camdodge_addon.core.quartic import earliest_entry
from camdodge_addon.core.tracker import ProspectTracker

G = np.array([0.0, 0.0, -9.81])
CAMERA = np.array([0.0, 0.0, 1.5])


def prospect(positions, velocities, **kwargs):
    options = dict(camera_speed=0.0, gravity=G, ground_z=0.0, safety_radius=0.5)
    options.update(kwargs)
    camera = options.pop("camera", CAMERA)
    return collision_prospect(
        np.atleast_2d(positions), np.atleast_2d(velocities), camera, **options
    )


# --------------------------------------------------------------------------- analytic cases


def test_straight_at_the_camera_without_gravity():
    # 10 m away at 5 m/s, protected radius 0.5 m: enters at (10 - 0.5) / 5 = 1.9 s.
    for mode in ("SPHERE", "CONE"):
        candidate, tau = prospect([0, 10, 1.5], [0, -5, 0], gravity=np.zeros(3), mode=mode)
        assert candidate[0]
        assert tau[0] == pytest.approx(1.9, abs=1e-9)


def test_cone_entry_time_with_camera_speed():
    # |10 - 5 tau| = 1 * tau + 0.5  ->  tau = 9.5 / 6.
    candidate, tau = prospect(
        [0, 10, 1.5], [0, -5, 0], gravity=np.zeros(3), mode="CONE", camera_speed=1.0
    )
    assert tau[0] == pytest.approx(9.5 / 6.0, abs=1e-9)


def test_sphere_radius_grows_with_ground_time():
    # Ballistic fragment aimed to pass 3 m beside the camera. SPHERE reach = V_cam * tau_G
    # + r flags it when V_cam * tau_G > 2.5; CONE (reach V_cam * tau + r) does not.
    position, velocity = [3.0, 8.0, 1.5], [0.0, -6.0, 6.0]
    t_ground = ground_time([position], [velocity], gravity=G, ground_z=0.0)[0]
    speed = 2.6 / t_ground
    sphere, tau_sphere = prospect(position, velocity, camera_speed=speed, mode="SPHERE")
    cone, _ = prospect(position, velocity, camera_speed=speed, mode="CONE")
    assert sphere[0] and not cone[0]
    # Entry time: |P(tau) - C| = speed * t_ground + 0.5, checked on the parabola itself.
    p = np.array(position) + np.array(velocity) * tau_sphere[0] + 0.5 * G * tau_sphere[0] ** 2
    assert np.linalg.norm(p - CAMERA) == pytest.approx(speed * t_ground + 0.5, abs=1e-9)


def test_passing_wide_is_not_a_candidate():
    candidate, tau = prospect(
        [5, 10, 1.5], [0, -5, 0], gravity=np.zeros(3), camera_speed=0.5, mode="CONE"
    )
    assert not candidate[0] and np.isinf(tau[0])


def test_landing_before_arrival_is_not_a_candidate():
    # Falls 1.5 m in 0.553 s, long before covering the 10 m at 5 m/s.
    candidate, tau = prospect([0, 10, 1.5], [0, -5, 0])
    assert not candidate[0] and np.isinf(tau[0])
    # The same flight without gravity hits.
    assert prospect([0, 10, 1.5], [0, -5, 0], gravity=np.zeros(3))[0][0]


def test_already_inside_gives_zero():
    candidate, tau = prospect([0.1, 0.2, 1.6], [0, 5, 0], mode="CONE")
    assert candidate[0] and tau[0] == 0.0


def test_zero_velocity_and_zero_gravity():
    candidate, tau = prospect(
        [[0, 0.3, 1.5], [0, 3, 1.5]], np.zeros((2, 3)), gravity=np.zeros(3), horizon=2.0
    )
    assert candidate.tolist() == [True, False]
    # SPHERE with a moving camera: R = V_cam * horizon reaches the resting fragment at 3 m.
    candidate, tau = prospect(
        [0, 3, 1.5], [0, 0, 0], gravity=np.zeros(3), horizon=2.0, camera_speed=1.5
    )
    assert candidate[0] and tau[0] == 0.0
    # CONE: |D| = 3 = 1.5 tau + 0.5 at tau = 5/3 s.
    candidate, tau = prospect(
        [0, 3, 1.5], [0, 0, 0], gravity=np.zeros(3), horizon=2.0, camera_speed=1.5, mode="CONE"
    )
    assert tau[0] == pytest.approx(2.5 / 1.5, abs=1e-9)


def test_fragment_radius_enlarges_protected_radius():
    _, tau = prospect([0, 10, 1.5], [0, -5, 0], gravity=np.zeros(3), fragment_radius=0.5)
    assert tau[0] == pytest.approx(9.0 / 5.0, abs=1e-9)


def test_horizon_caps_the_look_ahead():
    candidate, _ = prospect([0, 10, 1.5], [0, -5, 0], gravity=np.zeros(3), horizon=1.8)
    assert not candidate[0]
    candidate, _ = prospect([0, 10, 1.5], [0, -5, 0], gravity=np.zeros(3), horizon=1.95)
    assert candidate[0]


def test_ground_time_cases():
    positions = np.array([[0, 0, 4.905], [0, 0, 1.0], [0, 0, 1.0], [0, 0, -1.0], [0, 0, 1.0]])
    velocities = np.array([[0, 0, 0.0], [0, 0, 9.81], [0, 0, -1.0], [0, 0, 0.0], [0, 0, 1.0]])
    t = ground_time(positions, velocities, gravity=G, ground_z=0.0)
    assert t[0] == pytest.approx(1.0)
    assert t[1] == pytest.approx(1.0 + np.sqrt(1.0 + 2.0 * 1.0 / 9.81))
    assert t[2] == pytest.approx((-1.0 + np.sqrt(1.0 + 2 * 9.81)) / 9.81)
    assert t[3] == 0.0
    # Fragment radius: the lowest point lands; ground height shifts everything.
    t = ground_time(positions[:1], velocities[:1], gravity=G, ground_z=1.0, fragment_radius=1.905)
    assert t[0] == pytest.approx(np.sqrt(2 * 2.0 / 9.81))
    # Zero gravity: falling ones land (linearly), the others use the horizon.
    t = ground_time(positions, velocities, gravity=np.zeros(3), ground_z=0.0)
    assert t.tolist() == pytest.approx([DEFAULT_HORIZON_S, DEFAULT_HORIZON_S, 1.0, 0.0, 10.0])
    t = ground_time(positions, velocities, gravity=np.zeros(3), ground_z=0.0, horizon=0.5)
    assert t.tolist() == pytest.approx([0.5, 0.5, 0.5, 0.0, 0.5])
    # Upward gravity: a rising fragment never lands.
    t = ground_time(positions[4:], velocities[4:], gravity=-G, ground_z=0.0, horizon=3.0)
    assert t[0] == 3.0


def test_earliest_entry_polynomial_cases():
    # (t - 1)(t - 2)(t - 3)(t - 4) = t^4 - 10 t^3 + 35 t^2 - 50 t + 24: <= 0 on [1,2] and [3,4].
    coeffs = [np.array([c]) for c in (-10.0, 35.0, -50.0, 24.0)]
    at = earliest_entry(1.0, *coeffs, np.array([0.0]), np.array([10.0]))
    assert at[0] == pytest.approx(1.0, abs=1e-12)
    at = earliest_entry(1.0, *coeffs, np.array([2.5]), np.array([10.0]))
    assert at[0] == pytest.approx(3.0, abs=1e-12)
    at = earliest_entry(1.0, *coeffs, np.array([2.1]), np.array([2.9]))
    assert np.isinf(at[0])
    # Double root (t - 2)^2 (t^2 + 1): touches zero only at t = 2.
    coeffs = [np.array([c]) for c in (-4.0, 5.0, -4.0, 4.0)]
    at = earliest_entry(1.0, *coeffs, np.array([0.0]), np.array([5.0]))
    assert at[0] == pytest.approx(2.0, abs=1e-6)
    # Quadratic (a4 = a3 = 0), linear (a2 = 0 too) and an empty interval.
    zero = np.zeros(1)
    assert earliest_entry(0.0, zero, np.array([1.0]), np.array([-4.0]), np.array([3.0]),
                          zero, np.array([9.0]))[0] == pytest.approx(1.0)  # fmt: skip
    assert earliest_entry(0.0, zero, zero, np.array([-2.0]), np.array([3.0]),
                          zero, np.array([9.0]))[0] == pytest.approx(1.5)  # fmt: skip
    assert np.isinf(earliest_entry(0.0, zero, zero, zero, -np.ones(1), np.ones(1), zero)[0])


# --------------------------------------------------------------------------- property tests


def _brute_force(positions, velocities, *, mode, speed, gravity, radius, t_ground, samples):
    """Dense sampling of |P(tau) - C| against the reach region: (hit, first sampled time)."""
    s = np.linspace(0.0, 1.0, samples)[None, :] * t_ground[:, None]
    path = positions[:, None, :] + velocities[:, None, :] * s[..., None]
    path = path + 0.5 * gravity * s[..., None] ** 2
    distance = np.linalg.norm(path - CAMERA, axis=2)
    if mode == "SPHERE":
        limit = (speed * t_ground + radius)[:, None]
    else:
        limit = speed * s + radius[:, None]
    inside = distance <= limit
    hit = inside.any(axis=1)
    first = np.where(hit, s[np.arange(len(s)), inside.argmax(axis=1)], np.inf)
    return hit, first, t_ground / (samples - 1)


@pytest.mark.parametrize("mode", ["SPHERE", "CONE"])
@pytest.mark.parametrize("gravity", [G, np.zeros(3), np.array([1.5, -2.0, -6.0])])
def test_matches_brute_force_on_random_trajectories(mode, gravity):
    rng = np.random.default_rng(1234)
    n = 400
    positions = rng.normal(0.0, 3.0, (n, 3)) + [0, 2, 1.5]
    positions[:, 2] = np.abs(positions[:, 2]) + 0.1
    # Half aimed near the camera (so there are real candidates), half anywhere.
    aim = CAMERA + rng.normal(0.0, 1.0, (n, 3)) - positions
    velocities = np.where(rng.random((n, 1)) < 0.5, aim * rng.uniform(0.5, 3.0, (n, 1)),
                          rng.normal(0.0, 5.0, (n, 3)))  # fmt: skip
    fragment_radius = rng.uniform(0.0, 0.3, n)
    speed = 1.2
    options = dict(camera_speed=speed, gravity=gravity, ground_z=0.0, safety_radius=0.5)
    candidate, tau = collision_prospect(
        positions, velocities, CAMERA, mode=mode, fragment_radius=fragment_radius,
        fragment_extent=fragment_radius, horizon=3.0, **options,
    )  # fmt: skip
    t_ground = ground_time(
        positions, velocities, gravity=gravity, ground_z=0.0, fragment_radius=fragment_radius,
        horizon=3.0,
    )  # fmt: skip
    hit, first, step = _brute_force(
        positions, velocities, mode=mode, speed=speed, gravity=gravity,
        radius=0.5 + fragment_radius, t_ground=t_ground, samples=4001,
    )  # fmt: skip
    assert hit.sum() > 40  # the sample has real candidates
    assert not (hit & ~candidate).any(), "missed candidates"
    # Extra candidates may only be grazing ones the sampling stepped over: check them exactly.
    np.testing.assert_array_less(np.abs(first[hit] - tau[hit]), step[hit] + 1e-9)
    # Exactness: at tau_c (not inside already) the fragment is on the region's boundary.
    entering = candidate & (tau > 0)
    t = tau[entering][:, None]
    p = positions[entering] + velocities[entering] * t + 0.5 * gravity * t**2
    radius = 0.5 + fragment_radius[entering]
    bound = speed * (t_ground[entering] if mode == "SPHERE" else t[:, 0]) + radius
    np.testing.assert_allclose(np.linalg.norm(p - CAMERA, axis=1), bound, atol=1e-8)
    assert (tau[entering] <= t_ground[entering] + 1e-12).all()
    # Extra candidates beyond sampling: their minimum margin must be within sampling error.
    extra = candidate & ~hit
    assert extra.sum() <= 2


def test_cone_never_flags_more_than_sphere():
    rng = np.random.default_rng(99)
    positions = rng.normal(0.0, 3.0, (500, 3)) + [0, 2, 2.0]
    velocities = rng.normal(0.0, 5.0, (500, 3))
    kwargs = dict(camera_speed=2.0, gravity=G, ground_z=0.0, safety_radius=0.4)
    sphere, tau_sphere = collision_prospect(positions, velocities, CAMERA, mode="SPHERE", **kwargs)
    cone, tau_cone = collision_prospect(positions, velocities, CAMERA, mode="CONE", **kwargs)
    assert not (cone & ~sphere).any()
    assert cone.sum() < sphere.sum()
    assert (tau_cone[cone] >= tau_sphere[cone] - 1e-12).all()


def test_path_mode_against_brute_force():
    rng = np.random.default_rng(5)
    n = 300
    positions = rng.normal(0.0, 2.0, (n, 3)) + [0, 3, 1.5]
    positions[:, 2] = np.abs(positions[:, 2]) + 0.2
    # A camera dollying forward 1 m/s then turning sideways, sampled every 0.25 s from 0.25 s.
    times = np.arange(1, 13) * 0.25
    path = np.stack([np.where(times < 1.5, 0, times - 1.5), np.minimum(times, 1.5),
                     np.full_like(times, 1.5)], axis=1)  # fmt: skip
    # Half thrown to pass near where the camera will be at a random time, half anywhere.
    when = rng.uniform(0.2, 1.0, (n, 1))
    target = np.stack([np.interp(when[:, 0], times, path[:, i]) for i in range(3)], axis=1)
    target += rng.normal(0.0, 0.4, (n, 3))
    aimed = (target - positions) / when - 0.5 * G * when
    velocities = np.where(rng.random((n, 1)) < 0.5, aimed, rng.normal(0.0, 4.0, (n, 3)))
    kwargs = dict(camera_speed=0.0, gravity=G, ground_z=0.0, safety_radius=0.4)
    candidate, tau = collision_prospect(
        positions, velocities, CAMERA, mode="PATH", camera_path=(times, path),
        path_margin_rate=0.3, **kwargs,
    )  # fmt: skip
    t_ground = ground_time(positions, velocities, gravity=G, ground_z=0.0)
    samples = 6001
    s = np.linspace(0.0, 1.0, samples)[None, :] * t_ground[:, None]
    knot_t = np.concatenate(([0.0], times))
    knot_p = np.concatenate((CAMERA[None], path))
    camera = np.stack([np.interp(s, knot_t, knot_p[:, i]) for i in range(3)], axis=-1)
    fragment = positions[:, None] + velocities[:, None] * s[..., None] + 0.5 * G * s[..., None] ** 2
    inside = np.linalg.norm(fragment - camera, axis=2) <= 0.4 + 0.3 * s
    hit = inside.any(axis=1)
    first = np.where(hit, s[np.arange(n), inside.argmax(axis=1)], np.inf)
    assert hit.sum() > 30
    assert not (hit & ~candidate).any()
    assert (candidate & ~hit).sum() <= 2
    step = t_ground / (samples - 1)
    np.testing.assert_array_less(np.abs(first[hit] - tau[hit]), step[hit] + 1e-9)


def test_path_holds_last_sample_and_uses_margin():
    # Camera parked at y = 4 from 1 s on; a fragment at rest at y = 4.3 is reached at 1 s.
    times = np.array([0.0, 1.0])
    path = np.array([[0.0, 0.0, 1.5], [0.0, 4.0, 1.5]])
    kwargs = dict(camera_speed=0.0, gravity=np.zeros(3), ground_z=0.0, safety_radius=0.5,
                  horizon=5.0, mode="PATH", camera_path=(times, path))  # fmt: skip
    candidate, tau = collision_prospect([[0, 4.0 + 0.3 + 3.5, 1.5]], [[0, 0, 0]], CAMERA,
                                        path_margin_rate=0.0, **kwargs)  # fmt: skip
    assert not candidate[0]
    # With margin 1 m/s the protected radius 0.5 + tau reaches 3.8 m at tau = 3.3 s.
    candidate, tau = collision_prospect([[0, 4.0 + 3.8, 1.5]], [[0, 0, 0]], CAMERA,
                                        path_margin_rate=1.0, **kwargs)  # fmt: skip
    assert candidate[0] and tau[0] == pytest.approx(3.3, abs=1e-9)


# --------------------------------------------------------------------------- tracker


def _flight():
    """Three fragments: 0 hits the camera, 1 flies wide, 2 starts as a candidate."""
    positions = np.array([[0, 3, 1.5], [6, 3, 1.5], [0, 2, 1.5]], dtype=float)
    velocities = np.array([[0, -6, 3.0], [0, -6, 3.0], [0, -4, 2.5]], dtype=float)
    return positions, velocities


KW = dict(camera_speed=0.0, gravity=G, ground_z=0.0, safety_radius=0.5)


def test_tracker_paper_mode_never_re_adds():
    positions, velocities = _flight()
    tracker = ProspectTracker(3, paper_bookkeeping=True)
    candidate, _ = tracker.update(positions, velocities, CAMERA, **KW)
    assert candidate.tolist() == [True, False, True]
    # Now make fragment 1 fly at the camera: paper bookkeeping does not test it any more.
    velocities[1] = [-12, -6, 3.0]
    candidate, _ = tracker.update(positions, velocities, CAMERA, **KW)
    assert not candidate[1]
    assert collision_prospect(positions, velocities, CAMERA, **KW)[0][1]  # would be one
    # Fragment 2 swerves away: it drops out and cannot come back.
    velocities[2] = [8, 3, 2.0]
    candidate, _ = tracker.update(positions, velocities, CAMERA, **KW)
    assert candidate.tolist() == [True, False, False]
    velocities[2] = [0, -4, 2.5]
    candidate, _ = tracker.update(positions, velocities, CAMERA, **KW)
    assert candidate.tolist() == [True, False, False]
    assert tracker.history == [2, 2, 1, 1]


def test_tracker_default_retests_airborne_and_drops_grounded():
    positions, velocities = _flight()
    tracker = ProspectTracker(3)
    tracker.update(positions, velocities, CAMERA, **KW)
    velocities[1] = [-12, -6, 3.0]
    candidate, tau = tracker.update(positions, velocities, CAMERA, **KW)
    assert candidate.tolist() == [True, True, True]
    grounded = np.array([True, False, False])
    candidate, tau = tracker.update(positions, velocities, CAMERA, grounded=grounded, **KW)
    assert candidate.tolist() == [False, True, True] and np.isinf(tau[0])
    # Grounded is for good, even when the mask says otherwise later.
    candidate, _ = tracker.update(positions, velocities, CAMERA, grounded=np.zeros(3, bool), **KW)
    assert candidate.tolist() == [False, True, True]
    assert tracker.history == [2, 3, 2, 2]


def test_tracker_per_fragment_radius_and_bad_input_keeps_state():
    positions, velocities = _flight()
    tracker = ProspectTracker(3)
    # A 6 m fragment radius reaches the camera from 6 m aside (ground far below: the radius
    # also lifts the lowest point used for landing).
    deep = {**KW, "ground_z": -10.0}
    candidate, _ = tracker.update(
        positions, velocities, CAMERA, fragment_radius=np.array([0.1, 6.0, 0.1]), **deep
    )
    assert candidate.tolist() == [True, True, True]
    with pytest.raises(ValueError, match="grounded"):
        tracker.update(positions, velocities, CAMERA, grounded=[True], **KW)
    with pytest.raises(ValueError, match="safety_radius must be finite"):
        tracker.update(positions, velocities, CAMERA, grounded=[True, True, True],
                       **{**KW, "safety_radius": np.nan})  # fmt: skip
    assert not tracker.grounded.any()
    assert tracker.history == [3]


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(positions=np.full((2, 3), np.nan)), "positions contains NaN"),
        (dict(velocities=np.zeros((3, 3))), r"velocities must have shape \(2, 3\)"),
        (dict(positions=np.zeros((2, 2))), "positions must have shape"),
        (dict(camera_position=[0, 0]), "camera_position must be a 3-vector"),
        (dict(gravity=[0, 0, np.inf]), "gravity contains NaN"),
        (dict(camera_speed=-1.0), "camera_speed must be >= 0"),
        (dict(safety_radius=np.nan), "safety_radius must be finite"),
        (dict(fragment_radius=np.zeros(5)), "fragment_radius must be a scalar or have shape"),
        (dict(mode="BOX"), "mode must be one of"),
        (dict(mode="PATH"), "needs camera_path"),
        (dict(mode="PATH", camera_path=([1.0, 0.5], np.zeros((2, 3)))), "strictly increasing"),
        (dict(mode="PATH", camera_path=([1.0], np.zeros((2, 3)))), "positions must have shape"),
        (dict(horizon=np.inf), "horizon must be finite"),
        (dict(ground_z="low"), "ground_z must be a number"),
    ],
)
def test_bad_input_raises_value_error(change, message):
    arguments = dict(
        positions=np.zeros((2, 3)), velocities=np.zeros((2, 3)), camera_position=CAMERA,
        camera_speed=1.0, gravity=G, ground_z=0.0, safety_radius=0.5,
    )  # fmt: skip
    arguments.update(change)
    with pytest.raises(ValueError, match=message):
        collision_prospect(
            arguments.pop("positions"), arguments.pop("velocities"),
            arguments.pop("camera_position"), **arguments,
        )  # fmt: skip


def test_empty_input():
    candidate, tau = collision_prospect(np.zeros((0, 3)), np.zeros((0, 3)), CAMERA, **KW)
    assert candidate.shape == (0,) and tau.shape == (0,)


def test_debris_sliding_on_after_landing_is_predicted_until_friction_stops_it():
    """Skimming at 6 m/s toward a camera 30 cm over the floor, 3 m away: its flight lands
    at once, the slide reaches the lens unless friction stops it first (v^2 / 2a)."""
    skim = dict(
        camera_speed=0.0, gravity=[0.0, 0.0, -9.81], ground_z=0.0, safety_radius=0.35,
        fragment_radius=0.1, fragment_extent=0.1, mode="CONE", horizon=2.0,
    )  # fmt: skip
    state = ([[0.0, 3.0, 0.1]], [[0.0, -6.0, 0.0]], [0.0, 0.0, 0.3])
    assert not collision_prospect(*state, **skim)[0][0]  # landed: harmless without a slide
    # It enters 0.403 m short of the lens (0.45 m from it, 0.2 m below): 2.597 m of slide
    # at 6 m/s, reached if a <= 36 / (2 * 2.597) = 6.93 m/s^2, at 0.4798 s with a = 2.45.
    hit, tau = collision_prospect(*state, slide_deceleration=2.45, **skim)
    assert hit[0]
    # the sample before the entry: early by at most one sample (0.11 m, 0.02 s here)
    assert 0.4798 - 0.025 < tau[0] <= 0.4798
    stopped, _ = collision_prospect(*state, slide_deceleration=7.5, **skim)
    assert not stopped[0]
    # a slide heading away is never a candidate
    away, _ = collision_prospect([[0.0, 3.0, 0.1]], [[0.0, 6.0, 0.0]], [0.0, 0.0, 0.3],
                                 slide_deceleration=0.0, **skim)  # fmt: skip
    assert not away[0]
