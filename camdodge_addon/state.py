"""Bulk reads of object transforms: one ``foreach_get`` per frame, no per-object loop."""

import numpy as np


class MatrixReader:
    """Reads the world matrices of ``objects`` in bulk through a collection holding them.

    ``collection`` must contain every object (it may hold others too, e.g. the rigid body
    world's collection with the user's own bodies); the rows of ours are picked by index.
    """

    def __init__(self, collection, objects):
        self.collection = collection
        self.objects = list(objects)
        self._index = None
        self._reindex()

    def _reindex(self):
        names = [obj.name for obj in self.collection.objects]
        position = {name: i for i, name in enumerate(names)}
        missing = [obj.name for obj in self.objects if obj.name not in position]
        if missing:
            from .errors import CamDodgeError

            raise CamDodgeError(
                f"{len(missing)} fragment(s) are not in '{self.collection.name}' any more "
                f"(first: '{missing[0]}'); run Explode again"
            )
        self._index = np.array([position[obj.name] for obj in self.objects], dtype=np.int64)
        self._count = len(names)
        self._buffer = np.empty(self._count * 16, dtype=np.float32)

    def matrices(self):
        """(N,4,4) world matrices (row-major, translation in [:, :3, 3])."""
        if len(self.collection.objects) != self._count:
            self._reindex()
        self.collection.objects.foreach_get("matrix_world", self._buffer)
        # foreach_get gives column-major 4x4 blocks; transpose to row-major.
        all_matrices = self._buffer.reshape(self._count, 4, 4).transpose(0, 2, 1)
        return all_matrices[self._index].astype(np.float64)

    def positions(self):
        return self.matrices()[:, :3, 3]
