"""core.escape and core.least_push: the least-push escape against brute force, its choice,
its memory, and a control step's pushes with it and with the paper's nearest edge."""

import numpy as np
import pytest

from camdodge_addon.core.camera import CameraModel
from camdodge_addon.core.control import ControlStep
from camdodge_addon.core.escape import (
    RESCUE_CEILING_MPS2,
    EscapeMemory,
    escape_costs,
    least_push_edges,
)
from camdodge_addon.core.prospect import collision_prospect
from camdodge_addon.core.step_settings import StepSettings

# Camera at the origin looking along world +Y: right = +X, up = +Z (a 16:9 frame).
LOOK_ALONG_Y = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)
EDGE_AXES = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 0, 1.0], [0, 0, -1.0]])  # R, L, T, B
GRAVITY = np.array([0.0, 0.0, -9.81])
GROUND_Z = -1.5
RADIUS = 0.45  # protected sphere plus the fragment


def _prospect(positions, gravity, camera_speed):
    """``escape_costs``'s prediction: the reach cone's prospect, as the controller's."""

    def enters(rows, velocities):
        found, _ = collision_prospect(
            positions[rows], velocities, np.zeros(3), camera_speed=camera_speed,
            gravity=gravity, ground_z=GROUND_Z, safety_radius=RADIUS, mode="CONE", horizon=3.0,
        )  # fmt: skip
        return found

    return enters


def _brute_cost(position, velocity, direction, gravity, camera_speed, step=0.01):
    """The least added velocity along ``direction`` (to ``step``) whose arc, sampled every
    2 ms until its centre reaches the ground, stays out of the reach cone: a scan
    of every velocity, independent of the prospect's quartic."""
    t = np.linspace(0.0, 3.0, 1501)[None, :, None]
    added = np.arange(0.0, 6.0, step)
    arcs = position + (velocity + added[:, None] * direction)[:, None, :] * t + 0.5 * gravity * t**2
    landed = np.cumsum(arcs[..., 2] <= GROUND_Z, axis=1) > 0
    inside = np.linalg.norm(arcs, axis=2) <= camera_speed * t[..., 0] + RADIUS
    clear = ~(inside & ~landed).any(axis=1)
    return added[np.argmax(clear)] if clear.any() else np.inf


# (position, velocity, gravity, camera speed): lobbed at the lens from in front, slightly
# above the view axis (its nearest edge is the top one); coming in low and falling; and
# flying straight, without gravity, just under and right of the axis.
CASES = (
    ((0.05, 2.5, 0.15), (0.0, -4.0, 1.0), GRAVITY, 1.0),
    ((-0.2, 3.0, 0.25), (0.05, -5.0, 1.6), GRAVITY, 0.5),
    ((0.1, 2.0, -0.1), (0.0, -3.0, 0.0), np.zeros(3), 0.0),
)


@pytest.mark.parametrize("case", CASES)
def test_escape_costs_match_a_brute_force_search(case):
    """Each edge's cost is the least velocity that clears the cone (a scan of velocities
    against a finely sampled arc, to 0.01 m/s); the least push picks the cheapest, within
    sqrt(2) of the best of a brute-force search over 36 directions in the image plane."""
    position, velocity, gravity, speed = (np.asarray(x, dtype=float) for x in case)
    positions, velocities = position[None], velocity[None]
    assert _prospect(positions, gravity, speed)(np.array([0]), velocities)[0]  # a candidate
    costs = escape_costs(_prospect(positions, gravity, speed), velocities, EDGE_AXES)[0]
    brute = np.array([_brute_cost(position, velocity, d, gravity, speed) for d in EDGE_AXES])
    np.testing.assert_allclose(costs, brute, atol=0.012, rtol=0.01)
    chosen, over = least_push_edges(costs[None], None, np.array([60.0]), np.zeros((1, 4), bool),
                                    np.ones(4))  # fmt: skip
    assert chosen[0] == np.argmin(brute) and not over[0]
    angles = np.radians(np.arange(0, 360, 10))
    directions = np.stack((np.cos(angles), np.zeros_like(angles), np.sin(angles)), axis=1)
    around = [_brute_cost(position, velocity, d, gravity, speed, 0.02) for d in directions]
    # the four edges are among the directions; a slanted push is at most sqrt(2) cheaper
    assert min(around) - 0.03 <= costs[chosen[0]] <= np.sqrt(2.0) * min(around) + 0.03


def test_escape_costs_inside_already_and_out_of_reach_are_inf():
    """Inside the sphere now no added velocity clears it; a candidate is costed per edge."""
    positions = np.array([[0.0, 0.2, 0.0], [0.0, 3.0, 0.0]])
    velocities = np.array([[0.0, -1.0, 0.0], [0.0, -3.0, 0.0]])
    costs = escape_costs(_prospect(positions, np.zeros(3), 0.0), velocities, EDGE_AXES)
    assert np.isinf(costs[0]).all()
    assert np.isfinite(costs[1]).all() and (costs[1] > 0).all()
    np.testing.assert_allclose(costs[1], costs[1, 0], rtol=0.01)  # symmetric head-on


def test_least_push_edges_prefers_what_clears_within_the_cap():
    costs = np.array([[2.0, 1.0, 0.5, 3.0]] * 4)
    needs = np.array([[10, 20, 90, 5], [10, 20, 30, 5], [70, 80, 90, 65], [70, 80, 90, 65.0]])
    closed = np.zeros((4, 4), bool)
    closed[3, 3] = True
    edges, over = least_push_edges(costs, needs, np.full(4, 60.0), closed, np.ones(4))
    # top is cheapest but past the cap: left; within: top; none within: least need (bottom),
    # and with the bottom closed the least open need (right)
    assert edges.tolist() == [1, 2, 3, 0]
    assert over.tolist() == [False, False, True, True]
    # weights divide the cost (0: never); a cost nothing clears falls back on the least need
    weighted, _ = least_push_edges(costs[:1], needs[:1], [60.0], closed[:1], (1, 0.1, 1, 1))
    assert weighted[0] == 0
    lost, _ = least_push_edges(np.full((1, 4), np.inf), needs[1:2], [60.0], closed[:1],
                               np.ones(4))  # fmt: skip
    assert lost[0] == 3


def test_escape_memory_keeps_an_edge_that_still_clears_and_counts_changes():
    memory = EscapeMemory(3)
    idx = np.arange(3)
    closed = np.zeros((3, 4), bool)
    limit = np.full(3, 60.0)
    assert not memory.kept(idx, np.zeros((3, 4)), limit, closed).any()  # never pushed
    memory.note(idx, [0, 2, 3])
    needs = np.array([[10, 5, 5, 5], [5, 5, 70, 5], [70, 90, 90, 80.0]])
    closed[0, 0] = False
    kept = memory.kept(idx, needs, limit, closed)
    # within the cap: kept; past it with another within: dropped; all past it but within
    # 1.25 x the least need: kept
    assert kept.tolist() == [True, False, True]
    closed[0, 0] = True  # the floor now in the way of the right edge
    assert not memory.kept(idx, needs, limit, closed)[0]
    memory.note(idx, [1, 1, 3])
    assert memory.changes.tolist() == [1, 1, 0] and memory.total_changes == 2


def _fly(escape, cap=60.0, cap_policy="NEVER_HIT", position=(0.05, 2.5, 0.15),
         velocity=(0.0, -4.0, 1.0), frames=48):  # fmt: skip
    """One fragment steered by a ControlStep for ``frames`` steps of 1/24 s (the push, then
    gravity, integrated exactly over each step): (closest distance to the lens, added
    velocity, edges pushed through, the step)."""
    dt = 1.0 / 24.0
    settings = StepSettings(
        k=3.0, safety_radius=0.4, camera_speed=1.0, gravity=GRAVITY, ground_z=GROUND_Z,
        radii=np.array([0.05]), masses=np.array([1.0]), dt=dt, cap=cap, escape=escape,
        cap_policy=cap_policy, protected_radius=0.3,
    )  # fmt: skip
    step = ControlStep(settings, 1)
    camera = CameraModel(matrix_world=LOOK_ALONG_Y, resolution_x=1920, resolution_y=1080)
    p, v = np.array([position], dtype=float), np.array([velocity], dtype=float)
    closest, added, edges = np.inf, 0.0, []
    for _ in range(frames):
        candidate, tau = step.candidates(p, v, np.zeros(3), 2.0, camera=camera)
        accel = step.push(p, v, candidate, tau, camera)
        if candidate[0]:
            edges.append(int(step.escape.memory.edge[0]))
        added += float(np.linalg.norm(accel[0])) * dt
        total = GRAVITY + accel
        for t in np.linspace(0.0, dt, 9)[1:]:
            closest = min(closest, float(np.linalg.norm(p + v * t + 0.5 * total * t * t)))
        p, v = p + v * dt + 0.5 * total * dt * dt, v + total * dt
        if p[0, 2] < GROUND_Z:
            break
    return closest, added, edges, step


def test_the_least_push_steers_aside_for_less_than_the_nearest_edge_lift():
    """Lobbed at the lens just above the view axis of a 16:9 frame: the paper's rule lifts
    it over the top; the least push sends it out by the edge its prediction finds
    cheapest, with one edge all along and less added velocity; both clear the sphere."""
    near_closest, near_added, near_edges, _ = _fly("NEAREST_EDGE")
    least_closest, least_added, least_edges, step = _fly("LEAST_PUSH")
    assert set(near_edges) == {2}  # top
    assert len(set(least_edges)) == 1 and least_edges[0] != 2
    assert step.escape.memory.total_changes == 0
    assert near_closest > 0.4 and least_closest > 0.4
    assert least_added < 0.6 * near_added
    costs = escape_costs(
        _prospect(np.array([[0.05, 2.5, 0.15]]), GRAVITY, 1.0), np.array([[0.0, -4.0, 1.0]]),
        EDGE_AXES,
    )[0]  # fmt: skip
    assert least_edges[0] == np.argmin(costs)


def test_past_the_cap_only_when_nothing_within_it_clears_up_to_the_ceiling():
    """Thrown hard at the lens from close by: a 10 m/s^2 cap cannot clear it by any edge.
    STRICT keeps the cap and it hits; NEVER_HIT pushes past it (reported as rescued, below
    the 50 g ceiling) and it clears."""
    fast = dict(position=(0.02, 1.2, 0.02), velocity=(0.0, -6.0, 0.3), cap=10.0)
    strict_closest, _, _, strict = _fly("LEAST_PUSH", cap_policy="STRICT", **fast)
    rescued_closest, _, _, rescued = _fly("LEAST_PUSH", **fast)
    assert strict_closest < 0.3 < rescued_closest
    assert RESCUE_CEILING_MPS2 == pytest.approx(490.3325)
    # the last step pushed is past the cap no more, but the rescue was noted while it was
    _, _, _, step = _fly("LEAST_PUSH", frames=3, **fast)
    assert step.rescued[0] and 10.0 < step.rescue_accel[0] <= RESCUE_CEILING_MPS2


def test_shared_edges_meet_the_quotas_at_the_least_added_cost():
    """Ten new candidates, all cheapest to the right, asked 40/40/20/0 with two already
    out by the left: quotas 5 right, 3 left, 2 top (the counts of all twelve nearest the
    shares); those moved off the right are the ones it costs least to move, and an edge
    a candidate may not take is never given to it."""
    from camdodge_addon.core.escape import checked_exit_shares, shared_edges

    base = np.array([1.0, 2.0, 3.0, 4.0])
    extra = np.linspace(0.0, 0.9, 10)[:, None] * np.array([0.0, 1.0, 1.0, 1.0])
    costs = base + extra  # the later rows lose more by moving
    allowed = np.ones((10, 4), bool)
    allowed[0, 1:] = False  # row 0 may only go right
    shares = checked_exit_shares((0.4, 0.4, 0.2, 0.0))
    edges = shared_edges(costs, allowed, shares, np.array([0, 2, 0, 0]))
    assert np.bincount(edges, minlength=4).tolist() == [5, 3, 2, 0]
    assert edges[0] == 0
    moved = np.flatnonzero(edges != 0)
    assert moved.tolist() == [1, 2, 3, 4, 5]  # the cheapest five to move
    assert checked_exit_shares((0, 0, 0, 0)) is None
    with pytest.raises(ValueError, match="exit_shares"):
        checked_exit_shares((1, 0, -1, 0))


def test_predicted_exits_name_the_face_crossed_first():
    """Sideways out by the right, dropping out by the bottom, lobbed out by the top, at
    the lens inside the frame by the near clip, and one that lands in the frame: none. A
    camera dollying in past a fragment hanging just left of the axis sees it leave left."""
    from camdodge_addon.core.exits import EXIT_NEAR, EXIT_NONE, predicted_exits

    camera = CameraModel(matrix_world=LOOK_ALONG_Y, resolution_x=1920, resolution_y=1080)
    points = np.array([[0.0, 4.0, 0.0]] * 4 + [[0.0, 4.0, -0.5]])
    velocities = np.array(
        [[4.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 6.0], [0.0, -8.0, 0.0], [0.0, 0.0, 0.0]]
    )
    until = np.array([2.0, 2.0, 2.0, 2.0, 0.1])
    edges, when = predicted_exits(points, velocities, GRAVITY, camera, until)
    assert edges.tolist() == [0, 3, 2, 3, EXIT_NONE]  # (the lens' one drops out first)
    assert np.isfinite(when[:4]).all() and np.isinf(when[4])
    # the frame's half width at 4 m: 4 m x 18 mm / 50 mm (a 50 mm lens, 36 mm sensor)
    assert when[0] == pytest.approx(4.0 * 18.0 / 50.0 / 4.0, abs=2.0 / 47)
    near, _ = predicted_exits(points[3:4], velocities[3:4], np.zeros(3), camera, [2.0])
    assert near.tolist() == [EXIT_NEAR]
    still = np.array([[-0.05, 3.0, 0.0]])
    track = (np.array([0.0, 4.0]), np.array([[0.0, 0.0, 0.0], [0.0, 4.0, 0.0]]))
    moving, _ = predicted_exits(still, np.zeros((1, 3)), np.zeros(3), camera, [4.0], track=track)
    assert moving.tolist() == [1]
