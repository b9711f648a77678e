"""The evaluation figures: each writes a real PNG and refuses mismatched input."""

import sys

import numpy as np
import pytest

from tests.conftest import ROOT

sys.path.insert(0, str(ROOT / "scripts"))
import figures  # noqa: E402

FPS = 24


def _read(path, min_width=300, min_height=200):
    from matplotlib import image

    with open(path, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    pixels = image.imread(path)
    height, width = pixels.shape[:2]
    assert width >= min_width and height >= min_height
    assert pixels[..., :3].std() > 0.01  # something is drawn
    return pixels


def test_candidates_plot(tmp_path):
    series = {"paper": [74, 60, 40, 20, 5, 0], "camdodge": [30, 20, 10, 2, 0, 0]}
    path = figures.candidates_plot(tmp_path / "fig7.png", series, FPS)
    assert path == str(tmp_path / "fig7.png")
    pixels = _read(path)
    # 6.4 x 3.6 in at 120 dpi
    assert pixels.shape[:2] == (432, 768)
    with pytest.raises(ValueError, match="same number of frames"):
        figures.candidates_plot(tmp_path / "bad.png", {"a": [1, 2], "b": [1, 2, 3]}, FPS)
    with pytest.raises(ValueError, match="fps"):
        figures.candidates_plot(tmp_path / "bad.png", series, 0)
    with pytest.raises(ValueError, match="1-D"):
        figures.candidates_plot(tmp_path / "bad.png", {"a": [[1, 2]]}, FPS)
    assert not (tmp_path / "bad.png").exists()


def _trajectories(frames=30, count=20, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(frames)[:, None, None] / FPS
    velocity = rng.normal(size=(1, count, 3)) + (0.0, -4.0, 0.0)
    plain = velocity * t + (0.0, 0.0, 1.5)
    dodged = plain + np.where(np.arange(count) < 5, 1.0, 0.0)[None, :, None] * t**2 * (3, 0, 0)
    camera = np.stack([np.zeros(frames), -2.6 + t[:, 0, 0], np.full(frames, 1.5)], axis=1)
    return plain, dodged, camera, np.arange(count) < 5


def test_top_view(tmp_path):
    plain, dodged, camera, steered = _trajectories()
    _read(figures.top_view(tmp_path / "fig11.png", plain, dodged, camera, steered), 1000, 500)
    with pytest.raises(ValueError, match="differ in shape"):
        figures.top_view(tmp_path / "bad.png", plain, dodged[:, :-1], camera, steered)
    with pytest.raises(ValueError, match="cam_positions"):
        figures.top_view(tmp_path / "bad.png", plain, dodged, camera[:-1], steered)
    with pytest.raises(ValueError, match="steered_mask"):
        figures.top_view(tmp_path / "bad.png", plain, dodged, camera, steered[:-1])
    with pytest.raises(ValueError, match="frames >= 2"):
        figures.top_view(tmp_path / "bad.png", plain[..., :2], dodged[..., :2], camera, steered)
    assert not (tmp_path / "bad.png").exists()


def _frame_images(tmp_path, label, count=4):
    from matplotlib import image

    paths = []
    for k in range(count):
        picture = np.zeros((36, 64, 3))
        picture[..., k % 3] = 0.25 * (k + 1)
        path = tmp_path / f"{label}_{k}.png"
        image.imsave(path, picture)
        paths.append(path)
    return paths


def test_views_grid(tmp_path):
    rows = {
        "without dodge": _frame_images(tmp_path, "a"),
        "with dodge": _frame_images(tmp_path, "b"),
    }
    pixels = _read(figures.views_grid(tmp_path / "fig9.png", rows, titles=[1, 20, 40, 60]))
    assert pixels.shape[1] > pixels.shape[0]  # a wide 2 x 4 grid
    with pytest.raises(ValueError, match="exactly 4"):
        figures.views_grid(tmp_path / "bad.png", {"x": _frame_images(tmp_path, "c", 3)})
    with pytest.raises(ValueError, match="no such image"):
        figures.views_grid(tmp_path / "bad.png", {"x": [tmp_path / "missing.png"] * 4})
    with pytest.raises(ValueError, match="titles"):
        figures.views_grid(tmp_path / "bad.png", rows, titles=[1, 2])
    assert not (tmp_path / "bad.png").exists()


def test_pile_up_plot(tmp_path):
    series = {"wall": [0, 0, 3, 8, 12, 12, 11], "camdodge": [0] * 7}
    _read(figures.pile_up_plot(tmp_path / "pile.png", series, fps=FPS))
    _read(figures.pile_up_plot(tmp_path / "pile_frames.png", series))
    with pytest.raises(ValueError, match="same number of frames"):
        figures.pile_up_plot(tmp_path / "bad.png", {"wall": [0, 1], "none": [0]})
    with pytest.raises(ValueError, match="finite"):
        figures.pile_up_plot(tmp_path / "bad.png", {"wall": [0, np.nan]})
    assert not (tmp_path / "bad.png").exists()


def test_bar_table(tmp_path):
    table = {
        "none": {"hits": 16, "clip_intrusions": 4, "effort": 0.0},
        "wall": {"hits": 0, "clip_intrusions": 0, "effort": 0.0},
        "repel": {"hits": 0, "clip_intrusions": 0, "effort": 250.5},
        "camdodge": {"hits": 0, "clip_intrusions": 0, "effort": 12.25},
    }
    pixels = _read(figures.bar_table(tmp_path / "bars.png", table, ["hits", "effort"]))
    assert pixels.shape[1] > pixels.shape[0]
    _read(figures.bar_table(tmp_path / "all.png", table))
    with pytest.raises(ValueError, match="no value for 'effort'"):
        figures.bar_table(
            tmp_path / "bad.png",
            {"a": {"hits": 1}, "b": {"hits": 2, "effort": 1}},
            ["hits", "effort"],
        )
    with pytest.raises(ValueError, match="not a number"):
        figures.bar_table(tmp_path / "bad.png", {"a": {"hits": "many"}})
    assert not (tmp_path / "bad.png").exists()
