"""Build the installable extension zip with Blender's own extension tool.

    python scripts/build_extension.py [--output-dir dist]

The manifest lives at the repository top and the code in ``camdodge_addon/``; Blender wants
them side by side, so both are staged in a temporary folder, validated with
``blender_ext.py validate`` and packed with ``blender_ext.py build`` from the installed bpy
wheel. Prints the path of ``dist/camdodge-<version>.zip``.
"""

import argparse
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "camdodge_addon"
MANIFEST = ROOT / "blender_manifest.toml"


def blender_ext_tool():
    """Path of ``blender_ext.py`` inside the installed bpy wheel (imported without loading bpy)."""
    import importlib.util

    spec = importlib.util.find_spec("bpy")
    if spec is None or spec.origin is None:
        raise SystemExit("build_extension: the bpy wheel is not installed (run make setup)")
    bpy_dir = Path(spec.origin).parent
    found = sorted(bpy_dir.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not found:
        raise SystemExit(f"build_extension: blender_ext.py not found under {bpy_dir}")
    return found[-1]


def build(output_dir):
    manifest = tomllib.loads(MANIFEST.read_text())
    output_dir = Path(output_dir).resolve()
    output_dir.mkdir(parents=True, exist_ok=True)
    zip_path = output_dir / f"{manifest['id']}-{manifest['version']}.zip"
    tool = blender_ext_tool()
    with tempfile.TemporaryDirectory(prefix="camdodge-build-") as tmp:
        stage = Path(tmp) / manifest["id"]
        shutil.copytree(PACKAGE, stage, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        shutil.copy2(MANIFEST, stage / "blender_manifest.toml")
        for command in (
            [sys.executable, str(tool), "validate", str(stage)],
            [
                sys.executable,
                str(tool),
                "build",
                "--source-dir",
                str(stage),
                "--output-filepath",
                str(zip_path),
            ],
        ):
            run = subprocess.run(command, capture_output=True, text=True)
            if run.returncode != 0:
                raise SystemExit(f"build_extension: {command[2]} failed:\n{run.stdout}{run.stderr}")
    return zip_path


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output-dir", default=str(ROOT / "dist"))
    args = parser.parse_args(argv)
    print(build(args.output_dir))


if __name__ == "__main__":
    main()
