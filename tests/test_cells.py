"""Convex cells by half-space clipping (numpy only, no Blender)."""

import numpy as np
import pytest

from camdodge_addon.core import cells as core
from camdodge_addon.core import neighbours, solid, surface_uv, voronoi, winding
from camdodge_addon.settings import grid_size

LOW = np.array([-1.0, -1.0, -1.0])
HIGH = np.array([1.0, 1.0, 1.0])
EPS = 1e-10


def cell_planes(cells, n_cells):
    """Per cell: (normals, offsets) of its polygons, for point-in-cell tests."""
    normals, offsets, _, _ = solid.polygon_planes(
        cells.corners, np.arange(len(cells.corners)), cells.polygon_sizes
    )
    return [
        (normals[cells.polygon_cell == c], offsets[cells.polygon_cell == c]) for c in range(n_cells)
    ]


def containment_counts(points, planes, tolerance):
    counts = np.zeros(len(points), int)
    for normals, offsets in planes:
        counts += np.all(points @ normals.T - offsets <= tolerance, axis=1)
    return counts


def edge_use_and_euler(cells, n_cells):
    welded = core.weld(cells, n_cells)
    lv = welded["loop_vertices"]
    sizes = welded["polygon_sizes"]
    starts = np.cumsum(sizes) - sizes
    following = np.arange(1, len(lv) + 1)
    following[starts + sizes - 1] = starts
    cell = np.repeat(np.arange(n_cells), np.diff(welded["loop_offsets"]))
    directed = np.stack([cell, lv, lv[following]], axis=1)
    undirected = np.stack(
        [cell, np.minimum(lv, lv[following]), np.maximum(lv, lv[following])], axis=1
    )
    _, directed_uses = np.unique(directed, axis=0, return_counts=True)
    edges, uses = np.unique(undirected, axis=0, return_counts=True)
    n_vertices = np.diff(welded["vertex_offsets"])
    n_faces = np.diff(welded["polygon_offsets"])
    n_edges = np.bincount(edges[:, 0], minlength=n_cells)
    return directed_uses, uses, n_vertices - n_edges + n_faces


def test_plane_cut_of_a_box_has_the_known_volume():
    box = core.box_cells([[0.0, 0, 0]], [[1.0, 1, 1]], [[core.INTERIOR] * 6])
    normal = np.array([[1.0, 1.0, 1.0]]) / np.sqrt(3)
    # The plane x + y + z = 1.5 halves the unit cube (by symmetry).
    half = core.clip_cells(box, normal, np.array([1.5 / np.sqrt(3)]), np.array([7]),
                           np.array([True]), EPS)  # fmt: skip
    volume, centroid = core.volumes_centroids(half, 1, np.array([[0.5, 0.5, 0.5]]))
    assert volume[0] == pytest.approx(0.5, rel=1e-12)
    assert np.allclose(centroid[0], centroid[0][0]) and centroid[0][0] < 0.5
    # The corner tetrahedron x + y + z <= 1 has volume 1/6 and its centroid at 1/4.
    corner = core.clip_cells(box, normal, np.array([1 / np.sqrt(3)]), np.array([7]),
                             np.array([True]), EPS)  # fmt: skip
    volume, centroid = core.volumes_centroids(corner, 1, np.array([[0.2, 0.2, 0.2]]))
    assert volume[0] == pytest.approx(1 / 6, rel=1e-12)
    assert np.allclose(centroid[0], 0.25)
    assert 7 in corner.polygon_tag  # the cap carries the plane's tag
    assert len(corner.polygon_sizes) == 4  # 3 clipped faces + the cap


def test_octahedron_by_plane_clipping():
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    normals = signs / np.sqrt(3)
    offsets = np.full(8, 1 / np.sqrt(3))
    box = core.box_cells([LOW], [HIGH], [[core.INTERIOR] * 6])
    octa = core.clip_to_planes(box, normals, offsets, 1, EPS)
    volume, _ = core.volumes_centroids(octa, 1, np.zeros((1, 3)))
    assert volume[0] == pytest.approx(4 / 3, rel=1e-12)
    assert len(octa.polygon_sizes) == 8 and set(octa.polygon_tag) == set(range(8))
    directed, uses, euler = edge_use_and_euler(octa, 1)
    assert (uses == 2).all() and (directed == 1).all() and euler.tolist() == [2]


@pytest.mark.parametrize("n", [2, 40, 300])
def test_voronoi_cells_are_exact_closed_and_partition_the_box(n):
    rng = np.random.default_rng(n)
    seeds = rng.uniform(LOW, HIGH, (n, 3))
    cells = voronoi.voronoi_cells(seeds, LOW, HIGH, np.arange(6), EPS, first_k=4)
    volume, centroid = core.volumes_centroids(cells, n, seeds)
    assert volume.sum() == pytest.approx(8.0, rel=1e-10)
    assert (volume > 0).all()
    directed, uses, euler = edge_use_and_euler(cells, n)
    assert (uses == 2).all(), "every edge in exactly two faces"
    assert (directed == 1).all(), "consistent orientation"
    assert (euler == 2).all()
    # Exact Voronoi: a point lies in the cell of its nearest seed, and in no other.
    planes = cell_planes(cells, n)
    points = rng.uniform(LOW, HIGH, (3000, 3))
    nearest = np.argmin(((points[:, None] - seeds[None]) ** 2).sum(-1), axis=1)
    for c in rng.choice(n, min(n, 20), replace=False):
        normals, offsets = planes[c]
        inside = np.all(points @ normals.T - offsets <= 1e-12, axis=1)
        assert np.array_equal(inside, nearest == c)
    assert containment_counts(points, planes, -1e-9).max() <= 1
    assert containment_counts(points, planes, 1e-9).min() >= 1
    # Outer faces keep the box tags; walls between cells are INTERIOR.
    assert set(np.unique(cells.polygon_tag)) <= {core.INTERIOR, 0, 1, 2, 3, 4, 5}


def test_early_clip_to_bounds_gives_the_same_cells():
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    normals, offsets = signs / np.sqrt(3), np.full(8, 1 / np.sqrt(3))
    rng = np.random.default_rng(9)
    seeds = rng.uniform(LOW, HIGH, (4000, 3))
    seeds = seeds[np.abs(seeds).sum(axis=1) < 1][:150]  # inside the octahedron
    n = len(seeds)
    late = core.clip_to_planes(
        voronoi.voronoi_cells(seeds, LOW, HIGH, np.arange(6) + 8, EPS, first_k=4),
        normals, offsets, n, EPS,
    )  # fmt: skip
    early = core.clip_to_planes(
        voronoi.voronoi_cells(seeds, LOW, HIGH, np.arange(6) + 8, EPS, first_k=4,
                           bounds=(normals, offsets)),
        normals, offsets, n, EPS,
    )  # fmt: skip
    v_late, c_late = core.volumes_centroids(late, n, seeds)
    v_early, c_early = core.volumes_centroids(early, n, seeds)
    assert v_late.sum() == pytest.approx(4 / 3, rel=1e-10)
    assert np.allclose(v_early, v_late, rtol=1e-9) and np.allclose(c_early, c_late)
    directed, uses, euler = edge_use_and_euler(early, n)
    assert (uses == 2).all() and (directed == 1).all() and (euler == 2).all()


def test_voronoi_is_deterministic():
    seeds = np.random.default_rng(3).uniform(LOW, HIGH, (100, 3))
    a = core.weld(voronoi.voronoi_cells(seeds, LOW, HIGH, np.arange(6), EPS), 100)
    b = core.weld(voronoi.voronoi_cells(seeds, LOW, HIGH, np.arange(6), EPS), 100)
    assert np.array_equal(a["vertices"], b["vertices"])
    assert np.array_equal(a["loop_vertices"], b["loop_vertices"])


def test_grid_cells():
    assert grid_size(512) == 8 and grid_size(125) == 5 and grid_size(500) == 8
    assert grid_size(1) == 2
    cells = core.grid_cells(LOW, HIGH, 3, np.arange(6))
    volume, _ = core.volumes_centroids(cells, 27, np.zeros((27, 3)))
    assert np.allclose(volume, 8 / 27)
    # A corner box has three outer faces, the centre box none.
    per_cell = np.bincount(cells.polygon_cell[cells.polygon_tag >= 0], minlength=27)
    assert per_cell.max() == 3 and per_cell.min() == 0 and per_cell.sum() == 6 * 9
    centres = core.grid_seeds(LOW, HIGH, 3)
    assert np.allclose(centres, core.volumes_centroids(cells, 27, centres)[1])
    jittered = core.grid_seeds(LOW, HIGH, 3, 0.5, np.random.default_rng(1))
    offset = np.abs(jittered - centres)
    assert offset.max() <= 0.25 * 2 / 3 + 1e-12 and offset.max() > 0.05


@pytest.mark.parametrize("layout", ["uniform", "clustered"])
def test_nearest_neighbours_match_brute_force(layout):
    rng = np.random.default_rng(5)
    points = rng.uniform(0, 1, (700, 3))
    if layout == "clustered":  # very uneven density: half the points in a tiny ball
        points[:350] = 0.9 + 0.01 * rng.normal(size=(350, 3))
    query = np.arange(700) if layout == "uniform" else rng.choice(700, 300, replace=False)
    idx, dist = neighbours.nearest_neighbours(points, query, 9, chunk=64)
    d = np.linalg.norm(points[query, None] - points[None], axis=-1)
    d[np.arange(len(query)), query] = np.inf
    assert np.array_equal(idx, np.argsort(d, axis=1)[:, :9])
    assert np.allclose(dist, np.sort(d, axis=1)[:, :9])


def unit_cube_mesh():
    co = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], float)
    faces = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    return co, np.array(faces).ravel(), np.full(6, 4)


def test_mesh_helpers_on_a_cube():
    co, lv, sizes = unit_cube_mesh()
    volume, centroid = solid.mesh_volume_centroid(co * 2, lv, sizes)
    assert volume == pytest.approx(8.0) and np.allclose(centroid, 1.0)
    normals, offsets, _, areas = solid.polygon_planes(co, lv, sizes)
    assert np.allclose(areas, 1.0) and np.allclose(np.abs(normals).sum(1), 1.0)
    triangles = co[solid.fan_triangles(lv, sizes)]
    points = np.array([[0.5, 0.5, 0.5], [0.1, 0.9, 0.2], [1.5, 0.5, 0.5], [0.5, -0.1, 0.5]])
    assert winding.inside_by_winding(points, triangles).tolist() == [True, True, False, False]
    winding_numbers = winding.exact_winding_numbers(points, triangles)
    np.testing.assert_allclose(winding_numbers, [1, 1, 0, 0], atol=1e-12)


def test_seed_sampling_is_reproducible_and_clusters():
    def inside(points):
        return np.linalg.norm(points, axis=1) <= 1.0

    a = solid.sample_seeds(500, np.random.default_rng(2), LOW, HIGH, inside)
    b = solid.sample_seeds(500, np.random.default_rng(2), LOW, HIGH, inside)
    assert a.shape == (500, 3) and np.array_equal(a, b) and inside(a).all()
    centre = np.array([0.5, 0.0, 0.0])
    c = solid.sample_seeds(500, np.random.default_rng(2), LOW, HIGH, inside, centre, 1.0)
    assert inside(c).all()
    near_uniform = np.linalg.norm(a - centre, axis=1).mean()
    near_cluster = np.linalg.norm(c - centre, axis=1).mean()
    assert near_cluster < 0.6 * near_uniform


def test_seeds_cluster_toward_a_centre_outside_the_solid():
    # A ring around the z axis, the centre in its hole: pulled toward it, the points must
    # be taken from the whole box, or none lands inside.
    def inside(points):
        r = np.linalg.norm(points[:, :2], axis=1)
        return (np.abs(r - 0.75) <= 0.25) & (np.abs(points[:, 2]) <= 0.25)

    low, high = np.array([-1.0, -1.0, -0.25]), np.array([1.0, 1.0, 0.25])
    uniform = solid.sample_seeds(300, np.random.default_rng(3), low, high, inside)
    pulled = solid.sample_seeds(300, np.random.default_rng(3), low, high, inside, np.zeros(3), 1.0)
    assert pulled.shape == (300, 3) and inside(pulled).all()
    radius = np.linalg.norm(pulled[:, :2], axis=1)
    assert radius.mean() < np.linalg.norm(uniform[:, :2], axis=1).mean() - 0.05


def test_affine_uv_maps_are_exact_for_affine_uvs():
    co, lv, sizes = unit_cube_mesh()
    normals = solid.polygon_planes(co, lv, sizes)[0]

    # UV = (x + 2y, 3z - y) restricted to each face: affine everywhere.
    def uv_of(p):
        return np.stack([p[:, 0] + 2 * p[:, 1], 3 * p[:, 2] - p[:, 1]], axis=1)

    maps = surface_uv.fit_uv_maps(co, lv, sizes, uv_of(co[lv]), normals)
    points = np.array([[0.3, 0.0, 0.7], [1.0, 0.25, 0.5], [0.6, 0.2, 1.0]])
    faces = np.array([2, 5, 1])
    assert np.allclose(surface_uv.evaluate_uv(points, faces, maps), uv_of(points))


def test_nearest_polygon_on_plane():
    centroids = np.array([[0.25, 0, 0], [0.75, 0, 0], [0, 0, 5.0]])
    plane_of_polygon = np.array([0, 0, 1])
    points = np.array([[0.7, 0, 0], [0.1, 0, 0], [0, 0, 5.0]])
    found = surface_uv.nearest_polygon_on_plane(
        points, np.array([0, 0, 1]), plane_of_polygon, centroids
    )
    assert found.tolist() == [1, 0, 2]
