"""Live mode's controller, per frame, over several fresh processes, under each allocator.

    .venv/bin/python scripts/bench_live.py [--grid 16] [--runs 5] [--frames 24]
                                           [--allocator both|glibc|jemalloc] [--out F]

The paper's shot fractured as a GRID of n^3 boxes (16: 4,096 fragments) and exploded; each
run is a new Python process that starts live mode, steps the first ``--frames`` frames and
reports the median Python milliseconds of its controller per stepped frame (the figure of
``bench_pipeline.py``'s live stage), the same without the frame's first sizeable
allocation (a 16 KB ``np.empty`` timed apart before the handler: glibc's stall, below),
and each of its parts: reading the fragments, predicting, steering, keying the motors and
the rest. One process says little on a shared machine: the same code measured 3.9 to 7.5
ms at 4,096 in one morning's processes, the CPU time equal to the wall time in each.

Allocators: Blender's own Linux builds link jemalloc (CMake's ``WITH_MEM_JEMALLOC``, on by
default there); the bpy module is built without it (``bpy_module.cmake``: jemalloc does not
work with ``dlopen()`` of a Python module), so the wheel these benchmarks run on allocates
with glibc's malloc. Under glibc the frame handler's first allocations after Bullet's step
stall for 1-4 ms in about a third of the frames (the thread's own CPU time: no page fault,
no context switch, no garbage collection; malloc sorting the chunks the step freed), which
jemalloc does not do. ``both`` (the default) alternates the two, one process each in turn,
jemalloc through ``LD_PRELOAD`` where the system has it (Debian: ``apt-get install
libjemalloc2``; without it only glibc is measured). Writes out/bench/live_<fragments>.json
(or ``--out``) with every run. Not part of the test suite (tests/test_benchmarks.py runs it
at 8 fragments).
"""

import argparse
import ctypes.util
import json
import os
import subprocess
import sys
from pathlib import Path

from bench_stats import median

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
        report = {"fragments": len(fragments), "allocator": _allocator_in_use(), **live}
        print(json.dumps(report), flush=True)
    finally:
        camdodge_addon.unregister()  # (4.2 crashes at exit with the add-on registered)


def jemalloc_library():
    """The system's jemalloc to preload (a path or a soname), or None."""
    for path in ("/usr/lib/x86_64-linux-gnu/libjemalloc.so.2",
                 "/usr/lib/aarch64-linux-gnu/libjemalloc.so.2"):  # fmt: skip
        if Path(path).exists():
            return path
    return ctypes.util.find_library("jemalloc")


def _allocator_in_use():
    """'jemalloc' when this process has it mapped (preloaded), else 'glibc'."""
    maps = Path("/proc/self/maps")
    if maps.exists() and "libjemalloc" in maps.read_text():
        return "jemalloc"
    return "glibc"


def _run(grid, frames, allocator, library):
    env = dict(os.environ)
    if allocator == "jemalloc":
        env["LD_PRELOAD"] = " ".join(filter(None, [library, env.get("LD_PRELOAD")]))
    done = subprocess.run(
        [sys.executable, __file__, "--one", "--grid", str(grid), "--frames", str(frames)],
        capture_output=True, text=True, check=True, env=env,
    )  # fmt: skip
    run = json.loads(done.stdout.strip().splitlines()[-1])
    if run["allocator"] != allocator:
        raise SystemExit(f"bench_live: asked for {allocator}, the process ran {run['allocator']}")
    return run


def _summary(runs):
    figures = [r["controller_ms"] for r in runs]
    without = [r["controller_ms_after_first_allocation"] for r in runs]
    return {
        "controller_ms_per_run": figures,
        "median_of_runs_ms": median(figures),
        # the same frames, the frame's first allocation (glibc's stall, README Speed) apart
        "after_first_allocation_ms_per_run": without,
        "median_after_first_allocation_ms": median(without),
        "first_allocation_ms_per_run": [r["first_allocation_ms"] for r in runs],
        # each section's median frame, the median of the runs (bench_pipeline.LIVE_SECTIONS)
        "sections_ms": {
            name: median(r["sections_ms"][name] for r in runs) for name in runs[0]["sections_ms"]
        },
        "runs_at_most_5_ms": sum(f <= 5.0 for f in figures),
        "runs_at_most_5_ms_after_first_allocation": sum(f <= 5.0 for f in without),
        "runs": runs,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=16, help="grid n (n^3 fragments)")
    parser.add_argument("--runs", type=int, default=5, help="fresh processes per allocator")
    parser.add_argument("--frames", type=int, default=24)
    parser.add_argument("--allocator", choices=("both", "glibc", "jemalloc"), default="both")
    parser.add_argument("--out", help="default: out/bench/live_<fragments>.json")
    parser.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        one_run(args.grid, args.frames)
        return 0
    library = jemalloc_library()
    allocators = ["glibc", "jemalloc"] if args.allocator == "both" else [args.allocator]
    if library is None and "jemalloc" in allocators:
        if args.allocator == "jemalloc":
            print("bench_live: jemalloc not found (apt-get install libjemalloc2)", file=sys.stderr)
            return 2
        print("bench_live: jemalloc not found (apt-get install libjemalloc2): glibc only")
        allocators = ["glibc"]
    runs = {name: [] for name in allocators}
    for number in range(args.runs):
        for name in allocators:  # in turn: the machine drifts over minutes
            runs[name].append(_run(args.grid, args.frames, name, library))
            figure = runs[name][-1]["controller_ms"]
            print(f"run {number + 1} ({name}): {figure:.2f} ms", flush=True)
    fragments = next(iter(runs.values()))[0]["fragments"]
    report = {"fragments": fragments, "frames": args.frames,
              **{name: _summary(r) for name, r in runs.items()}}  # fmt: skip
    out = Path(args.out) if args.out else ROOT / "out" / "bench" / f"live_{fragments}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2))
    for name in allocators:
        summary = report[name]
        figures = sorted(summary["controller_ms_per_run"])
        print(
            f"{fragments} fragments, {name}: {', '.join(f'{f:.2f}' for f in figures)} ms; "
            f"median {summary['median_of_runs_ms']:.2f} ms, {summary['runs_at_most_5_ms']} of "
            f"{len(figures)} runs at most 5 ms"
        )
        without = sorted(summary["after_first_allocation_ms_per_run"])
        print(
            f"  without the frame's first allocation: {', '.join(f'{f:.2f}' for f in without)}"
            f" ms; median {summary['median_after_first_allocation_ms']:.2f} ms, "
            f"{summary['runs_at_most_5_ms_after_first_allocation']} of {len(without)} at most 5 ms"
        )
        parts = ", ".join(f"{k} {v:.2f}" for k, v in summary["sections_ms"].items())
        print(f"  median frame by section (ms): {parts}")
    print(f"-> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
