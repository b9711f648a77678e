"""Voronoi cells of seed points in a box, exact by the security radius, in batched rounds.

Round r clips every open cell by the bisector of its r-th nearest seed (``cells.clip_cells``
on all cells at once). A cell is finished when its next neighbour is farther than twice its
farthest corner. Once the first neighbours are used, only the seeds that still cut a cell
are kept for it (``_next_neighbours``), so the last rounds are few.
"""

import numpy as np

from .cells import INTERIOR, Cells, box_cells, clip_cells, clip_to_planes
from .neighbours import nearest_neighbours
from .steps import run


def _farthest_corner_distance(cells, seeds, n_cells):
    corner_cell = cells.corner_cell
    rel = cells.corners - np.take(seeds, corner_cell, axis=0)
    squared = np.zeros(n_cells)
    np.maximum.at(squared, corner_cell, np.einsum("ij,ij->i", rel, rel))
    return np.sqrt(squared)


def _next_neighbours(cells, seeds, alive, applied, eps, budget=1 << 21):
    """The neighbour table once the ``applied`` nearest seeds have cut the cells still open,
    and whether it is complete.

    The open cells' next nearest seeds, up to four times as many; when those reach past
    twice each cell's farthest corner (the security radius: no seed beyond can cut it), the
    table keeps from column ``applied`` on only the seeds whose bisector cuts a corner of the
    cell now (one that cuts none now never will: the cell only shrinks), nearest first,
    padded with distance inf. Complete: the last rounds are as few as the most cutting
    seeds left to any cell (2-3 for a sphere's 64 cells, against ~30 by distance)."""
    n = len(seeds)
    rows = np.flatnonzero(alive)
    radius = _farthest_corner_distance(cells, seeds, n)
    k = min(4 * applied, n - 1)
    near, near_distance = nearest_neighbours(seeds, rows, k)
    if k < n - 1 and not (near_distance[:, -1] >= 2.0 * radius[rows]).all():
        table = np.zeros((n, k), np.int64)
        distance = np.full((n, k), np.inf)
        table[rows], distance[rows] = near, near_distance
        return table, distance, False
    cells = cells.sorted_by_cell()
    first = np.searchsorted(cells.corner_cell, np.arange(n + 1))
    row, rank = np.nonzero(near_distance[:, applied:] < 2.0 * radius[rows][:, None])
    cell, other = rows[row], near[row, applied + rank]
    cuts = np.zeros(len(cell), bool)
    count = first[cell + 1] - first[cell]
    step = max(1, budget // max(int(count.max(initial=1)), 1))
    for lo in range(0, len(cell), step):
        c, o, m = cell[lo : lo + step], other[lo : lo + step], count[lo : lo + step]
        normal = seeds[o] - seeds[c]
        offset = np.einsum("ij,ij->i", normal, 0.5 * (seeds[o] + seeds[c]))
        pair = np.repeat(np.arange(len(c)), m)
        corner = np.repeat(first[c] - (np.cumsum(m) - m), m) + np.arange(len(pair))
        height = np.einsum("ij,ij->i", np.take(cells.corners, corner, axis=0),
                           np.take(normal, pair, axis=0)) - offset[pair]  # fmt: skip
        # The bisector's normal is not unit: compare with eps times its length.
        length = np.sqrt(np.einsum("ij,ij->i", normal, normal))
        cuts[lo : lo + step] = np.maximum.reduceat(height, np.cumsum(m) - m) > eps * length
    cell, other = cell[cuts], other[cuts]
    slot = np.arange(len(cell)) - np.searchsorted(cell, cell)  # cell is sorted
    width = applied + int(slot.max(initial=-1)) + 1
    table = np.zeros((n, width), np.int64)
    distance = np.full((n, width), np.inf)
    table[cell, applied + slot] = other
    distance[cell, applied + slot] = np.linalg.norm(seeds[other] - seeds[cell], axis=1)
    return table, distance, True


def voronoi_cells(*args, **kwargs):
    """``voronoi_steps`` run to the end: the ``Cells``."""
    return run(voronoi_steps(*args, **kwargs))


def voronoi_steps(seeds, low, high, box_tags, eps, first_k=24, bounds=None):
    """Voronoi cells of ``seeds`` inside the box [low, high], exact by the security radius.

    A generator: yields (cells finished, cells) after each clipping round; returns ``Cells``.

    ``box_tags`` (6,) tags the box faces (-x, +x, -y, +y, -z, +z). ``bounds``: optional
    (normals, offsets) of a convex solid inside the box; the cells still open after
    ``first_k`` rounds (those reaching far into the box's corners) are clipped to it then,
    which shrinks their security radius a lot (clipping order does not change the result);
    the caps take the tags ``bounds[2]`` when given, else the plane index.
    """
    seeds = np.asarray(seeds, float)
    n = len(seeds)
    bound_tags = bounds[2] if bounds is not None and len(bounds) > 2 else None
    working = box_cells(np.tile(low, (n, 1)), np.tile(high, (n, 1)), np.tile(box_tags, (n, 1)))
    if n == 1:
        return working
    finished = []
    alive = np.ones(n, bool)
    k = min(first_k, n - 1)
    neighbours, neighbour_distance = nearest_neighbours(seeds, np.arange(n), k)
    tags = np.full(n, INTERIOR, np.int64)
    round_index = 0
    complete = False
    while alive.any():
        if round_index == neighbours.shape[1]:
            if round_index >= n - 1 or complete:
                break  # every other seed has been used, or every one that can cut
            if bounds is not None and round_index == first_k:
                working = clip_to_planes(working, *bounds[:2], n, eps, plane_tags=bound_tags)
            neighbours, neighbour_distance, complete = _next_neighbours(
                working, seeds, alive, round_index, eps
            )
            continue
        radius = _farthest_corner_distance(working, seeds, n)
        done = alive & (neighbour_distance[:, round_index] >= 2.0 * radius)
        if done.any():
            finished.append(working.select(done))
            working = working.select(~done)
            alive &= ~done
        other = seeds[neighbours[:, round_index]]
        normals = other - seeds
        length = np.linalg.norm(normals, axis=1)
        length[length == 0] = 1.0
        normals /= length[:, None]
        offsets = np.einsum("ij,ij->i", normals, 0.5 * (seeds + other))
        working = clip_cells(working, normals, offsets, tags, alive, eps)
        round_index += 1
        yield n - int(alive.sum()), n
    finished.append(working)
    return Cells.concatenate(finished)
