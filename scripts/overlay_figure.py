"""The overlay's geometry as a picture (the viewport overlay itself cannot draw in background
mode): a top view and the camera's view of a dodged shot at one frame, with the protected
zone, the threatened, steered and unavoided fragments and the steered paths.

    python scripts/overlay_figure.py --blend out/demo/shot.blend --out out/demo/overlay.png
"""

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

COLORS = {"threatened": "#e03030", "steered": "#2aa8e0", "unavoided": "#d000d0"}


def busiest_frame(shown):
    """The frame a steered fragment passes closest to the lens: the swerve (the middle of
    the shot when nothing was steered)."""
    steered = shown.states == "STEERED"
    if not steered.any():
        return int(shown.frames[len(shown.frames) // 2])
    gaps = np.linalg.norm(shown.positions[:, steered] - shown.camera_positions[:, None], axis=2)
    return int(shown.frames[np.argmin(gaps.min(axis=1))])


def overlay_figure(scene, path, frame=None):
    """Draw ``scene``'s overlay (a dodged, baked shot) at ``frame`` into ``path``; returns
    the frame drawn."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from camdodge_addon.blender.camera import camera_model
    from camdodge_addon.core.camera import project_to_frame
    from camdodge_addon.stages.marks import ShotOverlay

    shown = ShotOverlay(scene)
    frame = busiest_frame(shown) if frame is None else frame
    scene.frame_set(frame)
    geometry = shown.at(frame)
    camera = camera_model(scene.camera, scene)
    figure, (top, view) = plt.subplots(1, 2, figsize=(10, 4.4))
    # Top view (world X-Y): paths, fragments now, the protected sphere's horizontal ring.
    for a, b in geometry.paths:
        top.plot((a[0], b[0]), (a[1], b[1]), color=COLORS["steered"], lw=0.6, alpha=0.6)
    ring = geometry.sphere[: len(geometry.sphere) // 3]  # the XY circle
    top.plot(ring[:, 0, 0], ring[:, 0, 1], color="#e0b020", lw=1.5, label="protected zone")
    for name, color in COLORS.items():
        points = getattr(geometry, name)
        if len(points):
            top.scatter(points[:, 0], points[:, 1], s=10, color=color, label=name)
    for name, marker in (("push_starts", "o"), ("push_ends", "x")):
        points = getattr(geometry, name)
        if len(points):
            top.scatter(points[:, 0], points[:, 1], s=14, marker=marker, color="k",
                        facecolors="none" if marker == "o" else None, lw=0.7,
                        label=name.replace("_", " "))  # fmt: skip
    top.set_aspect("equal")
    top.set_title(f"top view, frame {frame}")
    top.legend(fontsize=7, loc="upper left")
    # The camera's view: the same points projected into the frame.
    for name, color in COLORS.items():
        points = getattr(geometry, name)
        if len(points):
            x, y, depth = project_to_frame(points, camera)
            ahead = depth > 0
            view.scatter(x[ahead], y[ahead], s=12, color=color)
    if len(geometry.paths):
        ends = geometry.paths.reshape(-1, 3)
        x, y, depth = project_to_frame(ends, camera)
        x, y, ahead = x.reshape(-1, 2), y.reshape(-1, 2), (depth.reshape(-1, 2) > 0).all(axis=1)
        for xs, ys in zip(x[ahead], y[ahead], strict=True):
            view.plot(xs, ys, color=COLORS["steered"], lw=0.5, alpha=0.5)
    view.add_patch(plt.Rectangle((-1, -1), 2, 2, fill=False, color="k", lw=1.2))
    view.set_xlim(-1.6, 1.6)
    view.set_ylim(-1.6, 1.6)
    view.set_aspect(1.0 / camera.aspect)
    view.set_title("camera view (the frame's edges in black)")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return frame


def main(argv=None):
    import bpy
    import shotlib

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blend", required=True)
    parser.add_argument("--out", required=True)
    parser.add_argument("--frame", type=int)
    args = parser.parse_args(argv)
    shotlib.api()
    bpy.ops.wm.open_mainfile(filepath=str(Path(args.blend).resolve()))
    frame = overlay_figure(bpy.context.scene, args.out, args.frame)
    print(f"overlay_figure: frame {frame} drawn to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT / "scripts"))
    raise SystemExit(main())
