"""Session state: the controllers steering scenes right now (the dodge's pass, live mode).

Keyed by the scene's ``session_uid``, which survives renaming the scene (a name key broke
live mode on a rename). Nothing here is saved with the file; the load handler
(``ui/handlers.py``) forgets it all, and the frame-change handler dispatches to the
controller of the scene being stepped.
"""

_controllers = {}  # scene.session_uid -> stages.controller.Controller
# scene.session_uid -> why live mode stopped steering it by itself (shown in the panel)
_stopped = {}


def controller_of(scene):
    return _controllers.get(scene.session_uid)


def attach(scene, controller):
    _stopped.pop(scene.session_uid, None)
    _controllers[scene.session_uid] = controller
    return controller


def detach(scene):
    """Stop steering ``scene``; returns the controller that did, or None."""
    _stopped.pop(scene.session_uid, None)
    return _controllers.pop(scene.session_uid, None)


def stop_with(scene, reason):
    """Live mode stops steering ``scene`` by itself (its shot broke mid-playback): no
    controller, and none resumed, until Start or Stop Live; ``stopped_reason`` says why."""
    _controllers.pop(scene.session_uid, None)
    _stopped[scene.session_uid] = reason


def stopped_reason(scene):
    """Why live mode stopped steering ``scene`` by itself, or None."""
    return _stopped.get(scene.session_uid)


def forget_all():
    """A new file: no controller of the old one may survive."""
    _controllers.clear()
    _stopped.clear()
