"""Application handlers, registered once and removed on unregister.

Handlers are ``@persistent`` so they survive file loads; ``register`` removes any stale copy
first so that reloading the add-on never leaves two.
"""

import sys

import bpy

from .. import session
from ..blender import motors, recordings
from ..errors import CamDodgeError
from ..stages.live import prepare_resume, resume_live


@bpy.app.handlers.persistent
def frame_change_pre(scene, depsgraph=None):
    """Dispatch to the controller steering this scene, if any.

    Live mode runs while the artist plays and edits: a steered fragment deleted by hand
    mid-playback stops it with one line on the console and the reason in the panel, not a
    traceback. An error in the dodge's own pass stays on its controller (``failure``) for
    the dodge to raise after the bake (Blender only prints a handler's error and bakes on)."""
    controller = session.controller_of(scene)
    if controller is not None and not controller.live:
        controller.on_frame_change_pre(scene)  # an error stays on it: the dodge raises it
        return
    if controller is None:
        if not scene.camdodge.dodge.live or scene.rigidbody_world is None:
            return
        if session.stopped_reason(scene) is not None:
            return
    try:
        if controller is None:
            controller = resume_live(scene)  # a file saved with live mode on
        if controller is not None:
            controller.on_frame_change_pre(scene)
    except (CamDodgeError, ReferenceError) as error:
        # A fragment deleted by hand breaks its motors: say what to do about those.
        _stop_live(scene, motors.BROKEN_MOTORS if motors.has_broken_motors(scene) else str(error))


@bpy.app.handlers.persistent
def on_depsgraph_update_post(scene, depsgraph=None):
    """An edit while live mode steers: a steered fragment deleted by hand (Delete keeps it
    in live mode's reading collection, so the reads go on) leaves its motors broken, and
    live mode stops with why. Only edits of collections (a deletion unlinks the object from
    its own) look at the rigid body world's size; a camera moved by hand or a key does not."""
    controller = session.controller_of(scene)
    if controller is None or not controller.live:
        return
    if depsgraph is not None and not depsgraph.id_type_updated("COLLECTION"):
        return
    world = scene.rigidbody_world
    count = len(world.collection.objects) if world and world.collection else None
    if count == controller.world_count:
        return
    if count is None or motors.has_broken_motors(scene):
        _stop_live(scene, motors.BROKEN_MOTORS)
    else:
        controller.world_count = count  # an artist's body added or taken out: harmless


def _stop_live(scene, reason):
    session.stop_with(scene, reason)
    print(f"CamDodge: Live Dodge stopped steering '{scene.name}': {reason}", file=sys.stderr)
    for window in getattr(bpy.context.window_manager, "windows", ()):  # the panel's box
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


@bpy.app.handlers.persistent
def on_load_post(*_args):
    """A new file: no controller of the old one may survive (live mode resumes lazily, at
    its first frame, reading through a collection made here)."""
    motors.forget_session_motors()
    _data_reloaded()


@bpy.app.handlers.persistent
def on_undo_redo_post(*_args):
    """Undo and redo read the file's data back: a controller holds objects, F-curves and a
    reading collection that may be gone (Start Live undone: reading its freed collection
    printed garbage). Live mode, if the restored state has it on, resumes as after a load.
    Bullet may still hold this session's motors, so that record stays."""
    _data_reloaded()


def _data_reloaded():
    session.forget_all()
    recordings.forget_bakes()  # the cache is the restored state's, not the last bake's
    for scene in bpy.data.scenes:
        try:
            prepare_resume(scene)
        except (CamDodgeError, ReferenceError, KeyError):  # resumes reading the slower way
            pass


# (handler list name, function) pairs.
HANDLERS = (
    ("frame_change_pre", frame_change_pre),
    ("depsgraph_update_post", on_depsgraph_update_post),
    ("load_post", on_load_post),
    ("undo_post", on_undo_redo_post),
    ("redo_post", on_undo_redo_post),
)


def _handler_list(name):
    return getattr(bpy.app.handlers, name)


def register():
    for list_name, function in HANDLERS:
        handlers = _handler_list(list_name)
        for existing in list(handlers):
            if (
                getattr(existing, "__name__", None) == function.__name__
                and getattr(existing, "__module__", None) == function.__module__
            ):
                handlers.remove(existing)
        handlers.append(function)


def unregister():
    for list_name, function in HANDLERS:
        handlers = _handler_list(list_name)
        while function in handlers:
            handlers.remove(function)
