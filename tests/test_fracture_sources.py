"""Fracture of the mesh the artist sees: modifiers applied, source left untouched."""

import bpy
import numpy as np
import pytest

from camdodge_addon import api
from camdodge_addon.blender.mesh import SourceMesh
from camdodge_addon.core import solid
from tests.test_fracture import assert_refused, blender_volume, is_closed_manifold
from tests.test_round_trips import BakeWatch


def evaluated_volume(obj):
    source = SourceMesh(obj)
    return solid.mesh_volume(source.co, source.loop_vertices, source.sizes)


def base_mesh_state(obj):
    mesh = obj.data
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    modifiers = [(m.name, m.type, m.show_viewport, m.show_render) for m in obj.modifiers]
    return mesh.name, co.tobytes(), len(mesh.polygons), modifiers, np.array(obj.matrix_world)


def test_subdivision_cube_is_fractured_as_seen(scene):
    bpy.ops.mesh.primitive_cube_add(size=2.0, location=(1.0, 0.5, 0.0))
    cube = bpy.context.active_object
    subdivision = cube.modifiers.new("Subdivision", "SUBSURF")
    subdivision.levels = 2
    before = base_mesh_state(cube)
    seen = evaluated_volume(cube)
    assert 2.3 < seen < 2.6  # the rounded cube, well below the base cube's 8 m^3
    fragments = api.fracture(cube, count=27, seed=1, progress=False)
    assert len(fragments) == 27
    # Its quads are bent, so its volume depends on the diagonal each is split along: the
    # Boolean's and the fan's differ by 4e-5 here.
    total = sum(blender_volume(o) for o in fragments)
    assert total == pytest.approx(seen, rel=1e-4)
    assert sum(o.camdodge.volume for o in fragments) == pytest.approx(seen, rel=1e-4)
    assert all(is_closed_manifold(o) for o in fragments)
    # The base mesh and its modifier stack are as they were; Restore Source shows them again.
    assert base_mesh_state(cube)[:4] == before[:4]
    api.restore_source(cube)
    after = base_mesh_state(cube)
    assert after[:4] == before[:4] and np.array_equal(after[4], before[4])
    assert evaluated_volume(cube) == seen
    assert [o.name for o in bpy.data.objects] == ["Cube"]


def test_solidify_plane_is_a_wall(scene):
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    plane = bpy.context.active_object
    plane.modifiers.new("Solidify", "SOLIDIFY").thickness = 0.2
    fragments = api.fracture(plane, count=20, seed=2, progress=False)
    assert len(fragments) == 20 and fragments.warnings == []
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(0.8, rel=1e-6)
    assert all(is_closed_manifold(o) for o in fragments)
    # Solidify's default offset -1 puts the wall below the plane.
    lowest = min(min((o.matrix_world @ v.co).z for v in o.data.vertices) for o in fragments)
    assert lowest == pytest.approx(-0.2, abs=1e-6)
    assert [m.type for m in plane.modifiers] == ["SOLIDIFY"] and len(plane.data.polygons) == 1


def test_refracture_of_a_hidden_source_reads_its_modifiers(scene):
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    plane = bpy.context.active_object
    plane.modifiers.new("Solidify", "SOLIDIFY").thickness = 0.2
    api.fracture(plane, count=8, seed=1, progress=False)
    assert plane.hide_viewport
    again = api.fracture(plane, count=8, seed=1, progress=False)
    assert sum(blender_volume(o) for o in again) == pytest.approx(0.8, rel=1e-6)
    assert plane.hide_viewport and plane.camdodge.role == "SOURCE"


def test_many_faced_sphere_keeps_uvs_and_materials(scene):
    bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=1.0)
    sphere = bpy.context.active_object
    sphere.data.materials.append(bpy.data.materials.new("South"))
    sphere.data.materials.append(bpy.data.materials.new("North"))
    centres = np.array([p.center for p in sphere.data.polygons])
    sphere.data.polygons.foreach_set("material_index", (centres[:, 2] > 0).astype(np.int32))
    uv_name = sphere.data.uv_layers.active.name
    source_uv = {}
    for loop in sphere.data.loops:
        key = tuple(np.round(sphere.data.vertices[loop.vertex_index].co, 5))
        source_uv.setdefault(key, []).append(
            np.array(sphere.data.uv_layers[uv_name].data[loop.index].uv)
        )
    seen = evaluated_volume(sphere)
    fragments = api.fracture(sphere, count=24, seed=3, progress=False)
    assert len(fragments) == 24 and fragments.warnings == []
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(seen, rel=1e-6)
    assert all(is_closed_manifold(o) for o in fragments)
    matched = 0
    for o in fragments:
        assert [m.name for m in o.data.materials][:2] == ["South", "North"]
        uv = o.data.uv_layers[uv_name].data
        for poly in o.data.polygons:
            z = (o.matrix_world @ poly.center).z
            corners = [o.matrix_world @ o.data.vertices[v].co for v in poly.vertices]
            on_surface = all(abs(c.length - 1.0) < 0.02 for c in corners)
            if poly.material_index == 2:
                continue  # an inner wall
            assert on_surface and poly.material_index == int(z > 0), (o.name, z)
            for loop_index, corner in zip(poly.loop_indices, corners, strict=True):
                candidates = source_uv.get(tuple(np.round(corner, 5)))
                if candidates is not None:
                    assert any(np.allclose(uv[loop_index].uv, c, atol=1e-4) for c in candidates)
                    matched += 1
    assert matched > 100


@pytest.mark.parametrize("shape", ["ico", "uv"])
def test_grid_planes_through_the_sphere_s_vertices(scene, shape):
    # Grid walls at x, y, z = 0 and a box corner at the pole or the extreme vertex: the
    # surface passes within float32 noise of cell edges and corners.
    if shape == "ico":
        bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=3)
    else:
        bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16)
    sphere = bpy.context.active_object
    seen = evaluated_volume(sphere)
    for n in (2, 4):
        fragments = api.fracture(sphere, method="GRID", grid=n, progress=False)
        assert sum(blender_volume(o) for o in fragments) == pytest.approx(seen, rel=1e-6)
        assert all(is_closed_manifold(o) for o in fragments)


@pytest.mark.parametrize("kind", ["text", "curve", "metaball"])
def test_text_curves_and_metaballs_are_fractured_as_seen(scene, kind):
    # Their evaluated mesh is the solid: extruded text, a bevelled curve, a metaball. Text
    # and curves come as faces that meet without sharing vertices: welded, not hole-filled.
    if kind == "text":
        bpy.ops.object.text_add()
        bpy.context.active_object.data.extrude = 0.1
    elif kind == "curve":
        bpy.ops.curve.primitive_bezier_circle_add()
        bpy.context.active_object.data.bevel_depth = 0.2
    else:
        bpy.ops.object.metaball_add()
    obj = bpy.context.active_object
    seen = evaluated_volume(obj)
    fragments = api.fracture(obj, count=12, seed=1, progress=False)
    assert len(fragments) >= 12
    # The metaball's quads are bent: their volume depends on the diagonal (see above).
    bent = 1e-4 if kind == "metaball" else 1e-6
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(seen, rel=bent)
    assert all(is_closed_manifold(o) for o in fragments)
    assert obj.hide_viewport and obj.camdodge.role == "SOURCE"
    api.restore_source(obj)
    assert [o.name for o in bpy.data.objects] == [obj.name] and not obj.hide_viewport
    # The panel's buttons take it too.
    obj.select_set(True)
    assert bpy.ops.camdodge.fracture.poll()


def test_a_curve_without_depth_says_what_to_do(scene):
    bpy.ops.curve.primitive_bezier_curve_add()
    curve = bpy.context.active_object
    assert_refused(curve, "has no faces.*Extrude or Bevel Depth")


def test_triangle_soup_is_one_closed_solid(scene):
    # An STL-like cube: twelve triangles, no vertex shared. Welded, it is a convex solid,
    # cut exactly as a cube is.
    corners = [(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    triangles = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    vertices = [corners[i] for t in triangles for i in t]
    mesh = bpy.data.meshes.new("Soup")
    mesh.from_pydata(vertices, [], [(3 * i, 3 * i + 1, 3 * i + 2) for i in range(12)])
    soup = bpy.data.objects.new("Soup", mesh)
    scene.collection.objects.link(soup)
    fragments = api.fracture(soup, count=27, seed=1, progress=False)
    assert len(fragments) == 27 and fragments.warnings == []
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(8.0, rel=1e-9)
    assert all(is_closed_manifold(o) for o in fragments)
    assert len(mesh.vertices) == 36  # the source is not welded


def outer_edges(fragment):
    """Each edge between two outer faces of a fragment: (midpoint in world space, sharp)."""
    mesh = fragment.data
    interior = len(mesh.materials) - 1  # the last slot (the source has none)
    sharp = np.zeros(len(mesh.edges), bool)
    if "sharp_edge" in mesh.attributes:
        mesh.attributes["sharp_edge"].data.foreach_get("value", sharp)
    faces = {}
    for poly in mesh.polygons:
        for loop in poly.loop_indices:
            faces.setdefault(mesh.loops[loop].edge_index, []).append(poly.material_index)
    found = []
    for edge, materials in faces.items():
        if len(materials) == 2 and interior not in materials:
            a, b = (fragment.matrix_world @ mesh.vertices[v].co for v in mesh.edges[edge].vertices)
            found.append((np.array((a + b) / 2), sharp[edge]))
    return found


def distance_to_segments(points, a, b):
    """Distance of each point to the nearest segment, and that segment's index."""
    ab = b - a
    t = np.einsum("psk,sk->ps", points[:, None] - a, ab) / np.maximum((ab * ab).sum(1), 1e-30)
    foot = a + np.clip(t, 0, 1)[..., None] * ab
    d = np.linalg.norm(points[:, None] - foot, axis=2)
    return d.min(axis=1), d.argmin(axis=1)


@pytest.mark.parametrize("shape", ["cylinder", "fine cylinder", "Suzanne"])
def test_sharp_edges_of_smooth_by_angle_are_kept(scene, shape):
    # Shade Smooth by Angle (30 degrees) marks the rims of a cylinder and Suzanne's creases.
    # Three ways to cut: a few planes, the surface cut (many faces), the Boolean (open).
    if shape == "Suzanne":
        bpy.ops.mesh.primitive_monkey_add()
    else:
        bpy.ops.mesh.primitive_cylinder_add(vertices=16 if shape == "cylinder" else 256)
    obj = bpy.context.active_object
    bpy.ops.object.shade_smooth_by_angle(angle=np.radians(30.0))
    source = obj.data
    ends = np.array([[source.vertices[v].co for v in e.vertices] for e in source.edges])
    marked = np.zeros(len(source.edges), bool)
    source.attributes["sharp_edge"].data.foreach_get("value", marked)
    fragments = api.fracture(obj, count=12, seed=1, progress=False)
    edges = [e for o in fragments for e in outer_edges(o)]
    middle = np.array([m for m, _ in edges])
    sharp = np.array([s for _, s in edges])
    distance, nearest = distance_to_segments(middle, ends[:, 0], ends[:, 1])
    # A fragment edge on a source edge is sharp exactly where the source edge is.
    on_edge = distance < 1e-5
    assert np.array_equal(sharp[on_edge], marked[nearest[on_edge]])
    assert sharp[on_edge].sum() > 20 and (~sharp[on_edge]).sum() > 20


def test_a_source_that_is_a_rigid_body_leaves_the_simulation_until_restored(scene):
    # Hidden, it would still collide with its own fragments (75 m apart at frame 60).
    def shot(as_body):
        for o in list(bpy.data.objects):
            bpy.data.objects.remove(o)
        bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0, 0, 2.0))
        cube = bpy.context.active_object
        if as_body:
            bpy.ops.rigidbody.object_add(type="PASSIVE")
            cube.rigid_body.friction = 0.25
        fragments = api.fracture(cube, count=8, seed=1, progress=False)
        api.explode(fragments, speed=3.0, seed=1)
        with BakeWatch(scene).watching() as watch:
            api.bake(scene, progress=False)
        watch.assert_resimulated(1)  # (a playback of the first shot's cache would match it)
        positions, _ = api.read_transforms(fragments, [10, 30], scene=scene)
        return cube, positions

    _, free = shot(as_body=False)
    cube, positions = shot(as_body=True)
    bodies = scene.rigidbody_world.collection
    assert cube.name not in bodies.objects
    np.testing.assert_allclose(positions, free, atol=1e-6)
    api.restore_source(cube)
    assert cube.name in bodies.objects
    assert (cube.rigid_body.type, cube.rigid_body.friction) == ("PASSIVE", pytest.approx(0.25))
    assert "camdodge_left_simulation" not in cube


def test_restore_source_gives_back_its_visibility(scene):
    # A stand-in the artist keeps out of renders, and one hidden in the viewport.
    for render, hidden in ((True, False), (False, True)):
        bpy.ops.mesh.primitive_cube_add()
        cube = bpy.context.active_object
        cube.hide_render = render
        cube.hide_set(hidden)
        api.fracture(cube, count=4, seed=1, progress=False)
        assert cube.hide_viewport and cube.hide_render and cube.hide_get()
        api.fracture(cube, count=6, seed=2, progress=False)  # again: still as it first was
        api.restore_source(cube)
        assert (cube.hide_viewport, cube.hide_render, cube.hide_get()) == (False, render, hidden)
        assert "camdodge_source_visibility" not in cube


def test_geometry_nodes_instances_are_named_and_realized_ones_fractured(scene):
    # A cube's 8 corners instancing 0.3 m cubes: the evaluated mesh holds none of them.
    bpy.ops.mesh.primitive_cube_add()
    obj = bpy.context.active_object
    tree = bpy.data.node_groups.new("Corners", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    given, result = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    instance, cube = (
        tree.nodes.new("GeometryNodeInstanceOnPoints"),
        tree.nodes.new("GeometryNodeMeshCube"),
    )
    cube.inputs["Size"].default_value = (0.3, 0.3, 0.3)
    tree.links.new(given.outputs[0], instance.inputs["Points"])
    tree.links.new(cube.outputs[0], instance.inputs["Instance"])
    link = tree.links.new(instance.outputs[0], result.inputs[0])
    obj.modifiers.new("Corners", "NODES").node_group = tree
    assert_refused(obj, "its 8 instances .* are not its mesh.*Realize Instances")
    tree.links.remove(link)
    realize = tree.nodes.new("GeometryNodeRealizeInstances")
    tree.links.new(instance.outputs[0], realize.inputs[0])
    tree.links.new(realize.outputs[0], result.inputs[0])
    fragments = api.fracture(obj, count=8, seed=1, progress=False)
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(8 * 0.3**3, rel=1e-6)
    # The cube joined to its instances, unrealized: the cube alone, and a warning.
    api.restore_source(obj)
    join = tree.nodes.new("GeometryNodeJoinGeometry")
    tree.links.new(given.outputs[0], join.inputs[0])
    tree.links.new(instance.outputs[0], join.inputs[0])
    tree.links.new(join.outputs[0], result.inputs[0])
    fragments = api.fracture(obj, count=8, seed=1, progress=False)
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(8.0, rel=1e-6)
    assert any("8 instances" in w and "not fractured" in w for w in fragments.warnings)


def test_a_nurbs_sphere_whose_seam_and_poles_are_float_steps_apart(scene):
    # Its evaluated mesh meets itself at the seam and the poles a few float steps apart:
    # welded within a millionth of its size, it is one closed, convex solid.
    bpy.ops.surface.primitive_nurbs_surface_sphere_add()
    sphere = bpy.context.active_object
    fragments = api.fracture(sphere, count=12, seed=1, progress=False)
    assert sum(blender_volume(o) for o in fragments) == pytest.approx(
        evaluated_volume(sphere), rel=1e-6
    )
    assert all(is_closed_manifold(o) for o in fragments)
