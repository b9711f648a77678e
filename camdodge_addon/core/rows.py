"""Row operations on small (n, 3) float arrays without numpy's per-call overhead.

At the sizes of one clipping round (hundreds to thousands of rows) numpy's fancy indexing
of 2-D arrays and ``np.cross`` cost several times more than ``np.take``/``np.compress`` or
the plain products; these give the same values.
"""

import numpy as np


def cross(a, b):
    """Row-wise a x b (n, 3): the products np.cross takes."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def next_loops(polygon_sizes):
    """Each loop's next loop around its polygon (the last one's is its polygon's first)."""
    sizes = np.asarray(polygon_sizes)
    starts = np.cumsum(sizes) - sizes
    following = np.arange(1, int(sizes.sum()) + 1)
    following[starts + sizes - 1] = starts
    return following


def put_rows(out, rows, values):
    """``out[rows] = values`` for C-contiguous (n, 3) float arrays, one item per row."""
    item = np.dtype((np.void, out.strides[0]))
    np.put(out.view(item).ravel(), rows, np.ascontiguousarray(values).view(item).ravel())


def plane_basis(normals):
    """Unit vectors u, v with u x v = normal, for each normal (m, 3)."""
    helper = np.zeros_like(normals)
    helper[np.arange(len(normals)), np.argmin(np.abs(normals), axis=1)] = 1.0
    u = cross(normals, helper)
    u /= np.sqrt(np.einsum("ij,ij->i", u, u))[:, None]
    v = cross(normals, u)
    return u, v
