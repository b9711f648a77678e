"""What every CamDodge operator shares: error reporting, result messages, step-wise modals."""

import bpy

from ...errors import CamDodgeError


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


class StepModalMixin:
    """A long operator that runs step by step in the UI: progress, status line, Esc cancels.

    Subclasses define ``_steps(context) -> (generator, total)`` (a step generator as
    ``pipeline.camera_safe_steps`` or ``dodge.dodge_steps``) and ``_report_done(result)``;
    ``execute`` (scripts, ``blender -b``) stays their own blocking path.
    """

    _runner = None
    _timer = None
    _cancel_message = "Cancelled: the scene is as it was"

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        wm = context.window_manager
        steps, total = self._steps(context)
        self._runner = StepRunner(steps, total, wm)
        status, label = run_reported(self, self._runner.start)
        if label is None:
            self._runner = None
            return status
        self._show(context, label)
        self._timer = wm.event_timer_add(0.05, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            self.cancel(context)
            self.report({"WARNING"}, self._cancel_message)
            return {"CANCELLED"}
        if event.type != "TIMER" or event.window_timer != self._timer:
            return {"RUNNING_MODAL"}  # keep other input out while the scene changes
        try:
            finished, value = self._runner.step()
        except CamDodgeError as exc:
            self._cleanup(context)
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        if finished:
            self._cleanup(context)
            for warning in getattr(value, "warnings", ()) or ():
                self.report({"WARNING"}, warning)
            self._report_done(value)
            return {"FINISHED"}
        self._show(context, value)
        return {"RUNNING_MODAL"}

    def cancel(self, context):
        """Esc, or Blender ending the operator: undo the steps done so far."""
        if self._runner is not None:
            self._runner.cancel()
        self._cleanup(context)

    def _cleanup(self, context):
        self._runner = None
        if self._timer is not None:
            context.window_manager.event_timer_remove(self._timer)
            self._timer = None
        if context.workspace is not None:
            context.workspace.status_text_set(None)

    def _show(self, context, label):
        runner = self._runner
        if context.workspace is not None:
            context.workspace.status_text_set(
                f"CamDodge: {label} (step {runner.done + 1} of {runner.total}), Esc to cancel"
            )
