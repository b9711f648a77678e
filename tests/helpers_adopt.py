"""Artists' own rigid-body shots, built with Blender's operators only (no CamDodge step).

Each builder fills the current empty scene and returns ``(scene, debris)``: a grid of cubes
made rigid with *Object > Rigid Body > Add Active* (``rigidbody.objects_add``), a passive
floor, a camera in the way, and a launch: a keyed force field, or an animated-to-dynamic
hand-off keyed on the cubes' Animated switch.
"""

import math

FPS = 24
FRAME_END = 36


def _select_only(objects):
    import bpy

    for obj in bpy.context.view_layer.objects:
        obj.select_set(False)
    for obj in objects:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = objects[0]


def add_cubes(n=4, size=0.15, gap=0.01, center=(0.0, 3.0, 1.2), name="Debris"):
    """n^3 cubes from primitive_cube_add (origin at each cube's centre)."""
    import bpy

    cubes = []
    pitch = size + gap
    for ix in range(n):
        for iy in range(n):
            for iz in range(n):
                offset = [(i - (n - 1) / 2) * pitch for i in (ix, iy, iz)]
                location = tuple(c + o for c, o in zip(center, offset, strict=True))
                bpy.ops.mesh.primitive_cube_add(size=size, location=location)
                cube = bpy.context.object
                cube.name = f"{name}.{len(cubes):03d}"
                cubes.append(cube)
    return cubes


def make_active(objects):
    """Blender's Add Active on ``objects`` (the user's way)."""
    import bpy

    _select_only(objects)
    bpy.ops.rigidbody.objects_add(type="ACTIVE")


def add_floor(z=0.0, size=30.0):
    import bpy

    bpy.ops.mesh.primitive_plane_add(size=size, location=(0.0, 0.0, z))
    floor = bpy.context.object
    floor.name = "Floor"
    _select_only([floor])
    bpy.ops.rigidbody.objects_add(type="PASSIVE")
    return floor


def add_box(low, high, name="Block"):
    """A passive box from corner ``low`` to ``high`` (m): primitive_cube_add, scaled and
    applied, then Add Passive (its collision shape Blender's default)."""
    import bpy

    centre = tuple(0.5 * (a + b) for a, b in zip(low, high, strict=True))
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=centre)
    box = bpy.context.object
    box.name = name
    box.scale = tuple(b - a for a, b in zip(low, high, strict=True))
    _select_only([box])
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
    bpy.ops.rigidbody.objects_add(type="PASSIVE")
    return box


def add_stairs(steps, rise, run, start_y, width=3.0, name="Step"):
    """A flight of ``steps`` solid steps on the floor climbing in +Y from ``start_y``: step i
    is ``(i + 1) * rise`` high and ``run`` deep."""
    return [
        add_box((-width / 2, start_y + i * run, 0.0),
                (width / 2, start_y + (i + 1) * run, (i + 1) * rise), name=f"{name}.{i}")
        for i in range(steps)
    ]  # fmt: skip


def add_camera(
    location=(0.0, 0.0, 1.2), name="Camera", ortho_scale=None, clip_start=0.1, lens=28.0,
    heading_deg=0.0,
):  # fmt: skip
    """A camera looking along +Y from ``location`` (turned ``heading_deg`` about Z), made the
    scene's camera."""
    import bpy

    rotation = (math.pi / 2, 0.0, math.radians(heading_deg))
    bpy.ops.object.camera_add(location=location, rotation=rotation)
    camera = bpy.context.object
    camera.name = name
    camera.data.lens = lens
    camera.data.clip_start = clip_start
    if ortho_scale is not None:
        camera.data.type = "ORTHO"
        camera.data.ortho_scale = ortho_scale
    bpy.context.scene.camera = camera
    return camera


def add_keyed_field(location, strength, frames=(2, 4)):
    """A FORCE field whose strength is keyed on for ``frames`` (inclusive), off around."""
    import bpy

    bpy.ops.object.effector_add(type="FORCE", location=location)
    field = bpy.context.object
    field.name = "Blast"
    first, last = frames
    for frame, value in ((first - 1, 0.0), (first, strength), (last, strength), (last + 1, 0.0)):
        field.field.strength = value
        field.keyframe_insert("field.strength", frame=frame)
    for fcurve in _fcurves(field):
        for key in fcurve.keyframe_points:
            key.interpolation = "CONSTANT"
    return field


def _fcurves(obj):
    from camdodge_addon.blender import compat

    collection = compat.fcurve_collection(obj)
    return list(collection) if collection is not None else []


def hand_off(objects, velocity, frame=3):
    """Animated-to-dynamic: each object animated (kinematic) through ``frame``, moving at
    ``velocity`` (m/s) over its last animated step, dynamic from frame + 1."""
    fps = FPS
    for obj in objects:
        rest = tuple(obj.location)
        obj.rigid_body.kinematic = True
        obj.keyframe_insert("rigid_body.kinematic", frame=frame)
        obj.rigid_body.kinematic = False
        obj.keyframe_insert("rigid_body.kinematic", frame=frame + 1)
        obj.location = rest
        obj.keyframe_insert("location", frame=frame - 1)
        obj.location = tuple(r + v / fps for r, v in zip(rest, velocity, strict=True))
        obj.keyframe_insert("location", frame=frame)
        obj.location = rest
        for fcurve in _fcurves(obj):
            for key in fcurve.keyframe_points:
                key.interpolation = "LINEAR" if fcurve.data_path == "location" else "CONSTANT"


def setup_scene(frame_end=FRAME_END):
    import bpy

    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, frame_end
    scene.render.fps = FPS
    world = scene.rigidbody_world
    if world is None:
        bpy.ops.rigidbody.world_add()
        world = scene.rigidbody_world
    world.point_cache.frame_start, world.point_cache.frame_end = 1, frame_end
    return scene


def build_ground_shot(kind):
    """An artist's shot whose ground is not one plane: ``stairs`` (the debris on a landing
    thrown down a flight toward the camera at its foot), ``ledge`` (the debris on a
    platform, thrown off its edge toward a camera below it), ``wall`` (a low wall before
    the camera: the debris thrown low meets it, the rest flies over)."""
    scene = setup_scene()
    add_floor()
    shot = GROUND_SHOTS[kind]
    for low, high in shot["boxes"]:
        add_box(low, high)
    if "stairs" in shot:
        add_stairs(**shot["stairs"])
    cubes = add_cubes(n=3, center=shot["debris"])
    make_active(cubes)
    add_camera(shot["camera"])
    hand_off(cubes, shot["velocity"])
    setup_scene()
    return scene, cubes


#: Where the ground shots' pieces are (m) and how fast the debris leaves (m/s).
GROUND_SHOTS = {
    "stairs": dict(
        boxes=[((-1.5, 2.4, 0.0), (1.5, 4.0, 1.6))],
        stairs=dict(steps=3, rise=0.4, run=0.4, start_y=1.2),
        debris=(0.0, 3.0, 1.845),
        camera=(0.0, 0.0, 1.0),
        velocity=(0.0, -5.0, 1.0),
    ),
    "ledge": dict(
        boxes=[((-1.5, 2.2, 0.0), (1.5, 4.0, 2.0))],
        debris=(0.0, 3.0, 2.245),
        camera=(0.0, 0.0, 1.2),
        velocity=(0.0, -5.0, 0.5),
    ),
    "wall": dict(
        boxes=[((-1.5, 1.4, 0.0), (1.5, 1.6, 0.9))],
        debris=(0.0, 3.0, 1.0),
        camera=(0.0, 0.0, 0.8),
        velocity=(0.0, -6.0, 0.5),
    ),
}


def add_camera_cut(scene, frame, camera):
    """A timeline marker bound to ``camera`` (Marker > Bind Camera to Markers): Blender
    switches the scene's camera to it from ``frame`` on."""
    marker = scene.timeline_markers.new(f"Cut {camera.name}", frame=frame)
    marker.camera = camera
    return marker


CUT_FRAME = 20


def dolly(camera, velocity, frame_end=FRAME_END):
    """Key ``camera`` moving at ``velocity`` (m/s) from frame 1 to ``frame_end``, linearly."""
    start = tuple(camera.location)
    camera.keyframe_insert("location", frame=1)
    seconds = (frame_end - 1) / FPS
    camera.location = tuple(s + v * seconds for s, v in zip(start, velocity, strict=True))
    camera.keyframe_insert("location", frame=frame_end)
    for fcurve in _fcurves(camera):
        for key in fcurve.keyframe_points:
            key.interpolation = "LINEAR"
    camera.location = start


def build_cut_shot():
    """Two cameras and a cut: camera A (28 mm, clip 0.1, dollying at 0.5 m/s) from frame 1,
    camera B (50 mm, clip 0.3, turned 20 degrees, still) from CUT_FRAME. A first group of
    cubes is handed off at frame 3 toward A (it arrives while A is active), a second one at
    frame 16 toward B (it arrives after the cut). Returns (scene, debris, (A, B))."""
    scene = setup_scene()
    add_floor()
    first = add_cubes(n=3, center=(0.0, 3.0, 1.2), name="DebrisA")
    second = add_cubes(n=3, center=(2.0, 3.6, 1.2), name="DebrisB")
    make_active(first + second)
    camera_b = add_camera((2.6, 0.4, 1.2), name="CameraB", lens=50.0, clip_start=0.3,
                          heading_deg=20.0)  # fmt: skip
    camera_a = add_camera(name="CameraA")
    dolly(camera_a, (0.0, 0.5, 0.0))
    hand_off(first, (0.0, -6.0, 1.6), frame=3)
    hand_off(second, (1.2, -6.4, 1.6), frame=16)
    add_camera_cut(scene, 1, camera_a)
    add_camera_cut(scene, CUT_FRAME, camera_b)
    setup_scene()
    return scene, first + second, (camera_a, camera_b)


def build_low_camera_shot(velocity=(0.0, -6.0, 0.8)):
    """A camera 30 cm over the floor and 27 cubes sitting on it 3 m ahead, thrown low at it
    (an animated-to-dynamic hand-off): the debris skims and slides into the lens."""
    scene = setup_scene()
    add_floor()
    cubes = add_cubes(n=3, center=(0.0, 3.0, 0.25))
    make_active(cubes)
    add_camera(location=(0.0, 0.0, 0.3))
    hand_off(cubes, velocity)
    setup_scene()
    return scene, cubes


def build_user_shot(kind="field", camera=None, strength=2500.0, handoff_frame=3, **options):
    """One of the artist's shots: ``field`` (64 cubes, a keyed force field of ``strength``),
    ``handoff`` (the cubes animated through ``handoff_frame``, then dynamic). ``camera``:
    add_camera's keyword arguments (an orthographic close-up: ``ortho_scale``, a far
    ``clip_start``)."""
    scene = setup_scene()
    add_floor()
    cubes = add_cubes(**options)
    make_active(cubes)
    add_camera(**(camera or {}))
    if kind == "field":
        add_keyed_field((0.0, 3.9, 0.9), strength)
    elif kind == "handoff":
        hand_off(cubes, (0.0, -6.0, 1.6), frame=handoff_frame)
    setup_scene()
    return scene, cubes
