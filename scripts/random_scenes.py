"""The random shots of ``random_shots``: draw one (camera pose, fps, gravity, object size,
fragment count, camera speed), aim its blast at the dollying camera and build it."""

import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
for _path in (ROOT, ROOT / "scenes"):
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

# Below about 10 cm packed debris scatters at about 0.3 m/s (Bullet's 2 mm margins push
# neighbours apart), more than the aim: no draw of a 5 cm rock threatened 3 fragments in 16.
SMALLEST_M = 0.1


def draw(seed, attempt=0):
    """One random shot (a dict), scaled as an artist would for an object of ``size`` m."""
    rng = np.random.default_rng([1000 + seed, attempt])
    size = float(np.exp(rng.uniform(np.log(SMALLEST_M), np.log(50.0))))
    if seed == 0:
        size = SMALLEST_M  # the ends of the range are always covered
    elif seed == 1:
        size = 50.0
    gravity = [(0.0, 0.0, -9.81), (0.0, 0.0, 0.0), (4.0, 0.0, -2.0), (0.0, -3.0, 0.0)][seed % 4]
    return {
        "seed": seed,
        "attempt": attempt,
        "size": size,
        "fps": int(rng.choice([24, 30, 60])),
        "gravity": gravity,
        "grid": int(rng.choice([3, 4])),
        "frames": int(rng.integers(24, 37)),
        # camera: 1.6-2.6 sizes away, a random direction in the upper half, looking at it
        "distance": size * float(rng.uniform(1.6, 2.6)),
        "azimuth": float(rng.uniform(0, 2 * math.pi)),
        "elevation": float(rng.uniform(-0.2, 0.4)),
        # dolly toward the object at up to 0.8 sizes per second
        "camera_speed": size * float(rng.uniform(0.0, 0.8)),
        # the debris reaches the camera this far into the shot (its share of the length)
        "travel": float(rng.uniform(0.4, 0.75)),
        # far behind the object: its debris leaves in a narrow fan, much of it at the lens
        "blast_offset": size * float(rng.uniform(1.0, 2.0)),
    }


def aim(shot, direction):
    """The blast's speed and the direction its debris leaves in, thrown as an artist aims
    it: to meet the dollying camera ``travel`` into the shot, gravity's drop included."""
    seconds = (shot["frames"] - 1) / shot["fps"]
    flight = shot["travel"] * seconds
    closing = shot["distance"] - shot["camera_speed"] * flight
    velocity = direction * closing / flight - 0.5 * np.asarray(shot["gravity"]) * flight
    speed = float(np.linalg.norm(velocity))
    return speed, velocity / speed


def build(shot):
    """Build and bake ``shot`` in a new empty file; returns (scene, fragments)."""
    import bpy
    import paper_cube

    from camdodge_addon import api

    size = shot["size"]
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = shot["fps"]
    scene.frame_start, scene.frame_end = 1, shot["frames"]
    scene.gravity = shot["gravity"]
    center = np.array([0.0, 0.0, 1.5 * size])
    mesh = bpy.data.meshes.new("Rock")
    h = size / 2
    verts = [(x, y, z) for x in (-h, h) for y in (-h, h) for z in (-h, h)]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    mesh.from_pydata(verts, [], faces)
    rock = bpy.data.objects.new("Rock", mesh)
    rock.location = center
    scene.collection.objects.link(rock)

    elevation, azimuth = shot["elevation"], shot["azimuth"]
    direction = np.array(
        [
            math.cos(elevation) * math.sin(azimuth),
            -math.cos(elevation) * math.cos(azimuth),
            math.sin(elevation),
        ]
    )
    cam_data = bpy.data.cameras.new("Camera")
    cam_data.lens = 24.0
    cam_data.clip_start = min(0.1, 0.1 * size)
    cam_data.clip_end = 100 * size
    camera = bpy.data.objects.new("Camera", cam_data)
    scene.collection.objects.link(camera)
    scene.camera = camera
    track = camera.constraints.new("TRACK_TO")  # aim at the object throughout
    track.target = rock
    seconds = (shot["frames"] - 1) / shot["fps"]
    with paper_cube.linear_keys(bpy.context):
        for frame, travel in ((1, 0.0), (shot["frames"], shot["camera_speed"] * seconds)):
            camera.location = center + direction * (shot["distance"] - travel)
            camera.keyframe_insert("location", frame=frame)

    fragments = api.fracture(rock, method="GRID", grid=shot["grid"], progress=False)
    speed, heading = aim(shot, direction)
    api.explode(
        fragments,
        scene=scene,
        center=tuple(center - heading * shot["blast_offset"]),  # blast behind: debris at us
        speed=speed,
        falloff=0.5,  # every fragment at the aimed speed, along near-parallel rays
        # aimed already: a lift, or noise on speeds that gravity dwarfs, would throw small
        # shots' debris far past the lens
        up_bias=0.0,
        randomness=0.0,
        spin=3.0,
        start_frame=1,
        frame_end=shot["frames"],
    )
    api.bake(scene, progress=False)
    return scene, list(fragments)
