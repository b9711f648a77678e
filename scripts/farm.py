"""Where a batch's tasks run (a local pool of processes or a Dask cluster), and the loop
that hands them out, splits renders into chunks and prints a line per finished task."""

import concurrent.futures
import json
import logging
import sys
import time
import uuid
from pathlib import Path

import farmtask
from shotlib import ShotError

SCRIPTS = Path(__file__).resolve().parent
CONNECT_SECONDS = 5


def launcher(script):
    """The command prefix that runs a script of scripts/ the way this process runs."""
    import bpy

    if bpy.app.binary_path:  # inside a real blender: its children run in blender too
        return [bpy.app.binary_path, "-b", "--python", str(SCRIPTS / script), "--"]
    return [sys.executable, str(SCRIPTS / script)]


class LocalPool:
    """``--workers N``: N tasks at a time on this machine, each in its own process."""

    def __init__(self, workers):
        self.executor = concurrent.futures.ThreadPoolExecutor(max_workers=workers)

    def submit(self, task):
        return self.executor.submit(farmtask.run_task, task)

    def wait(self, pending):
        first = concurrent.futures.FIRST_COMPLETED
        return concurrent.futures.wait(pending, return_when=first).done

    def close(self):
        self.executor.shutdown(wait=True, cancel_futures=True)


class DaskPool:
    """``--scheduler tcp://HOST:PORT``: tasks go to the cluster's workers (farmtask by value)."""

    def __init__(self, address):
        try:
            import cloudpickle
            import distributed
        except ImportError:
            raise ShotError("--scheduler needs dask[distributed] (see requirements/)") from None
        if "://" not in address:
            raise ShotError(f"bad --scheduler '{address}': use tcp://HOST:PORT")
        cloudpickle.register_pickle_by_value(farmtask)
        quiet = logging.getLogger("distributed")
        level, quiet.level = quiet.level, logging.CRITICAL  # the one-line error says it all
        try:
            self.client = distributed.Client(
                address, timeout=f"{CONNECT_SECONDS}s", set_as_default=False
            )
        except Exception as exc:
            reason = str(exc).split("\n")[0] or type(exc).__name__
            raise ShotError(f"cannot reach the Dask scheduler at {address}: {reason}") from None
        finally:
            quiet.level = level
        self.completed = distributed.as_completed(loop=self.client.loop)

    def submit(self, task):
        key = f"camdodge-{task['kind']}-{task['name']}-{uuid.uuid4().hex[:8]}"
        future = self.client.submit(_by_value(), task, key=key, pure=False)
        self.completed.add(future)
        return future

    def wait(self, pending):
        return {next(self.completed)}  # every pending future was added by submit

    def close(self):
        self.client.close()


def _by_value():
    """A local function: plain pickle cannot send it, so Dask uses cloudpickle, which sends
    it and the farmtask module by value (neither the scheduler nor a worker imports it)."""

    def run(task):
        return farmtask.run_task(task)

    return run


def connect(scheduler, workers):
    return DaskPool(scheduler) if scheduler else LocalPool(workers)


def outcome(future, task):
    """The task's result dict, also when it never ran (a lost worker, a cancelled task)."""
    try:
        return future.result()
    except Exception as exc:
        error = " ".join(f"{type(exc).__name__}: {exc}".split())[:300]
        return {"name": task["name"], "kind": task["kind"], "log": task["log"],
                "status": "failed", "error": error, "seconds": 0.0}  # fmt: skip


def render_tasks(job, size, timeout):
    """The frames of a finished shot (every Nth) in chunks of ``size``, one task each."""
    metrics, plan = job.result["metrics"], job.plan
    first = metrics["frame_start"]
    frames = list(range(first, first + metrics["frames"], plan.every))
    tasks = []
    for i in range(0, len(frames), size):
        part = frames[i : i + size]
        cmd = [
            *launcher("render_frames.py"),
            "--blend", str(job.out / "shot.blend"),
            "--frames", f"{part[0]}:{part[-1]}",
            "--every", str(plan.every),
            "--resolution", "{}x{}".format(*plan.resolution),
            "--samples", str(plan.samples),
            "--out", str(job.out / "frames"),
        ]  # fmt: skip
        expect = [str(job.out / "frames" / f"frame_{f:04d}.png") for f in part]
        log = job.out / f"render_{part[0]:04d}-{part[-1]:04d}.log"
        tasks.append({"kind": "render", "name": job.name, "cmd": cmd, "cwd": str(SCRIPTS.parent),
                      "log": str(log), "timeout": timeout, "expect": expect})  # fmt: skip
    return tasks


def finish_renders(job):
    """All chunks of a shot rendered: list the frames in its metrics.json, as shot.py does."""
    renders = sorted(p for chunk in job.chunks for p in chunk["expect"])
    path = job.out / "metrics.json"
    metrics = json.loads(path.read_text())
    metrics["renders"] = renders
    path.write_text(json.dumps(metrics, indent=2, default=float))
    job.result["metrics"]["renders"] = renders


def drive(pool, jobs, args, resumed=None):
    """Run every job not ``resumed`` (a function: job -> result or False) to its end."""
    began, done, pending = time.monotonic(), 0, {}
    size = args.render_chunk

    def report(job, result):
        if args.quiet:
            return
        elapsed, total = time.monotonic() - began, done + len(pending)
        left = elapsed / done * (total - done)
        what = Path(result["log"]).stem if result["kind"] == "render" else "shot"
        state = result["status"] + (f": {result['error']}" if result["error"] else "")
        line = f"{done}/{total} done, {elapsed:.1f} s elapsed, about {left:.0f} s left"
        print(f"batch: {line}; {job.name} {what} {state} ({result['seconds']:.1f} s)",
              file=sys.stderr, flush=True)  # fmt: skip

    for job in jobs:
        job.result = resumed(job) if resumed else None
        chunked = bool(size and job.plan.render)
        if job.result:
            if not args.quiet:
                print(f"batch: {job.name} unchanged and done: skipped", file=sys.stderr)
            continue
        task = job.task(args.shot_timeout, chunked)
        pending[pool.submit(task)] = (job, task)
    while pending:
        for future in pool.wait(set(pending)):
            job, task = pending.pop(future)
            result = outcome(future, task)
            done += 1
            if task["kind"] == "shot":
                job.result = result
                if result["status"] == "ok" and size and job.plan.render:
                    job.parts = render_tasks(job, size, args.shot_timeout)
                    for part in job.parts:
                        pending[pool.submit(part)] = (job, part)
            else:
                job.chunks.append({**result, "expect": task["expect"]})
                if len(job.chunks) == len(job.parts) and all(
                    c["status"] == "ok" for c in job.chunks
                ):
                    finish_renders(job)
            report(job, result)
