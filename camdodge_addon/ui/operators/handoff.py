"""Operators that hand the camera-safe shot on: Export (Alembic or USD) and Bake to Keyframes."""

import bpy
from bpy_extras.io_utils import ExportHelper

from .common import run_reported


def _baked(cls, context):
    scene = context.scene
    world = scene.rigidbody_world if scene else None
    if world is None or not world.point_cache.is_baked:
        cls.poll_message_set("Bake or dodge the shot first")
        return False
    return True


def _keyframed(context):
    from ...stages.handoff import is_keyframed

    return context.scene is not None and is_keyframed(context.scene)


class CAMDODGE_OT_export(bpy.types.Operator, ExportHelper):
    """Write the camera-safe shot (fragments and camera) as an Alembic or USD cache"""

    bl_idname = "camdodge.export"
    bl_label = "Export Shot"
    bl_options = {"REGISTER"}

    filename_ext = ".abc"
    filter_glob: bpy.props.StringProperty(default="*.abc;*.usd;*.usdc;*.usda", options={"HIDDEN"})
    file_format: bpy.props.EnumProperty(
        name="Format",
        items=(
            (".abc", "Alembic", "An Alembic cache (.abc)"),
            (".usdc", "USD", "A binary USD file (.usdc)"),
            (".usda", "USD (text)", "A text USD file (.usda)"),
        ),
        description="The file format the shot is written in",
    )
    include_camera: bpy.props.BoolProperty(
        name="Camera", default=True, description="Write the scene's camera with the fragments"
    )

    @classmethod
    def poll(cls, context):
        return _keyframed(context) or _baked(cls, context)

    def check(self, context):
        self.filename_ext = self.file_format
        return super().check(context)

    def execute(self, context):
        from ...stages.handoff import export

        status, result = run_reported(
            self, export, context.scene, self.filepath, camera=self.include_camera
        )
        if result is not None:
            self.report(
                {"INFO"},
                f"Wrote {result.objects} objects, frames {result.frame_start}-"
                f"{result.frame_end}, to {result.path} ({result.format})",
            )
        return status


class CAMDODGE_OT_bake_to_keyframes(bpy.types.Operator):
    """Turn the baked, camera-safe shot into keyframes, to play without the rigid body world
    or link into other files (undo brings the simulation back)"""

    bl_idname = "camdodge.bake_to_keyframes"
    bl_label = "Bake to Keyframes"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if _keyframed(context):
            cls.poll_message_set("The shot is keyframes already (undo to get the simulation)")
            return False
        return _baked(cls, context)

    def execute(self, context):
        from ...stages.handoff import bake_to_keyframes

        status, result = run_reported(self, bake_to_keyframes, context.scene)
        if result is not None:
            self.report(
                {"INFO"},
                f"{result.fragments} fragments keyed at frames {result.frame_start}-"
                f"{result.frame_end} in {result.seconds:.1f} s",
            )
        return status


classes = (CAMDODGE_OT_export, CAMDODGE_OT_bake_to_keyframes)

register, unregister = bpy.utils.register_classes_factory(classes)
