"""Handing the camera-safe shot on: Alembic and USD files and keyframes hold every fragment's
position at every frame of the cache (0.1 mm), re-imported or linked into another file."""

import re

import bpy
import numpy as np
import pytest

from camdodge_addon import api
from camdodge_addon.errors import CamDodgeError
from tests.helpers_scene import build_paper_shot, scene_signature

TOLERANCE_M = 1e-4
FRAMES = 12


def positions_of(objects, frames):
    """(F, N, 3) world positions, frame by frame."""
    scene = bpy.context.scene
    out = []
    for frame in frames:
        scene.frame_set(frame)
        out.append([tuple(o.matrix_world.translation) for o in objects])
    return np.array(out)


@pytest.fixture
def dodged(scene):
    """A small dodged shot (27 fragments, frames 0..12): its fragments and their cache."""
    scene, fragments = build_paper_shot(count=27, frame_end=FRAMES)
    api.dodge(scene, progress=False)
    frames = list(range(scene.frame_start, scene.frame_end + 1))
    cached = positions_of(fragments, frames)
    assert np.abs(cached[-1] - cached[0]).max() > 0.3  # the debris flew
    return scene, fragments, frames, cached


def matched(imported, cached_first):
    """The imported objects in the order of the cached fragments (nearest at the first frame;
    the importers rename them), and the camera they brought."""
    meshes = [o for o in imported if o.type == "MESH"]
    assert len(meshes) == len(cached_first)
    at_first = positions_of(meshes, [bpy.context.scene.frame_start])[0]
    order = [int(np.argmin(np.linalg.norm(at_first - p, axis=1))) for p in cached_first]
    assert len(set(order)) == len(order)
    return [meshes[i] for i in order], [o for o in imported if o.type == "CAMERA"]


@pytest.mark.parametrize("suffix", [".abc", ".usdc"])
def test_export_round_trips_every_fragment_and_the_camera(dodged, tmp_path, suffix):
    scene, fragments, frames, cached = dodged
    camera_path = positions_of([scene.camera], frames)
    path = tmp_path / f"shot{suffix}"
    result = api.export(scene, path)
    assert result.path == str(path) and result.objects == len(fragments) + 1
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]  # no partial file left

    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.context.scene.frame_start, bpy.context.scene.frame_end = frames[0], frames[-1]
    if suffix == ".abc":
        bpy.ops.wm.alembic_import(filepath=str(path))
    else:
        bpy.ops.wm.usd_import(filepath=str(path))
    objects, cameras = matched(list(bpy.context.scene.objects), cached[0])
    assert len(cameras) == 1
    np.testing.assert_allclose(positions_of(objects, frames), cached, atol=TOLERANCE_M)
    np.testing.assert_allclose(positions_of(cameras, frames), camera_path, atol=TOLERANCE_M)


@pytest.mark.parametrize(
    "case, message",
    [
        ("suffix", "use a file ending in .abc, .usd, .usdc, .usda"),
        ("folder", "does not exist"),
        ("unbaked", "bake the shot (or dodge it) first"),
    ],
)
def test_export_refuses_bad_input_and_writes_nothing(scene, tmp_path, case, message):
    scene, _ = build_paper_shot(count=8, frame_end=FRAMES, bake=case != "unbaked")
    path = {"suffix": tmp_path / "shot.fbx", "folder": tmp_path / "none" / "shot.abc"}.get(
        case, tmp_path / "shot.abc"
    )
    before = scene_signature(scene)
    with pytest.raises(CamDodgeError, match=re.escape(message)):
        api.export(scene, path)
    assert list(tmp_path.iterdir()) == []
    assert scene_signature(scene) == before


def test_bake_to_keyframes_plays_without_the_world_and_links_into_another_file(dodged, tmp_path):
    scene, fragments, frames, cached = dodged
    names = [f.name for f in fragments]
    result = api.bake_to_keyframes(scene)
    assert result.fragments == len(fragments) and (result.frame_start, result.frame_end) == (
        frames[0],
        frames[-1],
    )
    assert all(f.rigid_body is None for f in fragments)  # out of the world, motors gone
    assert not [o for o in bpy.data.objects if o.get("camdodge_actuator")]
    scene.rigidbody_world.enabled = False
    np.testing.assert_allclose(positions_of(fragments, frames), cached, atol=TOLERANCE_M)
    with pytest.raises(CamDodgeError, match="keyframes now"):
        api.clear_dodge(scene)
    with pytest.raises(CamDodgeError, match="keyframes already"):
        api.bake_to_keyframes(scene)

    blend = tmp_path / "keys.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    bpy.ops.wm.read_homefile(use_empty=True)
    with bpy.data.libraries.load(str(blend), link=True) as (source, target):
        target.objects = [n for n in source.objects if n in names]
    linked = {o.name: o for o in target.objects}
    for obj in linked.values():
        bpy.context.scene.collection.objects.link(obj)
    in_order = [linked[n] for n in names]
    assert all(o.library is not None for o in in_order)
    np.testing.assert_allclose(positions_of(in_order, frames), cached, atol=TOLERANCE_M)


def test_bake_to_keyframes_needs_a_baked_shot(scene):
    scene, _ = build_paper_shot(count=8, frame_end=FRAMES, bake=False)
    before = scene_signature(scene)
    with pytest.raises(CamDodgeError, match="bake the shot"):
        api.bake_to_keyframes(scene)
    assert scene_signature(scene) == before


def test_the_results_panel_buttons_export_and_keyframe(dodged, tmp_path):
    from tests.test_operators import draw

    scene, fragments, frames, cached = dodged
    shown = draw("CAMDODGE_PT_results")
    assert ("operator", "camdodge.export") in shown
    assert ("operator", "camdodge.bake_to_keyframes") in shown
    path = tmp_path / "shot.usda"
    assert bpy.ops.camdodge.export(filepath=str(path), file_format=".usda") == {"FINISHED"}
    assert path.read_text().startswith("#usda")
    assert bpy.ops.camdodge.bake_to_keyframes() == {"FINISHED"}
    assert all(f.rigid_body is None for f in fragments)
    assert not bpy.ops.camdodge.bake_to_keyframes.poll()  # nothing baked is left to key
    path = tmp_path / "keys.abc"  # the keyframed shot exports the same
    assert bpy.ops.camdodge.export(filepath=str(path), file_format=".abc") == {"FINISHED"}
    assert path.is_file()
