"""A batch's summary: summary.json (one row per shot) and summary.md (a table)."""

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
