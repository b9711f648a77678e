"""Quick Cycles renders of the camera's view, for the evaluation's before/after figures.

``render`` writes one image per frame with Cycles on the CPU at a low resolution and few
samples, then puts every render setting it touched back, so the user's scene is unchanged.
A scene without a world gets a temporary grey one, and a scene without lights a temporary
sun aimed along the camera's view; both are removed afterwards.

Blender facts met here (4.2 and 5.0.1 wheels, background mode):
- Cycles on the CPU is the engine to use headless: EEVEE compiles shaders on the CPU for
  about a minute, Workbench needs a GPU context. 5.0's default engine is EEVEE, so the
  engine is set explicitly.
- Denoising stays off: OpenImageDenoise adds seconds per frame and its availability
  depends on the build; a few samples of noise are fine for a figure.
- A rigid-body shot must be baked first: rendering jumps between frames, and an unbaked
  world only simulates when frames advance one at a time.
"""

import math
import os

import bpy
import numpy as np

from ..blender.camera import resolve_camera
from ..blender.progress import Progress
from ..errors import CamDodgeError

FILE_FORMATS = {"PNG": "png", "JPEG": "jpg"}
SUN_NAME = "CamDodge Render Sun"
WORLD_NAME = "CamDodge Render World"
BACKGROUND_RGB = (0.35, 0.37, 0.4)
SUN_STRENGTH = 3.0
# The sun shines along the camera's view, tilted so faces facing the lens get some shading.
SUN_TILT_RAD = (math.radians(-30.0), math.radians(20.0), 0.0)


def _validate(scene, out_dir, frames, every, resolution, samples, camera, file_format):
    if out_dir is None:
        raise CamDodgeError("render needs an output folder (out_dir)")
    out_dir = os.path.abspath(os.fspath(out_dir))
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise CamDodgeError(f"Output path '{out_dir}' exists and is not a folder")
    parent = out_dir
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise CamDodgeError(f"Cannot write renders to '{out_dir}': permission denied")

    if file_format not in FILE_FORMATS:
        raise CamDodgeError(
            f"Unknown file format '{file_format}': use one of {', '.join(FILE_FORMATS)}"
        )
    try:
        width, height = (int(v) for v in resolution)
    except (TypeError, ValueError):
        raise CamDodgeError(
            f"resolution must be (width, height) in pixels, got {resolution}"
        ) from None
    if width <= 0 or height <= 0 or (width, height) != tuple(resolution):
        raise CamDodgeError(f"resolution must be two whole numbers > 0, got {resolution}")
    if int(samples) != samples or samples < 1:
        raise CamDodgeError(f"samples must be a whole number >= 1, got {samples}")
    if int(every) != every or every < 1:
        raise CamDodgeError(f"every must be a whole number >= 1, got {every}")

    if frames is None:
        frames = range(scene.frame_start, scene.frame_end + 1)
    frames = np.asarray(list(frames) if not np.isscalar(frames) else [frames])
    if frames.size == 0:
        raise CamDodgeError("No frames to render")
    if not np.all(frames == np.round(frames)):
        raise CamDodgeError("Frames must be whole numbers")
    frames = [int(f) for f in frames[::every]]
    outside = [f for f in frames if not scene.frame_start <= f <= scene.frame_end]
    if outside:
        raise CamDodgeError(
            f"Frame {outside[0]} is outside the scene's range "
            f"{scene.frame_start}..{scene.frame_end}"
        )

    if not hasattr(scene, "cycles"):
        raise CamDodgeError("Cycles is not available in this Blender: cannot render")
    camera = resolve_camera(scene, camera)
    return out_dir, frames, (width, height), int(samples), camera


def _saved_settings(scene):
    render_settings = scene.render
    return {
        (scene, "camera"): scene.camera,
        (scene, "world"): scene.world,
        (render_settings, "engine"): render_settings.engine,
        (render_settings, "resolution_x"): render_settings.resolution_x,
        (render_settings, "resolution_y"): render_settings.resolution_y,
        (render_settings, "resolution_percentage"): render_settings.resolution_percentage,
        (render_settings, "filepath"): render_settings.filepath,
        (render_settings, "use_file_extension"): render_settings.use_file_extension,
        (render_settings.image_settings, "file_format"): (
            render_settings.image_settings.file_format
        ),
    }


def _saved_cycles_settings(scene):
    cycles = scene.cycles
    return {
        (cycles, "device"): cycles.device,
        (cycles, "samples"): cycles.samples,
        (cycles, "use_denoising"): cycles.use_denoising,
    }


def _restore(saved):
    for (owner, name), value in saved.items():
        if getattr(owner, name) != value:
            setattr(owner, name, value)


def _has_light(scene):
    return any(o.type == "LIGHT" and not o.hide_render for o in scene.objects)


def _add_sun(scene, camera):
    light = bpy.data.lights.new(SUN_NAME, "SUN")
    light.energy = SUN_STRENGTH
    sun = bpy.data.objects.new(SUN_NAME, light)
    import mathutils

    tilt = mathutils.Euler(SUN_TILT_RAD).to_quaternion()
    sun.rotation_mode = "QUATERNION"
    sun.rotation_quaternion = camera.matrix_world.to_quaternion() @ tilt
    scene.collection.objects.link(sun)
    return sun


def _add_world():
    world = bpy.data.worlds.new(WORLD_NAME)
    world.color = BACKGROUND_RGB  # used by Cycles when the world has no node tree
    if world.node_tree is not None:
        background = world.node_tree.nodes.get("Background")
        if background is not None:
            background.inputs["Color"].default_value = (*BACKGROUND_RGB, 1.0)
    return world


def render(
    scene=None,
    out_dir=None,
    *,
    frames=None,
    every=1,
    resolution=(320, 180),
    samples=8,
    camera=None,
    file_format="PNG",
    progress=True,
):
    """Render ``frames`` (default: the scene's range; every ``every``-th of them) with Cycles
    on the CPU into ``out_dir/frame_0001.png`` ...; returns the written paths in order.

    ``camera`` defaults to the scene's. All render settings touched are restored afterwards,
    and the scene's frame too. Bake a rigid-body shot before rendering it.
    """
    scene = scene or bpy.context.scene
    out_dir, frames, (width, height), samples, camera = _validate(
        scene, out_dir, frames, every, resolution, samples, camera, file_format
    )
    os.makedirs(out_dir, exist_ok=True)
    extension = FILE_FORMATS[file_format]

    saved = _saved_settings(scene)
    saved.update(_saved_cycles_settings(scene))
    original_frame, original_subframe = scene.frame_current, scene.frame_subframe
    temporary_objects, temporary_world = [], None
    written = []
    try:
        render_settings = scene.render
        render_settings.engine = "CYCLES"
        scene.cycles.device = "CPU"
        scene.cycles.samples = samples
        scene.cycles.use_denoising = False
        render_settings.resolution_x, render_settings.resolution_y = width, height
        render_settings.resolution_percentage = 100
        render_settings.image_settings.file_format = file_format
        render_settings.use_file_extension = True
        scene.camera = camera
        if scene.world is None:
            temporary_world = _add_world()
            scene.world = temporary_world
        if not _has_light(scene):
            temporary_objects.append(_add_sun(scene, camera))

        with Progress("Rendering", len(frames), quiet=not progress) as meter:
            for done, frame in enumerate(frames, start=1):
                scene.frame_set(frame)
                path = os.path.join(out_dir, f"frame_{frame:04d}.{extension}")
                render_settings.filepath = path
                bpy.ops.render.render(write_still=True, scene=scene.name)
                if not os.path.isfile(path):
                    raise CamDodgeError(f"Blender did not write the render of frame {frame}")
                written.append(path)
                meter.update(done)
    finally:
        _restore(saved)
        for obj in temporary_objects:
            data = obj.data
            bpy.data.objects.remove(obj)
            bpy.data.lights.remove(data)
        if temporary_world is not None:
            bpy.data.worlds.remove(temporary_world)
        scene.frame_set(original_frame, subframe=original_subframe)
    return written
