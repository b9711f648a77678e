"""What every CamDodge operator shares: error reporting and result messages."""

from ..errors import CamDodgeError


def run_reported(operator, function, *args, **kwargs):
    """Call ``function``; report a CamDodgeError as an ERROR and cancel.

    Returns ``({'FINISHED'}, result)`` or ``({'CANCELLED'}, None)``. Any other exception
    is a bug and propagates (Blender shows it with its traceback).
    """
    try:
        result = function(*args, **kwargs)
    except CamDodgeError as exc:
        operator.report({"ERROR"}, str(exc))
        return {"CANCELLED"}, None
    for warning in getattr(result, "warnings", ()) or ():
        operator.report({"WARNING"}, warning)
    return {"FINISHED"}, result


class StepRunner:
    """Drives a step generator (``pipeline.camera_safe_steps``) for a modal operator.

    Kept apart from the operator so the cancel path can be tested without a window: Blender
    sends no events in background mode.
    """

    def __init__(self, steps, total, window_manager=None):
        self.steps = steps
        self.total = total
        self.done = 0
        self.label = ""
        self.window_manager = window_manager

    def start(self):
        """Check the input (CamDodgeError on bad input); returns the first step's label."""
        self.label = next(self.steps)
        if self.window_manager is not None:
            self.window_manager.progress_begin(0, self.total)
        return self.label

    def step(self):
        """Run one step; returns (finished, label of the next step or the final result)."""
        try:
            self.label = next(self.steps)
        except StopIteration as finished:
            self.done = self.total
            self.close()
            return True, finished.value
        except BaseException:
            self.close()
            raise
        self.done += 1
        if self.window_manager is not None:
            self.window_manager.progress_update(self.done)
        return False, self.label

    def cancel(self):
        """Stop before the end: the generator undoes the steps already done."""
        try:
            self.steps.close()
        finally:
            self.close()

    def close(self):
        if self.window_manager is not None:
            self.window_manager.progress_end()
            self.window_manager = None
