"""Cells cut to a convex solid by its surface triangles (numpy only, no Blender)."""

import numpy as np
import pytest

from camdodge_addon.core import cells as core
from camdodge_addon.core import solid, surface_cut, voronoi
from camdodge_addon.core.box_pairs import overlapping_pairs
from tests.test_cells import edge_use_and_euler

EPS = 1e-10


def lat_long_sphere(segments, rings, radius=1.0, z_scale=1.0):
    """A UV sphere as in Blender: vertices, polygons (quads, triangle fans at the poles)."""
    theta = np.pi * np.arange(1, rings) / rings
    phi = 2 * np.pi * np.arange(segments) / segments
    ring = np.stack(
        [np.outer(np.sin(theta), np.cos(phi)), np.outer(np.sin(theta), np.sin(phi)),
         np.outer(np.cos(theta), np.ones(segments)) * z_scale], axis=2
    ).reshape(-1, 3) * radius  # fmt: skip
    co = np.vstack([ring, [[0, 0, radius * z_scale], [0, 0, -radius * z_scale]]])
    top, bottom = len(ring), len(ring) + 1
    faces = []
    for j in range(segments):
        k = (j + 1) % segments
        faces.append([top, j, k])
        for i in range(rings - 2):
            a, b = i * segments, (i + 1) * segments
            faces.append([a + j, b + j, b + k, a + k])
        last = (rings - 2) * segments
        faces.append([bottom, last + k, last + j])
    return co, faces


def polygons_arrays(faces):
    sizes = np.array([len(f) for f in faces])
    return np.concatenate(faces).astype(np.int64), sizes


def triangles_of(co, faces):
    lv, sizes = polygons_arrays(faces)
    return co[solid.fan_triangles(lv, sizes)]


def voronoi_in_box(seeds, low, high, box_tags=None):
    tags = np.full(6, core.INTERIOR) if box_tags is None else box_tags
    return voronoi.voronoi_cells(seeds, low, high, tags, EPS)


def cut(cells, n, triangles, inside):
    t = np.arange(len(triangles))
    return surface_cut.cut_to_convex_solid(cells, n, triangles, t, t, inside, 1e-9)


def seeds_in_ball(n, rng, radius=0.95):
    points = rng.uniform(-1, 1, (4 * n, 3))
    return points[np.linalg.norm(points, axis=1) < radius][:n]


def test_surface_cut_equals_clipping_by_every_face_plane():
    co, faces = lat_long_sphere(16, 8)
    triangles = triangles_of(co, faces)
    normals, offsets = surface_cut.triangle_planes(triangles)
    rng = np.random.default_rng(3)
    seeds = seeds_in_ball(40, rng)
    low, high = co.min(0), co.max(0)
    cells = voronoi_in_box(seeds, low, high)
    expected = core.clip_to_planes(cells, normals, offsets, len(seeds), EPS)
    got = cut(cells, len(seeds), triangles, lambda p: np.ones(len(p), bool))
    v_expected, c_expected = core.volumes_centroids(expected, len(seeds), seeds)
    v_got, c_got = core.volumes_centroids(got, len(seeds), seeds)
    np.testing.assert_allclose(v_got, v_expected, rtol=1e-9)
    np.testing.assert_allclose(c_got, c_expected, atol=1e-9)
    lv, sizes = polygons_arrays(faces)
    assert v_got.sum() == pytest.approx(solid.mesh_volume(co, lv, sizes), rel=1e-12)
    directed, uses, euler = edge_use_and_euler(got, len(seeds))
    assert (uses == 2).all() and (directed == 1).all() and (euler == 2).all()
    # Outer faces are tagged with the triangle they were cut from, and lie in its plane.
    outer = got.polygon_tag >= 0
    corner_tag = np.repeat(got.polygon_tag, got.polygon_sizes)
    corner_outer = np.repeat(outer, got.polygon_sizes)
    t = corner_tag[corner_outer]
    heights = np.einsum("ij,ij->i", got.corners[corner_outer], normals[t]) - offsets[t]
    assert np.abs(heights).max() < 1e-12 and outer.any() and (~outer).any()


def test_grid_boxes_on_a_flat_topped_solid_stay_closed():
    # A 48-sided prism: its top and bottom lie in the bounding box, so the outer grid
    # walls there are the solid's own planes and the triangles give those faces.
    angle = 2 * np.pi * np.arange(48) / 48
    ring = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    co = np.vstack([np.c_[ring, -np.ones(48)], np.c_[ring, np.ones(48)]])
    faces = [list(range(47, -1, -1)), list(range(48, 96))]
    faces += [[j, (j + 1) % 48, 48 + (j + 1) % 48, 48 + j] for j in range(48)]
    lv, sizes = polygons_arrays(faces)
    triangles = triangles_of(co, faces)
    low, high = co.min(0), co.max(0)
    box_tags = np.array([core.INTERIOR] * 4 + [1000, 1001])  # plane tags of bottom, top
    cells = core.grid_cells(low, high, 3, box_tags)
    got = cut(cells, 27, triangles, lambda p: np.linalg.norm(p[:, :2], axis=1) < 1)
    volume, _ = core.volumes_centroids(got, 27, core.grid_seeds(low, high, 3))
    assert volume.sum() == pytest.approx(solid.mesh_volume(co, lv, sizes), rel=1e-12)
    assert (volume > 0).sum() == 27  # the corner columns still hold a sliver of the prism
    directed, uses, euler = edge_use_and_euler(got, 27)
    assert (uses == 2).all() and (directed == 1).all() and (euler == 2).all()
    # The middle box lies wholly inside and keeps its six walls; no box keeps a wall
    # in the top or bottom plane, the triangles there give those faces.
    middle = got.polygon_cell == 13
    assert middle.sum() == 6 and (got.polygon_tag[middle] == core.INTERIOR).all()
    assert not np.isin(got.polygon_tag, [1000, 1001]).any()


def test_cells_outside_the_solid_come_out_empty():
    co, faces = lat_long_sphere(12, 6, radius=0.5)
    triangles = triangles_of(co, faces)
    cells = core.grid_cells([-2, -2, -2], [2, 2, 2], 4, np.full(6, core.INTERIOR))
    got = cut(cells, 64, triangles, lambda p: np.linalg.norm(p, axis=1) < 0.5)
    volume, _ = core.volumes_centroids(got, 64, core.grid_seeds([-2] * 3, [2] * 3, 4))
    lv, sizes = polygons_arrays(faces)
    assert volume.sum() == pytest.approx(solid.mesh_volume(co, lv, sizes), rel=1e-12)
    assert (volume > 0).sum() == 8  # the 8 boxes around the centre
    assert set(np.unique(got.polygon_cell)) == {21, 22, 25, 26, 37, 38, 41, 42}


def test_overlapping_pairs_match_brute_force():
    rng = np.random.default_rng(1)
    low_a = rng.uniform(0, 1, (50, 3))
    high_a = low_a + rng.uniform(0, 0.4, (50, 3))
    low_b = rng.uniform(-0.1, 1.1, (2000, 3))
    high_b = low_b + rng.uniform(0, 0.03, (2000, 3))
    high_b[:5] = low_b[:5] + 0.8  # a few large boxes spread over many buckets
    a, b = overlapping_pairs(low_a, high_a, low_b, high_b)
    overlap = np.all((low_a[:, None] <= high_b[None]) & (low_b[None] <= high_a[:, None]), 2)
    expected = set(zip(*np.nonzero(overlap), strict=True))
    assert len(a) == len(expected) and set(zip(a, b, strict=True)) == expected
    assert np.all(np.diff(a) >= 0)


def test_pairs_grow_with_faces_plus_cells_not_their_product():
    co, faces = lat_long_sphere(160, 64)  # 10,240 polygons, 20,160 triangles
    triangles = triangles_of(co, faces)
    seeds = seeds_in_ball(64, np.random.default_rng(2))
    cells = voronoi_in_box(seeds, co.min(0), co.max(0))
    corner_cell = cells.corner_cell
    low = np.full((64, 3), np.inf)
    high = np.full((64, 3), -np.inf)
    np.minimum.at(low, corner_cell, cells.corners)
    np.maximum.at(high, corner_cell, cells.corners)
    a, b = overlapping_pairs(low, high, triangles.min(1), triangles.max(1))
    assert len(triangles) <= len(a) < 4 * len(triangles)  # not 64 x the triangles
    assert np.array_equal(np.unique(b), np.arange(len(triangles)))  # each one is near a cell


def test_convexity_from_local_tests():
    co, faces = lat_long_sphere(12, 6)
    lv, sizes = polygons_arrays(faces)

    def convex(co, lv, sizes, edges):
        normals, offsets, _, _ = solid.polygon_planes(co, lv, sizes)
        return solid.is_convex_surface(co, lv, edges, sizes, normals, offsets, 1e-9)

    starts = np.cumsum(sizes) - sizes
    following = np.arange(1, len(lv) + 1)
    following[starts + sizes - 1] = starts
    pairs = np.sort(np.stack([lv, lv[following]], 1), axis=1)
    _, edges = np.unique(pairs, axis=0, return_inverse=True)
    edges = edges.ravel()
    assert convex(co, lv, sizes, edges)
    dented = co.copy()
    dented[-1] *= 0.5  # the south pole pushed in
    assert not convex(dented, lv, sizes, edges)
    # Two separate spheres: each locally convex, together not (Euler characteristic 4).
    two_co = np.vstack([co, co + [3.0, 0, 0]])
    two_lv = np.concatenate([lv, lv + len(co)])
    two_edges = np.concatenate([edges, edges + edges.max() + 1])
    assert not convex(two_co, two_lv, np.concatenate([sizes, sizes]), two_edges)


def test_an_edge_with_four_faces_is_not_convex():
    # Two unit cubes sharing one edge: every polygon planar, every edge convex and
    # V - E' + F = 2 when the shared edge is counted twice; still not one convex solid.
    co = np.array([(x, y, z) for z in (0, 1) for y in (0, 1) for x in (0, 1)], float)
    co = np.vstack([co, co + [1.0, 1.0, 0.0]])
    quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    remap = {8: 3, 12: 7}
    faces = quads + [[remap.get(i + 8, i + 8) for i in q] for q in quads]
    lv, sizes = polygons_arrays(faces)
    starts = np.cumsum(sizes) - sizes
    following = np.arange(1, len(lv) + 1)
    following[starts + sizes - 1] = starts
    _, edges = np.unique(np.sort(np.stack([lv, lv[following]], 1), axis=1), axis=0,
                         return_inverse=True)  # fmt: skip
    edges = edges.ravel()
    assert np.bincount(edges).max() == 4
    normals, offsets, _, _ = solid.polygon_planes(co, lv, sizes)
    assert not solid.is_convex_surface(co, lv, edges, sizes, normals, offsets, 1e-9)


def test_corners_within_float_noise_are_merged():
    box = core.box_cells([[0.0, 0, 0]], [[1.0, 1, 1]], [[core.INTERIOR] * 6])
    noisy = core.Cells(box.corners.copy(), box.polygon_sizes, box.polygon_cell, box.polygon_tag)
    corner = np.flatnonzero(np.all(noisy.corners == 1.0, axis=1))
    noisy.corners[corner[0]] += [2e-9, -1e-9, 0]  # one face's copy of a corner is off
    _, uses, _ = edge_use_and_euler(noisy, 1)
    assert (uses == 1).any()  # welding by exact coordinates leaves it open
    merged = surface_cut.merge_close_corners(noisy, 1e-8)
    directed, uses, euler = edge_use_and_euler(merged, 1)
    assert (uses == 2).all() and (directed == 1).all() and euler.tolist() == [2]
    assert core.volumes_centroids(merged, 1, np.full((1, 3), 0.5))[0][0] == pytest.approx(1.0)
    # A sliver polygon whose corners all merge disappears; far corners are left alone.
    sliver = core.Cells(np.array([[2.0, 2, 2], [2.0, 2, 2 + 1e-9], [2.0, 2 + 1e-9, 2]]),
                        np.array([3]), np.array([0]), np.array([core.INTERIOR]))  # fmt: skip
    both = surface_cut.merge_close_corners(core.Cells.concatenate([box, sliver]), 1e-8)
    assert len(both.polygon_sizes) == 6 and np.array_equal(both.corners, box.corners)
