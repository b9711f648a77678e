"""Differences between the Blender versions we support (4.2 LTS, 4.5 LTS, 5.x), in one place.

Blender 4.4 introduced layered ("slotted") actions and 5.0 removed ``Action.fcurves``:
F-curves now live in a channelbag of the action's layer/strip for one slot. Everything
that reads or writes keys goes through these helpers.
"""

import bpy
import numpy as np

LAYERED_ACTIONS = bpy.app.version >= (4, 4, 0)
ENSURE_FOR_DATABLOCK = "fcurve_ensure_for_datablock" in bpy.types.Action.bl_rna.functions


def ensure_action(id_data, name=None):
    """Return ``id_data``'s action, creating and assigning one (and its slot) when missing."""
    anim = id_data.animation_data or id_data.animation_data_create()
    action = anim.action
    if action is None:
        action = bpy.data.actions.new(name or f"{id_data.name}Action")
        anim.action = action
    if LAYERED_ACTIONS and anim.action_slot is None:
        slot = action.slots.new(id_type=id_data.id_type, name=id_data.name)
        anim.action_slot = slot
    return action


def fcurve_collection(id_data, create=False):
    """The F-curve collection that animates ``id_data`` (None when it has none)."""
    anim = id_data.animation_data
    if anim is None or anim.action is None:
        if not create:
            return None
        ensure_action(id_data)
        anim = id_data.animation_data
    action = anim.action
    if not LAYERED_ACTIONS:
        return action.fcurves
    from bpy_extras import anim_utils

    if anim.action_slot is None:
        if not create:
            return None
        ensure_action(id_data)
    if create:
        return _ensure_channelbag(action, anim.action_slot).fcurves
    bag = anim_utils.action_get_channelbag_for_slot(action, anim.action_slot)
    return None if bag is None else bag.fcurves


def _ensure_channelbag(action, slot):
    """The slot's channelbag in the action's first layer and strip, made when missing.

    5.0 has ``anim_utils.action_ensure_channelbag_for_slot``; 4.4 and 4.5 have the layered
    API without that helper, so the layer, strip and channelbag are made directly.
    """
    from bpy_extras import anim_utils

    ensure = getattr(anim_utils, "action_ensure_channelbag_for_slot", None)
    if ensure is not None:
        return ensure(action, slot)
    layer = action.layers[0] if len(action.layers) else action.layers.new("Layer")
    strip = layer.strips[0] if len(layer.strips) else layer.strips.new(type="KEYFRAME")
    return strip.channelbag(slot, ensure=True)


def find_fcurve(id_data, data_path, index=0):
    fcurves = fcurve_collection(id_data)
    return None if fcurves is None else fcurves.find(data_path, index=index)


def ensure_fcurve(id_data, data_path, index=0):
    """The F-curve for ``data_path[index]`` on ``id_data``, created when missing."""
    if ENSURE_FOR_DATABLOCK:
        # Blender makes the slot, layer, strip and channelbag as needed: about 10x faster
        # than making the slot here (slots.new cost 0.4 ms each beside 4,096 fragments).
        anim = id_data.animation_data or id_data.animation_data_create()
        if anim.action is None:
            anim.action = bpy.data.actions.new(f"{id_data.name}Action")
        return anim.action.fcurve_ensure_for_datablock(id_data, data_path, index=index)
    fcurves = fcurve_collection(id_data, create=True)
    fcurve = fcurves.find(data_path, index=index)
    if fcurve is None:
        fcurve = fcurves.new(data_path, index=index)
    return fcurve


def remove_fcurve(id_data, data_path, index=0):
    """Remove the F-curve for ``data_path[index]``; True when one was removed."""
    fcurves = fcurve_collection(id_data)
    if fcurves is None:
        return False
    fcurve = fcurves.find(data_path, index=index)
    if fcurve is None:
        return False
    fcurves.remove(fcurve)
    return True


_INTERPOLATION_IDS = {}


def set_keys(fcurve, frames, values, interpolation="LINEAR"):
    """Replace all keys of ``fcurve`` by (frames, values) in bulk (no keyframe_insert loop).

    Plain lists, not numpy buffers: every caller sets a few keys (Explode 28,672 two-key
    F-curves at 4,096 fragments), where numpy's set-up cost more than the copy."""
    interp_id = _INTERPOLATION_IDS.get(interpolation)
    if interp_id is None:  # an RNA lookup: a third of a two-key call's cost, so once each
        enum = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items
        interp_id = _INTERPOLATION_IDS[interpolation] = enum[interpolation].value
    count = len(frames)
    if count != len(values):
        raise ValueError("set_keys: frames and values must have the same length")
    co = [0.0] * (2 * count)
    co[0::2] = [float(f) for f in frames]
    co[1::2] = [float(v) for v in values]
    points = fcurve.keyframe_points
    if len(points):
        points.clear()
    points.add(count)
    points.foreach_set("co", co)
    points.foreach_set("interpolation", [interp_id] * count)
    fcurve.update()


def step_curve(fcurve, frames):
    """Values of a CONSTANT-interpolated F-curve at ``frames``, from its keys in bulk."""
    if fcurve is None or not len(fcurve.keyframe_points):
        return np.zeros(len(frames))
    co = np.empty(2 * len(fcurve.keyframe_points), dtype=np.float32)
    fcurve.keyframe_points.foreach_get("co", co)
    key_frames, key_values = co[0::2].astype(float), co[1::2].astype(float)
    order = np.argsort(key_frames, kind="stable")
    key_frames, key_values = key_frames[order], key_values[order]
    index = np.searchsorted(key_frames, frames, side="right") - 1
    return key_values[np.clip(index, 0, None)]


def use_material_nodes(material):
    """Give ``material`` a node tree: a switch before 5.0, always on (and deprecated) after."""
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True
