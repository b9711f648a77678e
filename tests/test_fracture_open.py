"""Open, multi-shell and overlapping meshes: fractured as the solid the artist sees."""

import bpy
import numpy as np
import pytest

from camdodge_addon import api
from camdodge_addon.blender.mesh import SourceMesh
from camdodge_addon.core import solid, winding
from tests.test_fracture import assert_refused, blender_volume, is_closed_manifold, mesh_arrays


def world_triangles(obj):
    co, lv, sizes = mesh_arrays(obj)
    return co[solid.fan_triangles(lv, sizes)]


def distance_to_triangles(points, triangles, chunk=64, which=False):
    """Distance from each point to the nearest triangle (and its index with ``which``)."""
    area2 = np.linalg.norm(np.cross(triangles[:, 1] - triangles[:, 0],
                                    triangles[:, 2] - triangles[:, 0]), axis=1)  # fmt: skip
    kept = np.flatnonzero(area2 > 1e-14)  # the Boolean leaves a few slivers
    triangles = triangles[kept]
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    n = np.cross(b - a, c - a)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    best = np.full(len(points), np.inf)
    nearest = np.zeros(len(points), np.int64)
    for begin in range(0, len(points), chunk):
        p = points[begin : begin + chunk, None, :]
        height = np.einsum("ptk,tk->pt", p - a, n)
        foot = p - height[..., None] * n
        inside = np.ones(height.shape, bool)
        for u, v in ((a, b), (b, c), (c, a)):
            inside &= np.einsum("ptk,tk->pt", np.cross(v - u, foot - u), n) >= 0
        d = np.where(inside, np.abs(height), np.inf)
        for u, v in ((a, b), (b, c), (c, a)):
            e = v - u
            t = np.clip(np.einsum("ptk,tk->pt", p - u, e) / (e * e).sum(1), 0, 1)
            d = np.minimum(d, np.linalg.norm(p - (u + t[..., None] * e), axis=2))
        best[begin : begin + chunk] = d.min(axis=1)
        nearest[begin : begin + chunk] = kept[d.argmin(axis=1)]
    return (best, nearest) if which else best


def winding_volume(obj, samples=15_000, seed=0):
    """Monte Carlo volume of {winding number >= 1/2} in the bounding box."""
    source = SourceMesh(obj)
    triangles = source.co[solid.fan_triangles(source.loop_vertices, source.sizes)]
    points = np.random.default_rng(seed).uniform(source.low, source.high, (samples, 3))
    inside = winding.inside_by_winding(points, triangles)
    return inside.mean() * np.prod(source.high - source.low), inside.std() / np.sqrt(samples)


def join(objects):
    with bpy.context.temp_override(
        active_object=objects[0], selected_editable_objects=list(objects)
    ):
        bpy.ops.object.join()
    return objects[0]


def test_suzanne_is_fractured_into_closed_pieces_covering_her_surface(scene):
    bpy.ops.mesh.primitive_monkey_add()
    suzanne = bpy.context.active_object
    source = SourceMesh(suzanne)
    assert (np.bincount(source.loop_edges) == 1).sum() > 0  # open: eyes and their holes
    fragments = api.fracture(suzanne, count=8, seed=1, progress=False)
    # One cell holds two pieces apart (across her face): each is a fragment of its own.
    assert len(fragments) == 9
    assert "1 cell holds pieces apart" in " ".join(fragments.warnings)
    for o in fragments:
        co, lv, sizes = mesh_arrays(o)
        assert solid.shell_count(lv, sizes) == 1, o.name
    # The Booleans' temporary data (operand, shells, classes of cells) is all gone.
    for blocks in (bpy.data.objects, bpy.data.meshes, bpy.data.collections):
        assert not [b.name for b in blocks if b.name.startswith("CamDodge")]
    assert all(is_closed_manifold(o) for o in fragments)
    total = sum(blender_volume(o) for o in fragments)
    expected, error = winding_volume(suzanne)
    assert total == pytest.approx(expected, rel=0.03)
    # Every point of her visible surface lies on a fragment's surface. Points: the middle
    # of each polygon edge (on the surface however a bent quad is triangulated); visible:
    # 1 mm out along the polygon's normal is clearly outside the solid (winding < 0.1), so
    # not the back of the eyeballs, buried in the head, nor the rims of the eye holes
    # (fractional winding: there the face filling the hole, not the surface, bounds it).
    normals = solid.polygon_planes(source.co, source.loop_vertices, source.sizes)[0]
    starts = np.cumsum(source.sizes) - source.sizes
    following = np.arange(1, len(source.loop_vertices) + 1)
    following[starts + source.sizes - 1] = starts
    middles = (source.co[source.loop_vertices] + source.co[source.loop_vertices[following]]) / 2
    outward = np.repeat(normals, source.sizes, axis=0)
    source_triangles = source.co[solid.fan_triangles(source.loop_vertices, source.sizes)]
    visible = winding.exact_winding_numbers(middles + 1e-3 * outward, source_triangles) < 0.1
    assert visible.mean() > 0.8
    triangles = np.concatenate([world_triangles(o) for o in fragments])
    assert distance_to_triangles(middles[visible], triangles).max() < 1e-3


def test_overlapping_cubes_give_their_union(scene):
    bpy.ops.mesh.primitive_cube_add(size=1.0)
    first = bpy.context.active_object
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0.3, 0.3, 0.3))
    kitbash = join([first, bpy.context.active_object])
    fragments = api.fracture(kitbash, count=12, seed=2, progress=False)
    union = 2.0 - 0.7**3
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(union, rel=1e-5)
    assert sum(o.camdodge.volume for o in fragments) == pytest.approx(union, rel=1e-5)
    assert all(is_closed_manifold(o) for o in fragments)


def test_separate_shells_and_an_open_box(scene):
    bpy.ops.mesh.primitive_cube_add(size=1.0)
    first = bpy.context.active_object
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(3.0, 0, 0))
    pair = join([first, bpy.context.active_object])
    fragments = api.fracture(pair, count=10, seed=1, progress=False)
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(2.0, rel=1e-5)
    assert all(is_closed_manifold(o) for o in fragments)

    import bmesh

    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=2.0)
    bm.faces.ensure_lookup_table()
    bm.faces.remove(bm.faces[0])  # a box with its -x side open
    mesh = bpy.data.meshes.new("Open")
    bm.to_mesh(mesh)
    bm.free()
    box = bpy.data.objects.new("Open", mesh)
    scene.collection.objects.link(box)
    fragments = api.fracture(box, count=10, seed=1, progress=False)
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(8.0, rel=1e-5)
    assert all(is_closed_manifold(o) for o in fragments)
    assert len(mesh.polygons) == 5  # the source is not filled in


def test_thin_wall_and_a_flat_plane(scene):
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    wall = bpy.context.active_object
    wall.modifiers.new("Solidify", "SOLIDIFY").thickness = 0.02
    fragments = api.fracture(wall, count=12, seed=4, progress=False)
    assert len(fragments) == 12
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(0.08, rel=1e-5)
    assert all(is_closed_manifold(o) for o in fragments)
    bpy.ops.mesh.primitive_plane_add(size=2.0, location=(5, 0, 0))
    plane = bpy.context.active_object
    assert_refused(plane, "is flat: it encloses no volume.*Solidify")


def test_suzanne_keeps_uvs_materials_and_shading_on_her_outer_faces(scene):
    bpy.ops.mesh.primitive_monkey_add()
    suzanne = bpy.context.active_object
    mesh = suzanne.data
    mesh.materials.append(bpy.data.materials.new("Left"))
    mesh.materials.append(bpy.data.materials.new("Right"))
    n = len(mesh.polygons)
    centres = np.empty(3 * n)
    mesh.polygons.foreach_get("center", centres)
    centres = centres.reshape(-1, 3)
    mesh.polygons.foreach_set("material_index", (centres[:, 0] > 0).astype(np.int32))
    co, lv, sizes = mesh_arrays(suzanne)
    lowest = np.minimum.reduceat(co[lv][:, 2], np.cumsum(sizes) - sizes)
    mesh.polygons.foreach_set("use_smooth", lowest > 0)  # the upper half smooth
    uv_name = mesh.uv_layers.active.name
    uv = np.empty(2 * len(mesh.loops))
    mesh.uv_layers.active.data.foreach_get("uv", uv)
    uv = uv.reshape(-1, 2)
    uv_at = {}
    for loop, vertex in enumerate(lv):
        uv_at.setdefault(tuple(np.round(co[vertex], 5)), []).append(uv[loop])
    source_triangles = co[solid.fan_triangles(lv, sizes)]
    triangle_polygon = solid.fan_triangle_polygons(sizes)
    smooth = lowest > 0
    material = (centres[:, 0] > 0).astype(int)
    fragments = api.fracture(suzanne, count=6, seed=2, progress=False)
    matched = outer_faces = checked = 0
    for o in fragments:
        assert [m.name for m in o.data.materials] == ["Left", "Right", "CamDodge Interior"]
        frag_co, frag_lv, _ = mesh_arrays(o)
        frag_uv = o.data.uv_layers[uv_name].data
        for poly in o.data.polygons:
            if poly.material_index == 2:
                assert not poly.use_smooth  # inner faces are flat
                continue
            outer_faces += 1
            corners = frag_co[list(poly.vertices)]
            distance, nearest = distance_to_triangles(corners.mean(0, keepdims=True),
                                                      source_triangles, which=True)  # fmt: skip
            if distance[0] < 5e-3:  # not a face filling a hole (5 mm: bent quads)
                source_polygon = triangle_polygon[nearest[0]]
                assert poly.material_index == material[source_polygon]
                assert poly.use_smooth == smooth[source_polygon]
                checked += 1
            for loop in poly.loop_indices:
                known = uv_at.get(tuple(np.round(frag_co[frag_lv[loop]], 5)))
                if known is not None:
                    assert any(np.allclose(frag_uv[loop].uv, k, atol=1e-4) for k in known)
                    matched += 1
    assert outer_faces > 400 and checked > 0.8 * outer_faces and matched > 300


def test_two_cubes_sharing_one_edge(scene):
    from tests.test_fracture import two_cubes_on_one_edge

    bowtie = two_cubes_on_one_edge()  # an edge with four faces: not manifold
    fragments = api.fracture(bowtie, count=8, seed=3, progress=False)
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(2.0, rel=1e-5)
    # Closed (no open edge); a piece holding the shared edge keeps its four faces there.
    for o in fragments:
        edges = np.empty(len(o.data.loops), np.int32)
        o.data.loops.foreach_get("edge_index", edges)
        assert np.bincount(edges).min() >= 2, o.name


def inside_out_cube():
    co = [(x, y, z) for z in (0, 1) for y in (0, 1) for x in (0, 1)]
    quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [5, 7, 3, 1]]
    mesh = bpy.data.meshes.new("Flipped")  # closed, one shell, its +x face inside out
    mesh.from_pydata(co, [], quads)
    flipped = bpy.data.objects.new("Flipped", mesh)
    bpy.context.scene.collection.objects.link(flipped)
    return flipped


def test_a_face_turned_inside_out_is_turned_back(scene):
    flipped = inside_out_cube()
    source = SourceMesh(flipped)
    assert not solid.consistently_oriented(source.loop_vertices, source.sizes)
    fragments = api.fracture(flipped, count=10, seed=2, progress=False)
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(1.0, rel=1e-5)
    assert all(is_closed_manifold(o) for o in fragments)


@pytest.mark.skipif(bpy.app.version < (4, 5, 0), reason="no Manifold solver before 4.5")
def test_cells_manifold_gives_back_uncut_are_cut_by_exact(scene, monkeypatch):
    """Were a shell Manifold refuses taken for a sound one, Exact still cuts it."""
    from camdodge_addon.stages import fracture

    flipped = inside_out_cube()
    monkeypatch.setattr(fracture, "_validate_mesh", lambda obj, source: 1.0)
    fragments = api.fracture(flipped, count=10, seed=2, progress=False)
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(1.0, rel=1e-5)


def test_the_solver_is_manifold_from_blender_4_5_for_one_closed_shell():
    from camdodge_addon.blender.boolean_cut import boolean_solver

    assert boolean_solver(False) == "EXACT"
    assert boolean_solver(True) == ("MANIFOLD" if bpy.app.version >= (4, 5, 0) else "EXACT")


def test_a_box_across_a_slot_gives_one_fragment_per_piece(scene):
    """A U of three overlapping boxes (a slot x in [0.4, 0.6], z in [1, 2]) cut by a 2 x 2 x 2
    grid: the two upper boxes on the left reach across the slot, so each holds two pieces."""
    parts = []
    for low, high in (((0, 0, 0), (0.4, 1, 2)), ((0.6, 0, 0), (2, 1, 2)), ((0, 0, 0), (2, 1, 1))):
        low, high = np.array(low, float), np.array(high, float)
        bpy.ops.mesh.primitive_cube_add(size=1.0, location=(low + high) / 2, scale=high - low)
        parts.append(bpy.context.active_object)
    slot = join(parts)
    bpy.ops.object.transform_apply(location=False, scale=True, rotation=False)
    fragments = api.fracture(slot, method="GRID", grid=2, progress=False)
    assert len(fragments) == 10
    assert "2 cells hold pieces apart" in " ".join(fragments.warnings)
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(3.8, rel=1e-6)
    for o in fragments:
        assert is_closed_manifold(o), o.name
        assert solid.shell_count(*mesh_arrays(o)[1:]) == 1, o.name


def test_a_union_that_gave_back_the_first_shell_alone_is_seen():
    import types

    from camdodge_addon.blender.boolean_cut import _refused

    # Two unit squares' worth of quads: shell 0 at x in [0, 1], shell 1 at x in [0.5, 1.5].
    co = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                   [0.5, 0, 0], [1.5, 0, 0], [1.5, 1, 0], [0.5, 1, 0]], float)  # fmt: skip
    mesh = types.SimpleNamespace(co=co, loop_vertices=np.arange(8), sizes=np.array([4, 4]))
    shells = np.array([0, 1])
    first_alone = types.SimpleNamespace(polygons=[0])
    united = types.SimpleNamespace(polygons=[0, 1, 2])
    assert _refused(first_alone, mesh, shells)
    assert not _refused(united, mesh, shells)
    inside = types.SimpleNamespace(co=co * [0.5, 1, 1] + [0.25, 0, 0], loop_vertices=np.arange(8),
                                   sizes=np.array([4, 4]))  # fmt: skip
    inside.co[:4] = co[:4] * [2, 1, 1] - [0.5, 0, 0]  # shell 0 holds shell 1: nothing lost
    assert not _refused(first_alone, inside, shells)


@pytest.mark.parametrize("settings", [{"method": "GRID", "grid": 3, "seed": 1},
                                      {"method": "GRID", "grid": 4, "noise": 0.5, "seed": 0},
                                      {"count": 27, "cluster": 1.0, "seed": 1}])  # fmt: skip
def test_a_torus_by_grid_or_clustered_toward_its_hole(scene, settings):
    # The grid's middle box lies in the hole: its Boolean comes back empty (no attribute,
    # no UV map), which is no refusal. Clustered toward the object's centre, in the hole:
    # seeds are still found (none were).
    bpy.ops.mesh.primitive_torus_add()
    torus = bpy.context.active_object
    source = SourceMesh(torus)
    seen = solid.mesh_volume(source.co, source.loop_vertices, source.sizes)
    fragments = api.fracture(torus, progress=False, **settings)
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(seen, rel=1e-6)
    assert all(is_closed_manifold(o) for o in fragments)
    if settings.get("grid") == 3:
        assert len(fragments) == 24 and "3 empty cells dropped" in " ".join(fragments.warnings)
    if "cluster" in settings:  # (test_cells checks the pull toward a centre outside)
        assert len(fragments) == 27


def bmesh_object(name, build):
    import bmesh

    bm = bmesh.new()
    build(bm)
    mesh = bpy.data.meshes.new(name)
    bm.to_mesh(mesh)
    bm.free()
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def test_a_hollow_box_a_box_with_a_wall_inside_and_one_with_a_side_twice(scene):
    import bmesh

    def hollow(bm):  # a 2 m box with a 1 m cavity: its inner shell turned inward
        bmesh.ops.create_cube(bm, size=2.0)
        inner = bmesh.ops.create_cube(bm, size=1.0)["verts"]
        bmesh.ops.reverse_faces(bm, faces=list({f for v in inner for f in v.link_faces}))

    def walled(bm):  # a 2 m box split by a face at x = 0: its edges have three faces
        bmesh.ops.create_cube(bm, size=2.0)
        geom = bm.verts[:] + bm.edges[:] + bm.faces[:]
        bmesh.ops.bisect_plane(bm, geom=geom, plane_co=(0, 0, 0), plane_no=(1, 0, 0))
        middle = [e for e in bm.edges if all(abs(v.co.x) < 1e-6 for v in e.verts)]
        bmesh.ops.contextual_create(bm, geom=middle)

    def doubled(bm):  # a 2 m box with one side twice (on vertices of its own, welded)
        bmesh.ops.create_cube(bm, size=2.0)
        bm.faces.ensure_lookup_table()
        bm.faces.new([bm.verts.new(v.co) for v in bm.faces[0].verts])

    for build, volume in ((hollow, 7.0), (walled, 8.0), (doubled, 8.0)):
        obj = bmesh_object(build.__name__, build)
        fragments = api.fracture(obj, count=27, seed=1, progress=False)
        assert sum(blender_volume(o) for o in fragments) == pytest.approx(volume, rel=1e-6)
        assert all(is_closed_manifold(o) for o in fragments), build.__name__
