"""Operators of the explosion step: Explode (set up the blast) and Bake (fill the cache)."""

import bpy

from .common import run_reported


def _fragments(context):
    """Selected CamDodge fragments, or else all fragments in the scene."""
    selected = [o for o in context.selected_objects if o.camdodge.role == "FRAGMENT"]
    if selected:
        return selected
    return [o for o in context.scene.objects if o.camdodge.role == "FRAGMENT"]


def explode_report(result):
    """The one line Explode reports (and the command line prints)."""
    text = f"Exploded {len(result.fragments)} fragments at frame {result.start_frame}"
    if result.scene_start_was is not None:
        text += (
            f"; the scene now starts at frame {result.frame_start} (was {result.scene_start_was}),"
            " the cache's first frame, where Bullet builds the simulation: Play from there or "
            "from the blast, or put the blast a frame later to keep your range"
        )
    return text


class CAMDODGE_OT_explode(bpy.types.Operator):
    """Turn the fragments into a rigid-body explosion with exact launch velocities"""

    bl_idname = "camdodge.explode"
    bl_label = "Explode"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if context.scene is None or not _fragments(context):
            cls.poll_message_set("No fragments in the scene: fracture an object first")
            return False
        return True

    def execute(self, context):
        from ...stages.explode import explode
        from ...stages.pipeline import panel_settings

        scene = context.scene
        settings = panel_settings(scene)["explosion"]
        status, result = run_reported(self, explode, _fragments(context), scene=scene, **settings)
        if result is not None:
            self.report({"INFO"}, explode_report(result))
        return status


class CAMDODGE_OT_bake(bpy.types.Operator):
    """Bake the rigid body simulation (Esc cancels in the UI; frames are saved in the file)"""

    bl_idname = "camdodge.bake"
    bl_label = "Bake Explosion"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        world = context.scene.rigidbody_world if context.scene else None
        if world is None:
            cls.poll_message_set("No rigid body world: run Explode first")
            return False
        if not world.enabled:
            cls.poll_message_set("The rigid body world is disabled")
            return False
        return True

    def invoke(self, context, event):
        if bpy.app.background:
            return self.execute(context)
        from ...blender import world

        # Blender's own bake job: progress bar in the status bar, cancellable with Esc.
        status, cache = run_reported(self, world.prepare_bake, context.scene)
        if cache is None:
            return status
        with context.temp_override(point_cache=cache):
            return bpy.ops.ptcache.bake("INVOKE_DEFAULT", bake=True)

    def execute(self, context):
        from ...blender import world

        status, result = run_reported(self, world.bake, context.scene)
        if result is not None:
            self.report({"INFO"}, f"Baked {result.frames} frames in {result.seconds:.1f} s")
        return status


class CAMDODGE_OT_free_bake(bpy.types.Operator):
    """Free the baked rigid body simulation so it can be changed and baked again"""

    bl_idname = "camdodge.free_bake"
    bl_label = "Free Bake"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        world = context.scene.rigidbody_world if context.scene else None
        if world is None or not world.point_cache.is_baked:
            cls.poll_message_set("Nothing is baked")
            return False
        return True

    def execute(self, context):
        from ...blender import world

        world.free_bake(context.scene)
        return {"FINISHED"}


classes = (CAMDODGE_OT_explode, CAMDODGE_OT_bake, CAMDODGE_OT_free_bake)

register, unregister = bpy.utils.register_classes_factory(classes)
