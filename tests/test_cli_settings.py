"""Every setting of the panel is a flag of the shot CLI and a key of a batch entry.

The flags are generated from camdodge_addon/settings/ (scripts/shotargs.py): these tests
read the settings module, not a list of their own, so a new setting that does not reach the
CLI fails them.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SHOT_PY = ROOT / "scripts" / "shot.py"
for folder in ("scripts", "scenes"):
    if str(ROOT / folder) not in sys.path:
        sys.path.insert(0, str(ROOT / folder))


@pytest.fixture
def shotargs(addon):
    import shotargs

    return shotargs


def test_every_panel_setting_has_a_flag_with_units_and_limits(shotargs):
    from camdodge_addon import settings

    parser = shotargs.build_parser()
    by_dest = {a.dest: a for a in parser._actions}
    flags = {(f.stage, f.field): f for f in shotargs.setting_flags()}
    for stage, options in settings.STAGES.items():
        for field in options.fields(panel_only=True):
            if (stage, field.name) in shotargs.SKIP:
                continue
            flag = flags[(stage, field.name)]
            assert flag.dest in by_dest, f"{stage}.{field.name} has no CLI flag"
            text = by_dest[flag.dest].help
            assert f"default {field.default}" in text
            if "min" in field.metadata:
                assert f">= {field.metadata['min']:g}" in text
            if field.metadata.get("unit") == "VELOCITY":
                assert "m/s" in text
    help_text = parser.format_help()
    for flag in ("--safety-radius", "--blast-speed", "--cap", "--count", "--fracture-density"):
        assert flag in help_text


def test_flags_and_batch_keys_reach_the_shots_settings(shotargs, tmp_path):
    import batchfile

    args = shotargs.build_parser().parse_args(
        ["--blast-speed", "7.5", "--safety-radius", "0.5", "--no-scale-by-mass",
         "--edge-weights", "1", "0", "1", "1", "--fracture-density", "500"]
    )  # fmt: skip
    shot = shotargs.shot_settings({"dodge": {"k": 2.0}}, vars(args))
    assert shot["explosion"]["speed"] == 7.5
    assert shot["dodge"] == {
        "k": 2.0,
        "safety_radius": 0.5,
        "scale_by_mass": False,
        "edge_weights": (1.0, 0.0, 1.0, 1.0),
    }
    assert shot["fracture"]["density"] == 500.0
    batch = tmp_path / "b.toml"
    batch.write_text(
        '[[shot]]\nscene = "paper_cube"\nblast_speed = 3.0\ncap = 20.0\n'
        "scale_by_mass = false\nedge_weights = [1.0, 1.0, 2.0, 1.0]\n"
    )
    (plan,) = batchfile.plan_batch(batch, tmp_path / "out")
    assert plan.shot["explosion"]["speed"] == 3.0
    assert plan.shot["dodge"]["cap"] == 20.0
    assert plan.shot["dodge"]["scale_by_mass"] is False
    assert plan.shot["dodge"]["edge_weights"] == (1.0, 1.0, 2.0, 1.0)


@pytest.mark.parametrize(
    "words, message",
    [
        (["--cap", "-1"], "--cap must be >= 0"),
        (["--blast-substeps", "0"], "--blast-substeps must be at least 1"),
        (["--blast-method", "DYNAMITE"], "'DYNAMITE' is not one of HANDOFF, FIELD"),
        (["--safety-radius", "nan"], "--safety-radius must be >= 0"),
    ],
)
def test_bad_setting_flags_exit_2_with_one_line(words, message, tmp_path):
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, str(SHOT_PY), *words, "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("shot.py: ") and message in lines[0]
    assert not out.exists()


def test_a_shot_run_with_setting_flags_keeps_them_in_its_file(tmp_path, scene):
    """The saved shot.blend's panel holds the flags' values: its own button remakes it."""
    import bpy

    out = tmp_path / "shot"
    done = subprocess.run(
        [sys.executable, str(SHOT_PY), "--scene", "paper_cube", "--fracture", "GRID",
         "--count", "27", "--frames", "1:24", "--blast-speed", "4.0", "--safety-radius",
         "0.4", "--cap", "30", "--quiet", "--out", str(out)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["fragments"] == 27
    bpy.ops.wm.open_mainfile(filepath=str(out / "shot.blend"))
    props = bpy.context.scene.camdodge
    assert props.explosion.speed == pytest.approx(4.0)
    assert props.dodge.safety_radius == pytest.approx(0.4)
    assert props.dodge.cap == pytest.approx(30.0)
