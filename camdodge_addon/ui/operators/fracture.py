"""Operators of the fracture step: break the active mesh (step by step in the UI, with
progress; Esc cancels and leaves the scene as it was), or bring the source back."""

import bpy

from ...stages.fracture import is_solid_type
from .common import StepModalMixin, run_reported


def _fracture_target(context):
    """The mesh to fracture: the selected active object, or the source of a fragment."""
    obj = context.active_object
    if obj is None or not obj.select_get():
        return None, "Select a mesh object to fracture"
    if obj.camdodge.role == "FRAGMENT" and obj.camdodge.source is not None:
        return obj.camdodge.source, ""  # fracture its source again, with new settings
    if not is_solid_type(obj):
        return None, f"'{obj.name}' is not a mesh, curve, text or metaball"
    if context.mode != "OBJECT":
        return None, "Switch to Object Mode first"
    return obj, ""


class CAMDODGE_OT_fracture(StepModalMixin, bpy.types.Operator):
    """Break the active mesh into rigid fragments (the source is hidden, not deleted).
    With a fragment active, its source is fractured again"""

    bl_idname = "camdodge.fracture"
    bl_label = "Fracture"
    bl_options = {"REGISTER", "UNDO"}

    _cancel_message = "Fracture cancelled: the scene is as it was"
    _step_budget_s = 0.1  # batches of cells, meshes and Booleans: a tenth of a second a tick

    @classmethod
    def poll(cls, context):
        obj, reason = _fracture_target(context)
        if obj is None:
            cls.poll_message_set(reason)
        return obj is not None

    def execute(self, context):
        from ...stages.fracture import fracture

        target, settings = self._arguments(context)
        status, fragments = run_reported(self, fracture, target, **settings)
        if fragments is not None:
            self._report_done(fragments)
        return status

    def _steps(self, context):
        from ...stages.fracture import fracture_steps

        target, settings = self._arguments(context)
        return fracture_steps(target, **settings), 100

    def _arguments(self, context):
        from ...stages.pipeline import panel_settings

        target, _ = _fracture_target(context)
        return target, panel_settings(context.scene)["fracture"]

    def _report_done(self, fragments):
        if not fragments:
            return
        # All fragments selected: Explode works on the selection, so the next button takes
        # the whole set.
        for fragment in fragments:
            fragment.select_set(True)
        bpy.context.view_layer.objects.active = fragments[0]
        self.report({"INFO"}, f"{len(fragments)} fragments")


class CAMDODGE_OT_restore_source(bpy.types.Operator):
    """Delete the fragments of the active source or fragment and show the source again"""

    bl_idname = "camdodge.restore_source"
    bl_label = "Restore Source"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        if obj is None or obj.camdodge.role not in {"SOURCE", "FRAGMENT"}:
            cls.poll_message_set("Make a fragment (or a fractured source) the active object")
            return False
        return True

    def execute(self, context):
        from ...stages.fracture import restore_source

        source = context.active_object
        if source.camdodge.role == "FRAGMENT":
            source = source.camdodge.source
        status, _ = run_reported(self, restore_source, context.active_object)
        if status == {"FINISHED"} and source is not None:
            source.select_set(True)
            context.view_layer.objects.active = source
        return status


classes = (CAMDODGE_OT_fracture, CAMDODGE_OT_restore_source)

register, unregister = bpy.utils.register_classes_factory(classes)
