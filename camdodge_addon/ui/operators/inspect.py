"""Select Fragments: the threatened, steered or unavoided fragments of the last dodge."""

import bpy

from ...stages.marks import SELECTIONS
from .common import run_reported


class CAMDODGE_OT_select_fragments(bpy.types.Operator):
    """Select the fragments the last dodge threatened, steered or could not save (the first
    one active), to isolate or inspect them with Blender's own tools"""

    bl_idname = "camdodge.select_fragments"
    bl_label = "Select Fragments"
    bl_options = {"REGISTER", "UNDO"}

    which: bpy.props.EnumProperty(name="Which", items=SELECTIONS, default="UNAVOIDED")

    @classmethod
    def poll(cls, context):
        if context.scene is None or not context.scene.camdodge.results.valid:
            cls.poll_message_set("Dodge the shot first")
            return False
        return True

    def execute(self, context):
        from ...stages.marks import select_fragments

        status, chosen = run_reported(
            self, select_fragments, context.scene, self.which, context.view_layer
        )
        if chosen is not None:
            self.report({"INFO"}, f"Selected {len(chosen)} {self.which.lower()} fragment(s)")
        return status


classes = (CAMDODGE_OT_select_fragments,)

register, unregister = bpy.utils.register_classes_factory(classes)
