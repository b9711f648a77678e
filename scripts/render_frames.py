"""Render some frames of a saved shot: one chunk of a batch's ``--render --render-chunk N``.

    python scripts/render_frames.py --blend OUT/shot/shot.blend --frames 1:12 --every 1 \\
        --resolution 320x180 --samples 8 --out OUT/shot/frames
    blender -b --python scripts/render_frames.py -- ARGS

The bake travels inside shot.blend, so any worker renders any chunk of it. Writes
OUT/frame_NNNN.png for the frames START, START+EVERY, ... up to END. Exit code 0 on success,
2 with one line on stderr for bad input, 1 (with a traceback) for anything else.
"""

import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import shot  # noqa: E402  (the shot CLI: argument conventions, exit codes)
import shotargs  # noqa: E402
from shotlib import ShotError  # noqa: E402


def build_parser():
    parser = shotargs.CliParser(prog="render_frames.py", description=__doc__.splitlines()[0])
    parser.add_argument("--blend", required=True, help="a shot.blend written by shot.py")
    parser.add_argument("--frames", required=True, help="START:END (END included)")
    parser.add_argument("--every", type=int, default=1, help="render every Nth frame")
    parser.add_argument("--resolution", default="320x180", help="WxH")
    parser.add_argument("--samples", type=int, default=8, help="Cycles samples")
    parser.add_argument("--out", required=True, help="the shot's frames folder")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    return parser


def frames_of(text, every):
    """'START:END' and a step -> the frames START, START+every, ... <= END."""
    try:
        start, end = (int(part) for part in str(text).split(":"))
    except ValueError:
        raise ShotError(f"bad frame range '{text}': use START:END, e.g. 1:12") from None
    if end < start or every < 1:
        raise ShotError(f"bad frame range '{text}' (every {every})")
    return list(range(start, end + 1, every))


def main(argv=None):
    import bpy
    import shotlib

    try:
        args = build_parser().parse_args(shot.script_argv(argv))
        frames = frames_of(args.frames, args.every)
        resolution = shotargs.parse_resolution(args.resolution, shotlib.ShotError)
        if not Path(args.blend).is_file():
            raise ShotError(f"no such .blend file: {args.blend}")
        cd = shotlib.api()  # registers the add-on before the file's settings are read
        bpy.ops.wm.open_mainfile(filepath=str(Path(args.blend).resolve()))
        paths = cd.render(
            bpy.context.scene,
            args.out,
            frames=frames,
            resolution=resolution,
            samples=args.samples,
            progress=not args.quiet,
        )
    except Exception as exc:
        if not shotlib.is_camdodge_error(exc):
            raise
        print(f"render_frames.py: {' '.join(str(exc).split())}", file=sys.stderr, flush=True)
        return 2
    print(f"render_frames: wrote {len(paths)} frame(s) to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    try:
        code = main()
    except Exception:
        import traceback

        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    if shot._inside_blender():
        sys.exit(code)
    os._exit(code)  # the 4.2 wheel can segfault in its exit handlers (see shot.py)
