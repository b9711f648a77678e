"""Time and peak memory of every stage of a shot, against a true plain bake, at 512 to 4,096.

    .venv/bin/python scripts/bench_pipeline.py [--sizes 8 12 16] [--frames 72]

The paper's shot (scenes/paper_cube.py) fractured as a GRID of n^3 boxes and exploded, then
in one process: a plain bake (every bake CamDodge runs is a true simulation, so "plain" is
the reference), evaluate, the dodge as the panel's button runs it after that bake (its
defaults: danger set from the plain shot in the cache, no verify), Clear Dodge, the dodge
with the verifying re-simulation on, the button's dodge from an unbaked shot (its default
takes the danger set from the launch state: no plain bake first), and live mode's
controller. Per stage: wall time, peak resident
memory above the stage's start (the kernel's VmHWM, reset before each stage through
/proc/self/clear_refs: tracemalloc cannot see Blender's C allocations). ``--repeat N``
runs the plain bake and each dodge N times and keeps the fastest (a shared machine's
noise moves single runs by 20-30%). Writes out/bench/pipeline.json. Not part of the test suite.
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
from camdodge_addon.stages import controller as controller_module


def _status_kib(field):
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    return 0


def _measure(name, stages, fn):
    try:
        Path("/proc/self/clear_refs").write_text("5")  # resets VmHWM to the current RSS
    except OSError:
        pass
    rss_before = _status_kib("VmRSS")
    began = time.perf_counter()
    value = fn()
    stages[name] = {
        "seconds": time.perf_counter() - began,
        "peak_mib_above_start": max(_status_kib("VmHWM") - rss_before, 0) / 1024,
        "rss_mib_after": _status_kib("VmRSS") / 1024,
    }
    return value


def _live_mode(scene, frames):
    """Live mode over ``frames`` frames: {median Python ms of its controller per stepped
    frame, seconds to start it (its motors made), to stop it (removed), per frame stepped}."""
    spent = []
    original = controller_module.Controller.on_frame_change_pre

    def timed(self, scene_):
        began = time.perf_counter()
        original(self, scene_)
        spent.append(time.perf_counter() - began)

    controller_module.Controller.on_frame_change_pre = timed
    began = time.perf_counter()
    try:
        api.start_live(scene, **paper_cube.SHOT["dodge"])
        started = time.perf_counter()
        cache = scene.rigidbody_world.point_cache
        last = min(cache.frame_end, cache.frame_start + frames)
        for frame in range(cache.frame_start, last + 1):
            scene.frame_set(frame)
        stepped = time.perf_counter()
    finally:
        controller_module.Controller.on_frame_change_pre = original
        api.stop_live(scene)
    spent.sort()
    return {
        "controller_ms": 1000 * spent[len(spent) // 2] if spent else 0.0,
        "start_seconds": started - began,
        "stop_seconds": time.perf_counter() - stepped,
        "seconds_per_frame": (stepped - started) / (last - cache.frame_start + 1),
    }


def _best(name, stages, fn, repeat, before=None):
    """``_measure`` ``repeat`` times (``before()`` first each time after the first): the
    fastest run's figures, the spread beside them (a shared machine's noise)."""
    value = None
    runs = []
    for attempt in range(repeat):
        if attempt and before is not None:
            before()
        value = _measure(name, stages, fn)
        runs.append(stages[name])
    stages[name] = dict(min(runs, key=lambda r: r["seconds"]))
    stages[name]["all_seconds"] = [r["seconds"] for r in runs]
    return value


def run(grid, frames, repeat=1):
    bpy.ops.wm.read_homefile(use_empty=True)
    cube = paper_cube.build(bpy.context)
    scene = bpy.context.scene
    scene.frame_end = frames
    dodge = dict(paper_cube.SHOT["dodge"])
    stages = {}
    fragments = _measure(
        "fracture", stages, lambda: api.fracture(cube, method="GRID", grid=grid, progress=False)
    )
    _measure(
        "explode",
        stages,
        lambda: api.explode(
            fragments, scene=scene, frame_end=frames, **paper_cube.SHOT["explosion"]
        ),
    )
    _measure("first_bake", stages, lambda: api.bake(scene, progress=False))  # builds shapes
    _best("plain_bake", stages, lambda: api.bake(scene, progress=False), repeat)
    _measure("evaluate", stages, lambda: api.evaluate(scene, **dodge))

    def clear():
        api.clear_dodge(scene, progress=False)

    button = _best("dodge", stages, lambda: api.dodge(scene, progress=False, **dodge), repeat,
                   clear)  # fmt: skip
    dodged = _measure("evaluate_dodged", stages, lambda: api.evaluate(scene, **dodge))
    _measure("clear_dodge", stages, clear)
    verified = _best(
        "dodge_verified", stages, lambda: api.dodge(scene, progress=False, verify=True, **dodge),
        repeat, clear,
    )  # fmt: skip

    def unbaked():
        api.clear_dodge(scene, progress=False)
        api.free_bake(scene)

    unbaked()
    launch = _best("dodge_unbaked", stages, lambda: api.dodge(scene, progress=False, **dodge),
                   repeat, unbaked)  # fmt: skip
    api.clear_dodge(scene, bake=False, progress=False)
    live = _measure("live_24_frames", stages, lambda: _live_mode(scene, 24))
    plain = stages["plain_bake"]["seconds"]
    return {
        "fragments": len(fragments),
        "frames": frames,
        "stages": stages,
        "plain_bake_seconds": plain,
        "explode_seconds": stages["explode"]["seconds"],
        "dodge_vs_plain_bake": stages["dodge"]["seconds"] / plain,
        "dodge_verified_vs_plain_bake": stages["dodge_verified"]["seconds"] / plain,
        "dodge_unbaked_vs_plain_bake": stages["dodge_unbaked"]["seconds"] / plain,
        "evaluate_vs_plain_bake": stages["evaluate"]["seconds"] / plain,
        "live_controller_ms_per_frame": live["controller_ms"],
        "live": live,
        "dodge_peak_mib_above_plain_bake": stages["dodge"]["peak_mib_above_start"]
        - stages["plain_bake"]["peak_mib_above_start"],
        "actuated": button.actuated,
        "touched": button.touched,
        "reruns": {"dodge": button.reruns, "unbaked": launch.reruns},
        "hits": [button.hits_before, dodged["hits"], launch.hits_after],
        "clip": [button.clip_before, dodged["clip_intrusions"], launch.clip_after],
        "rebake_max_deviation_m": verified.rebake_max_deviation_m,
        "verify_seconds": verified.verify_seconds,
        "peak_rss_mib_process": _status_kib("VmHWM") / 1024,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[8, 12, 16], help="grid n")
    parser.add_argument("--frames", type=int, default=72)
    parser.add_argument(
        "--repeat", type=int, default=1,
        help="run the plain bake and each dodge this many times; the fastest counts",
    )  # fmt: skip
    parser.add_argument("--out", default=str(ROOT / "out" / "bench" / "pipeline.json"))
    args = parser.parse_args(argv)
    camdodge_addon.register()
    runs = []
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for grid in args.sizes:
        report = run(grid, args.frames, args.repeat)
        runs.append(report)
        print(f"\n{report['fragments']} fragments x {report['frames']} frames")
        for name, stage in report["stages"].items():
            print(
                f"  {name:<18}{stage['seconds']:>9.2f} s{stage['peak_mib_above_start']:>9.1f} MiB"
            )
        keys = [k for k in report if k.endswith(("_vs_plain_bake", "_ms_per_frame"))]
        print("  " + ", ".join(f"{k} = {report[k]:.2f}" for k in keys))
        print(f"  hits {report['hits']}, clip {report['clip']}, reruns {report['reruns']}")
        print("  live mode: " + ", ".join(f"{k} {v:.3g}" for k, v in report["live"].items()))
        sys.stdout.flush()
        out.write_text(json.dumps({"blender": bpy.app.version_string, "runs": runs}, indent=2))
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
    import os

    os._exit(0)  # the 4.2 wheel can segfault in its exit handlers after a dodge
