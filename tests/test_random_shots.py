"""Randomised shots: camera pose, fps, gravity, object size (5 cm to 50 m), fragment count and
camera speed drawn at random. No exceptions, and no hit by any fragment the dodge could
physically have steered clear.

Steerable (docs/RELIABILITY.md): take a fragment's unsteered (plain-bake) flight and the
first frame at which its bounding sphere enters the camera's protected sphere, at time
tau after the first steered step (the blast frame + 2; before it the fragments are still
in the kinematic hand-off). The most the dodge may do is push at its cap a_max for that
whole time, which moves the fragment sideways by 0.5 * a_max * tau^2. The fragment is
steerable when that reaches the protected radius plus its own: 0.5 * a_max * tau^2 >=
r_safe + r_fragment, and it was not inside the sphere already when steering began.
Fragments that never enter the sphere unsteered are trivially clear and must stay clear.
"""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scenes"))

SHOTS = 7


def _draw(seed):
    """One random shot, scaled as an artist would for an object of ``size`` metres."""
    rng = np.random.default_rng(1000 + seed)
    size = float(np.exp(rng.uniform(np.log(0.05), np.log(50.0))))
    if seed == 0:
        size = 0.05  # the ends of the range are always covered
    elif seed == 1:
        size = 50.0
    gravity = [(0.0, 0.0, -9.81), (0.0, 0.0, 0.0), (4.0, 0.0, -2.0), (0.0, -3.0, 0.0)][seed % 4]
    return {
        "seed": seed,
        "size": size,
        "fps": int(rng.choice([24, 30, 60])),
        "gravity": gravity,
        "grid": int(rng.choice([3, 4])),
        "frames": int(rng.integers(24, 37)),
        # camera: 1.6-2.6 sizes away, a random direction in the upper half, looking at the object
        "distance": size * float(rng.uniform(1.6, 2.6)),
        "azimuth": float(rng.uniform(0, 2 * math.pi)),
        "elevation": float(rng.uniform(-0.2, 0.4)),
        # dolly toward the object at up to 0.8 sizes per second
        "camera_speed": size * float(rng.uniform(0.0, 0.8)),
        # bigger objects burst faster (speed ~ sqrt(size)), all relative to the size
        "speed": 5.0 * math.sqrt(size) * float(rng.uniform(0.7, 1.3)),
        "blast_offset": size * float(rng.uniform(0.2, 0.4)),
    }


def _build(shot):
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

    direction = np.array(
        [
            math.cos(shot["elevation"]) * math.sin(shot["azimuth"]),
            -math.cos(shot["elevation"]) * math.cos(shot["azimuth"]),
            math.sin(shot["elevation"]),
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
    api.explode(
        fragments,
        scene=scene,
        center=tuple(center - direction * shot["blast_offset"]),  # blast behind: debris flies at us
        speed=shot["speed"],
        up_bias=0.1,
        spin=3.0,
        start_frame=1,
        frame_end=shot["frames"],
    )
    api.bake(scene, progress=False)
    return scene, list(fragments)


def _dodge_settings(shot):
    size = shot["size"]
    return {
        "mode": "CONE",
        "camera_speed": max(shot["camera_speed"], 0.05 * size),
        "safety_radius": 0.15 * size,
        "margin": 0.05 * size,
        "k": 3.0 * size,
        "cap": 60.0 * size,
        "cap_mode": "ACCELERATION",
    }


@pytest.mark.parametrize("seed", range(SHOTS))
def test_random_shot_dodges_every_steerable_fragment(scene, seed):
    from camdodge_addon import api
    from camdodge_addon.blender.camera import camera_track
    from camdodge_addon.blender.shot import bounding_radii, shot_fragments
    from camdodge_addon.core import metrics

    shot = _draw(seed)
    scene, fragments = _build(shot)
    settings = _dodge_settings(shot)
    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    fragments = shot_fragments(scene)
    plain = api.read_transforms(fragments, frames, scene=scene)[0]
    result = api.dodge(scene, progress=False, verify=False, **settings)
    steered = api.read_transforms(fragments, frames, scene=scene)[0]

    cam_positions = np.array([camera_track(scene, scene.camera, [f])[0][0] for f in frames])
    radii = bounding_radii(fragments)
    r_safe = settings["safety_radius"]
    plain_hit, plain_first = metrics.camera_hits(plain, radii, cam_positions, r_safe)
    hit, _ = metrics.camera_hits(steered, radii, cam_positions, r_safe)

    first_steered_index = 2  # blast at frame 1: the first steered step ends at frame 3
    tau = np.maximum(plain_first - first_steered_index, 0) / shot["fps"]
    inside_at_start = (
        np.linalg.norm(plain[first_steered_index] - cam_positions[first_steered_index], axis=1)
        < r_safe + radii
    )
    reachable = 0.5 * settings["cap"] * tau**2 >= r_safe + radii
    steerable = ~plain_hit | (reachable & ~inside_at_start)
    not_steerable = int((~steerable).sum())
    print(
        f"shot {seed}: size {shot['size']:.3g} m, {len(fragments)} fragments, "
        f"{shot['fps']} fps, gravity {shot['gravity']}, hits {int(plain_hit.sum())} -> "
        f"{int(hit.sum())}, not steerable {not_steerable}"
    )
    assert result.fragments == len(fragments)
    assert not (hit & steerable).any(), np.flatnonzero(hit & steerable)
