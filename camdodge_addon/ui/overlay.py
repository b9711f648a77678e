"""The viewport overlay: the camera's protected zone, the threatened, steered and unavoided
fragments, and the steered ones' paths, drawn with Blender's ``gpu`` module.

The geometry comes from ``stages.marks.ShotOverlay`` (plain arrays, tested without a
screen); this module only draws it. Nothing is added to the file. The draw handler is
removed on unregister and when another file loads; in background mode (no viewport, and
``gpu`` refuses to draw) Toggle Overlay only checks that there is something to draw.
"""

import bpy

from ..errors import CamDodgeError

COLORS = {  # RGBA
    "sphere": (1.0, 0.85, 0.2, 0.9),
    "near_clip": (1.0, 0.5, 0.1, 0.9),
    "threatened": (1.0, 0.2, 0.2, 1.0),
    "steered": (0.2, 0.8, 1.0, 1.0),
    "unavoided": (1.0, 0.0, 1.0, 1.0),
    "paths": (0.2, 0.8, 1.0, 0.6),
    "push_starts": (0.3, 1.0, 0.3, 1.0),
    "push_ends": (1.0, 1.0, 1.0, 1.0),
}

_state = {"handler": None, "overlay": None}


def is_on():
    return _state["handler"] is not None


def _draw():
    overlay = _state["overlay"]
    scene = bpy.context.scene
    if overlay is None or scene is None or overlay.scene != scene:
        return
    from ..stages.marks import generation

    if overlay.generation != generation():  # dodged or cleared since: read it again, later
        if not bpy.app.timers.is_registered(_refresh_once):
            bpy.app.timers.register(_refresh_once, first_interval=0.0)
        return
    import gpu
    from gpu_extras.batch import batch_for_shader

    geometry = overlay.at(scene.frame_current)
    shader = gpu.shader.from_builtin("UNIFORM_COLOR")
    gpu.state.blend_set("ALPHA")
    gpu.state.point_size_set(6.0)
    for name in ("sphere", "near_clip", "paths"):
        segments = getattr(geometry, name)
        if len(segments):
            batch = batch_for_shader(shader, "LINES", {"pos": segments.reshape(-1, 3).tolist()})
            shader.uniform_float("color", COLORS[name])
            batch.draw(shader)
    for name in ("threatened", "steered", "unavoided", "push_starts", "push_ends"):
        points = getattr(geometry, name)
        if len(points):
            batch = batch_for_shader(shader, "POINTS", {"pos": points.tolist()})
            shader.uniform_float("color", COLORS[name])
            batch.draw(shader)
    gpu.state.blend_set("NONE")


def show(scene):
    """Read the shot for the overlay and (with a viewport) start drawing it."""
    from ..stages.marks import ShotOverlay

    _state["overlay"] = ShotOverlay(scene)
    if not bpy.app.background and _state["handler"] is None:
        _state["handler"] = bpy.types.SpaceView3D.draw_handler_add(_draw, (), "WINDOW", "POST_VIEW")
    _redraw()
    return _state["overlay"]


def hide():
    if _state["handler"] is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_state["handler"], "WINDOW")
    _state["handler"] = _state["overlay"] = None
    _redraw()


def refresh():
    """After a dodge or Clear Dodge: read the shot again if the overlay is on."""
    overlay = _state["overlay"]
    if overlay is None:
        return
    try:
        show(overlay.scene)
    except (CamDodgeError, ReferenceError):
        hide()


def _refresh_once():
    refresh()
    return None  # (a timer that does not repeat)


def _redraw():
    for window in getattr(bpy.context.window_manager, "windows", ()):
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


class CAMDODGE_OT_toggle_overlay(bpy.types.Operator):
    """Show or hide what the dodge did in the viewport: the camera's protected zone, the
    threatened (red), steered (blue, with their paths) and unavoided (magenta) fragments"""

    bl_idname = "camdodge.toggle_overlay"
    bl_label = "Dodge Overlay"
    bl_options = {"REGISTER"}

    def execute(self, context):
        if is_on() or (bpy.app.background and _state["overlay"] is not None):
            hide()
            return {"FINISHED"}
        try:
            overlay = show(context.scene)
        except CamDodgeError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        steered = int((overlay.states == "STEERED").sum())
        self.report({"INFO"}, f"Overlay: {steered} steered of {len(overlay.fragments)}")
        return {"FINISHED"}


@bpy.app.handlers.persistent
def _on_load(*_args):
    hide()


classes = (CAMDODGE_OT_toggle_overlay,)
_register, _unregister = bpy.utils.register_classes_factory(classes)


def register():
    _register()
    for existing in list(bpy.app.handlers.load_pre):  # a reloaded add-on leaves no second
        if (
            getattr(existing, "__qualname__", None) == _on_load.__qualname__
            and getattr(existing, "__module__", None) == _on_load.__module__
        ):
            bpy.app.handlers.load_pre.remove(existing)
    bpy.app.handlers.load_pre.append(_on_load)


def unregister():
    hide()
    while _on_load in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(_on_load)
    _unregister()
