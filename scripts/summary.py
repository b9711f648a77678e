"""A batch's summary: summary.json (one row per shot), summary.md (a table) and summary.png
(a contact sheet: a row of pictures per shot, its hits before and after in the caption)."""

import os
from pathlib import Path

import numpy as np

SUMMARY_KEYS = (
    "shot",
    "fragments",
    "frames",
    "hits_before",
    "hits",
    "clip_intrusions_before",
    "clip_intrusions",
    "touched",
    "effort_dv",
    "rebake_max_deviation_m",
    "fracture_seconds",
    "bake_seconds",
    "control_seconds",
    "total_seconds",
)
# What a complete metrics.json has (``--resume`` reruns a shot whose file lacks one).
REQUIRED = frozenset(SUMMARY_KEYS) - {"shot"}


def final(job):
    """(status, error, log) of a job: its shot's, or that of its first render chunk that failed."""
    result = job.result
    if result is None:
        return "not run", "the batch stopped before it", ""
    for chunk in job.chunks if result["status"] == "ok" else ():
        if chunk["status"] != "ok":
            part = chunk["log"].rsplit("/", 1)[-1].removesuffix(".log")
            return chunk["status"], f"{part}: {chunk['error']}", chunk["log"]
    return result["status"], result["error"], result["log"]


def rows(jobs):
    """One dict per shot, in the batch file's order: status, error, log, the main metrics."""
    table = []
    for job in jobs:
        status, error, log = final(job)
        result = job.result or {}
        seconds = result.get("seconds", 0.0) + sum(c["seconds"] for c in job.chunks)
        row = {"name": job.name, "status": status, "error": error, "log": log}
        row.update(seconds=seconds, resumed=bool(result.get("resumed")))
        metrics = result.get("metrics") or {} if status == "ok" else {}
        row.update({k: metrics[k] for k in SUMMARY_KEYS if k in metrics})
        if metrics.get("renders"):
            row["renders"] = len(metrics["renders"])
        table.append(row)
    return table


def _cell(row, key, form="{}"):
    return form.format(row[key]) if row.get(key) is not None else "-"


def markdown(table):
    """A small Markdown table of a batch, one row per shot, then what went wrong where."""
    lines = [
        "| shot | fragments | frames | hits | clip intrusions | pushed | added dv (m/s) "
        "| re-bake dev (m) | seconds | status |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for row in table:
        if row["status"] != "ok":
            lines.append(f"| {row['name']} | - | - | - | - | - | - | - | - | {row['status']} |")
            continue
        status = "ok (resumed)" if row["resumed"] else "ok"
        lines.append(
            f"| {row['name']} | {row['fragments']} | {row['frames']} "
            f"| {row['hits_before']} -> {row['hits']} "
            f"| {row['clip_intrusions_before']} -> {row['clip_intrusions']} "
            f"| {row['touched']} | {row['effort_dv']:.2f} "
            f"| {_cell(row, 'rebake_max_deviation_m', '{:.2g}')} "
            f"| {row['total_seconds']:.1f} | {status} |"
        )
    failed = [row for row in table if row["status"] != "ok"]
    if failed:
        lines += ["", f"{len(failed)} of {len(table)} shots did not finish:", ""]
        lines += [f"- `{r['name']}` {r['status']}: {r['error']} (log: {r['log']})" for r in failed]
    return "\n".join(lines) + "\n"


# --- the contact sheet: summary.png, one row per shot -------------------------------------------

SHEET_FRAMES = 4  # pictures a row: the shot's first frame, its last, and evenly between


def _pictures(job):
    """A finished shot's pictures: its renders (or render chunks' frames), else its stills."""
    metrics = (job.result or {}).get("metrics") or {}
    found = [Path(p) for p in metrics.get("renders") or metrics.get("stills") or []]
    if not found:
        found = sorted((job.out / "frames").glob("frame_*.png"))
    found = [p for p in found if p.is_file()]
    if len(found) <= SHEET_FRAMES:
        return found
    picks = np.linspace(0, len(found) - 1, SHEET_FRAMES).round().astype(int)
    return [found[i] for i in picks]


def sheet_rows(table, jobs):
    """(name, caption, picture paths) per shot, in the summary's order."""
    rows = []
    for row, job in zip(table, jobs, strict=True):
        if row["status"] == "ok":
            caption = (
                f"{row['name']}: hits {row['hits_before']} -> {row['hits']}, clip intrusions "
                f"{row['clip_intrusions_before']} -> {row['clip_intrusions']}, "
                f"{row['fragments']} fragments"
            )
            rows.append((row["name"], caption, _pictures(job)))
        else:
            rows.append((row["name"], f"{row['name']}: {row['status']} ({row['error']})", []))
    return rows


def contact_sheet(rows, path, row_inches=1.6):
    """Draw ``sheet_rows`` into ``path`` (PNG, written whole: a temporary name, then renamed):
    a row per shot, its pictures left to right, the caption above them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    figure, axes = plt.subplots(
        len(rows), SHEET_FRAMES, figsize=(SHEET_FRAMES * 2.2, row_inches * len(rows)),
        squeeze=False,
    )  # fmt: skip
    for (_, caption, pictures), line in zip(rows, axes, strict=True):
        for k, ax in enumerate(line):
            ax.set_axis_off()
            if k < len(pictures):
                ax.imshow(plt.imread(str(pictures[k])))
            elif k == 0:
                ax.text(0.0, 0.5, "no picture", transform=ax.transAxes, color="0.4")
        line[0].set_title(caption, loc="left", fontsize=8, pad=3)
    figure.tight_layout()
    partial = path.with_name(f".{path.name}.partial.png")
    figure.savefig(partial, dpi=100)
    plt.close(figure)
    os.replace(partial, path)
    return path
