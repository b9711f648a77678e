"""The cells of a fracture: the source's planes, the seeds, the Voronoi or grid cells cut
to the source (``core/cells.py``, ``core/surface_cut.py``), one step at a time.

``cells_steps`` is a step generator (``core/steps.py``): it yields (label, percent done of
the whole fracture, 100) between clipping rounds and parts of the surface cut, so that the
fracture's modal operator shows progress and Esc stops it; it changes no Blender data.
"""

import numpy as np

from ..core import cells as core
from ..core import solid, surface_cut, voronoi, winding
from ..core.steps import relabel
from ..errors import CamDodgeError
from ..settings import grid_size

# Convex sources with more face planes than this are cut by their surface triangles.
SURFACE_CUT_PLANES = 32
# Percent of the whole fracture's progress the cells take: convex sources (then the objects
# are built), non-convex ones (then the Booleans cut them, the long part, up to CUT_END).
CELLS_SHARE = 60
CELLS_SHARE_CUT = 15
CUT_END = 85


def within(label, steps, low, high):
    """Re-yield a step generator's (done, total) as (``label done/total``, percent, 100), the
    percent going from ``low`` to ``high``; returns the generator's value."""

    def step(done, total):
        return f"{label} {done}/{total}", low + (high - low) * done // max(total, 1), 100

    return relabel(steps, step)


def cells_steps(source, method, count, grid, seed, cluster, center, noise):
    """Cells of the source, a step generator; returns (cells, n_cells, volume, centroid,
    plane data, convex)."""
    eps = 1e-9 * source.scale
    normals, offsets, centroids, areas = solid.polygon_planes(
        source.co, source.loop_vertices, source.sizes
    )
    usable = areas > 1e-12 * source.scale**2
    first, plane_of_polygon = solid.coplanar_groups(normals, offsets, source.scale)
    plane_n, plane_h = normals[first], offsets[first]
    plane_ok = np.zeros(len(first), bool)
    np.logical_or.at(plane_ok, plane_of_polygon, usable)
    convex = solid.is_convex_surface(
        source.co, source.loop_vertices, source.loop_edges, source.sizes, normals, offsets,
        1e-6 * source.scale,
    )  # fmt: skip
    cut_planes = plane_ok if convex else np.zeros(len(first), bool)

    # Box faces lying in a source plane take that plane's tag (an outer face).
    box_h = np.array([-source.low[0], source.high[0], -source.low[1], source.high[1],
                      -source.low[2], source.high[2]])  # fmt: skip
    box_tags = np.full(6, core.INTERIOR, np.int64)
    for face in range(6):
        match = cut_planes & (plane_n @ core.BOX_NORMALS[face] > 1 - 1e-9)
        match &= np.abs(plane_h - box_h[face]) <= 1e-6 * source.scale
        if match.any():
            box_tags[face] = int(np.flatnonzero(match)[0])

    rng = np.random.default_rng(seed)
    low, high = source.low, source.high
    # Many faces: cut the cells to the surface triangles near them (cost ~ faces + cells);
    # the early bounds are then a 26-sided box around the mesh, not its faces.
    by_surface = convex and int(cut_planes.sum()) > SURFACE_CUT_PLANES
    # The whole fracture's progress (percent) at the end of the Voronoi rounds and the cells.
    end = CELLS_SHARE if convex else CELLS_SHARE_CUT
    voronoi_end = end * 3 // 4 if by_surface else end
    if by_surface:
        bounds = surface_cut.kdop_bounds(source.co)
    elif not convex:
        # The Boolean cuts the cells to the surface: the cells only need to hold the mesh,
        # a little beyond it so that no cell wall lies in a face of the source.
        margin = 0.01 * source.scale
        low, high = low - margin, high + margin
        bounds = surface_cut.kdop_bounds(source.co)
        bounds = (bounds[0], bounds[1] + margin, bounds[2])
    else:
        bounds = (
            np.where(cut_planes[:, None], plane_n, 0.0),
            np.where(cut_planes, plane_h, 1.0),
        )
    if method == "GRID":
        n = grid if grid is not None else grid_size(count)
        n_cells = n**3
        reference = core.grid_seeds(low, high, n, noise, rng)
        if noise > 0:
            # Voronoi cells of jittered box centres: even sizes, irregular shapes.
            steps = voronoi.voronoi_steps(reference, low, high, box_tags, eps, bounds=bounds)
            cells = yield from within("Voronoi cells", steps, 0, voronoi_end)
        else:
            cells = core.grid_cells(low, high, n, box_tags)
    else:
        if convex:
            sel_n, sel_h = plane_n[cut_planes], plane_h[cut_planes]

            def inside(points):
                return solid.inside_planes(points, sel_n, sel_h)
        else:
            triangles = source.co[solid.fan_triangles(source.loop_vertices, source.sizes)]
            inside = winding.inside_test(triangles)

        seeds = solid.sample_seeds(count, rng, source.low, source.high, inside, center, cluster)
        seeds = np.unique(seeds, axis=0) if len(seeds) else seeds  # sorted by x, y, z
        n_cells = len(seeds)
        if n_cells < 2:
            raise CamDodgeError(
                f"Could not place seed points inside '{source.name}': it encloses (almost) no "
                "volume; close it or give it thickness (a Solidify modifier)"
            )

        steps = voronoi.voronoi_steps(seeds, low, high, box_tags, eps, bounds=bounds)
        cells = yield from within("Voronoi cells", steps, 0, voronoi_end)
        reference = seeds
    if by_surface:
        polygon = solid.fan_triangle_polygons(source.sizes)
        triangles = source.co[solid.fan_triangles(source.loop_vertices, source.sizes)]
        triangle_index = np.flatnonzero(usable[polygon])  # outer faces are tagged with it
        triangles, polygon = triangles[triangle_index], polygon[triangle_index]
        sel_n, sel_h = plane_n[cut_planes], plane_h[cut_planes]

        def inside_solid(points):
            return solid.inside_planes(points, sel_n, sel_h + eps)

        cells = yield from within(
            "Cutting to the surface",
            surface_cut.cut_to_convex_steps(
                cells, n_cells, triangles, triangle_index, plane_of_polygon[polygon],
                inside_solid, eps,
            ),
            voronoi_end, end,
        )  # fmt: skip
    elif convex:  # (the Booleans cut the others)
        cells = core.clip_to_planes(cells, bounds[0], bounds[1], n_cells, eps)
    volume, centroid = core.volumes_centroids(cells, n_cells, reference)
    planes = None if by_surface else (plane_n, plane_h, plane_of_polygon, centroids)
    return cells, n_cells, volume, centroid, planes, convex, reference
