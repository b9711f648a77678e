"""Time fracture(): the default cube; spheres, tori and Suzanne against Cell Fracture.

    .venv/bin/python scripts/bench_fracture.py [--repeat 3] [--only cube|sources]
        [--cases torus,Suzanne] [--cell-fracture-max-faces 41000] [--out figures.json]

Cube cases run in a fresh empty file each; the best and median of the repeats are printed
(the machine is shared, so the best is the figure to compare with the targets: 512 Voronoi
<= 1.5 s, 4096 Voronoi <= 15 s).

Source cases (targets of issue 36: a 40,960-face UV sphere into 64 cells <= 1 s, an
80,000-face mesh into 512 cells <= 5 s, a 500,000-face mesh into 512 cells <= 30 s and under
4 GiB, >= 10x Cell Fracture) run each in a child process, so its peak memory is its own.
Cell Fracture (blender-addons ``object_fracture_cell``) is timed in the same child on the
same mesh with 64 seed points (``VERT_OWN``, its own vertices), when its source can be
loaded from a git directory of blender-addons (``--cell-fracture-repo`` or $CELL_FRACTURE_REPO); its
code is read from there at run time, never copied into CamDodge.
"""

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import bpy
import numpy as np

import camdodge_addon
from camdodge_addon import api

CUBE_CASES = (
    ("VORONOI", {"count": 512}),
    ("VORONOI", {"count": 4096}),
    ("GRID", {"grid": 8}),
    ("VORONOI", {"count": 512, "cluster": 1.0}),
)

# (label, kind, size, cells): kind "ico" (subdivisions), "uv" (segments, rings), "torus"
# (major, minor segments; non-convex) or "monkey" (Suzanne subdivided: open, overlapping
# shells; the Subdivision modifier applied so both tools cut the same mesh).
SOURCE_CASES = (
    ("ico sphere, 3 subdivisions", "ico", 3, 64),
    ("ico sphere, 4 subdivisions", "ico", 4, 64),
    ("ico sphere, 5 subdivisions", "ico", 5, 64),
    ("UV sphere 256 x 160", "uv", (256, 160), 64),
    ("ico sphere, 7 subdivisions", "ico", 7, 512),
    ("UV sphere 1000 x 500", "uv", (1000, 500), 512),
    ("torus 48 x 16", "torus", (48, 16), 64),
    ("torus 128 x 48", "torus", (128, 48), 64),
    ("torus 512 x 128", "torus", (512, 128), 64),
    ("torus 1024 x 256", "torus", (1024, 256), 512),
    ("Suzanne", "monkey", 0, 64),
    ("Suzanne, subdivided twice", "monkey", 2, 64),
)
# A git directory of blender-addons (its object_fracture_cell/ is read at run time).
CELL_FRACTURE_REPO = os.environ.get("CELL_FRACTURE_REPO")


def uv_sphere(segments, rings, name="Sphere"):
    """A UV sphere as Blender's primitive makes it, built in bulk (the operator is slow at
    500,000 faces): quads between rings, triangle fans at the poles."""
    theta = np.pi * np.arange(1, rings) / rings
    phi = 2 * np.pi * np.arange(segments) / segments
    ring = np.stack(
        [np.outer(np.sin(theta), np.cos(phi)), np.outer(np.sin(theta), np.sin(phi)),
         np.outer(np.cos(theta), np.ones(segments))], axis=2
    ).reshape(-1, 3)  # fmt: skip
    co = np.vstack([ring, [[0, 0, 1.0], [0, 0, -1.0]]])
    top, bottom = len(ring), len(ring) + 1
    j = np.arange(segments)
    k = (j + 1) % segments
    i = np.arange(rings - 2)[:, None]
    quads = np.stack(
        [i * segments + j, (i + 1) * segments + j, (i + 1) * segments + k, i * segments + k],
        axis=2,
    ).reshape(-1, 4)
    last = (rings - 2) * segments
    caps = np.concatenate(
        [np.stack([np.full(segments, top), j, k], 1),
         np.stack([np.full(segments, bottom), last + k, last + j], 1)]
    )  # fmt: skip
    loops = np.concatenate([caps[:segments].ravel(), quads.ravel(), caps[segments:].ravel()])
    sizes = np.concatenate([np.full(segments, 3), np.full(len(quads), 4), np.full(segments, 3)])
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(co))
    mesh.vertices.foreach_set("co", co.astype(np.float32).ravel())
    mesh.loops.add(len(loops))
    mesh.loops.foreach_set("vertex_index", loops.astype(np.int32))
    mesh.polygons.add(len(sizes))
    mesh.polygons.foreach_set("loop_start", (np.cumsum(sizes) - sizes).astype(np.int32))
    mesh.update(calc_edges=True)
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def make_source(kind, size):
    bpy.ops.wm.read_homefile(use_empty=True)
    if kind == "ico":
        bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=size, radius=1.0)
        return bpy.context.active_object
    if kind == "torus":
        bpy.ops.mesh.primitive_torus_add(major_segments=size[0], minor_segments=size[1])
        return bpy.context.active_object
    if kind == "monkey":
        bpy.ops.mesh.primitive_monkey_add()
        obj = bpy.context.active_object
        if size:
            obj.modifiers.new("Subdivision", "SUBSURF").levels = size
            bpy.ops.object.modifier_apply(modifier="Subdivision")
        return obj
    if size[0] * size[1] <= 50_000:
        bpy.ops.mesh.primitive_uv_sphere_add(segments=size[0], ring_count=size[1], radius=1.0)
        return bpy.context.active_object
    return uv_sphere(*size)


def load_cell_fracture(repo):
    """Import Cell Fracture from the mirror into a temporary folder; None if unavailable."""
    if not repo or not os.path.isdir(repo):
        return None
    folder = tempfile.mkdtemp(prefix="cell_fracture_")
    archive = subprocess.run(
        ["git", f"--git-dir={repo}", "archive", "HEAD", "object_fracture_cell"],
        capture_output=True,
        check=False,
    )
    if archive.returncode != 0:
        return None
    subprocess.run(["tar", "-x", "-C", folder], input=archive.stdout, check=True)
    sys.path.insert(0, folder)
    import object_fracture_cell

    object_fracture_cell.register()
    return object_fracture_cell


def time_cell_fracture(obj, cells):
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    before = set(bpy.data.objects)
    start = time.perf_counter()
    bpy.ops.object.add_fracture_cell_objects(
        source={"VERT_OWN"}, source_limit=cells, source_noise=0.0, use_recenter=True,
        use_remove_original=False, use_debug_redraw=False, collection_name="Cell Fracture",
    )  # fmt: skip
    seconds = time.perf_counter() - start
    made = [o for o in bpy.data.objects if o not in before]
    bpy.data.batch_remove(made)
    return seconds, len(made)


def peak_rss_mib():
    """This process's peak resident memory (VmHWM: ru_maxrss would include the parent's)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def run_source_case(index, repeat, cell_fracture_max_faces, repo):
    label, kind, size, cells = SOURCE_CASES[index]
    camdodge_addon.register()
    times, cpu = [], []
    for _ in range(repeat):
        obj = make_source(kind, size)
        faces = len(obj.data.polygons)
        start, start_cpu = time.perf_counter(), time.process_time()
        fragments = api.fracture(obj, count=cells, seed=1, progress=False)
        times.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
        made = len(fragments)
        volume = sum(o.camdodge.volume for o in fragments)
    result = {
        "case": label, "faces": faces, "cells": cells, "fragments": made,
        "camdodge_best_s": min(times), "camdodge_median_s": statistics.median(times),
        "camdodge_cpu_best_s": min(cpu), "volume": volume,
        "peak_rss_mib": peak_rss_mib(),
    }  # fmt: skip
    if faces <= cell_fracture_max_faces and load_cell_fracture(repo) is not None:
        cf_times = []
        try:
            for _ in range(repeat):
                obj = make_source(kind, size)
                seconds, cf_made = time_cell_fracture(obj, min(cells, 64))
                cf_times.append(seconds)
        except RuntimeError as error:  # Cell Fracture's own error (it fails on some meshes)
            lines = [ln.strip() for ln in str(error).splitlines() if "Error:" in ln]
            result["cell_fracture_error"] = lines[-1] if lines else str(error).strip()[-200:]
            result["cell_fracture_runs_before_error"] = len(cf_times)
        else:
            result["cell_fracture_cells"] = min(cells, 64)
            result["cell_fracture_fragments"] = cf_made
            result["cell_fracture_best_s"] = min(cf_times)
    print("RESULT " + json.dumps(result), flush=True)


def run_cube_case(method, kwargs):
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.mesh.primitive_cube_add(size=2.0)
    cube = bpy.context.active_object
    start = time.perf_counter()
    fragments = api.fracture(cube, method=method, seed=1, progress=False, **kwargs)
    seconds = time.perf_counter() - start
    volume = sum(o.camdodge.volume for o in fragments)
    return seconds, len(fragments), volume


def cube_cases(repeat):
    camdodge_addon.register()
    print(f"Blender {bpy.app.version_string}, fracture of the default cube (2 m, 8 m^3)")
    for method, kwargs in CUBE_CASES:
        times = []
        for _ in range(repeat):
            seconds, count, volume = run_cube_case(method, kwargs)
            times.append(seconds)
        label = f"{method} " + ", ".join(f"{k}={v}" for k, v in kwargs.items())
        print(
            f"{label:34s} {count:5d} fragments  best {min(times):6.2f} s  "
            f"median {statistics.median(times):6.2f} s  volume {volume:.6f} m^3"
        )
    camdodge_addon.unregister()


def source_cases(args):
    print(f"Blender {bpy.app.version_string}, spheres of radius 1, tori, Suzanne (Voronoi, seed 1)")
    results = []
    for index, (label, _, _, _) in enumerate(SOURCE_CASES):
        if args.cases and not any(part in label for part in args.cases.split(",")):
            continue
        command = [sys.executable, __file__, "--child", str(index), "--repeat", str(args.repeat),
                   "--cell-fracture-max-faces", str(args.cell_fracture_max_faces),
                   "--cell-fracture-repo", args.cell_fracture_repo or ""]  # fmt: skip
        child = subprocess.run(command, capture_output=True, text=True, check=False)
        lines = [ln for ln in child.stdout.splitlines() if ln.startswith("RESULT ")]
        if not lines:
            print(f"{label}: failed\n{child.stderr[-2000:]}")
            continue
        r = json.loads(lines[-1][len("RESULT ") :])
        results.append(r)
        line = (
            f"{r['case']:28s} {r['faces']:7d} faces -> {r['fragments']:3d}  "
            f"CamDodge best {r['camdodge_best_s']:6.2f} s (cpu {r['camdodge_cpu_best_s']:.2f})"
            f"  peak {r['peak_rss_mib']:5.0f} MiB"
        )
        if "cell_fracture_best_s" in r:
            line += (
                f"  Cell Fracture ({r['cell_fracture_cells']} cells) "
                f"{r['cell_fracture_best_s']:6.2f} s"
            )
            if r["cells"] == r["cell_fracture_cells"]:
                line += f"  {r['cell_fracture_best_s'] / r['camdodge_best_s']:5.1f}x"
        elif "cell_fracture_error" in r:
            line += f"  Cell Fracture failed: {r['cell_fracture_error']}"
        print(line, flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=1))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--only", choices=("cube", "sources"))
    parser.add_argument("--cell-fracture-max-faces", type=int, default=41_000)
    parser.add_argument(
        "--cell-fracture-repo", default=CELL_FRACTURE_REPO,
        help="a git directory of blender-addons (default: $CELL_FRACTURE_REPO); without it "
        "Cell Fracture is not timed",
    )  # fmt: skip
    parser.add_argument("--out", help="write the source cases' figures as JSON")
    parser.add_argument(
        "--cases",
        help="only the source cases whose label holds one of "
        "these comma-separated words (e.g. torus,Suzanne)",
    )
    parser.add_argument("--child", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        run_source_case(
            args.child, args.repeat, args.cell_fracture_max_faces, args.cell_fracture_repo
        )
        return
    if args.only != "sources":
        cube_cases(args.repeat)
    if args.only != "cube":
        source_cases(args)


if __name__ == "__main__":
    main()
