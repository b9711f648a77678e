"""Progress reporting that works in the UI and in ``blender -b``.

In the UI it drives the window manager's progress cursor; in the background (no window)
it prints a throttled one-line progress to stderr, so farm logs show that work goes on.
"""

import sys
import time


class Progress:
    """``with Progress("Baking", total) as p: p.update(i)``; closes in all cases."""

    def __init__(self, label, total, *, quiet=False, min_interval_s=1.0):
        self.label = label
        self.total = max(int(total), 1)
        self.quiet = quiet
        self.min_interval_s = min_interval_s
        self._wm = None
        self._last_print = 0.0
        self._start = 0.0

    def __enter__(self):
        import bpy

        self._start = time.perf_counter()
        if not bpy.app.background and bpy.context.window_manager is not None:
            self._wm = bpy.context.window_manager
            self._wm.progress_begin(0, self.total)
        return self

    def update(self, done, detail=None):
        """``done`` of ``total``; ``detail``: what is being done now (printed after the label)."""
        if self._wm is not None:
            self._wm.progress_update(done)
            return
        now = time.perf_counter()
        if self.quiet or now - self._last_print < self.min_interval_s:
            return
        self._last_print = now
        pct = 100.0 * done / self.total
        label = f"{self.label} ({detail})" if detail else self.label
        print(f"CamDodge: {label} {done}/{self.total} ({pct:.0f}%)", file=sys.stderr)

    def __exit__(self, *exc):
        if self._wm is not None:
            self._wm.progress_end()
        elif not self.quiet and time.perf_counter() - self._start >= self.min_interval_s:
            print(f"CamDodge: {self.label} done", file=sys.stderr)
        return False
