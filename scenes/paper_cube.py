"""The paper's experiment: a cube bursts in front of a camera that dollies toward it.

A 1 m cube, its centre 2.6 m in front of a camera at 1.5 m height moving toward it at 1 m/s,
is blown apart from 0.35 m behind its centre into 512 boxes. Unsteered, several fragments hit
the camera and others cross the near clipping plane.
"""

import contextlib
import math

import bpy

SHOT = {
    "frame_start": 1,
    "frame_end": 72,
    "fps": 24,
    "fracture": {"method": "GRID", "count": 512, "seed": 0},
    "explosion": {
        "center": (0.0, 0.35, 1.5),
        "speed": 5.0,
        "randomness": 0.05,
        "up_bias": 0.1,
        "spin": 3.0,
        "start_frame": 1,
    },
    "dodge": {"camera_speed": 1.0, "safety_radius": 0.35},
}


def build(context):
    scene = context.scene
    scene.frame_start, scene.frame_end = SHOT["frame_start"], SHOT["frame_end"]
    scene.render.fps = SHOT["fps"]

    mesh = bpy.data.meshes.new("Cube")
    h = 0.5
    verts = [(x, y, z) for x in (-h, h) for y in (-h, h) for z in (-h, h)]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    mesh.from_pydata(verts, [], faces)
    mesh.update()
    cube = bpy.data.objects.new("Cube", mesh)
    cube.location = (0.0, 0.0, 1.5)
    scene.collection.objects.link(cube)

    cam_data = bpy.data.cameras.new("Camera")
    cam_data.lens = 24.0
    cam_data.clip_start = 0.1
    camera = bpy.data.objects.new("Camera", cam_data)
    camera.rotation_euler = (math.pi / 2, 0.0, 0.0)  # looking down +Y
    scene.collection.objects.link(camera)
    scene.camera = camera
    # Dolly toward the cube at 1 m/s over the whole shot.
    seconds = (SHOT["frame_end"] - SHOT["frame_start"]) / SHOT["fps"]
    with linear_keys(context):
        for frame, y in ((SHOT["frame_start"], -2.6), (SHOT["frame_end"], -2.6 + seconds)):
            camera.location = (0.0, y, 1.5)
            camera.keyframe_insert("location", frame=frame)

    context.view_layer.objects.active = cube
    cube.select_set(True)
    return cube


@contextlib.contextmanager
def linear_keys(context):
    """New keys get LINEAR interpolation (a constant-speed camera) while inside."""
    edit = context.preferences.edit
    before = edit.keyframe_new_interpolation_type
    edit.keyframe_new_interpolation_type = "LINEAR"
    try:
        yield
    finally:
        edit.keyframe_new_interpolation_type = before
