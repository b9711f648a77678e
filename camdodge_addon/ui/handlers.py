"""Application handlers, registered once and removed on unregister.

Handlers are ``@persistent`` so they survive file loads; ``register`` removes any stale copy
first so that reloading the add-on never leaves two.
"""

import bpy

from .. import session
from ..blender import motors, recordings
from ..errors import CamDodgeError
from ..stages.live import prepare_resume, resume_live


@bpy.app.handlers.persistent
def frame_change_pre(scene, depsgraph=None):
    """Dispatch to the controller steering this scene, if any; tiny and exception-safe."""
    controller = session.controller_of(scene)
    if controller is None and scene.camdodge.dodge.live and scene.rigidbody_world is not None:
        controller = resume_live(scene)  # a file saved with live mode on
    if controller is not None:
        controller.on_frame_change_pre(scene)


@bpy.app.handlers.persistent
def on_load_post(*_args):
    """A new file: no controller of the old one may survive (live mode resumes lazily, at
    its first frame, reading through a collection made here)."""
    session.forget_all()
    motors.forget_session_motors()
    recordings.forget_bakes()
    for scene in bpy.data.scenes:
        try:
            prepare_resume(scene)
        except (CamDodgeError, ReferenceError, KeyError):  # resumes reading the slower way
            pass


# (handler list name, function) pairs.
HANDLERS = (
    ("frame_change_pre", frame_change_pre),
    ("load_post", on_load_post),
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
