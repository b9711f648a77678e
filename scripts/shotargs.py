"""The shot CLI's setting flags, generated from the add-on's settings module.

Every field of FractureOptions, ExplosionOptions and DodgeOptions (camdodge_addon/settings/)
becomes a flag with its unit, limits and default in ``--help``, so a new setting appears in
the panel, the API, the CLI and the batch files at once. Names: dodge settings as they are
(``--k``, ``--safety-radius``, ``--cap``), explosion settings with ``--blast-``
(``--blast-speed``), fracture settings with ``--fracture-`` except the three the CLI always
had (``--fracture`` for the method, ``--count``, ``--seed``). A batch entry takes the same
names without the dashes (``blast_speed = 8.0``).
"""

import argparse
import dataclasses
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from shotlib import ShotError  # noqa: E402

from camdodge_addon import settings  # noqa: E402  (bpy-free)

PREFIX = {"fracture": "fracture-", "explosion": "blast-", "dodge": ""}
LEGACY = {("fracture", "method"): "fracture", ("fracture", "count"): "count",
          ("fracture", "seed"): "seed"}  # fmt: skip
# API-only fields with a CLI flag of their own (--frames sets the range; grid is count).
SKIP = {("fracture", "grid"), ("explosion", "use_cursor_center"), ("dodge", "frame_start"),
        ("dodge", "frame_end")}  # fmt: skip
UNITS = {"VELOCITY": "m/s", "LENGTH": "m"}
DEFAULT_SCENE = "paper_cube"


@dataclasses.dataclass(frozen=True)
class SettingFlag:
    flag: str  # "--blast-speed"
    dest: str  # "blast_speed": the argparse dest and the batch-entry key
    stage: str  # "explosion"
    field: str  # "speed"


def setting_flags():
    flags = []
    for stage, options in settings.STAGES.items():
        for field in options.fields():
            if (stage, field.name) in SKIP:
                continue
            name = LEGACY.get((stage, field.name), PREFIX[stage] + field.name.replace("_", "-"))
            flags.append(SettingFlag("--" + name, name.replace("-", "_"), stage, field.name))
    return flags


def _fields():
    """(stage, field name) -> the settings dataclass field, for every stage."""
    return {
        (stage, f.name): f for stage, options in settings.STAGES.items() for f in options.fields()
    }


def _upper_choice(choices):
    def convert(text):
        value = str(text).upper()
        if value not in choices:
            raise argparse.ArgumentTypeError(f"'{text}' is not one of {', '.join(choices)}")
        return value

    return convert


def _help(field):
    meta = field.metadata
    parts = [meta["description"] or meta["label"]]
    limits = [UNITS[meta["unit"]]] if meta.get("unit") in UNITS else []
    if "min" in meta:
        limits.append(f">= {meta['min']:g}")
    if "max" in meta:
        limits.append(f"<= {meta['max']:g}")
    if field.default is not None:
        limits.append(f"default {field.default}")
    return f"{parts[0]} ({', '.join(limits)})" if limits else parts[0]


def add_setting_arguments(parser):
    """One argument group per stage, every setting a flag (default None: keep the shot's)."""
    fields = _fields()
    groups = {
        stage: parser.add_argument_group(f"{stage} settings (camdodge_addon/settings/)")
        for stage in settings.STAGES
    }
    for item in setting_flags():
        field = fields[(item.stage, item.field)]
        meta, default = field.metadata, field.default
        kwargs = {"dest": item.dest, "default": None, "help": _help(field)}
        if "items" in meta:
            ids = settings.enum_ids(meta["items"])
            kwargs.update(type=_upper_choice(ids), metavar="|".join(ids))
        elif isinstance(default, bool):
            kwargs["action"] = argparse.BooleanOptionalAction
        elif isinstance(default, tuple):
            kwargs.update(type=float, nargs=len(default), metavar="X")
        elif isinstance(default, int):
            kwargs.update(type=int, metavar="N")
        else:
            kwargs.update(type=float, metavar=UNITS.get(meta.get("unit"), "X").upper())
        groups[item.stage].add_argument(item.flag, **kwargs)


def apply_setting_flags(shot, options, error):
    """Write the given flags (``options``: dest -> value) into the SHOT dict ``shot``.

    Values outside a field's hard limits are refused with ``error`` (one line naming the flag).
    The stage checks (enums, combinations) run when the shot's settings are applied.
    """
    fields = _fields()
    for item in setting_flags():
        value = options.get(item.dest)
        if value is None:
            continue
        meta = fields[(item.stage, item.field)].metadata
        if isinstance(value, list):
            value = tuple(value)
        numbers = value if isinstance(value, tuple) else (value,)
        for number in numbers:
            if isinstance(number, bool) or not isinstance(number, int | float):
                continue
            if "min" in meta and not number >= meta["min"]:  # also refuses nan
                bound = "at least" if isinstance(number, int) else ">="
                raise error(f"{item.flag} must be {bound} {meta['min']:g}, not {number}")
            if "max" in meta and not number <= meta["max"]:
                raise error(f"{item.flag} must be at most {meta['max']:g}, not {number}")
        shot.setdefault(item.stage, {})[item.field] = value
    return shot


def entry_words(flag, value):
    """A batch entry's value as command-line words for ``flag`` (bools: --x / --no-x)."""
    if isinstance(value, bool):
        return [flag] if value else ["--no-" + flag[2:]]
    if isinstance(value, list | tuple):
        return [flag, *map(str, value)]
    return [flag, str(value)]


# --- the whole command line ----------------------------------------------------------------


class CliParser(argparse.ArgumentParser):
    def error(self, message):  # one line and exit code 2, as for every other bad input
        raise ShotError(message)


def build_parser():
    parser = CliParser(prog="shot.py", description="Run a CamDodge shot without the UI.")
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--scene", help="shot name in scenes/ or path to a shot .py file")
    source.add_argument("--blend", help="a .blend holding the object to destroy")
    source.add_argument("--batch", help="TOML ([[shot]] tables) or JSON (a list) of shots")
    parser.add_argument("--object", help="the object to destroy (with --blend, or blender -b FILE)")
    parser.add_argument(
        "--as-is", action="store_true", help="dodge the file's own rigid-body shot (no fracture)"
    )
    parser.add_argument("--no-dodge", action="store_true", help="plain bake only (baseline)")
    parser.add_argument("--frames", help="START:END")
    parser.add_argument("--out", default="out/shot", help="output folder (default out/shot)")
    parser.add_argument("--render", action="store_true", help="render PNG frames (Cycles, CPU)")
    parser.add_argument("--resolution", default="320x180", help="WxH for --render")
    parser.add_argument("--samples", type=int, default=8, help="Cycles samples for --render")
    parser.add_argument("--every", type=int, default=1, help="render every Nth frame")
    parser.add_argument(
        "--export",
        help="also write the camera-safe shot as FILE.abc (Alembic) or FILE.usd/.usdc/.usda "
        "(USD); a relative path is inside --out",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    farm = parser.add_argument_group("batches (with --batch; see README, 'Farm batches')")
    farm.add_argument("--workers", type=int, help="shots at a time here (default: the cores)")
    farm.add_argument("--shot-timeout", type=float, help="seconds before a shot is stopped")
    farm.add_argument("--resume", action="store_true", help="skip shots done with these settings")
    farm.add_argument("--scheduler", help="run on a Dask cluster: tcp://HOST:PORT")
    farm.add_argument("--emit-commands", help="write one command per shot to FILE, run none")
    farm.add_argument("--render-chunk", type=int, help="with --render: N frames per task")
    parser.add_argument("--entry-hash", help=argparse.SUPPRESS)  # batch.py: entry.sha256
    # batch.py: N low-resolution stills of the shot (without --render) for the contact sheet
    parser.add_argument("--stills", type=int, default=0, help=argparse.SUPPRESS)
    add_setting_arguments(parser)
    return parser


# Options of a whole batch: not batch entry keys, not passed on to each shot.
BATCH_OPTIONS = {
    "batch": True,
    "out": True,
    "workers": True,
    "shot_timeout": True,
    "resume": False,
    "scheduler": True,
    "emit_commands": True,
    "render_chunk": True,
    "entry_hash": True,
}


def shot_settings(base, options):
    """The shot's SHOT dict with command-line (or batch entry) overrides applied."""
    shot = json.loads(json.dumps(base))  # deep copy of plain data
    apply_setting_flags(shot, options, ShotError)
    if options.get("frames"):
        from shotlib import parse_frames

        shot["frame_start"], shot["frame_end"] = parse_frames(options["frames"])
    return shot


def parse_resolution(text, error):
    try:
        width, height = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise error(f"bad resolution '{text}': use WIDTHxHEIGHT, e.g. 320x180") from None
    if width <= 0 or height <= 0:
        raise error(f"bad resolution '{text}': both sides must be positive")
    return width, height
