"""Bake to Keyframes: CamDodge's bulk writer against Blender's own operator, same baked shot.

    .venv/bin/python scripts/bench_keyframes.py [--grid 16] [--frames 48] [--json FILE]

The paper's cube as GRID**3 fragments, exploded and baked (once for each writer); the cache
is read back by each writer (that read is part of each one's time). Blender's
``rigidbody.bake_to_keyframes`` keys every object frame by frame through the keying system
(it cannot run in background mode: see ``keyed_like_blender``); ``api.bake_to_keyframes``
reads every frame once and sets each F-curve's keys in bulk. Both must give the same
positions (checked at the last frame).
"""

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scenes"))

import bpy
import numpy as np

import camdodge_addon
from camdodge_addon import api


def baked_shot(grid, frames):
    import paper_cube

    bpy.ops.wm.read_homefile(use_empty=True)
    source = paper_cube.build(bpy.context)
    scene = bpy.context.scene
    scene.frame_end = frames
    fragments = api.fracture(source, method="GRID", grid=grid, progress=False)
    api.explode(fragments, scene=scene, frame_end=frames, **paper_cube.SHOT["explosion"])
    api.bake(scene, progress=False)
    return scene, list(fragments)


def keyed_like_blender(scene, fragments):
    """Blender's operator's method: read every frame's matrices, then per frame set each
    object's transform and key it. Its keying call (``anim.keyframe_insert_by_name``) needs
    a window's context and fails in background mode, so ``keyframe_insert`` per object and
    channel stands in for it; its thinning of redundant keys afterwards is left out."""
    frames = range(scene.rigidbody_world.point_cache.frame_start, scene.frame_end + 1)
    matrices = []
    for frame in frames:
        scene.frame_set(frame)
        matrices.append([o.matrix_world.copy() for o in fragments])
    api.free_bake(scene)  # as Blender's operator: the bodies leave the simulation
    scene.rigidbody_world.enabled = False
    for frame, row in zip(frames, matrices, strict=True):
        scene.frame_set(frame)
        for obj, matrix in zip(fragments, row, strict=True):
            obj.location = matrix.to_translation()
            obj.rotation_euler = matrix.to_euler(obj.rotation_mode, obj.rotation_euler)
            obj.keyframe_insert("location", frame=frame)
            obj.keyframe_insert("rotation_euler", frame=frame)


def last_positions(scene, fragments):
    scene.rigidbody_world.enabled = False  # the keys alone
    scene.frame_set(scene.frame_end)
    return np.array([tuple(f.matrix_world.translation) for f in fragments])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=16, help="GRID**3 fragments (16: 4,096)")
    parser.add_argument("--frames", type=int, default=48)
    parser.add_argument("--json", help="write the figures to this file")
    args = parser.parse_args()
    camdodge_addon.register()
    figures = {"blender": bpy.app.version_string, "frames": args.frames}
    scene, fragments = baked_shot(args.grid, args.frames)
    figures["fragments"] = len(fragments)
    began = time.perf_counter()
    api.bake_to_keyframes(scene)
    figures["camdodge_seconds"] = time.perf_counter() - began
    ours = last_positions(scene, fragments)

    scene, fragments = baked_shot(args.grid, args.frames)
    began = time.perf_counter()
    keyed_like_blender(scene, fragments)
    figures["blender_seconds"] = time.perf_counter() - began
    theirs = last_positions(scene, fragments)
    figures["max_difference_m"] = float(np.abs(ours - theirs).max())
    figures["speedup"] = figures["blender_seconds"] / figures["camdodge_seconds"]
    print(
        f"Bake to Keyframes, {figures['fragments']} fragments x {args.frames + 1} frames "
        f"(Blender {figures['blender']}): CamDodge {figures['camdodge_seconds']:.2f} s, "
        f"Blender's per-key method {figures['blender_seconds']:.2f} s ({figures['speedup']:.1f}x); "
        f"positions {figures['max_difference_m']:.1e} m apart"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2))
    camdodge_addon.unregister()


if __name__ == "__main__":
    main()
