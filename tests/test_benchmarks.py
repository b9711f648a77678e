"""The speed benchmarks (scripts/bench_pipeline.py, bench_live.py, bench_instructions.py) run
end to end.

Their figures are docs/RESULTS.md's Speed section; they run for minutes at full size and are
not timed here. Each runs once on the paper's shot at 8 fragments in a subprocess, so a
change that breaks a benchmark (its report, its printing) fails here, not after a
20-minute run.
"""

import json
import math
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LIVE_PARTS = {"read", "predict", "push", "keys", "rest"}


def run_script(name, *args):
    done = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / name), *map(str, args)],
        capture_output=True, text=True, cwd=ROOT, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    return done


def test_bench_pipeline_reports_every_stage_against_its_plain_bake(tmp_path):
    out = tmp_path / "pipeline.json"
    done = run_script("bench_pipeline.py", "--sizes", 2, "--frames", 12, "--repeat", 1,
                      "--out", out)  # fmt: skip
    (report,) = json.loads(out.read_text())["runs"]
    assert (report["fragments"], report["frames"]) == (8, 12)
    for name in ("plain_bake", "dodge", "dodge_verified", "dodge_unbaked", "evaluate"):
        assert report["stages"][name]["seconds"] > 0.0, name
    # Each dodge against the mean of the plain bakes either side of it: one before each
    # dodge and one after the last, in the order the rounds ran them.
    plains = report["stages"]["plain_bake"]["all_seconds"]
    assert len(plains) == 4
    for k, name in enumerate(("dodge", "dodge_verified", "dodge_unbaked")):
        (ratio,) = report["ratios_per_round"][name]
        (before,) = report["ratios_against_plain_before"][name]
        assert report[f"{name}_vs_plain_bake"] == ratio
        assert math.isfinite(ratio) and ratio > 0.0
        (seconds,) = report["stages"][name]["all_seconds"]
        assert math.isclose(ratio, seconds / ((plains[k] + plains[k + 1]) / 2))
        assert math.isclose(before, seconds / plains[k])
    # The verify's re-simulation gave its pass to the bit (world.bake, which every bake here
    # goes through, raises when a bake only plays the cache back).
    assert report["rebake_max_deviation_m"] == 0.0
    assert len(report["hits"]) == len(report["clip"]) == 3
    stages = report["stages"]
    evaluate = stages["evaluate"]["seconds"] / stages["first_bake"]["seconds"]
    assert report["evaluate_vs_plain_bake"] == evaluate
    # The memory figure: the dodge's peak above its own round's plain bake's peak.
    (memory,) = report["peak_mib_above_plain_bake_per_round"]["dodge"]
    assert report["dodge_peak_mib_above_plain_bake"] == memory
    peaks = [stage["peak_mib"] for stage in report["stages"].values()]
    assert min(peaks) > 0.0 and report["peak_rss_mib_process"] == max(peaks)
    live = report["live"]
    assert set(live["sections_ms"]) == LIVE_PARTS
    # The frame's first allocation is timed apart and inside the frame's figure.
    assert 0.0 < live["first_allocation_ms"] < live["controller_ms"]
    assert 0.0 < live["controller_ms_after_first_allocation"] < live["controller_ms"]
    assert "live mode:" in done.stdout and "ms a frame" in done.stdout


def test_bench_live_reports_each_run_and_its_sections(tmp_path):
    out = tmp_path / "live.json"
    done = run_script("bench_live.py", "--grid", 2, "--runs", 3, "--frames", 6,
                      "--allocator", "glibc", "--out", out)  # fmt: skip
    report = json.loads(out.read_text())
    assert report["fragments"] == 8
    summary = report["glibc"]
    figures = summary["controller_ms_per_run"]
    assert len(figures) == 3 and min(figures) > 0.0
    assert summary["median_of_runs_ms"] == statistics.median(figures)
    without = summary["after_first_allocation_ms_per_run"]
    assert len(without) == 3 and all(0.0 < w < f for w, f in zip(without, figures, strict=True))
    assert summary["median_after_first_allocation_ms"] == statistics.median(without)
    assert set(summary["sections_ms"]) == LIVE_PARTS
    assert "8 fragments, glibc" in done.stdout


def test_bench_instructions_counts_each_stage_against_its_plain_bake(tmp_path):
    # Under valgrind (on every machine of this workplace; bootstrap.sh installs it else).
    out = tmp_path / "instructions.json"
    done = run_script("bench_instructions.py", "--grid", 2, "--frames", 8, "--out", out)
    report = json.loads(out.read_text())
    assert report["fragments"] == 8
    counts = report["instructions"]
    # Each stage dumped on its own: a dodge's bake and handlers are counted in its own stage.
    for stage in ("plain_bake", "dodge", "plain_bake_again", "dodge_verified"):
        assert counts[stage]["bullet"] > 0, stage
        assert counts[stage]["total"] > counts[stage]["bullet"], stage
    assert counts["dodge"]["python_handlers"] > 0  # the controller ran in the steered pass
    # Clear Dodge's removal before the second plain bake is counted in no stage: the two
    # plain bakes run the same work (with it the second held 46% more at 8 fragments).
    again = counts["plain_bake_again"]["total"] / counts["plain_bake"]["total"]
    assert 0.95 < again < 1.05
    assert counts["dodge"]["animation"] > 0  # (found on 4.2's C symbol and 5.0's C++ one)
    # The verified dodge steps Bullet twice (pass and re-simulation), the dodge once.
    bullet = {stage: counts[stage]["bullet"] for stage in counts}
    assert 1.5 < bullet["dodge_verified"] / bullet["dodge"] < 2.5
    for dodge, base in (("dodge", "plain_bake"), ("dodge_verified", "plain_bake_again")):
        ratio = counts[dodge]["total"] / counts[base]["total"]
        assert report["vs_plain_bake"][dodge]["total"] == ratio
    assert report["results"]["dodge_verified"]["rebake_max_deviation_m"] == 0.0
    assert "dodge_verified:" in done.stdout and "x its plain bake" in done.stdout


def test_bench_instructions_reads_the_cache_simulation_and_estimates_cycles(tmp_path):
    """``--cache-sim`` dumps: every event's total (callgrind leaves trailing zeros out) and
    the cycle estimate, Ir + 10 first-level misses + 100 last-level ones."""
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import bench_instructions
    finally:
        sys.path.remove(str(ROOT / "scripts"))
    events = "events: Ir Dr Dw I1mr D1mr D1mw ILmr DLmr DLmw"
    dumps = {
        "plain_bake": "1000 300 200 10 20 5 1 2 3",
        "dodge": "1500 400 300 30 40 10 2 4",  # DLmw 0, left out
    }
    paths = []
    for number, (stage, totals) in enumerate(dumps.items(), start=1):
        path = tmp_path / f"callgrind.out.{number}"
        path.write_text(
            f"desc: Trigger: dump {stage}\n{events}\nsummary: {totals}\n\n"
            "fn=(1) btDiscreteDynamicsWorld::stepSimulation(float, int, float)\n"
            "0 700 1 2\n"
            f"totals: {totals}\n"
        )
        paths.append(path)
    counts = bench_instructions.read_dumps(paths)
    assert counts["plain_bake"]["total"] == 1000 and counts["plain_bake"]["bullet"] == 700
    assert counts["plain_bake"]["estimated_cycles"] == 1000 + 10 * 35 + 100 * 6
    assert counts["dodge"]["cache"]["DLmw"] == 0
    assert counts["dodge"]["estimated_cycles"] == 1500 + 10 * 80 + 100 * 6
    against = bench_instructions.ratios(counts)["dodge"]
    assert against["total"] == 1.5
    assert math.isclose(against["estimated_cycles"], 2900 / 1950)
