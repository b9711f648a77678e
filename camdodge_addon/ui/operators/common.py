"""What every CamDodge operator shares: error reporting, result messages, step-wise modals."""

import time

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
    sends no events in background mode. A generator yields either labels (one per step,
    ``total`` steps) or (label, done, total) (``stages.fracture.fracture_steps``: many small
    steps, the progress their own). ``budget_s``: a ``step()`` runs further steps until that
    much time has passed (many small steps, one timer tick).
    """

    def __init__(self, steps, total, window_manager=None, budget_s=0.0):
        self.steps = steps
        self.total = total
        self.done = 0
        self.label = ""
        self.fraction = None  # of the work done, when the steps tell it
        self.window_manager = window_manager
        self.budget_s = budget_s

    def start(self):
        """Check the input (CamDodgeError on bad input); returns the first step's label."""
        self._take(next(self.steps))
        if self.window_manager is not None:
            self.window_manager.progress_begin(0, self.total)
        return self.label

    def step(self):
        """Run one step; returns (finished, label of the next step or the final result)."""
        began = time.perf_counter()
        while True:
            try:
                value = next(self.steps)
            except StopIteration as finished:
                self.done = self.total
                self.close()
                return True, finished.value
            except BaseException:
                self.close()
                raise
            if self.fraction is None:
                self.done += 1
            self._take(value)
            if time.perf_counter() - began >= self.budget_s:
                break
        if self.window_manager is not None:
            self.window_manager.progress_update(self.done)
        return False, self.label

    def _take(self, value):
        if isinstance(value, tuple):
            self.label, done, total = value
            self.fraction = done / max(total, 1)
            self.done = min(int(self.fraction * self.total), self.total)
        else:
            self.label = value

    def status(self):
        """The status line's text: the step and how far the work is."""
        if self.fraction is not None:
            return f"{self.label} ({self.fraction:.0%})"
        return f"{self.label} (step {self.done + 1} of {self.total})"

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
    _step_budget_s = 0.0  # many small steps: run them for this long per timer tick

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        wm = context.window_manager
        steps, total = self._steps(context)
        self._runner = StepRunner(steps, total, wm, self._step_budget_s)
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
        if context.workspace is not None:
            context.workspace.status_text_set(f"CamDodge: {self._runner.status()}, Esc to cancel")
