"""The whole shot in one call, for the "Make camera-safe" button, the CLI and scripts.

The stages take plain keyword arguments (the ``settings`` options' fields);
``panel_settings(scene)`` reads the same names from the panel, so the panel, the CLI and a
script produce the same shot. One undo journal spans the run: a failure or Esc half-way
takes back every step done.
"""

import dataclasses
import time

import bpy

from ..blender import world
from ..blender.journal import Journal
from ..core.steps import relabel
from ..errors import CamDodgeError
from ..settings import STAGES as STAGE_OPTIONS
from ..settings import DodgeOptions, ExplosionOptions, FractureOptions
from . import dodge as dodge_step
from . import explode, fracture


def panel_settings(scene):
    """The panel's settings as the stages' keyword arguments: fracture, explosion, dodge.

    With "Centre at 3D Cursor" the blast (and the fracture's clustering) is centred there.
    """
    props = scene.camdodge
    values = {
        "fracture": FractureOptions.from_group(props.fracture).to_dict(panel_only=True),
        "explosion": ExplosionOptions.from_group(props.explosion).to_dict(panel_only=True),
        "dodge": DodgeOptions.from_group(props.dodge).to_dict(panel_only=True),
    }
    if values["explosion"].pop("use_cursor_center"):
        values["fracture"]["center"] = tuple(scene.cursor.location)
        values["explosion"]["center"] = tuple(scene.cursor.location)
    return values


def apply_settings(scene, shot):
    """Write a shot's settings dict into the scene: frame range, fps and the panel's settings.

    ``shot``: ``{"frame_start", "frame_end", "fps", "fracture": {...}, "explosion": {...},
    "dodge": {...}}`` (a shot file's SHOT, a batch entry). The explosion ``center`` becomes
    the 3D cursor with "Centre at 3D Cursor" on, exactly as an artist would set it, so the
    "Make Camera-Safe" button on this scene makes the same shot. Every value is checked
    before anything is written. Returns ``{"fracture": {...}, "explosion": {...}, "dodge":
    {...}}``: the settings that are not in the panel, to pass to ``make_camera_safe``.
    """
    checked, extras, center = {}, {}, None
    for group, options in STAGE_OPTIONS.items():
        values = dict(shot.get(group, {}))
        if group == "explosion":
            center = values.pop("center", None)
        current = options.from_group(getattr(scene.camdodge, group)).to_dict()
        try:
            checked[group] = options.from_values({**current, **values})
        except (CamDodgeError, TypeError) as exc:
            raise CamDodgeError(f"{group} settings: {exc}") from None
        panel = set(options.names(panel_only=True))
        extras[group] = {k: v for k, v in values.items() if k not in panel}
    if "frame_start" in shot or "frame_end" in shot:
        start = int(shot.get("frame_start", scene.frame_start))
        end = int(shot.get("frame_end", scene.frame_end))
        # frame_end is clamped to >= frame_start (and back): order the writes.
        if start > scene.frame_end:
            scene.frame_end, scene.frame_start = end, start
        else:
            scene.frame_start, scene.frame_end = start, end
    if "fps" in shot:
        scene.render.fps, scene.render.fps_base = int(shot["fps"]), 1.0
    for group, options in checked.items():
        options.write_group(getattr(scene.camdodge, group))
    if center is not None:
        scene.cursor.location = center
        scene.camdodge.explosion.use_cursor_center = True
    return extras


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
# Where each step starts in the run's progress (percent; a rough share of a shot's time).
STEP_STARTS = (0, 30, 35, 65)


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

    A generator: each ``next()`` runs one step and yields (label, percent done, 100) of the
    step it will run next, the label starting with its stage (from STEPS); the fracture
    comes in its own small steps (``fracture.shown_fracture_steps``: "Fracturing: Cells",
    ...), so Esc stops it within a batch. The first ``next()`` only checks the input (raising
    CamDodgeError). The ShotReport is the value of the final StopIteration. ``close()``
    before the end undoes the steps already done (fragments, and the rigid body world and
    ground if this run made them), leaving the scene as it was.
    """
    scene = scene or bpy.context.scene
    if run_dodge and scene.camera is None:
        raise CamDodgeError("The scene has no active camera to protect")
    if not fracture.is_solid_type(obj):
        raise CamDodgeError("Select the mesh object to destroy")
    if run_dodge:  # bad dodge settings must stop the run before anything is fractured
        DodgeOptions.from_group(scene.camdodge.dodge, **(dodge_options or {}))
    report = ShotReport(fragments=[])
    panel = panel_settings(scene)
    yield STEPS[0], 0, 100
    journal = Journal()
    try:
        began = time.perf_counter()
        settings = {**panel["fracture"], **(fracture_options or {})}
        # the fracture's own steps ("Fracturing: ..."), up to the explosion's start
        fragments = yield from relabel(
            fracture.shown_fracture_steps(obj, progress=progress, journal=journal, **settings),
            lambda label, done, total: (
                f"{STEPS[0]}: {label}",
                STEP_STARTS[1] * done // max(total, 1),
                100,
            ),
        )
        report.fragments = list(fragments)
        report.warnings += list(getattr(fragments, "warnings", []))
        report.fracture_seconds = time.perf_counter() - began
        yield STEPS[1], STEP_STARTS[1], 100
        began = time.perf_counter()
        options = {**panel["explosion"], **(explosion_options or {})}
        result = explode.explode(report.fragments, scene=scene, journal=journal, **options)
        report.warnings += list(result.warnings)
        report.explode_seconds = time.perf_counter() - began
        yield STEPS[2], STEP_STARTS[2], 100
        report.bake_seconds = world.bake(scene, progress=progress).seconds
        if run_dodge:
            yield STEPS[3], STEP_STARTS[3], 100
            began = time.perf_counter()
            report.dodge = dodge_step.dodge(scene, progress=progress, **(dodge_options or {}))
            report.warnings += list(report.dodge.warnings)
            report.dodge_seconds = time.perf_counter() - began
    except BaseException:  # includes GeneratorExit: a cancelled run
        journal.rollback()
        raise
    return report
