"""The shot CLI (scripts/shot.py) in a subprocess, and the same shot by the API and the button.

Small shots (27 fragments, 24 frames) keep each run under a second or two.
"""

import json
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
SHOT_PY = ROOT / "scripts" / "shot.py"
for folder in ("scripts", "scenes"):  # shot.py and the shot files, imported in-process below
    if str(ROOT / folder) not in sys.path:
        sys.path.insert(0, str(ROOT / folder))
SMALL = ["--fracture", "GRID", "--count", "27", "--frames", "1:24"]
METRIC_KEYS = {
    "fragments",
    "frames",
    "hits",
    "clip_intrusions",
    "candidates_per_frame",
    "touched",
    "effort_dv",
    "fracture_seconds",
    "bake_seconds",
    "control_seconds",
    "rebake_max_deviation_m",
}


def run_cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, str(SHOT_PY), *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd or ROOT,
        timeout=300,
    )


@pytest.fixture(scope="module")
def paper_shot(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "paper"
    done = run_cli("--scene", "paper_cube", *SMALL, "--verify", "--out", out)
    assert done.returncode == 0, done.stderr
    return out, json.loads((out / "metrics.json").read_text()), done


def test_shot_writes_blend_and_metrics(paper_shot):
    out, metrics, done = paper_shot
    assert (out / "shot.blend").is_file()
    assert METRIC_KEYS <= set(metrics)
    assert metrics["fragments"] == 27
    # --frames 1:24 with the blast on frame 1: the scene starts a frame before it, 0..24
    assert metrics["frames"] == 25
    assert len(metrics["candidates_per_frame"]) == 25
    # The paper's shot at this size: the plain bake hits the camera, the dodge clears it.
    assert metrics["hits_before"] > 0 and metrics["hits"] == 0
    assert metrics["clip_intrusions"] == 0
    assert metrics["touched"] > 0 and metrics["effort_dv"] > 0
    assert metrics["rebake_max_deviation_m"] == 0.0
    assert len(metrics["end_positions"]) == 27
    # Progress lines go to stderr, naming the steps.
    assert "shot: paper_cube: fracture, explode, bake, dodge" in done.stderr
    assert "Traceback" not in done.stderr


def test_reopened_blend_holds_the_baked_shot(paper_shot, scene):
    import bpy

    from camdodge_addon import api
    from camdodge_addon.blender.bodies import shot_fragments

    out, metrics, _ = paper_shot
    bpy.ops.wm.open_mainfile(filepath=str(out / "shot.blend"))
    scene = bpy.context.scene
    assert scene.rigidbody_world.point_cache.is_baked
    assert (scene.frame_start, scene.frame_end) == (0, 24)  # 0: the cache's first frame
    fragments = shot_fragments(scene)
    assert len(fragments) == 27
    positions, _ = api.read_transforms(fragments, [24], scene=scene)
    for obj, position in zip(fragments, positions[0], strict=True):
        assert list(position) == metrics["end_positions"][obj.name]
    # The panel's settings hold the shot's, so the file documents how it was made.
    assert scene.camdodge.fracture.method == "GRID" and scene.camdodge.fracture.count == 27
    assert scene.camdodge.results.valid and scene.camdodge.results.fragments == 27


def test_voronoi_on_another_scene_without_dodge(tmp_path):
    out = tmp_path / "orbit"
    done = run_cli(
        "--scene", "orbit_ico", "--fracture", "voronoi", "--count", "20", "--seed", "2",
        "--frames", "1:24", "--no-dodge", "--quiet", "--out", out,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "shot:" not in done.stderr  # --quiet
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["fragments"] == 20 and metrics["frames"] == 25
    assert metrics["touched"] == 0 and metrics["effort_dv"] == 0
    assert metrics["control_seconds"] == 0.0 and metrics["rebake_max_deviation_m"] is None
    assert metrics["hits"] == metrics["hits_before"]


def test_batch_writes_each_shot_and_one_summary(tmp_path):
    batch = tmp_path / "shots.toml"
    batch.write_text(
        '[[shot]]\nname = "cube"\nscene = "paper_cube"\nfracture = "GRID"\ncount = 27\n'
        'frames = "1:24"\n\n'
        '[[shot]]\nscene = "orbit_ico"\ncount = 12\nframes = "1:12"\nno_dodge = true\n'
    )
    out = tmp_path / "batch"
    done = run_cli("--batch", batch, "--out", out)
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert [row["name"] for row in summary] == ["cube", "02_orbit_ico"]
    assert [row["fragments"] for row in summary] == [27, 12]
    assert [row["frames"] for row in summary] == [25, 13]  # from frame 0, before the blast
    for row in summary:
        metrics = json.loads((out / row["name"] / "metrics.json").read_text())
        assert (out / row["name"] / "shot.blend").is_file()
        assert row["hits"] == metrics["hits"] and metrics["hits_before"] == row["hits_before"]
    # The dodged cube clears the camera its plain bake hits; the no_dodge entry is the plain.
    assert summary[0]["hits"] == 0 < summary[0]["hits_before"]
    assert summary[1]["hits"] == summary[1]["hits_before"]
    assert summary[1]["touched"] == 0
    table = (out / "summary.md").read_text().splitlines()
    assert len(table) == 4 and table[2].startswith("| cube | 27 | 25 |")


def test_batch_json_list_is_read(tmp_path):
    import batchfile

    batch = tmp_path / "shots.json"
    batch.write_text(json.dumps([{"scene": "paper_cube", "count": 8, "mode": "sphere"}]))
    (plan,) = batchfile.plan_batch(batch, tmp_path / "out")
    assert plan.shot["fracture"]["count"] == 8 and plan.shot["dodge"]["mode"] == "SPHERE"
    assert plan.out_dir == tmp_path / "out" / "01_paper_cube"


def _png_size(path):
    header = Path(path).read_bytes()[:24]
    assert header[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", header[16:24])


@pytest.mark.render
def test_render_writes_every_nth_frame(tmp_path):
    out = tmp_path / "render"
    done = run_cli(
        "--scene", "paper_cube", *SMALL, "--render", "--resolution", "64x36",
        "--samples", "1", "--every", "12", "--out", out,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    frames = sorted((out / "frames").glob("*.png"))
    assert [p.name for p in frames] == ["frame_0000.png", "frame_0012.png", "frame_0024.png"]
    assert all(_png_size(p) == (64, 36) for p in frames)
    assert len(json.loads((out / "metrics.json").read_text())["renders"]) == 3


BAD_INPUT = {
    "unknown scene": (["--scene", "no_such_shot"], "unknown scene 'no_such_shot'"),
    "missing object": (["--blend", "{blend}", "--object", "Nope"], "no object named 'Nope'"),
    "missing blend": (["--blend", "missing.blend", "--object", "Cube"], "no such .blend"),
    "blend without object": (["--blend", "{blend}"], "needs --object"),
    "unreadable blend": (["--blend", "{not_blend}", "--object", "Cube"], "cannot read not.blend"),
    "unreadable blend as is": (["--blend", "{not_blend}", "--as-is"], "cannot read not.blend"),
    "unreadable blend in batch": (["--batch", "{as_is}"], "shot 1 in as_is.toml: cannot read"),
    "backward frames": (["--scene", "paper_cube", "--frames", "24:1"], "bad frame range"),
    "garbled frames": (["--scene", "paper_cube", "--frames", "1-24"], "bad frame range"),
    "unknown mode": (["--scene", "paper_cube", "--mode", "WALL"], "'WALL' is not one of"),
    "unknown fracture": (["--fracture", "SLICE"], "'SLICE' is not one of"),
    "too few fragments": (["--count", "1"], "--count must be at least 2"),
    "bad resolution": (["--render", "--resolution", "64by36"], "bad resolution"),
    "unknown option": (["--scene", "paper_cube", "--wobble"], "unrecognized arguments"),
    "two sources": (["--scene", "paper_cube", "--batch", "x.toml"], "not allowed with"),
    "missing batch": (["--batch", "none.toml"], "no such batch file"),
    "garbled batch": (["--batch", "{garbled}"], "cannot read batch file"),
    "unknown batch key": (["--batch", "{unknown_key}"], "shot 2 in unknown.toml: unknown key"),
    "bad batch value": (["--batch", "{bad_value}"], "shot 1 in bad.json: argument --count"),
    "bad scene in batch": (["--batch", "{bad_scene}"], "shot 1 in scene.toml: unknown scene"),
}


@pytest.mark.parametrize("case", BAD_INPUT, ids=list(BAD_INPUT))
def test_bad_input_exits_2_with_one_line_and_writes_nothing(case, tmp_path, paper_shot):
    args, message = BAD_INPUT[case]
    files = {
        "blend": paper_shot[0] / "shot.blend",
        "garbled": tmp_path / "garbled.toml",
        "unknown_key": tmp_path / "unknown.toml",
        "bad_value": tmp_path / "bad.json",
        "bad_scene": tmp_path / "scene.toml",
        "not_blend": tmp_path / "not.blend",
        "as_is": tmp_path / "as_is.toml",
    }
    files["not_blend"].write_text("not a .blend file")
    files["as_is"].write_text(f'[[shot]]\nblend = "{files["not_blend"]}"\nas_is = true\n')
    files["garbled"].write_text("[[shot]\nscene = ")
    files["unknown_key"].write_text('[[shot]]\nscene = "paper_cube"\n[[shot]]\ncolour = "red"\n')
    files["bad_value"].write_text('[{"count": "many"}]')
    files["bad_scene"].write_text('[[shot]]\nscene = "nowhere"\n')
    args = [a.format(**files) for a in args]
    out = tmp_path / "out"
    done = run_cli(*args, "--out", out, cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("shot.py: ") and message in lines[0]
    assert "Traceback" not in done.stderr
    assert not out.exists()


# --- argument handling in-process (there is no blender binary to run here) ----------------


@pytest.fixture
def shot_module():
    import shot

    return shot


def test_argv_after_double_dash_under_blender(shot_module, monkeypatch):
    monkeypatch.setattr(shot_module, "_inside_blender", lambda: True)
    blender = ["blender", "-b", "shot.blend", "--python", "scripts/shot.py"]
    monkeypatch.setattr(sys, "argv", [*blender, "--", "--scene", "paper_cube", "--k", "2"])
    assert shot_module.script_argv() == ["--scene", "paper_cube", "--k", "2"]
    monkeypatch.setattr(sys, "argv", blender)  # no '--': Blender's own words are not ours
    assert shot_module.script_argv() == []
    monkeypatch.setattr(shot_module, "_inside_blender", lambda: False)
    monkeypatch.setattr(sys, "argv", ["scripts/shot.py", "--scene", "orbit_ico"])
    assert shot_module.script_argv() == ["--scene", "orbit_ico"]


def test_main_returns_exit_codes_in_process(shot_module, capsys, tmp_path):
    assert shot_module.main(["--scene", "no_such_shot", "--out", str(tmp_path / "x")]) == 2
    assert capsys.readouterr().err.strip().startswith("shot.py: unknown scene")
    assert shot_module.main(["--k", "nan"]) == 2
    assert "--k must be >= 0" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_a_bug_exits_1_with_its_traceback(shot_module, monkeypatch, capsys):
    def broken(*_args, **_kwargs):
        raise RuntimeError("a bug")

    monkeypatch.setattr(shot_module, "run_one", broken)
    monkeypatch.setattr(sys, "argv", ["scripts/shot.py", "--scene", "paper_cube"])
    assert shot_module._exit_code_of_main() == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "RuntimeError: a bug" in err


def test_object_in_the_file_blender_opened(shot_module, paper_shot, scene, tmp_path):
    import bpy

    bpy.ops.wm.open_mainfile(filepath=str(paper_shot[0] / "shot.blend"))
    plan = shot_module.plan_shot({"object": "Cube", "frames": "1:12"}, tmp_path)
    assert plan.blend == "" and plan.object_name == "Cube" and plan.name == "shot"
    assert plan.shot["frame_end"] == 12
    with pytest.raises(shot_module.ShotError, match="no object named 'Nope'"):
        shot_module.plan_shot({"object": "Nope"}, tmp_path)


# --- three ways, one shot --------------------------------------------------------------------


def _set_panel_like_an_artist(scene, shot, count):
    """What an artist types into the panel for the shot (the cursor marks the blast)."""
    scene.frame_start, scene.frame_end = shot["frame_start"], 24
    scene.render.fps = shot["fps"]
    settings = scene.camdodge
    for key, value in {**shot["fracture"], "count": count, "method": "GRID"}.items():
        setattr(settings.fracture, key, value)
    for key, value in shot["explosion"].items():
        if key == "center":
            scene.cursor.location = value
            settings.explosion.use_cursor_center = True
        else:
            setattr(settings.explosion, key, value)
    for key, value in shot["dodge"].items():
        setattr(settings.dodge, key, value)


def _trajectories(scene):
    from camdodge_addon import api
    from camdodge_addon.blender.bodies import shot_fragments

    fragments = shot_fragments(scene)
    positions, rotations = api.read_transforms(fragments, range(1, 25), scene=scene)
    return [o.name for o in fragments], positions, rotations


def test_cli_api_and_button_make_the_same_shot(paper_shot, scene):
    import bpy
    import paper_cube

    from camdodge_addon import api

    bpy.ops.wm.open_mainfile(filepath=str(paper_shot[0] / "shot.blend"))
    names, cli_positions, cli_rotations = _trajectories(bpy.context.scene)

    ways = {}
    for way in ("api", "operator"):
        bpy.ops.wm.read_homefile(use_empty=True)
        source = paper_cube.build(bpy.context)
        scene = bpy.context.scene
        _set_panel_like_an_artist(scene, paper_cube.SHOT, 27)
        if way == "api":
            report = api.make_camera_safe(source, scene, progress=False)
            assert len(report.fragments) == 27
        else:
            assert bpy.ops.camdodge.make_camera_safe() == {"FINISHED"}
        ways[way] = _trajectories(scene)

    for way, (way_names, positions, rotations) in ways.items():
        assert way_names == names, way
        assert np.array_equal(positions, cli_positions), way
        assert np.array_equal(rotations, cli_rotations), way
    assert len(names) == 27
    # The shot is steered: some trajectory differs from a straight plain flight.
    assert paper_shot[1]["touched"] > 0


def test_the_example_batch_file_is_valid(shot_module, tmp_path):
    import batchfile

    plans = batchfile.plan_batch(ROOT / "shots.example.toml", tmp_path)
    assert [p.out_dir.name for p in plans] == [
        "paper_cube",
        "paper_cube_plain",
        "pillar_crane_sphere",
        "orbit_ico_render",
    ]
    assert [p.dodge for p in plans] == [True, False, True, True]
    assert plans[3].render and plans[3].every == 12 and plans[3].samples == 4
    assert not any(tmp_path.iterdir())  # planning writes nothing


def test_blend_path_uses_the_files_own_object(scene, tmp_path):
    import bpy
    import paper_cube

    paper_cube.build(bpy.context)
    scene.camdodge.fracture.method, scene.camdodge.fracture.count = "GRID", 8  # the file's panel
    blend = tmp_path / "mine.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    out = tmp_path / "out"
    done = run_cli("--blend", blend, "--object", "Cube", "--frames", "1:24", "--out", out)
    assert done.returncode == 0, done.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["shot"] == "mine" and metrics["fragments"] == 8 and metrics["frames"] == 25
    # The file's own 8 fragments, dodged: none reaches the camera.
    assert metrics["hits"] == 0 and len(metrics["end_positions"]) == 8
