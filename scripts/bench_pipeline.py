"""Time and peak memory of every stage of a shot, against a true plain bake, at 512 to 4,096.

    .venv/bin/python scripts/bench_pipeline.py [--sizes 8 12 16] [--frames 72]

The paper's shot (scenes/paper_cube.py) fractured as a GRID of n^3 boxes and exploded, then
in one process: a plain bake (every bake CamDodge runs is a true simulation, so "plain" is
the reference), evaluate, the dodge as the panel's button runs it after that bake (its
defaults: danger set from the plain shot in the cache, no verify), Clear Dodge, the dodge
with the verifying re-simulation on, the button's dodge from an unbaked shot (its default
takes the danger set from the launch state: no plain bake first), and live mode's
controller. Per stage: wall time, peak resident memory (the kernel's VmHWM, reset before
each stage through /proc/self/clear_refs: tracemalloc cannot see Blender's C allocations)
and its rise above the stage's start; the dodge's memory figure is its peak above the peak
of its round's plain bake, the largest over the rounds. ``--repeat N``
runs N rounds of each dodge, each between two plain bakes (its own before it, the next
dodge's or a last one after it); a dodge's ratio is the median over the rounds of its time
against the mean of those two (this machine's speed swings by up to 2x within seconds and
drifts over minutes; the ratio against the bake before alone is kept beside it), and the
stages' seconds are the fastest runs (evaluate is given against the plain bake just before
it, the first one). Writes
out/bench/pipeline.json (or ``--out``). Not part of the test suite (tests/test_benchmarks.py
runs it at 8 fragments).
"""

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "scenes")]

import bpy
import numpy as np
import paper_cube
from bench_stats import median

import camdodge_addon
from camdodge_addon import api
from camdodge_addon.blender.motors import MotorBank
from camdodge_addon.blender.states import StateReader
from camdodge_addon.core.control import ControlStep
from camdodge_addon.stages import controller as controller_module

# 16 KB: above glibc's small-bin sizes (under 1 KB; a larger request first merges the small
# chunks freed since, malloc_consolidate) and numpy's own cache of small blocks, under the
# mmap threshold (128 KB), so it comes from the heap as the handler's arrays do.
FIRST_ALLOCATION_FLOATS = 2048
# Live mode's frame handler in parts: (name, class, method) each timed per frame.
LIVE_SECTIONS = (
    ("read", StateReader, "state"),
    ("predict", ControlStep, "candidates"),
    ("push", ControlStep, "push"),
    ("keys", MotorBank, "write"),
)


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
    seconds = time.perf_counter() - began
    peak_kib = _status_kib("VmHWM")  # read once: the peak and its rise from one reading
    stages[name] = {
        "seconds": seconds,
        "peak_mib": peak_kib / 1024,  # the stage's own peak (VmHWM was reset)
        "peak_mib_above_start": max(peak_kib - rss_before, 0) / 1024,
        "rss_mib_before": rss_before / 1024,
        "rss_mib_after": _status_kib("VmRSS") / 1024,
    }
    return value


def _live_mode(scene, frames):
    """Live mode over ``frames`` frames: {median Python ms of its controller per stepped
    frame, the same without the frame's first allocation and that allocation alone, the
    median ms of each of its LIVE_SECTIONS and of the rest (over the frames that steered),
    seconds to start it (its motors made), to stop it (removed), per frame stepped}."""
    spent, parts, first = [], [], []
    original = controller_module.Controller.on_frame_change_pre

    def timed(self, scene_):
        parts.append({})
        began = time.perf_counter()
        # The frame's first sizeable allocation, timed on its own: under glibc it stalls in
        # about a third of the frames (malloc sorting what Bullet's step freed, README Speed),
        # a cost that lands on whoever allocates first; the handler would make it otherwise.
        np.empty(FIRST_ALLOCATION_FLOATS)
        allocated = time.perf_counter()
        try:
            original(self, scene_)
        finally:  # one entry per frame in each list, a frame that raised too
            spent.append(time.perf_counter() - began)
            first.append(allocated - began)

    def section(name, method):
        def run(*args, **kwargs):
            began = time.perf_counter()
            try:
                return method(*args, **kwargs)
            finally:
                if parts:
                    parts[-1][name] = parts[-1].get(name, 0.0) + time.perf_counter() - began

        return run

    originals = [(owner, attr, getattr(owner, attr)) for _, owner, attr in LIVE_SECTIONS]
    for (name, owner, attr), (_, _, method) in zip(LIVE_SECTIONS, originals, strict=True):
        setattr(owner, attr, section(name, method))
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
        for owner, attr, method in originals:
            setattr(owner, attr, method)
        api.stop_live(scene)
    # each frame without its first allocation (timed apart above)
    after_first = [total - alloc for total, alloc in zip(spent, first, strict=True)]
    steered = [(own, part) for own, part in zip(after_first, parts, strict=True) if "push" in part]
    sections = {
        name: median(
            1000 * (total - sum(part.values()) if name == "rest" else part.get(name, 0.0))
            for total, part in steered
        )
        for name in [name for name, _, _ in LIVE_SECTIONS] + ["rest"]
    }
    return {
        "controller_ms": 1000 * median(spent),
        # the same frames, the first allocation (above) apart and alone
        "controller_ms_after_first_allocation": 1000 * median(after_first),
        "first_allocation_ms": 1000 * median(first),
        "sections_ms": sections,
        "start_seconds": started - began,
        "stop_seconds": time.perf_counter() - stepped,
        "seconds_per_frame": (stepped - started) / (last - cache.frame_start + 1),
    }


def _keep_fastest(stages, name, run):
    """Keep the fastest of a stage's runs (and every run's seconds beside it)."""
    seconds = [*stages.get(name, {}).get("all_seconds", []), run["seconds"]]
    if name not in stages or run["seconds"] < stages[name]["seconds"]:
        stages[name] = dict(run)
    stages[name]["all_seconds"] = seconds


def _rounds(scene, dodge, repeat, stages):
    """``repeat`` rounds of each dodge, every dodge timed against the plain bakes made just
    before and just after it (the next dodge's, or a last one): this machine's speed swings
    by up to 2x from one second to the next, and over minutes, so a ratio of two runs taken
    minutes apart (or of two fastest runs) measures the swing as much as the dodge; the mean
    of the bakes either side cancels a steady drift, and against one noisy bake a ratio's
    median runs high (its mean of 1/x exceeds 1/mean).

    Returns ({dodge name: [ratio per round]}, {dodge name: [ratio against the plain bake
    before it alone, per round]}, {dodge name: [its peak memory above its plain bake's,
    MiB, per round]}, {dodge name: DodgeResult of the last round})."""
    dodges = (
        ("dodge", None, {}),  # the button after a bake: its defaults
        ("dodge_verified", None, {"verify": True}),
        # the button on an unbaked shot (its plain bake is the reference, then freed)
        ("dodge_unbaked", lambda: api.free_bake(scene), {}),
    )
    names = [name for name, _, _ in dodges]
    memory = {name: [] for name in names}
    results = {}
    plains, timed = [], []  # every plain bake's seconds; (name, seconds, plain bakes before)

    def plain_bake():
        run = {}
        api.clear_dodge(scene, bake=False, progress=False)
        # Removing the last dodge's motors leaves the dependency graph to rebuild (0.1 s at
        # 512 fragments): settled here, untimed, as in a shot that never had a dodge.
        bpy.context.view_layer.update()
        _measure("plain_bake", run, lambda: api.bake(scene, progress=False))
        plains.append(run["plain_bake"]["seconds"])
        _keep_fastest(stages, "plain_bake", run["plain_bake"])
        return run["plain_bake"]

    for _ in range(repeat):
        for name, after_plain, extra in dodges:
            this_pair = {"plain_bake": plain_bake()}
            if after_plain is not None:
                after_plain()
            results[name] = _measure(
                name, this_pair, lambda extra=extra: api.dodge(scene, progress=False, **dodge,
                                                               **extra),
            )  # fmt: skip
            timed.append((name, this_pair[name]["seconds"], len(plains)))
            # Peaks, not rises from each stage's start: what the process held before a
            # stage moves by hundreds of MiB at 4,096 (memory handed back to the system).
            memory[name].append(this_pair[name]["peak_mib"] - this_pair["plain_bake"]["peak_mib"])
            _keep_fastest(stages, name, this_pair[name])
    plain_bake()  # the last dodge's bake after it
    ratios = {name: [] for name in names}
    against_before = {name: [] for name in names}
    for name, seconds, before in timed:
        ratios[name].append(seconds / ((plains[before - 1] + plains[before]) / 2))
        against_before[name].append(seconds / plains[before - 1])
    return ratios, against_before, memory, results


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
    _measure("evaluate", stages, lambda: api.evaluate(scene, **dodge))
    api.dodge(scene, progress=False, **dodge)
    dodged = _measure("evaluate_dodged", stages, lambda: api.evaluate(scene, **dodge))
    _measure("clear_dodge", stages, lambda: api.clear_dodge(scene, progress=False))
    ratios, against_before, memory, results = _rounds(scene, dodge, repeat, stages)
    button, verified, launch = (results[k] for k in ("dodge", "dodge_verified", "dodge_unbaked"))
    api.clear_dodge(scene, bake=False, progress=False)
    live = _measure("live_24_frames", stages, lambda: _live_mode(scene, 24))
    plain = stages["plain_bake"]["seconds"]
    return {
        "fragments": len(fragments),
        "frames": frames,
        "stages": stages,
        "plain_bake_seconds": plain,
        "explode_seconds": stages["explode"]["seconds"],
        # the median over the rounds of each dodge against the plain bakes either side of it
        **{f"{k}_vs_plain_bake": float(np.median(v)) for k, v in ratios.items()},
        "ratios_per_round": ratios,
        # the same against the plain bake just before it alone (the earlier figure)
        "ratios_against_plain_before": against_before,
        # against the plain bake just before it (the first: minutes from the rounds' fastest)
        "evaluate_vs_plain_bake": stages["evaluate"]["seconds"] / stages["first_bake"]["seconds"],
        "live_controller_ms_per_frame": live["controller_ms"],
        "live": live,
        # the largest over the rounds of the button's dodge's peak above its plain bake's
        "dodge_peak_mib_above_plain_bake": max(memory["dodge"]),
        "peak_mib_above_plain_bake_per_round": memory,
        "actuated": button.actuated,
        "touched": button.touched,
        "reruns": {"dodge": button.reruns, "unbaked": launch.reruns},
        "hits": [button.hits_before, dodged["hits"], launch.hits_after],
        "clip": [button.clip_before, dodged["clip_intrusions"], launch.clip_after],
        "rebake_max_deviation_m": verified.rebake_max_deviation_m,
        "verify_seconds": verified.verify_seconds,
        # (VmHWM is reset before each stage, so the process's peak is the stages' largest)
        "peak_rss_mib_process": max(stage["peak_mib"] for stage in stages.values()),
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[8, 12, 16], help="grid n")
    parser.add_argument("--frames", type=int, default=72)
    parser.add_argument(
        "--repeat", type=int, default=1,
        help="rounds of a plain bake and each dodge; ratios are medians of paired rounds",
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
        out.write_text(json.dumps({"blender": bpy.app.version_string, "runs": runs}, indent=2))
        print(f"\n{report['fragments']} fragments x {report['frames']} frames")
        for name, stage in report["stages"].items():
            print(
                f"  {name:<18}{stage['seconds']:>9.2f} s{stage['peak_mib_above_start']:>9.1f} MiB"
            )
        keys = [k for k in report if k.endswith(("_vs_plain_bake", "_ms_per_frame"))]
        print("  " + ", ".join(f"{k} = {report[k]:.2f}" for k in keys))
        print(f"  hits {report['hits']}, clip {report['clip']}, reruns {report['reruns']}")
        live = report["live"]
        print(
            f"  live mode: {live['controller_ms']:.2f} ms a frame ("
            + f"first allocation {live['first_allocation_ms']:.2f}, "
            + ", ".join(f"{k} {v:.2f}" for k, v in live["sections_ms"].items())
            + f"), start {live['start_seconds']:.2f} s, stop {live['stop_seconds']:.2f} s"
        )
        sys.stdout.flush()
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
    import os

    os._exit(0)  # the 4.2 wheel can segfault in its exit handlers after a dodge
