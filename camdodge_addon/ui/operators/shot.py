"""The one-click operator: fracture, explode, bake and dodge the selected mesh.

In the UI it runs as a modal operator, step by step on a timer (the fracture in
small batches), with a progress bar and a status line; Esc cancels between steps and undoes
what was done. ``execute`` (scripts,
``blender -b``) runs the same steps in one blocking call.
"""

import bpy

from ...stages.fracture import is_solid_type
from .common import StepModalMixin, run_reported


class CAMDODGE_OT_make_camera_safe(StepModalMixin, bpy.types.Operator):
    """Fracture the selected mesh, explode it, bake, and steer the debris clear of the camera"""

    bl_idname = "camdodge.make_camera_safe"
    bl_label = "Make Camera-Safe"
    bl_options = {"REGISTER", "UNDO"}

    _cancel_message = "Make Camera-Safe cancelled: the scene is as it was"
    _step_budget_s = 0.1  # the fracture's many small steps, a tenth of a second a tick

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        if not is_solid_type(obj) or not obj.select_get():
            cls.poll_message_set("Select the mesh object to destroy")
            return False
        if context.mode != "OBJECT":
            cls.poll_message_set("Switch to Object Mode first")
            return False
        if context.scene.camera is None:
            cls.poll_message_set("The scene needs an active camera to protect")
            return False
        return True

    def execute(self, context):
        from ...stages.pipeline import make_camera_safe

        status, report = run_reported(self, make_camera_safe, context.active_object, context.scene)
        if report is not None:
            self._report_done(report)
        return status

    def _steps(self, context):
        from ...stages.pipeline import camera_safe_steps

        return camera_safe_steps(context.active_object, context.scene), 100  # (percent)

    def _report_done(self, report):
        result = report.dodge
        if result is None:
            self.report({"INFO"}, f"{len(report.fragments)} fragments, baked")
            return
        self.report(
            {"INFO"},
            f"{len(report.fragments)} fragments; camera hits {result.hits_before} -> "
            f"{result.hits_after}, clip intrusions {result.clip_before} -> {result.clip_after}",
        )


classes = (CAMDODGE_OT_make_camera_safe,)

register, unregister = bpy.utils.register_classes_factory(classes)
