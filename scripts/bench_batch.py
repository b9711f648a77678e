"""Wall time of one batch of 8 small shots: --workers 1, --workers 2, a local Dask cluster.

    .venv/bin/python scripts/bench_batch.py [--count 64] [--frames 1:48] [--repeat 2]

Each run is the whole command (`shot.py --batch ... --out ...`, planning included) into a
fresh folder; the three ways take turns, --repeat times, and the best run of each counts.
The Dask cluster (a `dask scheduler` and two `dask worker --nworkers 1 --nthreads 1`, all on
127.0.0.1) is started before and stopped after, outside the timing; it idles during the
local runs. Prints the figures and writes out/bench_batch.json. Not part of
the test suite.
"""

import argparse
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENES = ("paper_cube", "pillar_crane", "orbit_ico")


def _batch(folder, count, frames):
    entries = [
        {"name": f"shot_{i}", "scene": SCENES[i % 3], "fracture": "VORONOI", "count": count,
         "seed": i, "frames": frames}
        for i in range(8)
    ]  # fmt: skip
    path = Path(folder) / "bench.json"
    path.write_text(json.dumps(entries))
    return path


def _timed(batch, out, *extra):
    shutil.rmtree(out, ignore_errors=True)
    command = [sys.executable, str(ROOT / "scripts" / "shot.py"), "--batch", str(batch)]
    began = time.perf_counter()
    done = subprocess.run([*command, "--out", str(out), "--quiet", *extra], capture_output=True)
    seconds = time.perf_counter() - began
    if done.returncode != 0:
        sys.exit(f"bench_batch: {' '.join(extra)} failed: {done.stderr.decode()[-500:]}")
    return seconds


def _cluster(log):
    import distributed

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    dask, address = Path(sys.executable).with_name("dask"), f"tcp://127.0.0.1:{port}"
    worker = ["worker", address, "--host", "127.0.0.1", "--nworkers", "1", "--nthreads", "1"]
    commands = [["scheduler", "--host", "127.0.0.1", "--port", str(port)], worker, worker]
    processes = [
        subprocess.Popen(
            [dask, *c, "--no-dashboard"], stdout=log, stderr=log, start_new_session=True
        )
        for c in commands
    ]
    with distributed.Client(address, timeout="30s") as client:
        client.wait_for_workers(2, timeout=60)
    return address, processes


def _stop(processes):
    for process in reversed(processes):
        os.killpg(process.pid, signal.SIGTERM)
    for process in processes:
        process.wait(timeout=30)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=64)
    parser.add_argument("--frames", default="1:48")
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--json", default=str(ROOT / "out" / "bench_batch.json"))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        batch, out = _batch(tmp, args.count, args.frames), Path(tmp) / "out"
        figures = {"shots": 8, "count": args.count, "frames": args.frames, "cores": os.cpu_count()}
        figures["load_average_before"] = os.getloadavg()[0]
        with open(Path(tmp) / "cluster.log", "wb") as log:
            address, processes = _cluster(log)
            modes = {
                "workers_1_s": ["--workers", "1"],
                "workers_2_s": ["--workers", "2"],
                "dask_2_workers_s": ["--scheduler", address],
            }
            runs = {key: [] for key in modes}
            try:  # interleaved, so that load from elsewhere weighs on every mode alike
                for _ in range(args.repeat):
                    for key, extra in modes.items():
                        runs[key].append(_timed(batch, out, *extra))
            finally:
                _stop(processes)
        figures.update({key: min(times) for key, times in runs.items()})
        figures["runs"] = runs
    figures["workers_2_over_1"] = figures["workers_2_s"] / figures["workers_1_s"]
    figures["dask_over_workers_2"] = figures["dask_2_workers_s"] / figures["workers_2_s"]
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(figures, indent=2))
    for key, value in figures.items():
        if key == "runs":
            continue
        print(f"{key:>22}: {value:.3f}" if isinstance(value, float) else f"{key:>22}: {value}")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
