"""Random artists' shots (scripts/artist_shots.py) with the dodge's default settings: the
first seeds' draws, Explode's debris and cubes handed off or thrown by the artist's own
force field, each shot threatening the camera with at least 3 fragments the dodge could
steer clear. No hit by such a fragment and no near-clip intrusion after the dodge; every
exempted fragment is printed with its reason. The script runs 40 of them; where CamDodge
loses among those is in docs/RESULTS.md.
"""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))

# Each launch (Explode, a hand-off, a field) on each ground (floor, wall, platform, steps);
# 13 and 16: debris thrown from under 2 m, cubes pushed into the cubes on top of them
# (core.carry.carry_contacts: each had a steerable hit before); 77: a cube come to rest
# in the way of a low camera that dollies into it (core.resting: it hit before); 38: a low
# orthographic slab whose bottom edge the floor closes (its escape need is by an open side,
# core.nearclip.escape_acceleration: 2 near-clip intrusions before); 99 and 195: Voronoi
# pieces pushed at a third to a half of the cap down into their clump (carried from 0.3 of
# the cap, core.carry.CARRY_SHARE_OF_CAP: each had a steerable hit from 0.5); 257 and
# 263: debris the artist's field still speeds up when it is first predicted (its push
# folded into the prediction, core.effectors: 7 near-clip intrusions and 1 hit before).
SEEDS = (*range(12), 13, 16, 38, 77, 99, 195, 257, 263)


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


def test_live_mode_slides_debris_at_rest_out_of_a_dollying_camera_s_way(scene):
    """Seed 77 played in live mode: a cube comes to rest before a lens 33 cm up that then
    dollies into it. Live mode does not know the camera's keys; taking the camera on as it
    moves now (stages.controller.LIVE_REST_LOOKAHEAD_S) it slides the cube aside. Without
    that it hit (1 of the plain shot's 5)."""
    import artist_shots
    import numpy as np

    from camdodge_addon.blender import world
    from camdodge_addon.blender.shot import Shot
    from camdodge_addon.settings import DodgeOptions
    from camdodge_addon.stages.live import start_live, stop_live

    def played_hits(live):
        shot = artist_shots.draw(77, attempt=1)
        built, debris, _ = artist_shots.build(shot)
        world.free_bake(built)  # each frame below is simulated, not read from a cache
        controller = start_live(built) if live else None
        cache = built.rigidbody_world.point_cache
        positions = []
        for frame in range(cache.frame_start, cache.frame_end + 1):
            built.frame_set(frame)
            positions.append([np.array(o.matrix_world.translation) for o in debris])
        played = Shot.open(built, None, *world.cache_range(built), objects=debris)
        radius = DodgeOptions.from_group(built.camdodge.dodge).safety_radius
        hits, _ = played.track.hits(np.array(positions), played.radii, radius)
        if live:
            assert controller.failure is None and not controller.unactuated.any()
            assert stop_live(built)
        return int(hits.sum())

    assert played_hits(live=False) == 5
    assert played_hits(live=True) == 0
