"""Shared fixtures.

Tests of ``camdodge_addon.core`` need numpy only. Tests that need Blender take the ``scene``
fixture: the add-on registered from the source tree once per session, and a fresh empty
file before each test.
"""

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


@pytest.fixture(scope="session")
def addon():
    """The add-on, registered from the source tree for the whole session."""
    import camdodge_addon

    camdodge_addon.register()
    yield camdodge_addon
    camdodge_addon.unregister()


@pytest.fixture
def scene(addon):
    """An empty scene in a fresh file, with CamDodge registered."""
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    yield scene
