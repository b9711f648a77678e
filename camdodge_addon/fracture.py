"""Fracture a mesh object into fragment objects: the Blender side of ``core/cells.py``.

``fracture(obj, ...)`` validates everything first (bad input raises ``CamDodgeError`` and
changes nothing), computes the cells in numpy, then builds one mesh per fragment with
``foreach_set`` and links the objects into a new collection ``"<source> fragments"``.

Convex sources are cut exactly: each cell is the source's face half-spaces intersected
with its Voronoi (or grid) walls. Non-convex closed sources are cut in two steps: cells of
the source's bounding box clipped by the faces that support the whole mesh, then each cell
intersected with the mesh by an EXACT Boolean modifier (evaluated for all cells in one
depsgraph update). That costs roughly 10-40 ms per fragment on top of the convex path, so
a non-convex source into 512 fragments takes seconds rather than a fraction of one, and a
cell that straddles a hole or a notch can come out as two pieces in one fragment.
"""

import bpy
import numpy as np
from mathutils import Matrix

from . import compat
from .core import cells as core
from .errors import CamDodgeError
from .progress import Progress
from .properties import MAX_FRAGMENTS

INTERIOR_MATERIAL_NAME = "CamDodge Interior"
MASS_PROPERTY = "camdodge_mass"
_COLLECTION_OWNER = "camdodge_fragments_of"
_METHODS = ("VORONOI", "GRID")


class FragmentList(list):
    """The fragments, in order; ``warnings`` lists what the artist should know."""

    def __init__(self, items=(), warnings=()):
        super().__init__(items)
        self.warnings = list(warnings)


# --- Reading and validating the source ---------------------------------------------------


def world_matrix(obj):
    """The object's world matrix, also when it is disabled in the viewport.

    A hidden source (``hide_viewport``) is not evaluated, so after a file is reopened its
    ``matrix_world`` is the identity: rebuild it from the parent chain and the object's own
    transform (constraints do not apply to a disabled object anyway).
    """
    if not obj.hide_viewport:
        return np.array(obj.matrix_world, dtype=float)
    basis = np.array(obj.matrix_basis, dtype=float)
    if obj.parent is None:
        return basis
    return world_matrix(obj.parent) @ np.array(obj.matrix_parent_inverse, dtype=float) @ basis


class _Source:
    """World-space arrays of the source mesh (float64), read in bulk."""

    def __init__(self, obj):
        mesh = obj.data
        n_vertices, n_loops, n_polygons = len(mesh.vertices), len(mesh.loops), len(mesh.polygons)
        co = np.empty(n_vertices * 3, np.float32)
        mesh.vertices.foreach_get("co", co)
        matrix = world_matrix(obj)
        self.co = co.reshape(-1, 3).astype(float) @ matrix[:3, :3].T + matrix[:3, 3]
        self.sizes = np.empty(n_polygons, np.int32)
        mesh.polygons.foreach_get("loop_total", self.sizes)
        self.sizes = self.sizes.astype(np.int64)
        self.loop_vertices = np.empty(n_loops, np.int32)
        mesh.loops.foreach_get("vertex_index", self.loop_vertices)
        self.loop_edges = np.empty(n_loops, np.int32)
        mesh.loops.foreach_get("edge_index", self.loop_edges)
        self.material_index = np.empty(n_polygons, np.int32)
        mesh.polygons.foreach_get("material_index", self.material_index)
        self.n_edges = len(mesh.edges)
        self.uv_name = None
        self.loop_uv = None
        uv_layer = mesh.uv_layers.active
        if uv_layer is not None and n_loops:
            self.uv_name = uv_layer.name
            uv = np.empty(n_loops * 2, np.float32)
            uv_layer.data.foreach_get("uv", uv)
            self.loop_uv = uv.reshape(-1, 2).astype(float)
        # A mirroring transform turns faces inside out: reverse the loop order to match.
        if n_loops and np.linalg.det(matrix[:3, :3]) < 0:
            starts = np.cumsum(self.sizes) - self.sizes
            poly = np.repeat(np.arange(n_polygons), self.sizes)
            local = np.arange(n_loops) - starts[poly]
            order = starts[poly] + (self.sizes[poly] - 1 - local)
            self.loop_vertices = self.loop_vertices[order]
            if self.loop_uv is not None:
                self.loop_uv = self.loop_uv[order]
        self.low = self.co.min(axis=0) if n_vertices else np.zeros(3)
        self.high = self.co.max(axis=0) if n_vertices else np.zeros(3)
        self.scale = float(np.linalg.norm(self.high - self.low))


def _validate_object(obj):
    if obj is None:
        raise CamDodgeError("Nothing to fracture: select a mesh object")
    if not isinstance(obj, bpy.types.Object):
        raise CamDodgeError(f"Cannot fracture {obj!r}: it is not a Blender object")
    if obj.type != "MESH":
        raise CamDodgeError(f"'{obj.name}' is a {obj.type.lower()}, not a mesh: select a mesh")
    if obj.library is not None or obj.data.library is not None:
        raise CamDodgeError(
            f"'{obj.name}' is linked from a library file: make it local first (Object > "
            "Relations > Make Local)"
        )
    if obj.mode == "EDIT" or obj.data.is_editmode:
        raise CamDodgeError(f"'{obj.name}' is in Edit Mode: switch to Object Mode first")
    if obj.camdodge.role == "FRAGMENT":
        raise CamDodgeError(
            f"'{obj.name}' is already a CamDodge fragment: fracture its source instead"
        )
    bpy.context.view_layer.update()  # syncs membership and matrix_world after edits
    if obj.name not in bpy.context.view_layer.objects:
        raise CamDodgeError(f"'{obj.name}' is not in the current view layer")


def _validate_settings(method, count, grid, seed, cluster, noise, density, interior_material):
    if method not in _METHODS:
        raise CamDodgeError(f"Unknown method {method!r}: use one of {', '.join(_METHODS)}")
    if grid is not None:
        if int(grid) != grid or grid < 2 or grid**3 > MAX_FRAGMENTS:
            limit = int(MAX_FRAGMENTS ** (1 / 3))
            raise CamDodgeError(f"Grid size must be a whole number from 2 to {limit}")
    elif int(count) != count or not 2 <= count <= MAX_FRAGMENTS:
        raise CamDodgeError(
            f"Fragment count must be a whole number from 2 to {MAX_FRAGMENTS} (got {count})"
        )
    if method == "GRID" and grid is None and core.grid_size(count) ** 3 > MAX_FRAGMENTS:
        raise CamDodgeError(f"A grid for {count} fragments exceeds the {MAX_FRAGMENTS} limit")
    if int(seed) != seed or seed < 0:
        raise CamDodgeError(f"Seed must be a whole number >= 0 (got {seed})")
    if not 0.0 <= cluster <= 1.0:
        raise CamDodgeError(f"Cluster must be between 0 and 1 (got {cluster})")
    if not 0.0 <= noise <= 1.0:
        raise CamDodgeError(f"Noise must be between 0 and 1 (got {noise})")
    if not density > 0:
        raise CamDodgeError(f"Density must be positive (got {density} kg/m^3)")
    if interior_material is not None and not isinstance(interior_material, bpy.types.Material):
        raise CamDodgeError("interior_material must be a Blender material (or None)")


def _validate_mesh(obj, source):
    if not len(source.sizes):
        raise CamDodgeError(f"'{obj.name}' has no faces: nothing to fracture")
    uses = np.bincount(source.loop_edges, minlength=source.n_edges)
    open_edges = int((uses == 1).sum())
    crowded_edges = int((uses > 2).sum())
    if open_edges:
        raise CamDodgeError(
            f"'{obj.name}' is not closed ({open_edges} open edges): fracture needs a solid; "
            "fill the holes (Select > All by Trait > Non Manifold)"
        )
    if crowded_edges:
        raise CamDodgeError(
            f"'{obj.name}' is not manifold ({crowded_edges} edges shared by more than two "
            "faces): fracture needs a clean solid"
        )
    volume = core.mesh_volume(source.co, source.loop_vertices, source.sizes)
    if not volume > 1e-9 * max(source.scale, 1e-9) ** 3:
        raise CamDodgeError(
            f"'{obj.name}' encloses no volume or its normals point inward: recalculate "
            "normals (Mesh > Normals > Recalculate Outside)"
        )
    return volume


# --- Geometry ---------------------------------------------------------------------------


def _compute(source, method, count, grid, seed, cluster, center, noise, progress):
    """Cells of the source: (cells, n_cells, volume, centroid, plane data, convex)."""
    eps = 1e-9 * source.scale
    normals, offsets, centroids, areas = core.polygon_planes(
        source.co, source.loop_vertices, source.sizes
    )
    usable = areas > 1e-12 * source.scale**2
    first, plane_of_polygon = core.coplanar_groups(normals, offsets, source.scale)
    plane_n, plane_h = normals[first], offsets[first]
    plane_ok = np.zeros(len(first), bool)
    np.logical_or.at(plane_ok, plane_of_polygon, usable)
    convex = core.is_convex(source.co, plane_n[plane_ok], plane_h[plane_ok], 1e-6 * source.scale)
    if convex:
        cut_planes = plane_ok
    else:
        cut_planes = plane_ok & core.supporting_planes(
            source.co, plane_n, plane_h, 1e-6 * source.scale
        )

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
    bounds = (np.where(cut_planes[:, None], plane_n, 0.0), np.where(cut_planes, plane_h, 1.0))
    if method == "GRID":
        n = grid if grid is not None else core.grid_size(count)
        n_cells = n**3
        reference = core.grid_seeds(source.low, source.high, n, noise, rng)
        if noise > 0:
            # Voronoi cells of jittered box centres: even sizes, irregular shapes.
            cells = core.voronoi_cells(
                reference, source.low, source.high, box_tags, eps, bounds=bounds
            )
        else:
            cells = core.grid_cells(source.low, source.high, n, box_tags)
    else:
        if convex:
            sel_n, sel_h = plane_n[cut_planes], plane_h[cut_planes]

            def inside(points):
                return np.all(points @ sel_n.T <= sel_h, axis=1)
        else:
            triangles = source.co[core.fan_triangles(source.loop_vertices, source.sizes)]

            def inside(points):
                return core.inside_closed_mesh(points, triangles)

        seeds = core.sample_seeds(count, rng, source.low, source.high, inside, center, cluster)
        seeds = np.unique(seeds, axis=0) if len(seeds) else seeds  # sorted by x, y, z
        n_cells = len(seeds)
        if n_cells < 2:
            raise CamDodgeError("Could not place seed points inside the mesh: is it too thin?")

        def on_round(done_rounds, alive):
            progress.update(min(done_rounds, 40))

        cells = core.voronoi_cells(
            seeds, source.low, source.high, box_tags, eps, on_round=on_round, bounds=bounds
        )
        reference = seeds
    cells = core.clip_to_planes(cells, bounds[0], bounds[1], n_cells, eps)
    volume, centroid = core.volumes_centroids(cells, n_cells, reference)
    planes = (plane_n, plane_h, plane_of_polygon, centroids)
    return cells, n_cells, volume, centroid, planes, convex


def _polygon_uv_and_materials(welded, source, planes, n_source_materials, interior_index):
    """Material index per fragment polygon and UV per loop (or None without a UV map)."""
    plane_n, plane_h, plane_of_polygon, source_centroids = planes
    tags = welded["polygon_tags"]
    sizes = welded["polygon_sizes"]
    loop_xyz = welded["loop_xyz"]
    poly = np.repeat(np.arange(len(sizes)), sizes)
    poly_centre = (
        np.stack([np.bincount(poly, loop_xyz[:, k], len(sizes)) for k in range(3)], axis=1)
        / sizes[:, None]
    )
    outer = np.flatnonzero(tags >= 0)
    source_polygon = np.full(len(sizes), -1, np.int64)
    if len(outer):
        source_polygon[outer] = core.nearest_polygon_on_plane(
            poly_centre[outer], tags[outer], plane_of_polygon, source_centroids
        )
    material = np.full(len(sizes), interior_index, np.int32)
    if len(outer):
        material[outer] = np.minimum(
            source.material_index[source_polygon[outer]], max(n_source_materials - 1, 0)
        )
    if source.loop_uv is None:
        return material, None
    # Interior faces: a planar projection in world units; outer faces: the source's UVs.
    normals = np.zeros((len(sizes), 3))
    inner = tags < 0
    if inner.any():
        starts = np.cumsum(sizes) - sizes
        following = np.arange(1, len(loop_xyz) + 1)
        following[starts + sizes - 1] = starts
        newell = np.cross(loop_xyz, loop_xyz[following])
        normals = np.stack([np.bincount(poly, newell[:, k], len(sizes)) for k in range(3)], 1)
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    uv = np.zeros((len(loop_xyz), 2))
    inner_loops = np.flatnonzero(inner[poly])
    if len(inner_loops):
        u, v = core._plane_basis(normals[poly[inner_loops]])
        p = loop_xyz[inner_loops]
        uv[inner_loops] = np.stack([np.einsum("ij,ij->i", p, u), np.einsum("ij,ij->i", p, v)], 1)
    outer_loops = np.flatnonzero(~inner[poly])
    if len(outer_loops):
        source_normals = core.polygon_planes(source.co, source.loop_vertices, source.sizes)[0]
        maps = core.fit_uv_maps(
            source.co, source.loop_vertices, source.sizes, source.loop_uv, source_normals
        )
        uv[outer_loops] = core.evaluate_uv(
            loop_xyz[outer_loops], source_polygon[poly[outer_loops]], maps
        )
    return material, uv


# --- Scene changes -----------------------------------------------------------------------


def _interior_material(given):
    if given is not None:
        return given
    material = bpy.data.materials.get(INTERIOR_MATERIAL_NAME)
    if material is None or material.library is not None:
        material = bpy.data.materials.new(INTERIOR_MATERIAL_NAME)
        material.diffuse_color = (0.42, 0.36, 0.3, 1.0)
        compat.use_material_nodes(material)
        tree = material.node_tree
        bsdf = tree.nodes.get("Principled BSDF") if tree is not None else None
        if bsdf is not None:
            bsdf.inputs["Base Color"].default_value = (0.42, 0.36, 0.3, 1.0)
    return material


def fragments_of(source):
    """The fragment objects made from ``source``, by fragment index."""
    found = [
        o for o in bpy.data.objects if o.camdodge.role == "FRAGMENT" and o.camdodge.source == source
    ]
    return sorted(found, key=lambda o: o.camdodge.fragment_index)


def _remove_fragments(source):
    objects = fragments_of(source)
    meshes = {o.data for o in objects if o.data is not None}
    collections = [c for c in bpy.data.collections if c.get(_COLLECTION_OWNER) == source]
    if objects:
        bpy.data.batch_remove(objects)
    orphans = [m for m in meshes if m.users == 0]
    if orphans:
        bpy.data.batch_remove(orphans)
    empty = [c for c in collections if not c.all_objects and not c.children]
    if empty:
        bpy.data.batch_remove(empty)


def _parent_collection(obj, scene):
    own = obj.users_collection[0] if obj.users_collection else scene.collection
    if own == scene.collection:
        return scene.collection
    for candidate in [scene.collection, *scene.collection.children_recursive]:
        if own.name in candidate.children:
            return candidate
    return scene.collection


def _build_objects(
    names, welded, centroid, materials_list, material, uv, uv_name, collection, progress, created
):
    """One mesh and object per cell; everything made is appended to ``created`` at once."""
    vertex_offsets = welded["vertex_offsets"]
    loop_offsets = welded["loop_offsets"]
    polygon_offsets = welded["polygon_offsets"]
    sizes = welded["polygon_sizes"]
    vertex_cell = np.repeat(np.arange(len(vertex_offsets) - 1), np.diff(vertex_offsets))
    local = (welded["vertices"] - centroid[vertex_cell]).astype(np.float32)
    loops = welded["loop_vertices"].astype(np.int32)
    loop_start = (np.cumsum(sizes) - sizes).astype(np.int64)
    loop_start -= loop_offsets[
        np.repeat(np.arange(len(polygon_offsets) - 1), np.diff(polygon_offsets))
    ]
    loop_start = loop_start.astype(np.int32)
    material = material.astype(np.int32)
    uv32 = uv.astype(np.float32) if uv is not None else None
    # All meshes first, then all objects: Mesh.materials.append scans every object in the
    # file, so appending while thousands of fragment objects exist is quadratic.
    meshes = []
    for i, (cell, name) in enumerate(names):
        v0, v1 = vertex_offsets[cell], vertex_offsets[cell + 1]
        l0, l1 = loop_offsets[cell], loop_offsets[cell + 1]
        p0, p1 = polygon_offsets[cell], polygon_offsets[cell + 1]
        mesh = bpy.data.meshes.new(name)
        mesh.vertices.add(v1 - v0)
        mesh.vertices.foreach_set("co", local[v0:v1].ravel())
        mesh.loops.add(l1 - l0)
        mesh.loops.foreach_set("vertex_index", loops[l0:l1])
        mesh.polygons.add(p1 - p0)
        mesh.polygons.foreach_set("loop_start", loop_start[p0:p1])
        mesh.polygons.foreach_set("material_index", material[p0:p1])
        mesh.update(calc_edges=True)
        for mat in materials_list:
            mesh.materials.append(mat)
        if uv32 is not None:
            mesh.uv_layers.new(name=uv_name).data.foreach_set("uv", uv32[l0:l1].ravel())
        meshes.append(mesh)
        created.append(mesh)
        if i % 64 == 0:
            progress.update(40 + 45 * i // max(len(names), 1))
    objects = []
    for (cell, name), mesh in zip(names, meshes, strict=True):
        ob = bpy.data.objects.new(name, mesh)
        # Through matrix_world, so it is right before the next depsgraph update.
        ob.matrix_world = Matrix.Translation(centroid[cell])
        collection.objects.link(ob)
        objects.append(ob)
        created.append(ob)
    progress.update(90)
    return objects


def _cut_with_mesh(objects, source_obj, created):
    """Intersect each (convex) cell object with the source mesh; returns their volumes.

    The cell meshes are replaced (and dropped from ``created``: objects own their meshes).
    """
    for ob in objects:
        mod = ob.modifiers.new("CamDodge Cut", "BOOLEAN")
        mod.operation = "INTERSECT"
        mod.solver = "EXACT"
        mod.object = source_obj
        mod.material_mode = "TRANSFER"
    depsgraph = bpy.context.evaluated_depsgraph_get()
    old_meshes = []
    for ob in objects:
        cut = bpy.data.meshes.new_from_object(ob.evaluated_get(depsgraph))
        ob.modifiers.clear()
        old_meshes.append(ob.data)
        cut.name = ob.data.name
        ob.data = cut
    created[:] = [c for c in created if not isinstance(c, bpy.types.Mesh)]
    bpy.data.batch_remove(old_meshes)
    volumes, centroids = [], []
    for ob in objects:
        mesh = ob.data
        co = np.empty(len(mesh.vertices) * 3, np.float32)
        mesh.vertices.foreach_get("co", co)
        co = co.reshape(-1, 3).astype(float)
        sizes = np.empty(len(mesh.polygons), np.int32)
        mesh.polygons.foreach_get("loop_total", sizes)
        lv = np.empty(len(mesh.loops), np.int32)
        mesh.loops.foreach_get("vertex_index", lv)
        volume, centre = core.mesh_volume_centroid(co, lv, sizes)
        if volume > 0:
            # Move the origin to the piece's own centre of mass.
            mesh.vertices.foreach_set("co", (co - centre).astype(np.float32).ravel())
            mesh.update()
            ob.matrix_world = Matrix.Translation(np.array(ob.location) + centre)
        volumes.append(volume)
        centroids.append(centre)
    return np.array(volumes)


def fracture(
    obj,
    *,
    method="VORONOI",
    count=125,
    seed=0,
    cluster=0.0,
    center=None,
    noise=0.0,
    density=1000.0,
    interior_material=None,
    grid=None,
    progress=True,
):
    """Break mesh ``obj`` into fragment objects; returns them as a ``FragmentList``.

    method: "VORONOI" (``count`` cells around random seed points inside the mesh, pulled
        toward ``center`` (world point, default the object's bounding-box centre) by
        ``cluster`` in [0, 1]) or "GRID" (n x n x n boxes of the bounding box with
        n = round(count^(1/3)), e.g. 125 -> 5, 500 -> 8; or give ``grid=n``). GRID with
        ``noise`` in (0, 1]: the Voronoi cells of the box centres, each moved at random by
        up to noise/2 of a box (even sizes, irregular shapes). ``noise`` has no effect on
        VORONOI (its seeds are random already).
    seed: same seed, same fragments. density: kg/m^3; each fragment's mass (volume x
        density) goes into its custom property ``"camdodge_mass"``.
    Fragments are named ``"<obj>_frag_0000"`` ... in a new collection ``"<obj> fragments"``
    beside the source's collection, origins at their centres of mass, with identity
    rotation and scale. ``obj`` becomes role SOURCE and is hidden (not deleted); an earlier
    fracture of ``obj`` is replaced. Cells that come out empty are dropped and listed in
    ``result.warnings``. Limit: ``properties.MAX_FRAGMENTS`` fragments.
    """
    _validate_object(obj)
    _validate_settings(method, count, grid, seed, cluster, noise, density, interior_material)
    source = _Source(obj)
    source_volume = _validate_mesh(obj, source)
    if center is not None:
        center = np.asarray(center, float)
        if center.shape != (3,) or not np.all(np.isfinite(center)):
            raise CamDodgeError("center must be a 3D point (x, y, z)")

    with Progress("Fracturing", 100, quiet=not progress) as bar:
        cells, n_cells, volume, centroid, planes, convex = _compute(
            source, method, count, grid, seed, cluster, center, noise, bar
        )
        warnings = []
        kept = np.flatnonzero(volume > 1e-12 * source.scale**3)
        requested = (
            (grid**3 if grid is not None else core.grid_size(count) ** 3)
            if method == "GRID"
            else count
        )
        if method == "GRID" and grid is None and requested != count:
            warnings.append(
                f"Grid: {count} fragments rounded to {requested} "
                f"(n = {round(requested ** (1 / 3))})"
            )
        if n_cells < requested and method == "VORONOI":
            warnings.append(f"Only {n_cells} seed points fit inside '{obj.name}'")
        welded = core.weld(cells, n_cells)

        source_materials = [slot.material for slot in obj.material_slots] or [None]
        had_interior = bpy.data.materials.get(INTERIOR_MATERIAL_NAME)
        interior = _interior_material(interior_material)
        materials_list = [*source_materials, interior]
        material, uv = _polygon_uv_and_materials(
            welded, source, planes, len(source_materials), len(source_materials)
        )

        # Everything is computed: now change the scene.
        scene = bpy.context.scene
        _remove_fragments(obj)
        created = [] if interior in (interior_material, had_interior) else [interior]
        try:
            collection = bpy.data.collections.new(f"{obj.name} fragments")
            created.append(collection)
            collection[_COLLECTION_OWNER] = obj
            _parent_collection(obj, scene).children.link(collection)
            prefix = f"{obj.name}_frag_" if convex else f"{obj.name}_cut_"
            names = [(int(c), f"{prefix}{i:04d}") for i, c in enumerate(kept)]
            objects = _build_objects(
                names, welded, centroid, materials_list, material, uv, source.uv_name,
                collection, bar, created,
            )  # fmt: skip
            volumes = volume[kept]
            if not convex:
                volumes = _cut_with_mesh(objects, obj, created)
                empty = [o for o, v in zip(objects, volumes, strict=True) if not v > 0]
                if empty:
                    meshes = [o.data for o in empty]
                    gone = {e.as_pointer() for e in empty + meshes}
                    created[:] = [c for c in created if c.as_pointer() not in gone]
                    bpy.data.batch_remove(empty)
                    bpy.data.batch_remove(meshes)
                objects = [o for o, v in zip(objects, volumes, strict=True) if v > 0]
                volumes = volumes[volumes > 0]
                for i, ob in enumerate(objects):
                    ob.name = ob.data.name = f"{obj.name}_frag_{i:04d}"
            dropped = n_cells - len(objects)
            if dropped:
                warnings.append(f"{dropped} empty cells dropped: {len(objects)} fragments made")
            for i, (ob, vol) in enumerate(zip(objects, volumes, strict=True)):
                ob.camdodge.role = "FRAGMENT"
                ob.camdodge.source = obj
                ob.camdodge.fragment_index = i
                ob.camdodge.volume = float(vol)
                ob[MASS_PROPERTY] = float(vol * density)
        except Exception:
            _discard(created)
            raise

        obj.camdodge.role = "SOURCE"
        obj.hide_set(True)
        obj.hide_viewport = True
        obj.hide_render = True
        bar.update(100)
    total = float(np.sum(volumes))
    if abs(total - source_volume) > (1e-3 if convex else 1e-2) * source_volume:
        warnings.append(
            f"Fragment volumes sum to {total:.6g} m^3, the source has {source_volume:.6g} m^3"
        )
    return FragmentList(objects, warnings)


def _discard(created):
    """Remove what a failed fracture made (objects, their current meshes, the collection)."""
    unique = {}
    for c in created:
        try:
            unique[c.as_pointer()] = c
            if isinstance(c, bpy.types.Object) and c.data is not None:
                unique[c.data.as_pointer()] = c.data
        except ReferenceError:  # already removed
            pass
    if unique:
        bpy.data.batch_remove(list(unique.values()))


def restore_source(obj):
    """Delete the fragments of ``obj`` (a source or one of its fragments); show the source."""
    if obj is None:
        raise CamDodgeError("Nothing selected: select a fractured object or a fragment")
    source = obj.camdodge.source if obj.camdodge.role == "FRAGMENT" else obj
    if source is None:
        raise CamDodgeError(f"'{obj.name}' is a fragment whose source no longer exists")
    if source.camdodge.role != "SOURCE" and not fragments_of(source):
        raise CamDodgeError(f"'{source.name}' has not been fractured")
    _remove_fragments(source)
    source.camdodge.role = "NONE"
    source.hide_viewport = False
    source.hide_render = False
    if source.name in bpy.context.view_layer.objects:
        source.hide_set(False)
