"""Session state: the controllers steering scenes right now (the dodge's pass, live mode).

Keyed by the scene's ``session_uid``, which survives renaming the scene (a name key broke
live mode on a rename). Nothing here is saved with the file; ``on_load_post`` forgets it all.
The frame-change handler only dispatches to the controller of the scene being stepped.
"""

import bpy

from .blender import motors

_controllers = {}  # scene.session_uid -> stages.controller.Controller


def controller_of(scene):
    return _controllers.get(scene.session_uid)


def attach(scene, controller):
    _controllers[scene.session_uid] = controller
    return controller


def detach(scene):
    """Stop steering ``scene``; returns the controller that did, or None."""
    return _controllers.pop(scene.session_uid, None)


@bpy.app.handlers.persistent
def frame_change_pre(scene, depsgraph=None):
    """Dispatch to the controller steering this scene, if any; tiny and exception-safe."""
    controller = _controllers.get(scene.session_uid)
    if controller is None:
        if scene.camdodge.dodge.live and scene.rigidbody_world is not None:
            from .stages.live import resume_live

            controller = resume_live(scene)
        if controller is None:
            return
    controller.on_frame_change_pre(scene)


@bpy.app.handlers.persistent
def on_load_post(*_args):
    """A new file: no controller of the old one may survive (live mode resumes lazily)."""
    _controllers.clear()
    motors.forget_session_motors()
