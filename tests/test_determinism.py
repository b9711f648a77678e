"""Determinism: the same inputs and seed give bit-identical fragments and trajectories, in
one session and across processes."""

import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
FRAMES = 24

# Builds the paper shot with Voronoi fragments (random seed points), bakes, dodges, and
# returns every array that must repeat to the bit.
_SHOT = """
def run_shot(seed):
    import sys
    sys.path[:0] = [{root!r}, {root!r} + "/scenes"]
    import bpy
    import numpy as np
    import paper_cube
    from camdodge_addon import api
    from camdodge_addon.stages import dodge
    from camdodge_addon.blender.bodies import shot_fragments
    from camdodge_addon.blender.geometry import bounding_radii
    from camdodge_addon.blender.colliders import shot_gravity
    from camdodge_addon.core import control
    from camdodge_addon.stages.controller import Controller
    from camdodge_addon.stages import live
    from camdodge_addon.blender import world
    from camdodge_addon.blender.camera import camera_track
    from camdodge_addon.settings import DodgeOptions
    from camdodge_addon import session

    bpy.ops.wm.read_homefile(use_empty=True)
    cube = paper_cube.build(bpy.context)
    scene = bpy.context.scene
    scene.frame_end = {frames}
    fragments = api.fracture(cube, method="VORONOI", count=27, seed=seed, progress=False)
    vertices = []
    for obj in fragments:
        co = np.empty(len(obj.data.vertices) * 3, np.float32)
        obj.data.vertices.foreach_get("co", co)
        vertices.append(co + np.repeat(np.array(obj.location, np.float32), len(co) // 3))
    explosion = dict(paper_cube.SHOT["explosion"], seed=seed)
    api.explode(fragments, scene=scene, frame_end={frames}, **explosion)
    api.bake(scene, progress=False)
    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    plain = api.read_transforms(fragments, frames, scene=scene)
    result = api.dodge(scene, progress=False, verify=False, **paper_cube.SHOT["dodge"])
    dodged = api.read_transforms(fragments, frames, scene=scene)
    return {{
        "vertices": np.concatenate(vertices),
        "plain_positions": plain[0],
        "plain_rotations": plain[1],
        "dodged_positions": dodged[0],
        "dodged_rotations": dodged[1],
        "touched": np.array([result.touched, result.hits_before, result.hits_after]),
    }}
""".format(root=str(ROOT), frames=FRAMES)

_PROCESS = (
    _SHOT
    + """
import sys
import numpy as np
import camdodge_addon
camdodge_addon.register()
arrays = run_shot(3)
np.savez(sys.argv[1], **arrays)
import os
os._exit(0)  # bpy 4.2 segfaults at interpreter exit with an add-on still registered
"""
)


def _run_shot(seed):
    namespace = {}
    exec(_SHOT, namespace)  # noqa: S102 (the same code the subprocesses run)
    return namespace["run_shot"](seed)


def _assert_identical(a, b):
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_same_seed_same_shot_twice_in_one_session(scene):
    first = _run_shot(3)
    second = _run_shot(3)
    _assert_identical(first, second)
    assert first["touched"][0] > 0  # the dodge did push, so its trajectories were compared
    assert np.abs(first["dodged_positions"] - first["plain_positions"]).max() > 0.01
    other = _run_shot(4)
    assert other["vertices"].shape != first["vertices"].shape or not np.array_equal(
        other["vertices"], first["vertices"]
    )


def test_same_seed_same_shot_across_processes(scene, tmp_path):
    outputs = [tmp_path / f"shot{i}.npz" for i in range(2)]
    runs = [
        subprocess.Popen(
            [sys.executable, "-c", _PROCESS, str(path)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        for path in outputs
    ]
    for run in runs:
        _, err = run.communicate(timeout=180)
        assert run.returncode == 0, err[-2000:]
    loaded = [dict(np.load(path)) for path in outputs]
    _assert_identical(loaded[0], loaded[1])
    _assert_identical(loaded[0], _run_shot(3))  # and equal to this process's run
