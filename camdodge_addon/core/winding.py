"""Generalized winding numbers: exact, and in time ~ points x (clusters + nearby triangles).

The exact sum over every triangle (``exact_winding_numbers``) costs points x triangles. Here
the triangles are grouped into spatial clusters; a cluster far from a point (beyond
``far`` times its radius) counts as one dipole, its area vector seen from the point
(the first term of Barill et al.'s fast winding numbers, 2018); near clusters count
triangle by triangle. The inside test only needs the side of 1/2, so the points the
approximation leaves near 1/2 are summed exactly.
"""

import numpy as np

from .rows import cross
from .solid import fan_triangle_polygons, fan_triangles

# Triangles per cluster (a grid box holds about this many).
PER_CLUSTER = 32
# Below this many point-triangle pairs the exact sum is as fast.
EXACT_PAIRS = 1 << 16


def _clusters(triangles, per_cluster):
    """Triangles ordered by cluster (a grid over their centres), and each cluster's start,
    centre, radius and area vector."""
    centres = triangles.mean(axis=1)
    low, high = centres.min(axis=0), centres.max(axis=0)
    # A surface fills ~n^2 of an n^3 grid's boxes: n ~ sqrt(T / per_cluster).
    n = max(1, int(np.sqrt(len(triangles) / per_cluster)))
    box = np.minimum(((centres - low) / np.maximum(high - low, 1e-300) * n).astype(np.int64), n - 1)
    key = (box[:, 0] * n + box[:, 1]) * n + box[:, 2]
    order = np.argsort(key, kind="stable")
    key = key[order]
    triangles = triangles[order]
    start = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    area = 0.5 * cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    weight = np.linalg.norm(area, axis=1) + 1e-300
    centre = (
        np.add.reduceat(triangles.mean(axis=1) * weight[:, None], start)
        / np.add.reduceat(weight, start)[:, None]
    )
    cluster = np.repeat(np.arange(len(start)), np.diff(np.r_[start, len(triangles)]))
    reach = np.linalg.norm(triangles - centre[cluster][:, None, :], axis=2).max(axis=1)
    radius = np.maximum.reduceat(reach, start)
    return triangles, start, centre, radius, np.add.reduceat(area, start)


def _solid_angles(a, b, c):
    """Solid angle of triangles seen from points (Van Oosterom-Strackee): ``a``, ``b``,
    ``c`` are the (x, y, z) components of the corners relative to the points, any shape
    that broadcasts."""
    (ax, ay, az), (bx, by, bz), (cx, cy, cz) = a, b, c
    la = np.sqrt(ax * ax + ay * ay + az * az)
    lb = np.sqrt(bx * bx + by * by + bz * bz)
    lc = np.sqrt(cx * cx + cy * cy + cz * cz)
    det = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
    den = la * lb * lc
    den += (ax * bx + ay * by + az * bz) * lc
    den += (bx * cx + by * cy + bz * cz) * la
    den += (cx * ax + cy * ay + cz * az) * lb
    return 2.0 * np.arctan2(det, den)


def _pair_solid_angles(points, triangles):
    """Solid angle of each triangle (n, 3, 3) seen from each point (n, 3), pairwise."""
    return _solid_angles(*((triangles[:, k] - points).T for k in range(3)))


def exact_winding_numbers(points, triangles, budget=1 << 20):
    """Generalized winding number of each point: the solid angle of the oriented triangles
    seen from it over 4 pi. 1 inside a closed shell, 0 outside, their sum where shells
    overlap, about 1/2 across a hole's opening. (On (points, triangles) blocks, coordinate
    by coordinate: no pair lists, no copies of either.)"""
    points = np.asarray(points, float)
    corner = [[np.ascontiguousarray(t) for t in np.asarray(triangles, float)[:, k].T]
              for k in range(3)]  # fmt: skip
    total = np.zeros(len(points))
    chunk = max(1, budget // max(len(corner[0][0]), 1))
    for begin in range(0, len(points), chunk):
        p = points[begin : begin + chunk].T[:, :, None]  # (3, P, 1)
        angles = _solid_angles(*([c[j] - p[j] for j in range(3)] for c in corner))
        total[begin : begin + chunk] = angles.sum(axis=1)
    return total / (4.0 * np.pi)


def winding_numbers(
    points, triangles, per_cluster=PER_CLUSTER, far=3.0, budget=1 << 21, clusters=None
):
    """Approximate generalized winding numbers (see the module's text). ``clusters``: those
    of ``triangles`` (``_clusters``) when the caller keeps them between calls."""
    points = np.asarray(points, float)
    triangles = np.asarray(triangles, float)
    if len(points) * len(triangles) <= EXACT_PAIRS or len(triangles) < 4 * per_cluster:
        return exact_winding_numbers(points, triangles)
    triangles, start, centre, radius, area = clusters or _clusters(triangles, per_cluster)
    count = np.diff(np.r_[start, len(triangles)])
    total = np.zeros(len(points))
    chunk = max(1, budget // len(start))
    for begin in range(0, len(points), chunk):
        p = points[begin : begin + chunk]
        offset = centre[None, :, :] - p[:, None, :]  # (P, K, 3)
        distance = np.sqrt(np.einsum("pkj,pkj->pk", offset, offset))
        near = distance <= far * radius[None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            dipole = np.einsum("pkj,kj->pk", offset, area) / distance**3
        total[begin : begin + chunk] = np.where(near, 0.0, dipole).sum(axis=1)
        point, cluster = np.nonzero(near)
        repeats = count[cluster]
        pair_point = np.repeat(point, repeats)
        first = np.repeat(start[cluster] - (np.cumsum(repeats) - repeats), repeats)
        pair_triangle = first + np.arange(len(pair_point))
        for lo in range(0, len(pair_point), budget):
            sl = slice(lo, lo + budget)
            angles = _pair_solid_angles(p[pair_point[sl]], triangles[pair_triangle[sl]])
            total[begin : begin + chunk] += np.bincount(pair_point[sl], angles, len(p))
    return total / (4.0 * np.pi)


def inside_by_winding(points, triangles, doubt=0.2):
    """Points inside the solid the artist sees: winding number at least 1/2 (robust to
    holes, separate and overlapping shells); those within ``doubt`` of 1/2 after the
    approximation are decided by the exact sum."""
    return inside_test(triangles, doubt)(points)


def inside_test(triangles, doubt=0.2):
    """``inside_by_winding`` for one mesh and many calls: its clusters are made once."""
    triangles = np.asarray(triangles, float)
    clusters = _clusters(triangles, PER_CLUSTER) if len(triangles) >= 4 * PER_CLUSTER else None

    def inside(points):
        points = np.asarray(points, float)
        w = winding_numbers(points, triangles, clusters=clusters)
        unsure = np.flatnonzero(np.abs(w - 0.5) < doubt)
        if len(unsure):
            w[unsure] = exact_winding_numbers(points[unsure], triangles)
        return w >= 0.5

    return inside


def internal_faces(co, loop_vertices, polygon_sizes, loop_edges, n_edges):
    """Faces inside the solid on an edge with three or more faces: the wall modelled inside
    a box, which no Boolean's union removes (each side of it is inside). Its own winding
    jump cancels in the mean of the winding numbers just in front of and behind it (at its
    largest fan triangle's centre): about 1 for such a face, 1/2 for a face of the surface,
    0 for a fin outside; it jumps by 1 across such a face, by 2 across two shells' faces
    lying in one plane."""
    sizes = np.asarray(polygon_sizes)
    uses = np.bincount(loop_edges, minlength=n_edges)
    polygon = np.repeat(np.arange(len(sizes)), sizes)
    suspects = np.unique(polygon[uses[loop_edges] >= 3])
    internal = np.zeros(len(sizes), bool)
    if not len(suspects):
        return internal
    co = np.asarray(co, float)
    triangles = co[fan_triangles(np.asarray(loop_vertices), sizes)]
    owner = fan_triangle_polygons(sizes)
    n = cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    area = np.linalg.norm(n, axis=1)
    largest = np.zeros(len(sizes), np.int64)
    order = np.lexsort((area, owner))  # by polygon, largest last
    largest[owner[order]] = order
    t = largest[suspects]
    centre = triangles[t].mean(axis=1)
    normal = n[t] / np.maximum(area[t], 1e-300)[:, None]
    step = 1e-4 * float(np.linalg.norm(co.max(axis=0) - co.min(axis=0)))
    around = winding_numbers(np.concatenate([centre + step * normal, centre - step * normal]),
                             triangles)  # fmt: skip
    front, back = around[: len(suspects)], around[len(suspects) :]
    # Two shells' faces in one plane (boxes sharing a side) jump by 2 there, from outside
    # both to inside both: not a wall inside.
    internal[suspects] = (np.abs(0.5 * (front + back) - 1.0) < 0.25) & (np.abs(front - back) < 1.5)
    return internal
