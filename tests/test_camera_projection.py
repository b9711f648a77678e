"""core.camera.project_to_frame against Blender's world_to_camera_view, and the bpy glue."""

import math
import os

import numpy as np
import pytest

from camdodge_addon.core.camera import camera_axes, frame_aspect, project_to_frame


def _random_camera(scene, rng, cam_type, sensor_fit):
    import bpy

    data = bpy.data.cameras.new("Cam")
    data.type = cam_type
    data.sensor_fit = sensor_fit
    data.lens = float(rng.uniform(12, 120))
    data.ortho_scale = float(rng.uniform(0.5, 20))
    data.sensor_width = float(rng.uniform(10, 50))
    data.sensor_height = float(rng.uniform(10, 50))
    data.shift_x = float(rng.uniform(-0.5, 0.5))
    data.shift_y = float(rng.uniform(-0.5, 0.5))
    obj = bpy.data.objects.new("Cam", data)
    scene.collection.objects.link(obj)
    obj.location = rng.uniform(-5, 5, 3)
    obj.rotation_euler = rng.uniform(-math.pi, math.pi, 3)
    obj.scale = rng.uniform(0.5, 2.0, 3)  # Blender ignores camera scale; so must we
    render = scene.render
    render.resolution_x = int(rng.integers(101, 2500))
    render.resolution_y = int(rng.integers(101, 2500))
    render.resolution_percentage = int(rng.integers(10, 101))
    render.pixel_aspect_x = float(rng.uniform(0.5, 2.0))
    render.pixel_aspect_y = float(rng.uniform(0.5, 2.0))
    bpy.context.view_layer.update()
    return obj


@pytest.mark.parametrize("cam_type", ["PERSP", "ORTHO"])
@pytest.mark.parametrize("sensor_fit", ["AUTO", "HORIZONTAL", "VERTICAL"])
def test_projection_matches_world_to_camera_view(scene, cam_type, sensor_fit):
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    from camdodge_addon.blender.camera import camera_model

    seed = 10 * ("PERSP", "ORTHO").index(cam_type) + ("AUTO", "HORIZONTAL", "VERTICAL").index(
        sensor_fit
    )
    rng = np.random.default_rng(int(os.environ.get("CAMDODGE_TEST_SEED", seed)))
    for _ in range(6):
        obj = _random_camera(scene, rng, cam_type, sensor_fit)
        model = camera_model(obj, scene)
        forward = camera_axes(model)[2]
        # Points in front of the camera (mostly), plus some anywhere (behind, beside).
        depth = rng.uniform(0.2, 30, 20)
        spread = rng.normal(0, 1, (20, 3)) * depth[:, None] * 0.6
        points = model.position + forward * depth[:, None] + spread
        anywhere = model.position + rng.normal(0, 5, (40, 3))
        # Keep clear of the eye plane, where Blender's float32 maths is ill-conditioned.
        anywhere = anywhere[np.abs((anywhere - model.position) @ forward) > 0.2][:10]
        points = np.concatenate((points, anywhere))
        x, y, z = project_to_frame(points, model)
        expected = np.array([tuple(world_to_camera_view(scene, obj, Vector(p))) for p in points])
        np.testing.assert_allclose(z, expected[:, 2], rtol=1e-5, atol=1e-5)
        # Blender works in float32: allow its round-off, which grows as x/z for points near
        # the eye plane (a wrong formula is off by far more: percent, not 1e-5).
        conditioning = np.maximum(1.0, 5.0 / np.abs(expected[:, 2]))[:, None]
        scale = (1.0 + np.abs(expected[:, :2])) * conditioning
        np.testing.assert_array_less(np.abs((x + 1) / 2 - expected[:, 0]), 1e-5 * scale[:, 0])
        np.testing.assert_array_less(np.abs((y + 1) / 2 - expected[:, 1]), 1e-5 * scale[:, 1])
        assert frame_aspect(model) == pytest.approx(
            scene.render.resolution_x
            * scene.render.pixel_aspect_x
            / (scene.render.resolution_y * scene.render.pixel_aspect_y)
        )


def test_frame_corners_project_to_unit_square(scene):
    """Camera.view_frame corners (camera space) land exactly on x, y = +-1."""
    rng = np.random.default_rng(7)
    from camdodge_addon.blender.camera import camera_model

    for cam_type in ("PERSP", "ORTHO"):
        for fit in ("AUTO", "HORIZONTAL", "VERTICAL"):
            obj = _random_camera(scene, rng, cam_type, fit)
            model = camera_model(obj, scene)
            frame = np.array([tuple(v) for v in obj.data.view_frame(scene=scene)])
            normalized = np.array(obj.matrix_world.normalized())
            corners = frame @ normalized[:3, :3].T + normalized[:3, 3]
            x, y, _ = project_to_frame(corners, model)
            np.testing.assert_allclose(x, [1, 1, -1, -1], atol=1e-5)
            np.testing.assert_allclose(y, [1, -1, -1, 1], atol=1e-5)


def test_camera_model_uses_evaluated_parent_and_constraints(scene):
    import bpy

    from camdodge_addon.blender.camera import camera_model

    parent = bpy.data.objects.new("Rig", None)
    scene.collection.objects.link(parent)
    parent.location = (0.0, 0.0, 2.0)
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(cam)
    cam.parent = parent
    cam.location = (1.0, 0.0, 0.0)
    target = bpy.data.objects.new("Target", None)
    scene.collection.objects.link(target)
    target.location = (1.0, 10.0, 2.0)
    track = cam.constraints.new("TRACK_TO")
    track.target = target
    track.track_axis = "TRACK_NEGATIVE_Z"
    track.up_axis = "UP_Y"
    bpy.context.view_layer.update()
    model = camera_model(cam, scene)
    np.testing.assert_allclose(model.position, [1.0, 0.0, 2.0], atol=1e-6)
    right, up, forward = camera_axes(model)
    np.testing.assert_allclose(forward, [0.0, 1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(up, [0.0, 0.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(right, [1.0, 0.0, 0.0], atol=1e-6)
    x, y, depth = project_to_frame(np.array([[1.0, 10.0, 2.0]]), model)
    np.testing.assert_allclose([x[0], y[0], depth[0]], [0.0, 0.0, 10.0], atol=1e-6)
    # Without evaluation (frame-change handlers) the updated object gives the same model.
    plain = camera_model(cam, scene, evaluate=False)
    np.testing.assert_allclose(plain.matrix_world, model.matrix_world, atol=1e-6)


def test_camera_models_for_frames_follow_animation_and_restore_frame(scene):
    import bpy

    from camdodge_addon.blender.camera import camera_models_for_frames

    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(cam)
    cam.location = (0.0, 0.0, 0.0)
    cam.keyframe_insert("location", frame=1)
    cam.location = (0.0, 10.0, 0.0)
    cam.keyframe_insert("location", frame=11)
    cam.data.lens = 20.0
    cam.data.keyframe_insert("lens", frame=1)
    cam.data.lens = 70.0
    cam.data.keyframe_insert("lens", frame=11)
    for fcurve in _fcurves(cam) + _fcurves(cam.data):
        for key in fcurve.keyframe_points:
            key.interpolation = "LINEAR"
    scene.frame_set(4)
    models = camera_models_for_frames(cam, scene, [1, 6, 11])
    assert scene.frame_current == 4
    np.testing.assert_allclose([m.position[1] for m in models], [0.0, 5.0, 10.0], atol=1e-5)
    np.testing.assert_allclose([m.lens_mm for m in models], [20.0, 45.0, 70.0], atol=1e-4)


def _keyed_camera(scene, rotation_mode):
    """A camera keyed on every channel the key reader handles, with Bezier keys."""
    import bpy

    cam = bpy.data.objects.new(f"Cam {rotation_mode}", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(cam)
    cam.rotation_mode = rotation_mode
    rotation_path = {
        "QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle",
    }.get(rotation_mode, "rotation_euler")  # fmt: skip
    poses = [
        ((0.0, 0.0, 1.0), (0.3, -0.2, 0.5, 0.1), (1.0, 1.0, 1.0), 20.0, 0.0),
        ((2.0, 6.0, 3.0), (0.9, 0.4, -0.3, 0.7), (1.5, 0.5, 2.0), 70.0, 0.2),
        ((-1.0, 9.0, 0.5), (0.5, 1.2, 0.6, -0.4), (0.8, 1.2, 1.0), 35.0, -0.1),
    ]
    for frame, (location, rotation, scale, lens, shift) in zip((1, 7, 15), poses, strict=True):
        cam.location = location
        getattr(cam, rotation_path)[:] = rotation[: len(getattr(cam, rotation_path))]
        cam.scale = scale
        cam.data.lens, cam.data.shift_x, cam.data.clip_start = lens, shift, 0.05 + shift**2
        for path in ("location", rotation_path, "scale"):
            cam.keyframe_insert(path, frame=frame)
        for path in ("lens", "shift_x", "clip_start"):
            cam.data.keyframe_insert(path, frame=frame)
    cam.delta_location = (0.5, -0.5, 0.25)
    cam.delta_rotation_euler = (0.1, 0.2, -0.3)
    cam.delta_rotation_quaternion = (0.9, 0.1, 0.2, 0.3)
    cam.delta_scale = (1.0, 2.0, 0.5)
    cam.data.sensor_fit = "VERTICAL"
    return cam


@pytest.mark.parametrize("rotation_mode", ["XYZ", "ZXY", "QUATERNION", "AXIS_ANGLE"])
def test_a_keyed_camera_is_read_from_its_keys_as_a_frame_change_shows_it(scene, rotation_mode):
    from camdodge_addon.blender.camera import camera_models_for_frames, keyed_camera_track

    cam = _keyed_camera(scene, rotation_mode)
    frames = [0, 1, 4, 7, 11, 15, 19]
    keyed = keyed_camera_track(cam, scene, frames)
    stepped = camera_models_for_frames(cam, scene, frames)
    assert keyed is not None
    for a, b in zip(keyed, stepped, strict=True):
        np.testing.assert_allclose(a.matrix_world, b.matrix_world, atol=2e-6)
        for name in ("lens_mm", "shift_x", "clip_start", "sensor_fit", "resolution_x"):
            assert getattr(a, name) == pytest.approx(getattr(b, name), abs=1e-5), name


def test_a_camera_moved_by_more_than_its_keys_is_read_by_frame_changes(scene):
    import bpy

    from camdodge_addon.blender.camera import camera_tracks, keyed_camera_track

    cam = _keyed_camera(scene, "XYZ")
    frames = [1, 5, 9]
    assert keyed_camera_track(cam, scene, frames) is not None
    rig = bpy.data.objects.new("Rig", None)
    scene.collection.objects.link(rig)
    rig.location = (0.0, 0.0, 0.0)
    rig.keyframe_insert("location", frame=1)
    rig.location = (4.0, 0.0, 0.0)
    rig.keyframe_insert("location", frame=9)
    for how in ("parent", "constraint", "driver"):
        other = _keyed_camera(scene, "XYZ")
        if how == "parent":
            other.parent = rig
        elif how == "constraint":
            other.constraints.new("COPY_LOCATION").target = rig
        else:
            other.data.driver_add("lens").driver.expression = "frame"
        assert keyed_camera_track(other, scene, frames) is None, how
        stepped = camera_tracks(scene, [other], frames)[0]
        scene.frame_set(5)
        expected = np.array(other.evaluated_get(bpy.context.evaluated_depsgraph_get()).matrix_world)
        np.testing.assert_allclose(stepped[1].matrix_world, expected, atol=1e-6)
    # With the keyed camera beside them, each is read its own way, in one call.
    both = camera_tracks(scene, [rig.children[0], cam], frames)
    assert [len(row) for row in both] == [3, 3]


def _fcurves(id_data):
    from camdodge_addon.blender import compat

    return list(compat.fcurve_collection(id_data) or [])


def test_camera_model_rejects_non_camera_and_panoramic(scene):
    import bpy

    from camdodge_addon.blender.camera import camera_model
    from camdodge_addon.errors import CamDodgeError

    empty = bpy.data.objects.new("Empty", None)
    scene.collection.objects.link(empty)
    with pytest.raises(CamDodgeError, match="not a camera"):
        camera_model(empty, scene)
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(cam)
    cam.data.type = "PANO"
    with pytest.raises(CamDodgeError, match="PANO"):
        camera_model(cam, scene)


@pytest.mark.parametrize("cam_type", ["PERSP", "ORTHO"])
@pytest.mark.parametrize("sensor_fit", ["AUTO", "HORIZONTAL", "VERTICAL"])
def test_frame_half_extents_match_blenders_view_frame(scene, cam_type, sensor_fit):
    """The one camera model gives the frame's size as Blender's own Camera.view_frame does."""
    from camdodge_addon.blender.camera import camera_model
    from camdodge_addon.core.camera import frame_half_extents

    rng = np.random.default_rng(7)
    for _ in range(4):
        obj = _random_camera(scene, rng, cam_type, sensor_fit)
        corners = np.array([tuple(c) for c in obj.data.view_frame(scene=scene)])
        distance = float(rng.uniform(0.3, 5.0))
        xy = corners[:, :2] if cam_type == "ORTHO" else corners[:, :2] * distance / -corners[:, 2:]
        expected = np.abs(xy).max(axis=0)
        got = frame_half_extents(camera_model(obj, scene), distance)
        np.testing.assert_allclose(got, expected, rtol=1e-5)
