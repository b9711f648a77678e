"""Convex cells by half-space clipping: Voronoi and grid fracture without Blender.

A batch of convex polyhedra ("cells") is one polygon soup: each polygon's corners are
stored in order (counter-clockwise seen from outside) and the polygons of all cells share
flat arrays. A clipping round cuts every cell by its own plane at once (Sutherland-Hodgman
on all polygons of the cut cells, then one cap polygon per cut cell), so Python loops over
rounds (about the number of neighbours a cell has), never over cells.

Exactness. A Voronoi cell is clipped by the bisectors of its seed's nearest neighbours in
order of distance until the next neighbour is at least twice as far as the cell's farthest
vertex (the "security radius": a farther bisector cannot touch the cell). Vertices are
classified against a plane with a tolerance ``eps``; intersection points are computed from
the inside end of an edge, so both polygons that share the edge get bitwise the same point
and welding by exact coordinates gives closed manifold meshes.

Polygon tags: ``>= 0`` a surface plane of the source mesh (an outer face), ``INTERIOR`` a
wall between cells (or a bounding-box wall that is not on the surface).
"""

from dataclasses import dataclass

import numpy as np

from .rows import next_loops, plane_basis, put_rows

INTERIOR = -1

# Box corner i has x = bit 0, y = bit 1, z = bit 2; faces counter-clockwise seen from
# outside, in the order -x, +x, -y, +y, -z, +z.
_BOX_FACES = np.array(
    [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]]
)
_BOX_CORNER_BITS = np.array([[(i >> axis) & 1 for axis in range(3)] for i in range(8)])
BOX_NORMALS = np.array(
    [[-1.0, 0, 0], [1.0, 0, 0], [0, -1.0, 0], [0, 1.0, 0], [0, 0, -1.0], [0, 0, 1.0]]
)


@dataclass
class Cells:
    """Convex polyhedra as a polygon soup; ``polygon_cell`` holds global cell indices."""

    corners: np.ndarray  # (C, 3) float64, polygon after polygon
    polygon_sizes: np.ndarray  # (P,) int64
    polygon_cell: np.ndarray  # (P,) int64
    polygon_tag: np.ndarray  # (P,) int64

    @property
    def polygon_starts(self):
        return np.cumsum(self.polygon_sizes) - self.polygon_sizes

    @property
    def corner_cell(self):
        return np.repeat(self.polygon_cell, self.polygon_sizes)

    def select(self, cell_mask):
        """The polygons of the cells where ``cell_mask`` (indexed by cell) is True."""
        keep = cell_mask[self.polygon_cell]
        return Cells(
            np.compress(np.repeat(keep, self.polygon_sizes), self.corners, axis=0),
            self.polygon_sizes[keep],
            self.polygon_cell[keep],
            self.polygon_tag[keep],
        )

    def sorted_by_cell(self):
        order = np.argsort(self.polygon_cell, kind="stable")
        return Cells(np.take(self.corners, self.corners_of(order), axis=0),
                     self.polygon_sizes[order], self.polygon_cell[order],
                     self.polygon_tag[order])  # fmt: skip

    def corners_of(self, polygons):
        """Indices of the corners of ``polygons``, polygon after polygon."""
        sizes = self.polygon_sizes[polygons]
        first = self.polygon_starts[polygons] - (np.cumsum(sizes) - sizes)
        return np.repeat(first, sizes) + np.arange(sizes.sum())

    @staticmethod
    def concatenate(parts):
        parts = [p for p in parts if len(p.polygon_sizes)]
        if not parts:
            return empty_cells()
        return Cells(
            np.concatenate([p.corners for p in parts]),
            np.concatenate([p.polygon_sizes for p in parts]),
            np.concatenate([p.polygon_cell for p in parts]),
            np.concatenate([p.polygon_tag for p in parts]),
        )


def empty_cells():
    return Cells(
        np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64)
    )


def box_cells(lows, highs, face_tags):
    """One box cell per row of ``lows``/``highs`` (n, 3); ``face_tags`` (n, 6) tag per face."""
    lows = np.asarray(lows, float)
    highs = np.asarray(highs, float)
    n = len(lows)
    # (n, 8, 3) corner coordinates; both faces meeting at a corner copy the same floats.
    box_corners = np.where(_BOX_CORNER_BITS[None, :, :] == 1, highs[:, None, :], lows[:, None, :])
    corners = box_corners[:, _BOX_FACES.ravel(), :].reshape(-1, 3)
    return Cells(
        corners,
        np.full(6 * n, 4, np.int64),
        np.repeat(np.arange(n, dtype=np.int64), 6),
        np.asarray(face_tags, np.int64).reshape(-1),
    )


def clip_cells(cells, normals, offsets, tags, active, eps, with_caps=True):
    """Cut each cell c with ``active[c]`` by the half-space ``normals[c] . x <= offsets[c]``.

    ``normals``/``offsets``/``tags``/``active`` are indexed by global cell index; the new
    cap polygon of cell c gets ``tags[c]``. Cells cut away entirely lose all polygons.
    ``with_caps=False`` clips open polygons (surface pieces): no cap is made.
    """
    if not len(cells.polygon_sizes):
        return cells
    corner_cell = cells.corner_cell
    xyz = cells.corners
    # Row gathers of (n, 3) arrays go through np.take / np.compress: numpy's fancy
    # indexing costs several times more on arrays this size (same values either way).
    distance = xyz[:, 0] * normals[:, 0][corner_cell]
    distance += xyz[:, 1] * normals[:, 1][corner_cell]
    distance += xyz[:, 2] * normals[:, 2][corner_cell]
    distance -= offsets[corner_cell]
    distance[~active[corner_cell]] = -np.inf
    outside = distance > eps
    if not outside.any():
        return cells
    cut = np.zeros(len(active), bool)
    cut[corner_cell[outside]] = True
    untouched = cells.select(~cut)

    # Work on the polygons of the cut cells only.
    poly_cut = cut[cells.polygon_cell]
    corner_cut = np.repeat(poly_cut, cells.polygon_sizes)
    xyz = np.compress(corner_cut, xyz, axis=0)
    d = distance[corner_cut]
    sizes = cells.polygon_sizes[poly_cut]
    poly_cell = cells.polygon_cell[poly_cut]
    poly_tag = cells.polygon_tag[poly_cut]
    corner_cell = corner_cell[corner_cut]
    starts = np.cumsum(sizes) - sizes
    count = len(d)
    following = next_loops(sizes)
    preceding = np.empty(count, np.int64)
    preceding[following] = np.arange(count)

    d_next = d[following]
    inside = d <= eps
    strictly_in = d < -eps
    crossing = (strictly_in & (d_next > eps)) | ((d > eps) & (d_next < -eps))
    # A polygon with no strictly inside corner shrinks to a point or an edge: drop it.
    poly_valid = np.logical_or.reduceat(strictly_in, starts)
    corner_valid = np.repeat(poly_valid, sizes)
    keep = inside & corner_valid
    crossing &= corner_valid  # crossings exist only on valid polygons anyway
    emitted = keep.astype(np.int64) + crossing
    new_sizes = np.add.reduceat(emitted, starts)[poly_valid]
    position = np.cumsum(emitted) - emitted
    out = np.empty((int(emitted.sum()), 3))
    put_rows(out, position[keep], np.compress(keep, xyz, axis=0))

    # Intersection points, always computed from the inside end of the edge.
    ci = np.flatnonzero(crossing)
    cn = following[ci]
    i_first = strictly_in[ci]
    inner = np.where(i_first, ci, cn)
    outer = np.where(i_first, cn, ci)
    p_in = np.take(xyz, inner, axis=0)
    p_out = np.take(xyz, outer, axis=0)
    d_in = d[inner]
    d_out = d[outer]
    t = d_in / (d_in - d_out)
    points = p_in + t[:, None] * (p_out - p_in)
    put_rows(out, position[ci] + keep[ci], points)

    clipped = Cells(out, new_sizes, poly_cell[poly_valid], poly_tag[poly_valid])
    if not with_caps:
        return Cells.concatenate([untouched, clipped])

    # Cap polygon: crossing points plus on-plane corners next to an outside corner.
    # Without on-plane corners each cut edge gives its point once, where the edge leaves
    # the half-space (its twin in the neighbouring polygon enters it): nothing to merge.
    on_plane = (np.abs(d) <= eps) & ((d_next > eps) | (d[preceding] > eps))
    if on_plane.any():
        cap_xyz = np.concatenate([points, np.compress(on_plane, xyz, axis=0)])
        cap_cell = np.concatenate([corner_cell[ci], corner_cell[on_plane]])
        caps = _cap_polygons(cap_xyz, cap_cell, normals, tags)
    else:
        leaving = np.flatnonzero(i_first)
        cap_xyz, cap_cell = np.take(points, leaving, axis=0), corner_cell[ci[leaving]]
        caps = _cap_polygons(cap_xyz, cap_cell, normals, tags, distinct=True)
    return Cells.concatenate([untouched, clipped, caps])


def _cap_polygons(xyz, cell, normals, tags, distinct=False):
    """One convex polygon per cell of its points ``xyz`` (equal points merged unless
    ``distinct``), corners in order around ``normals[cell]``."""
    if not len(xyz):
        return empty_cells()
    if distinct:
        order = np.argsort(cell, kind="stable")
        xyz, cell = np.take(xyz, order, axis=0), cell[order]
    else:
        order = np.lexsort((xyz[:, 2], xyz[:, 1], xyz[:, 0], cell))
        xyz, cell = np.take(xyz, order, axis=0), cell[order]
        first = np.ones(len(cell), bool)
        first[1:] = (cell[1:] != cell[:-1]) | np.any(xyz[1:] != xyz[:-1], axis=1)
        xyz, cell = np.compress(first, xyz, axis=0), cell[first]
    change = np.empty(len(cell), bool)
    change[0] = True
    np.not_equal(cell[1:], cell[:-1], out=change[1:])
    cap_start = np.flatnonzero(change)
    cap_cells = cell[cap_start]
    cap_count = np.empty_like(cap_start)
    cap_count[:-1] = cap_start[1:]
    cap_count[-1] = len(cell)
    cap_count -= cap_start
    big_enough = cap_count >= 3
    keep = np.repeat(big_enough, cap_count)
    xyz = np.compress(keep, xyz, axis=0)
    cap_cells, cap_count = cap_cells[big_enough], cap_count[big_enough]
    if not len(cap_cells):
        return empty_cells()
    slot = np.repeat(np.arange(len(cap_cells)), cap_count)
    centre = np.zeros((len(cap_cells), 3))
    np.add.at(centre, slot, xyz)
    centre /= cap_count[:, None]
    u, v = plane_basis(np.take(normals, cap_cells, axis=0))
    rel = xyz - np.take(centre, slot, axis=0)
    angle = np.arctan2(
        np.einsum("ij,ij->i", rel, np.take(v, slot, axis=0)),
        np.einsum("ij,ij->i", rel, np.take(u, slot, axis=0)),
    )
    order = np.lexsort((angle, slot))
    return Cells(
        np.take(xyz, order, axis=0), cap_count.astype(np.int64), cap_cells, tags[cap_cells]
    )


def clip_to_planes(cells, plane_normals, plane_offsets, n_cells, eps, chunk=16, plane_tags=None):
    """Intersect every cell with all half-spaces ``plane_normals[j] . x <= plane_offsets[j]``.

    Only the planes that cut a cell are applied to it, each in a batched round; the cap
    polygon from plane j is tagged ``plane_tags[j]`` (default j).
    """
    if plane_tags is None:
        plane_tags = np.arange(len(plane_normals))
    plane_normals = np.asarray(plane_normals, float)
    plane_offsets = np.asarray(plane_offsets, float)
    if not len(cells.polygon_sizes) or not len(plane_normals):
        return cells
    cells = cells.sorted_by_cell()
    corner_cell = cells.corner_cell
    present, cell_start = np.unique(corner_cell, return_index=True)
    worst = np.empty((len(present), len(plane_normals)))
    for begin in range(0, len(plane_normals), chunk):
        sl = slice(begin, begin + chunk)
        d = cells.corners @ plane_normals[sl].T - plane_offsets[sl]
        worst[:, sl] = np.maximum.reduceat(d, cell_start, axis=0)
    cuts = worst > eps
    max_cuts = int(cuts.sum(axis=1).max()) if len(cuts) else 0
    # Per cell, the cutting planes in order of depth (deepest first removes the most).
    order = np.argsort(np.where(cuts, -worst, np.inf), axis=1)[:, :max_cuts]
    has_cut = np.take_along_axis(cuts, order, axis=1)
    for r in range(max_cuts):
        plane = np.zeros(n_cells, np.int64)
        active = np.zeros(n_cells, bool)
        plane[present] = order[:, r]
        active[present] = has_cut[:, r]
        cells = clip_cells(
            cells, plane_normals[plane], plane_offsets[plane], plane_tags[plane], active, eps
        )
    return cells


def _grid_indices(n):
    ix, iy, iz = np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")
    return ix.ravel(), iy.ravel(), iz.ravel()


def grid_cells(low, high, n, box_tags):
    """``n^3`` equal boxes filling [low, high], x slowest; outer faces take ``box_tags``."""
    low = np.asarray(low, float)
    high = np.asarray(high, float)
    edges = []
    for axis in range(3):
        e = np.linspace(low[axis], high[axis], n + 1)
        e[0], e[-1] = low[axis], high[axis]
        edges.append(e)
    ix, iy, iz = _grid_indices(n)
    lows = np.stack([edges[0][ix], edges[1][iy], edges[2][iz]], axis=1)
    highs = np.stack([edges[0][ix + 1], edges[1][iy + 1], edges[2][iz + 1]], axis=1)
    tags = np.full((len(lows), 6), INTERIOR, np.int64)
    for face, (axis, at_end) in enumerate([(a, s) for a in range(3) for s in (0, 1)]):
        index = (ix, iy, iz)[axis]
        on_box = index == (n - 1 if at_end else 0)
        tags[on_box, face] = box_tags[face]
    return box_cells(lows, highs, tags)


def grid_seeds(low, high, n, noise=0.0, rng=None):
    """Centres of the ``n^3`` grid boxes (same order), each moved by up to noise/2 box."""
    low = np.asarray(low, float)
    high = np.asarray(high, float)
    step = (high - low) / n
    centres = low + (np.stack(_grid_indices(n), axis=1) + 0.5) * step
    if noise > 0:
        rng = rng if rng is not None else np.random.default_rng(0)
        centres += rng.uniform(-0.5, 0.5, centres.shape) * noise * step
    return centres


def volumes_centroids(cells, n_cells, reference):
    """Volume and centre of mass of each cell (divergence theorem, fan triangles).

    ``reference`` (n_cells, 3): a point near each cell (its seed) for numerical accuracy.
    """
    sizes = cells.polygon_sizes
    starts = cells.polygon_starts
    poly_of_corner = np.repeat(np.arange(len(sizes)), sizes)
    local = np.arange(len(cells.corners)) - starts[poly_of_corner]
    # Triangles (first, j, j+1) for j = 1 .. size-2 of each polygon.
    tri = np.flatnonzero((local >= 1) & (local <= sizes[poly_of_corner] - 2))
    cell = cells.polygon_cell[poly_of_corner[tri]]
    ref = reference[cell]
    a = cells.corners[starts[poly_of_corner[tri]]] - ref
    b = cells.corners[tri] - ref
    c = cells.corners[tri + 1] - ref
    six_vol = np.einsum("ij,ij->i", a, np.cross(b, c))
    volume = np.bincount(cell, six_vol, minlength=n_cells) / 6.0
    moment = np.stack(
        [np.bincount(cell, six_vol * (a + b + c)[:, k], minlength=n_cells) for k in range(3)],
        axis=1,
    )
    with np.errstate(invalid="ignore", divide="ignore"):
        centroid = moment / (24.0 * volume[:, None]) + reference
    centroid[volume <= 0] = reference[volume <= 0]
    return volume, centroid


def weld(cells, n_cells):
    """Shared vertices per cell: returns a dict of flat arrays, grouped by cell.

    ``vertices`` (V, 3), ``vertex_offsets`` (n_cells + 1), ``loop_vertices`` (L,) indices
    local to the cell, ``loop_offsets`` (n_cells + 1), ``polygon_sizes``, ``polygon_tags``,
    ``polygon_offsets`` (n_cells + 1) and ``loop_xyz`` (L, 3) the corner coordinates.
    """
    cells = cells.sorted_by_cell()
    corner_cell = cells.corner_cell
    xyz = cells.corners
    order = np.lexsort((xyz[:, 2], xyz[:, 1], xyz[:, 0], corner_cell))
    s_xyz, s_cell = xyz[order], corner_cell[order]
    new = np.ones(len(order), bool)
    new[1:] = (s_cell[1:] != s_cell[:-1]) | np.any(s_xyz[1:] != s_xyz[:-1], axis=1)
    unique_id = np.cumsum(new) - 1
    corner_vertex = np.empty(len(order), np.int64)
    corner_vertex[order] = unique_id
    vertices = s_xyz[new]
    vertex_cell = s_cell[new]
    vertex_offsets = np.searchsorted(vertex_cell, np.arange(n_cells + 1))
    loop_offsets = np.searchsorted(corner_cell, np.arange(n_cells + 1))
    polygon_offsets = np.searchsorted(cells.polygon_cell, np.arange(n_cells + 1))
    return {
        "vertices": vertices,
        "vertex_offsets": vertex_offsets,
        "loop_vertices": corner_vertex - vertex_offsets[corner_cell],
        "loop_offsets": loop_offsets,
        "polygon_sizes": cells.polygon_sizes,
        "polygon_tags": cells.polygon_tag,
        "polygon_offsets": polygon_offsets,
        "loop_xyz": xyz,
    }
