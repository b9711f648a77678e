"""Random artists' shots (scripts/artist_shots.py) with the dodge's default settings: the
first seeds' draws, Explode's debris and cubes handed off or thrown by the artist's own
force field, each shot threatening the camera with at least 3 fragments the dodge could
steer clear. No hit by such a fragment and no near-clip intrusion after the dodge; every
exempted fragment is printed with its reason. The script runs 40 of them; where CamDodge
loses among those is in the README (Results).
"""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))

# Each launch (Explode, a hand-off, a field) on each ground (floor, wall, platform, steps);
# 13 and 16: debris thrown from under 2 m, cubes pushed into the cubes on top of them
# (core.control.carry_contacts: each had a steerable hit before); 77: a cube come to rest
# in the way of a low camera that dollies into it (core.resting: it hit before).
SEEDS = (*range(12), 13, 16, 77)


@pytest.mark.parametrize("seed", SEEDS)
def test_an_artists_shot_is_dodged_with_the_defaults(scene, seed):
    import artist_shots

    report = artist_shots.run(seed)
    shot = report["shot"]
    print(
        f"artist shot {seed} ({shot['launch']}, {shot['ground']}, draw {shot['attempt']}): "
        f"{report['fragments']} fragments, hits {report['hits_before']} -> "
        f"{report['hits_after']}, clip {report['clip_before']} -> {report['clip_after']}"
    )
    for name, reason in report["exempted"].items():
        print(f"  exempted {name}: {reason}")
    assert report["threatened_steerable"] >= artist_shots.MIN_THREATENED
    assert report["steerable_hits_after"] == [], report
    assert report["clip_after"] == 0, report
