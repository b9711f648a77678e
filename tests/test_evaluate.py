"""What must hold on every shipped scene (issue 8, item 6), and the evaluate.py command line.

Each scene runs once, at the test size (125 fragments, 48 frames), through scripts/evaluate.py
in its own process (a clean Blender each time, as a user runs it); the tests read its JSON.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "scripts" / "evaluate.py"
SCENES = ("paper_cube", "pillar_crane", "orbit_ico")
TEST_COUNT = 125
TEST_FRAMES = "1:48"
# "Far less effort than the field" where the field also clears the camera.
FAR_LESS = 0.5


def run_evaluate(*args, timeout=240):
    return subprocess.run(
        [sys.executable, str(SCRIPT), *args, "--quiet"],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )


@pytest.fixture(scope="module", params=SCENES)
def scene_results(request, tmp_path_factory):
    out = tmp_path_factory.mktemp(request.param) / "metrics.json"
    done = run_evaluate(
        "--scene",
        request.param,
        "--count",
        str(TEST_COUNT),
        "--frames",
        TEST_FRAMES,
        "--methods",
        "none,repel,paper,camdodge_nearest,camdodge",
        "--json",
        str(out),
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return request.param, json.loads(out.read_text())["methods"]


def test_camdodge_clears_the_camera_where_the_plain_bake_does_not(scene_results):
    name, results = scene_results
    none, camdodge = results["none"], results["camdodge"]
    assert none["hits"] > 0, f"{name}: the plain bake must endanger the camera"
    assert camdodge["hits"] == 0, f"{name}: {camdodge['hits']} hit(s) left"
    assert camdodge["clip_intrusions"] == 0, f"{name}: {camdodge['clip_intrusions']} in clip"
    assert camdodge["rebake_max_deviation_m"] == 0.0


def test_camdodge_needs_less_effort_than_the_repelling_field(scene_results):
    name, results = scene_results
    repel, camdodge = results["repel"], results["camdodge"]
    assert camdodge["effort_dv"] > 0
    assert camdodge["effort_dv"] < repel["effort_dv"], name
    if repel["hits"] == 0:
        assert camdodge["effort_dv"] < FAR_LESS * repel["effort_dv"], name
    assert camdodge["touched"] < repel["touched"], name


def test_the_paper_escape_leaves_through_the_nearest_edge(scene_results):
    """escape NEAREST_EDGE reproduces the paper's rule: the steered fragments leave the frame
    through the edge nearest to them; the least push (the default) leaves by edges of its
    own choosing, as clear of the camera and with no more push."""
    name, results = scene_results
    for method in ("camdodge_nearest", "camdodge"):
        exits = results[method]["steered_exits"]
        in_frame = sum(exits[k] for k in ("right", "left", "top", "bottom", "near", "stayed"))
        assert in_frame > 0, f"{name}: no steered fragment was ever in the frame"
        assert exits["near"] == 0, f"{name} {method}: {exits}"
    nearest, least = results["camdodge_nearest"], results["camdodge"]
    assert nearest["nearest_edge_share"] >= 0.9, f"{name}: {nearest['steered_exits']}"
    assert (nearest["hits"], nearest["clip_intrusions"]) == (0, 0), name
    assert least["effort_dv"] <= nearest["effort_dv"], name


def test_the_cone_touches_fewer_fragments_than_the_paper(scene_results, request):
    name, results = scene_results
    if name == "pillar_crane":
        # A known loss, in docs/RESULTS.md: the paper's method has no margin, CamDodge's default
        # 0.1 m margin flags more of the debris fanning past the crane (36 against 31 here).
        # The margin is to blame (scripts/bench_margin.py): with it the paper's method pushes
        # 35, without it CamDodge pushes 31, the paper's count, and lets 1 hit through.
        request.applymarker(
            pytest.mark.xfail(
                strict=True, reason="CamDodge pushes more fragments than the paper on pillar_crane"
            )
        )
    assert results["camdodge"]["touched"] < results["paper"]["touched"], name


def test_every_method_reports_the_shot_cli_keys(scene_results):
    _, results = scene_results
    keys = {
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
        "nearest_edge_share",
        "pile_up_max",
        "untouched_drift_max_m",
    }
    for method, metrics in results.items():
        assert keys <= set(metrics), f"{method} lacks {keys - set(metrics)}"
        assert metrics["fragments"] == TEST_COUNT
        # 1:48 with the blast on frame 1: the scene starts a frame before it, 0..48
        assert metrics["frames"] == 49
        assert len(metrics["candidates_per_frame"]) == 49
    # Same fractured shot for every method: the plain bake's own drift is nil.
    assert results["none"]["untouched_drift_max_m"] == 0.0


def test_cli_writes_json_and_report(tmp_path):
    out, report = tmp_path / "m.json", tmp_path / "report"
    done = run_evaluate(
        "--scene",
        "paper_cube",
        "--count",
        "27",
        "--frames",
        "1:24",
        "--methods",
        "camdodge,none",
        "--json",
        str(out),
        "--report",
        str(report),
    )
    assert done.returncode == 0, done.stderr[-2000:]
    payload = json.loads(out.read_text())
    assert list(payload["methods"]) == ["none", "camdodge"]  # plain first, whatever the order
    assert payload["methods"]["none"]["fragments"] == 27
    for name in ("report.md", "candidates.png", "top_view.png", "pile_up.png", "bars.png"):
        assert (report / name).stat().st_size > 0, name
    text = (report / "report.md").read_text()
    assert "| none |" in text and "| camdodge |" in text
    assert "| none |" in done.stdout  # the table is printed


@pytest.mark.parametrize(
    "args, message",
    [
        (("--methods", "none,magic"), "unknown method 'magic'"),
        (("--scene", "no_such_scene"), "unknown scene 'no_such_scene'"),
        (("--frames", "10:5"), "bad frame range"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(tmp_path, args, message):
    done = run_evaluate(*args, "--json", str(tmp_path / "m.json"), timeout=60)
    assert done.returncode == 2
    assert message in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "m.json").exists()
