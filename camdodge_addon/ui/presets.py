"""Presets for the dodge settings: Gentle, Default and Safety First ship with the add-on (in
``presets/dodge/``), and the artist's own are saved with Blender's Add Preset (in Blender's
user presets, ``camdodge/dodge``); the Camera Dodge panel's header lists both."""

from pathlib import Path

import bpy
from bl_operators.presets import AddPresetBase

from ..settings import DodgeOptions

SUBDIR = "camdodge/dodge"
SHIPPED = Path(__file__).resolve().parent.parent / "presets" / "dodge"


def shipped_presets():
    """{name shown: path} of the presets that come with the add-on."""
    return {bpy.path.display_name(p.name): p for p in sorted(SHIPPED.glob("*.py"))}


class CAMDODGE_MT_dodge_presets(bpy.types.Menu):
    bl_label = "Dodge Presets"
    preset_subdir = SUBDIR
    preset_operator = "script.execute_preset"

    def draw(self, _context):
        self.path_menu(
            [str(SHIPPED), *bpy.utils.preset_paths(SUBDIR)],
            self.preset_operator,
            props_default={"menu_idname": self.bl_idname},
            filter_ext=lambda ext: ext.lower() == ".py",
            add_operator="camdodge.dodge_preset_add",
        )


class CAMDODGE_OT_dodge_preset_add(AddPresetBase, bpy.types.Operator):
    """Save the dodge settings as a preset, or remove one"""

    bl_idname = "camdodge.dodge_preset_add"
    bl_label = "Add Dodge Preset"
    preset_menu = "CAMDODGE_MT_dodge_presets"
    preset_subdir = SUBDIR
    preset_defines = ["dodge = bpy.context.scene.camdodge.dodge"]
    preset_values = [
        f"dodge.{name}" for name in DodgeOptions.names(panel_only=True) if name != "selected_only"
    ]


classes = (CAMDODGE_MT_dodge_presets, CAMDODGE_OT_dodge_preset_add)

register, unregister = bpy.utils.register_classes_factory(classes)
