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
  by k = 3 x their median mass, so both push a typical fragment alike. Its push is
  k / max(tau_c, one frame): inside the reach sphere tau_c is 0, so much of it is that
  floor (``floor_share`` says how much).
- ``paper_floor2``: the same with the floor at two frames, to show how much it matters.
- ``camdodge_nearest``: CamDodge with the paper's escape, out by the nearest frame edge
  (``escape="NEAREST_EDGE"``), everything else as ``camdodge``.
- ``camdodge``: ``dodge()`` with our defaults (reach cone, least push) plus the shot's dodge
  settings.

One rule for every method (``metrics.effort_by_rule``): effort and fragments touched count
pushes on fragments in the air (``effort_dv``, ``touched``), not on debris that has landed
(the controller's own rule); ``effort_all_dv`` and ``touched_all`` count every push. The
dodged methods' pushes are read from the motors' keys, the field's from ``repel_delta_v``.
``clearance_m``: the largest protected radius the run keeps clear (0 hits below it).
Candidates per frame (Fig. 7) are the controller's own record for the dodged methods and,
for the others, a replay of CamDodge's prediction on their bake.

``prepare`` builds the comparison once, ``run_method`` sets one method up on the plain
shot, bakes (a true simulation) and measures it; ``stages/report.py`` says what the results
show. ``scripts/evaluate.py`` adds the command line, figures and renders.
"""

import numpy as np

from ..blender import world
from ..blender.shot import Shot
from ..core import intrusions, metrics
from ..core.camera import camera_space, frame_geometry
from ..core.step_settings import landed_before_step, rooms_below
from ..settings import DodgeOptions
from . import baselines, dodge, pipeline
from . import evaluate as evaluation
from .report import markdown_table, reading, report_markdown  # noqa: F401 (the report text)

METHODS = ("none", "wall", "repel", "paper", "paper_floor2", "camdodge_nearest", "camdodge")
DODGED = ("paper", "paper_floor2", "camdodge_nearest", "camdodge")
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
# The sweep of the protected radius past the shot's own (m).
SWEEP_STEP_M = 0.025
SWEEP_STEPS = 8
REPEL_KEYS = (
    "touched",
    "effort_dv",
    "touched_all",
    "effort_all_dv",
    "repel_first_step_dv",
    "nearest_edge_share",
    "steered_exits",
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
        self.radii = self.shot.radii
        # Kinematic through blast+1 (the launch hand-off): the first free step ends here.
        self.first_dynamic = int(self.shot.blast_frame + 2 - self.frames[0])

    def positions(self):
        return world.read_transforms(self.fragments, self.frames, scene=self.scene)[0]

    def effort(self, positions, delta_v):
        """Effort and touched by the one rule (airborne pushes) and over every push."""
        # The bounding radius stands for the lowest point (no orientations are read here).
        landed = landed_before_step(
            positions, self.radii, self.shot.ground_z, self.first_dynamic - 1, self.fps
        )
        return metrics.effort_by_rule(delta_v, landed), landed

    def clearance(self, positions):
        """The largest protected radius this run keeps clear (m), its slack over the shot's
        safety radius, and the sweep: hits at that radius and in steps of 2.5 cm beyond."""
        value = intrusions.clearance(positions, self.radii, self.cam_positions)
        sweep = [
            [
                round(radius, 4),
                int(
                    intrusions.camera_hits(positions, self.radii, self.cam_positions, radius)[
                        0
                    ].sum()
                ),
            ]
            for radius in self.safety_radius + SWEEP_STEP_M * np.arange(SWEEP_STEPS + 1)
        ]
        return {
            "clearance_m": value,
            "slack_m": value - self.safety_radius,
            "hits_by_radius": sweep,
        }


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
    """Metrics of a repel bake with the field's added velocity as effort, by the one rule."""

    positions = comparison.positions()
    delta_v = baselines.repel_delta_v(
        positions,
        comparison.cam_positions,
        np.array(comparison.masses),
        strength,
        comparison.fps,
        first_dynamic=comparison.first_dynamic,
        plain_positions=plain,
        substeps=comparison.shot.substeps,
        distance_max=REPEL_DISTANCE_MAX_M,
    )
    spent, landed = comparison.effort(positions, delta_v)
    summary = metrics.summarize(
        positions,
        comparison.radii,
        comparison.cam_matrices,
        frame_geometry(comparison.models),
        comparison.fps,
        comparison.safety_radius,
        delta_v=np.where(landed[..., None], 0.0, delta_v),
        plain_positions=plain,
        room_below=rooms_below(
            comparison.shot.step_settings(
                DodgeOptions.from_values(**comparison.dodge_options), 0.0
            ),
            comparison.cam_positions,
            comparison.models,
        ),  # fmt: skip
    )
    first = np.linalg.norm(delta_v[comparison.first_dynamic], axis=-1).sum()
    return {**summary, **spent, "repel_first_step_dv": float(first)}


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
                    if k in REPEL_KEYS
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
        if method in ("paper", "paper_floor2"):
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
                tau_floor_frames=2.0 if method == "paper_floor2" else 1.0,
                escape_floor=False,
                rest_in_way=False,
                escape="NEAREST_EDGE",
                cap_policy="STRICT",
            )
            extra["paper_k_newtons"] = settings["k"]
        elif method == "camdodge_nearest":
            settings["escape"] = "NEAREST_EDGE"
        outcome = dodge.dodge(scene, verify=True, progress=False, **settings)
        extra.update(
            bake_seconds=outcome.control_seconds + outcome.verify_seconds,
            control_seconds=outcome.control_seconds,
            rebake_max_deviation_m=outcome.rebake_max_deviation_m,
            actuated=outcome.actuated,
            warnings=list(outcome.warnings),
            tau_floor_frames=settings.get("tau_floor_frames", 1.0),
            escape_changes=outcome.escape_changes,
            rescued=len(outcome.rescued),
            floor_share=outcome.effort_at_floor_dv / outcome.effort_dv
            if outcome.effort_dv > 0
            else 0.0,
        )
        result = evaluate_state(
            comparison,
            plain,
            mode=settings.get("mode", "CONE"),
            paper_bookkeeping=settings.get("paper_bookkeeping", False),
        )
        # Fig. 7 from the controller itself: its own count at every step of the pass.
        extra["replayed_candidates_per_frame"] = result["candidates_per_frame"]
        extra["candidates_per_frame"] = list(outcome.candidates_per_frame)
        extra["controller_effort_dv"] = outcome.effort_dv
    positions = comparison.positions()
    if method in DODGED:
        delta_v = evaluation.keyed_delta_v(scene, comparison.fragments, comparison.frames)
        extra.update(comparison.effort(positions, delta_v)[0])
    elif method in ("none", "wall"):
        extra.update(effort_all_dv=0.0, touched_all=0)
    result.update(extra)
    result.update(comparison.clearance(positions))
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
    radii = comparison.radii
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
