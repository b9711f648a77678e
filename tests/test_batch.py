"""Shot batches at farm scale (scripts/batch.py, farm.py, farmtask.py): every shot in its own
process, on a local pool or a real Dask cluster on 127.0.0.1; failures recorded, resumable.

Small shots (27 fragments, 24 frames) keep each shot's process at a second or two.
"""

import json
import os
import shlex
import signal
import socket
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SHOT_PY = ROOT / "scripts" / "shot.py"
if str(ROOT / "scripts") not in sys.path:
    sys.path.insert(0, str(ROOT / "scripts"))
SMALL = {"scene": "paper_cube", "fracture": "GRID", "count": 27, "frames": "1:24"}
SHOT_FILES = {  # shot files whose build goes wrong in the shot's own process
    "crash": "import os, signal\n\ndef build(context):\n    os.kill(os.getpid(), signal.SIGSEGV)\n",
    "boom": "def build(context):\n    raise RuntimeError('this build is broken')\n",
    "slow": "import time\n\ndef build(context):\n    time.sleep(60)\n",
}


def run_cli(*args, cwd=None, timeout=300):
    return subprocess.run(
        [sys.executable, str(SHOT_PY), *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd or ROOT,
        timeout=timeout,
    )


def write_batch(path, entries):
    path.write_text(json.dumps(entries))
    return path


def summary_of(out):
    return {row["name"]: row for row in json.loads((out / "summary.json").read_text())}


@pytest.fixture(scope="module")
def shot_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("shots")
    for name, body in SHOT_FILES.items():
        (folder / f"{name}.py").write_text("from paper_cube import SHOT  # noqa: F401\n" + body)
    return {name: str(folder / f"{name}.py") for name in SHOT_FILES}


@pytest.fixture(scope="module")
def failing_batch(tmp_path_factory, shot_files):
    """One good shot, one that segfaults, one whose build raises, one that times out.

    The timeout leaves the good shot (about 3 s alone) room on a busy machine."""
    tmp = tmp_path_factory.mktemp("failing")
    batch = write_batch(
        tmp / "shots.json",
        [
            {"name": "good", **SMALL},
            {"name": "crash", "scene": shot_files["crash"]},
            {"name": "boom", "scene": shot_files["boom"]},
            {"name": "slow", "scene": shot_files["slow"]},
        ],
    )
    out = tmp / "out"
    done = run_cli("--batch", batch, "--out", out, "--workers", "2", "--shot-timeout", "12")
    return out, done


def test_failures_are_recorded_and_the_others_go_on(failing_batch):
    out, done = failing_batch
    assert done.returncode == 1, done.stderr
    assert done.stderr.strip().splitlines()[-1] == (
        f"shot.py: 3 of 4 shots failed (see {out / 'summary.md'})"
    )
    rows = summary_of(out)
    assert list(rows) == ["good", "crash", "boom", "slow"]  # the batch file's order
    assert {name: row["status"] for name, row in rows.items()} == {
        "good": "ok", "crash": "crashed", "boom": "failed", "slow": "timeout",
    }  # fmt: skip
    assert rows["crash"]["error"] == "killed by SIGSEGV"
    assert rows["boom"]["error"] == "RuntimeError: this build is broken"
    assert rows["slow"]["error"] == "no result after 12 s: stopped"
    for name, row in rows.items():
        assert row["log"] == str((out / name / "shot.log").resolve())
        assert Path(row["log"]).is_file()
        assert (out / name / "metrics.json").is_file() == (name == "good")
    assert "Traceback" in (out / "boom" / "shot.log").read_text()
    good = rows["good"]
    assert good["fragments"] == 27 and good["frames"] == 25 and good["hits"] == 0
    assert (out / "good" / "shot.blend").is_file() and (out / "good" / "entry.sha256").is_file()
    table = (out / "summary.md").read_text()
    assert "| good | 27 | 25 | " in table and "| crash | - |" in table
    boom = f"- `boom` failed: RuntimeError: this build is broken (log: {rows['boom']['log']})"
    assert boom in table


def test_a_progress_line_per_finished_shot(failing_batch):
    _, done = failing_batch
    lines = [line for line in done.stderr.splitlines() if line.startswith("batch: ")]
    assert [line.split()[1] for line in lines] == ["1/4", "2/4", "3/4", "4/4"]
    assert all(" s elapsed, about " in line and " s left; " in line for line in lines)
    assert lines[-1].split("; ")[1].startswith("slow shot timeout")  # the timeout ends last


def test_resume_skips_unchanged_shots_and_reruns_the_others(tmp_path):
    entries = [
        {"name": "same", **SMALL},
        {"name": "changed", **SMALL, "no_dodge": True},
        {"name": "incomplete", **SMALL, "mode": "SPHERE"},
    ]
    out = tmp_path / "out"
    done = run_cli("--batch", write_batch(tmp_path / "a.json", entries), "--out", out, "--quiet")
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""  # --quiet: no progress lines
    stamp = (out / "same" / "metrics.json").stat().st_mtime_ns
    entries[1]["count"] = 8  # new settings: rerun
    (out / "incomplete" / "metrics.json").write_text('{"fragments": 27}')  # a cut-off file
    batch = write_batch(tmp_path / "b.json", entries)
    done = run_cli("--batch", batch, "--out", out, "--resume", "--workers", "2")
    assert done.returncode == 0, done.stderr
    assert "batch: same unchanged and done: skipped" in done.stderr
    rows = summary_of(out)
    assert [rows[n]["resumed"] for n in rows] == [True, False, False]
    assert all(row["status"] == "ok" for row in rows.values())
    assert (out / "same" / "metrics.json").stat().st_mtime_ns == stamp
    assert rows["same"]["fragments"] == 27 and rows["changed"]["fragments"] == 8
    assert rows["incomplete"]["hits"] == 0
    assert "| same | 27 | 25 | 3 -> 0 |" in (out / "summary.md").read_text()
    assert "ok (resumed)" in (out / "summary.md").read_text()


def _pixels(path):
    """The decompressed image data of a PNG (its text chunks hold the render time)."""
    data, i = Path(path).read_bytes(), 8
    pixels = b""
    while i < len(data):
        (size,) = struct.unpack(">I", data[i : i + 4])
        if data[i + 4 : i + 8] == b"IDAT":
            pixels += data[i + 8 : i + 8 + size]
        i += 12 + size
    return zlib.decompress(pixels)


@pytest.mark.render
def test_render_chunks_give_the_frames_of_one_process(tmp_path):
    render = {"render": True, "resolution": "64x36", "samples": 1, "every": 6}
    batch = write_batch(tmp_path / "r.json", [{"name": "cube", **SMALL, **render}])
    out = tmp_path / "out"
    done = run_cli("--batch", batch, "--out", out, "--workers", "2", "--render-chunk", "3")
    assert done.returncode == 0, done.stderr
    frames = sorted((out / "cube" / "frames").glob("*.png"))
    # 0..24 (the scene starts a frame before the blast on frame 1), every 6th, 3 a chunk
    assert [p.name for p in frames] == [f"frame_{f:04d}.png" for f in (0, 6, 12, 18, 24)]
    assert sorted(p.name for p in (out / "cube").glob("render_*.log")) == [
        "render_0000-0012.log",
        "render_0018-0024.log",
    ]
    metrics = json.loads((out / "cube" / "metrics.json").read_text())
    assert [Path(p).name for p in metrics["renders"]] == [p.name for p in frames]
    assert summary_of(out)["cube"]["renders"] == 5
    one = tmp_path / "one"  # the same shot rendered inside its own process
    words = [w for k, v in {**SMALL, **render}.items() for w in (f"--{k}", v) if v is not True]
    done = subprocess.run(
        [sys.executable, SHOT_PY, *map(str, words), "--render", "--quiet", "--out", one],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    for frame in frames:
        assert _pixels(frame) == _pixels(one / "frames" / frame.name), frame.name


def test_emitted_commands_run_anywhere_and_resume_collects_them(tmp_path):
    entries = [{"name": "a", **SMALL}, {"name": "b", **SMALL, "seed": 2, "no_dodge": True}]
    batch = write_batch(tmp_path / "e.json", entries)
    out, commands = tmp_path / "out", tmp_path / "farm" / "commands.txt"
    done = run_cli("--batch", batch, "--out", "out", "--emit-commands", commands, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert not out.exists()  # written, not run
    lines = commands.read_text().splitlines()
    assert len(lines) == 2
    for line, name in zip(lines, "ab", strict=True):
        words = shlex.split(line)
        assert words[:2] == [sys.executable, str(SHOT_PY)]
        assert words[words.index("--out") + 1] == str(out / name)
        # What a farm manager does: run the line as it is, from anywhere.
        ran = subprocess.run(words, capture_output=True, text=True, cwd="/")
        assert ran.returncode == 0, ran.stderr
    done = run_cli("--batch", batch, "--out", out, "--resume")
    assert done.returncode == 0, done.stderr
    rows = summary_of(out)
    assert [row["resumed"] for row in rows.values()] == [True, True]
    assert rows["b"]["touched"] == 0


# --- a real Dask cluster on 127.0.0.1 -----------------------------------------------------------


def _free_port():
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A `dask scheduler` and two `dask worker`s (one task each), stopped afterwards."""
    import distributed

    dask = Path(sys.executable).with_name("dask")
    address = f"tcp://127.0.0.1:{_free_port()}"
    log = open(tmp_path_factory.mktemp("dask") / "cluster.log", "wb")  # noqa: SIM115
    common = ["--no-dashboard"]
    commands = [[dask, "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1]]]
    worker = ["worker", address, "--host", "127.0.0.1", "--nworkers", "1", "--nthreads", "1"]
    commands += [[dask, *worker]] * 2
    processes = []
    try:
        for command in commands:
            processes.append(
                subprocess.Popen(
                    [*command, *common], stdout=log, stderr=log, start_new_session=True
                )
            )
        with distributed.Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for process in reversed(processes):
            os.killpg(process.pid, signal.SIGTERM)
        for process in processes:
            try:
                process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
        log.close()


def test_batch_on_a_dask_cluster(dask_cluster, shot_files, tmp_path):
    entries = [
        {"name": "cube", **SMALL},
        {"name": "crash", "scene": shot_files["crash"]},
        {"name": "frames", **SMALL, "render": True, "resolution": "32x18", "samples": 1,
         "every": 12},
    ]  # fmt: skip
    batch = write_batch(tmp_path / "d.json", entries)
    out = tmp_path / "shared" / "out"  # a path every worker sees (here: the same machine)
    done = run_cli("--batch", batch, "--out", out, "--scheduler", dask_cluster, "--render-chunk", 1)
    assert done.returncode == 1, done.stderr
    assert "shot.py: 1 of 3 shots failed" in done.stderr
    rows = summary_of(out)
    assert [rows[n]["status"] for n in ("cube", "crash", "frames")] == ["ok", "crashed", "ok"]
    assert rows["crash"]["error"] == "killed by SIGSEGV"
    assert rows["cube"]["fragments"] == 27 and rows["cube"]["hits"] == 0
    assert (out / "cube" / "shot.blend").is_file() and (out / "crash" / "shot.log").is_file()
    assert sorted(p.name for p in (out / "frames" / "frames").iterdir()) == [
        "frame_0000.png",
        "frame_0012.png",
        "frame_0024.png",
    ]
    assert rows["frames"]["renders"] == 3
    assert (out / "frames" / "render_0012-0012.log").is_file()


# --- bad input: one line on stderr, exit code 2, nothing written --------------------------------


def test_unreachable_scheduler_fails_fast_and_writes_nothing(tmp_path):
    batch = write_batch(tmp_path / "s.json", [SMALL])
    out = tmp_path / "out"
    began = time.monotonic()
    address = f"tcp://127.0.0.1:{_free_port()}"  # nothing listens there
    done = run_cli("--batch", batch, "--out", out, "--scheduler", address)
    assert time.monotonic() - began < 10
    assert done.returncode == 2
    assert done.stderr.splitlines() == [
        f"shot.py: cannot reach the Dask scheduler at {address}: "
        f"Timed out trying to connect to {address} after 5 s"
    ]
    assert not out.exists()


BAD_BATCHES = {
    "unknown scene in one entry": (
        [SMALL, {"scene": "no_such_shot"}],
        [],
        "shot 2 in bad.json: unknown scene 'no_such_shot'",
    ),
    "missing blend in one entry": (
        [SMALL, SMALL, {"blend": "gone.blend", "object": "Cube"}],
        [],
        "shot 3 in bad.json: no such .blend file: gone.blend",
    ),
    "a batch option in an entry": ([{**SMALL, "workers": 2}], [], "unknown key(s) workers"),
    "output folder not writable": ([SMALL], ["--out", "/proc/camdodge/out"], "cannot write to"),
    "output is a file": ([SMALL], ["--out", "{tmp}/bad.json/out"], "is not a folder"),
    "no workers": ([SMALL], ["--workers", "0"], "--workers must be at least 1"),
    "bad timeout": ([SMALL], ["--shot-timeout", "-1"], "--shot-timeout must be more than 0"),
    "bad chunk": ([SMALL], ["--render-chunk", "0"], "--render-chunk must be at least 1"),
    "bad scheduler": ([SMALL], ["--scheduler", "localhost:8786"], "use tcp://HOST:PORT"),
    "batch option alone": (None, ["--scene", "paper_cube", "--resume"], "goes with --batch"),
}


@pytest.mark.parametrize("case", BAD_BATCHES, ids=list(BAD_BATCHES))
def test_bad_input_exits_2_with_one_line(case, tmp_path):
    entries, extra, message = BAD_BATCHES[case]
    out = tmp_path / "out"
    args = ["--out", out] + [word.format(tmp=tmp_path) for word in extra]
    if entries is not None:
        args = ["--batch", write_batch(tmp_path / "bad.json", entries), *args]
    done = run_cli(*args, cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("shot.py: ") and message in lines[0], lines
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == (["bad.json"] if entries else [])


# --- in-process pieces ------------------------------------------------------------------------


def test_batch_options_are_not_passed_on_to_each_shot():
    import batchfile

    argv = ["--batch", "b.toml", "--workers", "2", "--resume", "--count=8", "--quiet",
            "--out=o", "--scheduler", "tcp://h:1", "--render-chunk", "4", "--k", "2"]  # fmt: skip
    assert batchfile.batch_defaults(argv) == ["--count=8", "--quiet", "--k", "2"]


def test_exit_codes_and_logs_make_one_line_verdicts(tmp_path):
    import farmtask

    log = tmp_path / "shot.log"
    log.write_text("shot: x: fracture\nbake: frame 3 :: 24\nshot.py: bad value\n\nbake: frame 4\n")
    assert farmtask.verdict(2, "", log, []) == ("failed", "shot.py: bad value")
    crash = ("crashed", "killed by SIGABRT after: shot.py: bad value")
    assert farmtask.verdict(-6, "", log, []) == crash
    assert farmtask.verdict(139, "", tmp_path / "none", [])[1] == "killed by SIGSEGV"
    assert farmtask.verdict(0, "", log, [tmp_path / "metrics.json"]) == (
        "failed", "exit code 0 but it wrote no metrics.json",
    )  # fmt: skip
    assert farmtask.verdict(None, "no result after 3 s: stopped", log, [])[0] == "timeout"
    assert farmtask.verdict(0, "", log, [log]) == ("ok", "")
