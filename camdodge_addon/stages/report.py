"""The comparison's report text: the table, a reading of it, what the columns mean.

bpy-free: it reads the dicts ``compare.run_methods`` returns (method -> metrics).
"""

from ..core.metrics import EFFORT_RULE

TABLE_KEYS = (
    "hits",
    "clip_intrusions",
    "touched",
    "effort_dv",
    "touched_all",
    "effort_all_dv",
    "clearance_m",
    "nearest_edge_share",
    "peak_accel_median_mps2",
    "peak_accel_max_mps2",
    "rescued",
    "pile_up_max",
    "untouched_drift_max_m",
    "bake_seconds",
    "control_seconds",
)

COLUMNS = (
    f"effort_dv, touched: velocity added by the method (m/s, summed over fragments) and the "
    f"fragments it pushed, by one rule for every method ({EFFORT_RULE}): pushes on "
    "fragments in the air, not on debris that has landed (the controller's own rule: its "
    "lowest point came within 2 cm of the ground); effort_all_dv, touched_all: every push, "
    "landed debris included. The dodged methods' pushes are read from their motors' keys, "
    "the field's are its formula from the second free step on and, in the first, the "
    "velocity it gained over the plain bake, measured from the trajectories. "
    "clearance_m: the largest protected radius the shot keeps clear (0 hits below it; "
    "negative when a fragment reaches the camera's centre). nearest_edge_share: of the "
    "fragments pushed, the share leaving the frame through the edge nearest to them when "
    "first pushed; peak_accel_median_mps2, peak_accel_max_mps2: each pushed fragment's "
    "peak added acceleration, the median and the largest; rescued: fragments pushed past "
    "the cap to clear the camera (cap_policy NEVER_HIT, up to 50 g); pile_up_max: most "
    "fragments lingering slowly in front of the lens in one frame; untouched_drift_max_m: "
    "how far fragments never pushed moved from the plain bake. "
    "The paper's push is k / max(tau_C, floor) with the floor at one frame (paper_floor2: "
    "two frames); inside its reach sphere tau_C is 0, so the push is then the floor's."
)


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


def _share(value):
    return "-" if value is None else f"{100 * value:.0f}%"


def _versus(value, other):
    if not other:
        return ""
    ratio = value / other
    return f" ({ratio:.1f}x CamDodge's)"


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
            f"through the nearest edge; it keeps {cam['clearance_m']:.3g} m clear "
            f"(slack {cam['slack_m']:+.3g} m over its {cam['clearance_m'] - cam['slack_m']:.3g} m)."
        )
    nearest = results.get("camdodge_nearest")
    if nearest:
        ratio = _versus(nearest["effort_dv"], cam["effort_dv"] if cam else 0.0)
        lines.append(
            f"With the paper's escape (out by the nearest edge) instead of the least push: "
            f"{nearest['hits']} hit(s), {nearest['clip_intrusions']} clip intrusion(s), "
            f"{nearest['touched']} fragments pushed with {nearest['effort_dv']:.3g} m/s{ratio}."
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
        cam_dv = cam["effort_dv"] if cam else 0.0
        lines.append(
            f"The repelling field, tuned to {repel['repel_acceleration_mps2']:g} m/s^2 at 1 m, "
            f"leaves {repel['hits']} hit(s) and pushes {repel['touched']} fragments in the air "
            f"with {repel['effort_dv']:.3g} m/s{_versus(repel['effort_dv'], cam_dv)}; "
            f"counting its pushes on landed debris too, {repel['touched_all']} fragments and "
            f"{repel['effort_all_dv']:.3g} m/s."
        )
    for name in ("paper", "paper_floor2"):
        paper = results.get(name)
        if not paper:
            continue
        lines.append(
            f"The paper's settings (reach sphere, frozen candidates, k = "
            f"{paper['paper_k_newtons']:.3g} N, floor {paper['tau_floor_frames']:g} "
            f"frame(s)): {paper['hits']} hit(s), {paper['clip_intrusions']} clip "
            f"intrusion(s), {paper['touched']} fragments touched with "
            f"{paper['effort_dv']:.3g} m/s, {_share(paper['floor_share'])} of it pushed at "
            "the floor."
        )
    return " ".join(lines)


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
        f"{COLUMNS}\n\n"
        "Candidates per time step: the controller's own count at every step of the pass for "
        "the dodged methods; for `none`, a replay of CamDodge's prediction on the plain "
        "bake.\n\n"
        f"{images}\n"
    )
