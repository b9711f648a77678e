"""What the prediction's margin costs and buys: the paper's method and CamDodge, each run
with and without CamDodge's margin, on one shot (issue 40: the pillar_crane xfail's blame).

    .venv/bin/python scripts/bench_margin.py [--scene pillar_crane] [--count 125]
        [--frames 1:48] [--margin 0.1] [--out out/bench/margin.json]

Each variant is ``scripts/evaluate.py`` with the methods ``paper`` and ``camdodge``, the
margin of one of them changed (nothing else): the paper's method given ``--margin``, and
CamDodge given 0. Prints hits, near-clip intrusions, fragments pushed and added velocity.
"""

import argparse
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))

import evaluate  # noqa: E402
import shotlib  # noqa: E402  (registers the add-on tree on sys.path)

from camdodge_addon.stages import compare  # noqa: E402

VARIANTS = ("as shipped", "paper with the margin", "camdodge without it")


def run(variant, margin, args):
    real = compare.dodge.dodge

    def dodge(scene, **settings):
        paper = settings.get("paper_bookkeeping", False)
        if variant == VARIANTS[1] and paper:
            settings["margin"] = margin
        if variant == VARIANTS[2] and not paper:
            settings["margin"] = 0.0
        return real(scene, **settings)

    compare.dodge.dodge = dodge
    try:
        with tempfile.TemporaryDirectory() as folder:
            out = Path(folder) / "metrics.json"
            argv = ["--scene", args.scene, "--count", str(args.count), "--frames", args.frames,
                    "--methods", "paper,camdodge", "--json", str(out), "--quiet"]  # fmt: skip
            if evaluate.main(argv):
                raise SystemExit(f"bench_margin: evaluate failed for '{variant}'")
            return json.loads(out.read_text())["methods"]
    finally:
        compare.dodge.dodge = real


def main(argv=None):
    parser = argparse.ArgumentParser(prog="bench_margin.py")
    parser.add_argument("--scene", default="pillar_crane")
    parser.add_argument("--count", type=int, default=125)
    parser.add_argument("--frames", default="1:48")
    parser.add_argument("--margin", type=float, default=0.1, help="CamDodge's default (m)")
    parser.add_argument("--out", default=str(ROOT / "out" / "bench" / "margin.json"))
    args = parser.parse_args(argv)
    keys = ("hits", "clip_intrusions", "touched", "effort_dv")
    table = {}
    for variant in VARIANTS:
        results = run(variant, args.margin, args)
        table[variant] = {m: {k: results[m][k] for k in keys} for m in ("paper", "camdodge")}
        for method, row in table[variant].items():
            print(f"{variant:24s} {method:9s} " + "  ".join(f"{k} {row[k]:.4g}" for k in keys))
    shotlib.write_atomically(Path(args.out), json.dumps(table, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
