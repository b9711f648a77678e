"""A farm batch of every form a single shot takes (a shot file, an artist's .blend and its
object, an artist's own rigid-body shot as it is), and the camera-safe shot exported."""

import json
import sys
from pathlib import Path
from types import SimpleNamespace

import bpy
import pytest

from tests.helpers_scene import build_paper_shot
from tests.test_batch import run_cli, summary_of
from tests.test_cli import _png_size

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT / "scenes") not in sys.path:
    sys.path.insert(0, str(ROOT / "scenes"))


@pytest.fixture
def artist_files(scene, tmp_path):
    """mine.blend: a cube to destroy (the paper's set); own.blend: a rigid-body shot of the
    artist's (here exploded by CamDodge, not baked)."""
    import paper_cube

    paper_cube.build(bpy.context)
    mine = tmp_path / "mine.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(mine))
    bpy.ops.wm.read_homefile(use_empty=True)
    build_paper_shot(count=27, frame_end=24, bake=False)
    own = tmp_path / "own.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(own))
    return mine, own


def test_a_batch_of_every_form_writes_one_summary_row_each(artist_files, tmp_path):
    mine, own = artist_files
    batch = tmp_path / "forms.toml"
    batch.write_text(
        '[[shot]]\nname = "file"\nscene = "paper_cube"\nfracture = "GRID"\ncount = 27\n'
        'frames = "1:24"\nexport = "shot.abc"\n\n'
        f'[[shot]]\nname = "object"\nblend = "{mine}"\nobject = "Cube"\nfracture = "GRID"\n'
        'count = 27\nframes = "1:24"\nexport = "shot.usdc"\n\n'
        f'[[shot]]\nname = "as_is"\nblend = "{own}"\nas_is = true\n'
    )
    out = tmp_path / "out"
    done = run_cli("--batch", batch, "--out", out, "--workers", "2")
    assert done.returncode == 0, done.stderr
    rows = summary_of(out)
    assert list(rows) == ["file", "object", "as_is"]
    keys = [set(row) for row in rows.values()]
    assert keys[0] == keys[1] == keys[2]  # the same row for every form, seconds included
    for name, row in rows.items():
        assert row["status"] == "ok" and row["total_seconds"] > 0, name
        assert row["hits"] == 0 < row["hits_before"], name
    table = (out / "summary.md").read_text()
    assert all(f"| {name} | 27 | 25 |" in table for name in rows)  # frames 0..24
    for name, suffix in (("file", ".abc"), ("object", ".usdc")):
        metrics = json.loads((out / name / "metrics.json").read_text())
        assert metrics["export"] == str((out / name / f"shot{suffix}").resolve())
        assert Path(metrics["export"]).stat().st_size > 1000
    assert not list(out.rglob(".*partial*"))
    # The contact sheet: a row of four stills per shot (no --render), hits in each caption.
    import summary

    jobs = [SimpleNamespace(out=out / name, result={"metrics": row}) for name, row in rows.items()]
    for name in rows:
        stills = sorted(p.name for p in (out / name / "stills").iterdir())
        assert stills == [f"frame_{f:04d}.png" for f in (0, 8, 16, 24)], name
        assert json.loads((out / name / "metrics.json").read_text())["stills"]
    sheet = summary.sheet_rows(list(rows.values()), jobs)
    assert [caption for _, caption, _ in sheet] == [
        f"{n}: hits {r['hits_before']} -> 0, clip intrusions {r['clip_intrusions_before']} -> "
        f"{r['clip_intrusions']}, 27 fragments"
        for n, r in rows.items()
    ]
    width, height = _png_size(out / "summary.png")
    assert (width, height) == (880, 480)  # 4 pictures of 2.2 in, 3 rows of 1.6 in, 100 dpi


@pytest.mark.parametrize("case", ["suffix", "folder"])
def test_an_export_that_cannot_be_written_exits_2_before_anything_runs(tmp_path, case):
    blocker = tmp_path / "a_file"  # a file where the export's folder would have to be
    blocker.write_text("")
    export = "shot.fbx" if case == "suffix" else str(blocker / "shot.abc")
    message = {
        "suffix": "--export shot.fbx: use a file ending in .abc, .usd, .usdc, .usda (Alembic "
        "or USD)",
        "folder": f"--export {export}: cannot write into {blocker}",
    }[case]
    out = tmp_path / "out"
    done = run_cli("--scene", "paper_cube", "--count", "8", "--export", export, "--out", out)
    assert done.returncode == 2
    assert done.stderr.strip() == f"shot.py: {message}"
    assert not out.exists()
