"""Compare CamDodge with the obvious fixes on one fractured shot: a table and the figures.

    python scripts/evaluate.py --scene paper_cube --json out/eval/metrics.json --report out/eval
    blender -b --python scripts/evaluate.py -- --scene pillar_crane --count 125 --frames 1:48 ...

Every method runs on the SAME fragments and the same launch: the shot is built, fractured
and exploded once; per method the plain state is restored (dodge keys and baseline objects
removed), the method is set up, the shot is baked and measured. Methods:

- ``none``: the plain bake.
- ``wall``: an invisible passive box riding on the camera (``baselines.add_wall``), sized as
  an artist would to shield the lens: the frame at the wall's distance plus a protected
  sphere's diameter on every side (see ``wall_size``). Its flaw: debris piles up on it.
- ``repel``: a repelling FORCE field at the camera (``baselines.add_repel_field``), tuned as
  an artist would: raised step by step (``REPEL_LADDER_MPS2``, acceleration at 1 m from the
  lens on a median fragment) until the camera is clear, stopping at the strongest that
  still reads as a gust (``REPEL_PLAUSIBLE_MAX_MPS2``). Effort from ``repel_delta_v``.
- ``paper``: the paper's exact method: reach sphere, candidates tested at the blast and then
  only re-tested (frozen set), current position's nearest edge, F = k/tau_c newtons, no cap,
  no margin. The paper's k is a force; ours (3 m/s^2 per kg) is matched to these fragments
  by k = 3 x their median mass, so both push a typical fragment alike.
- ``camdodge``: ``dodge()`` with our defaults (reach cone) plus the shot's dodge settings.

Writes the JSON (method -> the keys of the shot CLI's metrics.json, plus the tuning used),
and REPORT/report.md with candidates.png (Fig. 7), top_view.png (Fig. 11), pile_up.png,
bars.png and, with --render, views.png (Figs. 9/10: Cycles CPU, none vs camdodge at four
moments around the first near-clip intrusion or hit).
Exit code 0 on success, 2 with one line on stderr for bad input.
"""

import argparse
import contextlib
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from shotlib import ShotError  # noqa: E402

METHODS = ("none", "wall", "repel", "paper", "camdodge")
# Our default steering strength, m/s^2 per unit of 1/tau (dodge.DodgeSettings.k).
CAMDODGE_K = 3.0
# The wall stands this far in front of the lens (m), well beyond the near clip.
WALL_DISTANCE_M = 0.6
# The artist's ladder for the repelling field (m/s^2 at 1 m on a median fragment). Past
# about 3 g debris visibly bounces off an invisible bubble around the lens.
REPEL_LADDER_MPS2 = (2.5, 5.0, 10.0, 20.0, 30.0)
REPEL_PLAUSIBLE_MAX_MPS2 = 30.0
REPEL_DISTANCE_MAX_M = 2.0
# "No cap" for the paper method (newtons): the push is already bounded by tau >= 1 frame.
PAPER_CAP_N = 1e9
TABLE_KEYS = (
    "hits",
    "clip_intrusions",
    "touched",
    "effort_dv",
    "nearest_edge_share",
    "pile_up_max",
    "untouched_drift_max_m",
    "bake_seconds",
    "control_seconds",
)


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise ShotError(message)


def build_parser():
    parser = _Parser(prog="evaluate.py", description=__doc__.split("\n")[0])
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


@contextlib.contextmanager
def blender_stdout_silenced(enabled=True):
    """Blender's bake prints a line per frame on the C stdout; keep it out of the table."""
    if not enabled:
        yield
        return
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


# --- the shot -----------------------------------------------------------------------------------


class Shot:
    """The fractured, exploded shot and the scene data every method is measured with."""

    def __init__(self, scene, shot, fracture_seconds, first_bake_seconds):
        from camdodge_addon import dodge
        from camdodge_addon.track import camera_track

        self.scene = scene
        self.settings = shot
        self.fracture_seconds = fracture_seconds
        self.first_bake_seconds = first_bake_seconds
        self.fragments = dodge.shot_fragments(scene)
        self.frames = list(range(scene.frame_start, scene.frame_end + 1))
        self.fps = dodge.scene_fps(scene)
        self.masses = [o.rigid_body.mass for o in self.fragments]
        self.cam_positions, self.cam_matrices, self.models = camera_track(
            scene, scene.camera, self.frames
        )
        self.dodge_options = dict(shot.get("dodge", {}))
        self.safety_radius = self.dodge_options.get("safety_radius", 0.35)

    def positions(self):
        from camdodge_addon import explosion

        return explosion.read_transforms(self.fragments, self.frames, scene=self.scene)[0]


def prepare_shot(scene, obj, shot, progress):
    """Fracture, explode and bake once, with the settings exactly as shotlib.run_shot."""
    import shotlib

    from camdodge_addon import pipeline

    extras = shotlib.apply_shot(scene, shot)
    report = pipeline.make_camera_safe(
        obj,
        scene,
        fracture_options=extras["fracture"],
        explosion_options={"frame_end": scene.frame_end, **extras["explosion"]},
        run_dodge=False,
        progress=progress,
    )
    return Shot(scene, shot, report.fracture_seconds, report.bake_seconds)


def restore_plain(scene):
    """Remove every method's traces: dodge motors and keys, wall, field; frees the cache."""
    from camdodge_addon import baselines, dodge, explosion

    dodge.clear_dodge(scene, bake=False, progress=False)
    baselines.remove_baselines(scene)
    explosion.free_bake(scene)


def bake(scene):
    from camdodge_addon import explosion

    return explosion.bake(scene, progress=False).seconds


def wall_size(scene, camera, distance, safety_radius):
    """The artist's wall: the frame at ``distance`` plus a protected sphere's diameter on
    every side, since debris aimed at the lens from off-axis passes outside the frame."""
    from camdodge_addon import baselines

    half_width, half_height = baselines.frame_half_extents(scene, camera, distance)
    return (2 * (half_width + 2 * safety_radius), 2 * (half_height + 2 * safety_radius))


def evaluate_state(shot, plain, mode="CONE", paper_bookkeeping=False):
    from camdodge_addon import evaluation

    options = {
        k: shot.dodge_options[k]
        for k in ("safety_radius", "camera_speed")
        if k in shot.dodge_options
    }
    return evaluation.evaluate(
        shot.scene,
        plain_positions=plain,
        mode=mode,
        paper_bookkeeping=paper_bookkeeping,
        **options,
    )


def repel_metrics(shot, strength, plain):
    """Metrics of a repel bake with the field's added velocity as effort."""
    import numpy as np

    from camdodge_addon import baselines
    from camdodge_addon.core import metrics
    from camdodge_addon.dodge import bounding_radii
    from camdodge_addon.track import frame_geometry

    positions = shot.positions()
    blast = shot.scene.camdodge.explosion.start_frame
    # Kinematic through blast+1 (the launch hand-off): fields act from the next step on.
    dynamic = np.repeat((np.array(shot.frames) >= blast + 2)[:, None], len(shot.fragments), 1)
    delta_v = baselines.repel_delta_v(
        positions,
        shot.cam_positions,
        np.array(shot.masses),
        strength,
        shot.fps,
        distance_max=REPEL_DISTANCE_MAX_M,
        dynamic=dynamic,
    )
    summary = metrics.summarize(
        positions,
        bounding_radii(shot.fragments),
        shot.cam_matrices,
        frame_geometry(shot.models),
        shot.fps,
        shot.safety_radius,
        delta_v=delta_v,
        plain_positions=plain,
    )
    return summary


def run_method(method, shot, plain, options, log):
    """Set up ``method`` on the plain shot, bake, measure; returns its metrics dict."""
    from camdodge_addon import baselines, dodge

    scene = shot.scene
    restore_plain(scene)
    extra = {"rebake_max_deviation_m": None, "control_seconds": 0.0}
    if method == "none":
        extra["bake_seconds"] = bake(scene)
        result = evaluate_state(shot, plain)
    elif method == "wall":
        size = wall_size(scene, scene.camera, WALL_DISTANCE_M, shot.safety_radius)
        baselines.add_wall(scene, distance=WALL_DISTANCE_M, size=size)
        extra["bake_seconds"] = bake(scene)
        result = evaluate_state(shot, plain)
        extra["wall_size_m"] = [round(s, 3) for s in size]
        extra["wall_distance_m"] = WALL_DISTANCE_M
    elif method == "repel":
        ladder = (
            [options["repel_acceleration"]]
            if options.get("repel_acceleration")
            else REPEL_LADDER_MPS2
        )
        tuning = []
        seconds = 0.0
        for acceleration in ladder:
            restore_plain(scene)
            field = baselines.add_repel_field(
                scene, acceleration=acceleration, distance_max=REPEL_DISTANCE_MAX_M
            )
            strength = field.field.strength
            seconds = bake(scene)
            result = evaluate_state(shot, plain)
            result.update(
                {
                    k: v
                    for k, v in repel_metrics(shot, strength, plain).items()
                    if k in ("touched", "effort_dv", "nearest_edge_share", "steered_exits")
                }
            )
            tuning.append({"acceleration_mps2": acceleration, "hits": result["hits"]})
            log(f"  repel at {acceleration:g} m/s^2: {result['hits']} hit(s)")
            if result["hits"] == 0 or acceleration >= REPEL_PLAUSIBLE_MAX_MPS2:
                break
        extra.update(
            bake_seconds=seconds,
            repel_acceleration_mps2=acceleration,
            repel_strength=strength,
            repel_tuning=tuning,
        )
    else:
        settings = dict(shot.dodge_options)
        if method == "paper":
            median_mass = float(sorted(shot.masses)[len(shot.masses) // 2])
            settings.update(
                mode="SPHERE",
                paper_bookkeeping=True,
                use_impact_point=False,
                scale_by_mass=False,
                k=settings.get("k", CAMDODGE_K) * median_mass,
                cap=PAPER_CAP_N,
                cap_mode="FORCE",
                margin=0.0,
            )
            extra["paper_k_newtons"] = settings["k"]
        outcome = dodge.dodge(scene, verify=True, progress=False, **settings)
        extra.update(
            bake_seconds=outcome.control_seconds + outcome.verify_seconds,
            control_seconds=outcome.control_seconds,
            rebake_max_deviation_m=outcome.rebake_max_deviation_m,
            actuated=outcome.actuated,
            controller_candidates_per_frame=outcome.candidates_per_frame,
            warnings=list(outcome.warnings),
        )
        result = evaluate_state(
            shot,
            plain,
            mode=settings.get("mode", "CONE"),
            paper_bookkeeping=settings.get("paper_bookkeeping", False),
        )
    result.update(extra)
    result["method"] = method
    result["fracture_seconds"] = shot.fracture_seconds
    return result


# --- renders ------------------------------------------------------------------------------------


def view_frames(shot, plain_metrics, plain):
    """Four frames around the moment the plain bake goes wrong: the frame where most
    fragments straddle the near-clip plane inside the frame (the cut), else the first hit."""
    import numpy as np

    from camdodge_addon.core.metrics import camera_space
    from camdodge_addon.dodge import bounding_radii
    from camdodge_addon.track import frame_geometry

    geometry = frame_geometry(shot.models)
    local = camera_space(plain, shot.cam_matrices)
    depth = local[..., 2]
    radii = bounding_radii(shot.fragments)
    half_w = np.broadcast_to(geometry.half_width, depth.shape[:1])[:, None]
    half_h = np.broadcast_to(geometry.half_height, depth.shape[:1])[:, None]
    clip = np.broadcast_to(geometry.clip_start, depth.shape[:1])[:, None]
    reach = np.maximum(depth, clip)
    cut = (
        (np.abs(depth - clip) <= radii)
        & (np.abs(local[..., 0]) <= half_w * reach + radii)
        & (np.abs(local[..., 1]) <= half_h * reach + radii)
    ).sum(1)
    first = shot.frames[0]
    if cut.max() > 0:
        event = int(np.argmax(cut))
    elif plain_metrics.get("first_hit_frame") is not None:
        event = int(plain_metrics["first_hit_frame"])
    else:
        event = len(shot.frames) // 3
    blast = shot.scene.camdodge.explosion.start_frame - first
    start = max(blast + 2, event - 9)
    picks = np.linspace(start, event, 3).round().astype(int).tolist()
    picks.append(min(event + 3, len(shot.frames) - 1))
    picks = sorted(set(picks))
    while len(picks) < 4:  # very short shots
        picks.append(min(picks[-1] + 1, len(shot.frames) - 1))
    return [first + i for i in picks]


def render_views(shot, folder, frames, resolution, samples):
    from camdodge_addon import render

    return render.render(
        shot.scene, folder, frames=frames, resolution=resolution, samples=samples, progress=False
    )


# --- report ------------------------------------------------------------------------------------


def _cell(value):
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def markdown_table(results):
    header = "| method | " + " | ".join(TABLE_KEYS) + " |"
    rule = "|---|" + "---|" * len(TABLE_KEYS)
    rows = [
        f"| {m} | " + " | ".join(_cell(r.get(k)) for k in TABLE_KEYS) + " |"
        for m, r in results.items()
    ]
    return "\n".join([header, rule, *rows])


def reading(results, scene_name):
    """A few sentences that say what the table shows."""
    lines = []
    none, cam = results.get("none"), results.get("camdodge")
    if none:
        lines.append(
            f"Unsteered, {none['hits']} fragment(s) enter the camera's protected sphere and "
            f"{none['clip_intrusions']} cross the near-clip region (drawn cut open)."
        )
    if cam:
        lines.append(
            f"CamDodge: {cam['hits']} hit(s), {cam['clip_intrusions']} clip intrusion(s), "
            f"touching {cam['touched']} of {cam['fragments']} fragments with "
            f"{cam['effort_dv']:.3g} m/s of added velocity in all; "
            f"{_share(cam['nearest_edge_share'])} of the steered fragments leave the frame "
            "through the nearest edge."
        )
    wall = results.get("wall")
    if wall:
        lines.append(
            f"The wall ({wall['wall_size_m'][0]:.2f} m x {wall['wall_size_m'][1]:.2f} m at "
            f"{wall['wall_distance_m']} m) leaves {wall['hits']} hit(s) but up to "
            f"{wall['pile_up_max']} fragment(s) pile up in mid-air in front of the lens "
            "(its effort is collisions, not measured here)."
        )
    repel = results.get("repel")
    if repel:
        ratio = repel["effort_dv"] / cam["effort_dv"] if cam and cam["effort_dv"] > 0 else None
        lines.append(
            f"The repelling field, tuned to {repel['repel_acceleration_mps2']:g} m/s^2 at 1 m, "
            f"leaves {repel['hits']} hit(s) and pushes {repel['touched']} fragments with "
            f"{repel['effort_dv']:.3g} m/s"
            + (f" ({ratio:.1f}x CamDodge's effort)." if ratio else ".")
        )
    paper = results.get("paper")
    if paper:
        lines.append(
            f"The paper's settings (reach sphere, frozen candidates, k = "
            f"{paper['paper_k_newtons']:.3g} N): {paper['hits']} hit(s), "
            f"{paper['clip_intrusions']} clip intrusion(s), {paper['touched']} fragments touched"
            + (f" against CamDodge's {cam['touched']}." if cam else ".")
        )
    return " ".join(lines)


def _share(value):
    return "-" if value is None else f"{100 * value:.0f}%"


def write_report(folder, scene_name, results, arrays, views):
    """report.md and the figures; returns the written paths."""
    import figures

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    fps = arrays["fps"]
    wanted = [m for m in ("none", "paper", "camdodge") if m in results]
    if wanted:
        written.append(
            figures.candidates_plot(
                folder / "candidates.png",
                {m: results[m]["candidates_per_frame"] for m in wanted},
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
                    "effort (m/s)": r["effort_dv"],
                }
                for m, r in results.items()
            },
        )
    )
    if views:
        written.append(figures.views_grid(folder / "views.png", views["rows"], views["titles"]))
    images = "\n".join(f"![{Path(p).stem}]({Path(p).name})" for p in written)
    first = next(iter(results.values()))
    text = (
        f"# CamDodge evaluation: {scene_name}\n\n"
        f"{first['fragments']} fragments, {first['frames']} frames at {fps:g} fps; "
        f"protected sphere {arrays['safety_radius']} m. The same fractured shot for every "
        "method.\n\n"
        f"{markdown_table(results)}\n\n"
        f"{reading(results, scene_name)}\n\n"
        "effort_dv: velocity added by the method (m/s, summed over fragments); "
        "touched: fragments it pushed; nearest_edge_share: of those, the share leaving the "
        "frame through the edge nearest to them when first pushed; pile_up_max: most "
        "fragments lingering slowly in front of the lens in one frame; "
        "untouched_drift_max_m: how far fragments never pushed moved from the plain bake.\n\n"
        f"{images}\n"
    )
    path = folder / "report.md"
    path.write_text(text)
    written.insert(0, str(path))
    return written


# --- the run ------------------------------------------------------------------------------------


def _resolution(text):
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ShotError(f"bad resolution '{text}': use WIDTHxHEIGHT, e.g. 320x180") from None
    if width <= 0 or height <= 0:
        raise ShotError(f"bad resolution '{text}': both sides must be positive")
    return width, height


def run(options):
    """Run the evaluation from parsed options; returns (results dict, report paths)."""
    import numpy as np
    import shotlib
    from shot import shot_settings

    quiet = options.quiet
    methods = parse_methods(options.methods)
    resolution = _resolution(options.resolution)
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
        shot_state = prepare_shot(scene, obj, shot, progress=False)
        plain = shot_state.positions()
    log(
        f"{name}: {len(shot_state.fragments)} fragments, {len(shot_state.frames)} frames, "
        f"fractured in {shot_state.fracture_seconds:.1f} s"
    )
    results = {}
    arrays = {
        "positions": {},
        "pile_up": {},
        "fps": shot_state.fps,
        "cam_positions": shot_state.cam_positions,
        "safety_radius": shot_state.safety_radius,
        "steered": np.zeros(len(shot_state.fragments), dtype=bool),
    }
    views = {"rows": {}, "titles": None} if options.render else None
    frames_to_render = None
    for method in methods:
        t = time.perf_counter()
        with blender_stdout_silenced():
            result = run_method(method, shot_state, plain, vars(options), log)
            positions = shot_state.positions()
        result["seconds"] = time.perf_counter() - t
        results[method] = result
        arrays["positions"][method] = positions
        arrays["pile_up"][method] = _pile_up_per_frame(shot_state, positions)
        if method == "camdodge":
            arrays["steered"] = _steered_mask(shot_state)
        log(
            f"{method}: {result['hits']} hit(s), {result['clip_intrusions']} clip intrusion(s), "
            f"{result['touched']} touched, effort {result['effort_dv']:.3g} m/s "
            f"({result['seconds']:.1f} s)"
        )
        if options.render and method in ("none", "camdodge"):
            if frames_to_render is None:
                frames_to_render = view_frames(shot_state, results.get("none", {}), plain)
                views["titles"] = [f"frame {f}" for f in frames_to_render]
            label = "without dodge" if method == "none" else "with CamDodge"
            t = time.perf_counter()
            with blender_stdout_silenced():
                paths = render_views(
                    shot_state,
                    Path(options.report or "out/evaluate") / "renders" / method,
                    frames_to_render,
                    resolution,
                    options.samples,
                )
            views["rows"][label] = paths
            log(f"{method}: rendered frames {frames_to_render} ({time.perf_counter() - t:.1f} s)")
        if method == "camdodge" and options.blend:
            import bpy

            Path(options.blend).parent.mkdir(parents=True, exist_ok=True)
            with blender_stdout_silenced():
                bpy.ops.wm.save_as_mainfile(
                    filepath=str(Path(options.blend).resolve()), copy=True, compress=True
                )
            log(f"saved {options.blend}")
    if views is not None and len(views["rows"]) == 0:
        views = None
    total = time.perf_counter() - began
    payload = {"scene": name, "total_seconds": total, "methods": results}
    if options.json:
        Path(options.json).parent.mkdir(parents=True, exist_ok=True)
        Path(options.json).write_text(json.dumps(payload, indent=2, default=_json_default))
    written = []
    if options.report:
        written = write_report(options.report, name, results, arrays, views)
    log(f"done in {total:.1f} s")
    return payload, written


def _json_default(value):
    import numpy as np

    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return float(value)


def _pile_up_per_frame(shot, positions):
    from camdodge_addon.core import metrics

    return metrics.pile_up(positions, shot.cam_matrices, 0.5, 2.0, 0.5, shot.fps)["per_frame"]


def _steered_mask(shot):
    import numpy as np

    from camdodge_addon.evaluation import keyed_delta_v

    delta_v = keyed_delta_v(shot.scene, shot.fragments, shot.frames)
    return np.linalg.norm(delta_v, axis=-1).max(0) > 0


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
