"""The rigid body world: its set-up, its cache, baking, and reading transforms in bulk.

Every bake CamDodge runs goes through ``bake`` here, and is a true simulation of the current
scene (never a playback of frames cached before: see ``free_bake``).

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
from .camera import current_camera_model, marker_cameras
from .frames import kept_frame
from .progress import Progress

WORLD_COLLECTION_NAME = "RigidBodyWorld"


@dataclass
class BakeResult:
    seconds: float
    frames: int
    recording: object = None  # BakeRecording: what the bake showed, frame by frame


# scene.session_uid -> BakeRecording of this session's last bake (not saved with the file)
_last_bakes = {}


def scene_fps(scene):
    """Frames per second of the scene (fps / fps_base)."""
    return scene.render.fps / scene.render.fps_base


def ensure_world(scene, journal=None):
    """The scene's rigid body world with a collection, made if missing (noted in ``journal``)."""
    world = scene.rigidbody_world
    if world is None:
        _run_operator("RIGIDBODY_OT_world_add", {}, scene=scene)
        world = scene.rigidbody_world
        if journal is not None:
            journal.add(lambda: remove_world(scene))
    if world.collection is None:
        collection = bpy.data.collections.new(WORLD_COLLECTION_NAME)
        world.collection = collection
        if journal is not None:
            journal.created(collection)
    return world


def _run_operator(idname, properties, **context):
    """Run an operator through the C entry behind ``bpy.ops``: the Python wrapper updates
    the view layer before and after, which with thousands of objects costs more than the
    operator itself (60 ms a call at 1,728 fragments and their motors; a bake evaluates
    every frame it steps anyway, and ``bake`` sets the frame afterwards)."""
    import _bpy

    with bpy.context.temp_override(**context):
        return _bpy.ops.call(idname, properties, "EXEC_DEFAULT")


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


class BakeRecording:
    """What a bake showed, frame by frame: every body's world matrix and every camera the
    shot may follow (the scene's and the timeline markers').

    Recorded in ``frame_change_post`` while the bake steps (the bodies show the frame just
    simulated), so nothing has to be read back from the cache afterwards, frame by frame.
    ``matrices_of`` gives the rows of some of the bodies; ``matches`` checks the recording
    still is what the cache holds (one frame read back). The matrices are kept in float32,
    as Blender hands them over.
    """

    def __init__(self, scene, cache):
        self.scene = scene
        self.cache = cache
        bodies = scene.rigidbody_world.collection.objects
        self.reader = MatrixReader(bodies, list(bodies))
        self.column = {o.as_pointer(): i for i, o in enumerate(self.reader.objects)}
        self.first = cache.frame_start
        frames = cache.frame_end - cache.frame_start + 1
        self.matrices = np.full((frames, len(self.column), 4, 4), np.nan, dtype=np.float32)
        self.camera = scene.camera
        # Every camera the shot may follow (the scene's and the markers'), each frame.
        self.cameras = [c for c in [scene.camera, *[c for _, c in marker_cameras(scene)]] if c]
        self.cameras = [
            c for c in dict.fromkeys(self.cameras)
            if c.type == "CAMERA" and c.data.type in ("PERSP", "ORTHO")
        ]  # fmt: skip
        self.camera_models = {c.as_pointer(): [None] * frames for c in self.cameras}
        self.first_seen = None  # (frame, cache.is_outdated) at the first frame stepped

    def __call__(self, scene, *_args):
        if self.first_seen is None:
            self.first_seen = (scene.frame_current, self.cache.is_outdated)
        index = scene.frame_current - self.first
        if 0 <= index < len(self.matrices):
            self.matrices[index] = self.reader.matrices()
            for camera in self.cameras:
                self.camera_models[camera.as_pointer()][index] = current_camera_model(camera, scene)

    @property
    def resimulated(self):
        """A true simulation starts from an outdated, emptied cache: at the bake's first
        frame (the cache start) ``is_outdated`` still reads True. A playback finds every
        frame cached."""
        return self.first_seen is not None and self.first_seen == (self.cache.frame_start, True)

    def complete(self):
        return not np.isnan(self.matrices).any()

    def matrices_of(self, objects, frames):
        """(F,N,4,4) world matrices of ``objects`` at ``frames``, or None if not recorded."""
        columns = [self.column.get(o.as_pointer()) for o in objects]
        rows = np.asarray(frames) - self.first
        if None in columns or rows.min() < 0 or rows.max() >= len(self.matrices):
            return None
        found = self.matrices[rows][:, columns].astype(np.float64)
        return None if np.isnan(found).any() else found

    def camera_models_at(self, camera, frames):
        rows = np.asarray(frames) - self.first
        recorded = self.camera_models.get(camera.as_pointer())
        if recorded is None or rows.min() < 0 or rows.max() >= len(self.matrices):
            return None
        models = [recorded[r] for r in rows]
        return None if any(m is None for m in models) else models

    def matches(self, scene):
        """True when the cache still holds this bake: same range, baked, same last frame.

        One frame is read back (any change to the shot since shows in its end), and the
        camera there is compared too (a camera edited after the bake is re-read)."""
        cache = scene.rigidbody_world.point_cache if scene.rigidbody_world else None
        last = self.first + len(self.matrices) - 1
        if cache is None or not cache.is_baked or not self.complete():
            return False
        if (cache.frame_start, cache.frame_end) != (self.first, last):
            return False
        try:
            with kept_frame(scene):
                scene.frame_set(last)
                now = self.reader.matrices()
                cameras = [current_camera_model(c, scene) for c in self.cameras]
        except (CamDodgeError, ReferenceError):  # a body or the camera was deleted since
            return False
        if not np.array_equal(now.astype(np.float32), self.matrices[-1]):
            return False
        recorded = [self.camera_models[c.as_pointer()][-1] for c in self.cameras]
        return all(
            np.array_equal(a.matrix_world, b.matrix_world)
            for a, b in zip(cameras, recorded, strict=True)
        )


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
    recording = BakeRecording(scene, cache)
    with Progress("Baking rigid bodies", frames, quiet=not progress) as meter:

        def on_frame(*args):
            recording(*args)
            meter.update(min(scene.frame_current - cache.frame_start + 1, frames))

        bpy.app.handlers.frame_change_post.append(on_frame)
        try:
            _run_operator("PTCACHE_OT_bake", {"bake": True}, scene=scene, point_cache=cache)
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
    _last_bakes[scene.session_uid] = recording
    return BakeResult(seconds=seconds, frames=frames, recording=recording)


def forget_bakes():
    """A new file: the recordings of the old one describe nothing any more."""
    _last_bakes.clear()


def last_bake(scene):
    """The recording of this session's last bake of ``scene`` if the cache still holds it."""
    recording = _last_bakes.get(scene.session_uid)
    if recording is None or not recording.matches(scene):
        return None
    return recording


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
        _run_operator("PTCACHE_OT_free_bake", {}, scene=scene, point_cache=cache)
    world.substeps_per_frame = world.substeps_per_frame  # marks the cache outdated
    if not cache.is_outdated:
        raise CamDodgeError("Could not mark the rigid body cache outdated; bake refused")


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
    reader = MatrixReader(bpy.data.objects, objects)
    matrices = np.empty((len(frames), len(objects), 4, 4), dtype=np.float64)
    with kept_frame(scene):
        for k, frame in enumerate(frames):
            scene.frame_set(frame)
            matrices[k] = reader.matrices()
    return matrices


class MatrixReader:
    """Reads the world matrices of ``objects`` in bulk through a collection of objects.

    ``pool`` is any collection of objects holding every one of them (it may hold others
    too): the rigid body world's ``collection.objects``, or ``bpy.data.objects``. The rows of
    ours are picked by pointer, so objects of the same name from a library are told apart.

    ``private``: the pool is a collection only CamDodge links objects into (live mode's
    reading collection, linked to no scene): it can only lose an object (deleted), so the
    check of who is in it is skipped (a second bulk read and a compare, 0.3-0.5 ms a frame
    from cold caches at 1,442 objects); the loss shows in the read itself.
    """

    def __init__(self, pool, objects, private=False):
        self.pool = pool
        self.objects = list(objects)
        self.private = private
        self._reindex()

    def _reindex(self):
        position = {obj.as_pointer(): i for i, obj in enumerate(self.pool)}
        pointers, missing = [], []
        for obj in self.objects:
            try:
                pointer, name = obj.as_pointer(), obj.name
            except ReferenceError:  # deleted since
                pointer, name = None, "(deleted)"
            pointers.append(pointer)
            if pointer not in position:
                missing.append(name)
        if missing:
            raise CamDodgeError(
                f"{len(missing)} object(s) are not in the shot any more "
                f"(first: '{missing[0]}'); run Explode again"
            )
        self._index = np.array([position[p] for p in pointers], dtype=np.int64)
        # The pool holds exactly ours, in order (their own collection): no gather needed.
        self._whole = np.array_equal(self._index, np.arange(len(position)))
        self._count = len(position)
        self._buffer = np.empty(self._count * 16, dtype=np.float32)
        self._uids = np.empty(self._count, dtype=np.int32)
        self.pool.foreach_get("session_uid", self._uids)
        self._seen_uids = self._uids.copy()

    def _pool_unchanged(self):
        """Whether the pool still holds the objects it held at the last indexing, in order.

        Bulk reads instead of len(pool), which walks the whole list cold (1-2 ms at 4,096
        objects in a frame handler): foreach_get refuses a buffer too small (the pool grew)
        but fills a larger one only in part (it shrank), which leaves a NaN put in the last
        row; a pool that swapped objects shows other session ids (not read for a private one).
        """
        if not self._count:
            return not len(self.pool)
        self._buffer[-16] = np.nan
        try:
            self.pool.foreach_get("matrix_world", self._buffer)
            if np.isnan(self._buffer[-16]):
                return False
            if self.private:
                return True
            self.pool.foreach_get("session_uid", self._uids)
        except RuntimeError:
            return False
        return np.array_equal(self._uids, self._seen_uids)

    def columns(self):
        """(N,4,4) float32 world matrices as Blender hands them over, column by column:
        ``[:, 3, :3]`` the translations, ``[:, :3, :3]`` the transposed linear parts. A view
        of the read buffer, valid until the next read."""
        if not self._pool_unchanged():
            self._reindex()
            self.pool.foreach_get("matrix_world", self._buffer)
        blocks = self._buffer.reshape(self._count, 4, 4)
        return blocks if self._whole else blocks[self._index]

    def matrices(self):
        """(N,4,4) world matrices (row-major, translation in [:, :3, 3])."""
        return np.ascontiguousarray(self.columns().transpose(0, 2, 1), dtype=np.float64)

    def positions(self):
        return self.matrices()[:, :3, 3]
