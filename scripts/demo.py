"""`make demo`: the paper's experiment through the whole evaluation, in a few minutes.

    python scripts/demo.py [--out out/demo] [--update-docs] [--quiet]

A 1 m cube bursts into 512 boxes in front of a camera dollying toward it (72 frames); it is
run with no control, the invisible wall, the repelling field, the paper's settings and
CamDodge (scripts/evaluate.py), and the camera's view is rendered with Cycles on the CPU at
320x180 for the unsteered and the steered shot. Leaves in OUT: report.md and the figures,
renders/, overlay.png (the viewport overlay's geometry), metrics.json and shot.blend (the
CamDodge result, baked; open it in Blender and press play). Prints the table.
--update-docs copies the figures to docs/figures/ and the table to docs/RESULTS.md.
"""

import argparse
import os
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))

import evaluate  # noqa: E402

DOC_FIGURES = (
    "views.png", "candidates.png", "top_view.png", "bars.png", "pile_up.png", "overlay.png",
)  # fmt: skip


def small_png(source, target):
    """Copy a PNG as 256 colours (renders' noise makes full-colour PNGs large in git)."""
    try:
        from PIL import Image  # comes with matplotlib
    except ImportError:
        shutil.copy2(source, target)
        return
    with Image.open(source) as image:
        image.convert("RGB").quantize(colors=256).save(target, optimize=True)


RESULTS = ROOT / "docs" / "RESULTS.md"
TABLE_START, TABLE_END = "<!-- make demo: table -->", "<!-- /make demo: table -->"


def demo_table(report_md):
    """The method table of the demo's report.md (its first Markdown table) without its
    seconds, which change from run to run where the shot does not."""
    lines = report_md.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| method |"))
    end = next((i for i in range(start, len(lines)) if not lines[i].startswith("|")), len(lines))
    rows = [line.strip().strip("|").split("|") for line in lines[start:end]]
    keep = [k for k, name in enumerate(rows[0]) if not name.strip().endswith("_seconds")]
    return "\n".join("|" + "|".join(row[k] for k in keep) + "|" for row in rows)


def check_results(report_md, results_path=RESULTS, update=False):
    """Hold docs/RESULTS.md's demo table against this run's: "same", "updated" (``update``)
    or "differs". The table stands between TABLE_START and TABLE_END."""
    text = results_path.read_text()
    head, _, rest = text.partition(TABLE_START)
    old, _, tail = rest.partition(TABLE_END)
    if not rest or not tail and TABLE_END not in rest:
        raise ValueError(f"{results_path} has no {TABLE_START} ... {TABLE_END} block")
    table = demo_table(report_md)
    if old.strip() == table.strip():
        return "same"
    if not update:
        return "differs"
    results_path.write_text(f"{head}{TABLE_START}\n{table}\n{TABLE_END}{tail}")
    return "updated"


def main(argv=None):
    parser = argparse.ArgumentParser(prog="demo.py", description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=str(ROOT / "out" / "demo"))
    parser.add_argument("--update-docs", action="store_true", help="copy figures to docs/")
    parser.add_argument("--samples", type=int, default=4, help="Cycles samples per pixel")
    parser.add_argument("--quiet", action="store_true")
    options = parser.parse_args(sys.argv[1:] if argv is None else argv)
    out = Path(options.out)
    began = time.perf_counter()
    args = [
        "--scene",
        "paper_cube",
        "--methods",
        ",".join(evaluate.METHODS),
        "--json",
        str(out / "metrics.json"),
        "--report",
        str(out),
        "--blend",
        str(out / "shot.blend"),
        "--render",
        "--resolution",
        "320x180",
        "--samples",
        str(options.samples),
    ]
    if options.quiet:
        args.append("--quiet")
    code = evaluate.main(args)
    if code != 0:
        return code
    # The viewport overlay's geometry for the dodged shot (it cannot draw in background mode).
    import bpy
    from overlay_figure import overlay_figure

    bpy.ops.wm.open_mainfile(filepath=str((out / "shot.blend").resolve()))
    overlay_figure(bpy.context.scene, out / "overlay.png")
    state = check_results((out / "report.md").read_text(), update=options.update_docs)
    print(
        f"demo: docs/RESULTS.md's table is {state}"
        + (" (run scripts/demo.py --update-docs)" if state == "differs" else ""),
        file=sys.stderr,
    )
    if options.update_docs:
        docs = ROOT / "docs" / "figures"
        docs.mkdir(parents=True, exist_ok=True)
        for name in DOC_FIGURES:
            if (out / name).is_file():
                small_png(out / name, docs / name)
        print(f"demo: figures copied to {docs.relative_to(ROOT)}", file=sys.stderr)
    print(
        f"demo: report {out / 'report.md'}, open {out / 'shot.blend'} in Blender "
        f"({time.perf_counter() - began:.0f} s)",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    # The 4.2 wheel segfaults in its own exit handlers after a dodge (motors in the file);
    # the work is done and written, so leave without them.
    os._exit(code)
