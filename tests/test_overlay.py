"""The viewport overlay's geometry (bpy-free) and what it is read from: the marks the dodge
leaves on each fragment; Select Fragments; the overlay's operator in background mode."""

import numpy as np
import pytest

from camdodge_addon.core import overlay
from camdodge_addon.core.camera import CameraModel, frame_half_extents


def test_sphere_rings_lie_on_the_sphere():
    segments = overlay.sphere_segments((1.0, 2.0, 3.0), 0.5, segments=16)
    assert segments.shape == (48, 2, 3)
    np.testing.assert_allclose(np.linalg.norm(segments - (1.0, 2.0, 3.0), axis=2), 0.5)


def test_the_orthographic_near_clip_box_spans_the_frame_to_clip_start():
    matrix = np.eye(4)
    matrix[:3, 3] = (0.0, 0.0, 2.0)  # looking down -Z from z = 2
    ortho = CameraModel(matrix, type="ORTHO", ortho_scale=4.0, clip_start=0.3,
                        resolution_x=200, resolution_y=100)  # fmt: skip
    box = overlay.near_clip_box(ortho)
    assert box.shape == (12, 2, 3)
    corners = np.unique(box.reshape(-1, 3), axis=0)
    half_w, half_h = frame_half_extents(ortho, 0.3)
    assert (half_w, half_h) == (2.0, 1.0)
    assert sorted(set(corners[:, 2].round(6))) == [1.7, 2.0]  # the lens plane and clip_start
    np.testing.assert_allclose(np.abs(corners[:, :2]), np.tile([2.0, 1.0], (8, 1)))
    assert overlay.near_clip_box(CameraModel(matrix)).shape == (0, 2, 3)  # perspective


def test_push_windows_and_states():
    pushes = np.zeros((5, 3, 3))
    pushes[1:4, 0] = (0.0, 0.0, 2.0)  # fragment 0 pushed at frames 11..13
    pushes[4, 2] = (1.0, 0.0, 0.0)  # fragment 2 at frame 14 only
    first, last = overlay.push_windows(pushes, np.arange(10, 15))
    assert first.tolist() == [11, -1, 14] and last.tolist() == [13, -1, 14]
    states = overlay.fragment_states([True, True, False], first >= 0, [False, False, True])
    assert states.tolist() == ["STEERED", "THREATENED", "UNAVOIDED"]


def test_overlay_geometry_of_a_small_shot():
    frames = np.arange(1, 5)
    positions = np.zeros((4, 3, 3))
    positions[:, :, 0] = np.arange(4)[:, None] * (1.0, 2.0, 3.0)  # each flies along x
    cameras = np.column_stack((np.zeros(4), -np.arange(4.0), np.zeros(4)))
    states = np.array(["STEERED", "THREATENED", "NONE"], dtype=object)
    geometry = overlay.overlay_geometry(
        2, frames, positions, cameras, 0.35, states, np.array([2, -1, -1]), np.array([3, -1, -1])
    )
    np.testing.assert_allclose(geometry.sphere_center, (0.0, -2.0, 0.0))
    assert geometry.sphere_radius == 0.35
    np.testing.assert_allclose(geometry.steered, [(2.0, 0.0, 0.0)])
    np.testing.assert_allclose(geometry.threatened, [(4.0, 0.0, 0.0)])
    assert geometry.unavoided.shape == (0, 3) and geometry.near_clip.shape == (0, 2, 3)
    assert geometry.paths.shape == (3, 2, 3)  # the steered one's path: 3 steps of 4 frames
    np.testing.assert_allclose(geometry.paths[:, 1, 0] - geometry.paths[:, 0, 0], 1.0)
    np.testing.assert_allclose(geometry.push_starts, [(1.0, 0.0, 0.0)])  # frame 2
    np.testing.assert_allclose(geometry.push_ends, [(2.0, 0.0, 0.0)])  # frame 3


# --- in Blender ----------------------------------------------------------------------------------


@pytest.fixture
def dodged(scene):
    from camdodge_addon import api
    from tests.helpers_scene import build_paper_shot

    scene, fragments = build_paper_shot(count=27, frame_end=24)
    result = api.dodge(scene, progress=False)
    assert result.touched > 0
    return scene, fragments, result


def test_the_dodge_marks_its_fragments_and_the_overlay_reads_them(dodged):
    import bpy

    from camdodge_addon import api
    from camdodge_addon.stages.marks import ShotOverlay

    scene, fragments, result = dodged
    states = [f.camdodge.dodge_state for f in fragments]
    assert states.count("STEERED") == result.touched
    assert states.count("UNAVOIDED") == result.unavoided
    assert states.count("THREATENED") + result.touched >= max(result.candidates_per_frame)
    for f in fragments:
        pushed = f.camdodge.dodge_state == "STEERED"
        assert (f.camdodge.push_start >= scene.camdodge.explosion.start_frame + 2) == pushed
        assert f.camdodge.push_end >= f.camdodge.push_start

    shown = ShotOverlay(scene)
    frame = 12
    geometry = shown.at(frame)
    camera_at, _ = api.read_transforms([scene.camera], [frame], scene=scene)
    np.testing.assert_allclose(geometry.sphere_center, camera_at[0, 0], atol=1e-6)
    assert geometry.sphere_radius == scene.camdodge.dodge.safety_radius
    at, _ = api.read_transforms(fragments, [frame], scene=scene)
    steered = [i for i, f in enumerate(fragments) if f.camdodge.dodge_state == "STEERED"]
    np.testing.assert_allclose(geometry.steered, at[0, steered], atol=1e-6)
    assert len(geometry.paths) == result.touched * (scene.frame_end - scene.frame_start)

    assert bpy.ops.camdodge.toggle_overlay() == {"FINISHED"}  # background: read, not drawn
    from camdodge_addon.ui import overlay as ui_overlay

    assert not ui_overlay.is_on() and ui_overlay._state["overlay"] is not None
    assert bpy.ops.camdodge.toggle_overlay() == {"FINISHED"}
    assert ui_overlay._state["overlay"] is None

    api.clear_dodge(scene)
    assert {f.camdodge.dodge_state for f in fragments} == {"NONE"}


def test_select_fragments_selects_the_marked_ones(dodged):
    import bpy

    scene, fragments, result = dodged
    view_layer = bpy.context.view_layer
    assert bpy.ops.camdodge.select_fragments(which="STEERED") == {"FINISHED"}
    selected = {o.name for o in view_layer.objects if o.select_get()}
    assert selected == {f.name for f in fragments if f.camdodge.dodge_state == "STEERED"}
    assert view_layer.objects.active.name in selected
    assert bpy.ops.camdodge.select_fragments(which="THREATENED") == {"FINISHED"}
    assert len([o for o in view_layer.objects if o.select_get()]) >= result.touched
    assert result.unavoided == 0  # nothing unavoided: refused, the selection kept
    before = {o.name for o in view_layer.objects if o.select_get()}
    with pytest.raises(RuntimeError, match="No unavoided fragments in the last dodge"):
        bpy.ops.camdodge.select_fragments(which="UNAVOIDED")
    assert {o.name for o in view_layer.objects if o.select_get()} == before


def test_the_overlay_needs_a_baked_shot(scene):
    import bpy

    from tests.helpers_scene import build_paper_shot

    build_paper_shot(count=8, frame_end=12, bake=False)
    with pytest.raises(RuntimeError, match="Bake or dodge the shot first"):
        bpy.ops.camdodge.toggle_overlay()


def test_the_draw_handler_draws_the_geometry_with_gpu(dodged, monkeypatch):
    """The viewport callback, run with stand-ins for ``gpu`` (it refuses to draw in background
    mode): one batch per kind of line and point, with the geometry's own coordinates."""
    import sys
    import types

    from camdodge_addon.stages.marks import ShotOverlay
    from camdodge_addon.ui import overlay as ui_overlay

    scene, fragments, result = dodged
    drawn = []

    class Shader:
        def uniform_float(self, name, value):
            drawn.append(("color", tuple(value)))

    class Batch:
        def __init__(self, kind, coords):
            self.kind, self.coords = kind, coords

        def draw(self, _shader):
            drawn.append((self.kind, len(self.coords)))

    gpu = types.SimpleNamespace(
        shader=types.SimpleNamespace(from_builtin=lambda name: Shader()),
        state=types.SimpleNamespace(blend_set=lambda mode: None, point_size_set=lambda s: None),
    )
    extras = types.ModuleType("gpu_extras.batch")
    extras.batch_for_shader = lambda shader, kind, content: Batch(kind, content["pos"])
    monkeypatch.setitem(sys.modules, "gpu", gpu)
    monkeypatch.setitem(sys.modules, "gpu_extras", types.ModuleType("gpu_extras"))
    monkeypatch.setitem(sys.modules, "gpu_extras.batch", extras)
    shown = ShotOverlay(scene)
    monkeypatch.setitem(ui_overlay._state, "overlay", shown)
    scene.frame_set(12)
    ui_overlay._draw()
    geometry = shown.at(12)
    lines = [(k, n) for k, n in drawn if k == "LINES"]
    assert lines == [("LINES", 2 * len(geometry.sphere)), ("LINES", 2 * len(geometry.paths))]
    points = [n for k, n in drawn if k == "POINTS"]
    assert sum(points) == len(geometry.steered) + len(geometry.threatened) + 2 * result.touched
    assert ("color", ui_overlay.COLORS["steered"]) in drawn
