"""Compare CamDodge with the obvious fixes on one fractured shot: a table and the figures.

    python scripts/evaluate.py --scene paper_cube --json out/eval/metrics.json --report out/eval
    blender -b --python scripts/evaluate.py -- --scene pillar_crane --count 125 --frames 1:48 ...

The methods and how each is set up: ``camdodge_addon/stages/compare.py``.

Writes the JSON (method -> the keys of the shot CLI's metrics.json, plus the tuning used),
and REPORT/report.md with candidates.png (Fig. 7), top_view.png (Fig. 11), pile_up.png,
bars.png and, with --render, views.png (Figs. 9/10: Cycles CPU, none vs camdodge at four
moments around the first near-clip intrusion or hit).
Exit code 0 on success, 2 with one line on stderr for bad input.
"""

import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import shotlib  # noqa: E402, I001  (registers the add-on tree on sys.path)
from shotargs import CliParser, parse_resolution  # noqa: E402
from shotlib import ShotError, blender_stdout_silenced, json_default  # noqa: E402

from camdodge_addon.stages import compare  # noqa: E402
from camdodge_addon.stages.compare import METHODS, markdown_table  # noqa: E402


def build_parser():
    parser = CliParser(prog="evaluate.py", description=__doc__.split("\n")[0])
    parser.add_argument("--scene", default="paper_cube", help="name in scenes/ or a .py path")
    parser.add_argument("--methods", default=",".join(METHODS), help="comma-separated")
    parser.add_argument("--count", type=int, help="fragments (overrides the shot)")
    parser.add_argument("--frames", help="START:END (overrides the shot)")
    parser.add_argument("--json", help="write the per-method metrics here")
    parser.add_argument("--report", help="folder for report.md and the figures")
    parser.add_argument("--blend", help="save the camdodge result to this .blend")
    parser.add_argument("--render", action="store_true", help="views.png (Cycles, CPU)")
    parser.add_argument("--resolution", default="320x180", help="WxH for --render")
    parser.add_argument("--samples", type=int, default=8, help="Cycles samples for --render")
    parser.add_argument(
        "--repel-acceleration", type=float, help="fix the field (m/s^2 at 1 m), no tuning"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    return parser


def parse_methods(text):
    methods = [m.strip().lower() for m in text.split(",") if m.strip()]
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise ShotError(f"unknown method '{unknown[0]}' (use {', '.join(METHODS)})")
    if not methods:
        raise ShotError("no methods given")
    # The plain bake runs first: the others' drift is measured against it.
    return sorted(dict.fromkeys(methods), key=METHODS.index)


def _log(quiet, text):
    if not quiet:
        print(f"evaluate: {text}", file=sys.stderr, flush=True)


# --- renders ----------------------------------------------------------------------------------


def render_views(shot, folder, frames, resolution, samples):
    from camdodge_addon.stages import render

    return render.render(
        shot.scene, folder, frames=frames, resolution=resolution, samples=samples, progress=False
    )


# --- report ------------------------------------------------------------------------------------


def write_report(folder, scene_name, results, arrays, views):
    """report.md and the figures; returns the written paths."""
    import figures

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    fps = arrays["fps"]
    # The dodged methods' curves are their controllers' own record; none's is a replay.
    labels = {
        "none": "none (CamDodge's prediction replayed on the plain bake)",
        "paper": "paper (its controller)",
        "camdodge": "camdodge (its controller)",
    }
    wanted = [m for m in labels if m in results]
    if wanted:
        written.append(
            figures.candidates_plot(
                folder / "candidates.png",
                {labels[m]: results[m]["candidates_per_frame"] for m in wanted},
                fps,
            )
        )
    if "none" in arrays["positions"] and "camdodge" in arrays["positions"]:
        written.append(
            figures.top_view(
                folder / "top_view.png",
                arrays["positions"]["none"],
                arrays["positions"]["camdodge"],
                arrays["cam_positions"],
                arrays["steered"],
            )
        )
    piles = {
        m: arrays["pile_up"][m] for m in ("wall", "none", "camdodge") if m in arrays["pile_up"]
    }
    if piles:
        written.append(figures.pile_up_plot(folder / "pile_up.png", piles, fps))
    written.append(
        figures.bar_table(
            folder / "bars.png",
            {
                m: {
                    "hits": r["hits"],
                    "clip intrusions": r["clip_intrusions"],
                    "effort in the air (m/s)": r["effort_dv"],
                }
                for m, r in results.items()
            },
        )
    )
    if views:
        written.append(figures.views_grid(folder / "views.png", views["rows"], views["titles"]))
    images = "\n".join(f"![{Path(p).stem}]({Path(p).name})" for p in written)
    text = compare.report_markdown(scene_name, results, fps, arrays["safety_radius"], images)
    path = folder / "report.md"
    path.write_text(text)
    written.insert(0, str(path))
    return written


# --- the run ------------------------------------------------------------------------------------


def run(options):
    """Run the evaluation from parsed options; returns (results dict, report paths)."""
    from shotargs import shot_settings

    quiet = options.quiet
    methods = parse_methods(options.methods)
    resolution = parse_resolution(options.resolution, ShotError)
    if options.samples < 1:
        raise ShotError(f"--samples must be at least 1, not {options.samples}")
    if options.repel_acceleration is not None and options.repel_acceleration <= 0:
        raise ShotError("--repel-acceleration must be > 0")
    module = shotlib.load_shot(options.scene)
    shot = shot_settings(module.SHOT, {"count": options.count, "frames": options.frames})
    name = Path(module.__file__).stem

    def log(text):
        _log(quiet, text)

    began = time.perf_counter()
    with blender_stdout_silenced():
        scene, obj = shotlib.build_shot(module)
        shot_state = compare.prepare(scene, obj, shot, progress=False)
        plain = shot_state.positions()
    log(
        f"{name}: {len(shot_state.fragments)} fragments, {len(shot_state.frames)} frames, "
        f"fractured in {shot_state.fracture_seconds:.1f} s"
    )
    views = {"rows": {}, "titles": None} if options.render else None

    def after(method, results, plain):
        """Renders and the saved .blend need the method's bake still in the cache."""
        if options.render and method in ("none", "camdodge"):
            if views["titles"] is None:
                frames = compare.view_frames(shot_state, results.get("none", {}), plain)
                views["titles"], views["frames"] = [f"frame {f}" for f in frames], frames
            label = "without dodge" if method == "none" else "with CamDodge"
            t = time.perf_counter()
            with blender_stdout_silenced():
                views["rows"][label] = render_views(
                    shot_state,
                    Path(options.report or "out/evaluate") / "renders" / method,
                    views["frames"],
                    resolution,
                    options.samples,
                )
            log(f"{method}: rendered frames {views['frames']} ({time.perf_counter() - t:.1f} s)")
        if method == "camdodge" and options.blend:
            import bpy

            Path(options.blend).parent.mkdir(parents=True, exist_ok=True)
            with blender_stdout_silenced():
                bpy.ops.wm.save_as_mainfile(
                    filepath=str(Path(options.blend).resolve()), copy=True, compress=True
                )
            log(f"saved {options.blend}")

    with blender_stdout_silenced():
        results, arrays = compare.run_methods(
            shot_state, methods, plain, vars(options), log, after=after
        )
    if views is not None and len(views["rows"]) == 0:
        views = None
    total = time.perf_counter() - began
    payload = {"scene": name, "total_seconds": total, "methods": results}
    if options.json:
        Path(options.json).parent.mkdir(parents=True, exist_ok=True)
        Path(options.json).write_text(json.dumps(payload, indent=2, default=json_default))
    written = []
    if options.report:
        written = write_report(options.report, name, results, arrays, views)
    log(f"done in {total:.1f} s")
    return payload, written


def _argv():
    argv = sys.argv
    return argv[argv.index("--") + 1 :] if "--" in argv else argv[1:]


def main(argv=None):
    try:
        options = build_parser().parse_args(_argv() if argv is None else argv)
        payload, _ = run(options)
    except ShotError as exc:
        print(f"evaluate.py: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:
        from camdodge_addon.errors import CamDodgeError

        if isinstance(exc, CamDodgeError):
            print(f"evaluate.py: {exc}", file=sys.stderr)
            return 2
        raise
    print(markdown_table(payload["methods"]))
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    # The 4.2 wheel segfaults in its own exit handlers after a dodge (motors in the file);
    # the work is done and written, so leave without them.
    os._exit(code)
