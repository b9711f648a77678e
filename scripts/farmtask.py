"""One task of a shot batch: a command in its own process, its log, and how it went.

Standard library only: ``batch.py`` sends this module by value to Dask workers, so a worker
needs neither bpy nor this repository on its ``sys.path`` to run a task (only the paths in
the command, which every worker must see).

A task is a dict:
    kind     "shot" or "render"
    name     the shot's folder name
    cmd      the command, absolute paths
    cwd      its working folder
    log      the file that gets its stdout and stderr
    timeout  seconds before it is killed, or None
    clear    files removed before it starts (stale results of an earlier run)
    expect   files it must have written to count as done
"""

import json
import os
import signal
import socket
import subprocess
import time
from pathlib import Path

# Progress lines, not errors: skipped when looking for the line that says what went wrong.
NOISE = ("bake: frame", "shot: ", "render_frames: ", "Info: ", "Fra:", "Saved: ", "Time: ")
TAIL_BYTES = 65536
DROPPED_METRICS = ("end_positions", "candidates_per_frame", "steered_exits")


def run_task(task):
    """Run one task; returns a result dict (status ok|failed|crashed|timeout, error, ...)."""
    log = Path(task["log"])
    log.parent.mkdir(parents=True, exist_ok=True)
    for stale in task.get("clear", ()):
        Path(stale).unlink(missing_ok=True)
    result = {"name": task["name"], "kind": task["kind"], "log": str(log)}
    result["host"] = socket.gethostname()
    began = time.monotonic()
    code, error = None, ""
    with open(log, "wb") as handle:
        try:
            done = subprocess.run(
                task["cmd"],
                cwd=task.get("cwd"),
                stdin=subprocess.DEVNULL,
                stdout=handle,
                stderr=subprocess.STDOUT,
                timeout=task.get("timeout"),
            )
            code = done.returncode
        except subprocess.TimeoutExpired:
            error = f"no result after {task['timeout']:g} s: stopped"
        except OSError as exc:
            code, error = -1, f"cannot start {task['cmd'][0]}: {exc}"
    result["seconds"] = time.monotonic() - began
    result["status"], result["error"] = verdict(code, error, log, task.get("expect", ()))
    result["returncode"] = code
    if result["status"] == "ok" and task["kind"] == "shot":
        result["metrics"] = read_metrics(Path(task["expect"][0]))
    return result


def verdict(code, error, log, expect):
    """(status, one-line error) from an exit code (None: timed out) and the log."""
    if code is None:
        return "timeout", error
    if error:
        return "failed", error
    crash = _signal_name(code)
    if crash:
        last = last_error_line(log)
        return "crashed", f"killed by {crash}" + (f" after: {last}" if last else "")
    if code != 0:
        return "failed", last_error_line(log) or f"exit code {code}"
    missing = [Path(p).name for p in expect if not Path(p).is_file()]
    if missing:
        return "failed", f"exit code 0 but it wrote no {missing[0]}"
    return "ok", ""


def _signal_name(code):
    """SIGSEGV for a process killed by a signal (-11), or by a shell reporting it (139)."""
    number = -code if code < 0 else code - 128 if code > 128 else 0
    try:
        return signal.Signals(number).name if number else ""
    except ValueError:
        return ""


def last_error_line(log):
    """The last line of the log that is not a progress line, cut to 300 characters."""
    try:
        with open(log, "rb") as handle:
            handle.seek(max(0, os.path.getsize(log) - TAIL_BYTES))
            text = handle.read().decode("utf-8", "replace")
    except OSError:
        return ""
    for line in reversed(text.splitlines()):
        line = " ".join(line.split())
        if line and not line.startswith(NOISE):
            return line[:300]
    return ""


def read_metrics(path):
    """metrics.json without its long per-fragment and per-frame lists."""
    metrics = json.loads(Path(path).read_text())
    return {k: v for k, v in metrics.items() if k not in DROPPED_METRICS}
