"""Sharp edges carried onto fragments, without Blender: the source's smooth joins and the
fragment loops on sharp ones."""

import numpy as np

from camdodge_addon.core import sharp_edges

# A unit cube's six quads, outward; its 12 edges join 12 pairs of faces.
CUBE = np.array(
    [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
)


def test_smooth_pairs_are_the_faces_joined_by_an_unmarked_edge():
    loops, sizes = CUBE.ravel(), np.full(6, 4)
    every = sharp_edges.smooth_polygon_pairs(loops, sizes, np.zeros(24, bool))
    assert len(every) == 12  # each face meets four others, the opposite one not
    assert 0 * 6 + 1 not in every  # bottom and top share no edge
    # Mark the bottom face's first edge (0-2, shared with face 4) sharp on its loop only.
    marked = np.zeros(24, bool)
    marked[0] = True
    some = sharp_edges.smooth_polygon_pairs(loops, sizes, marked)
    assert set(every) - set(some) == {0 * 6 + 4}


def test_fragment_loops_between_faces_of_two_sources_not_joined_smoothly():
    # One fragment, a square split into two triangles along 0-2 (from source polygons 3
    # and 5), next to a cut face (-1): only the diagonal's two loops part two sources.
    loops = np.array([0, 1, 2, 0, 2, 3, 0, 3, 1])
    sizes = np.array([3, 3, 3])
    offsets = np.array([0, 9])
    source = np.array([3, 5, -1])
    joined = np.array([3 * 6 + 5])
    assert not sharp_edges.fragment_sharp_loops(loops, offsets, sizes, source, joined, 6).any()
    sharp = sharp_edges.fragment_sharp_loops(loops, offsets, sizes, source, np.zeros(0, int), 6)
    assert np.array_equal(np.flatnonzero(sharp), [2, 3])  # 2 -> 0 and 0 -> 2
