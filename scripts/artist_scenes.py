"""The artists' shots of ``artist_shots``: draw one at random and build it in the scene.

Debris (CamDodge's Explode, or cubes launched by a hand-off or a keyed field), a ground (a
floor, a wall, a platform or steps) and a camera (perspective or orthographic, still,
dollying, panning, rolled, maybe cut to a second one), made with Blender's operators (the
tests' ``helpers_adopt``).
"""

import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
for _path in (ROOT, ROOT / "scenes", ROOT / "scripts", ROOT / "tests"):
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

import helpers_adopt as parts  # noqa: E402  (the tests' artist-shot parts: Blender's operators)

FRAME_END = parts.FRAME_END
FPS = parts.FPS
LAUNCH_FRAME = 3  # hand-off's last animated frame, the field's last frame on
GROUNDS = ("floor", "wall", "platform", "steps")
LAUNCHES = ("explode", "handoff", "field")


def draw(seed, attempt=0):
    """One artist's shot (a dict)."""
    rng = np.random.default_rng([7000 + seed, attempt])
    ortho = bool(rng.random() < 0.3)
    low = bool(rng.random() < 0.25)
    shot = {
        "seed": seed,
        "attempt": attempt,
        "launch": LAUNCHES[seed % 3],
        "ground": GROUNDS[(seed // 3) % 4],
        "cells": str(rng.choice(["GRID", "VORONOI"])),
        "count": int(rng.choice([27, 64])),
        "piece": float(rng.uniform(0.1, 0.22)),  # cube edge (m), or the box's / count^(1/3)
        "distance": float(rng.uniform(2.5, 4.5)),
        "side": float(rng.uniform(-0.8, 0.8)),  # the debris' offset across the view (m)
        "height": float(rng.uniform(0.25, 0.4) if low else rng.uniform(0.9, 1.6)),
        "lift": float(rng.uniform(-0.2, 0.6)),  # the debris above the lens (m)
        "speed": float(rng.uniform(4.0, 9.0)),  # at the lens' distance
        "ortho_scale": float(rng.uniform(1.5, 4.0)) if ortho else None,
        "lens": float(rng.uniform(18.0, 85.0)),
        "clip_start": float(rng.uniform(0.1, 0.5) if ortho else rng.choice([0.05, 0.1, 0.2])),
        "dolly": float(rng.uniform(0.0, 1.2) if rng.random() < 0.5 else 0.0),
        "cut_frame": int(rng.integers(12, 28)) if rng.random() < 0.25 else None,
        "strength": float(rng.uniform(1500.0, 4000.0)),
    }
    # Drawn after the rest, so that the first seeds' shots stay as they were: the camera
    # pans this far (degrees) over the shot, or is rolled; some throws are closer and faster.
    shot["pan"] = float(rng.uniform(-30.0, 30.0)) if rng.random() < 0.3 else 0.0
    shot["roll"] = float(rng.uniform(-20.0, 20.0)) if rng.random() < 0.2 else 0.0
    if rng.random() < 0.3:
        shot["distance"] *= 0.7
        shot["speed"] *= float(rng.uniform(1.0, 1.4))
    return shot


def _aim(shot, debris, lens):
    """The launch velocity (m/s): from ``debris`` to reach ``lens`` at the shot's speed,
    gravity's drop included (Blender's default gravity)."""
    offset = np.asarray(lens, dtype=float) - np.asarray(debris, dtype=float)
    flight = float(np.linalg.norm(offset)) / shot["speed"]
    gravity = np.array([0.0, 0.0, -9.81])
    return offset / flight - 0.5 * gravity * flight


def _ground(shot, debris_low):
    """The ground's pieces (Blender's Add Passive): a floor, and the shot's wall, platform
    or steps, their tops at ``debris_low`` (m) where the debris rests on them."""
    parts.add_floor()
    kind, distance = shot["ground"], shot["distance"]
    if kind == "wall":  # a low wall halfway to the lens
        middle = 0.45 * distance
        parts.add_box((-2.0, middle - 0.1, 0.0), (2.0, middle + 0.1, 0.6), name="Wall")
    elif kind == "platform":  # the debris on a platform, the lens at its foot
        top = max(debris_low, 0.4)
        parts.add_box((-2.0, distance - 0.8, 0.0), (2.0, distance + 1.5, top), name="Platform")
    elif kind == "steps":  # steps climbing from the lens to the debris
        rise = max(debris_low, 0.3) / 3
        parts.add_stairs(3, rise, 0.3, distance - 0.9)
        parts.add_box((-1.5, distance, 0.0), (1.5, distance + 1.5, 3 * rise), name="Top")


def build(shot):
    """Build ``shot`` in a new empty file and bake its plain shot; returns (scene, debris,
    the index of the first steered frame's state)."""
    import bpy

    from camdodge_addon import api

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = parts.setup_scene()
    lens = np.array([0.0, 0.0, shot["height"]])
    n = round(shot["count"] ** (1 / 3))
    span = n * (shot["piece"] + 0.01)
    centre = np.array([shot["side"], shot["distance"], shot["height"] + shot["lift"]])
    debris_low = centre[2] - span / 2
    if shot["ground"] in ("platform", "steps") or debris_low < 0.01:
        centre[2] = max(debris_low, 0.4 if shot["ground"] == "platform" else 0.3) + span / 2
        centre[2] += 0.005
    _ground(shot, centre[2] - span / 2 - 0.005)
    velocity = _aim(shot, centre, lens)
    if shot["launch"] == "explode":
        bpy.ops.mesh.primitive_cube_add(size=span, location=tuple(centre))
        rock = bpy.context.object
        rock.name = "Rock"
        fragments = api.fracture(
            rock, method=shot["cells"], count=shot["count"], grid=n, progress=False
        )
        speed = float(np.linalg.norm(velocity))
        heading = velocity / speed
        api.explode(
            fragments, scene=scene, center=tuple(centre - heading * 1.5 * span), speed=speed,
            falloff=0.5, up_bias=0.0, randomness=0.1, spin=3.0, start_frame=1,
            frame_end=FRAME_END,
        )  # fmt: skip
        debris, first_index = list(fragments), 2
    else:
        debris = parts.add_cubes(n=n, size=shot["piece"], center=tuple(centre))
        parts.make_active(debris)
        if shot["launch"] == "handoff":
            parts.hand_off(debris, tuple(velocity), frame=LAUNCH_FRAME)
        else:  # the artist's field behind the debris, pushing it at the lens
            behind = centre - 0.9 * velocity / np.linalg.norm(velocity)
            parts.add_keyed_field(tuple(behind), shot["strength"], frames=(2, LAUNCH_FRAME))
        first_index = LAUNCH_FRAME
    camera = parts.add_camera(
        tuple(lens), ortho_scale=shot["ortho_scale"], clip_start=shot["clip_start"],
        lens=shot["lens"],
    )  # fmt: skip
    if shot["dolly"]:
        parts.dolly(camera, (0.0, shot["dolly"], 0.0))
    camera.rotation_euler[1] = math.radians(shot.get("roll", 0.0))
    if shot.get("pan"):  # turning about Z from frame 1 to the last, linearly
        camera.keyframe_insert("rotation_euler", frame=1)
        camera.rotation_euler[2] += math.radians(shot["pan"])
        camera.keyframe_insert("rotation_euler", frame=FRAME_END)
        camera.rotation_euler[2] -= math.radians(shot["pan"])
        for fcurve in parts._fcurves(camera):
            for key in fcurve.keyframe_points:
                key.interpolation = "LINEAR"
    if shot["cut_frame"] is not None:  # a second camera, off to the side, cut to later
        other = parts.add_camera(
            (1.6, 0.6, max(shot["height"], 0.5)), name="Camera.Cut", lens=35.0,
            heading_deg=25.0,
        )  # fmt: skip
        parts.add_camera_cut(scene, 1, camera)
        parts.add_camera_cut(scene, shot["cut_frame"], other)
        scene.camera = camera
    if shot["launch"] != "explode":  # (Explode sets the cache's range itself)
        parts.setup_scene()
    api.bake(scene, progress=False)
    return scene, debris, first_index
