"""The public API (camdodge_addon.api): complete, documented, and one call = the steps in order."""

import dataclasses
import inspect
import sys
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from camdodge_addon import api  # noqa: E402

SCENES = Path(__file__).resolve().parent.parent / "scenes"
FRAMES = 24
TIMING_FIELDS = {"plain_bake_seconds", "control_seconds", "verify_seconds"}


def test_every_exported_name_exists_and_is_documented():
    assert len(api.__all__) == len(set(api.__all__))
    for name in api.__all__:
        value = getattr(api, name)
        doc = inspect.getdoc(value)
        assert doc and len(doc) > 20, f"{name} has no docstring"
    workflow = ["fracture", "explode", "bake", "dodge", "clear_dodge", "evaluate", "render"]
    assert set(workflow) <= set(api.__all__)
    assert issubclass(api.CamDodgeError, ValueError)


def test_the_module_docstring_example_uses_only_exported_names():
    used = {word.split("(")[0] for word in api.__doc__.split("cd.")[1:]}
    assert used and used <= set(api.__all__), used - set(api.__all__)


def _paper_cube():
    if str(SCENES) not in sys.path:
        sys.path.insert(0, str(SCENES))
    import paper_cube

    bpy.ops.wm.read_homefile(use_empty=True)
    source = paper_cube.build(bpy.context)
    scene = bpy.context.scene
    scene.frame_end = FRAMES
    return scene, source, paper_cube.SHOT


def _shot_state(scene):
    from camdodge_addon.blender.bodies import shot_fragments

    fragments = shot_fragments(scene)
    positions, rotations = api.read_transforms(fragments, range(1, FRAMES + 1), scene=scene)
    return [o.name for o in fragments], positions, rotations


def _untimed(result):
    return {k: v for k, v in dataclasses.asdict(result).items() if k not in TIMING_FIELDS}


def test_make_camera_safe_equals_the_steps_one_by_one(addon):
    fracture_options = {"method": "GRID", "count": 27, "seed": 0}

    scene, source, shot = _paper_cube()
    shot_explosion = {**shot["explosion"], "frame_end": FRAMES}
    report = api.make_camera_safe(
        source,
        scene,
        fracture_options=fracture_options,
        explosion_options=shot_explosion,
        dodge_options=shot["dodge"],
        progress=False,
    )
    one_call = _shot_state(scene), _untimed(report.dodge), api.evaluate(scene, **shot["dodge"])
    assert len(report.fragments) == 27 and report.bake_seconds > 0

    scene, source, shot = _paper_cube()
    fragments = api.fracture(source, **fracture_options, progress=False)
    api.explode(fragments, scene=scene, **shot_explosion)
    api.bake(scene, progress=False)
    result = api.dodge(scene, progress=False, **shot["dodge"])
    steps = _shot_state(scene), _untimed(result), api.evaluate(scene, **shot["dodge"])

    (names, positions, rotations), dodged, metrics = one_call
    (step_names, step_positions, step_rotations), step_dodged, step_metrics = steps
    assert names == step_names and len(names) == 27
    assert np.array_equal(positions, step_positions)
    assert np.array_equal(rotations, step_rotations)
    assert dodged == step_dodged
    assert dodged["hits_before"] > 0 and dodged["hits_after"] == 0
    assert metrics == step_metrics
    # clear_dodge goes back to the plain bake; dodging again repeats the same shot.
    api.clear_dodge(scene, progress=False)
    assert api.evaluate(scene, **shot["dodge"])["hits"] == dodged["hits_before"]
    again = api.dodge(scene, progress=False, **shot["dodge"])
    assert np.array_equal(_shot_state(scene)[1], step_positions)
    assert _untimed(again) == step_dodged


def test_bad_input_raises_camdodge_error_and_changes_nothing(addon):
    scene, source, _ = _paper_cube()
    scene.camera = None
    with pytest.raises(api.CamDodgeError, match="no active camera"):
        api.make_camera_safe(source, scene, progress=False)
    assert source.camdodge.role == "NONE" and scene.rigidbody_world is None
    assert [o.name for o in bpy.data.objects] == ["Camera", "Cube"]
