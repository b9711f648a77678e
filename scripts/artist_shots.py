"""Random artists' shots with the dodge's default settings: draw, build, dodge, judge.

    .venv/bin/python scripts/artist_shots.py [--shots 20] [--out out/bench/artist_shots.json]

``scripts/random_shots.py`` draws sizes, gravity and frame rates for CamDodge's own Explode
and scales the settings to each shot. These are the shots an artist brings instead, at a
human scale, dodged with the defaults as the button runs them:

- debris: CamDodge's Explode (GRID or VORONOI cells of a box), or cubes made with
  ``primitive_cube_add`` and Add Active, launched by an animated-to-dynamic hand-off or by
  the artist's own keyed force field;
- ground: a floor, plus maybe a low wall before the lens, a platform the debris sits on, or
  a flight of steps;
- camera: perspective (18-85 mm) or orthographic, at eye height or 25-40 cm over the floor,
  still or dollying in, maybe panning (up to 30 degrees) or rolled, and sometimes a second
  camera the timeline cuts to.

The debris is thrown at the camera, gravity's drop included. A draw counts only when its
plain bake sends at least ``MIN_THREATENED`` fragments the dodge could steer clear into the
protected sphere (``random_shots``'s rule, with the default cap and protected radius,
measured from the first step after the launch: the hand-off's last animated frame, the
field's last frame, the blast's second frame). Writes every shot's draw, hits before and
after, near-clip intrusions before and after, the steerable fragments still hitting and the
exempted ones with their reasons. Not part of the test suite.
"""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
for _path in (ROOT, ROOT / "scenes", ROOT / "scripts", ROOT / "tests"):
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

import random_shots  # noqa: E402
from artist_scenes import FPS, build, draw  # noqa: E402

MIN_THREATENED = 3
MAX_TRIES = 8


def _flight(scene, debris):
    """(positions (F,N,3), radii (N,), the shot's camera track) of the baked cache."""
    from camdodge_addon.blender import world
    from camdodge_addon.blender.shot import Shot
    from camdodge_addon.blender.states import read_states

    shot = Shot.open(scene, None, *world.cache_range(scene), objects=debris)
    return read_states(shot)[0], shot.radii, shot.track


def threat(positions, radii, track, first_index, settings):
    """(hit (N,), steerable (N,), {index: reason}) of a plain flight (random_shots' rule)
    against the camera active at each frame."""
    hit, first = track.hits(positions, radii, settings.safety_radius)
    if track.active is None:
        lens = track.positions[first_index]
    else:
        lens = track.stacked_positions()[track.active[first_index], first_index]
    steerable, exempt = random_shots.exemptions(
        hit, first, positions[first_index] - lens, radii, settings.safety_radius,
        settings.cap, FPS, first_index,
    )  # fmt: skip
    return hit, steerable, exempt


def run(seed):
    """Draw until the shot threatens, dodge it with the defaults, judge it (a dict)."""
    from camdodge_addon import api
    from camdodge_addon.settings import DodgeOptions

    tries = []
    for attempt in range(MAX_TRIES):
        shot = draw(seed, attempt)
        scene, debris, first_index = build(shot)
        # judged with the settings the dodge below reads: the new scene's (the defaults)
        settings = DodgeOptions.from_group(scene.camdodge.dodge)
        positions, radii, track = _flight(scene, debris)
        hit, steerable, exempt = threat(positions, radii, track, first_index, settings)
        tries.append(int((hit & steerable).sum()))
        if tries[-1] >= MIN_THREATENED:
            break
    else:
        return {"shot": {"seed": seed}, "tries": tries, "error": "no draw threatened enough"}
    clip_before = int(track.clip_intrusions(positions, radii)[0].sum())
    began = time.perf_counter()
    result = api.dodge(scene, progress=False)
    seconds = time.perf_counter() - began
    steered, radii, track = _flight(scene, debris)
    after, _ = track.hits(steered, radii, settings.safety_radius)
    clip_after = track.clip_intrusions(steered, radii)[0]
    return {
        "shot": shot,
        "tries": tries,
        "fragments": len(debris),
        "hits_before": int(hit.sum()),
        "threatened_steerable": int((hit & steerable).sum()),
        "hits_after": int(after.sum()),
        "steerable_hits_after": [debris[i].name for i in np.flatnonzero(after & steerable)],
        "exempted": {debris[i].name: reason for i, reason in exempt.items()},
        "exempted_hits_after": int((after & ~steerable).sum()),
        "clip_before": clip_before,
        "clip_after": int(clip_after.sum()),
        "dodge_hits_after": result.hits_after,
        "unavoided_reasons": result.unavoided_reasons,
        "warnings": result.warnings,
        "reruns": result.reruns,
        "touched": result.touched,
        "effort_dv": result.effort_dv,
        "dodge_seconds": seconds,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(prog="artist_shots.py", description=__doc__.splitlines()[0])
    parser.add_argument("--shots", type=int, default=20)
    parser.add_argument("--first", type=int, default=0, help="first seed")
    parser.add_argument("--out", default=str(ROOT / "out" / "bench" / "artist_shots.json"))
    options = parser.parse_args(argv)
    import shotlib

    shotlib.ensure_registered()
    shots = []
    for seed in range(options.first, options.first + options.shots):
        with shotlib.blender_stdout_silenced():
            report = run(seed)
        shots.append(report)
        brief = {k: report.get(k) for k in ("tries", "fragments", "hits_before",
                 "threatened_steerable", "hits_after", "steerable_hits_after",
                 "exempted_hits_after", "clip_before", "clip_after", "error")}  # fmt: skip
        shot = report["shot"]
        what = " ".join(str(shot.get(k)) for k in ("launch", "ground", "ortho_scale", "cut_frame"))
        print(f"seed {seed} ({what}): {json.dumps(brief)}", flush=True)
    out = Path(options.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(shots, indent=2))
    failed = sum(len(s.get("steerable_hits_after", [])) for s in shots)
    clipped = sum(s.get("clip_after", 0) for s in shots)
    print(f"{len(shots)} shots: {failed} steerable fragment(s) still hit, {clipped} clip "
          f"intrusion(s) after -> {out}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
