"""MOTORS against FIELDS: the steered pass with each actuator on the same shots.

    .venv/bin/python scripts/bench_actuators.py [--shots paper orbit] [--frames 72]

Shots: the paper's cube as 512 GRID boxes (scenes/paper_cube.py) and the Voronoi stone ball
(scenes/orbit_ico.py, 125 cells, orbiting camera). Per shot: a true plain bake (its seconds,
hits and near-clip intrusions), then for each actuator a dodge with the verifying
re-simulation: the steered pass's seconds against the plain bake, hits and clip intrusions
after, effort (total added velocity, from the keys; for fields with the spill onto
neighbours) and fragments touched, the re-simulation's largest deviation, and the helper
objects the dodge leaves in the file. Every bake is a true simulation (blender/world.bake).
Writes out/bench/actuators.json. Timings are wall clock on a shared machine: noisy.
"""

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "scenes")]

import bpy
import numpy as np
import orbit_ico
import paper_cube

import camdodge_addon
from camdodge_addon import api
from camdodge_addon.blender import fields, motors, world
from camdodge_addon.blender.shot import Shot

SHOTS = {"paper": paper_cube, "orbit": orbit_ico}


def _build(module, frames):
    bpy.ops.wm.read_homefile(use_empty=True)
    source = module.build(bpy.context)
    scene = bpy.context.scene
    scene.frame_end = frames
    fragments = api.fracture(source, progress=False, **module.SHOT["fracture"])
    api.explode(fragments, scene=scene, frame_end=frames, **module.SHOT["explosion"])
    return scene, list(fragments)


def _field_split(scene):
    """(own push, spill onto others) in m/s of total |dv|, from the keys and the trajectories."""
    shot = Shot.open(scene)
    bank = fields.FieldBank.find(scene)
    positions = world.read_transforms(shot.fragments, shot.frames, scene=scene)[0]
    delta_v = fields.spill_delta_v(
        scene, bank, shot.fragments, shot.frames, positions, shot.masses, shot.substeps
    )
    magnitude = np.linalg.norm(delta_v, axis=2)
    own = np.isin([f.name for f in shot.fragments], [f.name for f in bank.fragments])
    asked = sum(
        np.linalg.norm(bank.keyed_forces(float(f)), axis=1) / shot.masses[own] / shot.fps
        for f in shot.frames[1:]
    ).sum()
    return {
        "own_dv": float(magnitude[:, own].sum()),
        "spill_dv": float(magnitude[:, ~own].sum()),
        "asked_dv": float(asked),
        "spill_touched": int((magnitude[:, ~own] > 0).any(axis=0).sum()),
    }


def run(name, frames):
    module = SHOTS[name]
    scene, fragments = _build(module, frames)
    dodge_settings = module.SHOT["dodge"]
    began = time.perf_counter()
    api.bake(scene, progress=False)
    plain_seconds = time.perf_counter() - began
    plain = api.evaluate(scene, **dodge_settings)
    report = {
        "shot": name,
        "fragments": len(fragments),
        "frames": frames,
        "plain_bake_seconds": plain_seconds,
        "plain": {"hits": plain["hits"], "clip_intrusions": plain["clip_intrusions"]},
        "objects_before": len(bpy.data.objects),
    }
    for actuator in ("MOTORS", "FIELDS"):
        result = api.dodge(scene, progress=False, verify=True, actuator=actuator, **dodge_settings)
        measured = api.evaluate(scene, **dodge_settings)
        entry = {
            "steered_pass_seconds": result.control_seconds,
            "steered_pass_vs_plain_bake": result.control_seconds / plain_seconds,
            "verify_seconds": result.verify_seconds,
            "actuated": result.actuated,
            "reruns": result.reruns,
            "hits": measured["hits"],
            "clip_intrusions": measured["clip_intrusions"],
            "effort_dv": measured["effort_dv"],
            "touched": measured["touched"],
            "rebake_max_deviation_m": result.rebake_max_deviation_m,
            "helper_objects": len(motors.actuator_objects(scene)),
            "warnings": result.warnings,
        }
        if actuator == "FIELDS":
            entry.update(_field_split(scene))
        report[actuator] = entry
        api.clear_dodge(scene, progress=False)
        entry["objects_after_clear"] = len(bpy.data.objects)
        print(name, actuator, json.dumps(entry), flush=True)
    return report


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shots", nargs="+", default=list(SHOTS), choices=list(SHOTS))
    parser.add_argument("--frames", type=int, default=72)
    parser.add_argument("--out", default=str(ROOT / "out" / "bench" / "actuators.json"))
    args = parser.parse_args(argv)
    camdodge_addon.register()
    runs = [run(name, args.frames) for name in args.shots]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(runs, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
