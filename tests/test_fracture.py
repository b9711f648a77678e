"""Fracture in Blender: exact fragments, scene bookkeeping, bad input, operators."""

import math

import bpy
import numpy as np
import pytest

from camdodge_addon import api
from camdodge_addon.blender.mesh import INTERIOR_MATERIAL_NAME
from camdodge_addon.core import solid
from camdodge_addon.errors import CamDodgeError
from camdodge_addon.tags import MASS as MASS_PROPERTY


def add_cube(size=2.0, location=(0, 0, 0)):
    bpy.ops.mesh.primitive_cube_add(size=size, location=location)
    return bpy.context.active_object


def mesh_arrays(obj, world=True):
    mesh = obj.data
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3).astype(float)
    if world:
        m = np.array(obj.matrix_world)
        co = co @ m[:3, :3].T + m[:3, 3]
    sizes = np.empty(len(mesh.polygons), np.int32)
    mesh.polygons.foreach_get("loop_total", sizes)
    lv = np.empty(len(mesh.loops), np.int32)
    mesh.loops.foreach_get("vertex_index", lv)
    return co, lv, sizes


def blender_volume(obj):
    return solid.mesh_volume(*mesh_arrays(obj))


def is_closed_manifold(obj):
    import bmesh

    bm = bmesh.new()
    bm.from_mesh(obj.data)
    try:
        return bool(bm.edges) and all(e.is_manifold and e.is_contiguous for e in bm.edges)
    finally:
        bm.free()


def snapshot():
    return {
        "objects": sorted(o.name for o in bpy.data.objects),
        "meshes": sorted(m.name for m in bpy.data.meshes),
        "collections": sorted(c.name for c in bpy.data.collections),
        "materials": sorted(m.name for m in bpy.data.materials),
        "visible": sorted(o.name for o in bpy.data.objects if not o.hide_viewport),
        "roles": sorted((o.name, o.camdodge.role) for o in bpy.data.objects),
    }


def assert_refused(obj, match, **settings):
    """The fracture of ``obj`` raises CamDodgeError matching ``match`` and changes nothing."""
    before = snapshot()
    with pytest.raises(CamDodgeError, match=match):
        api.fracture(obj, progress=False, **settings)
    assert snapshot() == before


def test_voronoi_cube_fragments_are_exact(scene):
    cube = add_cube()
    fragments = api.fracture(cube, count=64, seed=1, density=500.0, progress=False)
    assert len(fragments) == 64 and fragments.warnings == []
    assert [o.name for o in fragments] == [f"Cube_frag_{i:04d}" for i in range(64)]
    core_total = sum(o.camdodge.volume for o in fragments)
    mesh_total = sum(blender_volume(o) for o in fragments)
    assert core_total == pytest.approx(8.0, rel=1e-3)
    assert mesh_total == pytest.approx(8.0, rel=1e-3)
    for i, o in enumerate(fragments):
        assert is_closed_manifold(o), o.name
        assert o.camdodge.role == "FRAGMENT" and o.camdodge.source == cube
        assert o.camdodge.fragment_index == i
        assert o[MASS_PROPERTY] == pytest.approx(500.0 * o.camdodge.volume)
        assert blender_volume(o) == pytest.approx(o.camdodge.volume, rel=1e-5)
        # Origin at the centre of mass, identity rotation and scale.
        volume, centre = solid.mesh_volume_centroid(*mesh_arrays(o, world=False))
        assert np.abs(centre).max() < 1e-5
        assert tuple(o.rotation_euler) == (0, 0, 0) and tuple(o.scale) == (1, 1, 1)
    # No overlap: every sample point lies strictly inside at most one fragment.
    points = np.random.default_rng(0).uniform(-1, 1, (2000, 3))
    strict = np.zeros(len(points), int)
    loose = np.zeros(len(points), int)
    for o in fragments:
        normals, offsets, _, _ = solid.polygon_planes(*mesh_arrays(o))
        d = points @ normals.T - offsets
        strict += np.all(d < -1e-6, axis=1)
        loose += np.all(d <= 1e-6, axis=1)
    assert strict.max() <= 1 and loose.min() >= 1


def test_scene_bookkeeping_and_materials(scene):
    cube = add_cube()
    red = bpy.data.materials.new("Red")
    cube.data.materials.append(red)
    fragments = api.fracture(cube, count=27, seed=2, progress=False)
    collection = bpy.data.collections["Cube fragments"]
    assert set(collection.objects) == set(fragments)
    assert collection.name in scene.collection.children
    assert cube.name in bpy.data.objects and cube.camdodge.role == "SOURCE"
    assert cube.hide_viewport and cube.hide_render and cube.hide_get()
    for o in fragments:
        assert [m.name for m in o.data.materials] == ["Red", INTERIOR_MATERIAL_NAME]
        index = np.empty(len(o.data.polygons), np.int32)
        o.data.polygons.foreach_get("material_index", index)
        normals, offsets, _, _ = solid.polygon_planes(*mesh_arrays(o))
        on_surface = np.isclose(np.abs(normals).max(axis=1), 1.0) & np.isclose(offsets, 1.0)
        assert np.array_equal(index == 0, on_surface), o.name


def test_same_seed_same_fragments_and_refracture_replaces(scene):
    cube = add_cube()

    def vertex_arrays(fragments):
        return [mesh_arrays(o)[0] for o in fragments]

    first = vertex_arrays(api.fracture(cube, count=30, seed=7, progress=False))
    second_set = api.fracture(cube, count=30, seed=7, progress=False)
    second = vertex_arrays(second_set)
    assert all(np.array_equal(a, b) for a, b in zip(first, second, strict=True))
    # The second run replaced the first: one set, plain names, one collection.
    assert len(bpy.data.objects) == 31 and len(bpy.data.meshes) == 31
    assert [c.name for c in bpy.data.collections] == ["Cube fragments"]
    assert second_set[0].name == "Cube_frag_0000"
    other = vertex_arrays(api.fracture(cube, count=30, seed=8, progress=False))
    assert not np.array_equal(other[0], first[0])


def test_grid_of_a_moved_and_scaled_cube(scene):
    cube = add_cube(size=1.0, location=(3, 0, 1))
    cube.scale = (2.0, 1.0, 1.0)
    fragments = api.fracture(cube, method="GRID", count=30, progress=False)
    assert len(fragments) == 27
    assert any("rounded to 27" in w for w in fragments.warnings)
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(2.0, rel=1e-6)
    for o in fragments:
        assert len(o.data.vertices) == 8 and len(o.data.polygons) == 6
        assert o.camdodge.volume == pytest.approx(2.0 / 27, rel=1e-6)
        assert tuple(o.scale) == (1, 1, 1)
        size = np.ptp(mesh_arrays(o)[0], axis=0)
        assert np.allclose(size, (2 / 3, 1 / 3, 1 / 3), atol=1e-6)
    centre = np.mean([np.array(o.location) for o in fragments], axis=0)
    assert np.allclose(centre, (3, 0, 1), atol=1e-6)


def test_grid_with_noise_gives_even_irregular_pieces(scene):
    cube = add_cube()
    fragments = api.fracture(cube, method="GRID", grid=3, noise=0.8, seed=2, progress=False)
    volume = np.array([blender_volume(o) for o in fragments])
    assert len(fragments) == 27 and volume.sum() == pytest.approx(8.0, rel=1e-6)
    assert 0.02 < volume.std() / volume.mean() < 0.5
    assert any(len(o.data.vertices) != 8 for o in fragments)
    assert all(is_closed_manifold(o) for o in fragments)


def test_rotated_mirrored_source_keeps_its_volume(scene):
    cube = add_cube(size=1.0, location=(0, 2, 0))
    cube.rotation_euler = (0.3, 0.2, 0.1)
    cube.scale = (2.0, -1.0, 1.5)  # a mirroring transform
    fragments = api.fracture(cube, count=20, seed=4, progress=False)
    assert len(fragments) == 20 and fragments.warnings == []
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(3.0, rel=1e-3)
    assert all(blender_volume(o) > 0 and is_closed_manifold(o) for o in fragments)
    assert all(tuple(o.rotation_euler) == (0, 0, 0) for o in fragments)


def test_grid_of_a_sphere_drops_empty_boxes(scene):
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=2, radius=1.0)
    sphere = bpy.context.active_object
    fragments = api.fracture(sphere, method="GRID", grid=6, progress=False)
    dropped = 216 - len(fragments)
    assert dropped >= 8  # at least the 8 corner boxes lie wholly outside
    assert f"{dropped} empty cells dropped: {len(fragments)} fragments made" in fragments.warnings
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(
        blender_volume(sphere), rel=1e-6
    )
    assert all(is_closed_manifold(o) for o in fragments)


def test_uvs_are_carried_over(scene):
    cube = add_cube()
    source_co, source_lv, _ = mesh_arrays(cube)
    source_uv = np.empty(len(cube.data.loops) * 2, np.float32)
    cube.data.uv_layers.active.data.foreach_get("uv", source_uv)
    source_uv = source_uv.reshape(-1, 2)
    source_normals = np.array([p.normal for p in cube.data.polygons])
    source_poly = np.repeat(np.arange(6), 4)
    fragments = api.fracture(cube, method="GRID", grid=2, progress=False)
    matched = 0
    for o in fragments:
        co, lv, sizes = mesh_arrays(o)
        uv = np.empty(len(o.data.loops) * 2, np.float32)
        o.data.uv_layers[cube.data.uv_layers.active.name].data.foreach_get("uv", uv)
        uv = uv.reshape(-1, 2)
        normals = np.repeat(solid.polygon_planes(co, lv, sizes)[0], sizes, axis=0)
        for k in range(len(source_lv)):
            same = np.all(np.isclose(co[lv], source_co[source_lv[k]], atol=1e-6), axis=1)
            same &= np.isclose(normals @ source_normals[source_poly[k]], 1.0)
            for j in np.flatnonzero(same):
                assert np.allclose(uv[j], source_uv[k], atol=1e-5)
                matched += 1
    assert matched == 24  # every source corner shows up once on an outer face


def test_cluster_makes_pieces_near_the_centre_smaller(scene):
    cube = add_cube()
    corner = (0.8, 0.8, 0.8)
    fragments = api.fracture(cube, count=80, cluster=1.0, center=corner, progress=False)
    distance = np.array([np.linalg.norm(np.array(o.location) - corner) for o in fragments])
    volume = np.array([o.camdodge.volume for o in fragments])
    assert volume[distance < 0.6].mean() < 0.3 * volume[distance > 1.2].mean()


def l_shaped_prism():
    import bmesh

    bm = bmesh.new()
    outline = [(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)]
    bottom = [bm.verts.new((x, y, 0.0)) for x, y in outline]
    face = bm.faces.new(list(reversed(bottom)))
    bmesh.ops.extrude_face_region(bm, geom=[face])
    top = [v for v in bm.verts if v not in bottom]
    bmesh.ops.translate(bm, verts=top, vec=(0, 0, 1.0))
    bmesh.ops.recalc_face_normals(bm, faces=bm.faces)
    mesh = bpy.data.meshes.new("L")
    bm.to_mesh(mesh)
    bm.free()
    obj = bpy.data.objects.new("L", mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def test_non_convex_source_is_cut_to_its_shape(scene):
    shape = l_shaped_prism()
    shape.data.materials.append(bpy.data.materials.new("Red"))
    assert blender_volume(shape) == pytest.approx(3.0)
    fragments = api.fracture(shape, count=20, seed=3, progress=False)
    assert len(fragments) == 20
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(3.0, rel=1e-2)
    assert sum(o.camdodge.volume for o in fragments) == pytest.approx(3.0, rel=1e-2)
    assert [o.name for o in fragments] == [f"L_frag_{i:04d}" for i in range(20)]
    assert [m.name for m in fragments[0].data.materials] == ["Red", INTERIOR_MATERIAL_NAME]
    for o in fragments:
        assert not o.modifiers
        co = mesh_arrays(o)[0]
        # Nothing of the notch [1, 2] x [1, 2] survives.
        assert not np.any((co[:, 0] > 1 + 1e-4) & (co[:, 1] > 1 + 1e-4))
        # Faces on the L's surface keep its material, the cut faces get the interior one.
        _, _, centres, _ = solid.polygon_planes(*mesh_arrays(o))
        x, y, z = centres.T
        on_surface = np.isclose(z, 0) | np.isclose(z, 1) | np.isclose(x, 0) | np.isclose(y, 0)
        on_surface |= np.isclose(x, 2) | np.isclose(y, 2)
        on_surface |= (np.isclose(x, 1) & (y > 1)) | (np.isclose(y, 1) & (x > 1))
        index = np.array([p.material_index for p in o.data.polygons])
        assert np.array_equal(index == 0, on_surface), o.name
        assert np.abs(solid.mesh_volume_centroid(*mesh_arrays(o, world=False))[1]).max() < 1e-4
    assert len(bpy.data.meshes) == 21


def test_failure_while_building_removes_what_was_made(scene, monkeypatch):
    from mathutils import Matrix

    from camdodge_addon.blender import mesh as fracture_module

    cube = add_cube()
    before = snapshot()
    calls = []

    class FailingMatrix:
        @staticmethod
        def Translation(vector):  # noqa: N802 - stands in for mathutils.Matrix
            calls.append(vector)
            if len(calls) == 5:
                raise RuntimeError("simulated failure")
            return Matrix.Translation(vector)

    monkeypatch.setattr(fracture_module, "Matrix", FailingMatrix)
    with pytest.raises(RuntimeError, match="simulated failure"):
        api.fracture(cube, count=10, progress=False)
    assert len(calls) == 5
    assert snapshot() == before  # also the interior material it had made is gone


def test_interior_material_argument(scene):
    cube = add_cube()
    stone = bpy.data.materials.new("Stone")
    fragments = api.fracture(cube, count=5, interior_material=stone, progress=False)
    assert fragments[0].data.materials[-1] == stone
    assert INTERIOR_MATERIAL_NAME not in bpy.data.materials


def test_fragment_collection_sits_beside_the_source_collection(scene):
    props = bpy.data.collections.new("Props")
    scene.collection.children.link(props)
    cube = add_cube()
    for c in cube.users_collection:
        c.objects.unlink(cube)
    props.objects.link(cube)
    api.fracture(cube, count=4, progress=False)
    assert "Cube fragments" in scene.collection.children
    assert "Cube fragments" not in props.children


def test_non_convex_grid_drops_boxes_outside_the_shape(scene):
    shape = l_shaped_prism()
    fragments = api.fracture(shape, method="GRID", grid=3, progress=False)
    # 3 x 3 x 3 boxes over [0, 2]^2 x [0, 1]: the column x, y in [4/3, 2] is in the notch.
    assert len(fragments) == 24
    assert "3 empty cells dropped: 24 fragments made" in fragments.warnings
    assert [o.name for o in fragments] == [f"L_frag_{i:04d}" for i in range(24)]
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(3.0, rel=1e-6)
    assert len(bpy.data.objects) == 25 and len(bpy.data.meshes) == 25


def test_restore_source(scene):
    cube = add_cube()
    fragments = api.fracture(cube, count=8, progress=False)
    api.restore_source(fragments[3])
    assert [o.name for o in bpy.data.objects] == ["Cube"]
    assert len(bpy.data.meshes) == 1 and not bpy.data.collections
    assert not cube.hide_viewport and not cube.hide_render and not cube.hide_get()
    assert cube.camdodge.role == "NONE"
    with pytest.raises(CamDodgeError, match="has not been fractured"):
        api.restore_source(cube)


# --- Bad input ------------------------------------------------------------------------


def open_box():
    import bmesh

    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=2.0)
    bm.faces.ensure_lookup_table()
    bm.faces.remove(bm.faces[0])
    mesh = bpy.data.meshes.new("Open")
    bm.to_mesh(mesh)
    bm.free()
    obj = bpy.data.objects.new("Open", mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def two_cubes_on_one_edge():
    co = [(x, y, z) for z in (0, 1) for y in (0, 1) for x in (0, 1)]
    co += [(x, y, z) for z in (0, 1) for y in (1, 2) for x in (1, 2)]
    quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    faces = quads + [[i + 8 for i in q] for q in quads]
    # Weld the shared edge: second cube's (1,1,z) corners are the first cube's 3 and 7.
    remap = {8: 3, 12: 7}
    faces = [[remap.get(i, i) for i in f] for f in faces]
    mesh = bpy.data.meshes.new("Bowtie")
    mesh.from_pydata(co, [], faces)
    mesh.update()
    obj = bpy.data.objects.new("Bowtie", mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def flat_plane():
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    return bpy.context.active_object


def empty_mesh_object():
    obj = bpy.data.objects.new("Nothing", bpy.data.meshes.new("Nothing"))
    bpy.context.scene.collection.objects.link(obj)
    return obj


def non_mesh_object():
    obj = bpy.data.objects.new("Empty", None)
    bpy.context.scene.collection.objects.link(obj)
    return obj


@pytest.mark.parametrize(
    "make, kwargs, message",
    [
        (non_mesh_object, {}, "not a mesh"),
        (empty_mesh_object, {}, "has no faces"),
        (flat_plane, {}, "is flat: it encloses no volume"),
        (add_cube, {"count": 1}, "from 2 to 20000"),
        (add_cube, {"count": 20001}, "from 2 to 20000"),
        (add_cube, {"method": "GRID", "grid": 30}, "Grid size"),
        (add_cube, {"method": "SHATTER"}, "Unknown method"),
        (add_cube, {"density": 0.0}, "Density must be positive"),
        (add_cube, {"cluster": 2.0}, "Cluster must be between"),
        (add_cube, {"seed": -1}, "Seed must be"),
        (add_cube, {"center": (1, 2)}, "center must be a 3D point"),
    ],
)
def test_bad_input_leaves_the_scene_unchanged(scene, make, kwargs, message):
    obj = make()
    assert_refused(obj, message, **kwargs)


def test_two_cubes_on_one_edge_really_share_it(scene):
    obj = two_cubes_on_one_edge()
    lv = np.empty(len(obj.data.loops), np.int32)
    obj.data.loops.foreach_get("edge_index", lv)
    assert np.bincount(lv).max() == 4 and np.bincount(lv).min() == 2


def test_edit_mode_is_refused(scene):
    cube = add_cube()
    bpy.ops.object.mode_set(mode="EDIT")
    assert_refused(cube, "Edit Mode")
    bpy.ops.object.mode_set(mode="OBJECT")


def test_linked_library_object_is_refused(scene, tmp_path):
    add_cube()
    path = str(tmp_path / "library.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.read_homefile(use_empty=True)
    with bpy.data.libraries.load(path, link=True) as (data_from, data_to):
        data_to.objects = ["Cube"]
    linked = data_to.objects[0]
    bpy.context.scene.collection.objects.link(linked)
    assert linked.library is not None
    assert_refused(linked, "linked from a library")


def test_inside_out_mesh_is_fractured_as_the_solid_it_encloses(scene):
    import bmesh

    cube = add_cube()
    bm = bmesh.new()
    bm.from_mesh(cube.data)
    bmesh.ops.reverse_faces(bm, faces=bm.faces)
    bm.to_mesh(cube.data)
    bm.free()
    assert blender_volume(cube) == pytest.approx(-8.0)
    fragments = api.fracture(cube, count=27, seed=1, progress=False)
    assert len(fragments) == 27
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(8.0, rel=1e-9)
    assert all(is_closed_manifold(o) for o in fragments)
    assert any("normals of 'Cube' point inward" in w for w in fragments.warnings)
    assert blender_volume(cube) == pytest.approx(-8.0)  # the source is as it was


def test_a_closed_mesh_enclosing_nothing_is_refused(scene):
    # A slanted square as a quad on one side and two triangles on the other: closed, not
    # flat in x, y or z, and no volume. The same as two triangles back to back: they cancel.
    square = [(0, 0, 0), (1, 0, 0), (1, 1, 1), (0, 1, 1)]
    for name, faces in (("Folded", [(0, 1, 2, 3), (0, 3, 2), (0, 2, 1)]),
                        ("Doubled", [(0, 1, 2), (2, 1, 0)])):  # fmt: skip
        mesh = bpy.data.meshes.new(name)
        mesh.from_pydata(square, [], faces)
        folded = bpy.data.objects.new(name, mesh)
        bpy.context.scene.collection.objects.link(folded)
        fold = "encloses no volume: its faces fold"
        assert_refused(folded, fold if name == "Folded" else "opposite.*Solidify")


# --- Operators ------------------------------------------------------------------------


def test_fracture_operator(scene):
    cube = add_cube()
    scene.camdodge.fracture.count = 27
    scene.camdodge.fracture.seed = 4
    assert bpy.ops.camdodge.fracture() == {"FINISHED"}
    fragments = [o for o in bpy.data.objects if o.camdodge.role == "FRAGMENT"]
    assert len(fragments) == 27 and cube.hide_get()
    assert bpy.context.active_object.camdodge.role == "FRAGMENT"
    assert sum(o.camdodge.volume for o in fragments) == pytest.approx(8.0, rel=1e-6)
    # With a fragment active, the operator fractures the source again (replacing the set).
    scene.camdodge.fracture.count = 8
    assert bpy.ops.camdodge.fracture() == {"FINISHED"}
    assert len([o for o in bpy.data.objects if o.camdodge.role == "FRAGMENT"]) == 8
    assert bpy.ops.camdodge.restore_source() == {"FINISHED"}
    assert [o.name for o in bpy.data.objects] == ["Cube"] and not cube.hide_get()
    assert bpy.context.active_object == cube


def test_fracture_operator_blasts_from_the_cursor(scene):
    add_cube()
    scene.camdodge.fracture.count = 80
    scene.camdodge.fracture.cluster = 1.0
    scene.camdodge.explosion.use_cursor_center = True
    scene.cursor.location = (-0.8, 0.8, -0.8)
    assert bpy.ops.camdodge.fracture() == {"FINISHED"}
    fragments = [o for o in bpy.data.objects if o.camdodge.role == "FRAGMENT"]
    distance = np.array(
        [np.linalg.norm(np.array(o.location) - (-0.8, 0.8, -0.8)) for o in fragments]
    )
    volume = np.array([o.camdodge.volume for o in fragments])
    assert volume[distance < 0.6].mean() < 0.3 * volume[distance > 1.2].mean()


def test_fracture_operator_poll_explains_itself(scene):
    add_cube()
    bpy.ops.object.select_all(action="DESELECT")
    assert not bpy.ops.camdodge.fracture.poll()
    with pytest.raises(RuntimeError, match="Select a mesh object"):
        bpy.ops.camdodge.fracture()
    assert not bpy.ops.camdodge.restore_source.poll()


def test_operator_reports_bad_input_and_cancels(scene):
    obj = flat_plane()
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    before = snapshot()
    # In background mode an operator's ERROR report surfaces as a RuntimeError.
    with pytest.raises(RuntimeError, match="is flat"):
        bpy.ops.camdodge.fracture()
    assert snapshot() == before


def test_sphere_is_cut_exactly(scene):
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8, radius=1.0)
    sphere = bpy.context.active_object
    fragments = api.fracture(sphere, count=40, seed=5, progress=False)
    assert len(fragments) == 40
    total = sum(blender_volume(o) for o in fragments)
    assert total == pytest.approx(blender_volume(sphere), rel=1e-3)
    assert total < 4 / 3 * math.pi
    assert all(is_closed_manifold(o) for o in fragments)


def test_refracture_after_reopening_the_file_keeps_the_fragments_in_place(scene, tmp_path):
    """A hidden source is not evaluated, so a reopened file shows it at the origin."""
    import bmesh
    import bpy

    from camdodge_addon.stages.fracture import fracture

    mesh = bpy.data.meshes.new("Box")
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=1.0)
    bm.to_mesh(mesh)
    bm.free()
    box = bpy.data.objects.new("Box", mesh)
    box.location = (2.0, -1.0, 1.5)
    scene.collection.objects.link(box)
    first = fracture(box, method="GRID", count=27, progress=False)
    centre = np.mean([np.array(f.matrix_world.translation) for f in first], axis=0)
    np.testing.assert_allclose(centre, (2.0, -1.0, 1.5), atol=1e-6)
    path = tmp_path / "refracture.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    again = fracture(bpy.data.objects["Box"], method="GRID", count=27, progress=False)
    centre = np.mean([np.array(f.matrix_world.translation) for f in again], axis=0)
    np.testing.assert_allclose(centre, (2.0, -1.0, 1.5), atol=1e-6)
