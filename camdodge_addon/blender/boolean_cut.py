"""Cells cut to a non-convex, open or overlapping source by Blender's Boolean, a class of
cells per Boolean.

Cells of one colour class (``core/cell_colours.py``) do not touch, so they go into one mesh
and one Intersect cuts them all; each piece of the result goes back to its cell by the
nearest seed among the class's. A Boolean's cost grows with the source's faces and the
crossings, hardly with the cells it is given, so 7-9 Booleans replace one per cell.

The solver: Manifold (Blender 4.5 and newer), 5-20x faster than Exact, where the source is
a sound solid: one closed shell, or open and overlapping shells made one once (holes
filled, then the shells united: by Manifold where each shell is closed, else by Exact's
self-union with Self Intersection and Hole Tolerant). Exact otherwise, and before 4.5.
"""

import bpy
import numpy as np

from ..core import cell_colours, solid, surface_uv, winding
from ..core.cells import INTERIOR, Cells
from . import mesh as mesh_io

# Face attribute: the source polygon a face of the Boolean's result comes from, -1 for the
# cells' walls and the faces filling holes. (Exact's own UV interpolation can copy a wrong
# corner's UV onto an uncut face, so outer faces take theirs from the source polygon.)
SOURCE_FACE = "camdodge_source_face"


def boolean_solver(one_closed_shell):
    solvers = bpy.types.BooleanModifier.bl_rna.properties["solver"].enum_items.keys()
    return "MANIFOLD" if one_closed_shell and "MANIFOLD" in solvers else "EXACT"


def operand_object(source, materials, collection, journal, fill_holes=False):
    """A mesh object of the source's evaluated, world-space mesh (identity transform), with
    its materials, material indices, smooth flags and UVs (the Boolean transfers them).

    ``fill_holes``: faces inside the solid on an edge of three or more faces are left out
    (``winding.internal_faces``), each boundary loop gets a face, so the cut pieces close
    over the holes, and faces turned inside out against their neighbours are turned back.
    """
    kept = np.arange(len(source.sizes))
    loops = np.arange(len(source.loop_vertices))
    if fill_holes:
        internal = winding.internal_faces(
            source.co, source.loop_vertices, source.sizes, source.loop_edges, source.n_edges
        )
        kept, loops = np.flatnonzero(~internal), np.flatnonzero(~np.repeat(internal, source.sizes))
    uv = None if source.loop_uv is None else source.loop_uv[loops]
    data = _new_mesh("CamDodge Operand", source.co, source.loop_vertices[loops],
                     source.sizes[kept], source.material_index[kept], source.smooth[kept],
                     source.uv_name, uv, materials)  # fmt: skip
    if fill_holes:
        import bmesh  # after bpy: the bpy wheel provides it only once bpy is imported

        bm = bmesh.new()
        bm.from_mesh(data)
        bmesh.ops.holes_fill(bm, edges=bm.edges[:], sides=0)
        if not solid.consistently_oriented(source.loop_vertices[loops], source.sizes[kept]):
            bmesh.ops.recalc_face_normals(bm, faces=bm.faces[:])
        bm.to_mesh(data)
        bm.free()
    faces = np.full(len(data.polygons), -1, np.int32)
    faces[: len(kept)] = kept  # (filling faces come last)
    data.attributes.new(SOURCE_FACE, "INT", "FACE").data.foreach_set("value", faces)
    operand = bpy.data.objects.new("CamDodge Operand", data)
    collection.objects.link(operand)
    operand.hide_render = True
    if operand.name in bpy.context.view_layer.objects:
        operand.hide_set(True)  # out of sight between steps, still evaluated for the Booleans
    journal.created(data)
    journal.created(operand)
    return operand


def _new_mesh(name, co, loop_vertices, sizes, material, smooth, uv_name, uv, materials):
    data = bpy.data.meshes.new(name)
    data.vertices.add(len(co))
    data.vertices.foreach_set("co", np.asarray(co, np.float32).ravel())
    data.loops.add(len(loop_vertices))
    data.loops.foreach_set("vertex_index", np.asarray(loop_vertices, np.int32))
    data.polygons.add(len(sizes))
    data.polygons.foreach_set("loop_start", (np.cumsum(sizes) - sizes).astype(np.int32))
    data.polygons.foreach_set("material_index", np.asarray(material, np.int32))
    data.polygons.foreach_set("use_smooth", np.asarray(smooth, bool))
    if uv is not None:
        data.uv_layers.new(name=uv_name).data.foreach_set("uv", np.asarray(uv, np.float32).ravel())
    for m in materials:
        data.materials.append(m)
    data.update(calc_edges=True)
    return data


def _class_object(welded, members, attributes, uv_name, materials, collection, journal):
    """One object (world space) of the welded cells ``members``, with their attributes."""
    material, uv, smooth = attributes

    vertex_offsets = welded["vertex_offsets"]
    loop_offsets = welded["loop_offsets"]
    polygon_offsets = welded["polygon_offsets"]

    def ranges(offsets):
        return np.concatenate([np.arange(offsets[c], offsets[c + 1]) for c in members])

    vertices, loops = ranges(vertex_offsets), ranges(loop_offsets)
    polygons = ranges(polygon_offsets)
    shift = np.cumsum([0] + [vertex_offsets[c + 1] - vertex_offsets[c] for c in members])
    loop_shift = np.repeat(shift[:-1], [loop_offsets[c + 1] - loop_offsets[c] for c in members])
    data = journal.created(_new_mesh(
        "CamDodge Cells", welded["vertices"][vertices], welded["loop_vertices"][loops] + loop_shift,
        welded["polygon_sizes"][polygons], material[polygons], smooth[polygons], uv_name,
        None if uv is None else uv[loops], materials,
    ))  # fmt: skip
    faces = np.full(len(polygons), -1, np.int32)
    data.attributes.new(SOURCE_FACE, "INT", "FACE").data.foreach_set("value", faces)
    ob = journal.created(bpy.data.objects.new("CamDodge Cells", data))
    collection.objects.link(ob)
    return ob


def _read_pieces(data, members, reference, source, n_materials):
    """The cut mesh's polygons as Cells (each to its cell), material, UV and smooth: those
    from the source take its polygon's material, shading and UVs."""
    mesh = _MeshArrays(data, source.uv_name)
    n_polygons, from_source = len(mesh.sizes), mesh.from_source
    material, smooth = mesh.material, mesh.smooth
    uv = None if mesh.uv is None else mesh.uv.astype(float)
    corners = mesh.co.astype(float)[mesh.loop_vertices]
    sizes = mesh.sizes.astype(np.int64)
    poly = np.repeat(np.arange(n_polygons), sizes)
    centre = np.stack([np.bincount(poly, corners[:, k], n_polygons) for k in range(3)], 1)
    cell = cell_colours.nearest_member(centre / np.maximum(sizes, 1)[:, None], members, reference)
    outer = np.flatnonzero(from_source >= 0)
    polygon = from_source[outer]
    material[outer] = np.minimum(source.material_index[polygon], n_materials - 2)
    smooth[outer] = source.smooth[polygon]
    if uv is not None:
        loops = np.flatnonzero(from_source[poly] >= 0)
        uv[loops] = surface_uv.uv_on_polygons(
            corners[loops], from_source[poly[loops]], source.co, source.loop_vertices,
            source.sizes, source.loop_uv,
        )  # fmt: skip
    tag = np.where(from_source >= 0, from_source, INTERIOR)
    return Cells(corners, sizes, cell, tag.astype(np.int64)), material, uv, smooth


def cut_classes_steps(
    welded, reference, attributes, source, materials, collection, journal,
    solid_of_shells=False, batch=2,
):  # fmt: skip
    """Intersect the welded cells with the source mesh (the mesh the artist sees), one
    Boolean per colour class, ``batch`` classes per depsgraph update (evaluated in parallel).
    ``reference``: each cell's seed (or box centre).

    ``attributes``: (material per polygon, UV per loop or None, smooth per polygon) of the
    cells; ``materials`` the slots (the source's, then the interior material, last).
    A step generator: yields (classes cut, classes); returns (Cells, material, uv, smooth)
    of the pieces, polygons grouped by cell. Every temporary object is removed at the end;
    until then the journal holds them (Esc takes them back).
    """
    operand = operand_object(source, materials[:-1], collection, journal, solid_of_shells)
    if solid_of_shells and _resolved(operand, journal):
        solid_of_shells = False  # made one sound solid, once, for every class
    solver = boolean_solver(not solid_of_shells)
    n_cells = len(reference)
    vertex_cell = np.repeat(np.arange(n_cells), np.diff(welded["vertex_offsets"]))
    pairs = cell_colours.touching_pairs(
        welded["vertices"], vertex_cell, reference, 1e-6 * source.scale
    )
    colour = cell_colours.greedy_colours(n_cells, pairs)
    n_classes = int(colour.max()) + 1
    # A cell reaching out of the source's box crosses its surface: its piece must hold some
    # of the source's faces. None there means Manifold refused the source (a face turned
    # inside out, say) and gave the cells back uncut: then Exact cuts them, and the rest.
    outside = np.any((welded["vertices"] < source.low) | (welded["vertices"] > source.high), 1)
    reaches_out = np.bincount(vertex_cell[outside], minlength=n_cells) > 0
    yield 0, n_classes
    pieces = []
    begin = 0
    while begin < n_classes:
        made = []
        for c in range(begin, min(begin + batch, n_classes)):
            members = np.flatnonzero(colour == c)
            ob = _class_object(welded, members, attributes, source.uv_name, materials,
                               collection, journal)  # fmt: skip
            _add_boolean(ob, operand, solver, solid_of_shells)
            made.append((members, ob))
        depsgraph = bpy.context.evaluated_depsgraph_get()
        cut = []
        for members, ob in made:
            evaluated = ob.evaluated_get(depsgraph)
            data = evaluated.to_mesh()
            try:
                cut.append(_read_pieces(data, members, reference, source, len(materials)))
            finally:
                evaluated.to_mesh_clear()
        _remove(journal, [ob for _, ob in made])
        refused = any(
            _uncut(piece[0], members, reaches_out)
            for (members, _), piece in zip(made, cut, strict=True)
        )
        if refused and solver == "MANIFOLD":
            solver, solid_of_shells = "EXACT", True  # its most tolerant mode
            _remove(journal, [operand])
            operand = operand_object(source, materials[:-1], collection, journal, True)
            continue
        pieces += cut
        begin += len(made)
        yield begin, n_classes
    _remove(journal, [operand])
    return _joined(pieces)


def _uncut(pieces, members, reaches_out):
    """Whether a cell reaching out of the source's box came back with faces but none of
    the source's: a convex cell with points outside the solid and inside it crosses its
    surface, so Manifold refused the source and gave the cells back uncut. (A cell that
    misses the solid, in a torus's hole say, comes back empty.)"""
    n = len(reaches_out)
    faces = np.bincount(pieces.polygon_cell, minlength=n)
    outer = np.bincount(pieces.polygon_cell[pieces.polygon_tag >= 0], minlength=n)
    return bool(np.any(reaches_out[members] & (faces[members] > 0) & (outer[members] == 0)))


def _resolved(operand, journal):
    """Make the operand (holes filled) a sound solid once: closed, consistently oriented,
    its overlapping shells united. True when that worked; the class Booleans then take it as
    it is (Manifold where there is one), else each resolves it again (Exact's options).

    Its shells closed and oriented (Suzanne once her holes are filled): Manifold unites them,
    each shell its own object (it refuses a mesh whose shells overlap). Otherwise, or before
    4.5, Exact's self-union (an empty collection as the other operand): the same result,
    10-60x slower."""
    mesh = _MeshArrays(operand.data)
    sound = mesh.sound()
    shells = solid.shell_labels(mesh.loop_vertices, mesh.sizes)
    if sound and shells.max() == 0:
        return True
    data = None
    # A shell turned inward is a cavity: united alone it would be nothing, so Exact (which
    # follows the winding number: 0 in the cavity) does it.
    cavity = (
        sound and (solid.shell_volumes(mesh.co, mesh.loop_vertices, mesh.sizes, shells) < 0).any()
    )
    if sound and not cavity and boolean_solver(True) == "MANIFOLD":
        data = _manifold_union(mesh, shells, operand.data.materials, journal)
        if _refused(data, mesh, shells):
            bpy.data.meshes.remove(data)
            data = None
    if data is None:
        data = _exact_self_union(operand)
    if not _MeshArrays(data).sound():
        bpy.data.meshes.remove(data)
        return False
    old, operand.data = operand.data, journal.created(data)
    data.name = old.name
    journal.forget(old)
    bpy.data.meshes.remove(old)
    return True


def _refused(data, mesh, shells):
    """Whether Manifold gave the first shell back alone (it refuses a shell with a
    non-manifold vertex, say) while another shell reaches out of it: a lost shell."""
    first = shells == 0
    if len(data.polygons) != int(first.sum()):
        return False
    corners = mesh.co[mesh.loop_vertices]
    in_first = np.repeat(first, mesh.sizes)
    low, high = corners[in_first].min(axis=0), corners[in_first].max(axis=0)
    others = corners[~in_first]
    return bool(np.any((others < low) | (others > high)))


class _MeshArrays:
    """A mesh's arrays, read in bulk, the Boolean's face attribute included."""

    def __init__(self, data, uv_name=None):
        """``uv_name``: the UV map to read (default: the active one)."""
        self.co = mesh_io.bulk(data.vertices, "co", np.float32, 3)
        self.loop_vertices = mesh_io.bulk(data.loops, "vertex_index", np.int32)
        self.loop_edges = mesh_io.bulk(data.loops, "edge_index", np.int32)
        self.n_edges = len(data.edges)
        self.sizes = mesh_io.bulk(data.polygons, "loop_total", np.int32)
        self.material = mesh_io.bulk(data.polygons, "material_index", np.int32)
        self.smooth = mesh_io.bulk(data.polygons, "use_smooth", bool)
        faces = data.attributes.get(SOURCE_FACE)
        layer = data.uv_layers.get(uv_name) if uv_name else data.uv_layers.active
        self.uv_name, self.uv = None, None
        if layer is not None:
            self.uv_name, self.uv = layer.name, mesh_io.bulk(layer.data, "uv", np.float32, 2)
        if faces is not None:
            self.from_source = mesh_io.bulk(faces.data, "value", np.int32)
        elif not len(self.sizes):  # Manifold's empty result (cells that miss the mesh) has
            self.from_source = np.zeros(0, np.int32)  # no attributes, and no UV map either
            if uv_name:
                self.uv_name, self.uv = uv_name, np.zeros((0, 2), np.float32)
        else:
            raise RuntimeError(f"The Boolean's result lost its '{SOURCE_FACE}' face attribute")

    def sound(self):
        uses = np.bincount(self.loop_edges, minlength=self.n_edges)
        return (
            len(self.sizes) > 0
            and (uses == 2).all()
            and (solid.consistently_oriented(self.loop_vertices, self.sizes))
        )

    def part(self, polygons, materials):
        """A new mesh of ``polygons`` (a mask), with their attributes."""
        loops = np.repeat(polygons, self.sizes)
        used, loop_vertices = np.unique(self.loop_vertices[loops], return_inverse=True)
        uv = None if self.uv is None else self.uv[loops]
        data = _new_mesh("CamDodge Shell", self.co[used], loop_vertices.ravel(),
                         self.sizes[polygons], self.material[polygons], self.smooth[polygons],
                         self.uv_name, uv, materials)  # fmt: skip
        data.attributes.new(SOURCE_FACE, "INT", "FACE").data.foreach_set(
            "value", self.from_source[polygons]
        )
        return data


def _manifold_union(mesh, shells, materials, journal):
    """The union of the mesh's shells by Manifold: the first shell's object, the others in a
    collection as the Boolean's operand. Returns the new mesh; the temporary data is gone."""
    objects = []
    union = journal.created(bpy.data.collections.new("CamDodge Shells"))
    bpy.context.scene.collection.children.link(union)
    try:
        for shell in range(int(shells.max()) + 1):
            data = journal.created(mesh.part(shells == shell, materials))
            objects.append(journal.created(bpy.data.objects.new("CamDodge Shell", data)))
            union.objects.link(objects[-1])
        first = objects[0]
        union.objects.unlink(first)
        bpy.context.scene.collection.objects.link(first)
        mod = first.modifiers.new("CamDodge Union", "BOOLEAN")
        mod.operation = "UNION"
        mod.solver = "MANIFOLD"
        mod.operand_type = "COLLECTION"
        mod.collection = union
        evaluated = first.evaluated_get(bpy.context.evaluated_depsgraph_get())
        return bpy.data.meshes.new_from_object(evaluated)
    finally:
        _remove(journal, objects)
        journal.forget(union)
        bpy.data.collections.remove(union)


def _exact_self_union(operand):
    empty = bpy.data.collections.new("CamDodge Empty")
    try:
        mod = operand.modifiers.new("CamDodge Self Union", "BOOLEAN")
        mod.operation = "UNION"
        mod.solver = "EXACT"
        mod.operand_type = "COLLECTION"
        mod.collection = empty
        mod.use_self = True
        mod.use_hole_tolerant = True
        evaluated = operand.evaluated_get(bpy.context.evaluated_depsgraph_get())
        return bpy.data.meshes.new_from_object(evaluated)
    finally:
        operand.modifiers.clear()
        bpy.data.collections.remove(empty)


def _add_boolean(ob, operand, solver, solid_of_shells):
    mod = ob.modifiers.new("CamDodge Cut", "BOOLEAN")
    mod.operation = "INTERSECT"
    mod.solver = solver
    mod.object = operand
    mod.material_mode = "TRANSFER"
    if solver == "EXACT":
        mod.use_self = solid_of_shells
        mod.use_hole_tolerant = solid_of_shells


def _remove(journal, objects):
    meshes = [ob.data for ob in objects]
    for thing in [*objects, *meshes]:
        journal.forget(thing)
    bpy.data.batch_remove(objects)
    bpy.data.batch_remove(meshes)


def _joined(pieces):
    """The pieces' polygons in one Cells, grouped by cell, with their attributes."""
    cells = Cells.concatenate([p[0] for p in pieces])
    material = np.concatenate([p[1] for p in pieces])
    smooth = np.concatenate([p[3] for p in pieces])
    uv = None if pieces[0][2] is None else np.concatenate([p[2] for p in pieces])
    order = np.argsort(cells.polygon_cell, kind="stable")
    corner = cells.corners_of(order)
    cells = Cells(cells.corners[corner], cells.polygon_sizes[order], cells.polygon_cell[order],
                  cells.polygon_tag[order])  # fmt: skip
    return cells, material[order], None if uv is None else uv[corner], smooth[order]
