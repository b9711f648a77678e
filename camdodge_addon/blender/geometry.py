"""The fragments' shapes as the prediction sees them: centres, radii and support points.

Read from each mesh's vertices in object space: where its centre sits (``centre_offsets``),
its bounding sphere about that centre (``bounding_radii``) and a few support points for its
extent along any axis (``support_sets``).
"""

import numpy as np

from ..core import extent


def _local_vertices(obj):
    mesh = obj.data
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def centre_offsets(fragments):
    """(N,3) where each fragment's centre sits in its object space: the origin for
    CamDodge's fragments (made at their centre of mass), else the middle of the mesh's
    bounding box when the origin is off it (Bullet turns a body about its origin, but the
    camera sees the mesh)."""
    offsets = np.zeros((len(fragments), 3))
    for i, obj in enumerate(fragments):
        if obj.camdodge.role == "FRAGMENT":
            continue
        co = _local_vertices(obj)
        if len(co):
            middle = 0.5 * (co.min(axis=0) + co.max(axis=0))
            if np.linalg.norm(middle) > 1e-3:
                offsets[i] = middle
    return offsets


def bounding_radii(fragments, offsets=None):
    """Bounding-sphere radius of each fragment about its centre (its origin, or ``offsets``
    in object space), in world units."""
    radii = np.empty(len(fragments))
    for i, obj in enumerate(fragments):
        co = _local_vertices(obj)
        if offsets is not None:
            co = co - offsets[i]
        scale = max(abs(s) for s in obj.matrix_world.to_scale())
        radii[i] = float(np.sqrt((co**2).sum(1).max())) * scale if len(co) else 0
    return radii


def support_sets(fragments, offsets):
    """(N,K,3) support points of each fragment about its centre, in object space."""
    return extent.pack_points(
        [extent.support_points(_local_vertices(o) - offsets[i]) for i, o in enumerate(fragments)]
    )


def centres(matrices, offsets):
    """(..., N, 3) world centres from world matrices (..., N, 4, 4) and object-space
    ``offsets`` (N,3)."""
    return np.einsum("...nij,nj->...ni", matrices[..., :3, :3], offsets) + matrices[..., :3, 3]
