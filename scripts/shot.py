"""Run a CamDodge shot, or a batch of them, without the UI.

    blender -b [file.blend] --python scripts/shot.py -- ARGS
    python scripts/shot.py ARGS                      (with the bpy wheel)

Examples:
    --scene paper_cube --out out/paper
    --scene pillar_crane --fracture VORONOI --count 125 --frames 1:48 --no-dodge --out out/p
    --blend shot.blend --object Cube --mode SPHERE --k 2 --out out/mine --render --every 6
    --batch shots.toml --out out/batch

Writes OUT/shot.blend and OUT/metrics.json (batch: OUT/<name>/... and OUT/summary.json).
Exit code 0 on success, 2 with one line on stderr for bad input, 1 for anything else.
"""

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from shotlib import ShotError  # noqa: E402

MODES = ("SPHERE", "CONE", "PATH")
FRACTURE_METHODS = ("GRID", "VORONOI")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line and exit code 2, as for every other bad input
        raise ShotError(message)


def _upper_choice(choices):
    def convert(text):
        value = text.upper()
        if value not in choices:
            raise argparse.ArgumentTypeError(f"'{text}' is not one of {', '.join(choices)}")
        return value

    return convert


def build_parser():
    parser = _Parser(prog="shot.py", description="Run a CamDodge shot without the UI.")
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--scene", help="shot name in scenes/ or path to a shot .py file")
    source.add_argument("--blend", help="a .blend holding the object to destroy")
    source.add_argument("--batch", help="TOML or JSON file listing shots (see README)")
    parser.add_argument("--object", help="with --blend: the object to destroy")
    parser.add_argument("--fracture", type=_upper_choice(FRACTURE_METHODS))
    parser.add_argument("--count", type=int, help="fragments")
    parser.add_argument("--seed", type=int)
    parser.add_argument("--no-dodge", action="store_true", help="plain bake only (baseline)")
    parser.add_argument("--k", type=float, help="steering strength")
    parser.add_argument("--camera-speed", type=float, help="top camera speed in m/s")
    parser.add_argument("--mode", type=_upper_choice(MODES))
    parser.add_argument("--frames", help="START:END")
    parser.add_argument("--out", required=False, default="out/shot", help="output folder")
    parser.add_argument("--render", action="store_true", help="render PNG frames (Cycles, CPU)")
    parser.add_argument("--resolution", default="320x180", help="WxH for --render")
    parser.add_argument("--samples", type=int, default=8)
    parser.add_argument("--every", type=int, default=1, help="render every Nth frame")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    return parser


def _argv():
    """Arguments after '--' under blender -b, else everything after the script name."""
    argv = sys.argv
    return argv[argv.index("--") + 1 :] if "--" in argv else argv[1:]


def _resolution(text):
    try:
        width, height = (int(v) for v in text.lower().split("x"))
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
    if options.get("frames"):
        from shotlib import parse_frames

        shot["frame_start"], shot["frame_end"] = parse_frames(options["frames"])
    for key in ("k", "camera_speed"):
        if options.get(key) is not None and options[key] < 0:
            raise ShotError(f"--{key.replace('_', '-')} must be >= 0, not {options[key]}")
    return shot


def _progress(quiet, text):
    if not quiet:
        print(f"shot: {text}", file=sys.stderr, flush=True)


def run_one(options, out_dir):
    """One shot from an options dict (the command line's names); returns its metrics."""
    import bpy
    import shotlib

    quiet = options.get("quiet", False)
    if options.get("blend"):
        if not options.get("object"):
            raise ShotError("--blend needs --object NAME (the object to destroy)")
        scene, obj = shotlib.open_blend(options["blend"], options["object"])
        shot = shot_settings(
            {"frame_start": scene.frame_start, "frame_end": scene.frame_end}, options
        )
        name = Path(options["blend"]).stem
    else:
        module = shotlib.load_shot(options.get("scene") or "paper_cube")
        shot = shot_settings(module.SHOT, options)  # check overrides before building anything
        name = Path(module.__file__).stem
        scene, obj = shotlib.build_shot(module)
    resolution = _resolution(options.get("resolution", "320x180"))
    every = int(options.get("every", 1))
    if every < 1:
        raise ShotError(f"--every must be at least 1, not {every}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)

    _progress(
        quiet, f"{name}: fracture, explode, bake{'' if options.get('no_dodge') else ', dodge'}"
    )
    began = time.perf_counter()
    metrics = shotlib.run_shot(
        scene, obj, shot, dodge=not options.get("no_dodge"), progress=not quiet
    )
    metrics["shot"] = name
    metrics["total_seconds"] = time.perf_counter() - began
    blend_path = out_dir / "shot.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend_path.resolve()), compress=True)
    if options.get("render"):
        from camdodge_addon import api

        _progress(
            quiet, f"{name}: rendering every {every} frame(s) at {resolution[0]}x{resolution[1]}"
        )
        frames = list(range(scene.frame_start, scene.frame_end + 1, every))
        paths = api.render(
            scene,
            out_dir / "frames",
            frames=frames,
            resolution=resolution,
            samples=int(options.get("samples", 8)),
            progress=not quiet,
        )
        metrics["renders"] = [str(p) for p in paths]
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2, default=float))
    _progress(
        quiet,
        f"{name}: hits {metrics['hits_before']} -> {metrics['hits']}, "
        f"clip intrusions {metrics['clip_intrusions_before']} -> {metrics['clip_intrusions']}, "
        f"wrote {out_dir}",
    )
    return metrics


def load_batch(path):
    """A list of shot option dicts from TOML ([[shot]] tables) or JSON (a list or {shots: []})."""
    path = Path(path)
    if not path.is_file():
        raise ShotError(f"no such batch file: {path}")
    text = path.read_text()
    try:
        if path.suffix == ".toml":
            import tomllib

            data = tomllib.loads(text)
        else:
            data = json.loads(text)
    except ValueError as exc:
        raise ShotError(f"cannot read batch file {path.name}: {exc}") from None
    shots = data.get("shot", data.get("shots")) if isinstance(data, dict) else data
    if not isinstance(shots, list) or not shots or not all(isinstance(s, dict) for s in shots):
        raise ShotError(f"{path.name} must list shots: [[shot]] tables (TOML) or a JSON list")
    allowed = {a.dest for a in build_parser()._actions} - {"batch", "out", "help"} | {"name"}
    for i, entry in enumerate(shots):
        unknown = set(entry) - allowed
        if unknown:
            raise ShotError(
                f"shot {i + 1} in {path.name}: unknown key(s) {', '.join(sorted(unknown))}"
            )
        for key, choices in (("fracture", FRACTURE_METHODS), ("mode", MODES)):
            if key in entry:
                value = str(entry[key]).upper()
                if value not in choices:
                    raise ShotError(
                        f"shot {i + 1} in {path.name}: {key} '{entry[key]}' is not one of "
                        f"{', '.join(choices)}"
                    )
                entry[key] = value
    return shots


def run_batch(path, out_dir, quiet):
    import shotlib

    shots = load_batch(path)
    for entry in shots:  # every scene must exist before the first one runs
        if not entry.get("blend"):
            shotlib.load_shot(entry.get("scene") or "paper_cube")
    out_dir = Path(out_dir)
    summary = []
    for i, entry in enumerate(shots):
        name = entry.get("name") or f"{i + 1:02d}_{entry.get('scene') or Path(entry['blend']).stem}"
        _progress(quiet, f"batch {i + 1}/{len(shots)}: {name}")
        metrics = run_one({"quiet": quiet, **entry}, out_dir / name)
        summary.append({"name": name, **{k: metrics[k] for k in SUMMARY_KEYS if k in metrics}})
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    return summary


SUMMARY_KEYS = (
    "shot",
    "fragments",
    "frames",
    "hits_before",
    "hits",
    "clip_intrusions_before",
    "clip_intrusions",
    "touched",
    "effort_dv",
    "rebake_max_deviation_m",
    "total_seconds",
)


def main(argv=None):
    try:
        args = build_parser().parse_args(_argv() if argv is None else argv)
        if args.batch:
            run_batch(args.batch, args.out, args.quiet)
        else:
            run_one(vars(args), args.out)
    except ShotError as exc:
        print(f"shot.py: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # CamDodgeError from the add-on is bad input too
        from camdodge_addon.errors import CamDodgeError

        if isinstance(exc, CamDodgeError):
            print(f"shot.py: {exc}", file=sys.stderr)
            return 2
        raise
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.exit(code)
