"""The ground is the shot's colliders (issue 14, item 4): core.ground against known answers.

The solids are boxes and planes as triangles; the landing times are worked out by hand:
a drop from height h lands after sqrt(2 h / g), a level throw meets a wall at distance / speed.
"""

import numpy as np
import pytest

from camdodge_addon.core import danger, ground, step_settings
from camdodge_addon.core.prospect import collision_prospect
from camdodge_addon.errors import CamDodgeError

G = 9.81
GRAVITY = np.array([0.0, 0.0, -G])
box = ground.box_triangles


def plane(low, high, z):
    c = np.array([[low[0], low[1], z], [high[0], low[1], z], [high[0], high[1], z],
                  [low[0], high[1], z]])  # fmt: skip
    return c[np.array([(0, 1, 2), (0, 2, 3)])]


def drop(height):
    return np.sqrt(2.0 * height / G)


@pytest.fixture(scope="module")
def room():
    """A 10 m floor at 0; a step 1 <= x <= 2 of 0.5 m; a 5 cm table top at 0.75-0.8 over
    |x|, |y| <= 1; a 3 m platform (a ledge) for y >= 4."""
    solids = [
        plane((-5, -5), (5, 5), 0.0),
        box((1, -5, 0), (2, 5, 0.5)),
        box((-1, -1, 0.75), (1, 1, 0.8)),
        box((-5, 4, 0), (5, 5, 3.0)),
    ]
    return ground.from_solids(solids)


def landing(field, positions, velocities, depth=0.0, cap=10.0):
    positions, velocities = np.atleast_2d(positions), np.atleast_2d(velocities)
    bound = field.bound_time(positions, velocities, GRAVITY, depth, cap)
    return field.landing_time(positions, velocities, GRAVITY, depth, bound)


def test_layers_of_the_room(room):
    assert room.cell == pytest.approx(0.05) and room.shape == (200, 200)
    assert room.floor_z == 0.0 and room.flat_height() is None
    index = room.cells(np.array([0.0, 1.5, -3.0, 0.0]), np.array([0.0, 0.0, 0.0, 4.5]))
    nx, ny = room.shape
    tops, bottoms = room.tops.reshape(-1, nx * ny), room.bottoms.reshape(-1, nx * ny)
    # Under the table: the table top, then the floor (reaching down for ever).
    assert tops[:, index[0]].tolist() == [0.8, 0.0]
    assert bottoms[:, index[0]].tolist() == [0.75, -np.inf]
    # The step stands on the floor: one layer to its top; the bare floor; the platform.
    assert tops[0, index[1:]].tolist() == [0.5, 0.0, 3.0]
    assert np.isneginf(tops[1, index[1:]]).all() and np.isneginf(bottoms[0, index[1:]]).all()
    # Outside the grid: void.
    assert room.cells(np.array([6.0]), np.array([0.0]))[0] == nx * ny


def test_landing_times_against_hand_computed_answers(room):
    cases = [
        # (position, velocity, the time worked out by hand)
        ((1.5, -3, 2.0), (0, 0, 0), drop(1.5)),  # onto the step: 1.5 m fall, not 2 m
        ((-3, -3, 2.0), (0, 0, 0), drop(2.0)),  # the bare floor
        ((0, 0, 2.0), (0, 0, 0), drop(1.2)),  # onto the table top
        ((0, 0, 0.5), (0, 0, 0), drop(0.5)),  # under the table: the floor
        ((0.25, -3, 0.3), (5, 0, 0), 0.15),  # level into the step's side at x = 1
        ((0, 3.5, 3.5), (0, 0, 0), drop(3.5)),  # off the ledge's edge: the floor below
        ((0, 4.5, 3.5), (0, 0, 0), drop(0.5)),  # on the platform
        ((1.5, -3, 0.2), (0, 0, 0), 0.0),  # inside the step: landed now
    ]
    positions = np.array([c[0] for c in cases], dtype=float)
    velocities = np.array([c[1] for c in cases], dtype=float)
    expected = np.array([c[2] for c in cases])
    assert landing(room, positions, velocities) == pytest.approx(expected, abs=1e-6)
    # The lowest point lands: 0.1 m below the centre lands 0.1 m sooner in height.
    t = landing(room, [(1.5, -3, 2.0)], [(0, 0, 0)], depth=0.1)
    assert t[0] == pytest.approx(drop(1.4), abs=1e-6)


def test_a_throw_over_the_step_lands_beyond_it(room):
    # From x = 0.2 at 2 m/s, 1.3 m up: at x = 1 (t = 0.4 s) it is 0.515 m up, over the
    # 0.5 m step; it lands on the step top at drop(0.8) = 0.404 s, at x = 1.008.
    t = landing(room, [(0.2, -3, 1.3)], [(2.0, 0, 0)])
    assert t[0] == pytest.approx(drop(0.8), abs=1e-6)
    # Flying off the platform's edge (y = 4) at 4 m/s: it reaches y < 4 at 0.125 s, 3.42 m
    # up, and falls to the floor, not to the platform's height.
    t = landing(room, [(0, 4.5, 3.5)], [(0, -4.0, 0)])
    assert t[0] == pytest.approx(drop(3.5), abs=1e-6)


def test_debris_sliding_fast_over_a_top_flies_on_over_its_edge(room):
    """Debris skimming the 3 m platform, its lowest point 5 mm into the top (Bullet's
    contact), at 4 m/s toward the edge 0.2 m away: it was judged landed now and never
    predicted (scripts/artist_shots.py seed 32: cubes pushed along a platform by a field
    at a lens beyond its edge, 2 of them hit after the dodge). It flies on over the edge
    and falls to the floor. Still, or sliding on the floor, it stays landed now."""
    skimming = ((0.0, 4.2, 3.095), (0.0, -4.0, 0.0))
    t = landing(room, *skimming, depth=0.1)
    assert t[0] == pytest.approx(drop(2.995), abs=1e-6)
    assert landing(room, skimming[0], (0.0, 0.0, 0.0), depth=0.1)[0] == 0.0
    assert landing(room, (-3.0, -3.0, 0.095), (4.0, 0.0, 0.0), depth=0.1)[0] == 0.0
    # A floor with a gap in it (void cells beside it) is still the floor.
    split = ground.from_solids([plane((-5, -5), (0, 5), 0.0), plane((1, -5), (5, 5), 0.0)])
    assert split.void_cells and landing(split, (-3.0, 0.0, 0.095), (4.0, 0.0, 0.0), 0.1)[0] == 0.0
    # Deeper in than a contact is inside the platform: landed now, moving or not.
    assert landing(room, (0.0, 4.2, 3.05), (0.0, -4.0, 0.0), depth=0.1)[0] == 0.0
    # At a lens below the edge (1.6 m up at y = 2: 1.61 m up when it gets there).
    candidate, _ = collision_prospect(
        np.array([skimming[0]]), np.array([skimming[1]]), np.array([0.0, 2.0, 1.6]),
        camera_speed=0.0, gravity=GRAVITY, safety_radius=0.3, ground_z=room,
        fragment_extent=0.1,
    )  # fmt: skip
    assert candidate[0]


def test_a_thin_top_is_not_jumped_through(room):
    # Falling fast onto the 5 cm table top: samples 0.2 m apart in height would skip it.
    t = landing(room, [(0.3, 0.3, 5.0)], [(0, 0, -20.0)])
    hand = (-20.0 + np.sqrt(400.0 + 2 * G * 4.2)) / G
    assert t[0] == pytest.approx(hand, abs=1e-6)


def test_void_beyond_the_colliders():
    field = ground.from_solids([plane((0, 0), (1, 1), 0.0)])
    assert field.flat_height() == 0.0  # one floor: the caller keeps a plane
    # Flying off the floor's edge: nothing below, it falls to the cap.
    t = landing(field, [(0.5, 0.5, 1.0)], [(10.0, 0, 0)], cap=3.0)
    assert t[0] == 3.0
    t = landing(field, [(0.5, 0.5, 1.0)], [(0.1, 0, 0)], cap=3.0)
    assert t[0] == pytest.approx(drop(1.0), abs=1e-6)
    assert ground.from_solids([]) is None
    with pytest.raises(CamDodgeError, match="layers"):
        ground.HeightField((0, 0), 1.0, np.zeros((1, 2)), np.zeros((1, 2)))


def test_a_step_in_the_way_is_no_candidate_and_a_ledge_is_no_floor(room):
    """The point of it: the plane says 'will meet the camera' or 'has landed' wrongly."""
    kwargs = dict(camera_speed=0.0, gravity=GRAVITY, safety_radius=0.3)
    # A level throw at the camera, 0.3 m up, with the step between: it hits the step.
    camera = np.array([3.0, -3.0, 0.3])
    position, velocity = np.array([[0.25, -3.0, 0.3]]), np.array([[8.0, 0.0, 2.0]])
    on_plane, _ = collision_prospect(position, velocity, camera, ground_z=0.0, **kwargs)
    on_room, _ = collision_prospect(position, velocity, camera, ground_z=room, **kwargs)
    assert on_plane[0] and not on_room[0]
    # Off the ledge at a camera below it: a plane at the platform's height cuts it short.
    camera = np.array([0.0, 2.0, 1.6])  # at y = 2 (t = 0.625 s) it is 1.58 m up
    position, velocity = np.array([[0.0, 4.5, 3.5]]), np.array([[0.0, -4.0, 0.0]])
    on_plane, _ = collision_prospect(position, velocity, camera, ground_z=3.0, **kwargs)
    on_room, tau = collision_prospect(position, velocity, camera, ground_z=room, **kwargs)
    assert not on_plane[0] and on_room[0]
    # It meets the protected sphere on the way down, well after leaving the platform: the
    # first root of |P(t) - C| = 0.3 with P(t) = (0, 4.5 - 4t, 3.5 - 4.905 t^2), worked out
    # by hand (a quartic in t): t = 0.58115 s (the second, leaving it, 0.66329 s).
    assert tau[0] == pytest.approx(0.58115, abs=1e-5)


def test_prospect_on_a_flat_field_equals_the_plane():
    field = ground.from_solids([plane((-20, -20), (20, 20), 0.25)])
    rng = np.random.default_rng(3)
    positions = rng.uniform([-3, -3, 0.5], [3, 3, 3], (300, 3))
    velocities = rng.normal(0.0, 4.0, (300, 3))
    camera = np.array([0.0, 0.0, 1.0])
    kwargs = dict(camera_speed=1.0, gravity=GRAVITY, safety_radius=0.5, fragment_extent=0.05)
    for mode in ("SPHERE", "CONE"):
        plane_c, plane_tau = collision_prospect(positions, velocities, camera, ground_z=0.25,
                                                mode=mode, horizon=3.0, **kwargs)  # fmt: skip
        field_c, field_tau = collision_prospect(positions, velocities, camera, ground_z=field,
                                                mode=mode, horizon=3.0, **kwargs)  # fmt: skip
        assert plane_c.sum() > 10
        assert (plane_c == field_c).all()
        assert field_tau[field_c] == pytest.approx(plane_tau[plane_c], abs=1e-6)


def test_at_rest_on_a_step_and_not_over_it(room):
    positions = np.array([[1.5, -3, 0.6], [1.5, -3, 0.9], [-3, -3, 0.1], [0, 0, 0.9]])
    velocities = np.zeros((4, 3))
    depths = np.full(4, 0.1)
    rest = step_settings.landed(positions, velocities, depths, room)
    # On the step; 0.3 m over it; on the floor; on the table top.
    assert rest.tolist() == [True, False, True, True]
    grounded = step_settings.landed_before_step(
        np.stack([positions, positions, positions]), depths, room, 0, 24.0
    )
    assert grounded[2].tolist() == [True, False, True, True]


def test_resting_on_a_ledge_before_the_launch_is_not_landed(room):
    """danger_set: a body still animated (resting on the platform) is not dropped."""
    fps, frames = 24.0, 12
    t = np.arange(frames) / fps
    launch = 3  # first frame after a free step
    flight = np.clip(t - t[launch - 1], 0.0, None)
    # On the platform (the centre stands for the lowest point: 1 cm over the 3 m top) until
    # the launch, then thrown off its edge (5 cm away) at a camera below, at -4 m/s in Y.
    positions = np.zeros((frames, 1, 3))
    positions[:, 0, 1] = 4.05 - 4.0 * flight
    positions[:, 0, 2] = 3.01 - 0.5 * G * flight**2
    settings = step_settings.StepSettings(
        k=3.0, safety_radius=0.3, camera_speed=0.0, gravity=GRAVITY, ground_z=room,
        radii=np.array([0.1]), masses=np.ones(1), dt=1 / fps, mode="CONE",
    )  # fmt: skip
    cameras = np.tile([0.0, 2.33, 2.1], (frames, 1))  # where it is 0.43 s after the launch
    factors = dict(radius_factor=1.0, speed_factor=1.0)
    dropped = danger.danger_set(positions, cameras, settings, fps, 10, **factors)
    kept = danger.danger_set(positions, cameras, settings, fps, 10, **factors,
                              first_free=launch)  # fmt: skip
    assert not dropped[0] and kept[0]
