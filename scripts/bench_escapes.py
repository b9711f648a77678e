"""Both escapes side by side on the shipped shots, at full size, through the shot CLI.

    python scripts/bench_escapes.py [--out out/bench_escapes] [--shots paper_cube,orbit_ico]
                                    [-- extra shot.py flags for every run]

Runs scripts/shot.py once per shot and escape (LEAST_PUSH, the default, and the paper's
NEAREST_EDGE; each in its own process, everything else at its defaults) and writes
OUT/escapes.json (shot -> escape -> the numbers below) and OUT/escapes.md (the table):
hits and near-clip intrusions before and after, fragments pushed and the velocity added in
the air, each pushed fragment's peak added acceleration (median and largest), the share
leaving by the edge nearest to it, the exits per edge, the direction changes and the
fragments pushed past the cap (cap_policy NEVER_HIT). Not part of the test suite.
"""

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHOTS = ("paper_cube", "pillar_crane", "orbit_ico")
ESCAPES = ("LEAST_PUSH", "NEAREST_EDGE")
G = 9.80665


def run(name, escape, out, extra):
    folder = out / f"{name}_{escape.lower()}"
    began = time.perf_counter()
    done = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "shot.py"), "--scene", name, "--escape", escape]
        + ["--out", str(folder), "--quiet", *extra],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    if done.returncode != 0:
        raise SystemExit(f"bench_escapes.py: {name} {escape} failed:\n{done.stderr[-2000:]}")
    m = json.loads((folder / "metrics.json").read_text())
    exits = m["steered_exits"]
    return {
        "hits": f"{m['hits_before']} -> {m['hits']}",
        "clip": f"{m['clip_intrusions_before']} -> {m['clip_intrusions']}",
        "pushed": m["touched"],
        "added_mps": round(m["effort_dv"], 1),
        "peak_median_g": _g(m["peak_accel_median_mps2"]),
        "peak_max_g": _g(m["peak_accel_max_mps2"]),
        "nearest_edge_share": m["nearest_edge_share"],
        "exits": {k: exits[k] for k in ("right", "left", "top", "bottom") if exits[k]},
        "direction_changes": m["escape_changes"],
        "rescued": len(m["rescued"]),
        "rescued_peak_mps2": m["rescued"][0]["peak_mps2"] if m["rescued"] else None,
        "seconds": round(time.perf_counter() - began, 1),
    }


def _g(value):
    return None if value is None else round(value / G, 3)


def markdown(results):
    lines = [
        "| shot | escape | hits | near-clip | pushed | added velocity (m/s) | peak accel. "
        "median / max (g) | nearest-edge share | exits | direction changes | past the cap |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, rows in results.items():
        for escape, r in rows.items():
            share = r["nearest_edge_share"]
            exits = ", ".join(f"{v} {k}" for k, v in r["exits"].items()) or "-"
            lines.append(
                f"| {name} | {escape} | {r['hits']} | {r['clip']} | {r['pushed']} | "
                f"{r['added_mps']} | {r['peak_median_g']} / {r['peak_max_g']} | "
                f"{'-' if share is None else f'{100 * share:.0f}%'} | {exits} | "
                f"{r['direction_changes']} | {r['rescued']} |"
            )
    return "\n".join(lines) + "\n"


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    extra = argv[argv.index("--") + 1 :] if "--" in argv else []
    argv = argv[: argv.index("--")] if "--" in argv else argv
    parser = argparse.ArgumentParser(prog="bench_escapes.py", description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=str(ROOT / "out" / "bench_escapes"))
    parser.add_argument("--shots", default=",".join(SHOTS))
    options = parser.parse_args(argv)
    out = Path(options.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for name in [s.strip() for s in options.shots.split(",") if s.strip()]:
        results[name] = {escape: run(name, escape, out, extra) for escape in ESCAPES}
        print(f"bench_escapes: {name} done", file=sys.stderr)
    (out / "escapes.json").write_text(json.dumps(results, indent=2))
    (out / "escapes.md").write_text(markdown(results))
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
