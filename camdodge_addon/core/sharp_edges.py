"""Sharp edges of the source carried onto the fragments' outer faces.

Blender shades smooth faces smooth across an edge unless the edge is sharp (Shade Auto
Smooth and Smooth by Angle mark them: a cylinder's rims, a bevelled box's corners). A
fragment edge between outer faces of two source polygons lies on the source edge between
them, so it is smooth only when that source edge is; where the two polygons share no edge
(an eye meeting Suzanne's head once the shells are united), the surfaces cross at a crease,
sharp. Edges between an outer face and a cut face need nothing: the cut faces are flat,
and a flat face splits the shading by itself.
"""

import numpy as np

from .rows import next_loops
from .solid import edge_keys


def smooth_polygon_pairs(loop_vertices, polygon_sizes, loop_sharp):
    """Sorted keys ``p * n_polygons + q`` (p < q) of the source polygons that share an edge
    not marked sharp. ``loop_sharp``: per loop, whether the edge from its corner to the next
    is sharp. An edge with more than two faces joins each pair of them."""
    loop_vertices = np.asarray(loop_vertices, np.int64)
    sizes = np.asarray(polygon_sizes, np.int64)
    if not len(loop_vertices):
        return np.zeros(0, np.int64)
    edge = edge_keys(loop_vertices, sizes)
    polygon = np.repeat(np.arange(len(sizes)), sizes)
    smooth = ~np.isin(edge, edge[np.asarray(loop_sharp, bool)])
    order = np.lexsort((polygon[smooth], edge[smooth]))
    e, p = edge[smooth][order], polygon[smooth][order]
    keys = []
    for offset in range(1, len(e)):
        i = np.flatnonzero(e[:-offset] == e[offset:])  # loops i and i + offset share an edge
        if not len(i):
            break  # (sorted by edge: no edge has more loops than this)
        keys.append(p[i] * len(sizes) + p[i + offset])
    return np.unique(np.concatenate(keys)) if keys else np.zeros(0, np.int64)


def fragment_sharp_loops(loop_vertices, loop_offsets, polygon_sizes, source_polygon,
                         smooth_pairs, n_source_polygons):  # fmt: skip
    """Per fragment loop, whether the edge from its corner to the next is sharp: its faces
    are outer faces of two source polygons that do not join smoothly (``smooth_pairs``).

    ``loop_vertices``: each loop's vertex, local to its fragment (``cells.weld``);
    ``loop_offsets``: each fragment's first loop; ``source_polygon``: per fragment
    polygon, its source polygon or -1 for a cut face."""
    sizes = np.asarray(polygon_sizes, np.int64)
    n_loops = int(sizes.sum())
    sharp = np.zeros(n_loops, bool)
    if not n_loops:
        return sharp
    fragment = np.repeat(np.arange(len(loop_offsets) - 1), np.diff(loop_offsets))
    # Vertex ids unique over all fragments: a fragment's loops never reach another's.
    vertex = np.asarray(loop_vertices, np.int64) * len(loop_offsets) + fragment
    a, b = vertex, vertex[next_loops(sizes)]
    n = int(vertex.max()) + 1
    directed, reverse = a * n + b, b * n + a
    order = np.argsort(directed)
    where = np.minimum(np.searchsorted(directed[order], reverse), n_loops - 1)
    twin = order[where]
    polygon = np.repeat(np.asarray(source_polygon, np.int64), sizes)
    p, q = polygon, polygon[twin]
    loops = np.flatnonzero((directed[twin] == reverse) & (p >= 0) & (q >= 0) & (p != q))
    key = np.minimum(p[loops], q[loops]) * n_source_polygons + np.maximum(p[loops], q[loops])
    if len(smooth_pairs):
        at = np.minimum(np.searchsorted(smooth_pairs, key), len(smooth_pairs) - 1)
        loops = loops[smooth_pairs[at] != key]
    sharp[loops] = True
    return sharp
