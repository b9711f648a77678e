"""A faceted stone ball shatters while the camera orbits it.

The camera rides on a rotating parent and aims with a Track To constraint, so its world
matrix comes from parents and constraints, not from its own keys.
"""

import math

import bmesh
import bpy
from paper_cube import linear_keys

SHOT = {
    "frame_start": 1,
    "frame_end": 72,
    "fps": 24,
    "fracture": {"method": "VORONOI", "count": 125, "seed": 7, "cluster": 0.4},
    "explosion": {
        "center": (0.0, 0.25, 1.6),
        "speed": 5.0,
        "randomness": 0.1,
        "up_bias": 0.2,
        "spin": 5.0,
        "start_frame": 1,
    },
    "dodge": {"safety_radius": 0.35},
}


def build(context):
    scene = context.scene
    scene.frame_start, scene.frame_end = SHOT["frame_start"], SHOT["frame_end"]
    scene.render.fps = SHOT["fps"]

    mesh = bpy.data.meshes.new("Ball")
    bm = bmesh.new()
    bmesh.ops.create_icosphere(bm, subdivisions=2, radius=0.6)
    bm.to_mesh(mesh)
    bm.free()
    ball = bpy.data.objects.new("Ball", mesh)
    ball.location = (0.0, 0.0, 1.6)
    scene.collection.objects.link(ball)

    pivot = bpy.data.objects.new("OrbitPivot", None)
    pivot.location = (0.0, 0.0, 1.4)
    scene.collection.objects.link(pivot)
    cam_data = bpy.data.cameras.new("OrbitCamera")
    cam_data.lens = 24.0
    cam_data.clip_start = 0.1
    camera = bpy.data.objects.new("OrbitCamera", cam_data)
    camera.parent = pivot
    camera.location = (0.0, -2.4, 0.0)
    scene.collection.objects.link(camera)
    track = camera.constraints.new("TRACK_TO")
    track.target = ball
    track.track_axis = "TRACK_NEGATIVE_Z"
    track.up_axis = "UP_Y"
    scene.camera = camera
    with linear_keys(context):
        for frame, angle in ((SHOT["frame_start"], -35.0), (SHOT["frame_end"], 35.0)):
            pivot.rotation_euler = (0.0, 0.0, math.radians(angle))
            pivot.keyframe_insert("rotation_euler", index=2, frame=frame)

    context.view_layer.objects.active = ball
    ball.select_set(True)
    return ball
