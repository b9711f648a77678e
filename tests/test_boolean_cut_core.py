"""The bpy-free parts of the non-convex fracture: fast winding numbers, colour classes of
cells, and UVs on source polygons by mean value coordinates."""

import numpy as np
import pytest

from camdodge_addon.core import cell_colours, solid, surface_uv, voronoi, winding
from camdodge_addon.core import cells as core


def sphere_triangles(segments, rings, radius=1.0, centre=(0, 0, 0), inward=False):
    """A closed UV sphere as triangles, outward (counter-clockwise seen from outside)."""
    theta = np.pi * np.arange(rings + 1) / rings
    phi = 2 * np.pi * np.arange(segments) / segments
    grid = np.stack([np.outer(np.sin(theta), np.cos(phi)), np.outer(np.sin(theta), np.sin(phi)),
                     np.outer(np.cos(theta), np.ones(segments))], axis=2)  # fmt: skip
    grid = radius * grid + np.asarray(centre, float)
    a, b = grid[:-1], grid[1:]
    a2, b2 = np.roll(a, -1, axis=1), np.roll(b, -1, axis=1)
    triangles = np.concatenate([np.stack([a, b, b2], 2).reshape(-1, 3, 3),
                                np.stack([a, b2, a2], 2).reshape(-1, 3, 3)])  # fmt: skip
    area = np.linalg.norm(np.cross(triangles[:, 1] - triangles[:, 0],
                                   triangles[:, 2] - triangles[:, 0]), axis=1)  # fmt: skip
    triangles = triangles[area > 1e-12]  # the poles' degenerate ones
    return triangles[:, ::-1] if inward else triangles


def test_fast_winding_numbers_match_the_exact_sum():
    # Two overlapping spheres (winding 2 in the overlap) and an open one (its cap cut off).
    left = sphere_triangles(96, 48, centre=(-0.4, 0, 0))
    right = sphere_triangles(96, 48, centre=(0.4, 0, 0))
    bowl = sphere_triangles(64, 32, 0.5, centre=(0, 0, 1.2))
    bowl = bowl[bowl[:, :, 2].max(axis=1) < 1.5]
    triangles = np.concatenate([left, right, bowl])
    assert len(triangles) > 20_000  # above the exact-sum threshold
    rng = np.random.default_rng(3)
    points = rng.uniform([-1.6, -1.2, -1.2], [1.6, 1.2, 1.9], size=(300, 3))
    exact = winding.exact_winding_numbers(points, triangles)
    fast = winding.winding_numbers(points, triangles)
    assert np.abs(fast - exact).max() < 0.03
    assert (exact > 1.5).any() and ((exact > 0.2) & (exact < 0.8)).any()  # overlap, opening
    assert winding.inside_by_winding(points, triangles).tolist() == (exact >= 0.5).tolist()


def test_colour_classes_keep_touching_cells_apart():
    rng = np.random.default_rng(5)
    seeds = np.unique(rng.uniform(-1, 1, size=(60, 3)), axis=0)
    n = len(seeds)
    cells = voronoi.voronoi_cells(seeds, -np.ones(3), np.ones(3), np.full(6, core.INTERIOR), 1e-9)
    pairs = cell_colours.touching_pairs(cells.corners, cells.corner_cell, seeds, 1e-9)
    # Brute force: two cells touch when some corner of one is a corner of the other.
    corner_cell = cells.corner_cell
    d = np.linalg.norm(cells.corners[:, None] - cells.corners[None], axis=2)
    i, j = np.nonzero(d < 1e-9)
    brute = {(a, b) for a, b in zip(corner_cell[i], corner_cell[j], strict=True) if a < b}
    assert {tuple(p) for p in pairs.tolist()} == brute
    colour = cell_colours.greedy_colours(n, pairs)
    assert (colour[pairs[:, 0]] != colour[pairs[:, 1]]).all()
    assert colour.max() + 1 <= 12  # a few classes, not one per cell
    # A point inside a cell goes back to that cell among its class's members.
    for c in range(colour.max() + 1):
        members = np.flatnonzero(colour == c)
        inside = seeds[members] + 1e-3 * rng.normal(size=(len(members), 3))
        assert cell_colours.nearest_member(inside, members, seeds).tolist() == members.tolist()


def test_uvs_on_polygons_by_mean_value_coordinates():
    # A concave, planar L-shaped hexagon with an affine UV map, and a bent quad.
    l_shape = np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [1, 1, 0], [1, 2, 0], [0, 2, 0]], float)
    bent = np.array([[3, 0, 0], [4, 0, 0.3], [4, 1, 0], [3, 1, 0.3]])
    co = np.concatenate([l_shape, bent])
    loop_vertices = np.arange(10)
    sizes = np.array([6, 4])
    affine = np.array([[0.3, -0.1], [0.2, 0.5]])
    loop_uv = co[:, :2] @ affine + [0.1, 0.2]
    loop_uv[6:] = [[0, 0], [1, 0], [1, 1], [0, 1]]
    # Points in the L (one in its notch-side arm, one on an edge), its corners, the quad's.
    points = np.array([[0.5, 1.5, 0], [1.5, 0.5, 0], [1.5, 0, 0], *l_shape, *bent])
    polygon = np.array([0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1])
    uv = surface_uv.uv_on_polygons(points, polygon, co, loop_vertices, sizes, loop_uv)
    np.testing.assert_allclose(uv[:9], points[:9, :2] @ affine + [0.1, 0.2], atol=1e-12)
    np.testing.assert_allclose(uv[9:], loop_uv[6:], atol=1e-12)
    # A class of cells none of which reaches the surface has no outer face to map.
    nothing = surface_uv.uv_on_polygons(points[:0], polygon[:0], co, loop_vertices, sizes, loop_uv)
    assert nothing.shape == (0, 2) and nothing.dtype == float


@pytest.mark.parametrize("shape", ["cube", "sphere"])
def test_fast_winding_inside_a_closed_shell(shape):
    if shape == "cube":
        co = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], float)
        faces = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
        triangles = co[solid.fan_triangles(np.array(faces).ravel(), np.full(6, 4))]
        points, expected = np.array([[0.5, 0.5, 0.5], [1.5, 0.5, 0.5]]), [True, False]
    else:
        triangles = sphere_triangles(200, 100)
        points = np.array([[0, 0, 0], [0.99, 0, 0], [1.01, 0, 0], [0, 0, 3]])
        expected = [True, True, False, False]
    assert winding.inside_by_winding(points, triangles).tolist() == expected


def unwelded_cube():
    """A 2 m cube as six quads that share no vertex (as text, curves and STL files come)."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    return corners[np.array(quads).ravel()], np.arange(24), np.full(6, 4)


def test_welding_closes_faces_that_meet_without_sharing_vertices():
    co, loops, sizes = unwelded_cube()
    edges, n_edges = solid.edge_indices(loops, sizes)
    assert n_edges == 24 and (np.bincount(edges) == 1).all()  # every edge open
    co_w, loops_w, sizes_w, kept_loops, kept_polygons, welded_edges = solid.weld_coincident(
        co, loops, sizes
    )
    assert len(co_w) == 8 and np.array_equal(sizes_w, sizes)
    assert np.array_equal(co_w[loops_w], co)  # every corner where it was
    assert np.array_equal(kept_loops, np.arange(24)) and np.array_equal(kept_polygons, np.arange(6))
    edges, n_edges = solid.edge_indices(loops_w, sizes_w)
    assert n_edges == 12 and (np.bincount(edges) == 2).all()
    assert np.array_equal(welded_edges[0], edges) and welded_edges[1] == n_edges
    assert solid.consistently_oriented(loops_w, sizes_w)
    assert solid.mesh_volume(co_w, loops_w, sizes_w) == pytest.approx(8.0, rel=1e-12)
    # Nothing left to weld: the mesh comes back as it was, its numbering too.
    again = solid.weld_coincident(co_w, loops_w, sizes_w)
    assert np.array_equal(again[0], co_w) and np.array_equal(again[1], loops_w)


def test_welding_drops_collapsed_corners_and_faces_and_unused_vertices():
    # A quad with two corners at one point (a triangle), a triangle with two (nothing), a
    # vertex no face uses, and -0.0 against 0.0.
    co = np.array([[0, 0, 0], [1, 0, 0], [1, 0, 0], [0, 1, 0], [-0.0, 0, 0], [5, 5, 5],
                   [2, 2, 2], [3, 2, 2], [3, 2, 2], [0, 0, 1]], float)  # fmt: skip
    loops = np.array([0, 1, 2, 3, 6, 7, 8, 4, 1, 9])
    sizes = np.array([4, 3, 3])
    co_w, loops_w, sizes_w, kept_loops, kept_polygons, _ = solid.weld_coincident(co, loops, sizes)
    assert np.array_equal(sizes_w, [3, 3]) and np.array_equal(kept_polygons, [0, 2])
    assert np.array_equal(kept_loops, [0, 2, 3, 7, 8, 9])  # of corners 1 and 2, 2 is kept
    assert np.array_equal(co_w[loops_w], co[loops[kept_loops]])
    assert len(co_w) == 4  # no face uses (5, 5, 5), nor the collapsed triangle's corners
    assert loops_w[0] == loops_w[3]  # 0.0 and -0.0 are one vertex


def test_shells_meeting_at_one_vertex_are_apart():
    # Two tetrahedra sharing vertex 0: one piece by vertices, two by edges.
    loops = np.array([0, 2, 1, 0, 1, 3, 1, 2, 3, 0, 3, 2, 0, 5, 4, 0, 4, 6, 4, 5, 6, 0, 6, 5])
    sizes = np.full(8, 3)
    assert np.array_equal(solid.shell_labels(loops, sizes), [0, 0, 0, 0, 1, 1, 1, 1])
    assert solid.shell_count(loops, sizes) == 2


def test_a_wall_inside_a_box_is_internal_and_a_cavity_has_negative_volume():
    # A 2 m box split by a face at x = 0 (its four edges there have three faces each).
    co = np.array([[x, y, z] for x in (-1, 0, 1) for y in (-1, 1) for z in (-1, 1)], float)
    at = {tuple(v): i for i, v in enumerate(co)}
    faces = [[(-1, -1, -1), (-1, -1, 1), (-1, 1, 1), (-1, 1, -1)],
             [(1, -1, -1), (1, 1, -1), (1, 1, 1), (1, -1, 1)]]  # fmt: skip
    for x0, x1 in ((-1, 0), (0, 1)):
        faces += [[(x0, -1, -1), (x1, -1, -1), (x1, -1, 1), (x0, -1, 1)],
                  [(x0, 1, -1), (x0, 1, 1), (x1, 1, 1), (x1, 1, -1)],
                  [(x0, -1, -1), (x0, 1, -1), (x1, 1, -1), (x1, -1, -1)],
                  [(x0, -1, 1), (x1, -1, 1), (x1, 1, 1), (x0, 1, 1)]]  # fmt: skip
    faces.append([(0, -1, -1), (0, 1, -1), (0, 1, 1), (0, -1, 1)])
    loops = np.array([[at[c] for c in face] for face in faces]).ravel()
    sizes = np.full(len(faces), 4)
    edges, n_edges = solid.edge_indices(loops, sizes)
    internal = winding.internal_faces(co, loops, sizes, edges, n_edges)
    assert np.array_equal(np.flatnonzero(internal), [10])
    # The box's own ten faces: one shell of 8 m^3. Doubled and shrunk inward: a cavity.
    outer = loops[:40]
    cavity = (outer.reshape(10, 4)[:, ::-1] + len(co)).ravel()
    both = np.concatenate([co, 0.5 * co])
    shells = np.repeat([0, 1], 10)
    volumes = solid.shell_volumes(both, np.concatenate([outer, cavity]), np.full(20, 4), shells)
    np.testing.assert_allclose(volumes, [8.0, -1.0], atol=1e-12)


def test_repeated_faces_are_dropped_and_opposite_ones_cancel():
    co, loops, sizes = unwelded_cube()
    # Face 0 twice more the same way round, face 1 once the other way round.
    loops = np.concatenate([loops, loops[:4], loops[:4], loops[4:8][::-1]])
    sizes = np.full(9, 4)
    co_w, loops_w, sizes_w, kept_loops, kept_polygons, _ = solid.weld_coincident(co, loops, sizes)
    assert np.array_equal(kept_polygons, [0, 2, 3, 4, 5])  # face 1 and its opposite cancel
    edges, n_edges = solid.edge_indices(loops_w, sizes_w)
    assert np.bincount(edges, minlength=n_edges).max() == 2  # an open box, no face doubled
    # Two unit cubes side by side, their shared sides welded: one 2 m^3 box.
    a = unwelded_cube()[0] * 0.5 + [0.5, 0.5, 0.5]
    both = np.concatenate([a, a + [1, 0, 0]])
    co_w, loops_w, sizes_w, _, _, _ = solid.weld_coincident(both, np.arange(48), np.full(12, 4))
    assert len(sizes_w) == 10
    assert solid.mesh_volume(co_w, loops_w, sizes_w) == pytest.approx(2.0, rel=1e-12)


def test_open_edges_a_few_float_steps_apart_are_welded_within_the_tolerance():
    co, loops, sizes = unwelded_cube()
    noisy = co + np.where(np.arange(24) >= 20, 1e-9, 0.0)[:, None]  # the last side's corners
    exact = solid.weld_coincident(noisy, loops, sizes)
    edges, n_edges = solid.edge_indices(exact[1], exact[2])
    assert (np.bincount(edges, minlength=n_edges) == 1).sum() == 8  # that side is apart
    co_w, loops_w, sizes_w, _, _, _ = solid.weld_coincident(noisy, loops, sizes, tolerance=1e-7)
    edges, n_edges = solid.edge_indices(loops_w, sizes_w)
    assert len(co_w) == 8 and (np.bincount(edges, minlength=n_edges) == 2).all()
    # A closed mesh is welded exactly: a box 1e-8 thin keeps both of its sides.
    thin = co * [1.0, 1.0, 5e-9]
    assert len(solid.weld_coincident(thin, loops, sizes, tolerance=1e-7)[0]) == 8
