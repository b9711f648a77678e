"""Live mode's controller, per frame, over several fresh processes.

    .venv/bin/python scripts/bench_live.py [--grid 16] [--runs 5] [--frames 24]

The paper's shot fractured as a GRID of n^3 boxes (16: 4,096 fragments) and exploded; each
run is a new Python process that starts live mode, steps the first ``--frames`` frames and
reports the median Python milliseconds of its controller per stepped frame (the figure of
``bench_pipeline.py``'s live stage). One process says little on a shared machine: the same
code measured 3.9 to 7.5 ms at 4,096 in one morning's processes, the CPU time equal to the
wall time in each. Writes out/bench/live_<fragments>.json with every run. Not part of the
test suite.
"""

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def one_run(grid, frames):
    """In this process: the shot, live mode over ``frames`` frames; prints its figures."""
    sys.path[:0] = [str(ROOT), str(ROOT / "scenes"), str(ROOT / "scripts")]
    import bench_pipeline
    import bpy
    import paper_cube

    import camdodge_addon
    from camdodge_addon import api

    camdodge_addon.register()
    try:
        bpy.ops.wm.read_homefile(use_empty=True)
        cube = paper_cube.build(bpy.context)
        scene = bpy.context.scene
        scene.frame_end = 72
        fragments = api.fracture(cube, method="GRID", grid=grid, progress=False)
        api.explode(fragments, scene=scene, frame_end=72, **paper_cube.SHOT["explosion"])
        live = bench_pipeline._live_mode(scene, frames)
        print(json.dumps({"fragments": len(fragments), **live}), flush=True)
    finally:
        camdodge_addon.unregister()  # (4.2 crashes at exit with the add-on registered)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=16, help="grid n (n^3 fragments)")
    parser.add_argument("--runs", type=int, default=5, help="fresh processes")
    parser.add_argument("--frames", type=int, default=24)
    parser.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        one_run(args.grid, args.frames)
        return 0
    runs = []
    for number in range(args.runs):
        done = subprocess.run(
            [sys.executable, __file__, "--one", "--grid", str(args.grid),
             "--frames", str(args.frames)],
            capture_output=True, text=True, check=True,
        )  # fmt: skip
        runs.append(json.loads(done.stdout.strip().splitlines()[-1]))
        print(f"run {number + 1}: {runs[-1]['controller_ms']:.2f} ms", flush=True)
    figures = sorted(r["controller_ms"] for r in runs)
    report = {
        "fragments": runs[0]["fragments"],
        "frames": args.frames,
        "controller_ms_per_run": [r["controller_ms"] for r in runs],
        "median_of_runs_ms": figures[len(figures) // 2],
        "runs_at_most_5_ms": sum(f <= 5.0 for f in figures),
        "runs": runs,
    }
    out = ROOT / "out" / "bench" / f"live_{report['fragments']}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2))
    print(
        f"{report['fragments']} fragments: {', '.join(f'{f:.2f}' for f in figures)} ms; "
        f"median {report['median_of_runs_ms']:.2f} ms, {report['runs_at_most_5_ms']} of "
        f"{len(figures)} runs at most 5 ms -> {out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
