"""Colour classes of Voronoi cells: cells of one class do not touch, so one Boolean can cut
a whole class at once and its pieces still tell which cell they came from.

A corner of cell i touches cell j when it lies on (within ``tolerance`` of) the bisector
plane of their reference points: Voronoi cells clipped to shared bounds meet exactly there.
Grid boxes are the Voronoi cells of their centres, so the same test serves them.
"""

import numpy as np


def touching_pairs(corners, corner_cell, reference, tolerance, budget=1 << 22):
    """Pairs (i, j), i < j, of cells that share a point; ``corners`` (C, 3) of the cells,
    ``reference`` (N, 3) their seeds or box centres."""
    corners = np.asarray(corners, float)
    reference = np.asarray(reference, float)
    squared = np.einsum("ij,ij->i", reference, reference)
    found = []
    chunk = max(1, budget // max(len(reference), 1))
    for begin in range(0, len(corners), chunk):
        xyz = corners[begin : begin + chunk]
        own = corner_cell[begin : begin + chunk]
        # |x - r_j|^2 - |x - r_i|^2 over 2 |r_j - r_i|: x's distance beyond the bisector.
        gap = squared[None, :] - squared[own][:, None] - 2.0 * xyz @ reference.T
        gap += 2.0 * np.einsum("ij,ij->i", xyz, reference[own])[:, None]
        spacing = np.linalg.norm(reference[None, :] - reference[own][:, None], axis=2)
        corner, other = np.nonzero(gap <= 2.0 * tolerance * spacing)
        keep = other != own[corner]
        found.append(np.stack([own[corner[keep]], other[keep]], axis=1))
    if not found:
        return np.zeros((0, 2), np.int64)
    pairs = np.sort(np.concatenate(found), axis=1)
    return np.unique(pairs, axis=0) if len(pairs) else pairs.reshape(0, 2)


def greedy_colours(n_cells, pairs):
    """A colour per cell, neighbours (``pairs``) never sharing one; the most connected
    cells are coloured first (Welsh-Powell), which keeps the classes few (7-9 for random
    Voronoi cells)."""
    neighbours = [[] for _ in range(n_cells)]
    for i, j in np.asarray(pairs, np.int64).tolist():
        neighbours[i].append(j)
        neighbours[j].append(i)
    colour = np.full(n_cells, -1, np.int64)
    for cell in sorted(range(n_cells), key=lambda c: -len(neighbours[c])):
        used = {int(colour[o]) for o in neighbours[cell]}
        c = 0
        while c in used:
            c += 1
        colour[cell] = c
    return colour


def nearest_member(points, members, reference, budget=1 << 22):
    """For each point, the cell among ``members`` whose reference point is nearest: the
    cell of the class that holds it (the class's cells are apart, each convex)."""
    points = np.asarray(points, float)
    members = np.asarray(members, np.int64)
    ref = np.asarray(reference, float)[members]
    owner = np.empty(len(points), np.int64)
    chunk = max(1, budget // max(len(members), 1))
    for begin in range(0, len(points), chunk):
        p = points[begin : begin + chunk]
        d = np.einsum("ij,ij->i", ref, ref)[None, :] - 2.0 * p @ ref.T
        owner[begin : begin + chunk] = members[np.argmin(d, axis=1)]
    return owner
