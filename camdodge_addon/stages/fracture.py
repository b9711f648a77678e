"""Fracture a mesh object into fragment objects: the Blender side of ``core/cells.py``.

``fracture(obj, ...)`` validates everything first (bad input raises ``CamDodgeError`` and
changes nothing), computes the cells in numpy (``fracture_cells.py``), then builds one mesh
per fragment with ``foreach_set`` and links the objects into a new collection
``"<source> fragments"``. The source is the mesh the artist sees (modifiers applied); the
object is only read. ``fracture_steps`` does the same one batch at a time (the modal
Fracture button: progress, Esc takes back what was made); ``fracture`` drives it.

Convex sources are cut exactly. With few face planes (boxes) each cell is clipped by the
source's face half-spaces; with more (spheres, cylinders, subdivided convex shapes) each
cell is cut to the source triangles near it (``core/surface_cut.py``), so the cost grows
with faces plus cells, not their product. Non-convex, open and overlapping sources: the
cells, bounded by a box a little beyond the mesh, are cut by Blender's Boolean one colour
class at a time (``blender/boolean_cut.py``; cells of a class do not touch), 7-9 Booleans
whatever the count. A cell that straddles a hole or a notch gives a fragment per piece
(``core/islands.py``).
"""

import bpy
import numpy as np

from .. import tags
from ..blender import boolean_cut, mesh
from ..blender.journal import Journal
from ..blender.progress import Progress
from ..core import cells as core
from ..core import islands, sharp_edges, solid
from ..core.steps import relabel, run
from ..errors import CamDodgeError
from ..settings import FractureOptions, grid_size
from . import fracture_cells


class FragmentList(list):
    """The fragments, in order; ``warnings`` lists what the artist should know."""

    def __init__(self, items=(), warnings=()):
        super().__init__(items)
        self.warnings = list(warnings)


# --- Reading and validating the source ---------------------------------------------------

# Object types whose evaluated geometry is a mesh: text, curves and metaballs are fractured
# as the mesh the viewport shows (extruded, bevelled), like a mesh's modifiers.
SOLID_TYPES = ("MESH", "CURVE", "SURFACE", "FONT", "META")


def is_solid_type(obj):
    """Whether ``obj`` is of a type the fracture takes (its geometry may still be unusable)."""
    return obj is not None and obj.type in SOLID_TYPES


def _validate_object(obj):
    if obj is None:
        raise CamDodgeError("Nothing to fracture: select a mesh object")
    if not isinstance(obj, bpy.types.Object):
        raise CamDodgeError(f"Cannot fracture {obj!r}: it is not a Blender object")
    if not is_solid_type(obj):
        raise CamDodgeError(
            f"'{obj.name}' is a {obj.type.lower()}, not a mesh: select a mesh (or a curve, "
            "text or metaball)"
        )
    if obj.library is not None or obj.data.library is not None:
        raise CamDodgeError(
            f"'{obj.name}' is linked from a library file: make it local first (Object > "
            "Relations > Make Local)"
        )
    if obj.mode == "EDIT" or getattr(obj.data, "is_editmode", False):
        raise CamDodgeError(f"'{obj.name}' is in Edit Mode: switch to Object Mode first")
    if obj.camdodge.role == "FRAGMENT":
        raise CamDodgeError(
            f"'{obj.name}' is already a CamDodge fragment: fracture its source instead"
        )
    bpy.context.view_layer.update()  # syncs membership and matrix_world after edits
    if obj.name not in bpy.context.view_layer.objects:
        raise CamDodgeError(f"'{obj.name}' is not in the current view layer")


def _validate_interior(interior_material):
    if interior_material is not None and not isinstance(interior_material, bpy.types.Material):
        raise CamDodgeError("interior_material must be a Blender material (or None)")


def _validate_mesh(obj, source):
    """The source's volume when it is one closed, outward shell, else None (open, several
    or overlapping shells, faces turned inside out: the solid is what its winding number
    encloses, its normals made consistent). A closed mesh whose every face points inward
    is turned outward (``source.turned_outward``): the viewport shows the same solid."""
    if not len(source.sizes):
        hint = ""
        if source.read_polygons:
            hint = (
                ": its faces lie on each other, each pair turned opposite ways (no volume); "
                "give it thickness (a Solidify modifier) or model a closed solid"
            )
        elif source.instances:
            hint = (
                f": its {source.instances} instances (Geometry Nodes, particles) are not its "
                "mesh; end the node tree with a Realize Instances node"
            )
        elif obj.type in ("CURVE", "FONT"):
            hint = ": give it depth (Object Data > Geometry > Extrude or Bevel Depth)"
        raise CamDodgeError(f"'{obj.name}' has no faces: nothing to fracture{hint}")
    if (source.high - source.low).min() <= 1e-6 * source.scale:
        raise CamDodgeError(
            f"'{obj.name}' is flat: it encloses no volume to fracture; give it thickness "
            "(a Solidify modifier) or model a closed solid"
        )
    uses = np.bincount(source.loop_edges, minlength=source.n_edges)
    closed = not (uses == 1).any() and not (uses > 2).any()
    volume = solid.mesh_volume(source.co, source.loop_vertices, source.sizes)
    source.turned_outward = closed and volume < -1e-9 * source.scale**3
    if source.turned_outward:
        source.reverse_faces()
        volume = -volume
    if closed and not volume > 1e-9 * source.scale**3:
        raise CamDodgeError(
            f"'{obj.name}' encloses no volume: its faces fold onto each other; check the "
            "mesh (Mesh > Clean Up), then recalculate normals (Mesh > Normals > Recalculate "
            "Outside)"
        )
    one_shell = closed and solid.shell_count(source.loop_vertices, source.sizes) == 1
    return (
        volume
        if one_shell and solid.consistently_oriented(source.loop_vertices, source.sizes)
        else None
    )


def fragments_of(source):
    """The fragment objects made from ``source``, by fragment index."""
    found = [
        o for o in bpy.data.objects if o.camdodge.role == "FRAGMENT" and o.camdodge.source == source
    ]
    return sorted(found, key=lambda o: o.camdodge.fragment_index)


def _remove_fragments(source):
    objects = fragments_of(source)
    meshes = {o.data for o in objects if o.data is not None}
    collections = [c for c in bpy.data.collections if c.get(tags.FRAGMENTS_OF) == source]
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


def fracture(obj, *, center=None, interior_material=None, progress=True, journal=None, **settings):
    """Break mesh ``obj`` into fragment objects; returns them as a ``FragmentList``.

    ``settings``: the FractureOptions fields (method, count, seed, cluster, noise, density,
    grid), defaults from there. What it made is noted in ``journal`` when given (a failure
    takes it back either way). ``fracture_steps`` run to the end, with a progress bar (a
    throttled line on stderr in ``blender -b``) unless ``progress`` is False.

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
    ``result.warnings``. Limit: ``settings.MAX_FRAGMENTS`` fragments.
    """
    return run(
        shown_fracture_steps(
            obj, center=center, interior_material=interior_material, journal=journal,
            progress=progress, **settings,
        )
    )  # fmt: skip


def shown_fracture_steps(obj, *, progress=True, **arguments):
    """``fracture_steps`` with a progress bar (a throttled line on stderr in ``blender -b``)
    unless ``progress`` is False; the steps as they are, after the first (the input check)."""
    steps = fracture_steps(obj, **arguments)
    next(steps)  # bad input raises here, before anything is shown or changed
    with Progress("Fracturing", 100, quiet=not progress) as bar:

        def shown(label, done, total):
            bar.update(done, label)
            return label, done, total

        fragments = yield from relabel(steps, shown)
        bar.update(100)
    return fragments


def fracture_steps(obj, *, center=None, interior_material=None, journal=None, **settings):
    """``fracture`` one batch at a time, for the modal operator: a step generator.

    Each ``next()`` runs a batch (clipping rounds, parts of the surface cut, 64 fragment
    meshes, a few Booleans) and yields (label, percent done, 100); the first only checks
    the input (CamDodgeError) and reads the mesh. The FragmentList is the value of the
    final StopIteration. ``close()`` before the end takes back what was made: no fragment,
    collection, mesh or material is left, the source is as it was, and an earlier fracture
    of ``obj`` is still there (it is replaced only in the last step).
    """
    _validate_object(obj)
    options = FractureOptions.from_values(settings)
    _validate_interior(interior_material)
    method, count, grid = options.method, options.count, options.grid
    source = mesh.SourceMesh(obj)
    source_volume = _validate_mesh(obj, source)
    if center is not None:
        center = np.asarray(center, float)
        if center.shape != (3,) or not np.all(np.isfinite(center)):
            raise CamDodgeError("center must be a 3D point (x, y, z)")
    yield "Cells", 0, 100  # each label names the work of the next step

    (
        cells,
        n_cells,
        volume,
        centroid,
        planes,
        convex,
        reference,
    ) = yield from fracture_cells.cells_steps(
        source, method, count, grid, options.seed, options.cluster, center, options.noise
    )
    share = fracture_cells.CELLS_SHARE if convex else fracture_cells.CELLS_SHARE_CUT
    warnings = []
    if source.instances:
        warnings.append(
            f"The {source.instances} instances drawn with '{obj.name}' (Geometry Nodes, "
            "particles) are not fractured, only its mesh: end the node tree with a Realize "
            "Instances node"
        )
    if source.turned_outward:
        warnings.append(
            f"The normals of '{obj.name}' point inward: fractured as the solid they enclose "
            "(the source is unchanged; Mesh > Normals > Recalculate Outside fixes it)"
        )
    welded = core.weld(cells, n_cells)
    piece_cell = np.arange(n_cells)  # the cell of each piece (a Boolean can split cells)
    source_materials = [slot.material for slot in obj.material_slots] or [None]
    material, uv, smooth, source_polygon = mesh.polygon_uv_and_materials(
        welded, source, planes, len(source_materials), len(source_materials)
    )
    scene = bpy.context.scene
    # Now change the scene. An earlier fracture stays until the last step (Esc keeps it);
    # the new objects take its names then.
    with Journal() as own:
        had_interior = bpy.data.materials.get(mesh.INTERIOR_MATERIAL_NAME)
        interior = mesh.interior_material(interior_material)
        if interior not in (interior_material, had_interior):
            own.created(interior)
        # Final names at once unless an earlier fracture holds them.
        final = not fragments_of(obj)
        temporary = "" if final else " (new)"
        collection = own.created(bpy.data.collections.new(f"{obj.name} fragments{temporary}"))
        _parent_collection(obj, scene).children.link(collection)
        if not convex:
            cells, material, uv, smooth = yield from fracture_cells.within(
                "Boolean cuts",
                boolean_cut.cut_classes_steps(
                    welded, reference, (material, uv, smooth), source,
                    [*source_materials, interior], collection, own,
                    solid_of_shells=source_volume is None,
                ),
                share, fracture_cells.CUT_END,
            )  # fmt: skip
            share = fracture_cells.CUT_END
            welded = core.weld(cells, n_cells)
            cells, piece_cell, order, corner = islands.split_islands(cells, welded)
            material, smooth = material[order], smooth[order]
            uv = None if uv is None else uv[corner]
            split = int((np.bincount(piece_cell) > 1).sum())
            if split:
                held = "1 cell holds" if split == 1 else f"{split} cells hold"
                warnings.append(
                    f"{held} pieces apart (across a hole or a notch): each piece is a "
                    "fragment of its own"
                )
            reference = reference[piece_cell]
            volume, centroid = core.volumes_centroids(cells, len(piece_cell), reference)
            welded = core.weld(cells, len(piece_cell))
        kept = np.flatnonzero(volume > 1e-12 * source.scale**3)
        requested = (
            (grid**3 if grid is not None else grid_size(count) ** 3) if method == "GRID" else count
        )
        if method == "GRID" and grid is None and requested != count:
            n = round(requested ** (1 / 3))
            warnings.append(f"Grid: {count} fragments rounded to {requested} (n = {n})")
        if n_cells < requested and method == "VORONOI":
            warnings.append(f"Only {n_cells} seed points fit inside '{obj.name}'")
        if not convex:  # the Boolean's pieces are tagged with their source polygon
            source_polygon = np.where(welded["polygon_tags"] >= 0, welded["polygon_tags"], -1)
        sharp = None  # (flat faces part the shading by themselves)
        if source.smooth.any():
            sharp = sharp_edges.fragment_sharp_loops(
                welded["loop_vertices"], welded["loop_offsets"], welded["polygon_sizes"],
                source_polygon, source.smooth_pairs(), len(source.sizes),
            )  # fmt: skip
        yield f"Fragment objects 0/{len(kept)}", share, 100
        prefix = "_frag_" if final else "_new_"
        names = [(int(c), f"{obj.name}{prefix}{i:04d}") for i, c in enumerate(kept)]
        objects = yield from fracture_cells.within(
            "Fragment objects",
            mesh.build_objects_steps(
                names, welded, centroid, [*source_materials, interior], material, uv, smooth,
                source.uv_name, collection, own, sharp,
            ),
            share, 97,
        )  # fmt: skip
        volumes = volume[kept]
        yield "Replacing the earlier fracture", 97, 100
        _remove_fragments(obj)
        if not final:
            collection.name = f"{obj.name} fragments"
        collection[tags.FRAGMENTS_OF] = obj
        dropped = n_cells - len(np.unique(piece_cell[kept]))
        if dropped:
            warnings.append(f"{dropped} empty cells dropped: {len(objects)} fragments made")
        for i, (ob, vol) in enumerate(zip(objects, volumes, strict=True)):
            if not final:
                ob.name = ob.data.name = f"{obj.name}_frag_{i:04d}"
            ob.camdodge.role = "FRAGMENT"
            ob.camdodge.source = obj
            ob.camdodge.fragment_index = i
            ob.camdodge.volume = float(vol)
            ob[tags.MASS] = float(vol * options.density)

    if obj.camdodge.role != "SOURCE":  # (a fracture again: the source is hidden already)
        obj[tags.SOURCE_VISIBILITY] = [int(obj.hide_viewport), int(obj.hide_render),
                                       int(obj.hide_get())]  # fmt: skip
    obj.camdodge.role = "SOURCE"
    obj.hide_set(True)
    obj.hide_viewport = True
    obj.hide_render = True
    _leave_simulation(obj, scene)
    total = float(np.sum(volumes))
    if source_volume is None:
        pass  # open or overlapping shells: no reference volume to compare with
    elif abs(total - source_volume) > (1e-3 if convex else 1e-2) * source_volume:
        warnings.append(
            f"Fragment volumes sum to {total:.6g} m^3, the source has {source_volume:.6g} m^3"
        )
    if journal is not None:  # the caller's run may still take it all back
        journal.add(lambda: undo_fracture(obj))
    return FragmentList(objects, warnings)


def _leave_simulation(source, scene):
    """A source that is a rigid body would still collide, hidden, with its own fragments:
    it leaves the rigid body world's collection until Restore Source puts it back."""
    world = scene.rigidbody_world
    bodies = world.collection if world is not None else None
    if bodies is not None and source.name in bodies.objects:
        bodies.objects.unlink(source)
        source[tags.LEFT_SIMULATION] = bodies


def undo_fracture(obj):
    """Take a fracture back: the source as it was, the fragments and their launch keys gone."""
    actions = {
        o.animation_data.action
        for o in fragments_of(obj)
        if o.animation_data is not None and o.animation_data.action is not None
    }
    restore_source(obj)
    for action in actions:
        if action.users == 0:
            bpy.data.actions.remove(action)


def restore_source(obj):
    """Delete the fragments of ``obj`` (a source or one of its fragments); the source as it
    was before its fracture: shown or hidden as it was, back in the simulation if it was."""
    if obj is None:
        raise CamDodgeError("Nothing selected: select a fractured object or a fragment")
    source = obj.camdodge.source if obj.camdodge.role == "FRAGMENT" else obj
    if source is None:
        raise CamDodgeError(f"'{obj.name}' is a fragment whose source no longer exists")
    if source.camdodge.role != "SOURCE" and not fragments_of(source):
        raise CamDodgeError(f"'{source.name}' has not been fractured")
    _remove_fragments(source)
    bodies = source.get(tags.LEFT_SIMULATION)
    if bodies is not None:
        if source.name not in bodies.objects:
            bodies.objects.link(source)
        del source[tags.LEFT_SIMULATION]
    source.camdodge.role = "NONE"
    viewport, render, hidden = source.get(tags.SOURCE_VISIBILITY, (0, 0, 0))
    source.pop(tags.SOURCE_VISIBILITY, None)
    source.hide_viewport = bool(viewport)
    source.hide_render = bool(render)
    if source.name in bpy.context.view_layer.objects:
        source.hide_set(bool(hidden))
