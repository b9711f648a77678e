"""A stone pillar bursts beside a camera that cranes up past it.

The blast sits inside the pillar on the side away from the camera, so a fan of debris
flies at the lens while the camera rises (a crane move, 1 m/s).
"""

import math

import bpy
from paper_cube import linear_keys

SHOT = {
    "frame_start": 1,
    "frame_end": 72,
    "fps": 24,
    "fracture": {"method": "VORONOI", "count": 125, "seed": 3},
    "explosion": {
        "center": (0.15, 0.3, 1.2),
        "speed": 5.0,
        "randomness": 0.08,
        "up_bias": 0.15,
        "spin": 4.0,
        "start_frame": 1,
    },
    "dodge": {"camera_speed": 1.0, "safety_radius": 0.35},
}


def build(context):
    scene = context.scene
    scene.frame_start, scene.frame_end = SHOT["frame_start"], SHOT["frame_end"]
    scene.render.fps = SHOT["fps"]

    mesh = bpy.data.meshes.new("Pillar")
    w, height = 0.3, 2.4
    verts = [(x, y, z) for x in (-w, w) for y in (-w, w) for z in (0.0, height)]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    mesh.from_pydata(verts, [], faces)
    mesh.update()
    pillar = bpy.data.objects.new("Pillar", mesh)
    scene.collection.objects.link(pillar)

    cam_data = bpy.data.cameras.new("CraneCamera")
    cam_data.lens = 28.0
    cam_data.clip_start = 0.1
    camera = bpy.data.objects.new("CraneCamera", cam_data)
    scene.collection.objects.link(camera)
    scene.camera = camera
    # Tilted 15 degrees up: the blast and the debris flying at the lens stay in the frame.
    camera.rotation_euler = (math.radians(105), 0.0, math.radians(-20))
    with linear_keys(context):
        for frame, z in ((SHOT["frame_start"], 0.6), (SHOT["frame_end"], 3.6)):
            camera.location = (-0.8, -2.3, z)
            camera.keyframe_insert("location", frame=frame)

    context.view_layer.objects.active = pillar
    pillar.select_set(True)
    return pillar
