"""The one-click operator: fracture, explode, bake and dodge the selected mesh.

In the UI it runs as a modal operator, one step per timer tick, with the progress cursor and
a status line; Esc cancels between steps and undoes what was done. ``execute`` (scripts,
``blender -b``) runs the same steps in one blocking call.
"""

import bpy

from ..errors import CamDodgeError
from .common import StepRunner, run_reported


class CAMDODGE_OT_make_camera_safe(bpy.types.Operator):
    """Fracture the selected mesh, explode it, bake, and steer the debris clear of the camera"""

    bl_idname = "camdodge.make_camera_safe"
    bl_label = "Make Camera-Safe"
    bl_options = {"REGISTER", "UNDO"}

    _runner = None
    _timer = None

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        if obj is None or obj.type != "MESH" or not obj.select_get():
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
        from ..pipeline import make_camera_safe

        status, report = run_reported(self, make_camera_safe, context.active_object, context.scene)
        if report is not None:
            self._report_done(report)
        return status

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        from ..pipeline import STEPS, camera_safe_steps

        wm = context.window_manager
        self._runner = StepRunner(
            camera_safe_steps(context.active_object, context.scene), len(STEPS), wm
        )
        status, label = run_reported(self, self._runner.start)
        if label is None:
            return status
        self._show(context, label)
        self._timer = wm.event_timer_add(0.05, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            self.cancel(context)
            self.report({"WARNING"}, "Make Camera-Safe cancelled: the scene is as it was")
            return {"CANCELLED"}
        if event.type != "TIMER" or event.window_timer != self._timer:
            return {"RUNNING_MODAL"}  # keep other input out while the scene changes
        try:
            finished, value = self._runner.step()
        except CamDodgeError as exc:
            self._cleanup(context)
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        if finished:
            self._cleanup(context)
            for warning in value.warnings:
                self.report({"WARNING"}, warning)
            self._report_done(value)
            return {"FINISHED"}
        self._show(context, value)
        return {"RUNNING_MODAL"}

    def cancel(self, context):
        """Esc, or Blender ending the operator: undo the steps done so far."""
        if self._runner is not None:
            self._runner.cancel()
        self._cleanup(context)

    def _cleanup(self, context):
        self._runner = None
        if self._timer is not None:
            context.window_manager.event_timer_remove(self._timer)
            self._timer = None
        if context.workspace is not None:
            context.workspace.status_text_set(None)

    def _show(self, context, label):
        runner = self._runner
        if context.workspace is not None:
            context.workspace.status_text_set(
                f"CamDodge: {label} (step {runner.done + 1} of {runner.total}), Esc to cancel"
            )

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
