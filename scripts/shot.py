"""Run a CamDodge shot, or a batch of them, without the UI.

    blender -b [file.blend] --python scripts/shot.py -- ARGS
    python scripts/shot.py ARGS                      (with the bpy wheel)

Examples:
    --scene paper_cube --out out/paper
    --scene pillar_crane --fracture VORONOI --count 125 --frames 1:48 --no-dodge --out out/p
    --blend shot.blend --object Cube --mode SPHERE --k 2 --out out/mine --render --every 6
    --object Cube --out out/mine          (under blender -b file.blend: the file Blender opened)
    --batch shots.toml --out out/batch [--workers 2] [--resume] [--shot-timeout 600]
    --batch shots.toml --out /shared/out --scheduler tcp://HOST:8786 [--render-chunk 12]
    --batch shots.toml --out /shared/out --emit-commands commands.txt

Writes OUT/shot.blend and OUT/metrics.json (with --render also OUT/frames/frame_NNNN.png);
a batch (scripts/batch.py) runs each shot as this CLI in its own process and writes
OUT/<name>/... plus shot.log per shot and OUT/summary.json plus OUT/summary.md. Every option
(of every batch entry) is checked before anything is built or written. Exit code 0 on
success, 2 with one line on stderr for bad input, 1 (with a traceback) for anything else;
for a batch, 1 (with the count on stderr) when some of its shots failed.
"""

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from shotargs import build_parser  # noqa: E402
from shotlib import ShotError  # noqa: E402
from shotplan import open_file, plan_shot  # noqa: E402

STILL_SIZE = (192, 108)  # the contact sheet's pictures, in pixels


def _inside_blender():
    """True under the blender executable (the bpy wheel has no binary path)."""
    import bpy

    return bool(bpy.app.binary_path)


def script_argv(argv=None):
    """The script's own arguments: after '--' under blender, else after the script name.

    Under ``blender -b file.blend --python shot.py`` without '--', Blender's own arguments
    are not ours: the script gets none.
    """
    if argv is not None:
        return list(argv)
    if "--" in sys.argv:
        return sys.argv[sys.argv.index("--") + 1 :]
    return [] if _inside_blender() else sys.argv[1:]


def _progress(quiet, text):
    if not quiet:
        print(f"shot: {text}", file=sys.stderr, flush=True)


def run_plan(plan):
    """Build, run and write one planned shot; returns its metrics dict."""
    import bpy
    import shotlib
    import shotrun

    if plan.as_is:
        scene = shotrun.open_blend_as_is(plan.blend)
        _progress(plan.quiet, f"{plan.name}: the file's own shot: bake" + (", dodge" * plan.dodge))
        began = time.perf_counter()
        metrics = shotrun.run_as_is(scene, plan.shot, dodge=plan.dodge, progress=not plan.quiet)
        metrics["total_seconds"] = time.perf_counter() - began  # every form's row has it
        return _write_plan(plan, scene, metrics)
    if plan.module is not None:
        scene, obj = shotlib.build_shot(plan.module)
    elif plan.blend:
        scene, obj = shotlib.open_blend(plan.blend, plan.object_name)
    else:
        scene, obj = bpy.context.scene, bpy.data.objects.get(plan.object_name)
        if obj is None:
            raise ShotError(f"no object named '{plan.object_name}' in {Path(open_file()).name}")
    steps = "fracture, explode, bake" + (", dodge" if plan.dodge else "")
    _progress(plan.quiet, f"{plan.name}: {steps}")
    began = time.perf_counter()
    metrics = shotrun.run_shot(scene, obj, plan.shot, dodge=plan.dodge, progress=not plan.quiet)
    metrics["total_seconds"] = time.perf_counter() - began
    return _write_plan(plan, scene, metrics)


def _write_plan(plan, scene, metrics):
    import bpy
    import shotlib

    metrics["shot"] = plan.name
    # Only a finished shot writes anything into the output folder.
    plan.out_dir.mkdir(parents=True, exist_ok=True)
    bpy.ops.wm.save_as_mainfile(filepath=str((plan.out_dir / "shot.blend").resolve()))
    if plan.render:
        width, height = plan.resolution
        _progress(
            plan.quiet, f"{plan.name}: rendering every {plan.every} frame(s) at {width}x{height}"
        )
        paths = shotlib.api().render(
            scene,
            plan.out_dir / "frames",
            frames=list(range(scene.frame_start, scene.frame_end + 1, plan.every)),
            resolution=plan.resolution,
            samples=plan.samples,
            progress=not plan.quiet,
        )
        metrics["renders"] = [str(p) for p in paths]
    elif plan.stills:  # a quick look for the batch's contact sheet: Cycles, 4 samples
        frames = np.linspace(scene.frame_start, scene.frame_end, plan.stills).round()
        paths = shotlib.api().render(
            scene, plan.out_dir / "stills", frames=sorted({int(f) for f in frames}),
            resolution=STILL_SIZE, samples=4, progress=False,
        )  # fmt: skip
        metrics["stills"] = [str(p) for p in paths]
    if plan.export is not None:
        plan.export.parent.mkdir(parents=True, exist_ok=True)
        exported = shotlib.api().export(scene, plan.export)
        _progress(plan.quiet, f"{plan.name}: wrote {exported.path} ({exported.format})")
        metrics["export"] = exported.path
    shotlib.write_atomically(
        plan.out_dir / "metrics.json", json.dumps(metrics, indent=2, default=float)
    )
    if plan.entry_hash:  # after metrics.json: a batch's --resume trusts the pair
        (plan.out_dir / "entry.sha256").write_text(plan.entry_hash + "\n")
    _progress(
        plan.quiet,
        f"{plan.name}: hits {metrics['hits_before']} -> {metrics['hits']}, clip intrusions "
        f"{metrics['clip_intrusions_before']} -> {metrics['clip_intrusions']}, "
        f"wrote {plan.out_dir}",
    )
    return metrics


def run_one(options, out_dir):
    """One shot from an options dict (the command line's names); returns its metrics."""
    return run_plan(plan_shot(options, out_dir))


def run_batch(args, defaults=()):
    """The batch of ``args``; returns the exit code: 0 all done, 1 when a shot failed."""
    import batch

    rows = batch.run(args, defaults)
    failed = [row for row in rows if row["status"] != "ok"]
    if failed:
        where = Path(args.out) / "summary.md"
        print(f"shot.py: {len(failed)} of {len(rows)} shots failed (see {where})", file=sys.stderr)
        return 1
    return 0


def main(argv=None):
    """Run the CLI with ``argv`` (default: this process's arguments); returns the exit code."""
    import batchfile
    import shotlib

    argv = script_argv(argv)
    try:
        args = build_parser().parse_args(argv)
        if args.batch:
            return run_batch(args, defaults=batchfile.batch_defaults(argv))
        batchfile.batch_only(args)
        run_one(vars(args), args.out)
    except Exception as exc:
        if not shotlib.is_camdodge_error(exc):  # a bug: let it show with its traceback
            raise
        message = " ".join(str(exc).split())  # one line, whatever the message holds
        print(f"shot.py: {message}", file=sys.stderr, flush=True)
        return 2
    return 0


def _exit_code_of_main():
    """main() with unexpected errors turned into exit code 1 (blender -b would exit 0)."""
    try:
        return main()
    except Exception:
        import traceback

        traceback.print_exc()
        return 1


if __name__ == "__main__":
    code = _exit_code_of_main()
    sys.stdout.flush()
    sys.stderr.flush()
    if _inside_blender():
        sys.exit(code)  # Blender exits with the code of a SystemExit from a --python script
    # The 4.2 wheel can segfault in its own exit handlers after a dodge; everything is
    # written and flushed, so leave without them.
    import os

    os._exit(code)
