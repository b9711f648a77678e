"""Time and peak memory of every pipeline stage at 512, 1,000 and 4,096 fragments.

    .venv/bin/python scripts/bench_pipeline.py [--sizes 8 10 16] [--frames 72]

The paper's shot (scenes/paper_cube.py) fractured as a GRID of n^3 boxes, exploded, baked,
dodged (with the verifying re-simulation) and evaluated. Per stage: wall time, peak resident
memory above the stage's start (Blender allocates in C, which tracemalloc cannot see: the
kernel's high-water mark VmHWM is reset before each stage through /proc/self/clear_refs),
and the cost per fragment-frame. Also the controlled pass, the verify and the whole dodge
against a plain bake (every one a true simulation). Prints a table and writes
out/bench/pipeline.json. Not part of the test suite.
"""

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "scenes")]

import bpy
import paper_cube

import camdodge_addon
from camdodge_addon import api


def _status_kib(field):
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    return 0


def _reset_peak():
    try:
        Path("/proc/self/clear_refs").write_text("5")  # resets VmHWM to the current RSS
        return True
    except OSError:
        return False


def _measure(name, stages, fn):
    resettable = _reset_peak()
    rss_before = _status_kib("VmRSS")
    began = time.perf_counter()
    value = fn()
    seconds = time.perf_counter() - began
    peak = _status_kib("VmHWM") if resettable else _status_kib("VmRSS")
    stages[name] = {
        "seconds": seconds,
        "peak_mib_above_start": max(peak - rss_before, 0) / 1024,
        "rss_mib_after": _status_kib("VmRSS") / 1024,
    }
    return value


def run(grid, frames):
    bpy.ops.wm.read_homefile(use_empty=True)
    cube = paper_cube.build(bpy.context)
    scene = bpy.context.scene
    scene.frame_end = frames
    stages = {}
    fragments = _measure(
        "fracture",
        stages,
        lambda: api.fracture(cube, method="GRID", grid=grid, progress=False),
    )
    count = len(fragments)
    _measure(
        "explode",
        stages,
        lambda: api.explode(
            fragments, scene=scene, frame_end=frames, **paper_cube.SHOT["explosion"]
        ),
    )
    _measure("bake", stages, lambda: api.bake(scene, progress=False))
    # Every bake CamDodge runs is a true simulation (world.bake frees the cache and marks
    # it outdated): baking the unchanged scene again costs a full bake, no playback figure.
    _measure("rebake", stages, lambda: api.bake(scene, progress=False))
    # The whole dodge from an unbaked shot: its own plain bake, the steered pass, the verify.
    api.free_bake(scene)
    result = _measure(
        "dodge",
        stages,
        lambda: api.dodge(scene, progress=False, verify=True, **paper_cube.SHOT["dodge"]),
    )
    metrics = _measure("evaluate", stages, lambda: api.evaluate(scene, **paper_cube.SHOT["dodge"]))
    plain = stages["rebake"]["seconds"]
    for name, stage in stages.items():
        units = count if name in ("fracture", "explode") else count * frames
        stage["microseconds_per_unit"] = stage["seconds"] / units * 1e6
        stage["unit"] = "fragment" if name in ("fracture", "explode") else "fragment-frame"
    return {
        "fragments": count,
        "frames": frames,
        "stages": stages,
        "dodge_parts_seconds": {
            "plain_bake_inside_dodge": result.plain_bake_seconds,
            "controlled_pass": result.control_seconds,
            "verify_rebake": result.verify_seconds,
        },
        "plain_bake_seconds": plain,
        "controlled_pass_vs_plain_bake": result.control_seconds / plain,
        "verify_vs_plain_bake": result.verify_seconds / plain,
        "whole_dodge_vs_plain_bake": stages["dodge"]["seconds"] / plain,
        "actuated": result.actuated,
        "touched": result.touched,
        "hits_before": result.hits_before,
        "hits_after": result.hits_after,
        "clip_before": result.clip_before,
        "clip_after": result.clip_after,
        "rebake_max_deviation_m": result.rebake_max_deviation_m,
        "evaluated_hits": metrics["hits"],
        "peak_rss_mib_process": _status_kib("VmPeak") / 1024,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[8, 10, 16], help="grid n")
    parser.add_argument("--frames", type=int, default=72)
    parser.add_argument("--out", default=str(ROOT / "out" / "bench" / "pipeline.json"))
    args = parser.parse_args(argv)
    camdodge_addon.register()
    runs = []
    for grid in args.sizes:
        report = run(grid, args.frames)
        runs.append(report)
        print(f"\n{report['fragments']} fragments x {report['frames']} frames")
        print(f"  {'stage':<16}{'seconds':>9}{'peak MiB':>10}{'us/unit':>10}  unit")
        for name, stage in report["stages"].items():
            print(
                f"  {name:<16}{stage['seconds']:>9.2f}{stage['peak_mib_above_start']:>10.1f}"
                f"{stage['microseconds_per_unit']:>10.2f}  {stage['unit']}"
            )
        print(
            f"  controlled pass / plain bake = {report['controlled_pass_vs_plain_bake']:.2f}, "
            f"whole dodge / plain bake = {report['whole_dodge_vs_plain_bake']:.2f}, "
            f"actuated {report['actuated']}, hits {report['hits_before']} -> "
            f"{report['hits_after']}, clip {report['clip_before']} -> {report['clip_after']}"
        )
        sys.stdout.flush()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"blender": bpy.app.version_string, "runs": runs}, indent=2))
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
