"""The rigid body world: its set-up, its cache, baking, and reading transforms frame by frame.

Every bake CamDodge runs goes through ``bake`` here, and is a true simulation of the current
scene (never a playback of frames cached before: see ``free_bake``). What a bake showed is
recorded as it steps (``recordings.py``).

Blender facts met here (same on 4.2 LTS, 4.5 LTS and 5.0.1 unless noted):
- ``bpy.ops.rigidbody.world_add`` makes a world without a collection; ``ensure_world``
  makes the collection ("RigidBodyWorld", as Blender names it) itself.
- ``bpy.ops.ptcache.bake`` bakes just the rigid body world with a context override
  ``point_cache=world.point_cache``; it works in background mode and its frames are saved
  in the .blend. Run with ``'INVOKE_DEFAULT'`` in the UI it is a job with a progress bar
  that Esc cancels (the frames done so far stay cached, the cache is not marked baked).
- The bake puts ``frame_current`` back but leaves animated objects (the camera) where its
  last frame had them: ``bake`` sets the frame again afterwards.
"""

import time
from dataclasses import dataclass

import bpy
import numpy as np

from ..core.rotations import matrices_to_quaternions
from ..errors import CamDodgeError
from . import recordings
from .frames import kept_frame
from .progress import Progress

WORLD_COLLECTION_NAME = "RigidBodyWorld"


@dataclass
class BakeResult:
    seconds: float
    frames: int
    recording: object = None  # BakeRecording: what the bake showed, frame by frame


def scene_fps(scene):
    """The scene's frames per second of playback (fps / fps_base)."""
    return scene.render.fps / scene.render.fps_base


def simulation_fps(scene):
    """Frames per simulated second: each frame advances the rigid body world by its Speed
    (``time_scale``) over the scene's fps (fps / fps_base), so a slow-motion world (Speed
    0.25) simulates a quarter second per second of playback. CamDodge's times, velocities,
    speeds and pushes are the simulation's, as Bullet's are."""
    fps = scene_fps(scene)
    world = scene.rigidbody_world
    speed = 1.0 if world is None else float(world.time_scale)
    if not speed > 0.0:
        raise CamDodgeError(
            "The rigid body world's Speed is 0, so nothing moves: set Scene > Rigid Body "
            "World > Speed above 0"
        )
    return fps / speed


def ensure_world(scene, journal=None):
    """The scene's rigid body world with a collection, made if missing (noted in ``journal``)."""
    world = scene.rigidbody_world
    if world is None:
        run_operator("RIGIDBODY_OT_world_add", {}, scene=scene)
        world = scene.rigidbody_world
        if journal is not None:
            journal.add(lambda: remove_world(scene))
    if world.collection is None:
        collection = bpy.data.collections.new(WORLD_COLLECTION_NAME)
        world.collection = collection
        if journal is not None:
            journal.created(collection)
    return world


def run_operator(idname, properties, **context):
    """Run an operator through the C entry behind ``bpy.ops``: the Python wrapper updates
    the view layer before and after, which with thousands of objects costs more than the
    operator itself (60 ms a call at 1,728 fragments and their motors; a bake evaluates
    every frame it steps anyway, and ``bake`` sets the frame afterwards)."""
    import _bpy

    with bpy.context.temp_override(**context):
        return _bpy.ops.call(idname, properties, "EXEC_DEFAULT")


def remove_bodies(scene, objects):
    """Take ``objects`` out of the scene's rigid body world with their body settings
    (unlinking them from its collection alone leaves each its ``rigid_body``)."""
    objects = [o for o in objects if o.rigid_body is not None]
    if objects:
        run_operator(
            "RIGIDBODY_OT_objects_remove", {}, scene=scene, selected_objects=objects,
            selected_editable_objects=objects, object=objects[0], active_object=objects[0],
        )  # fmt: skip


def remove_world(scene):
    """Remove the scene's rigid body world (its collection goes when nothing else uses it)."""
    world = scene.rigidbody_world
    if world is None:
        return
    collection = world.collection
    with bpy.context.temp_override(scene=scene):
        bpy.ops.rigidbody.world_remove()
    if collection is not None and not collection.objects and collection.users <= 1:
        bpy.data.collections.remove(collection)


def cache_range(scene):
    cache = scene.rigidbody_world.point_cache
    return cache.frame_start, cache.frame_end


def set_cache_range(cache, start, end):
    """Set the cache's range; the order matters (frame_end is clamped to >= frame_start)."""
    if start > cache.frame_end:
        cache.frame_end = end
        cache.frame_start = start
    else:
        cache.frame_start = start
        cache.frame_end = end


def prepare_bake(scene, frame_start=None, frame_end=None):
    """Validate and return the world's point cache, freed, outdated and with its range set.

    Nothing is changed on bad input. Every bake starts here (``bake`` and the UI's bake job),
    so none of them can play stale frames back (see ``free_bake``).
    """
    world = scene.rigidbody_world
    if world is None:
        raise CamDodgeError("The scene has no rigid body world: run Explode first")
    if not world.enabled:
        raise CamDodgeError(
            "The scene's rigid body world is disabled: enable it (Scene > Rigid Body World)"
        )
    if world.collection is None or len(world.collection.objects) == 0:
        raise CamDodgeError("The rigid body world has no bodies to simulate: run Explode first")
    cache = world.point_cache
    start = cache.frame_start if frame_start is None else int(frame_start)
    end = cache.frame_end if frame_end is None else int(frame_end)
    if end <= start:
        raise CamDodgeError(f"Invalid frame range {start}..{end}: the end must be after the start")
    if (cache.frame_start, cache.frame_end) != (start, end):
        set_cache_range(cache, start, end)
    free_bake(scene)
    return cache


def bake(scene=None, *, frame_start=None, frame_end=None, progress=True):
    """Simulate the rigid body world from the current scene and bake it (blocking).

    Always a true simulation, never a playback of frames cached before: the cache is freed
    and marked outdated first, and the bake checks that it started from an empty cache.
    The frames are saved with the .blend. Frame range defaults to the cache's (set by
    ``explode``). For a cancellable bake with a progress bar in the UI, use the
    ``camdodge.bake`` operator, which runs Blender's bake job on the same prepared cache.
    """
    scene = scene or bpy.context.scene
    cache = prepare_bake(scene, frame_start, frame_end)
    frames = cache.frame_end - cache.frame_start + 1
    original_frame = scene.frame_current
    began = time.perf_counter()
    recording = recordings.BakeRecording(scene, cache)
    with Progress("Baking rigid bodies", frames, quiet=not progress) as meter:

        def on_frame(*args):
            recording(*args)
            meter.update(min(scene.frame_current - cache.frame_start + 1, frames))

        bpy.app.handlers.frame_change_post.append(on_frame)
        try:
            run_operator("PTCACHE_OT_bake", {"bake": True}, scene=scene, point_cache=cache)
        finally:
            bpy.app.handlers.frame_change_post.remove(on_frame)
    seconds = time.perf_counter() - began
    # Always: the bake puts frame_current back but leaves animated objects (the camera) where
    # its last frame had them.
    scene.frame_set(original_frame)
    if not cache.is_baked:
        raise CamDodgeError("The rigid body bake did not complete")
    if not recording.resimulated:
        raise CamDodgeError(
            "The rigid body bake played cached frames back instead of simulating "
            f"(first frame seen: {recording.first_seen}); free the bake and try again"
        )
    recordings.remember(scene, recording)
    return BakeResult(seconds=seconds, frames=frames, recording=recording)


def free_bake(scene=None):
    """Free the rigid body world's baked cache and mark it outdated (no-op without a world).

    Blender's own Free Bake only clears the "baked" flag: the frames stay in memory, and a
    bake right after it plays them back whatever the keys now say (the dodge's motor keys,
    written while a bake runs, are such a change Blender never notices). Writing a world
    setting to its own value marks the cache outdated, so the next bake, ours or Blender's,
    and the timeline simulate anew from the current scene.
    """
    scene = scene or bpy.context.scene
    world = scene.rigidbody_world
    if world is None:
        return
    cache = world.point_cache
    if cache.is_baked:
        run_operator("PTCACHE_OT_free_bake", {}, scene=scene, point_cache=cache)
    world.substeps_per_frame = world.substeps_per_frame  # marks the cache outdated
    if not cache.is_outdated:
        raise CamDodgeError("Could not mark the rigid body cache outdated; bake refused")


def ready_to_play(scene):
    """Build Bullet's world now when the scene stands on the frame after the cache's first,
    so that Play from here simulates (an unbaked cache only).

    Blender builds the world when it evaluates the cache's first frame and then the next one;
    Play from that next frame never evaluates the first, and showed a frozen shot until the
    timeline looped. Evaluating both now is what Play from the cache's first frame does.
    """
    world = scene.rigidbody_world
    if world is None or not world.enabled or world.point_cache.is_baked:
        return
    start = world.point_cache.frame_start
    if scene.frame_current == start + 1 and scene.frame_subframe == 0.0:
        scene.frame_set(start)
        scene.frame_set(start + 1)


def read_transforms(objects, frames, scene=None):
    """World positions (F, N, 3) and rotations (F, N, 4, w first) of ``objects`` at ``frames``.

    Each frame is set in the given order and all objects' matrices are read with one
    ``foreach_get`` on ``bpy.data.objects``. An unbaked cache only simulates when frames
    advance by one from its start, so pass consecutive frames from there in that case; a
    baked cache can be read in any order. The scene's frame is restored afterwards.
    """
    matrices = read_matrices(objects, frames, scene)
    positions = matrices[:, :, :3, 3].copy()
    quaternions = matrices_to_quaternions(matrices)
    return positions, quaternions


def read_matrices(objects, frames, scene=None):
    """World matrices (F, N, 4, 4) of ``objects`` at ``frames`` (as ``read_transforms``)."""
    scene = scene or bpy.context.scene
    objects = list(objects)
    frames = [int(f) for f in np.asarray(frames).ravel()]
    reader = recordings.MatrixReader(bpy.data.objects, objects)
    matrices = np.empty((len(frames), len(objects), 4, 4), dtype=np.float64)
    with kept_frame(scene):
        for k in baked_read_order(scene, frames):
            scene.frame_set(frames[k])
            matrices[k] = reader.matrices()
    return matrices


def baked_read_order(scene, frames):
    """The order to set ``frames`` in: as given, except that a baked cache is never stepped
    from its first frame to the next (the second is read first).

    Stepping so rebuilds Bullet's world when the bodies changed since the bake (one deleted
    by hand), and with a CamDodge motor that lost its anchor that rebuild crashed 4.2 in
    half the runs. A baked cache reads the same in any order; an unbaked one simulates only
    when stepped in order, so its frames keep theirs.
    """
    order = list(range(len(frames)))
    world = scene.rigidbody_world
    if world is None or not world.point_cache.is_baked:
        return order
    first = world.point_cache.frame_start
    for k in range(len(frames) - 1):
        if frames[order[k]] == first and frames[order[k + 1]] == first + 1:
            order[k], order[k + 1] = order[k + 1], order[k]
    return order
