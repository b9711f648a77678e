"""Instructions, not seconds: a plain bake and each dodge counted by callgrind.

    .venv/bin/python scripts/bench_instructions.py [--grid 8] [--frames 72] [--cache-sim] [--out F]

This machine's speed swings by up to 2x from one second to the next (docs/RESULTS.md, Speed), more
than the margins of the speed targets; the instructions a stage executes do not: valgrind's
callgrind counts every one. The paper's shot (scenes/paper_cube.py) fractured as a GRID of
n^3 boxes and exploded, then in one process under callgrind, its counters dumped after each
stage (``callgrind_control --dump``): a plain bake, the dodge as the panel's button runs it
after that bake, a plain bake again (Clear Dodge's removal before it counted apart, in no
stage), the dodge with Verify by Re-simulation. Each dodge is given against the plain bake
just before it, in all and in parts (inclusive counts of Bullet's
stepping, Blender's animation evaluation and the Python frame handlers, which are the
controller). Instructions are the work, not the time: cache misses and the memory's speed
are not counted. ``--cache-sim`` simulates the caches too and adds each stage's misses and
callgrind's estimated cycles (a first-level miss 10 cycles, a last-level one 100), as
repeatable as the instructions. Under callgrind Blender runs about 50x slower: 12 minutes at
512, 50 at 1,728 (4,096 would take hours); the cache simulation about doubles that.

Needs valgrind (Debian: ``apt-get install valgrind``). Writes out/bench/instructions_<n>.json
(or ``--out``). Not part of the test suite (tests/test_benchmarks.py runs it at 8 fragments).
"""

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# The stages in the order they run; each dodge's reference is the plain bake before it.
STAGES = ("setup", "plain_bake", "dodge", "plain_bake_again", "dodge_verified")
REFERENCE = {"dodge": "plain_bake", "dodge_verified": "plain_bake_again"}
# Callgrind's cache simulation (--cache-sim): first-level and last-level misses, read of
# instructions (I), read and written data (D).
CACHE_EVENTS = ("I1mr", "D1mr", "D1mw", "ILmr", "DLmr", "DLmw")
# Inclusive counts of these functions, per stage (bare names: 4.2 has the animation's as a
# C symbol, 4.5 and 5.0 as a C++ one with its parameters).
PARTS = {
    "bullet": "btDiscreteDynamicsWorld::stepSimulation",
    "animation": "BKE_animsys_eval_animdata",
    "python_handlers": "bpy_app_generic_callback",
}


def one_run(grid, frames):
    """In this process (under callgrind): the shot, then each stage and a dump after it."""
    sys.path[:0] = [str(ROOT), str(ROOT / "scenes")]
    import bpy
    import paper_cube

    import camdodge_addon
    from camdodge_addon import api

    def dump(stage):
        subprocess.run(["callgrind_control", f"--dump={stage}", str(os.getpid())],
                       check=True, capture_output=True)  # fmt: skip

    camdodge_addon.register()
    try:
        bpy.ops.wm.read_homefile(use_empty=True)
        cube = paper_cube.build(bpy.context)
        scene = bpy.context.scene
        scene.frame_end = frames
        dodge = paper_cube.SHOT["dodge"]
        fragments = api.fracture(cube, method="GRID", grid=grid, progress=False)
        api.explode(fragments, scene=scene, frame_end=frames, **paper_cube.SHOT["explosion"])
        api.bake(scene, progress=False)  # the first bake builds the collision shapes
        dump("setup")
        results = {}
        for stage in STAGES[1:]:
            if stage.startswith("plain"):
                # Clear Dodge's removal and the graph's rebuild it leaves are no part of a
                # plain bake (0.34 G, 2% of one at 512): counted apart, in no stage.
                api.clear_dodge(scene, bake=False, progress=False)
                bpy.context.view_layer.update()
                dump("cleared")
                api.bake(scene, progress=False)  # a true simulation (world.bake)
            else:
                verify = stage == "dodge_verified"
                result = api.dodge(scene, progress=False, verify=verify, **dodge)
                results[stage] = {
                    "hits": result.hits_after, "clip": result.clip_after,
                    "actuated": result.actuated,
                    "rebake_max_deviation_m": result.rebake_max_deviation_m if verify else None,
                }  # fmt: skip
            dump(stage)
        print(json.dumps({"fragments": len(fragments), "results": results}), flush=True)
    finally:
        camdodge_addon.unregister()


def read_dumps(paths):
    """{stage: {"total": Ir, part: inclusive Ir}} from callgrind's dump files.

    Function names are compressed: a name is written once, as ``fn=(id) name``, perhaps in
    an earlier dump of the same run, then referred to as ``fn=(id)``. Under a function, a
    cost line right after ``calls=`` is the inclusive cost of that call and the others are
    its own, so all of them together are its inclusive cost.
    """
    names = {}
    for path in paths:
        for line in Path(path).read_text(errors="replace").splitlines():
            found = re.match(r"c?fn=\((\d+)\) (.+)$", line)
            if found:
                names[found.group(1)] = found.group(2)
    wanted = {name: part for part, name in PARTS.items()}
    bare = {number: _bare(name) for number, name in names.items()}
    report = {}
    for path in paths:
        stage, total, inclusive, function = None, 0, Counter(), None
        events, counts = ["Ir"], {}
        for line in Path(path).read_text(errors="replace").splitlines():
            if line.startswith("desc: Trigger: dump "):
                stage = line.split("dump ", 1)[1].strip()
            elif line.startswith("events:"):
                events = line.split()[1:]
            elif line.startswith(("summary:", "totals:")):
                values = [int(v) for v in line.split()[1:]]
                # (callgrind leaves trailing zero counts out)
                counts = dict(zip(events, values + [0] * (len(events) - len(values)), strict=True))
                total = counts["Ir"]
            elif line.startswith("fn="):
                function = wanted.get(bare.get(line[4:].split(")")[0]))
            elif function is not None and (line[:1].isdigit() or line[:1] in "+-*"):
                fields = line.split()  # (position, cost); "calls=", "cfn=", "fl=": no cost
                if len(fields) > 1:
                    inclusive[function] += int(fields[1])
        if stage in STAGES:
            report[stage] = {"total": total, **{part: inclusive[part] for part in PARTS}}
            if set(CACHE_EVENTS) <= set(counts):  # --cache-sim
                report[stage]["cache"] = {name: counts[name] for name in CACHE_EVENTS}
                report[stage]["estimated_cycles"] = estimated_cycles(counts)
    return report


def estimated_cycles(counts):
    """Callgrind's (and KCachegrind's) cycle estimate: an instruction a cycle, 10 more for a
    first-level miss, 100 more for a last-level one. Not this machine's clock, but like the
    instructions the same every run, and it charges the cache misses instructions do not."""
    first = counts["I1mr"] + counts["D1mr"] + counts["D1mw"]
    last = counts["ILmr"] + counts["DLmr"] + counts["DLmw"]
    return counts["Ir"] + 10 * first + 100 * last


def _bare(name):
    """A function's name without its parameters; None for a recursion level of it, which
    callgrind names apart ("f'2") and which its outer call's cost already holds."""
    if "'" in name.rsplit(")", 1)[-1]:
        return None
    return name.split("(", 1)[0].strip()


def ratios(stages):
    """{dodge: {"total": x, part: x[, "estimated_cycles": x]}} each against the plain bake
    just before it (a part: its instructions against all of the plain bake's)."""
    out = {}
    for dodge, reference in REFERENCE.items():
        if dodge in stages and reference in stages:
            base = stages[reference]["total"]
            counts = stages[dodge]
            out[dodge] = {key: counts[key] / base for key in ("total", *PARTS)}
            if "estimated_cycles" in counts:
                out[dodge]["estimated_cycles"] = (
                    counts["estimated_cycles"] / stages[reference]["estimated_cycles"]
                )
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=8, help="grid n (n^3 fragments)")
    parser.add_argument("--frames", type=int, default=72)
    parser.add_argument("--out", help="default: out/bench/instructions_<fragments>.json")
    parser.add_argument(
        "--cache-sim", action="store_true",
        help="simulate the caches too (about 2x slower): misses and estimated cycles per stage",
    )  # fmt: skip
    parser.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        one_run(args.grid, args.frames)
        return 0
    if not (shutil.which("valgrind") and shutil.which("callgrind_control")):
        print("bench_instructions: valgrind not found (apt-get install valgrind)", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="camdodge-callgrind-") as folder:
        done = subprocess.run(
            ["valgrind", "--tool=callgrind", f"--callgrind-out-file={folder}/callgrind.out",
             f"--cache-sim={'yes' if args.cache_sim else 'no'}", sys.executable, __file__,
             "--one", "--grid", str(args.grid), "--frames", str(args.frames)],
            capture_output=True, text=True,
        )  # fmt: skip
        if done.returncode != 0:
            print(f"bench_instructions: the run failed: {done.stderr[-2000:]}", file=sys.stderr)
            return 1
        run = json.loads(done.stdout.strip().splitlines()[-1])
        stages = read_dumps(sorted(Path(folder).glob("callgrind.out.*")))
    report = {**run, "frames": args.frames, "instructions": stages, "vs_plain_bake": ratios(stages)}
    fragments = run["fragments"]
    out = Path(args.out) if args.out else ROOT / "out" / "bench" / f"instructions_{fragments}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2))
    print(f"{fragments} fragments x {args.frames} frames, instructions (callgrind)")
    for stage in STAGES[1:]:
        counts = stages[stage]
        parts = ", ".join(f"{part} {counts[part] / 1e9:.2f}" for part in PARTS)
        print(f"  {stage:<18}{counts['total'] / 1e9:>8.2f} G ({parts})")
    for dodge, against in report["vs_plain_bake"].items():
        parts = ", ".join(f"{part} {against[part]:.3f}" for part in PARTS)
        cycles = against.get("estimated_cycles")
        cycles = "" if cycles is None else f"; estimated cycles {cycles:.3f}x"
        print(f"  {dodge}: {against['total']:.3f}x its plain bake ({parts}){cycles}")
    print(f"-> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
