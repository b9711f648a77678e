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

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from shotlib import ShotError  # noqa: E402

MODES = ("SPHERE", "CONE", "PATH")
FRACTURE_METHODS = ("GRID", "VORONOI")
DEFAULT_SCENE = "paper_cube"


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line and exit code 2, as for every other bad input
        raise ShotError(message)


def _upper_choice(choices):
    def convert(text):
        value = str(text).upper()
        if value not in choices:
            raise argparse.ArgumentTypeError(f"'{text}' is not one of {', '.join(choices)}")
        return value

    return convert


def build_parser():
    parser = _Parser(prog="shot.py", description="Run a CamDodge shot without the UI.")
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--scene", help="shot name in scenes/ or path to a shot .py file")
    source.add_argument("--blend", help="a .blend holding the object to destroy")
    source.add_argument("--batch", help="TOML ([[shot]] tables) or JSON (a list) of shots")
    parser.add_argument("--object", help="the object to destroy (with --blend, or blender -b FILE)")
    parser.add_argument(
        "--as-is", action="store_true", help="dodge the file's own rigid-body shot (no fracture)"
    )
    parser.add_argument("--fracture", type=_upper_choice(FRACTURE_METHODS), help="GRID|VORONOI")
    parser.add_argument("--count", type=int, help="fragments")
    parser.add_argument("--seed", type=int, help="fracture seed")
    parser.add_argument("--no-dodge", action="store_true", help="plain bake only (baseline)")
    parser.add_argument("--k", type=float, help="steering strength")
    parser.add_argument("--camera-speed", type=float, help="top camera speed in m/s")
    parser.add_argument("--mode", type=_upper_choice(MODES), help="SPHERE|CONE|PATH")
    parser.add_argument("--frames", help="START:END")
    parser.add_argument("--out", default="out/shot", help="output folder (default out/shot)")
    parser.add_argument("--render", action="store_true", help="render PNG frames (Cycles, CPU)")
    parser.add_argument("--resolution", default="320x180", help="WxH for --render")
    parser.add_argument("--samples", type=int, default=8, help="Cycles samples for --render")
    parser.add_argument("--every", type=int, default=1, help="render every Nth frame")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    farm = parser.add_argument_group("batches (with --batch; see README, 'Farm batches')")
    farm.add_argument("--workers", type=int, help="shots at a time here (default: the cores)")
    farm.add_argument("--shot-timeout", type=float, help="seconds before a shot is stopped")
    farm.add_argument("--resume", action="store_true", help="skip shots done with these settings")
    farm.add_argument("--scheduler", help="run on a Dask cluster: tcp://HOST:PORT")
    farm.add_argument("--emit-commands", help="write one command per shot to FILE, run none")
    farm.add_argument("--render-chunk", type=int, help="with --render: N frames per task")
    parser.add_argument("--entry-hash", help=argparse.SUPPRESS)  # batch.py: entry.sha256
    return parser


# Options of a whole batch: not batch entry keys, not passed on to each shot.
BATCH_OPTIONS = {
    "batch": True,
    "out": True,
    "workers": True,
    "shot_timeout": True,
    "resume": False,
    "scheduler": True,
    "emit_commands": True,
    "render_chunk": True,
    "entry_hash": True,
}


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


def _resolution(text):
    try:
        width, height = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise ShotError(f"bad resolution '{text}': use WIDTHxHEIGHT, e.g. 320x180") from None
    if width <= 0 or height <= 0:
        raise ShotError(f"bad resolution '{text}': both sides must be positive")
    return width, height


def shot_settings(base, options):
    """The shot's SHOT dict with command-line (or batch entry) overrides applied."""
    shot = json.loads(json.dumps(base))  # deep copy of plain data
    fracture = shot.setdefault("fracture", {})
    dodge = shot.setdefault("dodge", {})
    for key, target, name in (
        ("fracture", fracture, "method"),
        ("count", fracture, "count"),
        ("seed", fracture, "seed"),
        ("k", dodge, "k"),
        ("camera_speed", dodge, "camera_speed"),
        ("mode", dodge, "mode"),
    ):
        if options.get(key) is not None:
            target[name] = options[key]
    if options.get("count") is not None and options["count"] < 2:
        raise ShotError(f"--count must be at least 2, not {options['count']}")
    if options.get("seed") is not None and options["seed"] < 0:
        raise ShotError(f"--seed must be >= 0, not {options['seed']}")
    if options.get("frames"):
        from shotlib import parse_frames

        shot["frame_start"], shot["frame_end"] = parse_frames(options["frames"])
    for key in ("k", "camera_speed"):
        if options.get(key) is not None and not options[key] >= 0:  # also refuses nan
            raise ShotError(f"--{key.replace('_', '-')} must be >= 0, not {options[key]}")
    return shot


@dataclasses.dataclass
class Plan:
    """One shot, fully checked, before anything is built: what to build and what to write."""

    name: str
    out_dir: Path
    shot: dict
    module: object = None  # a shot file from scenes/, or None for a .blend
    blend: str = ""  # "" with module set; the file Blender opened when both are empty
    object_name: str = ""
    as_is: bool = False  # the file's own shot: no fracture, no explosion
    dodge: bool = True
    render: bool = False
    resolution: tuple = (320, 180)
    samples: int = 8
    every: int = 1
    quiet: bool = False
    entry_hash: str = ""  # written to OUT/entry.sha256 beside metrics.json (batches)
    options: dict = None  # the parsed options it was planned from (batches)


def plan_shot(options, out_dir):
    """Check one shot's options (the command line's names) and return its Plan."""
    import shotlib

    resolution = _resolution(options.get("resolution") or "320x180")
    every = options.get("every", 1)
    samples = options.get("samples", 8)
    if every is None or every < 1:
        raise ShotError(f"--every must be at least 1, not {every}")
    if samples is None or samples < 1:
        raise ShotError(f"--samples must be at least 1, not {samples}")
    common = dict(
        out_dir=Path(out_dir),
        dodge=not options.get("no_dodge"),
        render=bool(options.get("render")),
        resolution=resolution,
        samples=int(samples),
        every=int(every),
        quiet=bool(options.get("quiet")),
        entry_hash=options.get("entry_hash") or "",
    )
    if options.get("as_is"):
        if not options.get("blend") or options.get("object"):
            raise ShotError(
                "--as-is goes with --blend FILE (and no --object: nothing is destroyed)"
            )
        if not Path(options["blend"]).is_file():
            raise ShotError(f"no such .blend file: {options['blend']}")
        shot = shot_settings({}, options)
        name = Path(options["blend"]).stem
        return Plan(name=name, shot=shot, blend=options["blend"], as_is=True, **common)
    if options.get("blend") or (options.get("object") and not options.get("scene")):
        if not options.get("object"):
            raise ShotError("--blend needs --object NAME (the object to destroy)")
        blend = options.get("blend") or ""  # "": the file blender -b opened
        if blend:
            _check_blend_object(blend, options["object"])
        else:
            import bpy

            if not bpy.data.filepath:
                raise ShotError("--object needs --blend FILE (or a file opened by blender -b FILE)")
            if options["object"] not in bpy.data.objects:
                raise ShotError(f"no object named '{options['object']}' in the open file")
        shot = shot_settings({}, options)
        name = Path(blend or _open_file()).stem
        return Plan(name=name, shot=shot, blend=blend, object_name=options["object"], **common)
    if options.get("object"):
        raise ShotError("--object goes with --blend (a shot file makes its own object)")
    module = shotlib.load_shot(options.get("scene") or DEFAULT_SCENE)
    shot = shot_settings(module.SHOT, options)
    return Plan(name=Path(module.__file__).stem, shot=shot, module=module, **common)


def _check_blend_object(path, object_name):
    """The .blend exists and holds the object: read its object names without loading it."""
    import bpy

    if not Path(path).is_file():
        raise ShotError(f"no such .blend file: {path}")
    try:
        with bpy.data.libraries.load(str(Path(path).resolve())) as (data_from, _):
            names = list(data_from.objects)
    except OSError as exc:
        raise ShotError(f"cannot read {Path(path).name}: {exc}") from None
    if object_name not in names:
        raise ShotError(f"no object named '{object_name}' in {Path(path).name}")


def _open_file():
    import bpy

    return bpy.data.filepath


def _progress(quiet, text):
    if not quiet:
        print(f"shot: {text}", file=sys.stderr, flush=True)


def run_plan(plan):
    """Build, run and write one planned shot; returns its metrics dict."""
    import bpy
    import shotlib

    if plan.as_is:
        scene = shotlib.open_blend_as_is(plan.blend)
        _progress(plan.quiet, f"{plan.name}: the file's own shot: bake" + (", dodge" * plan.dodge))
        metrics = shotlib.run_as_is(scene, plan.shot, dodge=plan.dodge, progress=not plan.quiet)
        return _write_plan(plan, scene, metrics)
    if plan.module is not None:
        scene, obj = shotlib.build_shot(plan.module)
    elif plan.blend:
        scene, obj = shotlib.open_blend(plan.blend, plan.object_name)
    else:
        scene, obj = bpy.context.scene, bpy.data.objects.get(plan.object_name)
        if obj is None:
            raise ShotError(f"no object named '{plan.object_name}' in {Path(_open_file()).name}")
    steps = "fracture, explode, bake" + (", dodge" if plan.dodge else "")
    _progress(plan.quiet, f"{plan.name}: {steps}")
    began = time.perf_counter()
    metrics = shotlib.run_shot(scene, obj, plan.shot, dodge=plan.dodge, progress=not plan.quiet)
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
    (plan.out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2, default=float))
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


# --- batches -----------------------------------------------------------------------------------


def _entry_argv(entry):
    """A batch entry {"scene": "x", "count": 27, "no_dodge": true} as command-line words."""
    words = []
    for key, value in entry.items():
        flag = "--" + key.replace("_", "-")
        if isinstance(value, bool):
            if value:
                words.append(flag)
        else:
            words += [flag, str(value)]
    return words


def load_batch(path):
    """The list of shot entries (dicts) from TOML ([[shot]] tables) or JSON (a list)."""
    path = Path(path)
    if not path.is_file():
        raise ShotError(f"no such batch file: {path}")
    text = path.read_text()
    try:
        if path.suffix.lower() == ".toml":
            import tomllib

            data = tomllib.loads(text)
        else:
            data = json.loads(text)
    except ValueError as exc:  # TOMLDecodeError and JSONDecodeError are ValueErrors
        raise ShotError(f"cannot read batch file {path.name}: {exc}") from None
    shots = data.get("shot", data.get("shots")) if isinstance(data, dict) else data
    if not isinstance(shots, list) or not shots or not all(isinstance(s, dict) for s in shots):
        raise ShotError(f"{path.name} must list shots: [[shot]] tables (TOML) or a JSON list")
    return shots


def plan_batch(path, out_dir, defaults=()):
    """Check every entry of a batch file (``defaults``: command-line words for all of them)."""
    allowed = {a.dest for a in build_parser()._actions} - set(BATCH_OPTIONS) - {"help"}
    name = Path(path).name
    plans, names = [], set()
    for i, entry in enumerate(load_batch(path), start=1):
        where = f"shot {i} in {name}"
        entry = dict(entry)
        label = entry.pop("name", None)
        unknown = set(entry) - allowed
        if unknown:
            raise ShotError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}")
        try:
            args = build_parser().parse_args([*defaults, *_entry_argv(entry)])
            source = entry.get("scene") or Path(entry.get("blend") or DEFAULT_SCENE).stem
            label = str(label or f"{i:02d}_{Path(str(source)).stem}")
            if label in names or not label or "/" in label or label.startswith("."):
                raise ShotError(f"name '{label}' is used twice or is not a folder name")
            names.add(label)
            plans.append(plan_shot(vars(args), Path(out_dir) / label))
            plans[-1].options = vars(args)
        except ShotError as exc:
            raise ShotError(f"{where}: {exc}") from None
    return plans


def _batch_defaults(argv):
    """The command-line words other than the batch's own options: defaults for every entry."""
    flags = {"--" + dest.replace("_", "-"): takes for dest, takes in BATCH_OPTIONS.items()}
    words, skip = [], False
    for word in argv:
        if skip:
            skip = False
        elif word in flags:
            skip = flags[word]
        elif word.split("=", 1)[0] not in flags:
            words.append(word)
    return words


def _batch_only(args):
    """A batch option given without --batch: a one-line error."""
    for dest in BATCH_OPTIONS.keys() - {"batch", "out", "entry_hash"}:
        if getattr(args, dest) not in (None, False):
            raise ShotError(f"--{dest.replace('_', '-')} goes with --batch FILE")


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
    import shotlib

    argv = script_argv(argv)
    try:
        args = build_parser().parse_args(argv)
        if args.batch:
            return run_batch(args, defaults=_batch_defaults(argv))
        _batch_only(args)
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
