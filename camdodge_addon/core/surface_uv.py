"""Outer faces of fragments take the source's UVs: affine UV map per source polygon."""

import numpy as np

from .rows import cross, plane_basis


def fit_uv_maps(co, loop_vertices, polygon_sizes, loop_uv, normals):
    """Affine UV map of each source polygon: ``uv = [(p-o).u, (p-o).v, 1] @ W``.

    Returns (origin, u, v, W) per polygon; exact for polygons whose UVs are affine.
    """
    co = np.asarray(co, float)
    sizes = np.asarray(polygon_sizes)
    starts = np.cumsum(sizes) - sizes
    poly = np.repeat(np.arange(len(sizes)), sizes)
    origin = co[loop_vertices[starts]]
    u, v = plane_basis(normals)
    rel = co[loop_vertices] - origin[poly]
    design = np.stack(
        [np.einsum("ij,ij->i", rel, u[poly]), np.einsum("ij,ij->i", rel, v[poly]),
         np.ones(len(rel))], axis=1
    )  # fmt: skip
    gram = np.zeros((len(sizes), 3, 3))
    np.add.at(gram, poly, design[:, :, None] * design[:, None, :])
    rhs = np.zeros((len(sizes), 3, 2))
    np.add.at(rhs, poly, design[:, :, None] * np.asarray(loop_uv, float)[:, None, :])
    gram += np.eye(3) * 1e-12
    weights = np.linalg.solve(gram, rhs)
    return origin, u, v, weights


def evaluate_uv(points, polygon, uv_maps):
    origin, u, v, weights = uv_maps
    rel = points - origin[polygon]
    design = np.stack(
        [np.einsum("ij,ij->i", rel, u[polygon]), np.einsum("ij,ij->i", rel, v[polygon]),
         np.ones(len(rel))], axis=1
    )  # fmt: skip
    return np.einsum("ij,ijk->ik", design, weights[polygon])


def barycentric_uv(points, corners, corner_uv):
    """UV of each point in its triangle: ``corners`` (n, 3, 3), ``corner_uv`` (n, 3, 2)."""
    return np.einsum("ik,ikj->ij", _barycentric(points, corners), corner_uv)


def nearest_polygon_on_plane(points, plane_of_point, plane_of_polygon, polygon_centroids):
    """For points on source planes: the source polygon of that plane nearest to each point."""
    result = np.empty(len(points), np.int64)
    order = np.argsort(plane_of_polygon, kind="stable")
    sorted_planes = plane_of_polygon[order]
    bounds = np.searchsorted(sorted_planes, np.arange(sorted_planes.max() + 2))
    counts = np.diff(bounds)
    single = counts[plane_of_point] == 1
    result[single] = order[bounds[plane_of_point[single]]]
    for plane in np.unique(plane_of_point[~single]):
        pts = np.flatnonzero(plane_of_point == plane)
        candidates = order[bounds[plane] : bounds[plane + 1]]
        d2 = ((points[pts, None, :] - polygon_centroids[None, candidates, :]) ** 2).sum(-1)
        result[pts] = candidates[np.argmin(d2, axis=1)]
    return result


def uv_on_polygons(points, polygon, co, loop_vertices, sizes, loop_uv):
    """UV of each point on its source ``polygon`` by mean value coordinates (Floater), the
    interpolation Blender's own Boolean uses: a polygon's corners get their UVs exactly,
    and concave or bent polygons need no choice of diagonal."""
    points = np.asarray(points, float)
    if not len(points):
        return np.zeros((0, 2))
    sizes = np.asarray(sizes)
    k = sizes[polygon]
    pair_point = np.repeat(np.arange(len(points)), k)
    group = np.cumsum(k) - k
    local = np.arange(len(pair_point)) - group[pair_point]
    first = (np.cumsum(sizes) - sizes)[polygon][pair_point]
    loop = first + local
    loop_next = first + (local + 1) % k[pair_point]
    d = np.take(co, loop_vertices[loop], axis=0) - np.take(points, pair_point, axis=0)
    d_next = np.take(co, loop_vertices[loop_next], axis=0) - np.take(points, pair_point, axis=0)
    crossed = cross(d, d_next)
    normal = np.stack([np.bincount(pair_point, crossed[:, j], len(points)) for j in range(3)], 1)
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    sine = np.einsum("ij,ij->i", crossed, np.take(normal, pair_point, axis=0))
    r = np.sqrt(np.einsum("ij,ij->i", d, d))
    r_next = np.sqrt(np.einsum("ij,ij->i", d_next, d_next))
    cosine = np.einsum("ij,ij->i", d, d_next)
    span = np.maximum.reduceat(np.maximum(r, r_next), group) if len(group) else np.zeros(0)
    tiny = 1e-7 * span[pair_point]
    on_edge = (np.abs(sine) <= 1e-7 * r * r_next) & (cosine < 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        half_tan = np.where(on_edge, 0.0, sine / (r * r_next + cosine))
        previous = group[pair_point] + (local - 1) % k[pair_point]
        weight = (half_tan[previous] + half_tan) / r
        uv = (
            np.stack(
                [
                    np.bincount(pair_point, weight * loop_uv[loop][:, j], len(points))
                    for j in (0, 1)
                ],
                1,
            )
            / np.bincount(pair_point, weight, len(points))[:, None]
        )
    # On an edge: along it; at a corner: its UV (mean value weights are singular there).
    edge = np.flatnonzero(on_edge & (r > tiny) & (r_next > tiny))
    t = (r[edge] / (r[edge] + r_next[edge]))[:, None]
    uv[pair_point[edge]] = (1 - t) * loop_uv[loop[edge]] + t * loop_uv[loop_next[edge]]
    corner = np.flatnonzero(r <= tiny)
    uv[pair_point[corner]] = loop_uv[loop[corner]]
    return uv


def _barycentric(points, corners):
    """(n, 3) barycentric weights of ``points`` in triangles ``corners`` (n, 3, 3)."""
    e1 = corners[:, 1] - corners[:, 0]
    e2 = corners[:, 2] - corners[:, 0]
    rel = points - corners[:, 0]
    d11, d12, d22 = (np.einsum("ij,ij->i", x, y) for x, y in ((e1, e1), (e1, e2), (e2, e2)))
    r1, r2 = np.einsum("ij,ij->i", rel, e1), np.einsum("ij,ij->i", rel, e2)
    det = d11 * d22 - d12 * d12
    det = np.where(det != 0, det, 1.0)
    w1 = (d22 * r1 - d12 * r2) / det
    w2 = (d11 * r2 - d12 * r1) / det
    return np.stack([1.0 - w1 - w2, w1, w2], axis=1)
