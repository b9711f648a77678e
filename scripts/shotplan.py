"""One shot of the CLI checked before anything is built: its ``Plan`` (``plan_shot``).

``scripts/shot.py`` runs a plan; ``scripts/batchfile.py`` plans every entry of a batch with it
first, so a bad option stops the batch before its first shot.
"""

import dataclasses
import os
from pathlib import Path

from shotargs import DEFAULT_SCENE, parse_resolution, shot_settings
from shotlib import ShotError


@dataclasses.dataclass
class Plan:
    """One shot, fully checked, before anything is built: what to build and what to write."""

    name: str
    out_dir: Path
    shot: dict
    module: object = None  # a shot file from scenes/, or None for a .blend
    blend: str = ""  # "" with module set; the file Blender opened when both are empty
    object_name: str = ""
    as_is: bool = False  # the file's own shot: no fracture, no explosion
    dodge: bool = True
    render: bool = False
    resolution: tuple = (320, 180)
    samples: int = 8
    every: int = 1
    quiet: bool = False
    export: Path = None  # the camera-safe shot as Alembic or USD (``--export``), or None
    stills: int = 0  # low-resolution stills for a batch's contact sheet (without --render)
    entry_hash: str = ""  # written to OUT/entry.sha256 beside metrics.json (batches)
    options: dict = None  # the parsed options it was planned from (batches)


def plan_shot(options, out_dir):
    """Check one shot's options (the command line's names) and return its Plan."""
    import shotlib

    resolution = parse_resolution(options.get("resolution") or "320x180", ShotError)
    every = options.get("every", 1)
    samples = options.get("samples", 8)
    if every is None or every < 1:
        raise ShotError(f"--every must be at least 1, not {every}")
    if samples is None or samples < 1:
        raise ShotError(f"--samples must be at least 1, not {samples}")
    common = dict(
        out_dir=Path(out_dir),
        dodge=not options.get("no_dodge"),
        render=bool(options.get("render")),
        resolution=resolution,
        samples=int(samples),
        every=int(every),
        quiet=bool(options.get("quiet")),
        entry_hash=options.get("entry_hash") or "",
        export=_export_path(options.get("export"), Path(out_dir)),
        stills=max(int(options.get("stills") or 0), 0),
    )
    if options.get("as_is"):
        if not options.get("blend") or options.get("object"):
            raise ShotError(
                "--as-is goes with --blend FILE (and no --object: nothing is destroyed)"
            )
        _check_blend_object(options["blend"], None)  # a file Blender can read
        shot = shot_settings({}, options)
        name = Path(options["blend"]).stem
        return Plan(name=name, shot=shot, blend=options["blend"], as_is=True, **common)
    if options.get("blend") or (options.get("object") and not options.get("scene")):
        if not options.get("object"):
            raise ShotError("--blend needs --object NAME (the object to destroy)")
        blend = options.get("blend") or ""  # "": the file blender -b opened
        if blend:
            _check_blend_object(blend, options["object"])
        else:
            import bpy

            if not bpy.data.filepath:
                raise ShotError("--object needs --blend FILE (or a file opened by blender -b FILE)")
            if options["object"] not in bpy.data.objects:
                raise ShotError(f"no object named '{options['object']}' in the open file")
        shot = shot_settings({}, options)
        name = Path(blend or open_file()).stem
        return Plan(name=name, shot=shot, blend=blend, object_name=options["object"], **common)
    if options.get("object"):
        raise ShotError("--object goes with --blend (a shot file makes its own object)")
    module = shotlib.load_shot(options.get("scene") or DEFAULT_SCENE)
    shot = shot_settings(module.SHOT, options)
    return Plan(name=Path(module.__file__).stem, shot=shot, module=module, **common)


def _export_path(text, out_dir):
    """``--export``'s file (relative to the output folder), checked before anything runs."""
    if not text:
        return None
    from camdodge_addon.stages.handoff import EXPORT_FORMATS  # bpy-side, light to import

    path = Path(text).expanduser()
    path = path if path.is_absolute() else out_dir / path
    if path.suffix.lower() not in EXPORT_FORMATS:
        raise ShotError(
            f"--export {text}: use a file ending in {', '.join(EXPORT_FORMATS)} (Alembic or USD)"
        )
    existing = path.resolve().parent
    while not existing.exists():  # the output folder is made when the shot is written
        existing = existing.parent
    if not existing.is_dir() or not os.access(existing, os.W_OK):
        raise ShotError(f"--export {text}: cannot write into {existing}")
    return path


def _check_blend_object(path, object_name):
    """The .blend exists, Blender can read it and it holds the object (unless
    ``object_name`` is None): its object names read without loading it."""
    import bpy

    if not Path(path).is_file():
        raise ShotError(f"no such .blend file: {path}")
    if bpy.data.filepath and Path(path).resolve() == Path(bpy.data.filepath).resolve():
        names = list(bpy.data.objects.keys())  # the open file (which libraries.load refuses)
    else:
        try:
            with bpy.data.libraries.load(str(Path(path).resolve())) as (data_from, _):
                names = list(data_from.objects)
        except OSError as exc:
            raise ShotError(f"cannot read {Path(path).name}: {exc}") from None
    if object_name is not None and object_name not in names:
        raise ShotError(f"no object named '{object_name}' in {Path(path).name}")


def open_file():
    """The .blend Blender has open ("" for none)."""
    import bpy

    return bpy.data.filepath
