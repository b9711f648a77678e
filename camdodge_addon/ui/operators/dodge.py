"""Operators of the camera-dodge step: dodge (step by step in the UI, Esc cancels), clear,
live on/off."""

import bpy

from .common import StepModalMixin, run_reported


def _dodge_poll(cls, context):
    from ...blender.bodies import world_bodies

    scene = context.scene
    if scene.rigidbody_world is None:
        cls.poll_message_set(
            "No rigid body world: run Explode, or make your debris rigid bodies "
            "(Object > Rigid Body > Add Active)"
        )
        return False
    if not world_bodies(scene):
        cls.poll_message_set("The rigid body world has no active (dynamic) bodies to dodge")
        return False
    if scene.camera is None:
        cls.poll_message_set("The scene has no active camera")
        return False
    return True


class CAMDODGE_OT_dodge(StepModalMixin, bpy.types.Operator):
    """Steer fragments flying at the camera out past the nearest frame edge, and bake"""

    bl_idname = "camdodge.dodge"
    bl_label = "Dodge Camera"
    bl_options = {"REGISTER", "UNDO"}

    _cancel_message = "Dodge cancelled: the plain shot is back"

    poll = classmethod(_dodge_poll)

    def execute(self, context):
        from ...stages.dodge import dodge

        status, result = run_reported(self, dodge, context.scene)
        if result is not None:
            self._report_done(result)
        return status

    def _steps(self, context):
        from ...stages.dodge import DODGE_STEPS, dodge_steps

        settings = context.scene.camdodge.dodge
        resimulates = settings.verify or settings.actuator == "FIELDS"  # see dodge_steps
        total = len(DODGE_STEPS) - (0 if resimulates else 1)
        return dodge_steps(context.scene), total

    def _report_done(self, result):
        self.report(
            {"INFO"},
            f"Dodged: hits {_before(result.hits_before)} -> {result.hits_after}, clip "
            f"intrusions {_before(result.clip_before)} -> {result.clip_after}, "
            f"{result.touched} fragment(s) pushed" + _verify_note(result),
        )


def _before(count):
    return "(not measured)" if count is None else count


def _verify_note(result):
    if not result.verify_seconds:
        return ""
    return (
        f"; re-simulated in {result.verify_seconds:.1f} s, largest difference "
        f"{result.rebake_max_deviation_m * 1000:.2f} mm"
    )


class CAMDODGE_OT_clear_dodge(bpy.types.Operator):
    """Remove the dodge's motors and keys and re-bake the plain shot"""

    bl_idname = "camdodge.clear_dodge"
    bl_label = "Clear Dodge"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        from ...stages.dodge import clear_dodge

        status, removed = run_reported(self, clear_dodge, context.scene)
        if status == {"FINISHED"} and not removed:
            self.report({"INFO"}, "Nothing to clear")
        return status


class CAMDODGE_OT_live(bpy.types.Operator):
    """Steer live while the timeline plays (the camera may be moved); again to switch off"""

    bl_idname = "camdodge.live"
    bl_label = "Live Dodge"
    bl_options = {"REGISTER", "UNDO"}

    poll = classmethod(_dodge_poll)

    def execute(self, context):
        from ...stages.live import start_live, stop_live

        scene = context.scene
        if scene.camdodge.dodge.live:
            status, _ = run_reported(self, stop_live, scene)
            self.report({"INFO"}, "Live dodge off")
            return status
        status, _ = run_reported(self, start_live, scene)
        if status == {"FINISHED"}:
            self.report({"INFO"}, "Live dodge on: play the timeline from the start")
        return status


classes = (CAMDODGE_OT_dodge, CAMDODGE_OT_clear_dodge, CAMDODGE_OT_live)

register, unregister = bpy.utils.register_classes_factory(classes)
