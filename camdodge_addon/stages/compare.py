"""Compare CamDodge with the obvious fixes on one fractured shot, by the same measure.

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

``prepare`` builds the comparison once, ``run_method`` sets one method up on the plain
shot, bakes (a true simulation) and measures it; ``markdown_table`` and ``reading`` say
what the results show. ``scripts/evaluate.py`` adds the command line, figures and renders.
"""

import numpy as np

from ..blender import world
from ..blender.shot import Shot, bounding_radii
from ..core import metrics
from ..core.camera import camera_space, frame_geometry
from ..settings import DodgeOptions
from . import baselines, dodge, pipeline
from . import evaluate as evaluation

METHODS = ("none", "wall", "repel", "paper", "camdodge")
# Our default steering strength, m/s^2 per unit of 1/tau (DodgeOptions.k).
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


class Comparison:
    """The fractured, exploded shot every method runs on, and what it is measured with."""

    def __init__(self, scene, shot_settings, fracture_seconds, first_bake_seconds):
        self.shot = Shot.open(scene)
        self.scene = scene
        self.settings = shot_settings
        self.fracture_seconds = fracture_seconds
        self.first_bake_seconds = first_bake_seconds
        self.fragments = self.shot.fragments
        self.frames = list(self.shot.frames)
        self.fps = self.shot.fps
        self.masses = list(self.shot.masses)
        track = self.shot.track
        self.cam_positions, self.cam_matrices, self.models = (
            track.positions,
            track.matrices,
            track.models,
        )
        self.dodge_options = dict(shot_settings.get("dodge", {}))
        self.safety_radius = DodgeOptions.from_values(
            {k: v for k, v in self.dodge_options.items() if k in DodgeOptions.names()}
        ).safety_radius

    def positions(self):
        return world.read_transforms(self.fragments, self.frames, scene=self.scene)[0]


def prepare(scene, obj, shot_settings, progress):
    """Fracture, explode and bake once, with the settings exactly as the shot CLI does."""
    extras = pipeline.apply_settings(scene, shot_settings)
    report = pipeline.make_camera_safe(
        obj,
        scene,
        fracture_options=extras["fracture"],
        explosion_options={"frame_end": scene.frame_end, **extras["explosion"]},
        run_dodge=False,
        progress=progress,
    )
    return Comparison(scene, shot_settings, report.fracture_seconds, report.bake_seconds)


def restore_plain(scene):
    """Remove every method's traces: dodge motors and keys, wall, field; frees the cache."""

    dodge.clear_dodge(scene, bake=False, progress=False)
    baselines.remove_baselines(scene)
    world.free_bake(scene)


def bake(scene):

    return world.bake(scene, progress=False).seconds


def wall_size(scene, camera, distance, safety_radius):
    """The artist's wall: the frame at ``distance`` plus a protected sphere's diameter on
    every side, since debris aimed at the lens from off-axis passes outside the frame."""

    half_width, half_height = baselines.frame_half_extents(scene, camera, distance)
    return (2 * (half_width + 2 * safety_radius), 2 * (half_height + 2 * safety_radius))


def evaluate_state(comparison, plain, mode="CONE", paper_bookkeeping=False):

    options = {
        k: comparison.dodge_options[k]
        for k in ("safety_radius", "camera_speed")
        if k in comparison.dodge_options
    }
    return evaluation.evaluate(
        comparison.scene,
        plain_positions=plain,
        mode=mode,
        paper_bookkeeping=paper_bookkeeping,
        **options,
    )


def repel_metrics(comparison, strength, plain):
    """Metrics of a repel bake with the field's added velocity as effort."""

    positions = comparison.positions()
    blast = comparison.scene.camdodge.explosion.start_frame
    # Kinematic through blast+1 (the launch hand-off): fields act from the next step on.
    dynamic = np.repeat(
        (np.array(comparison.frames) >= blast + 2)[:, None], len(comparison.fragments), 1
    )
    delta_v = baselines.repel_delta_v(
        positions,
        comparison.cam_positions,
        np.array(comparison.masses),
        strength,
        comparison.fps,
        distance_max=REPEL_DISTANCE_MAX_M,
        dynamic=dynamic,
    )
    summary = metrics.summarize(
        positions,
        bounding_radii(comparison.fragments),
        comparison.cam_matrices,
        frame_geometry(comparison.models),
        comparison.fps,
        comparison.safety_radius,
        delta_v=delta_v,
        plain_positions=plain,
    )
    return summary


def run_method(method, comparison, plain, options, log):
    """Set up ``method`` on the plain comparison, bake, measure; returns its metrics dict."""

    scene = comparison.scene
    restore_plain(scene)
    extra = {"rebake_max_deviation_m": None, "control_seconds": 0.0}
    if method == "none":
        extra["bake_seconds"] = bake(scene)
        result = evaluate_state(comparison, plain)
    elif method == "wall":
        size = wall_size(scene, scene.camera, WALL_DISTANCE_M, comparison.safety_radius)
        baselines.add_wall(scene, distance=WALL_DISTANCE_M, size=size)
        extra["bake_seconds"] = bake(scene)
        result = evaluate_state(comparison, plain)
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
            result = evaluate_state(comparison, plain)
            result.update(
                {
                    k: v
                    for k, v in repel_metrics(comparison, strength, plain).items()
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
        settings = dict(comparison.dodge_options)
        if method == "paper":
            median_mass = float(sorted(comparison.masses)[len(comparison.masses) // 2])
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
            comparison,
            plain,
            mode=settings.get("mode", "CONE"),
            paper_bookkeeping=settings.get("paper_bookkeeping", False),
        )
    result.update(extra)
    result["method"] = method
    result["fracture_seconds"] = comparison.fracture_seconds
    return result


# --- renders ------------------------------------------------------------------------------------


def view_frames(comparison, plain_metrics, plain):
    """Four frames around the moment the plain bake goes wrong: the frame where most
    fragments straddle the near-clip plane inside the frame (the cut), else the first hit."""

    geometry = frame_geometry(comparison.models)
    local = camera_space(plain, comparison.cam_matrices)
    depth = local[..., 2]
    radii = bounding_radii(comparison.fragments)
    half_w = np.broadcast_to(geometry.half_width, depth.shape[:1])[:, None]
    half_h = np.broadcast_to(geometry.half_height, depth.shape[:1])[:, None]
    clip = np.broadcast_to(geometry.clip_start, depth.shape[:1])[:, None]
    reach = np.maximum(depth, clip)
    cut = (
        (np.abs(depth - clip) <= radii)
        & (np.abs(local[..., 0]) <= half_w * reach + radii)
        & (np.abs(local[..., 1]) <= half_h * reach + radii)
    ).sum(1)
    first = comparison.frames[0]
    if cut.max() > 0:
        event = int(np.argmax(cut))
    elif plain_metrics.get("first_hit_frame") is not None:
        event = int(plain_metrics["first_hit_frame"])
    else:
        event = len(comparison.frames) // 3
    blast = comparison.scene.camdodge.explosion.start_frame - first
    start = max(blast + 2, event - 9)
    picks = np.linspace(start, event, 3).round().astype(int).tolist()
    picks.append(min(event + 3, len(comparison.frames) - 1))
    picks = sorted(set(picks))
    while len(picks) < 4:  # very short shots
        picks.append(min(picks[-1] + 1, len(comparison.frames) - 1))
    return [first + i for i in picks]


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


def pile_up_per_frame(comparison, positions):

    return metrics.pile_up(positions, comparison.cam_matrices, 0.5, 2.0, 0.5, comparison.fps)[
        "per_frame"
    ]


def steered_mask(comparison):

    delta_v = evaluation.keyed_delta_v(comparison.scene, comparison.fragments, comparison.frames)
    return np.linalg.norm(delta_v, axis=-1).max(0) > 0


def run_methods(comparison, methods, plain, options, log, after=None):
    """Every method in turn on the same shot; returns (results, arrays for the figures).

    ``after(method, results, plain)`` runs while that method's bake is in the cache (renders,
    saving the file). ``options``: ``repel_acceleration`` fixes the field (no tuning).
    """
    import time

    results = {}
    arrays = {
        "positions": {},
        "pile_up": {},
        "fps": comparison.fps,
        "cam_positions": comparison.cam_positions,
        "safety_radius": comparison.safety_radius,
        "steered": np.zeros(len(comparison.fragments), dtype=bool),
    }
    for method in methods:
        began = time.perf_counter()
        result = run_method(method, comparison, plain, options, log)
        positions = comparison.positions()
        result["seconds"] = time.perf_counter() - began
        results[method] = result
        arrays["positions"][method] = positions
        arrays["pile_up"][method] = pile_up_per_frame(comparison, positions)
        if method == "camdodge":
            arrays["steered"] = steered_mask(comparison)
        log(
            f"{method}: {result['hits']} hit(s), {result['clip_intrusions']} clip intrusion(s), "
            f"{result['touched']} touched, effort {result['effort_dv']:.3g} m/s "
            f"({result['seconds']:.1f} s)"
        )
        if after is not None:
            after(method, results, plain)
    return results, arrays


def report_markdown(scene_name, results, fps, safety_radius, images=""):
    """report.md: the table, what it shows, what the columns mean, and the figures."""
    first = next(iter(results.values()))
    return (
        f"# CamDodge evaluation: {scene_name}\n\n"
        f"{first['fragments']} fragments, {first['frames']} frames at {fps:g} fps; "
        f"protected sphere {safety_radius} m. The same fractured shot for every "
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
