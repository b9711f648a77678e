"""Shared machinery of the shot CLI, the evaluation and the demo (repository side).

Loads shot files from ``scenes/``, builds them in an empty file, and runs the add-on's
pipeline with the shot's defaults merged with overrides. Works under ``blender -b --python``
and under plain Python with the bpy wheel.
"""

import contextlib
import importlib.util
import os
import sys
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
