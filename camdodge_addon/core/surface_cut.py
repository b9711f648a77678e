"""Convex cells cut to a convex solid given by its surface: cost ~ faces + cells.

Clipping each cell by every face plane of the source costs cells x faces (and a round per
plane). Here each cell meets only the source triangles near it (``box_pairs``), and the
fragment is assembled from two kinds of faces:

- outer faces: those triangles clipped by the cell's walls (Sutherland-Hodgman, batched
  over all pairs; a round applies each pair's next wall among those that cut its corners,
  so 2-4 rounds whatever the mesh size);
- inner faces: each cell wall cut to the solid. For a convex solid the cut wall is convex:
  the convex polygon of the wall's corners inside the solid and the clipped triangles'
  corners lying on the wall, sorted by angle around their centre.

A wall corner is inside the solid when it is inside the planes of the triangles that meet
the cell (exact for a convex solid: leaving the solid inside the cell means crossing one of
those); a cell no triangle meets is wholly inside or outside, decided by one point. Every
corner a clipped triangle shares with a cut wall is the same float (walls take their corners
from the clipped triangles), so welding by exact coordinates gives closed meshes.
"""

import numpy as np

from .box_pairs import overlapping_pairs
from .cells import INTERIOR, Cells, _cap_polygons, clip_cells, empty_cells
from .rows import cross, next_loops
from .steps import run


def kdop_bounds(points):
    """A 26-sided convex hull of ``points`` (faces, edges and corners of a box) as
    (normals, offsets, tags): early bounds for Voronoi cells, tagged INTERIOR."""
    directions = np.array(
        [(x, y, z) for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1) if x or y or z],
        float,
    )
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    offsets = (np.asarray(points, float) @ directions.T).max(axis=0)
    return directions, offsets, np.full(len(directions), INTERIOR, np.int64)


def polygon_planes_of(cells):
    """Unit normal (Newell) and offset of each polygon of ``cells``."""
    sizes = cells.polygon_sizes
    poly = np.repeat(np.arange(len(sizes)), sizes)
    following = next_loops(sizes)
    newell = cross(cells.corners, np.take(cells.corners, following, axis=0))
    normals = np.stack([np.bincount(poly, newell[:, k], len(sizes)) for k in range(3)], axis=1)
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    dots = np.einsum("ij,ij->i", cells.corners, normals[poly])
    return normals, np.bincount(poly, dots, len(sizes)) / sizes


def triangle_planes(triangles):
    normals = cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    return normals, np.einsum("ij,ij->i", normals, triangles[:, 0])


def _unique_corners(xyz, cell):
    """Distinct (cell, point) rows sorted by cell, and the row of each input corner."""
    order = np.lexsort((xyz[:, 2], xyz[:, 1], xyz[:, 0], cell))
    s_xyz, s_cell = xyz[order], cell[order]
    new = np.ones(len(order), bool)
    new[1:] = (s_cell[1:] != s_cell[:-1]) | np.any(s_xyz[1:] != s_xyz[:-1], axis=1)
    row = np.empty(len(order), np.int64)
    row[order] = np.cumsum(new) - 1
    return s_xyz[new], s_cell[new], row


def _height_over_planes(xyz, cell, plane_cell, plane_n, plane_h):
    """Per point: its largest signed distance over the planes of its own cell (> 0: outside
    one). Both sorted by cell; points whose cell has no plane get -inf. One matrix product
    per cell.
    """
    height = np.full(len(xyz), -np.inf)
    cells, plane_begin, plane_count = np.unique(plane_cell, return_index=True, return_counts=True)
    point_begin = np.searchsorted(cell, cells, side="left")
    point_end = np.searchsorted(cell, cells, side="right")
    for p0, k, c0, c1 in zip(
        plane_begin.tolist(),
        plane_count.tolist(),
        point_begin.tolist(),
        point_end.tolist(),
        strict=True,
    ):
        d = xyz[c0:c1] @ plane_n[p0 : p0 + k].T - plane_h[p0 : p0 + k]
        height[c0:c1] = d.max(axis=1)
    return height


def _wall_contacts(pair_xyz, pair_cell, table, wall_n, wall_h, eps, chunk=4096):
    """Per pair and wall slot: does the wall cut the triangle, does a corner lie on it; and
    per pair: is the triangle wholly outside one wall. Pairs sorted by cell; ``table``
    (n_cells, W) the wall ids of each cell, -1 for none. Few pairs a cell: all at once (a
    stacked matrix product per chunk, empty slots padded with a plane that never cuts or
    touches); many: one matrix product per cell."""
    n_pairs, n_slots = len(pair_cell), table.shape[1]
    cutting = np.zeros((n_pairs, n_slots), bool)
    near = np.zeros((n_pairs, n_slots), bool)
    away = np.zeros(n_pairs, bool)
    cells, begin, count = np.unique(pair_cell, return_index=True, return_counts=True)
    if n_pairs > 64 * len(cells):
        for cell, b, k in zip(cells.tolist(), begin.tolist(), count.tolist(), strict=True):
            slots = np.flatnonzero(table[cell] >= 0)
            w = table[cell, slots]
            d = (pair_xyz[b : b + k].reshape(-1, 3) @ wall_n[w].T - wall_h[w]).reshape(k, 3, -1)
            most, least, on = _over_corners(d, eps)
            cutting[b : b + k, slots] = most > eps
            near[b : b + k, slots] = on
            away[b : b + k] = (least > eps).any(axis=1)
        return cutting, near, away
    valid = table >= 0
    w = np.maximum(table, 0)
    table_n = np.where(valid[..., None], wall_n[w], 0.0).transpose(0, 2, 1).copy()
    table_h = np.where(valid, wall_h[w], 1.0)  # padding: d = -1
    for b in range(0, n_pairs, chunk):
        cell = pair_cell[b : b + chunk]
        d = np.matmul(pair_xyz[b : b + chunk], table_n[cell]) - table_h[cell][:, None, :]
        most, least, on = _over_corners(d, eps)
        cutting[b : b + chunk] = most > eps
        near[b : b + chunk] = on
        away[b : b + chunk] = (least > eps).any(axis=1)
    return cutting, near, away


def _over_corners(d, eps):
    """Over a triangle's 3 corners (axis 1 of ``d``): the largest and smallest distance, and
    is one within ``eps`` (elementwise: a reduction over a middle axis of 3 costs more)."""
    d0, d1, d2 = d[:, 0], d[:, 1], d[:, 2]
    on = np.abs(d0) <= eps
    on |= np.abs(d1) <= eps
    on |= np.abs(d2) <= eps
    return np.maximum(np.maximum(d0, d1), d2), np.minimum(np.minimum(d0, d1), d2), on


def _snap_corners(corners, corner_cell, candidate, points, point_cell, snap):
    """``corners`` with each ``candidate`` moved onto the nearest of its cell's ``points``
    when that is within ``snap``; and which moved. Both sorted by cell."""
    corners = corners.copy()
    moved = np.zeros(len(corners), bool)
    order = np.argsort(point_cell, kind="stable")
    points, point_cell = points[order], point_cell[order]
    cells = np.intersect1d(corner_cell[candidate], point_cell)  # only cells with both
    begin = np.searchsorted(point_cell, cells, side="left")
    end = np.searchsorted(point_cell, cells, side="right")
    first = np.searchsorted(corner_cell, cells, side="left")
    last = np.searchsorted(corner_cell, cells, side="right")
    for b, e, c0, c1 in zip(begin.tolist(), end.tolist(), first.tolist(), last.tolist(),
                            strict=True):  # fmt: skip
        rows = c0 + np.flatnonzero(candidate[c0:c1])
        d2 = ((corners[rows, None, :] - points[None, b:e, :]) ** 2).sum(axis=2)
        nearest = d2.argmin(axis=1)
        close = d2[np.arange(len(rows)), nearest] <= snap * snap
        corners[rows[close]] = points[b + nearest[close]]
        moved[rows[close]] = True
    return corners, moved


def merge_close_corners(cells, tolerance):
    """Corners of one cell closer than ``tolerance`` become one (the surface passing within
    float noise of a cell's edge or corner leaves such clusters); polygons left with fewer
    than three corners are dropped, repeated corners removed.

    Two points within ``tolerance`` share a box of edge 2 ``tolerance`` in at least one of
    the 8 grids offset by 0 or ``tolerance`` along each axis; points sharing a box are
    joined, and each takes its group's first point. Runs on the distinct points only.
    """
    xyz, cell = cells.corners, cells.corner_cell
    if not len(xyz):
        return cells
    points, point_cell, row = _unique_corners(xyz, cell)
    label = np.arange(len(points))
    origin = points.min(axis=0)
    for offset in np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)]):
        box = np.floor((points - origin + offset * tolerance) / (2.0 * tolerance))
        box = box.astype(np.int64)  # below 2^31 for tolerances above 1e-9 of the extent
        first_key = (point_cell << 31) | box[:, 0]
        second_key = (box[:, 1] << 31) | box[:, 2]
        order = np.lexsort((second_key, first_key))
        same = (first_key[order[1:]] == first_key[order[:-1]]) & (
            second_key[order[1:]] == second_key[order[:-1]]
        )
        if not same.any():
            continue
        while True:  # a box's members all take its smallest label
            pair = np.flatnonzero(same)
            a, b = order[pair], order[pair + 1]
            low = np.minimum(label[a], label[b])
            new = label.copy()
            np.minimum.at(new, a, low)
            np.minimum.at(new, b, low)
            new = new[new]
            if np.array_equal(new, label):
                break
            label = new
    if np.array_equal(label, np.arange(len(points))):
        return cells
    corner_label = label[row]
    xyz = points[corner_label]
    sizes = cells.polygon_sizes
    starts = cells.polygon_starts
    following = next_loops(sizes)
    keep = corner_label != corner_label[following]  # drop a corner repeated by the next
    new_sizes = np.add.reduceat(keep.astype(np.int64), starts)
    valid = new_sizes >= 3
    keep &= np.repeat(valid, sizes)
    return Cells(xyz[keep], new_sizes[valid], cells.polygon_cell[valid], cells.polygon_tag[valid])


def cut_to_convex_solid(*args, **kwargs):
    """``cut_to_convex_steps`` run to the end: the cut ``Cells``."""
    return run(cut_to_convex_steps(*args, **kwargs))


def cut_to_convex_steps(
    cells, n_cells, triangles, triangle_tags, triangle_plane, inside, eps, snap=None
):
    """The convex ``cells`` intersected with the convex solid bounded by ``triangles``.

    A generator: yields (parts done, parts) between its parts; returns the ``Cells``.

    ``triangles`` (T, 3, 3): the solid's surface, counter-clockwise seen from outside;
    ``triangle_tags`` (T,) become the tags of the outer faces cut from them;
    ``triangle_plane`` (T,): the same id for triangles in one plane. Cell walls
    tagged ``>= 0`` lie in a plane of the solid (bounding-box walls on its surface): the
    solid is inside them, they do not cut and the triangles there give the faces.
    ``inside(points) -> bool mask`` decides the cells that no triangle meets. ``snap``
    (default 30 eps, above float32 noise): how near two corners of a cell must be to merge.
    """
    snap = 30.0 * eps if snap is None else snap
    if not len(cells.polygon_sizes):
        return cells
    cells = cells.sorted_by_cell()
    wall_cell, wall_tag = cells.polygon_cell, cells.polygon_tag
    wall_n, wall_h = polygon_planes_of(cells)
    first = np.searchsorted(wall_cell, np.arange(n_cells + 1))
    rank = np.arange(len(wall_cell)) - first[wall_cell]
    table = np.full((n_cells, int(np.diff(first).max())), -1, np.int64)
    cuts = wall_tag < 0
    table[wall_cell[cuts], rank[cuts]] = np.flatnonzero(cuts)

    corner_cell = cells.corner_cell
    corners, corner_owner, corner_row = _unique_corners(cells.corners, corner_cell)
    present, start = np.unique(corner_owner, return_index=True)
    cell_low = np.minimum.reduceat(corners, start, axis=0) - eps
    cell_high = np.maximum.reduceat(corners, start, axis=0) + eps
    a, pair_tri = overlapping_pairs(cell_low, cell_high, triangles.min(1), triangles.max(1))
    pair_cell = present[a]
    yield 1, 4

    # Outer faces: the triangles near each cell clipped by its walls, all pairs at once.
    # Only the walls that cut a pair's triangle can cut what is left of it, so a round
    # applies each pair's next cutting wall: a few rounds, on the pairs that need them.
    pair_xyz = triangles[pair_tri]
    cutting, near, away = _wall_contacts(pair_xyz, pair_cell, table, wall_n, wall_h, eps)
    keep = ~away
    pair_cell, pair_tri, pair_xyz = pair_cell[keep], pair_tri[keep], pair_xyz[keep]
    cutting, near = cutting[keep], near[keep]
    walls = table[pair_cell]
    n_pairs = len(pair_cell)
    soup = Cells(
        pair_xyz.reshape(-1, 3),
        np.full(n_pairs, 3, np.int64),
        np.arange(n_pairs, dtype=np.int64),
        np.asarray(triangle_tags, np.int64)[pair_tri],
    )
    order = np.argsort(~cutting, axis=1, kind="stable")
    n_cuts = cutting.sum(axis=1)
    no_tags = np.zeros(n_pairs, np.int64)
    for r in range(int(n_cuts.max(initial=0))):
        wall = np.take_along_axis(walls, order[:, r : r + 1], axis=1)[:, 0]
        active = n_cuts > r
        w = np.maximum(wall, 0)
        soup = clip_cells(soup, wall_n[w], wall_h[w], no_tags, active, eps, with_caps=False)
    yield 2, 4
    meeting = np.unique(soup.polygon_cell)  # pairs whose triangle reaches into the cell

    # Which wall corners are inside the solid: test them against each plane meeting the cell.
    plane_key = pair_cell[meeting] * (int(triangle_plane.max()) + 1)
    plane_key += triangle_plane[pair_tri[meeting]]
    _, one = np.unique(plane_key, return_index=True)  # one triangle per (cell, plane)
    plane_n, plane_h = triangle_planes(triangles[pair_tri[meeting[one]]])
    height = _height_over_planes(corners, corner_owner, pair_cell[meeting[one]], plane_n, plane_h)
    outside = height > eps
    untouched = np.ones(n_cells, bool)
    untouched[pair_cell[meeting]] = False
    lonely = untouched[present]
    if lonely.any():
        centre = (
            np.add.reduceat(corners, start, axis=0)
            / np.diff(np.append(start, len(corners)))[:, None]
        )
        gone = np.zeros(n_cells, bool)
        gone[present[lonely]] = ~inside(centre[lonely])
        outside |= gone[corner_owner]
    # Corners on a wall in the solid's plane are left to the clipped triangles there, which
    # have them as (not bitwise equal) corners of their own.
    on_surface = np.zeros(len(corners), bool)
    on_surface[corner_row[np.repeat(~cuts, cells.polygon_sizes)]] = True
    corner_inside = ~(outside | on_surface)[corner_row]  # per corner of ``cells``

    # Clipped triangle corners on each wall of their cell (only cut or touching pairs have).
    touching = (n_cuts > 0) | near.any(axis=1)
    corner_pair = soup.corner_cell
    look = np.flatnonzero(touching[corner_pair])
    xyz = soup.corners[look]
    around = walls[corner_pair[look]]
    w = np.maximum(around, 0)
    d = np.einsum("ik,iwk->iw", xyz, wall_n[w]) - wall_h[w]
    hit_corner, hit_slot = np.nonzero((around >= 0) & (np.abs(d) <= eps))
    # Cells where the surface passes within float noise of an edge or a corner (not on it):
    # the only ones that can hold corners too close to weld by exact coordinates.
    near = (around >= 0) & (np.abs(d) <= snap)
    noisy = np.zeros(n_cells, bool)
    noisy[pair_cell[corner_pair[look[(near.sum(1) >= 2) & (near & (np.abs(d) > eps)).any(1)]]]] = (
        True
    )
    noisy[corner_owner[np.abs(height) <= snap]] = True
    on_wall = around[hit_corner, hit_slot]
    on_xyz = [xyz[hit_corner]]

    # A wall corner within ``snap`` of a clipped triangle's corner on a wall of its cell
    # (the surface passing through the cell's corner, not bitwise) takes that point's
    # coordinates, so the caps and the triangles meet there in one vertex.
    # Only a corner within ``snap`` of the surface can be that near a point on it: inside
    # the solid and (p on the plane of its triangle, which meets the cell) height >= -snap.
    close = ~outside & (np.abs(height) <= snap)
    corner_xyz, moved = _snap_corners(
        corners, corner_owner, close, on_xyz[0], wall_cell[on_wall], snap
    )
    wall_corners = corner_xyz[corner_row]

    yield 3, 4
    # Inner faces: whole walls inside the solid stay; partly inside ones are rebuilt.
    wall_of_corner = np.repeat(np.arange(len(wall_cell)), cells.polygon_sizes)
    starts = cells.polygon_starts
    all_in = np.logical_and.reduceat(corner_inside, starts) & cuts
    touched = np.zeros(len(wall_cell), bool)
    touched[on_wall] = True
    touched[wall_of_corner[moved[corner_row]]] = True
    whole = all_in & ~touched
    partial = cuts & ~whole
    take = partial[wall_of_corner] & corner_inside
    cap_xyz = np.concatenate([wall_corners[take], *on_xyz])
    cap_wall = np.concatenate([wall_of_corner[take], on_wall])
    caps = _cap_polygons(cap_xyz, cap_wall, wall_n, np.full(len(wall_cell), INTERIOR))
    caps.polygon_cell = wall_cell[caps.polygon_cell]
    surface = Cells(soup.corners, soup.polygon_sizes, pair_cell[soup.polygon_cell],
                    soup.polygon_tag)  # fmt: skip
    whole_walls = Cells(cells.corners[np.repeat(whole, cells.polygon_sizes)],
                        cells.polygon_sizes[whole], wall_cell[whole], wall_tag[whole])  # fmt: skip
    result = Cells.concatenate([surface, whole_walls, caps])
    if noisy.any():
        result = Cells.concatenate(
            [result.select(~noisy), merge_close_corners(result.select(noisy), snap)]
        )
    return result if len(result.polygon_sizes) else empty_cells()
