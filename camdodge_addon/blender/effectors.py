"""The force fields that act on a shot's rigid bodies, read for the prediction (core.effectors).

Every field the rigid body world feels: the objects of its effector collection when it has
one, else every field of the view layer (Blender's rule). CamDodge's own pushes (the FIELDS
actuator) are left out: the controller knows them already. Explode's field launch stays in:
it is the shot's own blast.
"""

import numpy as np

from .. import tags
from ..core.effectors import FieldTrack, supported
from . import compat

_WEIGHTS = {"FORCE": "force", "WIND": "wind"}


def world_fields(scene):
    """The field objects acting on ``scene``'s rigid body world (CamDodge's pushes left out):
    those of its effector collection, else those of the view layer (a collection excluded
    from it does not act)."""
    import bpy

    world = scene.rigidbody_world
    collection = None if world is None else world.effector_weights.collection
    if collection is not None:
        pool = collection.all_objects
    else:
        layer = bpy.context.view_layer if bpy.context.scene == scene else scene.view_layers[0]
        pool = layer.objects
    return [
        obj for obj in pool
        if obj.field is not None and obj.field.type != "NONE" and not obj.hide_viewport
        and obj.field.apply_to_location and not tags.is_actuator(obj)
    ]  # fmt: skip


def _strengths(obj, frames):
    """(F,) the field's strength at ``frames``: its F-curve where it is animated."""
    curves = compat.fcurve_collection(obj)
    curve = None if curves is None else curves.find("field.strength")
    if curve is None:
        return np.full(len(frames), float(obj.field.strength))
    return np.array([curve.evaluate(float(frame)) for frame in frames])


def field_tracks(scene, first, last):
    """(tracks, unpredicted): the FieldTrack of each field acting on the world over the
    frames ``first``..``last``, and [(name, why)] of the fields that push in that time but
    that the prediction does not follow (core.effectors.supported)."""
    frames = np.arange(int(first), int(last) + 1)
    weights = scene.rigidbody_world.effector_weights
    tracks, unpredicted = [], []
    for obj in world_fields(scene):
        field = obj.field
        weight = weights.all * getattr(weights, _WEIGHTS.get(field.type, ""), 1.0)
        strengths = _strengths(obj, frames) * weight
        if not strengths.any() and not (field.flow and weight):
            continue  # never pushes in the shot
        why = supported(field.type, field.shape, field.falloff_type, field.use_gravity_falloff)
        if why is not None:
            unpredicted.append((obj.name, why))
            continue
        matrix = np.array(obj.matrix_world, dtype=np.float64)
        axis = matrix[:3, 2] / max(float(np.linalg.norm(matrix[:3, 2])), 1e-12)
        tracks.append(
            FieldTrack(
                kind=field.type,
                origin=matrix[:3, 3],
                axis=axis,
                first_frame=int(first),
                strengths=strengths,
                shape=field.shape,
                power=float(field.falloff_power),
                min_distance=float(field.distance_min) if field.use_min_distance else None,
                max_distance=float(field.distance_max) if field.use_max_distance else None,
                z_direction=field.z_direction,
                flow=float(field.flow) * weight,
            )  # fmt: skip
        )
    return tracks, unpredicted


def unpredicted_warning(unpredicted):
    """One line for the artist about fields the prediction does not follow, or None."""
    if not unpredicted:
        return None
    named = ", ".join(f"'{name}' ({why})" for name, why in unpredicted[:3])
    more = f" and {len(unpredicted) - 3} more" if len(unpredicted) > 3 else ""
    return (
        f"Force field {named}{more} is not predicted (CamDodge follows force fields of shape "
        "Point and wind fields with sphere falloff): debris it throws at the camera may be "
        "steered late"
    )
