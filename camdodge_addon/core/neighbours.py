"""Exact k nearest neighbours of points without scipy (Z-order chunks, growing boxes)."""

import numpy as np


def _morton_code(cell):
    """Interleave the bits of three 10-bit integer coordinates (Z-order)."""
    codes = np.zeros(len(cell), np.int64)
    for axis in range(3):
        x = cell[:, axis].astype(np.int64) & 0x3FF
        x = (x | (x << 16)) & 0x030000FF
        x = (x | (x << 8)) & 0x0300F00F
        x = (x | (x << 4)) & 0x030C30C3
        x = (x | (x << 2)) & 0x09249249
        codes |= x << axis
    return codes


def nearest_neighbours(points, query, k, chunk=256):
    """Indices and distances of the ``k`` nearest other points for each ``query`` index.

    No scipy k-d tree: queries are taken in Z-order chunks that are compact in space; each
    chunk is compared only with the points inside its bounding box grown by a margin, and a
    result counts only when its k-th distance fits inside that box (else the margin
    doubles), so the answer is exact while the work stays near O(n k).
    """
    points = np.asarray(points, float)
    query = np.asarray(query, np.int64)
    n = len(points)
    k = min(k, n - 1)
    indices = np.empty((len(query), k), np.int64)
    distances = np.empty((len(query), k))
    if not len(query) or k <= 0:
        return indices, distances
    low, high = points.min(axis=0), points.max(axis=0)
    extent = float((high - low).max()) or 1.0
    cell = np.clip((points[query] - low) / extent * 1023, 0, 1023).astype(np.int64)
    order = np.argsort(_morton_code(cell), kind="stable")
    first_margin = extent * (2.0 * k / n) ** (1.0 / 3.0)
    for begin in range(0, len(query), chunk):
        slots = order[begin : begin + chunk]
        margin = first_margin
        while len(slots):
            q_index = query[slots]
            q = points[q_index]
            box_low, box_high = q.min(axis=0) - margin, q.max(axis=0) + margin
            candidates = np.flatnonzero(np.all((points >= box_low) & (points <= box_high), 1))
            everything = len(candidates) == n
            if len(candidates) <= k and not everything:
                margin *= 2.0
                continue
            c = points[candidates]
            d2 = ((q[:, None, :] - c[None, :, :]) ** 2).sum(axis=2)
            d2[q_index[:, None] == candidates[None, :]] = np.inf
            if k < len(candidates) - 1:
                part = np.argpartition(d2, k - 1, axis=1)[:, :k]
            else:
                part = np.argsort(d2, axis=1)[:, :k]
            part_d2 = np.take_along_axis(d2, part, axis=1)
            by_distance = np.argsort(part_d2, axis=1, kind="stable")
            part = np.take_along_axis(part, by_distance, axis=1)
            kth = np.sqrt(part_d2.max(axis=1))
            room = np.minimum((q - box_low).min(axis=1), (box_high - q).min(axis=1))
            exact = everything | (kth <= room)
            done = slots[exact]
            indices[done] = candidates[part[exact]]
            distances[done] = np.sqrt(np.take_along_axis(part_d2, by_distance, axis=1)[exact])
            slots = slots[~exact]
            margin *= 2.0
    return indices, distances
