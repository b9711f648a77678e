"""Running a shot through the add-on's pipeline for the shot CLI, the demo and the batch.

``run_shot`` fractures, explodes, bakes and dodges a shot file's object with the shot's
settings; ``run_as_is`` dodges a .blend's own Bullet shot as it stands. Both return the
metrics dict of metrics.json.
"""

import math
import time
from pathlib import Path

import bpy
from shotlib import ShotError, addon_package, api


def run_shot(scene, obj, shot, *, dodge=True, progress=True):
    """Fracture, explode, bake and (``dodge``) dodge with the SHOT dict's settings.

    The settings go into the scene's panel settings first (``apply_settings``), so the saved
    file reproduces the shot with its own button. Returns a metrics dict with the keys of
    metrics.json.
    """
    cd = api()
    extras = cd.apply_settings(scene, shot)
    # A file that was dodged before (a shot.blend run again): its motors hold the fragments
    # that fracturing anew deletes, and Blender crashes on motors that lost their fragment.
    cd.clear_dodge(scene, bake=False, progress=False)
    report = cd.make_camera_safe(
        obj,
        scene,
        fracture_options=extras["fracture"],
        explosion_options=extras["explosion"],
        dodge_options=extras["dodge"],
        run_dodge=dodge,
        progress=progress,
    )
    began = time.perf_counter()
    metrics = cd.evaluate(scene, **_evaluate_options(shot))
    metrics["evaluate_seconds"] = time.perf_counter() - began
    metrics["fracture_seconds"] = report.fracture_seconds
    metrics["explode_seconds"] = report.explode_seconds
    metrics["bake_seconds"] = report.bake_seconds
    metrics["dodge_seconds"] = report.dodge_seconds
    _add_dodge_metrics(metrics, report.dodge)
    metrics["warnings"] = report.warnings
    metrics["end_positions"] = end_positions(scene, report.fragments)
    return metrics


def open_blend_as_is(path):
    """Open a .blend whose own rigid-body shot is to be dodged; returns its scene."""
    path = Path(path)
    if not path.is_file():
        raise ShotError(f"no such .blend file: {path}")
    addon_package()
    bpy.ops.wm.open_mainfile(filepath=str(path))
    return bpy.context.scene


def run_as_is(scene, shot, *, dodge=True, progress=True):
    """The file's own shot, as it is: bake it (a true simulation), dodge (``dodge``) every
    active rigid body of its world, measure. Returns the metrics dict of ``run_shot``."""
    cd = api()
    if shot.get("frame_start") is not None:
        scene.frame_start, scene.frame_end = shot["frame_start"], shot["frame_end"]
    dodge_options = dict(shot.get("dodge", {}))
    cd.clear_dodge(scene, bake=False, progress=False)
    began = time.perf_counter()
    cd.bake(scene, progress=progress)
    bake_seconds = time.perf_counter() - began
    result = cd.dodge(scene, progress=progress, **dodge_options) if dodge else None
    began = time.perf_counter()
    metrics = cd.evaluate(scene, **_evaluate_options(shot))
    metrics["evaluate_seconds"] = time.perf_counter() - began
    metrics.update(fracture_seconds=0.0, explode_seconds=0.0, bake_seconds=bake_seconds)
    metrics["dodge_seconds"] = (result.control_seconds + result.verify_seconds) if result else 0.0
    _add_dodge_metrics(metrics, result)
    metrics["warnings"] = list(result.warnings) if result else []
    import importlib

    bodies = importlib.import_module(addon_package().__name__ + ".blender.bodies")
    metrics["end_positions"] = end_positions(scene, bodies.shot_fragments(scene))
    return metrics


def _add_dodge_metrics(metrics, result):
    """The dodge's own figures (or, without a dodge, the plain shot's) in metrics.json."""
    metrics["control_seconds"] = result.control_seconds if result else 0.0
    metrics["verify_seconds"] = result.verify_seconds if result else 0.0
    verified = result is not None and math.isfinite(result.rebake_max_deviation_m)
    metrics["rebake_max_deviation_m"] = result.rebake_max_deviation_m if verified else None
    metrics["hits_before"] = result.hits_before if result else metrics["hits"]
    metrics["clip_intrusions_before"] = result.clip_before if result else metrics["clip_intrusions"]
    metrics["actuated"] = result.actuated if result else 0
    metrics["reruns"] = result.reruns if result else 0
    metrics["escape_changes"] = result.escape_changes if result else 0
    metrics["rescued"] = list(result.rescued) if result else []


def end_positions(scene, fragments):
    """{fragment name: [x, y, z]} at the last frame, to check a reopened shot.blend against."""
    positions, _ = api().read_transforms(fragments, [scene.frame_end], scene=scene)
    return {obj.name: [float(v) for v in p] for obj, p in zip(fragments, positions[0], strict=True)}


def _evaluate_options(shot):
    dodge = shot.get("dodge", {})
    return {k: dodge[k] for k in ("safety_radius", "mode", "camera_speed") if k in dodge}
