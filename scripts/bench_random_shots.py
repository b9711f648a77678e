"""Random shots through the dodge (scripts/random_shots.py), 20 by default: a JSON record.

    python scripts/bench_random_shots.py [--shots 20] [--out out/bench_random_shots.json]

Each shot threatens the camera with at least 3 fragments the dodge could steer clear. Per
shot: the draw and how many tries it took, hits before and after, the hits of fragments
the dodge could have steered clear (a failure), every exempted fragment with its reason,
and the clearance kept. The suite runs 5 of these (tests/test_random_shots.py).
"""

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))

import shotlib  # noqa: E402, I001  (registers the add-on tree on sys.path)
import random_shots  # noqa: E402


def main(argv=None):
    parser = argparse.ArgumentParser(prog="bench_random_shots.py")
    parser.add_argument("--shots", type=int, default=20)
    parser.add_argument("--out", default=str(ROOT / "out" / "bench_random_shots.json"))
    options = parser.parse_args(argv)
    shotlib.ensure_registered()
    shots = []
    for seed in range(options.shots):
        began = time.perf_counter()
        try:
            with shotlib.blender_stdout_silenced():
                report = random_shots.run(seed)
        except RuntimeError as exc:  # no draw threatened the camera enough
            report = {"shot": {"seed": seed}, "error": str(exc)}
        report["seconds"] = time.perf_counter() - began
        shots.append(report)
        print(f"seed {seed}: {json.dumps({k: v for k, v in report.items() if k != 'shot'})}")
    failed = [s["shot"]["seed"] for s in shots if s.get("unsteered_hits") or "error" in s]
    summary = {
        "shots": len(shots),
        "threatened_steerable": sum(s.get("threatened_steerable", 0) for s in shots),
        "hits_before": sum(s.get("hits_before", 0) for s in shots),
        "hits_after": sum(s.get("hits_after", 0) for s in shots),
        "unsteered_hits": sum(len(s.get("unsteered_hits", [])) for s in shots),
        "exempted": sum(len(s.get("exempted", {})) for s in shots),
        "failed_seeds": failed,
    }
    Path(options.out).parent.mkdir(parents=True, exist_ok=True)
    Path(options.out).write_text(json.dumps({"summary": summary, "shots": shots}, indent=2))
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
