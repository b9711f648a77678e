"""Frame-stepping helpers: keep the scene's current frame; step without simulating."""

import contextlib


@contextlib.contextmanager
def kept_frame(scene):
    """Put the scene's frame (and subframe) back afterwards, also when something fails."""
    frame, subframe = scene.frame_current, scene.frame_subframe
    try:
        yield
    finally:
        scene.frame_set(frame, subframe=subframe)


@contextlib.contextmanager
def world_paused(scene):
    """Step frames without simulating: an unbaked rigid body world is off meanwhile.

    Stepping frame by frame through an unbaked cache simulates the whole shot (and holds
    its frames in memory: 1.1 GiB at 1,728 fragments), where only the camera was to be
    read. A baked cache plays back and is left alone; nothing is lost on an unbaked one
    (its next bake or play simulates it anew, as it would have).
    """
    world = scene.rigidbody_world
    if world is None or not world.enabled or world.point_cache.is_baked:
        yield
        return
    world.enabled = False
    try:
        yield
    finally:
        world.enabled = True
