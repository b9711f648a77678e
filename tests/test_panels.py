"""The panel an artist reads: a few settings per stage, the rest under Advanced, every panel
setting drawn once, and the dodge presets that ship with the add-on."""

import bpy
import pytest

from camdodge_addon.settings import DodgeOptions, ExplosionOptions, FractureOptions
from tests.test_operators import draw

STAGES = {
    "fracture": (FractureOptions, ("method", "count", "seed")),
    "explosion": (ExplosionOptions, ("speed", "start_frame", "up_bias")),
    "dodge": (DodgeOptions, ("safety_radius", "camera_speed", "k", "escape")),
}


@pytest.mark.parametrize("stage", STAGES)
def test_each_stage_shows_its_few_settings_and_the_rest_under_advanced(scene, stage):
    options, main = STAGES[stage]
    scene.camdodge.fracture.method = "VORONOI"  # (cluster is drawn for Voronoi only)
    drawn = [n for kind, n in draw(f"CAMDODGE_PT_{stage}") if kind == "prop"]
    advanced = [n for kind, n in draw(f"CAMDODGE_PT_{stage}_advanced") if kind == "prop"]
    assert tuple(drawn) == main
    assert sorted(drawn + advanced) == sorted(set(options.names(panel_only=True)) - {"live"})


def test_every_panel_setting_says_what_it_does(addon):
    for options in (FractureOptions, ExplosionOptions, DodgeOptions):
        for field in options.fields(panel_only=True):
            if "items" in field.metadata:  # each choice has its own text
                assert all(len(item) == 3 and item[2] for item in field.metadata["items"]), (
                    field.name
                )
            else:
                assert len(field.metadata["description"]) >= 10, field.name


def test_the_shipped_presets_load_and_apply(scene):
    from camdodge_addon.ui.presets import shipped_presets

    presets = shipped_presets()
    assert list(presets) == ["Default", "Gentle", "Safety First"]
    settings = scene.camdodge.dodge
    defaults = {f.name: f.default for f in DodgeOptions.fields(panel_only=True)}
    for name, path in presets.items():
        settings.k, settings.safety_radius = 9.0, 2.0  # something else first
        bpy.ops.script.execute_preset(filepath=str(path), menu_idname="CAMDODGE_MT_dodge_presets")
        loaded = DodgeOptions.from_group(settings)  # checked like any other settings
        if name == "Default":
            for key, default in defaults.items():  # (floats come back as float32)
                assert getattr(loaded, key) == pytest.approx(default), key
        else:
            assert loaded.k != 9.0 and loaded.safety_radius != 2.0
    assert (settings.safety_radius, settings.cap, settings.verify) == (0.5, 120.0, True)
    assert ("prop", "k") in draw("CAMDODGE_PT_dodge")


def test_a_preset_of_ones_own_is_saved_and_listed(scene, tmp_path, monkeypatch):
    from camdodge_addon.ui import presets

    monkeypatch.setattr(bpy.utils, "user_resource", lambda *a, path="", **k: str(tmp_path / path))
    (tmp_path / "presets" / presets.SUBDIR).mkdir(parents=True)
    scene.camdodge.dodge.k = 5.5
    assert bpy.ops.camdodge.dodge_preset_add(name="Mine") == {"FINISHED"}
    saved = tmp_path / "presets" / presets.SUBDIR / "Mine.py"
    assert "dodge.k = 5.5" in saved.read_text()
