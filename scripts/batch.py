"""Shot batches at farm scale: ``shot.py --batch FILE --out OUT [--workers N] ...`` runs here.

Every entry of the batch file is checked first (``batchfile.plan_batch``); then each shot runs as
the shot CLI in its own process (``farmtask.run_task``), on a local thread pool
(``--workers N``) or on a Dask cluster (``--scheduler tcp://HOST:PORT``, see ``farm.py``).
A shot that fails, crashes or times out is recorded in OUT/summary.json and summary.md and
the others go on. Each shot's folder holds shot.log and, once done, entry.sha256: the hash
of its settings, which ``--resume`` compares before it skips a finished shot.
"""

import argparse
import hashlib
import json
import os
import shlex
import tempfile
from pathlib import Path

import batchfile
import farm
import farmtask
import shotargs
import shotplan
import summary
from shotlib import ShotError, write_atomically

SCRIPTS = Path(__file__).resolve().parent
ROOT = SCRIPTS.parent
NOT_HASHED = ("--quiet",)  # words that change no result


def shot_words(plan):
    """The shot CLI's words for a planned entry: its non-default options, absolute paths."""
    words = []
    for action in shotargs.build_parser()._actions:
        value = plan.options.get(action.dest)
        switch = isinstance(action, argparse.BooleanOptionalAction)  # False is --no-x there
        if action.dest not in plan.options or value is None or value == action.default:
            continue
        if value is False and not switch:
            continue
        if action.dest == "blend" or (action.dest == "scene" and str(value).endswith(".py")):
            value = str(Path(value).resolve())
        flag = action.option_strings[0]
        words += [flag] if value is True and not switch else shotargs.entry_words(flag, value)
    if plan.module is None and not plan.blend:  # the file blender -b opened
        words += ["--blend", str(Path(shotplan.open_file()).resolve())]
    return words


def entry_digest(plan, words):
    """sha256 of what makes the shot: its words, its settings, and its source file."""
    source = Path(plan.module.__file__ if plan.module else plan.blend or shotplan.open_file())
    if source.suffix == ".py":
        stamp = hashlib.sha256(source.read_bytes()).hexdigest()
    else:
        stamp = [source.stat().st_size, source.stat().st_mtime_ns]
    data = {"words": [w for w in words if w not in NOT_HASHED], "shot": plan.shot, "src": stamp}
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()


class Job:
    """One shot of a batch: its plan, command words, settings hash and (later) its result."""

    def __init__(self, plan):
        self.plan, self.name, self.out = plan, plan.out_dir.name, plan.out_dir.resolve()
        self.words = shot_words(plan)
        self.digest = entry_digest(plan, self.words)
        self.result, self.parts, self.chunks = None, [], []

    def command(self, chunked=False):
        words = [w for w in self.words if not (chunked and w == "--render")]
        out = ["--out", str(self.out), "--entry-hash", self.digest]
        if not self.plan.render:  # pictures for the contact sheet (no effect on the result)
            out += ["--stills", str(summary.SHEET_FRAMES)]
        return [*farm.launcher("shot.py"), *words, *out]

    def task(self, timeout, chunked=False):
        metrics = str(self.out / "metrics.json")
        return {
            "kind": "shot",
            "name": self.name,
            "cmd": self.command(chunked),
            "cwd": str(ROOT),
            "log": str(self.out / "shot.log"),
            "timeout": timeout,
            "clear": [metrics, str(self.out / "entry.sha256")],
            "expect": [metrics],
        }


def check_out_dir(out):
    """OUT is a folder (or can be one) that this process can write: else a one-line error."""
    out = Path(out).resolve()
    if out.exists() and not out.is_dir():
        raise ShotError(f"--out {out} exists and is not a folder")
    parent = out
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ShotError(f"cannot write to {out}: {parent} is not a folder")
    try:
        fd, probe = tempfile.mkstemp(dir=parent, prefix=".camdodge-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ShotError(f"cannot write to {out} ({parent}: {exc.strerror or exc})") from None


def finished(job):
    """True when the shot's metrics.json is complete and was made with the same settings."""
    try:
        digest = (job.out / "entry.sha256").read_text().strip()
        metrics = farmtask.read_metrics(job.out / "metrics.json")
    except (OSError, ValueError):
        return False
    if digest != job.digest or not summary.REQUIRED <= set(metrics):
        return False
    if job.plan.render and not all(Path(p).is_file() for p in metrics.get("renders") or [None]):
        return False
    return {"name": job.name, "kind": "shot", "status": "ok", "error": "", "resumed": True,
            "log": str(job.out / "shot.log"), "seconds": 0.0, "metrics": metrics}  # fmt: skip


def emit_commands(jobs, path):
    """One self-contained command line per shot (the form farm managers take) into ``path``."""
    lines = [shlex.join(job.command()) for job in jobs]
    write_atomically(Path(path), "\n".join(lines) + "\n")


def run(args, defaults=()):
    """The batch of ``args`` (shot.py's parsed options); returns the summary rows."""
    words = list(defaults)
    if args.workers is not None and args.workers < 1:
        raise ShotError(f"--workers must be at least 1, not {args.workers}")
    if args.shot_timeout is not None and not args.shot_timeout > 0:
        raise ShotError(f"--shot-timeout must be more than 0 seconds, not {args.shot_timeout}")
    if args.render_chunk is not None and args.render_chunk < 1:
        raise ShotError(f"--render-chunk must be at least 1, not {args.render_chunk}")
    jobs = [Job(plan) for plan in batchfile.plan_batch(args.batch, args.out, words)]
    if args.emit_commands:
        emit_commands(jobs, args.emit_commands)
        return []
    check_out_dir(args.out)
    pool = farm.connect(args.scheduler, args.workers or os.cpu_count() or 1)
    try:
        farm.drive(pool, jobs, args, resumed=finished if args.resume else None)
    finally:
        pool.close()
    rows = summary.rows(jobs)
    out = Path(args.out)
    write_atomically(out / "summary.json", json.dumps(rows, indent=2, default=float))
    write_atomically(out / "summary.md", summary.markdown(rows))
    summary.contact_sheet(summary.sheet_rows(rows, jobs), out / "summary.png")
    return rows
