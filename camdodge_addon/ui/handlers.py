"""Application handlers, registered once and removed on unregister.

Handlers are ``@persistent`` so they survive file loads; ``register`` removes any stale copy
first so that reloading the add-on never leaves two.
"""

import bpy

from .. import session

# (handler list name, function) pairs.
HANDLERS = (
    ("frame_change_pre", session.frame_change_pre),
    ("load_post", session.on_load_post),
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
