"""The median both live benchmarks (bench_live.py, bench_pipeline.py's live stage) report."""


def median(values):
    """The middle value (the upper of the two middle ones for an even count), 0.0 for none:
    the figure of a run of frames, and of runs, in both live benchmarks."""
    values = sorted(values)
    return values[len(values) // 2] if values else 0.0
