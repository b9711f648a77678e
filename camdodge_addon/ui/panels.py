"""The CamDodge tab in the 3D View sidebar, sections in workflow order."""

import textwrap

import bpy

from .. import session


class CamDodgePanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "CamDodge"


class CAMDODGE_PT_main(CamDodgePanel, bpy.types.Panel):
    bl_label = "CamDodge"

    def draw(self, context):
        layout = self.layout
        obj = context.active_object
        row = layout.row()
        row.scale_y = 1.4
        row.operator("camdodge.make_camera_safe", icon="OUTLINER_OB_CAMERA")
        if obj is None or obj.type != "MESH":
            layout.label(text="Select a mesh to destroy", icon="INFO")


class CAMDODGE_PT_fracture(CamDodgePanel, bpy.types.Panel):
    bl_label = "Fracture"
    bl_parent_id = "CAMDODGE_PT_main"

    def draw(self, context):
        settings = context.scene.camdodge.fracture
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.prop(settings, "method")
        layout.prop(settings, "count")
        layout.prop(settings, "seed")
        if settings.method == "VORONOI":
            layout.prop(settings, "cluster")
        layout.prop(settings, "noise")
        layout.prop(settings, "density")
        row = layout.row(align=True)
        row.operator("camdodge.fracture", icon="MOD_EXPLODE")
        row.operator("camdodge.restore_source", text="", icon="LOOP_BACK")


class CAMDODGE_PT_explosion(CamDodgePanel, bpy.types.Panel):
    bl_label = "Explosion"
    bl_parent_id = "CAMDODGE_PT_main"

    def draw(self, context):
        settings = context.scene.camdodge.explosion
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.prop(settings, "use_cursor_center")
        layout.prop(settings, "start_frame")
        layout.prop(settings, "speed")
        layout.prop(settings, "falloff")
        layout.prop(settings, "randomness")
        layout.prop(settings, "up_bias")
        layout.prop(settings, "spin")
        layout.prop(settings, "method")
        layout.prop(settings, "collision_shape")
        layout.prop(settings, "add_ground")
        layout.prop(settings, "ground_z")
        col = layout.column(align=True)
        col.prop(settings, "substeps")
        col.prop(settings, "iterations")
        row = layout.row(align=True)
        row.operator("camdodge.explode", icon="FORCE_FORCE")
        row.operator("camdodge.bake", icon="REC")


class CAMDODGE_PT_dodge(CamDodgePanel, bpy.types.Panel):
    bl_label = "Camera Dodge"
    bl_parent_id = "CAMDODGE_PT_main"

    def draw(self, context):
        settings = context.scene.camdodge.dodge
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.prop(settings, "selected_only")
        layout.prop(settings, "mode")
        layout.prop(settings, "k")
        layout.prop(settings, "camera_speed")
        layout.prop(settings, "safety_radius")
        layout.prop(settings, "paper_bookkeeping")
        col = layout.column(align=True)
        col.prop(settings, "cap")
        col.prop(settings, "cap_mode")
        col.prop(settings, "cap_policy")
        layout.prop(settings, "escape")
        layout.prop(settings, "scale_by_mass")
        layout.prop(settings, "use_impact_point")
        layout.prop(settings, "edge_weights", text="Right/Left/Top/Bottom")
        layout.prop(settings, "danger_from")
        layout.prop(settings, "verify")
        row = layout.row(align=True)
        row.operator("camdodge.dodge", icon="CON_CAMERASOLVER")
        row.operator("camdodge.clear_dodge", text="", icon="X")
        live_icon = "PAUSE" if settings.live else "PLAY"
        live_text = "Stop Live Dodge" if settings.live else "Live Dodge"
        layout.operator("camdodge.live", text=live_text, icon=live_icon)
        stopped = session.stopped_reason(context.scene) if settings.live else None
        if stopped is not None:  # it stopped steering by itself (the console has it too)
            box = layout.box()
            box.label(text="Live Dodge stopped steering:", icon="ERROR")
            for line in textwrap.wrap(stopped, 44):
                box.label(text=line)
        world = context.scene.rigidbody_world
        if (
            settings.live
            and world is not None
            and world.point_cache.frame_start < context.scene.frame_start
        ):
            # Bullet simulates an unbaked cache only from its own first frame on.
            layout.label(text=f"Play from frame {world.point_cache.frame_start}", icon="INFO")


class CAMDODGE_PT_results(CamDodgePanel, bpy.types.Panel):
    bl_label = "Results"
    bl_parent_id = "CAMDODGE_PT_main"

    def draw(self, context):
        results = context.scene.camdodge.results
        layout = self.layout
        if not results.valid:
            layout.label(text="Dodge the shot to see results")
            return
        grid = layout.grid_flow(columns=2, even_columns=True)
        rows = (
            ("Fragments", f"{results.fragments}"),
            ("Candidates start/end", f"{results.candidates_start} / {results.candidates_end}"),
            ("Camera hits", f"{_before(results.hits_before)} -> {results.hits_after}"),
            ("Clip intrusions", f"{_before(results.clip_before)} -> {results.clip_after}"),
            ("Fragments pushed", f"{results.touched}"),
            ("Added velocity", f"{results.effort_dv:.2f} m/s"),
        )
        if results.cuts:  # timeline markers' camera cuts, each camera protected while active
            rows += (("Cameras followed", f"{results.cameras} ({results.cuts} cuts)"),)
        if results.rebake_max_deviation_m >= 0:
            rows += (
                ("Re-simulation deviation", f"{results.rebake_max_deviation_m * 1000:.3f} mm"),
            )
        rows += (("Could not avoid", f"{results.unavoided}"),)
        for label, value in rows:
            grid.label(text=label)
            grid.label(text=value)
        if results.unavoided_why:
            # The reasons, one per line (the sentence is too long for the sidebar).
            box = layout.box()
            head, _, reasons = results.unavoided_why.partition(": ")
            for line in (head, *reasons.split("; ")):
                box.label(text=line, icon="ERROR" if line is head else "DOT")


def _before(count):
    return "not measured" if count < 0 else f"{count}"


classes = (
    CAMDODGE_PT_main,
    CAMDODGE_PT_fracture,
    CAMDODGE_PT_explosion,
    CAMDODGE_PT_dodge,
    CAMDODGE_PT_results,
)

register, unregister = bpy.utils.register_classes_factory(classes)
