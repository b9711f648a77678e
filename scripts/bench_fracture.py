"""Time fracture() of the default 2 m cube, object creation included.

    .venv/bin/python scripts/bench_fracture.py [--repeat 3]

Each case runs in a fresh empty file (so no earlier set has to be removed first) and the
best and median of the repeats are printed; the machine is shared, so the best is the
figure to compare with the targets (512 Voronoi <= 1.5 s, 4096 Voronoi <= 15 s).
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import bpy

import camdodge_addon
from camdodge_addon import api

CASES = (
    ("VORONOI", {"count": 512}),
    ("VORONOI", {"count": 4096}),
    ("GRID", {"grid": 8}),
    ("VORONOI", {"count": 512, "cluster": 1.0}),
)


def run_case(method, kwargs):
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.mesh.primitive_cube_add(size=2.0)
    cube = bpy.context.active_object
    start = time.perf_counter()
    fragments = api.fracture(cube, method=method, seed=1, progress=False, **kwargs)
    seconds = time.perf_counter() - start
    volume = sum(o.camdodge.volume for o in fragments)
    return seconds, len(fragments), volume


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    camdodge_addon.register()
    print(f"Blender {bpy.app.version_string}, fracture of the default cube (2 m, 8 m^3)")
    for method, kwargs in CASES:
        times = []
        for _ in range(args.repeat):
            seconds, count, volume = run_case(method, kwargs)
            times.append(seconds)
        label = f"{method} " + ", ".join(f"{k}={v}" for k, v in kwargs.items())
        print(
            f"{label:34s} {count:5d} fragments  best {min(times):6.2f} s  "
            f"median {statistics.median(times):6.2f} s  volume {volume:.6f} m^3"
        )
    camdodge_addon.unregister()


if __name__ == "__main__":
    main()
