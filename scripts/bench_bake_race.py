"""Blender's build race: bodies keyed to move over the cache's first step bake differently.

    .venv/bin/python scripts/bench_bake_race.py [--bakes 12] [--cubes 4]

Blender builds the rigid body simulation while it evaluates the frame after the cache start,
and its dependency graph orders that build after nothing but the time (and force fields):
the bodies' own keys are evaluated at the same time on other threads. A body keyed to move
over that first step is built where it stood at the first frame or already at the second,
and which one changes from bake to bake. This script makes an artist's hand-off (cubes
animated, then dynamic, over a floor) twice: once animated up to frame 2 (moving from the
cache start, frame 1, to frame 2), once up to frame 3 (still over the first step), bakes each
``--bakes`` times (every bake a true simulation) and counts the different shots. Writes
out/bench/bake_race.json. Not part of the test suite (the outcome is a race).
"""

import argparse
import hashlib
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FPS = 24
VELOCITY = (0.0, -6.0, 1.6)  # m/s over the last animated step


def hand_off_shot(last_animated, cubes_per_side, frame_end=24):
    """Floor, n^3 cubes animated (kinematic) through ``last_animated`` and dynamic after."""
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, frame_end
    scene.render.fps = FPS
    bpy.ops.mesh.primitive_plane_add(size=30.0)
    bpy.ops.rigidbody.object_add(type="PASSIVE")
    cubes = []
    side = 0.15
    for i in range(cubes_per_side**3):
        x, y, z = i % cubes_per_side, i // cubes_per_side % cubes_per_side, i // cubes_per_side**2
        location = (x * (side + 0.01), 3.0 + y * (side + 0.01), 1.0 + z * (side + 0.01))
        bpy.ops.mesh.primitive_cube_add(size=side, location=location)
        bpy.ops.rigidbody.object_add(type="ACTIVE")
        cube = bpy.context.object
        cube.rigid_body.kinematic = True
        cube.keyframe_insert("rigid_body.kinematic", frame=last_animated)
        cube.rigid_body.kinematic = False
        cube.keyframe_insert("rigid_body.kinematic", frame=last_animated + 1)
        cube.keyframe_insert("location", frame=last_animated - 1)
        cube.location = [c + v / FPS for c, v in zip(location, VELOCITY, strict=True)]
        cube.keyframe_insert("location", frame=last_animated)
        cube.location = location
        cubes.append(cube)
    cache = scene.rigidbody_world.point_cache
    cache.frame_start, cache.frame_end = 1, frame_end
    return scene, cubes


def bake_shots(scene, cubes, bakes):
    """How many different shots ``bakes`` true simulations gave, and the spread (m)."""
    import numpy as np

    from camdodge_addon.blender import world

    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    shots, first, spread = set(), None, 0.0
    for _ in range(bakes):
        world.bake(scene, progress=False)
        positions = world.read_transforms(cubes, frames, scene=scene)[0]
        shots.add(hashlib.sha1(positions.tobytes()).hexdigest())
        first = positions if first is None else first
        spread = max(spread, float(np.abs(positions - first).max()))
    return len(shots), spread


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bakes", type=int, default=12)
    parser.add_argument("--cubes", type=int, default=4, help="cubes per side (4: 64)")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    import bpy  # noqa: F401  (first: it brings mathutils)

    import camdodge_addon
    from camdodge_addon.blender.bodies import moving_at_cache_start

    camdodge_addon.register()
    rows = []
    for last_animated in (2, 3):
        scene, cubes = hand_off_shot(last_animated, args.cubes)
        named = len(moving_at_cache_start(scene))
        shots, spread = bake_shots(scene, cubes, args.bakes)
        rows.append({
            "animated_through": last_animated, "cubes": len(cubes), "bakes": args.bakes,
            "different_shots": shots, "spread_m": spread, "named_by_camdodge": named,
        })  # fmt: skip
        print(
            f"animated through frame {last_animated}: {args.bakes} bakes gave {shots} "
            f"different shot(s), up to {spread:.3g} m apart; CamDodge names {named} bodies"
        )
    out = ROOT / "out" / "bench"
    out.mkdir(parents=True, exist_ok=True)
    (out / "bake_race.json").write_text(json.dumps(rows, indent=2))
    camdodge_addon.unregister()
    return 0


if __name__ == "__main__":
    sys.exit(main())
