"""Blender glue for the camera: read a camera object into core.camera.CameraModel, over a shot.

The core does the maths without bpy; this module only copies the evaluated camera (world
matrix with parents and constraints, animated lens and shift) and the scene's render
settings into that plain data object, one frame or a whole track at a time.
"""

import numpy as np

from ..core import cuts
from ..core.camera import CameraModel
from ..core.metrics import camera_speeds
from ..errors import CamDodgeError
from . import compat
from .frames import kept_frame


def camera_model(cam_obj, scene, depsgraph=None, *, evaluate=True):
    """CameraModel of ``cam_obj`` as evaluated at the scene's current frame.

    Uses the evaluated object (parents, constraints, drivers and animation applied) and the
    scene's render resolution and pixel aspect. ``evaluate=False`` reads the object as it is
    (its ``matrix_world`` is already evaluated after a frame change): for frame-change
    handlers, where asking for the evaluated depsgraph is unsafe. Raises CamDodgeError for a
    non-camera object or a panoramic camera.
    """
    import bpy

    if cam_obj is None or getattr(cam_obj, "type", None) != "CAMERA":
        name = getattr(cam_obj, "name", cam_obj)
        raise CamDodgeError(f"{name!r} is not a camera object")
    if not evaluate:  # frame-change handlers: take the object as it is now, no evaluation
        evaluated = cam_obj
    else:
        if depsgraph is None:
            depsgraph = bpy.context.evaluated_depsgraph_get()
        evaluated = cam_obj.evaluated_get(depsgraph)
    data = evaluated.data
    if data.type not in ("PERSP", "ORTHO"):
        raise CamDodgeError(
            f"camera {cam_obj.name!r} is {data.type}: only perspective and orthographic "
            "cameras are supported"
        )
    render = scene.render
    return CameraModel(
        matrix_world=np.array(evaluated.matrix_world, dtype=np.float64),
        type=data.type,
        lens_mm=data.lens,
        ortho_scale=data.ortho_scale,
        sensor_width=data.sensor_width,
        sensor_height=data.sensor_height,
        sensor_fit=data.sensor_fit,
        shift_x=data.shift_x,
        shift_y=data.shift_y,
        resolution_x=render.resolution_x,
        resolution_y=render.resolution_y,
        pixel_aspect_x=render.pixel_aspect_x,
        pixel_aspect_y=render.pixel_aspect_y,
        clip_start=data.clip_start,
        clip_end=data.clip_end,
    )


def camera_models_for_frames(cam_obj, scene, frames):
    """List of CameraModel, one per frame in ``frames`` (ints), in that order.

    Sets each frame with ``scene.frame_set`` and restores the scene's frame (and subframe)
    afterwards, also when something fails. Note: in a scene with a rigid-body world, jumping
    frames does not simulate (only +1 steps do), but call this before a simulation pass or
    after a bake, not from inside a frame-change handler.
    """
    if cam_obj is None or getattr(cam_obj, "type", None) != "CAMERA":
        name = getattr(cam_obj, "name", cam_obj)
        raise CamDodgeError(f"{name!r} is not a camera object")
    frames = [int(f) for f in frames]
    models = []
    with kept_frame(scene):
        for frame in frames:
            scene.frame_set(frame)
            models.append(camera_model(cam_obj, scene))
    return models


def resolve_camera(scene, camera=None):
    """``camera``, or the scene's active camera, checked: a camera object in ``scene``."""
    import bpy

    camera = camera if camera is not None else scene.camera
    if camera is None:
        raise CamDodgeError("The scene has no camera: set Scene > Camera or pass camera=")
    if not isinstance(camera, bpy.types.Object) or camera.type != "CAMERA":
        kind = getattr(camera, "type", type(camera).__name__).lower()
        raise CamDodgeError(f"'{getattr(camera, 'name', camera)}' is a {kind}, not a camera")
    if camera.name not in scene.objects:
        raise CamDodgeError(f"Camera '{camera.name}' is not in scene '{scene.name}'")
    return camera


def camera_track(scene, camera, frames):
    """Camera positions (F,3), world matrices (F,4,4) and CameraModels at ``frames``.

    The world matrix is the evaluated one (parents, constraints, drivers included). The
    scene's frame is restored afterwards.
    """
    models = camera_models_for_frames(camera, scene, frames)
    matrices = np.array([m.matrix_world for m in models], dtype=float)
    return matrices[:, :3, 3].copy(), matrices, models


def camera_tracks(scene, cameras, frames):
    """[CameraModels at ``frames``] of each camera in ``cameras``.

    A camera moved by its own keys alone is read from its F-curves (``keyed_camera_track``);
    the others in one frame loop for all (a frame change evaluates the whole scene: 4-6 ms
    a frame beside 512 fragments, a third of a second over a shot)."""
    frames = [int(f) for f in frames]
    models = [keyed_camera_track(camera, scene, frames) for camera in cameras]
    stepped = [i for i, row in enumerate(models) if row is None]
    if stepped:
        for i in stepped:
            models[i] = []
        with kept_frame(scene):
            for frame in frames:
                scene.frame_set(frame)
                for i in stepped:
                    models[i].append(camera_model(cameras[i], scene))
    return models


# What a camera's own keys may animate for keyed_camera_track to read them: the transform
# (Blender's BKE_object_to_mat4) and the lens. A key on anything in _STEPPED_PATHS (or a
# parent, constraint, driver or NLA strip) leaves the reading to a frame change.
_TRANSFORM_PATHS = {
    "location", "rotation_euler", "rotation_quaternion", "rotation_axis_angle", "scale",
    "delta_location", "delta_rotation_euler", "delta_rotation_quaternion", "delta_scale",
}  # fmt: skip
_LENS_PATHS = {
    "lens", "ortho_scale", "sensor_width", "sensor_height", "shift_x", "shift_y",
    "clip_start", "clip_end",
}  # fmt: skip
_STEPPED_PATHS = {"angle", "angle_x", "angle_y", "sensor_fit", "type", "lens_unit"}


def _own_keys(id_data):
    """{(path, index): F-curve} of ``id_data``'s action, or None when something else may
    animate it too (drivers, NLA strips, a blended or partial action)."""
    anim = id_data.animation_data
    if anim is None:
        return {}
    if len(anim.drivers) or any(not t.mute for t in anim.nla_tracks):
        return None
    if anim.action is None:
        return {}
    if anim.action_influence != 1.0 or anim.action_blend_type != "REPLACE":
        return None
    fcurves = compat.fcurve_collection(id_data) or []
    return {(f.data_path, f.array_index): f for f in fcurves if not f.mute}


def _keyed_values(keys, path, current, frame):
    """``current`` (a property's value) with the keyed channels at ``frame``."""
    values = list(current) if hasattr(current, "__len__") else [current]
    for index in range(len(values)):
        fcurve = keys.get((path, index))
        if fcurve is not None:
            values[index] = fcurve.evaluate(frame)
    return values if hasattr(current, "__len__") else values[0]


def keyed_camera_track(camera, scene, frames):
    """[CameraModel] at ``frames`` from the camera's own F-curves, without a frame change,
    or None when anything but them moves the camera (a parent, constraints, drivers, NLA,
    keys on a property read only by a frame change). The render resolution and pixel
    aspect cannot be keyed: they are read as they are."""
    from mathutils import Euler, Matrix, Quaternion

    if camera.parent is not None or len(camera.constraints) or camera.type != "CAMERA":
        return None
    object_keys, lens_keys = _own_keys(camera), _own_keys(camera.data)
    if object_keys is None or lens_keys is None:
        return None
    if any(path not in _TRANSFORM_PATHS for path, _ in object_keys) or any(
        path in _STEPPED_PATHS for path, _ in lens_keys
    ):
        return None
    data = camera.data
    if data.type not in ("PERSP", "ORTHO"):
        return None  # camera_model's refusal, with its message, on the stepped path
    mode = camera.rotation_mode
    render = scene.render
    # The values as they are, once; the keyed channels replace them frame by frame.
    transform_now = {path: getattr(camera, path) for path in _TRANSFORM_PATHS}
    lens_now = {path: getattr(data, path) for path in _LENS_PATHS}
    models = []
    for frame in frames:
        value = {p: _keyed_values(object_keys, p, v, frame) for p, v in transform_now.items()}
        if mode == "QUATERNION":
            rotation = Quaternion(value["rotation_quaternion"]).normalized().to_matrix()
            delta = Quaternion(value["delta_rotation_quaternion"]).normalized().to_matrix()
        elif mode == "AXIS_ANGLE":
            angle, *axis = value["rotation_axis_angle"]
            rotation = Quaternion(axis, angle).to_matrix()
            delta = Matrix.Identity(3)  # Blender's delta axis-angle is not exposed: identity
        else:
            rotation = Euler(value["rotation_euler"], mode).to_matrix()
            delta = Euler(value["delta_rotation_euler"], mode).to_matrix()
        scale = np.multiply(value["scale"], value["delta_scale"])
        matrix = np.eye(4)
        matrix[:3, :3] = np.array(delta @ rotation) * scale[None, :]
        matrix[:3, 3] = np.add(value["location"], value["delta_location"])
        lens = {p: _keyed_values(lens_keys, p, v, frame) for p, v in lens_now.items()}
        models.append(
            CameraModel(
                matrix_world=matrix,
                type=data.type,
                lens_mm=lens["lens"],
                ortho_scale=lens["ortho_scale"],
                sensor_width=lens["sensor_width"],
                sensor_height=lens["sensor_height"],
                sensor_fit=data.sensor_fit,
                shift_x=lens["shift_x"],
                shift_y=lens["shift_y"],
                resolution_x=render.resolution_x,
                resolution_y=render.resolution_y,
                pixel_aspect_x=render.pixel_aspect_x,
                pixel_aspect_y=render.pixel_aspect_y,
                clip_start=lens["clip_start"],
                clip_end=lens["clip_end"],
            )
        )
    return models


def marker_cameras(scene):
    """[(frame, camera)] of the timeline markers bound to a camera that Blender switches to
    (a camera hidden from the render is skipped, as Blender does), in the markers' order."""
    return [
        (m.frame, m.camera)
        for m in scene.timeline_markers
        if m.camera is not None and not m.camera.hide_render
    ]


def shot_cameras(scene, frames, camera=None):
    """(cameras, active (F,) index into them at each of ``frames``): the cameras the shot
    follows. ``camera`` given: that one alone, all along (markers are not followed). Else
    the cameras of the timeline markers, switched as Blender switches them (``core.cuts``),
    or the scene's camera when no marker is bound to one."""
    markers = marker_cameras(scene) if camera is None else []
    if not markers:
        return [resolve_camera(scene, camera)], np.zeros(len(frames), dtype=int)
    cameras = []
    for _, cam in markers:
        if cam not in cameras:
            cameras.append(resolve_camera(scene, cam))
            if cam.data.type not in ("PERSP", "ORTHO"):  # refused before anything is baked
                raise CamDodgeError(
                    f"camera {cam.name!r} of a timeline marker is {cam.data.type}: only "
                    "perspective and orthographic cameras are supported (unbind it, or pass "
                    "camera=)"
                )
    active = cuts.active_cameras(
        [f for f, _ in markers], [cameras.index(c) for _, c in markers], frames
    )
    used = sorted(set(active.tolist()))  # only the cameras active some time in the shot
    return [cameras[i] for i in used], np.searchsorted(used, active)


def active_camera_at(scene, frame):
    """The camera Blender shows at ``frame``: the markers' (``shot_cameras``), else the
    scene's camera. For frame-change handlers (no frame is set)."""
    cameras, active = shot_cameras(scene, [frame])
    return cameras[int(active[0])]


def current_camera_model(camera, scene):
    """The camera as the scene shows it now, without asking for a depsgraph evaluation.

    For frame-change handlers: in ``frame_change_pre`` the original object still holds the
    previous frame's evaluated transform (or where a user just moved it), the same moment
    the fragments show. Evaluating the depsgraph from inside a handler would step the world.
    """
    return camera_model(camera, scene, evaluate=False)


def measured_camera_speed(cam_positions, fps, active=None):
    """The camera's top speed over the track in m/s (0 for a still camera). Camera cuts:
    ``cam_positions`` (K,F,3) and ``active`` (F,), the speed of each while active (a cut's
    jump is no speed, ``core.cuts.segment_speed``)."""
    if active is not None:
        return cuts.segment_speed(cam_positions, active, fps)
    if len(cam_positions) < 2:
        return 0.0
    return camera_speeds(cam_positions, fps)[1]
