"""What a bake showed, recorded while it steps, and this session's last bake of each scene.

``BakeRecording`` keeps every body's world matrix and every camera's model frame by frame
(from ``frame_change_post``), so nothing is read back from the cache afterwards;
``last_bake`` hands the recording of a scene's last bake out while the cache still holds
it. ``MatrixReader``, the bulk read of world matrices, serves the recording and every
controller's frame.
"""

import numpy as np

from ..errors import CamDodgeError
from .camera import current_camera_model, marker_cameras
from .frames import kept_frame

# scene.session_uid -> BakeRecording of this session's last bake (not saved with the file)
_last_bakes = {}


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


def remember(scene, recording):
    """``recording`` is what the cache of ``scene`` holds now (``world.bake``)."""
    _last_bakes[scene.session_uid] = recording


def forget_bakes():
    """A new file: the recordings of the old one describe nothing any more."""
    _last_bakes.clear()


def last_bake(scene):
    """The recording of this session's last bake of ``scene`` if the cache still holds it."""
    recording = _last_bakes.get(scene.session_uid)
    if recording is None or not recording.matches(scene):
        return None
    return recording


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
