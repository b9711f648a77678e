"""The evaluation's figures, drawn from plain arrays (numpy and matplotlib only, no bpy).

Each function writes one PNG and returns its path. They follow the paper's figures:
``candidates_plot`` (Fig. 7, candidates against time step), ``top_view`` (Fig. 11,
trajectories from above with and without dodge), ``views_grid`` (Figs. 9 and 10, the
camera's view at four moments), plus ``pile_up_plot`` (the wall's flaw) and ``bar_table``
(the methods side by side). Bad input raises ``ValueError`` before anything is written.

Figures are drawn on a bare ``Figure`` with the Agg canvas, never through pyplot, so no
window or global state is involved and the scripts run headless.
"""

import os
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

DPI = 120
PLAIN_COLOR = "#9a9a9a"
STEERED_COLOR = "#d62728"
CAMERA_COLOR = "#1f1f1f"


def _new_figure(width_in, height_in):
    figure = Figure(figsize=(width_in, height_in), dpi=DPI, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _save(figure, path):
    path = Path(path)
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, format="png", dpi=DPI)
    return str(path)


def _series(series, what):
    """dict name -> 1-D finite float array, all the same length."""
    if not isinstance(series, dict) or not series:
        raise ValueError(f"{what}: give a non-empty dict of name -> values per frame")
    arrays = {}
    for name, values in series.items():
        array = np.asarray(values, dtype=np.float64)
        if array.ndim != 1 or array.size == 0:
            raise ValueError(
                f"{what}: '{name}' must be a non-empty 1-D sequence, got {array.shape}"
            )
        if not np.all(np.isfinite(array)):
            raise ValueError(f"{what}: '{name}' has values that are not finite")
        arrays[str(name)] = array
    lengths = {a.size for a in arrays.values()}
    if len(lengths) != 1:
        sizes = ", ".join(f"{n}: {a.size}" for n, a in arrays.items())
        raise ValueError(f"{what}: every series needs the same number of frames ({sizes})")
    return arrays


def candidates_plot(path, series, fps):
    """Collision candidates against time step, one line per method (the paper's Fig. 7).

    ``series``: dict name -> candidate count per control step (all the same length);
    ``fps``: steps per second, for the seconds axis on top.
    """
    arrays = _series(series, "candidates_plot")
    if not np.isfinite(fps) or fps <= 0:
        raise ValueError(f"candidates_plot: fps must be > 0, got {fps}")
    figure = _new_figure(6.4, 3.6)
    axes = figure.add_subplot()
    for name, counts in arrays.items():
        axes.step(np.arange(counts.size), counts, where="post", label=name, linewidth=1.6)
    axes.set_xlabel("time step")
    axes.set_ylabel("collision candidates")
    axes.set_ylim(bottom=0)
    axes.grid(alpha=0.3)
    axes.legend()
    seconds = axes.secondary_xaxis("top", functions=(lambda s: s / fps, lambda t: t * fps))
    seconds.set_xlabel("time (s)")
    return _save(figure, path)


def _trajectory_array(positions, name):
    array = np.asarray(positions, dtype=np.float64)
    if array.ndim != 3 or array.shape[2] != 3 or array.shape[0] < 2 or array.shape[1] < 1:
        raise ValueError(f"top_view: {name} must be (frames >= 2, fragments, 3), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"top_view: {name} has values that are not finite")
    return array


def top_view(path, plain_positions, dodged_positions, cam_positions, steered_mask):
    """Trajectories seen from above (world X-Y), plain bake left, dodged right (Fig. 11).

    ``plain_positions`` and ``dodged_positions``: (F, N, 3) fragment centres; ``cam_positions``:
    (F, 3) camera track; ``steered_mask``: (N,) bools, the fragments the dodge steered, drawn
    in red in both panels (so one sees where they would have gone).
    """
    plain = _trajectory_array(plain_positions, "plain_positions")
    dodged = _trajectory_array(dodged_positions, "dodged_positions")
    if plain.shape != dodged.shape:
        raise ValueError(
            f"top_view: plain {plain.shape} and dodged {dodged.shape} positions differ in shape"
        )
    frames, count, _ = plain.shape
    camera = np.asarray(cam_positions, dtype=np.float64)
    if camera.shape != (frames, 3):
        raise ValueError(f"top_view: cam_positions must be ({frames}, 3), got {camera.shape}")
    steered = np.asarray(steered_mask)
    if steered.shape != (count,):
        raise ValueError(f"top_view: steered_mask must be ({count},), got {steered.shape}")
    steered = steered.astype(bool)

    everything = np.concatenate([plain[..., :2].reshape(-1, 2), dodged[..., :2].reshape(-1, 2)])
    everything = np.concatenate([everything, camera[:, :2]])
    low, high = everything.min(axis=0), everything.max(axis=0)
    pad = 0.05 * max(float((high - low).max()), 1e-3)

    figure = _new_figure(10.0, 5.0)
    panels = figure.subplots(1, 2, sharex=True, sharey=True)
    for axes, positions, title in (
        (panels[0], plain, "without dodge"),
        (panels[1], dodged, "with dodge"),
    ):
        tracks = np.transpose(positions[..., :2], (1, 0, 2))  # (N, F, 2)
        axes.add_collection(
            LineCollection(tracks[~steered], colors=PLAIN_COLOR, linewidths=0.6, alpha=0.6)
        )
        axes.add_collection(
            LineCollection(
                tracks[steered], colors=STEERED_COLOR, linewidths=1.0, label="steered fragments"
            )
        )
        axes.plot(camera[:, 0], camera[:, 1], color=CAMERA_COLOR, linewidth=2.5, label="camera")
        axes.plot(*camera[0, :2], marker="o", color=CAMERA_COLOR)
        # The arrow head shows which way the camera moves.
        axes.annotate(
            "",
            xy=camera[-1, :2],
            xytext=camera[-2, :2],
            arrowprops={"arrowstyle": "-|>", "color": CAMERA_COLOR, "mutation_scale": 18},
        )
        axes.set_xlim(low[0] - pad, high[0] + pad)
        axes.set_ylim(low[1] - pad, high[1] + pad)
        axes.set_aspect("equal")
        axes.set_title(title)
        axes.set_xlabel("x (m)")
        axes.grid(alpha=0.3)
    panels[0].set_ylabel("y (m)")
    panels[1].legend(loc="best", fontsize="small")
    return _save(figure, path)


def views_grid(path, rows, titles=None):
    """The camera's view at four moments, one labelled row per run (Figs. 9 and 10).

    ``rows``: dict label -> 4 image paths (e.g. ``{"without dodge": [...], "with dodge":
    [...]}``); ``titles``: optional 4 column titles (e.g. the frame numbers).
    """
    from matplotlib import image

    if not isinstance(rows, dict) or not rows:
        raise ValueError("views_grid: give a non-empty dict of label -> 4 image paths")
    for label, paths in rows.items():
        if isinstance(paths, (str, os.PathLike)) or len(paths) != 4:
            raise ValueError(f"views_grid: row '{label}' needs exactly 4 image paths")
        missing = [str(p) for p in paths if not Path(p).is_file()]
        if missing:
            raise ValueError(f"views_grid: row '{label}': no such image {missing[0]}")
    if titles is not None and len(titles) != 4:
        raise ValueError(f"views_grid: titles must be 4 column titles, got {len(titles)}")

    images = {label: [image.imread(str(p)) for p in paths] for label, paths in rows.items()}
    first = next(iter(images.values()))[0]
    aspect = first.shape[1] / first.shape[0]
    figure = _new_figure(4 * 2.4 * aspect / (16 / 9) + 0.6, len(rows) * 1.45 + 0.3)
    grid = figure.subplots(len(rows), 4, squeeze=False)
    for row, (label, pictures) in enumerate(images.items()):
        for column, picture in enumerate(pictures):
            axes = grid[row, column]
            axes.imshow(picture)
            axes.set_xticks([])
            axes.set_yticks([])
            if row == 0 and titles is not None:
                axes.set_title(str(titles[column]), fontsize="small")
        grid[row, 0].set_ylabel(label)
    return _save(figure, path)


def pile_up_plot(path, series, fps=None):
    """Fragments piled up in front of the camera per frame, one line per method.

    ``series``: dict name -> per-frame count (e.g. ``metrics.pile_up(...)["per_frame"]``);
    with ``fps`` the x axis is in seconds, else in frames.
    """
    arrays = _series(series, "pile_up_plot")
    if fps is not None and (not np.isfinite(fps) or fps <= 0):
        raise ValueError(f"pile_up_plot: fps must be > 0, got {fps}")
    figure = _new_figure(6.4, 3.4)
    axes = figure.add_subplot()
    for name, counts in arrays.items():
        steps = np.arange(counts.size)
        axes.step(steps / fps if fps else steps, counts, where="post", label=name, linewidth=1.6)
    axes.set_xlabel("time (s)" if fps else "frame")
    axes.set_ylabel("fragments piled up\nin front of the camera")
    axes.set_ylim(bottom=0)
    axes.grid(alpha=0.3)
    axes.legend()
    return _save(figure, path)


def bar_table(path, table, metrics=None):
    """One bar chart per metric, one bar per method (the comparison table as a figure).

    ``table``: dict method -> dict metric -> number; ``metrics``: which metrics, in order
    (default: the first method's keys). Every method must have every metric.
    """
    if not isinstance(table, dict) or not table:
        raise ValueError("bar_table: give a non-empty dict of method -> {metric: value}")
    methods = [str(m) for m in table]
    metrics = list(next(iter(table.values())) if metrics is None else metrics)
    if not metrics:
        raise ValueError("bar_table: no metrics to draw")
    values = np.empty((len(metrics), len(methods)))
    for j, (method, row) in enumerate(table.items()):
        for i, metric in enumerate(metrics):
            if metric not in row:
                raise ValueError(f"bar_table: method '{method}' has no value for '{metric}'")
            try:
                values[i, j] = float(row[metric])
            except (TypeError, ValueError):
                raise ValueError(
                    f"bar_table: '{method}' / '{metric}' is not a number: {row[metric]!r}"
                ) from None
    if not np.all(np.isfinite(values)):
        raise ValueError("bar_table: values must be finite numbers")

    figure = _new_figure(max(3.0 * len(metrics), 4.0), 3.4)
    panels = figure.subplots(1, len(metrics), squeeze=False)[0]
    colors = [f"C{k % 10}" for k in range(len(methods))]
    for axes, metric, row in zip(panels, metrics, values, strict=True):
        bars = axes.bar(methods, row, color=colors)
        axes.bar_label(bars, labels=[f"{v:.3g}" for v in row], fontsize="small")
        axes.set_title(metric)
        axes.tick_params(axis="x", labelrotation=30)
        axes.margins(y=0.15)
        axes.grid(axis="y", alpha=0.3)
    return _save(figure, path)
