"""Mesh I/O of the fracture: read a source mesh in bulk, write fragment meshes in bulk.

``SourceMesh`` reads a mesh object's world-space arrays with ``foreach_get``;
``build_objects_steps`` writes one mesh and object per cell with ``foreach_set``;
``boolean_cut.py`` cuts cells to a non-convex source. Both are step generators
(``core/steps.py``): they yield (done, total) between batches.
The cell maths itself is in ``core/cells.py`` (no bpy).
"""

import bpy
import numpy as np
from mathutils import Matrix

from ..core import rows, sharp_edges, solid, surface_uv
from . import compat

INTERIOR_MATERIAL_NAME = "CamDodge Interior"


def bulk(sequence, name, dtype, width=1):
    """One property of every item of a bpy collection, by ``foreach_get``: (n,) or (n, width)."""
    values = np.empty(len(sequence) * width, dtype)
    sequence.foreach_get(name, values)
    return values.reshape(-1, width) if width > 1 else values


class SourceMesh:
    """World-space arrays (float64) of the mesh the artist sees, read in bulk.

    That is the evaluated mesh (modifiers applied, as in the viewport); the object, its mesh
    and its modifier stack are only read. A source disabled in the viewport (an earlier
    fracture's) is not evaluated by the depsgraph, so it is enabled for the read and
    disabled again.
    """

    def __init__(self, obj):
        self.name = obj.name
        disabled = obj.hide_viewport
        if disabled:
            obj.hide_viewport = False
            bpy.context.view_layer.update()
        try:
            depsgraph = bpy.context.evaluated_depsgraph_get()
            evaluated = obj.evaluated_get(depsgraph)
            # Instances (Geometry Nodes, particles) are drawn with it but are not its mesh.
            # (Only a modifier makes them: the scene's instances are not walked otherwise.)
            self.instances = 0
            if obj.modifiers:
                self.instances = sum(
                    1 for i in depsgraph.object_instances
                    if i.is_instance and i.parent is not None and i.parent.original == obj
                )  # fmt: skip
            matrix = np.array(evaluated.matrix_world, dtype=float)
            mesh = evaluated.to_mesh()
            try:
                self._read(mesh, matrix)
            finally:
                evaluated.to_mesh_clear()
        finally:
            if disabled:
                obj.hide_viewport = True
                bpy.context.view_layer.update()

    def _read(self, mesh, matrix):
        co = bulk(mesh.vertices, "co", np.float32, 3)
        sizes = bulk(mesh.polygons, "loop_total", np.int32)
        self.read_polygons = len(sizes)  # before the weld drops repeated and collapsed ones
        # A millionth of the mesh's size: float noise (a NURBS seam), far below sight.
        tolerance = 1e-6 * float(np.linalg.norm(np.ptp(co, axis=0))) if len(co) else 0.0
        co, self.loop_vertices, self.sizes, kept_loops, kept_polygons, edges = (
            solid.weld_coincident(co, bulk(mesh.loops, "vertex_index", np.int32), sizes, tolerance)
        )
        self.loop_edges, self.n_edges = edges
        # Per loop, whether the edge to the next corner is sharp: marked so (Shade Auto
        # Smooth, Smooth by Angle), or a seam between faces that share no vertex there
        # until welded (Blender shades those split).
        loop_edge = bulk(mesh.loops, "edge_index", np.int32)
        sharp_edge = np.bincount(loop_edge, minlength=len(mesh.edges)) == 1
        marked = mesh.attributes.get("sharp_edge")
        if marked is not None and marked.domain == "EDGE" and marked.data_type == "BOOLEAN":
            sharp_edge |= bulk(marked.data, "value", bool)
        self.loop_sharp = sharp_edge[loop_edge][kept_loops]
        self.co = co.astype(float) @ matrix[:3, :3].T + matrix[:3, 3]
        n_loops = len(self.loop_vertices)
        self.material_index = bulk(mesh.polygons, "material_index", np.int32)[kept_polygons]
        self.smooth = bulk(mesh.polygons, "use_smooth", bool)[kept_polygons]
        self.uv_name = None
        self.loop_uv = None
        uv_layer = mesh.uv_layers.active
        if uv_layer is not None and n_loops:
            self.uv_name = uv_layer.name
            self.loop_uv = bulk(uv_layer.data, "uv", np.float32, 2).astype(float)[kept_loops]
        # A mirroring transform turns faces inside out: reverse the loop order to match.
        if n_loops and np.linalg.det(matrix[:3, :3]) < 0:
            self.reverse_faces()
        self.low = self.co.min(axis=0) if len(self.co) else np.zeros(3)
        self.high = self.co.max(axis=0) if len(self.co) else np.zeros(3)
        self.scale = float(np.linalg.norm(self.high - self.low))
        self.turned_outward = False  # the fracture's check turns an inside-out solid outward

    def smooth_pairs(self):
        """The pairs of polygons shaded smoothly across an edge (``sharp_edges``)."""
        return sharp_edges.smooth_polygon_pairs(self.loop_vertices, self.sizes, self.loop_sharp)

    def reverse_faces(self):
        """Turn every face the other way round (each polygon's loops in reverse order)."""
        starts = np.cumsum(self.sizes) - self.sizes
        poly = np.repeat(np.arange(len(self.sizes)), self.sizes)
        local = np.arange(len(self.loop_vertices)) - starts[poly]
        order = starts[poly] + (self.sizes[poly] - 1 - local)
        self.loop_vertices = self.loop_vertices[order]
        if self.loop_uv is not None:
            self.loop_uv = self.loop_uv[order]
        # Loop j's edge now runs back to the corner before it: the previous loop's edge.
        previous_edge = order[rows.next_loops(self.sizes)]
        self.loop_sharp = self.loop_sharp[previous_edge]
        self.loop_edges = self.loop_edges[previous_edge]


def polygon_uv_and_materials(welded, source, planes, n_source_materials, interior_index):
    """Material index and smooth flag per fragment polygon, UV per loop (None without a UV
    map), and the source polygon of each (-1 for inner faces): outer faces take their
    source polygon's material, shading and UVs, inner faces the interior material, flat.

    ``planes`` (normals, offsets, plane of each source polygon, their centroids): outer faces
    are tagged with their source plane. ``planes`` None: they are tagged with the source's
    fan triangle (``solid.fan_triangles``) they were cut from.
    """
    tags = welded["polygon_tags"]
    sizes = welded["polygon_sizes"]
    loop_xyz = welded["loop_xyz"]
    poly = np.repeat(np.arange(len(sizes)), sizes)
    outer = np.flatnonzero(tags >= 0)
    source_polygon = np.full(len(sizes), -1, np.int64)
    if planes is None:
        fan_loops = solid.fan_triangles(np.arange(len(source.loop_vertices)), source.sizes)
        source_polygon[outer] = solid.fan_triangle_polygons(source.sizes)[tags[outer]]
    elif len(outer):
        plane_of_polygon, source_centroids = planes[2:]
        poly_centre = (
            np.stack([np.bincount(poly, loop_xyz[:, k], len(sizes)) for k in range(3)], axis=1)
            / sizes[:, None]
        )
        source_polygon[outer] = surface_uv.nearest_polygon_on_plane(
            poly_centre[outer], tags[outer], plane_of_polygon, source_centroids
        )
    material = np.full(len(sizes), interior_index, np.int32)
    if len(outer):
        material[outer] = np.minimum(
            source.material_index[source_polygon[outer]], max(n_source_materials - 1, 0)
        )
    smooth = np.zeros(len(sizes), bool)
    smooth[outer] = source.smooth[source_polygon[outer]]
    if source.loop_uv is None:
        return material, None, smooth, source_polygon
    # Interior faces: a planar projection in world units; outer faces: the source's UVs.
    normals = np.zeros((len(sizes), 3))
    inner = tags < 0
    if inner.any():
        following = rows.next_loops(sizes)
        newell = rows.cross(loop_xyz, np.take(loop_xyz, following, axis=0))
        normals = np.stack([np.bincount(poly, newell[:, k], len(sizes)) for k in range(3)], 1)
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    uv = np.zeros((len(loop_xyz), 2))
    inner_loops = np.flatnonzero(inner[poly])
    if len(inner_loops):
        u, v = rows.plane_basis(normals[poly[inner_loops]])
        p = loop_xyz[inner_loops]
        uv[inner_loops] = np.stack([np.einsum("ij,ij->i", p, u), np.einsum("ij,ij->i", p, v)], 1)
    outer_loops = np.flatnonzero(~inner[poly])
    if len(outer_loops) and planes is None:
        corner_loops = fan_loops[tags[poly[outer_loops]]]
        # Row gathers by np.take (numpy's fancy indexing of (n, 3) arrays costs ~4x).
        uv[outer_loops] = surface_uv.barycentric_uv(
            np.take(loop_xyz, outer_loops, axis=0),
            np.take(source.co, source.loop_vertices[corner_loops], axis=0),
            np.take(source.loop_uv, corner_loops, axis=0),
        )
    elif len(outer_loops):
        source_normals = solid.polygon_planes(source.co, source.loop_vertices, source.sizes)[0]
        maps = surface_uv.fit_uv_maps(
            source.co, source.loop_vertices, source.sizes, source.loop_uv, source_normals
        )
        uv[outer_loops] = surface_uv.evaluate_uv(
            loop_xyz[outer_loops], source_polygon[poly[outer_loops]], maps
        )
    return material, uv, smooth, source_polygon


# --- Scene changes -----------------------------------------------------------------------


def interior_material(given):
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


def build_objects_steps(
    names, welded, centroid, materials_list, material, uv, smooth, uv_name, collection, journal,
    sharp=None, batch=64,
):  # fmt: skip
    """One mesh and object per cell; everything made is noted in ``journal``. ``sharp``: per
    loop, whether the edge to its next corner is sharp (the ``sharp_edge`` attribute).

    A step generator: yields (meshes made, cells) every ``batch`` meshes; returns the objects.
    """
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
        mesh.polygons.foreach_set("use_smooth", smooth[p0:p1])
        mesh.update(calc_edges=True)
        if sharp is not None and sharp[l0:l1].any():
            edge_sharp = np.zeros(len(mesh.edges), bool)
            edge_sharp[bulk(mesh.loops, "edge_index", np.int32)[sharp[l0:l1]]] = True
            mesh.attributes.new("sharp_edge", "BOOLEAN", "EDGE").data.foreach_set(
                "value", edge_sharp
            )
        for mat in materials_list:
            mesh.materials.append(mat)
        if uv32 is not None:
            mesh.uv_layers.new(name=uv_name).data.foreach_set("uv", uv32[l0:l1].ravel())
        meshes.append(mesh)
        journal.created(mesh)
        if (i + 1) % batch == 0:
            yield i + 1, len(names)
    objects = []
    for (cell, name), mesh in zip(names, meshes, strict=True):
        ob = bpy.data.objects.new(name, mesh)
        # Through matrix_world, so it is right before the next depsgraph update.
        ob.matrix_world = Matrix.Translation(centroid[cell])
        collection.objects.link(ob)
        objects.append(ob)
        journal.created(ob)
    return objects
