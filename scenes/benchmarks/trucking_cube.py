"""A trucking camera: the paper's cube bursts while the camera slides sideways past it.

Not a shipped scene (``scenes/`` lists only the files beside ``paper_cube.py``): the shot of
issue 37's table that had no file, built once to measure both escapes on it (docs/RESULTS.md;
``scripts/shot.py --scene scenes/benchmarks/trucking_cube.py``). The paper's 1 m cube and
blast, 2.6 m in front of a 24 mm lens at 1.5 m height that trucks from 1 m left of the cube
to 1.96 m right of it at 1 m/s, looking straight ahead (down +Y) all along.
"""

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from paper_cube import SHOT as PAPER_SHOT  # noqa: E402
from paper_cube import build as build_paper  # noqa: E402
from paper_cube import linear_keys  # noqa: E402

SHOT = dict(PAPER_SHOT)


def build(context):
    cube = build_paper(context)
    camera = context.scene.camera
    camera.animation_data_clear()
    camera.rotation_euler = (math.pi / 2, 0.0, 0.0)
    seconds = (SHOT["frame_end"] - SHOT["frame_start"]) / SHOT["fps"]
    with linear_keys(context):
        for frame, x in ((SHOT["frame_start"], -1.0), (SHOT["frame_end"], -1.0 + seconds)):
            camera.location = (x, -2.6, 1.5)
            camera.keyframe_insert("location", frame=frame)
    return cube
