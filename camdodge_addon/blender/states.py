"""The fragments' states frame by frame: centres and linear parts, read in bulk.

``StateReader`` reads the current frame (live mode, the controller); ``read_states`` a whole
shot, from a bake's recording when there is one, else from the cache frame by frame.
"""

import numpy as np

from .. import tags
from . import recordings
from .geometry import centres
from .recordings import MatrixReader
from .world import read_matrices


def smallest_pool(shot):
    """The smallest collection's objects holding every fragment: their own collection when
    they share one (Explode's, an artist's "Debris"), else the rigid body world's. A bulk
    read walks the whole pool, and the world's also holds every motor's helper body (8,424
    objects beside 4,096 fragments in live mode: 7.7 ms a read against 0.9)."""
    import bpy

    world_objects = shot.scene.rigidbody_world.collection.objects
    wanted = {obj.as_pointer() for obj in shot.fragments}
    best, best_size = world_objects, len(world_objects)
    # Each collection once (Object.users_collection walks every collection per object:
    # 6 s for 4,096 fragments).
    for collection in (*bpy.data.collections, shot.scene.collection):
        objects = collection.objects
        size = len(objects)
        if len(wanted) <= size < best_size and wanted <= {o.as_pointer() for o in objects}:
            best, best_size = objects, size
    return best


def is_reading_pool(pool):
    """Whether ``pool`` is the objects of a reading collection of live mode's
    (``stages.live.reading_pool``): linked to no scene, only CamDodge links into it."""
    import bpy

    owner = getattr(pool, "id_data", None)
    return isinstance(owner, bpy.types.Collection) and tags.READING_POOL in owner


class StateReader:
    """The fragments' centres and linear parts (rotation and scale) read in bulk."""

    def __init__(self, shot, pool=None):
        pool = pool if pool is not None else smallest_pool(shot)
        self.reader = MatrixReader(pool, shot.fragments, private=is_reading_pool(pool))
        self.offsets = shot.offsets
        self._at_origins = self.offsets is None or not np.any(self.offsets)

    def state(self):
        """(centres (N,3), linear (N,3,3)), picked straight from the read buffer (no full
        4x4 copy: a frame handler reads them cold, 1-2 ms at 4,096)."""
        columns = self.reader.columns()
        translation = columns[:, 3, :3].astype(np.float64)
        linear = columns[:, :3, :3].transpose(0, 2, 1).astype(np.float64, order="C")
        if self._at_origins:  # Explode's fragments: the centre of mass is the origin
            return translation, linear
        return np.einsum("nij,nj->ni", linear, self.offsets) + translation, linear

    def positions(self):
        return self.state()[0]


def read_states(shot, frames=None, recording=None):
    """(centres (F,N,3), linear (F,N,3,3)) of the fragments at ``frames`` (the shot's).

    From ``recording`` (a bake's) or this session's recording of the cached bake when the
    cache still holds it; else read back from the cache frame by frame."""
    frames = shot.frames if frames is None else frames
    recording = recording or recordings.last_bake(shot.scene)  # (one place to look it up)
    matrices = None if recording is None else recording.matrices_of(shot.fragments, frames)
    if matrices is None:
        matrices = read_matrices(shot.fragments, frames, scene=shot.scene)
    return centres(matrices, shot.offsets), matrices[..., :3, :3].copy()
