"""The CamDodge tab in the 3D View sidebar, sections in workflow order."""

import textwrap

import bpy

from .. import session
from ..stages.fracture import is_solid_type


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
        if not is_solid_type(obj):
            layout.label(text="Select a mesh to destroy", icon="INFO")


def _form(layout):
    """Labels left, fields right, no keyframe dots: how Blender's own property panels look."""
    layout.use_property_split = True
    layout.use_property_decorate = False
    return layout


class AdvancedPanel(CamDodgePanel):
    """A stage's other settings, closed until the artist opens it."""

    bl_label = "Advanced"
    bl_options = {"DEFAULT_CLOSED"}


class CAMDODGE_PT_fracture(CamDodgePanel, bpy.types.Panel):
    bl_label = "Fracture"
    bl_parent_id = "CAMDODGE_PT_main"

    def draw(self, context):
        settings = context.scene.camdodge.fracture
        layout = _form(self.layout)
        for name in ("method", "count", "seed"):
            layout.prop(settings, name)
        row = layout.row(align=True)
        row.operator("camdodge.fracture", icon="MOD_EXPLODE")
        row.operator("camdodge.restore_source", text="", icon="LOOP_BACK")


class CAMDODGE_PT_fracture_advanced(AdvancedPanel, bpy.types.Panel):
    bl_parent_id = "CAMDODGE_PT_fracture"

    def draw(self, context):
        settings = context.scene.camdodge.fracture
        layout = _form(self.layout)
        if settings.method == "VORONOI":
            layout.prop(settings, "cluster")
        layout.prop(settings, "noise")
        layout.prop(settings, "density")


class CAMDODGE_PT_explosion(CamDodgePanel, bpy.types.Panel):
    bl_label = "Explosion"
    bl_parent_id = "CAMDODGE_PT_main"

    def draw(self, context):
        settings = context.scene.camdodge.explosion
        layout = _form(self.layout)
        for name in ("speed", "start_frame", "up_bias"):
            layout.prop(settings, name)
        row = layout.row(align=True)
        row.operator("camdodge.explode", icon="FORCE_FORCE")
        row.operator("camdodge.bake", icon="REC")


class CAMDODGE_PT_explosion_advanced(AdvancedPanel, bpy.types.Panel):
    bl_parent_id = "CAMDODGE_PT_explosion"

    def draw(self, context):
        settings = context.scene.camdodge.explosion
        layout = _form(self.layout)
        for name in ("use_cursor_center", "falloff", "randomness", "spin", "method"):
            layout.prop(settings, name)
        for name in ("collision_shape", "add_ground", "ground_z"):
            layout.prop(settings, name)
        col = layout.column(align=True)
        col.prop(settings, "substeps")
        col.prop(settings, "iterations")


class CAMDODGE_PT_dodge(CamDodgePanel, bpy.types.Panel):
    bl_label = "Camera Dodge"
    bl_parent_id = "CAMDODGE_PT_main"

    def draw_header_preset(self, _context):
        self.layout.menu("CAMDODGE_MT_dodge_presets", text="Presets")

    def draw(self, context):
        settings = context.scene.camdodge.dodge
        layout = _form(self.layout)
        for name in DODGE_MAIN:
            layout.prop(settings, name)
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
        first = play_from_frame(context.scene)
        if first is not None:
            layout.label(text=f"Play from frame {first}", icon="INFO")


#: The dodge settings an artist changes; the others are under Advanced.
DODGE_MAIN = ("safety_radius", "camera_speed", "k", "escape")


class CAMDODGE_PT_dodge_advanced(AdvancedPanel, bpy.types.Panel):
    bl_parent_id = "CAMDODGE_PT_dodge"

    def draw(self, context):
        settings = context.scene.camdodge.dodge
        layout = _form(self.layout)
        for name in ("mode", "selected_only", "paper_bookkeeping"):
            layout.prop(settings, name)
        col = layout.column(align=True)
        col.prop(settings, "cap")
        col.prop(settings, "cap_mode")
        col.prop(settings, "cap_policy")
        for name in ("scale_by_mass", "use_impact_point"):
            layout.prop(settings, name)
        layout.prop(settings, "edge_weights", text="Right/Left/Top/Bottom")
        mix = layout.column()
        mix.active = settings.escape == "LEAST_PUSH"  # the exit mix is the least push's
        mix.prop(settings, "exit_shares", text="Exit Shares R/L/T/B")
        for name in ("danger_from", "actuator", "verify"):
            layout.prop(settings, name)


def play_from_frame(scene):
    """Live mode on a cache that starts before the scene (an artist's shot; Explode starts the
    scene with its cache): the frame to play from, since Bullet builds an unbaked world only
    when the timeline passes the cache's first frame and Play loops to the scene's. Else None.
    """
    world = scene.rigidbody_world
    if not scene.camdodge.dodge.live or world is None:
        return None
    start = world.point_cache.frame_start
    return start if start < scene.frame_start else None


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
        rows += (
            ("Exits right/left/top/bottom", " / ".join(str(n) for n in results.exits)),
            ("Could not avoid", f"{results.unavoided}"),
        )
        for label, value in rows:
            grid.label(text=label)
            grid.label(text=value)
        if results.unavoided_why:
            # The reasons, one per line (the sentence is too long for the sidebar).
            box = layout.box()
            head, _, reasons = results.unavoided_why.partition(": ")
            for line in (head, *reasons.split("; ")):
                box.label(text=line, icon="ERROR" if line is head else "DOT")
        if results.warnings:  # every warning in full, wrapped for the sidebar
            box = layout.box()
            for warning in results.warnings.splitlines():
                for k, line in enumerate(textwrap.wrap(warning, 44)):
                    box.label(text=line, icon="ERROR" if k == 0 else "BLANK1")
        row = layout.row(align=True)  # see and pick out what the dodge did
        row.operator("camdodge.toggle_overlay", icon="OVERLAY")
        for which, label in (("THREATENED", "Threatened"), ("STEERED", "Steered")):
            row.operator("camdodge.select_fragments", text=label).which = which
        if results.unavoided:
            box = layout.box() if not results.unavoided_why else layout
            box.operator(
                "camdodge.select_fragments", text="Select Unavoided", icon="RESTRICT_SELECT_OFF"
            ).which = "UNAVOIDED"
        row = layout.row(align=True)  # hand the camera-safe shot on
        row.operator("camdodge.export", icon="EXPORT")
        row.operator("camdodge.bake_to_keyframes", icon="KEYINGSET")


def _before(count):
    return "not measured" if count < 0 else f"{count}"


classes = (
    CAMDODGE_PT_main,
    CAMDODGE_PT_fracture,
    CAMDODGE_PT_fracture_advanced,
    CAMDODGE_PT_explosion,
    CAMDODGE_PT_explosion_advanced,
    CAMDODGE_PT_dodge,
    CAMDODGE_PT_dodge_advanced,
    CAMDODGE_PT_results,
)

register, unregister = bpy.utils.register_classes_factory(classes)
