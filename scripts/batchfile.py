"""Batch files of the shot CLI: TOML ([[shot]] tables) or JSON (a list of entries).

Each entry takes the command line's option names without the dashes (``count = 27``,
``blast_speed = 8.0``, ``no_dodge = true``); every entry is parsed and checked like a
command line before the first shot runs (``plan_batch``). ``scripts/batch.py`` runs them.
"""

import argparse
import json
from pathlib import Path

import shotplan
from shotargs import BATCH_OPTIONS, DEFAULT_SCENE, build_parser, entry_words
from shotlib import ShotError


def entry_argv(entry):
    """A batch entry {"scene": "x", "count": 27, "no_dodge": true} as command-line words."""
    actions = {a.dest: a for a in build_parser()._actions}
    words = []
    for key, value in entry.items():
        action = actions.get(key)
        flag = action.option_strings[0] if action is not None else "--" + key.replace("_", "-")
        if isinstance(value, bool) and not isinstance(action, argparse.BooleanOptionalAction):
            words += [flag] if value else []  # a plain switch: false means leave it out
        else:
            words += entry_words(flag, value)
    return words


def load_batch(path):
    """The list of shot entries (dicts) from TOML ([[shot]] tables) or JSON (a list)."""
    path = Path(path)
    if not path.is_file():
        raise ShotError(f"no such batch file: {path}")
    text = path.read_text()
    try:
        if path.suffix.lower() == ".toml":
            import tomllib

            data = tomllib.loads(text)
        else:
            data = json.loads(text)
    except ValueError as exc:  # TOMLDecodeError and JSONDecodeError are ValueErrors
        raise ShotError(f"cannot read batch file {path.name}: {exc}") from None
    shots = data.get("shot", data.get("shots")) if isinstance(data, dict) else data
    if not isinstance(shots, list) or not shots or not all(isinstance(s, dict) for s in shots):
        raise ShotError(f"{path.name} must list shots: [[shot]] tables (TOML) or a JSON list")
    return shots


def plan_batch(path, out_dir, defaults=()):
    """Check every entry of a batch file (``defaults``: command-line words for all of them)."""
    allowed = {a.dest for a in build_parser()._actions} - set(BATCH_OPTIONS) - {"help"}
    name = Path(path).name
    plans, names = [], set()
    for i, entry in enumerate(load_batch(path), start=1):
        where = f"shot {i} in {name}"
        entry = dict(entry)
        label = entry.pop("name", None)
        unknown = set(entry) - allowed
        if unknown:
            raise ShotError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}")
        try:
            args = build_parser().parse_args([*defaults, *entry_argv(entry)])
            source = entry.get("scene") or Path(entry.get("blend") or DEFAULT_SCENE).stem
            label = str(label or f"{i:02d}_{Path(str(source)).stem}")
            if label in names or not label or "/" in label or label.startswith("."):
                raise ShotError(f"name '{label}' is used twice or is not a folder name")
            names.add(label)
            plans.append(shotplan.plan_shot(vars(args), Path(out_dir) / label))
            plans[-1].options = vars(args)
        except ShotError as exc:
            raise ShotError(f"{where}: {exc}") from None
    return plans


def batch_defaults(argv):
    """The command-line words other than the batch's own options: defaults for every entry."""
    flags = {"--" + dest.replace("_", "-"): takes for dest, takes in BATCH_OPTIONS.items()}
    words, skip = [], False
    for word in argv:
        if skip:
            skip = False
        elif word in flags:
            skip = flags[word]
        elif word.split("=", 1)[0] not in flags:
            words.append(word)
    return words


def batch_only(args):
    """A batch option given without --batch: a one-line error."""
    for dest in BATCH_OPTIONS.keys() - {"batch", "out", "entry_hash"}:
        if getattr(args, dest) not in (None, False):
            raise ShotError(f"--{dest.replace('_', '-')} goes with --batch FILE")
