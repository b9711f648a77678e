"""core.nearclip, core.shortfall and their place in the control step (bpy-free): the
near-clip box's entry times against hand-worked answers and dense sampling, the escape
acceleration, and the count of what could not be avoided."""

import numpy as np
import pytest

from camdodge_addon.core import control, nearclip, shortfall, step_settings
from camdodge_addon.core.camera import CameraModel
from camdodge_addon.core.nearclip import clip_box_prospect, escape_acceleration, near_clip_box
from camdodge_addon.core.prospect import collision_prospect
from camdodge_addon.core.steering import steering_forces
from camdodge_addon.core.tracker import ProspectTracker

# Camera at the origin looking along world +Y, up = world +Z, right = world +X.
LOOK_ALONG_Y = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)
NO_GRAVITY = np.zeros(3)
G = np.array([0.0, 0.0, -9.81])


def camera(**kwargs):
    options = dict(matrix_world=LOOK_ALONG_Y, resolution_x=1920, resolution_y=1080)
    return CameraModel(**{**options, **kwargs})


ORTHO = camera(type="ORTHO", ortho_scale=2.0, clip_start=0.1)  # 2 m x 1.125 m frame
BOX = near_clip_box(ORTHO)


def box_prospect(position, velocity, *, gravity=NO_GRAVITY, radius=0.2, speed=0.0, box=BOX,
                 tau_ground=10.0):  # fmt: skip
    return clip_box_prospect(
        np.atleast_2d(position), np.atleast_2d(velocity), box, gravity=gravity,
        tau_ground=np.full(np.atleast_2d(position).shape[0], tau_ground), radius=radius,
        speed=speed,
    )  # fmt: skip


def test_the_box_of_both_projections():
    assert (BOX.half_x, BOX.half_y, BOX.clip_start) == pytest.approx((1.0, 0.5625, 0.1))
    assert BOX.reach == pytest.approx(np.sqrt(1.0 + 0.5625**2 + 0.01))
    np.testing.assert_allclose(BOX.axes, [[1, 0, 0], [0, 0, 1], [0, 1, 0]], atol=1e-12)
    # Perspective, 50 mm on a 36 mm sensor: the frame at the clip plane, 0.1 m away.
    persp = near_clip_box(camera(lens_mm=50.0, clip_start=0.1))
    assert (persp.half_x, persp.half_y) == pytest.approx((0.036, 0.036 * 9 / 16))


def test_straight_at_the_lens_enters_the_front_face():
    # 10 m away at 5 m/s: the front face, grown by the 0.2 m reach, is at depth 0.3.
    candidate, tau = box_prospect([0.3, 10.0, 0.2], [0.0, -5.0, 0.0])
    assert candidate[0] and tau[0] == pytest.approx(9.7 / 5.0, abs=1e-12)


def test_the_frame_wide_slab_catches_what_the_sphere_misses():
    position, velocity = [0.8, 6.0, 0.0], [0.0, -6.0, 0.0]  # 0.8 m beside the lens
    candidate, _ = box_prospect(position, velocity)
    sphere, _ = collision_prospect(
        [position], [velocity], np.zeros(3), camera_speed=0.0, gravity=NO_GRAVITY,
        ground_z=-10.0, safety_radius=0.45, fragment_radius=0.1, mode="CONE",
    )  # fmt: skip
    assert candidate[0] and not sphere[0]
    # Past the side (1 m + 0.2 m reach) it is clear; in the perspective slab too.
    assert not box_prospect([1.25, 6.0, 0.0], velocity)[0][0]
    assert not box_prospect(position, velocity, box=near_clip_box(camera()))[0][0]


def test_camera_speed_grows_the_box_on_every_side():
    # 1.5 m to the side: the side reaches it once 1 + 0.2 + 0.5 tau >= 1.5 (tau 0.6); the
    # front face at 10 - 5 tau = 0.3 + 0.5 tau, which is later: tau = 9.7 / 5.5.
    assert not box_prospect([1.5, 10.0, 0.0], [0.0, -5.0, 0.0])[0][0]
    candidate, tau = box_prospect([1.5, 10.0, 0.0], [0.0, -5.0, 0.0], speed=0.5)
    assert candidate[0] and tau[0] == pytest.approx(9.7 / 5.5, abs=1e-12)


def test_falling_into_the_slab_through_its_top():
    # Hanging 2 m above the lens, 5 cm in front: in once 2 - g t^2 / 2 = 0.5625 + 0.1.
    candidate, tau = box_prospect([0.0, 0.05, 2.0], [0.0, 0.0, 0.0], gravity=G, radius=0.1)
    assert candidate[0] and tau[0] == pytest.approx(np.sqrt(2 * 1.3375 / 9.81), abs=1e-12)
    # Landing first (the look-ahead ends at the ground time) leaves it out.
    assert not box_prospect([0, 0.05, 2.0], [0, 0, 0], gravity=G, radius=0.1, tau_ground=0.5)[0][0]
    # Already inside: 0.
    assert box_prospect([0.5, 0.05, 0.2], [3.0, 0.0, 0.0])[1][0] == 0.0


def _sides_at(positions, velocities, gravity, t, radius, speed):
    """Largest side value (<= 0 inside) of the grown box at times t (N, S)."""
    p = positions[:, None] + velocities[:, None] * t[..., None] + 0.5 * gravity * t[..., None] ** 2
    x, depth, y = p[..., 0], p[..., 1], p[..., 2]
    grow = radius + speed * t
    return np.max(
        [np.abs(x) - BOX.half_x - grow, np.abs(y) - BOX.half_y - grow,
         depth - BOX.clip_start - grow, -depth - grow], axis=0,
    )  # fmt: skip


def test_entry_times_agree_with_dense_sampling():
    rng = np.random.default_rng(7)
    n = 400
    positions = rng.uniform([-1.5, -0.5, -1.0], [1.5, 6.0, 1.5], (n, 3))
    velocities = rng.uniform([-3, -9, -1], [3, 1, 5], (n, 3))
    gravity = np.array([0.3, -0.5, -9.81])
    radius = rng.uniform(0.0, 0.3, n)
    tau_ground = rng.uniform(0.2, 2.0, n)
    candidate, tau = clip_box_prospect(positions, velocities, BOX, gravity=gravity,
                                       tau_ground=tau_ground, radius=radius, speed=0.4)  # fmt: skip
    assert 60 < candidate.sum() < n - 60  # both kinds are exercised
    t = np.linspace(0.0, 1.0, 4001)[None, :] * tau_ground[:, None]
    sides = _sides_at(positions, velocities, gravity, t, radius[:, None], 0.4)
    inside = sides <= 0.0
    # Never inside at a sample before the entry, inside at the entry itself.
    assert not (inside & (t < tau[:, None] - 1e-9)).any()
    at_entry = _sides_at(positions[candidate], velocities[candidate], gravity,
                         tau[candidate][:, None], radius[candidate][:, None], 0.4)  # fmt: skip
    assert at_entry.max() <= 1e-7
    # Every sampled visit is found, and found no later than that sample.
    sampled = inside.any(axis=1)
    assert (candidate | ~sampled).all()
    first = t[np.arange(n), np.argmax(inside, axis=1)]
    assert (tau[sampled] <= first[sampled] + 1e-12).all()


def test_the_escape_acceleration_just_clears_the_box():
    # In at the front face after (5 - 0.23) / 5 s, 0.2 m right and 0.1 m up: the nearest
    # side is the top, 0.5625 + 0.13 - 0.1 = 0.5925 m away (the right is 0.93 m away).
    position, velocity, radius = np.array([[0.2, 5.0, 0.1]]), np.array([[0.0, -5.0, 0.0]]), 0.13
    _, tau = box_prospect(position, velocity, radius=radius)
    assert tau[0] == pytest.approx(4.77 / 5.0)
    needed = escape_acceleration(position, velocity, BOX, tau, gravity=NO_GRAVITY,
                                 radius=radius, min_tau=1 / 24)  # fmt: skip
    assert needed[0] == pytest.approx(2 * 0.5925 / tau[0] ** 2)
    # Pushed up at that acceleration (a touch more) from now on, it never gets in; less,
    # and it still does.
    up = np.array([0.0, 0.0, 1.0]) * needed[0]
    assert not box_prospect(position, velocity, gravity=1.001 * up, radius=radius)[0][0]
    assert box_prospect(position, velocity, gravity=0.999 * up, radius=radius)[0][0]
    never = escape_acceleration(position, velocity, BOX, np.array([np.inf]), gravity=G,
                                radius=radius, min_tau=1 / 24)  # fmt: skip
    assert never[0] == np.inf


def test_the_escape_acceleration_leaves_by_an_open_side():
    """With the top closed (the floor in the way of an upside-down frame, or its weight 0)
    the need is the next nearest open side's, the bottom 0.5625 + 0.13 + 0.1 = 0.7925 m
    away, and with the bottom closed too the right one, 1 + 0.13 - 0.2 = 0.93 m; with every
    side closed, the nearest of them all (as with none closed)."""
    position, velocity, radius = np.array([[0.2, 5.0, 0.1]]), np.array([[0.0, -5.0, 0.0]]), 0.13
    _, tau = box_prospect(position, velocity, radius=radius)
    options = dict(gravity=NO_GRAVITY, radius=radius, min_tau=1 / 24)
    top_closed = np.array([False, False, True, False])
    needed = escape_acceleration(position, velocity, BOX, tau, closed=top_closed, **options)
    assert needed[0] == pytest.approx(2 * 0.7925 / tau[0] ** 2)
    up_and_down = np.array([False, False, True, True])
    needed = escape_acceleration(position, velocity, BOX, tau, closed=up_and_down, **options)
    assert needed[0] == pytest.approx(2 * 0.93 / tau[0] ** 2)
    every = escape_acceleration(position, velocity, BOX, tau, closed=np.ones(4, bool), **options)
    assert every[0] == escape_acceleration(position, velocity, BOX, tau, **options)[0]


def settings(**kwargs):
    options = dict(
        k=3.0, safety_radius=0.45, protected_radius=0.35, clip_margin=0.1, camera_speed=0.0,
        gravity=NO_GRAVITY, ground_z=-10.0, radii=np.array([0.1, 0.1]),
        masses=np.array([1.0, 2.0]), dt=1 / 24,
    )  # fmt: skip
    return step_settings.StepSettings(**{**options, **kwargs})


def test_the_box_is_tested_only_where_it_reaches_past_the_protected_sphere():
    s = settings()
    assert s.clip_box(camera(clip_start=0.1)) is None  # inside the sphere: as before
    assert s.clip_box(camera(clip_start=1.0)) is not None
    assert s.clip_box(ORTHO) is not None and s.clip_box(None) is None


def test_the_control_step_protects_the_slab_and_pushes_out_of_it():
    positions = np.array([[0.8, 2.0, 0.0], [0.0, 6.0, 3.0]])  # beside the lens; far above
    velocities = np.array([[0.0, -6.0, 0.0], [0.0, -6.0, 0.0]])
    step = control.ControlStep(settings(), 2)
    candidate, _ = step.candidates(positions, velocities, np.zeros(3), 2.0)
    assert not candidate.any()  # the sphere alone misses it
    step = control.ControlStep(settings(), 2)
    candidate, tau = step.candidates(positions, velocities, np.zeros(3), 2.0, camera=ORTHO)
    assert candidate.tolist() == [True, False] and step.tracker.history == [1]
    assert tau[0] == pytest.approx((2.0 - 0.3) / 6.0)
    # Out through the nearest side (the right: 0.2 m away, plus its 0.1 m radius) at 2 d /
    # tau^2, pushed at twice that: more than k / tau_c, so it is the push.
    needed = 2 * (1.0 + 0.1 - 0.8) / tau[0] ** 2
    assert control.CLIP_ESCAPE_FACTOR * needed > 3.0 / tau[0]
    assert step.needed[0] == pytest.approx(needed) and step.needed[1] == np.inf
    push = step.push(positions, velocities, candidate, tau, ORTHO)
    assert push[0] == pytest.approx([control.CLIP_ESCAPE_FACTOR * needed, 0.0, 0.0])
    assert not push[1].any()
    # A perspective camera with its near clip inside the sphere: the same as no camera.
    step = control.ControlStep(settings(), 2)
    assert not step.candidates(positions, velocities, np.zeros(3), 2.0, camera=camera())[0].any()


def test_what_slides_across_the_floor_into_a_slab_down_to_it_is_a_candidate():
    """An orthographic slab 1.125 m tall on a lens 30 cm over the floor reaches 36 cm under
    it (grown by the margin): a fragment thrown low lands 1.4 m in front and slides on into
    the slab (scripts/artist_shots.py seed 38: 15 of 21 intrusions left were such). Its
    entry is the slide's: landing after 0.101 s, then 1.094 m at 6 m/s slowed by 3 m/s^2,
    0.293 s in all (a sample early). Without friction known, nothing slides: no candidate."""
    s = settings(gravity=G, ground_z=-0.3, radii=np.array([0.1]), masses=np.array([1.0]),
                 slide_deceleration=np.array([3.0]))  # fmt: skip
    # its lowest corner grown by the margin, less the fragment's 0.2 m diameter
    assert nearclip.box_room_below(s, BOX) == pytest.approx(-0.5625 - 0.1 + 0.3 - 0.2)
    positions, velocities = np.array([[0.3, 2.0, -0.25]]), np.array([[0.0, -6.0, 0.0]])
    candidate, tau = nearclip.clip_candidates(s, BOX, positions, velocities, 0.0, 2.0, True)
    assert candidate[0] and 0.28 < tau[0] <= 0.2931
    unknown = settings(gravity=G, ground_z=-0.3, radii=np.array([0.1]), masses=np.array([1.0]))
    assert not nearclip.clip_candidates(unknown, BOX, positions, velocities, 0.0, 2.0, True)[0][0]


def test_a_fragment_already_inside_is_noted_at_its_first_step():
    step = control.ControlStep(settings(), 2)
    positions = np.array([[0.5, 0.05, 0.0], [0.0, 6.0, 3.0]])
    step.candidates(positions, np.zeros((2, 3)), np.zeros(3), 2.0, camera=ORTHO)
    assert step.inside_at_start.tolist() == [True, False]


def test_the_escape_floor_of_the_push_is_capped():
    positions, tau = np.array([[0.5, 3.0, 0.0]]), np.array([1.0])
    cam = camera()
    plain = steering_forces(positions, [True], tau, cam, k=3.0, cap=60.0)
    assert np.linalg.norm(plain.accel[0]) == pytest.approx(3.0)
    raised = steering_forces(positions, [True], tau, cam, k=3.0, cap=60.0, at_least=20.0)
    assert np.linalg.norm(raised.accel[0]) == pytest.approx(20.0)
    capped = steering_forces(positions, [True], tau, cam, k=3.0, cap=60.0, at_least=90.0)
    assert np.linalg.norm(capped.accel[0]) == pytest.approx(60.0)


def test_the_tracker_includes_another_regions_candidates():
    tracker = ProspectTracker(2)
    state = np.array([[0, 9, 0], [0, 30, 0.0]]), np.zeros((2, 3)), np.zeros(3)
    tracker.update(*state, camera_speed=0.0, gravity=NO_GRAVITY, ground_z=-10.0, safety_radius=0.5)
    assert tracker.history == [0]
    tracker.include(np.array([False, True]), np.array([np.inf, 1.5]))
    assert tracker.candidate.tolist() == [False, True] and tracker.tau_c[1] == 1.5
    assert tracker.history == [1]


def test_what_could_not_be_avoided_is_counted_once_with_the_first_reason():
    failed = np.array([True, True, True, True, True, True, False])
    # pushes (F,N,3): the 6th fragment first pushed at its cap of 60, the 5th below it
    pushes = np.zeros((3, 7, 3))
    pushes[1, 4] = [0.0, 0.0, 30.0]
    pushes[2, 4] = [0.0, 0.0, 60.0]
    pushes[1, 5] = [36.0, 48.0, 0.0]
    cap = shortfall.cap_acceleration(60.0, "ACCELERATION", np.ones(7))
    at_cap = shortfall.first_push_at_cap(pushes, cap)
    assert at_cap.tolist() == [False] * 5 + [True, False]
    summary = shortfall.unavoided(
        failed,
        needed=np.array([1.0, 90.0, 80.0, np.inf, 5.0, 50.0, 500.0]),
        cap_accel=cap,
        unactuated=np.array([False, True, False, False, False, False, False]),
        inside_at_start=np.array([True, False, False, False, False, False, False]),
        at_cap=at_cap,
    )
    assert summary["count"] == 6
    assert summary["reasons"] == {"inside_at_start": 1, "no_motor": 1, "not_predicted": 1,
                                  "above_cap": 1, "at_cap": 1, "other": 1}  # fmt: skip
    assert "1 pushed at the cap from their first push" in shortfall.describe(summary)
    assert summary["needed_max_mps2"] == 80.0 and summary["cap_mps2"] == 60.0
    text = shortfall.describe(summary)
    assert text.startswith("6 fragment(s) could not be avoided: 1 already inside")
    assert "1 needed up to 80 m/s^2, 20 m/s^2 above the cap of 60 m/s^2" in text
    assert shortfall.describe(shortfall.unavoided(
        ~failed, needed=np.zeros(7), cap_accel=60.0, unactuated=failed, inside_at_start=failed,
        push_off=True,
    )) == "1 fragment(s) could not be avoided: 1 the push is off (k or cap 0)"  # fmt: skip
    # A force cap allows a heavier fragment less acceleration.
    np.testing.assert_allclose(shortfall.cap_acceleration(60.0, "FORCE", [1.0, 4.0]), [60, 15])
