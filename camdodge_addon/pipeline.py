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
from .properties import as_kwargs


def fracture_kwargs(scene):
    names = ("method", "count", "seed", "cluster", "noise", "density")
    kwargs = as_kwargs(scene.camdodge.fracture, names)
    if scene.camdodge.explosion.use_cursor_center:  # cluster the pieces toward the blast
        kwargs["center"] = tuple(scene.cursor.location)
    return kwargs


def explosion_kwargs(scene):
    s = scene.camdodge.explosion
    names = (
        "speed",
        "falloff",
        "randomness",
        "up_bias",
        "spin",
        "start_frame",
        "method",
        "collision_shape",
        "add_ground",
        "ground_z",
        "substeps",
        "iterations",
    )
    kwargs = as_kwargs(s, names)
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
    that did not finish. Returns a ShotReport.
    """
    steps = camera_safe_steps(
        obj,
        scene,
        fracture_options=fracture_options,
        explosion_options=explosion_options,
        dodge_options=dodge_options,
        run_dodge=run_dodge,
        progress=progress,
    )
    try:
        while True:
            next(steps)
    except StopIteration as finished:
        return finished.value


# The steps of camera_safe_steps, in order; a run without the dodge stops after "Baking".
STEPS = ("Fracturing", "Exploding", "Baking", "Dodging")


def camera_safe_steps(
    obj,
    scene=None,
    *,
    fracture_options=None,
    explosion_options=None,
    dodge_options=None,
    run_dodge=True,
    progress=True,
):
    """``make_camera_safe`` one step at a time, for a modal operator that can be cancelled.

    A generator: each ``next()`` runs one step and yields the label (from STEPS) of the step
    it will run next; the first ``next()`` only checks the input (raising CamDodgeError).
    The ShotReport is the value of the final StopIteration. ``close()`` before the end undoes
    the steps already done (fragments, and the rigid body world and ground if this run made
    them), leaving the scene as it was.
    """
    scene = scene or bpy.context.scene
    if run_dodge and scene.camera is None:
        raise CamDodgeError("The scene has no active camera to protect")
    if obj is None or obj.type != "MESH":
        raise CamDodgeError("Select the mesh object to destroy")
    if run_dodge:  # bad dodge settings must stop the run before anything is fractured
        dodge_step.DodgeSettings.from_scene(scene, **(dodge_options or {}))
    report = ShotReport(fragments=[])
    yield STEPS[0]
    began = time.perf_counter()
    had_world = scene.rigidbody_world is not None
    had_ground = explosion._find_helper(scene, "GROUND") is not None
    fragments = fracture.fracture(
        obj, **{**fracture_kwargs(scene), **(fracture_options or {}), "progress": progress}
    )
    report.fragments = list(fragments)
    report.warnings += list(getattr(fragments, "warnings", []))
    report.fracture_seconds = time.perf_counter() - began
    try:
        yield STEPS[1]
        began = time.perf_counter()
        options = {**explosion_kwargs(scene), **(explosion_options or {})}
        result = explosion.explode(report.fragments, scene=scene, **options)
        report.warnings += list(result.warnings)
        report.explode_seconds = time.perf_counter() - began
        yield STEPS[2]
        report.bake_seconds = explosion.bake(scene, progress=progress).seconds
        if run_dodge:
            yield STEPS[3]
            began = time.perf_counter()
            report.dodge = dodge_step.dodge(scene, progress=progress, **(dodge_options or {}))
            report.warnings += list(report.dodge.warnings)
            report.dodge_seconds = time.perf_counter() - began
    except BaseException:  # includes GeneratorExit: a cancelled run
        _undo_run(scene, obj, had_world, had_ground)
        raise
    return report


def _undo_run(scene, obj, had_world, had_ground):
    """Remove what a run that did not finish made: fragments (and their launch keys), and a
    world and ground it added."""
    actions = {
        o.animation_data.action
        for o in fracture.fragments_of(obj)
        if o.animation_data is not None and o.animation_data.action is not None
    }
    fracture.restore_source(obj)
    for action in actions:
        if action.users == 0:
            bpy.data.actions.remove(action)
    if not had_ground:
        explosion._remove_helper(scene, "GROUND")
    world = scene.rigidbody_world
    if not had_world and world is not None:
        collection = world.collection
        with bpy.context.temp_override(scene=scene):
            bpy.ops.rigidbody.world_remove()
        if collection is not None and not collection.objects and collection.users <= 1:
            bpy.data.collections.remove(collection)
