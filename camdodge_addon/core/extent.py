"""A fragment's real extent along the ground's normal, and when it has come to rest.

The ground time of the prediction needs the fragment's lowest point in its current
orientation: its centre minus a bounding-sphere radius makes every fragment flying lower
than that radius look landed (a 0.35 m cube 0.30 m over the floor has its lowest point
0.125 m up, its bounding sphere already touches the floor). Each fragment is kept as a few
of its hull's extreme points about its centre; the lowest point at any rotation is the
lowest of those. Points of the hull picked along fixed directions lie inside the hull, so
with a many-vertex mesh the extent can only be under-estimated: the predicted flight is a
little longer, never shorter (the safe side).

numpy only, vectorized over fragments.
"""

import numpy as np

from .ground import HeightField

# At most this many points per fragment (the extremes along a spread of directions).
SUPPORT_POINTS = 64
# A fragment whose lowest point is this close to the ground (m) is touching it ...
REST_TOLERANCE_M = 0.02
# ... and has come to rest there when it moves slower than this (m/s).
REST_SPEED_MPS = 0.5


def _directions(count):
    """``count`` unit vectors spread evenly over the sphere (a Fibonacci lattice)."""
    i = np.arange(count) + 0.5
    z = 1.0 - 2.0 * i / count
    ring = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    angle = np.pi * (1.0 + 5.0**0.5) * i
    return np.stack([ring * np.cos(angle), ring * np.sin(angle), z], axis=1)


def support_points(vertices, count=SUPPORT_POINTS):
    """(K,3) points of ``vertices`` (V,3) whose hull holds the extremes: all of them when
    V <= count, else the extreme vertex along each of ``count`` spread directions."""
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    if len(vertices) <= count:
        return vertices if len(vertices) else np.zeros((1, 3))
    extreme = np.argmax(vertices @ _directions(count).T, axis=0)
    return vertices[np.unique(extreme)]


def pack_points(point_sets):
    """(N,K,3) from N arrays of (K_i,3), padded with each set's first point (no effect on
    extremes)."""
    width = max((len(p) for p in point_sets), default=1)
    packed = np.empty((len(point_sets), width, 3))
    for row, points in enumerate(point_sets):
        packed[row, : len(points)] = points
        packed[row, len(points) :] = points[0]
    return packed


def component_rows(points):
    """(3,K,N) the support points (N,K,3) component by component: the layout
    ``lowest_depths`` reads fastest (a max over K along rows of N, not N short rows)."""
    return np.ascontiguousarray(np.asarray(points, dtype=np.float64).transpose(2, 1, 0))


def lowest_depths(linear, points, down=(0.0, 0.0, -1.0), *, rows=None):
    """(N,) how far each fragment reaches below its centre along ``down`` (m, >= 0 unless
    the whole fragment lies above its centre).

    ``linear`` (N,3,3): the objects' world matrices without translation (rotation and
    scale); ``points`` (N,K,3): support points about the centre in object space; ``rows``:
    ``component_rows(points)`` where kept (a frame handler's: 0.07 instead of 0.16 ms at
    1,442 fragments).
    """
    linear = np.asarray(linear, dtype=np.float64)
    down = np.asarray(down, dtype=np.float64)
    if down[0] == 0.0 and down[1] == 0.0:  # gravity along Z: L^T down is the Z row, scaled
        axis = linear[:, 2, :] * down[2]
    else:
        axis = np.einsum("nij,i->nj", linear, down)  # L^T down
    rows = component_rows(points) if rows is None else rows
    depth = rows[0] * axis[:, 0]  # (K,N)
    depth += rows[1] * axis[:, 1]
    depth += rows[2] * axis[:, 2]
    return depth.max(axis=0)


def at_rest(positions, velocities, depths, ground_z, *, tolerance=REST_TOLERANCE_M,
            rest_speed=REST_SPEED_MPS):  # fmt: skip
    """(N,) bool: the lowest point is on the ground and the fragment has (nearly) stopped.

    ``ground_z``: the ground plane's height (m), or a ``core.ground.HeightField``: the
    ground under the fragment's centre (a step, a table top, the floor). Low flight is not
    landing: a fragment skimming the floor toward a low camera stays in play until it has
    really come to rest.
    """
    lowest = np.asarray(positions)[:, 2] - depths
    if isinstance(ground_z, HeightField):
        touching = ground_z.touching(positions, lowest, tolerance)
    else:
        touching = lowest <= ground_z + tolerance
    return touching & (np.linalg.norm(velocities, axis=1) < rest_speed)
