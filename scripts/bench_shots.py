"""Every method on every shipped shot, at full size: effort by one rule, and the slack.

    python scripts/bench_shots.py [--out out/bench_shots] [--shots paper_cube,orbit_ico]

Runs scripts/evaluate.py once per shot in scenes/ (its own process, all methods) and writes
OUT/shots.json (shot -> method -> the numbers below) and OUT/shots.md (the tables):
hits, clip intrusions, effort and fragments touched in the air (the comparison's rule) and
over every push, and the clearance: the largest protected radius at which the shot still
has 0 hits, against the dodge's own safety radius (slack = clearance - safety radius; a
shot whose slack is near 0 passes on the line). For the paper's rows also the share of
its effort pushed at the floor of k / max(tau_C, floor). Not part of the test suite.
"""

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHOTS = ("paper_cube", "pillar_crane", "orbit_ico")
KEYS = (
    "hits",
    "clip_intrusions",
    "touched",
    "effort_dv",
    "touched_all",
    "effort_all_dv",
    "clearance_m",
    "slack_m",
    "floor_share",
    "repel_first_step_dv",
    "hits_by_radius",
)


def run_shot(name, out):
    path = out / f"{name}.json"
    began = time.perf_counter()
    done = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "evaluate.py"), "--scene", name]
        + ["--json", str(path), "--quiet"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    if done.returncode != 0:
        raise SystemExit(f"bench_shots.py: {name} failed:\n{done.stderr[-2000:]}")
    payload = json.loads(path.read_text())
    rows = {
        method: {k: metrics.get(k) for k in KEYS} for method, metrics in payload["methods"].items()
    }
    first = next(iter(payload["methods"].values()))
    return {
        "fragments": first["fragments"],
        "frames": first["frames"],
        "safety_radius": rows["camdodge"]["clearance_m"] - rows["camdodge"]["slack_m"],
        "seconds": time.perf_counter() - began,
        "methods": rows,
    }


def _number(value, digits=3):
    return "-" if value is None else f"{value:.{digits}g}"


def markdown(results):
    lines = []
    for name, shot in results.items():
        lines += [
            f"## {name}: {shot['fragments']} fragments, {shot['frames']} frames, "
            f"protected sphere {shot['safety_radius']:.3g} m",
            "",
            "| method | hits | clip | touched (air) | effort (air, m/s) | touched (all) | "
            "effort (all, m/s) | clearance (m) | slack (m) | at the floor |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for method, row in shot["methods"].items():
            floor = row["floor_share"]
            lines.append(
                f"| {method} | {row['hits']} | {row['clip_intrusions']} | {row['touched']} | "
                f"{_number(row['effort_dv'])} | {row['touched_all']} | "
                f"{_number(row['effort_all_dv'])} | {_number(row['clearance_m'])} | "
                f"{row['slack_m']:+.3f} | {'-' if floor is None else f'{100 * floor:.0f}%'} |"
            )
        lines.append("")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="bench_shots.py", description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=str(ROOT / "out" / "bench_shots"))
    parser.add_argument("--shots", default=",".join(SHOTS))
    options = parser.parse_args(argv)
    out = Path(options.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for name in [s.strip() for s in options.shots.split(",") if s.strip()]:
        results[name] = run_shot(name, out)
        print(f"bench_shots: {name} done ({results[name]['seconds']:.0f} s)", file=sys.stderr)
    (out / "shots.json").write_text(json.dumps(results, indent=2))
    (out / "shots.md").write_text(markdown(results))
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
