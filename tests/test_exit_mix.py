"""core.exit_mix and core.escape.shared_edges: the exit mix (``exit_shares``) on a small shot
flown by one ControlStep, measured as the baked shot's metrics measure it, and its assignment
against a brute-force search."""

import itertools

import numpy as np
import pytest

from camdodge_addon.core.camera import CameraModel, frame_geometry
from camdodge_addon.core.control import ControlStep
from camdodge_addon.core.escape import checked_exit_shares, shared_edges
from camdodge_addon.core.metrics import camera_hits, exit_edges
from camdodge_addon.core.step_settings import StepSettings

# Camera at the origin looking along world +Y: right = +X, up = +Z (a 16:9 frame).
LOOK_ALONG_Y = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)
GRAVITY = np.array([0.0, 0.0, -9.81])
PROTECTED = 0.3
FRAGMENT = 0.05


def _fly(shares, count=27, frames=48):
    """``count`` fragments lobbed at the lens from near the view axis (unsteered, most would
    hit it; the least push sends them all out by the top or the bottom), 3 m away, steered by
    one ControlStep for ``frames`` frames: (positions (F,N,3), pushed (N,) bool, the
    ControlStep, the velocity added (m/s))."""
    dt = 1.0 / 24.0
    rng = np.random.default_rng(1)
    p = np.column_stack((rng.uniform(-0.15, 0.15, count), np.full(count, 3.0),
                         rng.uniform(0.0, 0.25, count)))  # fmt: skip
    v = np.column_stack((rng.uniform(-0.2, 0.2, count), np.full(count, -5.0),
                         np.full(count, 2.4)))  # fmt: skip
    settings = StepSettings(
        k=3.0, safety_radius=PROTECTED + 0.1, camera_speed=0.0, gravity=GRAVITY,
        ground_z=-1.5, radii=np.full(count, FRAGMENT), masses=np.ones(count), dt=dt,
        cap=60.0, exit_shares=shares, protected_radius=PROTECTED,
    )  # fmt: skip
    step = ControlStep(settings, count)
    camera = CameraModel(matrix_world=LOOK_ALONG_Y, resolution_x=1920, resolution_y=1080)
    track, pushed, added = [p], np.zeros(count, dtype=bool), 0.0
    for _ in range(frames):
        candidate, tau = step.candidates(p, v, np.zeros(3), 2.0, camera=camera)
        accel = step.push(p, v, candidate, tau, camera)
        pushed |= np.linalg.norm(accel, axis=1) > 0.0
        added += float(np.linalg.norm(accel, axis=1).sum()) * dt
        total = GRAVITY + accel
        p, v = p + v * dt + 0.5 * total * dt * dt, v + total * dt
        track.append(p)
    return np.array(track), pushed, step, added, camera


def _measured(positions, pushed, camera):
    """The exit code of each fragment and the shares of the steered ones leaving by an edge
    (right, left, top, bottom), as ``core.metrics`` measures a baked shot; and its hits."""
    frames = len(positions)
    matrices = np.broadcast_to(camera.matrix_world, (frames, 4, 4))
    start = np.zeros(len(pushed), dtype=int)
    code, _ = exit_edges(positions, matrices, frame_geometry([camera] * frames), pushed, start,
                         start)  # fmt: skip
    counts = np.bincount(code[pushed & (code >= 0) & (code < 4)], minlength=4)
    hit, _ = camera_hits(positions, np.full(len(pushed), FRAGMENT), np.zeros((frames, 3)),
                         PROTECTED)  # fmt: skip
    return code, counts / counts.sum(), int(hit.sum())


def test_an_exit_mix_sends_the_debris_out_by_the_edges_asked():
    """27 fragments the least push sends out by the top and the bottom only, none hitting;
    asked 40/40/20/0, the steered ones leave by each edge within 0.1 of its share (measured
    as a baked shot is), still none hitting, at more push than the least. The mix's own
    record of each member's exit is what the metric finds (the known answer)."""
    asked = checked_exit_shares((0.4, 0.4, 0.2, 0.0))
    alone = _fly(None)
    code, shares, hits = _measured(alone[0], alone[1], alone[4])
    assert alone[2].escape.mix is None
    assert hits == 0 and shares[0] == shares[1] == 0.0  # top and bottom only
    positions, pushed, step, added, camera = _fly((0.4, 0.4, 0.2, 0.0))
    code, shares, hits = _measured(positions, pushed, camera)
    assert hits == 0
    assert np.abs(shares - asked).max() <= 0.1, shares
    assert added > alone[3]
    mix = step.escape.mix
    members = mix.edge >= 0
    assert (members == pushed).all()  # every steered fragment counts, and only those
    assert (mix.exited[members] == code[members]).all()


def test_an_exit_mix_asking_one_edge_per_side_gets_them_evenly():
    """Asked a quarter per edge, 27 fragments: each edge within 0.1 of a quarter, none hits."""
    positions, pushed, _, _, camera = _fly((1.0, 1.0, 1.0, 1.0))
    _, shares, hits = _measured(positions, pushed, camera)
    assert hits == 0 and np.abs(shares - 0.25).max() <= 0.1, shares


def _distance(edges, assigned, shares):
    counts = np.asarray(assigned) + np.bincount(edges, minlength=4)
    return float(((counts - shares * counts.sum()) ** 2).sum())


@pytest.mark.parametrize("seed", range(12))
def test_shared_edges_end_nearest_the_shares_the_allowed_edges_permit(seed):
    """Against every assignment of 6 candidates to their allowed edges: the counts of all
    (already assigned and new) end as near the shares as any assignment's (squared
    distance), new candidates or placed ones re-balanced from their edges (``start``); a
    placed candidate whose edge is still allowed and gains nothing keeps it."""
    rng = np.random.default_rng(seed)
    costs = rng.uniform(0.1, 5.0, (6, 4))
    allowed = rng.random((6, 4)) < 0.45
    allowed[np.arange(6), rng.integers(0, 4, 6)] = True
    shares = checked_exit_shares(rng.choice([0.0, 1.0, 2.0], 4) + (0, 0, 0, 0.5))
    assigned = rng.integers(0, 3, 4)
    choices = [np.flatnonzero(row) for row in allowed]
    best = min(_distance(np.array(c), assigned, shares) for c in itertools.product(*choices))
    edges = shared_edges(costs, allowed, shares, assigned)
    assert allowed[np.arange(6), edges].all()
    assert _distance(edges, assigned, shares) == pytest.approx(best)
    start = np.array([rng.choice(c) for c in choices])
    moved = shared_edges(costs, allowed, shares, assigned, start=start)
    assert allowed[np.arange(6), moved].all()
    assert _distance(moved, assigned, shares) == pytest.approx(best)
    if _distance(start, assigned, shares) == pytest.approx(best):
        assert (moved == start).all()


def test_the_paper_shot_at_test_size_leaves_by_the_edges_asked(scene):
    """The paper's shot with 125 fragments in Blender (Bullet's collisions, the motors):
    asked 40/40/20/0, the dodge's result and ``evaluate`` report the shares asked and the
    same achieved ones, each within 0.1 of its share, with 0 hits and 0 near-clip
    intrusions; the least push alone leaves mostly by the top and the bottom."""
    from helpers_scene import build_paper_shot

    from camdodge_addon import api as cd

    scene, _ = build_paper_shot(count=125, frame_end=48)
    import paper_cube  # (scenes/, on the path once the shot is built)

    asked = (0.4, 0.4, 0.2, 0.0)
    result = cd.dodge(scene, exit_shares=asked, **paper_cube.SHOT["dodge"])
    assert result.hits_before > 0 and result.hits_after == 0 and result.clip_after == 0
    assert result.exit_shares_asked == pytest.approx(asked)
    achieved = np.array(result.exit_shares_achieved)
    assert np.abs(achieved - asked).max() <= 0.1, achieved
    metrics = cd.evaluate(scene, exit_shares=asked)
    assert metrics["hits"] == 0 and metrics["clip_intrusions"] == 0
    assert metrics["exit_shares_asked"] == result.exit_shares_asked
    assert metrics["exit_shares_achieved"] == result.exit_shares_achieved
    alone = cd.dodge(scene, **paper_cube.SHOT["dodge"])
    assert alone.hits_after == 0 and alone.exit_shares_asked is None
    shares = np.array(alone.exit_shares_achieved)
    assert shares[2] + shares[3] > 0.5 and np.abs(shares - asked).max() > 0.1
