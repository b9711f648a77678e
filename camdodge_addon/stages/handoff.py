"""Handing a camera-safe shot on: Alembic or USD caches, and keyframes.

Studios hand destruction to lighting, compositing and other packages as caches, or link it
into shot files as keyframes. ``export`` writes the fragments and the camera with Blender's
own Alembic and USD exporters over the shot's frames; ``bake_to_keyframes`` turns the baked
cache into location and rotation keys, so that the shot plays without the rigid body world.

Blender facts met here (4.2 LTS and 5.0.1): both exporters write the selected objects
(``selected`` for Alembic, ``selected_objects_only`` for USD) and read the rigid-body
simulation as the viewport shows it, so the baked cache is what they write. USD takes the
scene's frame range. Re-imported, each keeps the positions to about 3e-8 m.
"""

import contextlib
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import bpy
import numpy as np

from .. import tags
from ..blender import compat, motors, recordings
from ..blender import world as rb_world
from ..blender.bodies import shot_fragments
from ..core.rotations import matrices_to_quaternions, quaternions_to_euler_xyz
from ..errors import CamDodgeError

# Suffix -> (format name, Blender's exporter operator, its "selected only" property).
EXPORT_FORMATS = {
    ".abc": ("Alembic", "WM_OT_alembic_export", "selected"),
    ".usd": ("USD", "WM_OT_usd_export", "selected_objects_only"),
    ".usdc": ("USD", "WM_OT_usd_export", "selected_objects_only"),
    ".usda": ("USD", "WM_OT_usd_export", "selected_objects_only"),
}


@dataclass
class ExportResult:
    path: str
    format: str
    objects: int  # fragments and the camera
    frame_start: int
    frame_end: int
    seconds: float = 0.0
    warnings: list = field(default_factory=list)


@dataclass
class KeyframeResult:
    fragments: int
    frame_start: int
    frame_end: int
    keys: int
    seconds: float = 0.0
    warnings: list = field(default_factory=list)


def _baked_shot(scene, what):
    """The shot's fragments, refusing a scene whose cache is not baked (CamDodgeError)."""
    world = scene.rigidbody_world
    if scene.get(tags.KEYFRAMED):
        fragments = [o for o in scene.objects if o.camdodge.role == "FRAGMENT"]
        if not fragments:
            raise CamDodgeError(f"Nothing to {what}: the scene has no fragments")
        return fragments
    if world is None:
        raise CamDodgeError(f"Nothing to {what}: the scene has no rigid body world (run Explode)")
    if not world.point_cache.is_baked:
        raise CamDodgeError(
            f"Nothing baked to {what}: bake the shot (or dodge it) first, so every frame is "
            "a simulated one"
        )
    fragments = shot_fragments(scene)
    if not fragments:
        raise CamDodgeError(f"Nothing to {what}: the rigid body world has no active bodies")
    return fragments


def export_path(path):
    """``path`` checked: a known suffix and a folder that exists and can be written."""
    path = Path(os.fspath(path)).expanduser()
    if path.suffix.lower() not in EXPORT_FORMATS:
        raise CamDodgeError(
            f"Cannot export to '{path.name}': use a file ending in "
            f"{', '.join(EXPORT_FORMATS)} (Alembic or USD)"
        )
    folder = path.resolve().parent
    if not folder.is_dir():
        raise CamDodgeError(f"Cannot export to {path}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise CamDodgeError(f"Cannot export to {path}: the folder {folder} is not writable")
    if path.is_dir():
        raise CamDodgeError(f"Cannot export to {path}: it is a folder")
    return path.resolve()


@contextlib.contextmanager
def _selected(view_layer, objects):
    """Exactly ``objects`` selected (and the first active) meanwhile; the selection back after."""
    before = [o for o in view_layer.objects if o.select_get(view_layer=view_layer)]
    active = view_layer.objects.active
    try:
        for obj in before:
            obj.select_set(False, view_layer=view_layer)
        for obj in objects:
            obj.select_set(True, view_layer=view_layer)
        view_layer.objects.active = objects[0]
        yield
    finally:
        for obj in view_layer.objects:
            obj.select_set(False, view_layer=view_layer)
        for obj in before:
            obj.select_set(True, view_layer=view_layer)
        view_layer.objects.active = active


def export(scene=None, path=None, *, camera=True):
    """Write the camera-safe shot to ``path`` (.abc, .usd, .usdc or .usda): every fragment,
    and the scene's camera (``camera``), over the scene's frame range, with Blender's own
    exporter. The file appears whole or not at all (written under a temporary name, then
    renamed). Returns an ExportResult; CamDodgeError on bad input, the scene unchanged."""
    scene = scene or bpy.context.scene
    if path is None:
        raise CamDodgeError("Give the file to export to (a .abc, .usd, .usdc or .usda path)")
    target = export_path(path)
    fragments = _baked_shot(scene, "export")
    objects = list(fragments)
    if camera and scene.camera is not None:
        objects.append(scene.camera)
    view_layer = bpy.context.view_layer
    hidden = [o.name for o in objects if o.name not in view_layer.objects or not o.visible_get()]
    if hidden:
        raise CamDodgeError(
            f"'{hidden[0]}' is hidden or not in the view layer: the exporter writes only what it "
            "can select; show it first"
        )
    label, operator, selected_only = EXPORT_FORMATS[target.suffix.lower()]
    partial = target.with_name(f".{target.stem}.partial{target.suffix}")
    began = time.perf_counter()
    options = {"filepath": str(partial), selected_only: True}
    if label == "Alembic":
        options.update(start=scene.frame_start, end=scene.frame_end, as_background_job=False)
    else:
        options.update(export_animation=True)
    try:
        with _selected(view_layer, objects):
            finished = rb_world.run_operator(operator, options, scene=scene)
        if "FINISHED" not in finished or not partial.is_file():
            raise CamDodgeError(f"Blender's {label} exporter did not write {target.name}")
        os.replace(partial, target)
    finally:
        partial.unlink(missing_ok=True)
    return ExportResult(
        path=str(target), format=label, objects=len(objects), frame_start=scene.frame_start,
        frame_end=scene.frame_end, seconds=time.perf_counter() - began,
    )  # fmt: skip


def bake_to_keyframes(scene=None):
    """Turn the baked, camera-safe shot into keyframes: each fragment's location and rotation
    at every frame of the cache, written in bulk; the fragments then leave the rigid body
    world (with the dodge's motors), so the shot plays the same without it and can be linked
    into other files. Undo gives the simulation back; Clear Dodge then says the shot is keys.
    """
    scene = scene or bpy.context.scene
    if scene.get(tags.KEYFRAMED):
        raise CamDodgeError("The shot is keyframes already (undo to get the simulation back)")
    fragments = _baked_shot(scene, "turn into keyframes")
    start, end = rb_world.cache_range(scene)
    began = time.perf_counter()
    frames = np.arange(start, end + 1)
    matrices = rb_world.read_matrices(fragments, frames, scene)  # (F, N, 4, 4)
    locations = matrices[:, :, :3, 3]
    quaternions = matrices_to_quaternions(matrices)  # (F, N, 4), w first
    # Rotation keys interpolate component-wise: keep each quaternion on the short arc from
    # the last, and Euler angles continuous, so a key between frames does not flip.
    for k in range(1, len(frames)):
        flip = np.sum(quaternions[k] * quaternions[k - 1], axis=1) < 0.0
        quaternions[k, flip] *= -1.0
    eulers = np.empty(locations.shape)
    for k in range(len(frames)):
        eulers[k] = quaternions_to_euler_xyz(
            quaternions[k], compatible_with=eulers[k - 1] if k else None
        )
    motors.remove_actuators(scene)
    rb_world.remove_bodies(scene, fragments)
    keys = 0
    for i, obj in enumerate(fragments):
        compat.remove_fcurve(obj, "rigid_body.kinematic", 0)
        for index in range(3):
            compat.remove_fcurve(obj, "location", index)
            compat.remove_fcurve(obj, "rotation_euler", index)
        for index in range(4):
            compat.remove_fcurve(obj, "rotation_quaternion", index)
        if obj.rotation_mode not in ("QUATERNION", "XYZ"):
            obj.rotation_mode = "QUATERNION"  # what the keys below can hold exactly
        rotation = quaternions[:, i] if obj.rotation_mode == "QUATERNION" else eulers[:, i]
        path = "rotation_quaternion" if obj.rotation_mode == "QUATERNION" else "rotation_euler"
        channels = [("location", axis, locations[:, i, axis]) for axis in range(3)]
        channels += [(path, axis, rotation[:, axis]) for axis in range(rotation.shape[1])]
        for data_path, index, values in channels:
            compat.set_keys(compat.ensure_fcurve(obj, data_path, index), frames, values)
        keys += len(channels) * len(frames)
    scene[tags.KEYFRAMED] = True
    recordings.forget_bakes()
    scene.frame_set(scene.frame_current)
    return KeyframeResult(
        fragments=len(fragments), frame_start=start, frame_end=end, keys=keys,
        seconds=time.perf_counter() - began,
    )  # fmt: skip


def is_keyframed(scene):
    """True once ``bake_to_keyframes`` made the scene's shot keyframes."""
    return bool(scene.get(tags.KEYFRAMED))
