"""Randomised shots (scripts/random_shots.py): camera pose, fps, gravity, object size (5 cm to
50 m), fragment count and camera speed drawn at random, each shot threatening the camera
with at least 3 fragments the dodge could steer clear. No exceptions, and no hit by any
fragment the dodge could physically have steered clear; every exempted fragment is printed
with its reason. scripts/bench_random_shots.py runs 20 or more.
"""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))

# The first five, and seed 8: a fragment riding in contact with a neighbour that took half
# of its push hit before core.carry.carry_contacts (scripts/bench_random_shots.py over 20:
# no steerable hit now).
SEEDS = (*range(5), 8)
# Where CamDodge loses among these shots. Strict: the day one passes, this list must shrink.
KNOWN_FAILURES = {}


@pytest.mark.parametrize(
    "seed",
    [
        pytest.param(s, marks=pytest.mark.xfail(strict=True, reason=KNOWN_FAILURES[s]))
        if s in KNOWN_FAILURES
        else s
        for s in SEEDS
    ],
)
def test_random_shot_dodges_every_steerable_fragment(scene, seed):
    import random_shots

    report = random_shots.run(seed)
    shot = report["shot"]
    print(
        f"shot {seed} (draw {shot['attempt']}, threatened per draw {report['tries']}): size "
        f"{shot['size']:.3g} m, {report['fragments']} fragments, {shot['fps']} fps, gravity "
        f"{shot['gravity']}, hits {report['hits_before']} -> {report['hits_after']}, "
        f"clearance {report['clearance_m']:.3g} m of {report['safety_radius']:.3g} m"
    )
    for name, reason in report["exempted"].items():
        print(f"  exempted {name}: {reason}")
    assert report["dodged_fragments"] == report["fragments"]
    assert report["threatened_steerable"] >= random_shots.MIN_THREATENED
    assert report["unsteered_hits"] == [], report
