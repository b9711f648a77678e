"""The whole shot in one call, for the "Make camera-safe" button, the CLI and scripts.

The step functions take plain keyword arguments; ``*_kwargs(scene)`` read the same names
from the panel's settings so that the panel, the CLI and a script produce the same shot.
"""

import dataclasses
import time

import bpy

from . import dodge as dodge_step
from . import explosion, fracture
from .errors import CamDodgeError


def fracture_kwargs(scene):
    s = scene.camdodge.fracture
    return {
        "method": s.method,
        "count": s.count,
        "seed": s.seed,
        "cluster": s.cluster,
        "noise": s.noise,
        "density": s.density,
    }


def explosion_kwargs(scene):
    s = scene.camdodge.explosion
    kwargs = {
        "speed": s.speed,
        "falloff": s.falloff,
        "randomness": s.randomness,
        "up_bias": s.up_bias,
        "spin": s.spin,
        "start_frame": s.start_frame,
        "method": s.method,
        "collision_shape": s.collision_shape,
        "add_ground": s.add_ground,
        "ground_z": s.ground_z,
        "substeps": s.substeps,
        "iterations": s.iterations,
    }
    if s.use_cursor_center:
        kwargs["center"] = tuple(scene.cursor.location)
    return kwargs


@dataclasses.dataclass
class ShotReport:
    """Timings (seconds) and the dodge's result of one full run."""

    fragments: list
    dodge: object = None  # dodge.DodgeResult, None when not dodged
    fracture_seconds: float = 0.0
    explode_seconds: float = 0.0
    bake_seconds: float = 0.0
    dodge_seconds: float = 0.0
    warnings: list = dataclasses.field(default_factory=list)


def make_camera_safe(
    obj,
    scene=None,
    *,
    fracture_options=None,
    explosion_options=None,
    dodge_options=None,
    run_dodge=True,
    progress=True,
):
    """Fracture ``obj``, explode, bake and dodge, with the scene's settings plus overrides.

    Checks what it can before changing anything (a camera, a mesh); a failure in a later
    step undoes the earlier ones, so the artist's object is never left fractured by a run
    that did not finish.
    """
    scene = scene or bpy.context.scene
    if run_dodge and scene.camera is None:
        raise CamDodgeError("The scene has no active camera to protect")
    if obj is None or obj.type != "MESH":
        raise CamDodgeError("Select the mesh object to destroy")
    report = ShotReport(fragments=[])
    began = time.perf_counter()
    fragments = fracture.fracture(
        obj, **{**fracture_kwargs(scene), **(fracture_options or {}), "progress": progress}
    )
    report.fragments = list(fragments)
    report.warnings += list(getattr(fragments, "warnings", []))
    report.fracture_seconds = time.perf_counter() - began
    try:
        began = time.perf_counter()
        options = {**explosion_kwargs(scene), **(explosion_options or {})}
        result = explosion.explode(report.fragments, scene=scene, **options)
        report.warnings += list(result.warnings)
        report.explode_seconds = time.perf_counter() - began
        report.bake_seconds = explosion.bake(scene, progress=progress).seconds
        if run_dodge:
            began = time.perf_counter()
            report.dodge = dodge_step.dodge(scene, progress=progress, **(dodge_options or {}))
            report.warnings += list(report.dodge.warnings)
            report.dodge_seconds = time.perf_counter() - began
    except BaseException:
        fracture.restore_source(obj)
        raise
    return report
