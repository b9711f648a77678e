"""Shared machinery of the shot CLI, the evaluation and the demo (repository side).

Loads shot files from ``scenes/``, builds them in an empty file, and runs the add-on's
pipeline with the shot's defaults merged with overrides. Works under ``blender -b --python``
and under plain Python with the bpy wheel.
"""

import contextlib
import importlib.util
import math
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "scenes"
for path in (ROOT, SCENES):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))

import bpy  # noqa: E402

from camdodge_addon.errors import CamDodgeError  # noqa: E402


class ShotError(CamDodgeError):
    """Bad input to a script: unknown scene, missing object, bad option value."""


def ensure_registered():
    """Register the add-on from this source tree unless a copy is already registered."""
    if not hasattr(bpy.types.Scene, "camdodge"):
        import atexit

        import camdodge_addon

        camdodge_addon.register()
        # The 4.2 wheel segfaults at exit while add-on classes are still registered.
        atexit.register(camdodge_addon.unregister)


def addon_package():
    """The registered CamDodge package: an installed extension if one is enabled, else this tree.

    Under a ``blender`` with the extension installed, its copy owns the frame-change handler
    and the properties, so the shot must be run through that copy's functions, not ours.
    """
    import importlib

    for name in bpy.context.preferences.addons.keys():
        if name.rsplit(".", 1)[-1] == "camdodge":
            return importlib.import_module(name)
    ensure_registered()
    return importlib.import_module("camdodge_addon")


def api():
    """The public API module of the registered add-on (see ``addon_package``)."""
    import importlib

    return importlib.import_module(addon_package().__name__ + ".api")


def shipped_scenes():
    return sorted(p.stem for p in SCENES.glob("*.py") if not p.stem.startswith("_"))


def load_shot(name_or_path):
    """The shot module for a name in scenes/ or a path to a .py file defining build and SHOT."""
    path = Path(name_or_path)
    if path.suffix != ".py":
        path = SCENES / f"{name_or_path}.py"
    if not path.is_file():
        raise ShotError(f"unknown scene '{name_or_path}' (shipped: {', '.join(shipped_scenes())})")
    spec = importlib.util.spec_from_file_location(f"camdodge_shot_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if not callable(getattr(module, "build", None)) or not isinstance(
        getattr(module, "SHOT", None), dict
    ):
        raise ShotError(f"{path} must define build(context) and a dict SHOT")
    return module


def build_shot(module):
    """Empty the file, build the shot; returns (scene, object to destroy)."""
    addon_package()
    bpy.ops.wm.read_homefile(use_empty=True)
    context = bpy.context
    obj = module.build(context)
    obj = obj or context.view_layer.objects.active
    if obj is None:
        raise ShotError(f"{module.__name__}.build left no active object to destroy")
    return context.scene, obj


def open_blend(path, object_name):
    """Open a .blend and find the object to destroy; returns (scene, object)."""
    path = Path(path)
    if not path.is_file():
        raise ShotError(f"no such .blend file: {path}")
    addon_package()
    bpy.ops.wm.open_mainfile(filepath=str(path))
    obj = bpy.data.objects.get(object_name)
    if obj is None:
        raise ShotError(f"no object named '{object_name}' in {path.name}")
    return bpy.context.scene, obj


def write_atomically(path, text):
    """Write ``text`` to ``path`` whole or not at all (a temporary name in its folder, then a
    rename); a ShotError with why when it cannot be written."""
    import tempfile

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
        with os.fdopen(fd, "w") as handle:
            handle.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # as a plain open() would (mkstemp makes it private)
        os.replace(tmp, path)
    except OSError as exc:
        raise ShotError(f"cannot write {path}: {exc.strerror or exc}") from None


def is_camdodge_error(exc):
    """True for a CamDodgeError of this tree or of an installed copy of the add-on."""
    return any(cls.__name__ == "CamDodgeError" for cls in type(exc).__mro__)


def parse_frames(text):
    """'START:END' -> (start, end) with START < END."""
    try:
        start, end = (int(part) for part in str(text).split(":"))
    except ValueError:
        raise ShotError(f"bad frame range '{text}': use START:END, e.g. 1:72") from None
    if end <= start:
        raise ShotError(f"bad frame range '{text}': END must be greater than START")
    return start, end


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

    shot_module = importlib.import_module(addon_package().__name__ + ".blender.shot")
    metrics["end_positions"] = end_positions(scene, shot_module.shot_fragments(scene))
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


def json_default(value):
    """numpy scalars and arrays as JSON numbers and lists."""
    import numpy as np

    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return float(value)
