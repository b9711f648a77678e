"""Scene builders shared by the bpy tests (import inside a test that has the ``scene`` fixture)."""

import numpy as np


def make_grid_fragments(
    n=3, size=1.0, center=(0.0, 0.0, 1.0), density=1000.0, gap=0.0, scene=None, name="Frag"
):
    """An n x n x n grid of cube fragments filling a cube of edge ``size`` around ``center``.

    Each is what the fracture step makes: origin at its centre of mass, identity rotation and
    scale, role FRAGMENT, custom property ``camdodge_mass`` = volume x density, and
    ``camdodge.source`` pointing at a hidden source cube. ``gap`` spreads the cells apart
    (extra metres between neighbours) so that they do not touch.
    """
    import bmesh
    import bpy

    scene = scene or bpy.context.scene
    cell = size / n
    pitch = cell + gap
    center = np.asarray(center, dtype=float)

    source_mesh = bpy.data.meshes.new(f"{name}Source")
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=size)
    bm.to_mesh(source_mesh)
    bm.free()
    source = bpy.data.objects.new(f"{name}Source", source_mesh)
    source.location = center
    scene.collection.objects.link(source)
    source.camdodge.role = "SOURCE"
    source.hide_set(True)
    source.hide_render = True

    fragments = []
    offsets = (np.arange(n) - (n - 1) / 2.0) * pitch
    for ix, x in enumerate(offsets):
        for iy, y in enumerate(offsets):
            for iz, z in enumerate(offsets):
                mesh = bpy.data.meshes.new(f"{name}_{ix}{iy}{iz}")
                bm = bmesh.new()
                bmesh.ops.create_cube(bm, size=cell)
                bm.to_mesh(mesh)
                bm.free()
                obj = bpy.data.objects.new(mesh.name, mesh)
                obj.location = center + (x, y, z)
                scene.collection.objects.link(obj)
                obj.camdodge.role = "FRAGMENT"
                obj.camdodge.source = source
                obj.camdodge.fragment_index = len(fragments)
                obj.camdodge.volume = cell**3
                obj["camdodge_mass"] = cell**3 * density
                fragments.append(obj)
    return fragments


def scene_signature(scene):
    """What explode/bake may change, as comparable plain data (for 'scene unchanged' checks)."""
    import bpy

    world = scene.rigidbody_world
    world_state = None
    if world is not None:
        cache = world.point_cache
        world_state = (
            world.enabled,
            world.collection.name if world.collection else None,
            sorted(o.name for o in world.collection.objects) if world.collection else None,
            world.substeps_per_frame,
            world.solver_iterations,
            cache.frame_start,
            cache.frame_end,
            cache.is_baked,
        )
    bodies = sorted(
        (o.name, o.rigid_body.type, round(o.rigid_body.mass, 6), o.rigid_body.kinematic)
        for o in bpy.data.objects
        if o.rigid_body is not None
    )
    return {
        "objects": sorted(o.name for o in bpy.data.objects),
        "collections": sorted(c.name for c in bpy.data.collections),
        "actions": sorted(a.name for a in bpy.data.actions),
        "world": world_state,
        "bodies": bodies,
        "locations": sorted(
            (o.name, tuple(round(v, 6) for v in o.location)) for o in bpy.data.objects
        ),
        "frame": scene.frame_current,
        "frame_range": (scene.frame_start, scene.frame_end),
    }


def build_paper_shot(count=125, frame_end=48, bake=True):
    """The paper's scene (scenes/paper_cube.py) at test size: GRID fragments, exploded, baked.

    Returns (scene, fragments).
    """
    import sys
    from pathlib import Path

    import bpy

    scenes = str(Path(__file__).resolve().parent.parent / "scenes")
    if scenes not in sys.path:
        sys.path.insert(0, scenes)
    import paper_cube

    from camdodge_addon.blender import world
    from camdodge_addon.stages import explode, fracture

    source = paper_cube.build(bpy.context)
    scene = bpy.context.scene
    scene.frame_end = frame_end
    fragments = fracture.fracture(source, method="GRID", count=count, progress=False)
    explode.explode(fragments, scene=scene, frame_end=frame_end, **paper_cube.SHOT["explosion"])
    if bake:
        world.bake(scene, progress=False)
    return scene, list(fragments)


def context_window():
    """A window, screen and area for operators that need one (ed.undo/redo in background)."""
    import bpy

    window = bpy.context.window_manager.windows[0]
    return {"window": window, "screen": window.screen, "area": window.screen.areas[0]}


def floating_fragments(scene, frames=24):
    """Eight 0.4 m boxes high in the air, exploded with no speed, spin or ground: whatever
    moves them is the actuator under test."""
    from camdodge_addon.stages import explode

    scene.frame_start, scene.frame_end = 1, frames
    fragments = make_grid_fragments(n=2, size=0.4, center=(0, 0, 30), gap=1.0)
    explode.explode(fragments, speed=0.0, spin=0.0, randomness=0.0, up_bias=0.0, add_ground=False,
                      ground_z=-100.0, start_frame=2, frame_end=frames, scene=scene)  # fmt: skip
    return fragments


def divergence(actual, expected, first_frame):
    """'' when the (F,N,...) trajectories are bit-identical, else where they part: the first
    frame that differs, how many bodies differ there, the largest difference then and overall
    (a failing re-simulation says whether it went wrong from the start or late)."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    if actual.shape != expected.shape:
        return f"shapes differ: {actual.shape} against {expected.shape}"
    off = np.abs(actual - expected).reshape(len(actual), actual.shape[1], -1).max(axis=2)
    if not off.any():
        return ""
    first = int(np.argmax(off.any(axis=1)))
    return (
        f"from frame {first + first_frame} on ({int((off[first] > 0).sum())} bodies, at most "
        f"{off[first].max():.3g} there; {off.max():.3g} m at most over the shot)"
    )


def keyed_forces(scene, frames):
    """(F,M,3) the forces every motor's keys give at ``frames``, rows by fragment name."""
    from camdodge_addon.blender import motors

    bank = motors.MotorBank.find(scene)
    order = np.argsort([f.name for f in bank.fragments])
    return np.stack([bank.keyed_forces(int(f))[order] for f in frames])
