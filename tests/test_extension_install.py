"""The shipped artifact: build the zip, install it with Blender's own installer, enable,
disable, and check that everything it registered comes and goes.

Runs Blender in a subprocess with a throwaway user folder, so the installed copy (module
``bl_ext.<repo>.camdodge``) never meets the copy the other tests register from source.
"""

import json
import os
import subprocess
import sys
import textwrap
import zipfile

import pytest
from conftest import ROOT

PROBE = textwrap.dedent(
    """
    import json, sys, bpy, addon_utils
    zip_path, repo_dir = sys.argv[1], sys.argv[2]
    bpy.ops.preferences.extension_repo_add(
        name="camdodge_test", type="LOCAL", custom_directory=repo_dir, use_custom_directory=True)
    repo = next(r for r in bpy.context.preferences.extensions.repos if r.name == "camdodge_test")
    result = bpy.ops.extensions.package_install_files(
        filepath=zip_path, repo=repo.module, enable_on_install=True)
    module = f"bl_ext.{repo.module}.camdodge"

    def snapshot():
        ops = sorted(name for name in dir(bpy.ops.camdodge))
        types = sorted(name for name in dir(bpy.types) if name.startswith("CAMDODGE_"))
        return {
            "enabled": module in {a.module for a in bpy.context.preferences.addons},
            "scene_settings": hasattr(bpy.types.Scene, "camdodge"),
            "object_settings": hasattr(bpy.types.Object, "camdodge"),
            "operators": ops,
            "types": types,
            "handlers": sorted(
                f"{name}:{h.__name__}" for name in ("frame_change_pre", "frame_change_post",
                                                     "load_post", "depsgraph_update_post")
                for h in getattr(bpy.app.handlers, name)
                if getattr(h, "__module__", "").startswith(module)),
        }

    states = {"install": list(result), "enabled": snapshot()}
    for round_ in (1, 2):
        addon_utils.disable(module, default_set=True, handle_error=None)
        states[f"disabled{round_}"] = snapshot()
        addon_utils.enable(module, default_set=True, handle_error=None)
        states[f"enabled{round_}"] = snapshot()
    addon_utils.disable(module, default_set=True, handle_error=None)
    states["final"] = snapshot()
    print("STATES" + json.dumps(states))
    """
)


@pytest.fixture(scope="module")
def built_zip(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    run = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "build_extension.py"), "--output-dir", str(out)],
        capture_output=True,
        text=True,
        check=True,
    )
    return run.stdout.strip().splitlines()[-1]


def test_zip_holds_manifest_beside_package(built_zip):
    with zipfile.ZipFile(built_zip) as archive:
        names = set(archive.namelist())
    assert {"blender_manifest.toml", "__init__.py", "core/__init__.py"} <= names
    assert not any("__pycache__" in name for name in names)


def test_install_enable_disable_twice(built_zip, tmp_path):
    repo_dir = tmp_path / "repo"
    repo_dir.mkdir()
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    probe = tmp_path / "probe.py"
    probe.write_text(PROBE)
    run = subprocess.run(
        [sys.executable, str(probe), built_zip, str(repo_dir)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    assert "Traceback" not in run.stderr, run.stderr
    line = next(x for x in run.stdout.splitlines() if x.startswith("STATES"))
    states = json.loads(line[len("STATES") :])

    assert states["install"] == ["FINISHED"]
    assert (repo_dir / "camdodge" / "blender_manifest.toml").is_file()
    enabled = states["enabled"]
    assert enabled["enabled"] and enabled["scene_settings"] and enabled["object_settings"]
    assert {"fracture", "explode", "dodge"} <= set(enabled["operators"])
    assert "CAMDODGE_PT_main" in enabled["types"]
    for round_ in (1, 2):
        off = states[f"disabled{round_}"]
        assert not off["enabled"]
        assert not off["scene_settings"] and not off["object_settings"]
        assert off["types"] == [] and off["handlers"] == []
        assert states[f"enabled{round_}"] == enabled
    assert states["final"]["types"] == [] and not states["final"]["scene_settings"]
