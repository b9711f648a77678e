"""The one context manager that keeps the scene's current frame across frame-stepping work."""

import contextlib


@contextlib.contextmanager
def kept_frame(scene):
    """Put the scene's frame (and subframe) back afterwards, also when something fails."""
    frame, subframe = scene.frame_current, scene.frame_subframe
    try:
        yield
    finally:
        scene.frame_set(frame, subframe=subframe)
