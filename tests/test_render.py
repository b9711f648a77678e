"""Cycles renders of the camera's view: files, sizes, content, and the scene left as it was."""

import math
import os

import numpy as np
import pytest

pytestmark = pytest.mark.render

SIZE = (64, 36)


def _cube_shot(scene, cube=True):
    import bpy

    scene.frame_start, scene.frame_end = 1, 4
    data = bpy.data.cameras.new("Camera")
    camera = bpy.data.objects.new("Camera", data)
    camera.rotation_euler = (math.pi / 2, 0.0, 0.0)  # looking down +Y
    scene.collection.objects.link(camera)
    scene.camera = camera
    if cube:
        mesh = bpy.data.meshes.new("Cube")
        h = 0.5
        verts = [(x, y, z) for x in (-h, h) for y in (-h, h) for z in (-h, h)]
        faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
        mesh.from_pydata(verts, [], faces)
        obj = bpy.data.objects.new("Cube", mesh)
        obj.location = (0.0, 4.0, 0.0)  # covers the middle of the frame only
        scene.collection.objects.link(obj)
    return camera


def _settings(scene):
    r = scene.render
    return (
        r.engine,
        r.resolution_x,
        r.resolution_y,
        r.resolution_percentage,
        r.filepath,
        r.image_settings.file_format,
        scene.cycles.samples,
        scene.cycles.device,
        scene.cycles.use_denoising,
        scene.frame_current,
        scene.camera.name if scene.camera else None,
        scene.world,
        sorted(o.name for o in scene.objects),
        len(scene.objects),
    )


def test_render_writes_pngs_and_restores_the_scene(scene, tmp_path):
    import bpy
    from matplotlib import image

    from camdodge_addon.stages.render import render

    _cube_shot(scene)
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.render.resolution_x, scene.render.resolution_y = 1000, 500
    scene.render.resolution_percentage = 50
    scene.render.filepath = "//elsewhere/"
    scene.cycles.samples = 77
    scene.frame_set(3)
    before = _settings(scene)
    lights, worlds = len(bpy.data.lights), len(bpy.data.worlds)

    paths = render(
        scene,
        tmp_path / "out",
        frames=[1, 2, 3, 4],
        every=2,
        resolution=SIZE,
        samples=2,
        progress=False,
    )

    assert paths == [
        str(tmp_path / "out" / "frame_0001.png"),
        str(tmp_path / "out" / "frame_0003.png"),
    ]
    for path in paths:
        with open(path, "rb") as f:
            assert f.read(8) == b"\x89PNG\r\n\x1a\n"
        pixels = image.imread(path)
        assert pixels.shape[:2] == (SIZE[1], SIZE[0])
        # The cube fills the centre, the background the corner.
        centre = pixels[
            SIZE[1] // 2 - 2 : SIZE[1] // 2 + 2, SIZE[0] // 2 - 2 : SIZE[0] // 2 + 2, :3
        ]
        corner = pixels[:4, :4, :3]
        assert np.abs(centre.mean(axis=(0, 1)) - corner.mean(axis=(0, 1))).max() > 0.05
    assert _settings(scene) == before
    assert (len(bpy.data.lights), len(bpy.data.worlds)) == (lights, worlds)


def test_render_without_the_cube_is_uniform(scene, tmp_path):
    """The centre/corner difference above comes from the cube, not from vignetting or light."""
    from matplotlib import image

    from camdodge_addon.stages.render import render

    _cube_shot(scene, cube=False)
    (path,) = render(scene, tmp_path, frames=[2], resolution=SIZE, samples=2, progress=False)
    pixels = image.imread(path)
    centre = pixels[SIZE[1] // 2 - 2 : SIZE[1] // 2 + 2, SIZE[0] // 2 - 2 : SIZE[0] // 2 + 2, :3]
    assert np.abs(centre.mean(axis=(0, 1)) - pixels[:4, :4, :3].mean(axis=(0, 1))).max() < 0.02


def test_render_rejects_bad_input_before_changing_anything(scene, tmp_path):
    from camdodge_addon.errors import CamDodgeError
    from camdodge_addon.stages.render import render

    with pytest.raises(CamDodgeError, match="no camera"):
        render(scene, tmp_path)
    _cube_shot(scene)
    before = _settings(scene)
    with pytest.raises(CamDodgeError, match="outside"):
        render(scene, tmp_path, frames=[0, 1])
    with pytest.raises(CamDodgeError, match="resolution"):
        render(scene, tmp_path, resolution=(64, 0))
    with pytest.raises(CamDodgeError, match="samples"):
        render(scene, tmp_path, samples=0)
    with pytest.raises(CamDodgeError, match="file format"):
        render(scene, tmp_path, file_format="GIF")
    with pytest.raises(CamDodgeError, match="output folder"):
        render(scene)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(CamDodgeError, match="not a folder"):
        render(scene, blocker)
    if os.geteuid() != 0:  # root may write anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        with pytest.raises(CamDodgeError, match="permission"):
            render(scene, locked / "sub")
    assert _settings(scene) == before
    assert sorted(os.listdir(tmp_path)) == sorted(["file"] + (["locked"] if os.geteuid() else []))
