"""Bulk reads of object transforms: one ``foreach_get`` per frame, no per-object loop."""

import numpy as np

from .errors import CamDodgeError


class MatrixReader:
    """Reads the world matrices of ``objects`` in bulk through a collection of objects.

    ``pool`` is any collection of objects holding every one of them (it may hold others
    too): the rigid body world's ``collection.objects``, or ``bpy.data.objects``. The rows of
    ours are picked by pointer, so objects of the same name from a library are told apart.
    """

    def __init__(self, pool, objects):
        self.pool = pool
        self.objects = list(objects)
        self._reindex()

    def _reindex(self):
        position = {obj.as_pointer(): i for i, obj in enumerate(self.pool)}
        missing = [obj.name for obj in self.objects if obj.as_pointer() not in position]
        if missing:
            raise CamDodgeError(
                f"{len(missing)} object(s) are not in the shot any more "
                f"(first: '{missing[0]}'); run Explode again"
            )
        self._index = np.array([position[o.as_pointer()] for o in self.objects], dtype=np.int64)
        self._count = len(position)
        self._buffer = np.empty(self._count * 16, dtype=np.float32)

    def matrices(self):
        """(N,4,4) world matrices (row-major, translation in [:, :3, 3])."""
        if len(self.pool) != self._count:
            self._reindex()
        self.pool.foreach_get("matrix_world", self._buffer)
        # foreach_get gives column-major 4x4 blocks; transpose to row-major.
        all_matrices = self._buffer.reshape(self._count, 4, 4).transpose(0, 2, 1)
        return all_matrices[self._index].astype(np.float64)

    def positions(self):
        return self.matrices()[:, :3, 3]
