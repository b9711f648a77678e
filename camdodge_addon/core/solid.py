"""The source solid in numpy: polygon planes, volume, convexity, inside test, seed points."""

import numpy as np

from .cells import _BOX_CORNER_BITS
from .rows import cross, next_loops


def polygon_planes(co, loop_vertices, polygon_sizes):
    """Unit normal (Newell), plane offset and centroid of each polygon of a mesh."""
    co = np.asarray(co, float)
    starts = np.cumsum(polygon_sizes) - polygon_sizes
    poly = np.repeat(np.arange(len(polygon_sizes)), polygon_sizes)
    following = next_loops(polygon_sizes)
    p = np.take(co, loop_vertices, axis=0)
    q = np.take(p, following, axis=0)
    newell = cross(p, q)
    normals = np.stack([np.bincount(poly, newell[:, k], len(starts)) for k in range(3)], axis=1)
    area2 = np.linalg.norm(normals, axis=1)
    normals /= np.where(area2 > 0, area2, 1.0)[:, None]
    centroids = np.stack([np.bincount(poly, p[:, k], len(starts)) for k in range(3)], axis=1)
    centroids /= np.asarray(polygon_sizes)[:, None]
    offsets = np.einsum("ij,ij->i", normals, centroids)
    return normals, offsets, centroids, area2 * 0.5


def mesh_volume_centroid(co, loop_vertices, polygon_sizes):
    """Signed volume and centre of mass of a closed polygon mesh (divergence theorem)."""
    co = np.asarray(co, float)
    if not len(co) or not len(polygon_sizes):
        return 0.0, np.zeros(3)
    tri = fan_triangles(np.asarray(loop_vertices), polygon_sizes)
    ref = co.mean(axis=0)
    a, b, c = (np.take(co, tri[:, k], axis=0) - ref for k in range(3))
    six_vol = np.einsum("ij,ij->i", a, cross(b, c))
    volume = six_vol.sum() / 6.0
    if volume == 0:
        return 0.0, ref
    centroid = (six_vol[:, None] * (a + b + c)).sum(axis=0) / (24.0 * volume) + ref
    return float(volume), centroid


def mesh_volume(co, loop_vertices, polygon_sizes):
    """Signed volume of a closed polygon mesh (divergence theorem)."""
    return mesh_volume_centroid(co, loop_vertices, polygon_sizes)[0]


def shell_volumes(co, loop_vertices, polygon_sizes, shells):
    """Signed volume of each closed shell (``shells``: each polygon's, from 0): negative for
    one turned inward, a cavity in a hollow solid."""
    co = np.asarray(co, float)
    tri = fan_triangles(np.asarray(loop_vertices), polygon_sizes)
    a, b, c = (np.take(co, tri[:, k], axis=0) for k in range(3))
    six_vol = np.einsum("ij,ij->i", a, cross(b, c))
    shell = np.asarray(shells)[fan_triangle_polygons(polygon_sizes)]
    return np.bincount(shell, six_vol, int(np.max(shells, initial=-1)) + 1) / 6.0


def is_convex_surface(co, loop_vertices, loop_edges, polygon_sizes, normals, offsets, eps):
    """Convexity of a closed manifold mesh by local tests, in time ~ its loops.

    Convex when every polygon is planar, every edge is convex (each polygon lies below the
    plane of the polygon across each of its edges) and the surface is one shell (Euler
    characteristic V - E + F = 2: a locally convex closed surface is a union of convex
    spheres, each counting 2). ``normals``/``offsets``: each polygon's own plane.
    """
    co = np.asarray(co, float)
    sizes = np.asarray(polygon_sizes)
    starts = np.cumsum(sizes) - sizes
    poly = np.repeat(np.arange(len(sizes)), sizes)
    # Row gathers by np.take: numpy's fancy indexing of (n, 3) arrays costs ~4x.
    height = np.einsum(
        "ij,ij->i", np.take(co, loop_vertices, axis=0), np.take(normals, poly, axis=0)
    )
    height -= offsets[poly]
    if np.abs(height).max(initial=0.0) > eps:
        return False
    if np.any(np.bincount(loop_edges)[loop_edges] != 2):
        return False  # not every edge has exactly two polygons
    order = np.argsort(loop_edges, kind="stable")
    first, second = order[0::2], order[1::2]
    n_vertices = len(np.unique(loop_vertices))
    if n_vertices - len(first) + len(sizes) != 2:
        return False
    for below, above in ((poly[first], poly[second]), (poly[second], poly[first])):
        count = sizes[below]
        local = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
        loops = np.repeat(starts[below], count) + local
        plane = np.repeat(above, count)
        d = np.einsum(
            "ij,ij->i",
            np.take(co, loop_vertices[loops], axis=0),
            np.take(normals, plane, axis=0),
        )
        d -= offsets[plane]
        if (d > eps).any():
            return False
    return True


def coplanar_groups(normals, offsets, scale):
    """Plane id per polygon: polygons in the same plane (to 1e-6 relative) share one."""
    key = np.round(np.concatenate([normals, (offsets / scale)[:, None]], axis=1) * 1e6)
    _, first, plane_of_polygon = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return first, plane_of_polygon.ravel()


def fan_triangles(loop_vertices, polygon_sizes):
    """(T, 3) vertex indices of fan triangles of each polygon."""
    sizes = np.asarray(polygon_sizes)
    starts = np.cumsum(sizes) - sizes
    poly = np.repeat(np.arange(len(sizes)), sizes)
    local = np.arange(len(loop_vertices)) - starts[poly]
    tri = np.flatnonzero((local >= 1) & (local <= sizes[poly] - 2))
    return np.stack(
        [loop_vertices[starts[poly[tri]]], loop_vertices[tri], loop_vertices[tri + 1]], axis=1
    )


def fan_triangle_polygons(polygon_sizes):
    """The polygon of each row of ``fan_triangles``."""
    sizes = np.asarray(polygon_sizes)
    return np.repeat(np.arange(len(sizes)), np.maximum(sizes - 2, 0))


def inside_planes(points, normals, offsets, chunk=4096):
    """Mask of the points inside every half-space ``normals[j] . x <= offsets[j]``."""
    points = np.asarray(points, float)
    inside = np.ones(len(points), bool)
    for begin in range(0, len(normals), chunk):
        sl = slice(begin, begin + chunk)
        inside &= np.all(points @ normals[sl].T <= offsets[sl], axis=1)
    return inside


def weld_coincident(co, loop_vertices, polygon_sizes, tolerance=0.0):
    """Merge vertices at exactly the same coordinates and drop unused ones, and faces that
    repeat others (``_repeated_faces``); then, where edges are still open or have three or
    more faces, the vertices on them closer than ``tolerance`` (a NURBS sphere's seam and
    poles are a few float steps apart).

    Text, curves and imported STL/OBJ often come as faces that meet without sharing
    vertices: closed to the eye, open to the topology (and then holes would be filled that
    are not there). Returns (co, loop_vertices, sizes, kept_loops, kept_polygons, edges):
    a corner welded onto the next corner of its polygon is dropped, and so is a polygon left
    with fewer than 3 corners; ``kept_*`` index the input's loops and polygons, to carry
    their UVs, materials and shading along; ``edges`` is ``edge_indices`` of the result.
    Only those edges' vertices ever move (to the first of their group), so a closed,
    manifold mesh is welded exactly."""
    co, loop_vertices, sizes, kept_loops, kept_polygons = _weld_exact(
        co, loop_vertices, polygon_sizes
    )
    edges = edge_indices(loop_vertices, sizes)
    if tolerance <= 0:
        return co, loop_vertices, sizes, kept_loops, kept_polygons, edges
    loop_edges, n_edges = edges
    # Open edges, and edges of three or more faces (a pole of quads on a zero-length edge).
    odd = np.flatnonzero(np.bincount(loop_edges, minlength=n_edges)[loop_edges] != 2)
    rim = np.unique(np.concatenate([loop_vertices[odd], loop_vertices[next_loops(sizes)[odd]]]))
    group = _close_groups(np.asarray(co[rim], float), tolerance)
    if np.array_equal(group, np.arange(len(rim))):
        return co, loop_vertices, sizes, kept_loops, kept_polygons, edges
    snapped = co.copy()
    snapped[rim] = co[rim[group]]
    co, loop_vertices, sizes, again_loops, again_polygons = _weld_exact(
        snapped, loop_vertices, sizes
    )
    return (co, loop_vertices, sizes, kept_loops[again_loops], kept_polygons[again_polygons],
            edge_indices(loop_vertices, sizes))  # fmt: skip


def _close_groups(points, tolerance):
    """Each point's group (its first member's index): points closer than ``tolerance``
    share a box of edge 2 ``tolerance`` in one of 8 grids offset by 0 or ``tolerance`` along
    each axis, and points sharing a box are joined (hooked under the smaller index)."""
    parent = np.arange(len(points))
    if len(points) < 2:
        return parent
    origin = points.min(axis=0)
    for offset in np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)]):
        box = np.floor((points - origin + offset * tolerance) / (2.0 * tolerance))
        order = np.lexsort(box.T[::-1])
        same = np.flatnonzero(np.all(box[order[1:]] == box[order[:-1]], axis=1))
        parent = join_roots(parent, order[same], order[same + 1])
    return parent


def _weld_exact(co, loop_vertices, polygon_sizes):
    """``weld_coincident`` without a tolerance."""
    co = np.asarray(co)
    loop_vertices = np.asarray(loop_vertices, np.int64)
    sizes = np.asarray(polygon_sizes, np.int64)
    # Equal floats have equal bytes once -0.0 is +0.0.
    keys = np.ascontiguousarray(co + co.dtype.type(0)).view(np.dtype((np.void, 3 * co.itemsize)))
    _, first, vertex_key = np.unique(keys.ravel(), return_index=True, return_inverse=True)
    # Number the welded vertices in the order they first come (a mesh with nothing to weld
    # keeps its own numbering).
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    first = first[order]
    welded = rank[vertex_key.ravel()][loop_vertices]
    starts = np.cumsum(sizes) - sizes
    following = next_loops(sizes)
    kept_loops = welded != welded[following]
    new_sizes = np.add.reduceat(kept_loops, starts) if len(sizes) else sizes
    kept_polygons = new_sizes >= 3
    kept_loops &= np.repeat(kept_polygons, sizes)
    kept_polygons &= ~_repeated_faces(welded[kept_loops], new_sizes, kept_polygons)
    kept_loops &= np.repeat(kept_polygons, sizes)
    kept_loops = np.flatnonzero(kept_loops)
    used = np.zeros(len(first), bool)
    used[welded[kept_loops]] = True
    loops = (np.cumsum(used) - 1)[welded[kept_loops]]  # (a sort-free np.unique)
    return (co[first[used]], loops, new_sizes[kept_polygons], kept_loops,
            np.flatnonzero(kept_polygons))  # fmt: skip


def _repeated_faces(loop_vertices, sizes, polygons):
    """Of the ``polygons`` (a mask; ``loop_vertices`` are theirs, ``sizes`` all polygons'),
    those to drop as repeats: faces on the same corners count +1 each way round, -1 the
    other, and one is kept when they do not cancel (a face doubled by mistake; the shared
    side of two boxes welded together, one each way round, goes: they are one solid)."""
    repeated = np.zeros(len(sizes), bool)
    index = np.flatnonzero(polygons)
    k = sizes[index]
    if not len(k):
        return repeated
    starts = np.cumsum(k) - k
    # Only faces alike in size, lowest and highest corner and corner sum can repeat.
    lowest = np.minimum.reduceat(loop_vertices, starts)
    highest = np.maximum.reduceat(loop_vertices, starts)
    total = np.add.reduceat(loop_vertices.astype(np.int64), starts)
    # One int64 of the four (wrapping: a collision only costs an exact check).
    with np.errstate(over="ignore"):
        key = ((k * 1_000_003 + lowest) * 1_000_033 + highest) * 1_000_037 + total
    _, alike, count = np.unique(key, return_inverse=True, return_counts=True)
    suspects = count[alike.ravel()] > 1
    for size in np.unique(k[suspects]):
        rows = np.flatnonzero(suspects & (k == size))
        cycle = loop_vertices[starts[rows][:, None] + np.arange(size)]
        m = np.argmin(cycle, axis=1)
        at = np.arange(len(rows))
        way = cycle[at, (m + 1) % size] < cycle[at, (m - 1) % size]
        _, group = np.unique(np.sort(cycle, axis=1), axis=0, return_inverse=True)
        group = group.ravel()
        net = np.bincount(group, np.where(way, 1, -1))
        # Keep the first face of each group that goes the net way round, if any.
        keeper = np.full(len(net), len(rows))
        wanted = np.flatnonzero(np.where(net[group] > 0, way, ~way) & (net[group] != 0))
        np.minimum.at(keeper, group[wanted], wanted)
        repeated[index[rows]] = keeper[group] != at
    return repeated


def edge_keys(loop_vertices, polygon_sizes):
    """Per loop, one int64 for its edge (to the next corner of its polygon), the same both
    ways round."""
    loop_vertices = np.asarray(loop_vertices, np.int64)
    a, b = loop_vertices, loop_vertices[next_loops(polygon_sizes)]
    return np.minimum(a, b) * (int(loop_vertices.max(initial=0)) + 1) + np.maximum(a, b)


def edge_indices(loop_vertices, polygon_sizes):
    """Each loop's edge (to the next corner of its polygon), numbered from 0, and the number
    of edges: the topology of polygons alone, without the mesh's own edges."""
    unique, edges = np.unique(edge_keys(loop_vertices, polygon_sizes), return_inverse=True)
    return edges.ravel(), len(unique)


def consistently_oriented(loop_vertices, polygon_sizes):
    """Whether no two polygons run along an edge in the same direction (no face turned
    inside out against its neighbours)."""
    loop_vertices = np.asarray(loop_vertices, np.int64)
    following = next_loops(polygon_sizes)
    directed = loop_vertices * (int(loop_vertices.max(initial=0)) + 1) + loop_vertices[following]
    return len(np.unique(directed)) == len(directed)


def shell_count(loop_vertices, polygon_sizes):
    """Number of edge-connected pieces of a polygon mesh."""
    return len(np.unique(shell_labels(loop_vertices, polygon_sizes))) if len(loop_vertices) else 0


def shell_labels(loop_vertices, polygon_sizes):
    """The edge-connected piece of each polygon, numbered from 0. Pieces that meet at a
    vertex alone are apart (Suzanne's eyes touch her head at one vertex each, and overlap
    it)."""
    sizes = np.asarray(polygon_sizes)
    if not len(loop_vertices):
        return np.zeros(len(sizes), np.int64)
    edge = edge_keys(loop_vertices, sizes)
    polygon = np.repeat(np.arange(len(sizes)), sizes)
    order = np.argsort(edge)
    same = edge[order[1:]] == edge[order[:-1]]
    parent = join_roots(np.arange(len(sizes)), polygon[order[:-1]][same], polygon[order[1:]][same])
    return np.unique(parent, return_inverse=True)[1].ravel()


def join_roots(parent, a, b):
    """Union-find in bulk: ``parent`` (each item's parent, never above it) with every pair
    ``a[i]``, ``b[i]`` joined, each item pointing at its group's smallest member. Each
    round hooks the larger root of every pair still apart under the smaller, then follows
    parents to the roots (a handful of rounds)."""
    while len(a):
        ra, rb = parent[a], parent[b]
        apart = ra != rb
        if not apart.any():
            break
        np.minimum.at(parent, np.maximum(ra, rb)[apart], np.minimum(ra, rb)[apart])
        while not np.array_equal(parent[parent], parent):
            parent = parent[parent]
    return parent


def sample_seeds(count, rng, low, high, inside, center=None, cluster=0.0, max_tries=200):
    """``count`` points inside a solid: uniform, or pulled toward ``center`` by ``cluster``.

    ``inside(points) -> bool mask``. Clustering maps a uniform point at distance r from the
    centre to distance R (r/R)^(1 + 2*cluster) (R: farthest box corner), so the density
    grows toward the centre, and keeps it if it lands inside. With the centre inside the
    solid, only points inside are mapped (fewer tests); with it outside (a torus's hole,
    the cursor beside the object), every point of the box is, or none would land inside.
    """
    low, high = np.asarray(low, float), np.asarray(high, float)
    center = (low + high) / 2 if center is None else np.asarray(center, float)
    corners = np.where(_BOX_CORNER_BITS == 1, high, low)
    reach = np.linalg.norm(corners - center, axis=1).max()
    exponent = 1.0 + 2.0 * float(cluster)
    filter_first = cluster <= 0 or bool(inside(center[None])[0])
    found = []
    total = 0
    for _ in range(max_tries):
        batch = rng.uniform(low, high, size=(max(2 * (count - total), 64), 3))
        if filter_first:
            batch = batch[inside(batch)]
        if cluster > 0 and len(batch):
            offset = batch - center
            r = np.linalg.norm(offset, axis=1)
            scale = np.where(r > 0, (r / reach) ** (exponent - 1.0), 0.0)
            batch = center + offset * scale[:, None]
            batch = batch[inside(batch)]
        found.append(batch)
        total += len(batch)
        if total >= count:
            break
    points = np.concatenate(found)[:count] if found else np.zeros((0, 3))
    return points
