"""The panel's settings (``Scene.camdodge``) and per-object roles (``Object.camdodge``).

The settings groups are generated from ``settings/``: each panel field of
FractureOptions, ExplosionOptions and DodgeOptions becomes a property with its label,
description, default, limits, enum items and unit, so a setting is written once. Groups by
workflow step: ``scene.camdodge.fracture``, ``.explosion``, ``.dodge`` and ``.results``.
"""

import bpy
from bpy.props import (
    BoolProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    IntVectorProperty,
    PointerProperty,
    StringProperty,
)

from .. import tags
from ..core.overlay import STATES
from ..settings import DodgeOptions, ExplosionOptions, FractureOptions

_LIMITS = ("min", "max", "soft_max", "unit", "subtype", "size")


def _property(field):
    """A bpy property for one settings field (type from its default)."""
    meta = field.metadata
    common = {"name": meta["label"], "description": meta["description"]}
    limits = {key: meta[key] for key in _LIMITS if key in meta}
    default = field.default
    if "items" in meta:
        return EnumProperty(items=meta["items"], default=default, **common)
    if isinstance(default, bool):
        return BoolProperty(default=default, **common)
    if isinstance(default, int):
        return IntProperty(default=default, **{**common, **limits})
    if isinstance(default, tuple):
        return FloatVectorProperty(default=default, **{**common, **limits})
    return FloatProperty(default=default, **{**common, **limits})


def _group(name, options, extra=None):
    annotations = {f.name: _property(f) for f in options.fields(panel_only=True)}
    annotations.update(extra or {})
    return type(name, (bpy.types.PropertyGroup,), {"__annotations__": annotations})


CAMDODGE_PG_fracture = _group("CAMDODGE_PG_fracture", FractureOptions)
CAMDODGE_PG_explosion = _group("CAMDODGE_PG_explosion", ExplosionOptions)
CAMDODGE_PG_dodge = _group(
    "CAMDODGE_PG_dodge",
    DodgeOptions,
    {  # session state kept with the file, not a setting
        "live": BoolProperty(
            name="Live",
            description="Steer while the timeline plays (unbaked cache); the camera may be moved",
            default=False,
        )
    },
)


class CAMDODGE_PG_results(bpy.types.PropertyGroup):
    valid: BoolProperty(default=False)
    fragments: IntProperty(name="Fragments")
    candidates_start: IntProperty(name="Candidates at Start")
    candidates_end: IntProperty(name="Candidates at End")
    hits_before: IntProperty(name="Hits Before")
    hits_after: IntProperty(name="Hits After")
    clip_before: IntProperty(name="Clip Intrusions Before")
    clip_after: IntProperty(name="Clip Intrusions After")
    touched: IntProperty(name="Fragments Pushed")
    unavoided: IntProperty(name="Could Not Avoid")
    unavoided_why: StringProperty(name="Why", description="What could not be avoided, and why")
    effort_dv: FloatProperty(name="Added Velocity", unit="VELOCITY")
    rebake_max_deviation_m: FloatProperty(name="Re-simulation Deviation", unit="LENGTH")
    cameras: IntProperty(name="Cameras Followed", default=1)
    cuts: IntProperty(name="Camera Cuts Followed")
    exits: IntVectorProperty(name="Exits", size=4, description="Steered fragments leaving "
                             "through the right, left, top and bottom frame edges")  # fmt: skip
    warnings: StringProperty(name="Warnings", description="The last dodge's warnings, a line each")


class CAMDODGE_PG_scene(bpy.types.PropertyGroup):
    fracture: PointerProperty(type=CAMDODGE_PG_fracture)
    explosion: PointerProperty(type=CAMDODGE_PG_explosion)
    dodge: PointerProperty(type=CAMDODGE_PG_dodge)
    results: PointerProperty(type=CAMDODGE_PG_results)


class CAMDODGE_PG_object(bpy.types.PropertyGroup):
    role: EnumProperty(name="Role", items=tags.ROLES, default="NONE")
    source: PointerProperty(name="Source", type=bpy.types.Object)
    fragment_index: IntProperty(name="Fragment Index", default=-1)
    volume: FloatProperty(name="Volume", default=0.0)
    # What the last dodge did to it (stages/marks.py): the overlay and Select Fragments
    dodge_state: EnumProperty(
        name="Dodge",
        items=[(state, state.title(), "") for state in STATES],
        default="NONE",
    )
    push_start: IntProperty(name="Push Starts", default=-1, description="Frame (-1: none)")
    push_end: IntProperty(name="Push Ends", default=-1, description="Frame (-1: none)")


classes = (
    CAMDODGE_PG_fracture,
    CAMDODGE_PG_explosion,
    CAMDODGE_PG_dodge,
    CAMDODGE_PG_results,
    CAMDODGE_PG_scene,
    CAMDODGE_PG_object,
)

_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register():
    _register_classes()
    bpy.types.Scene.camdodge = PointerProperty(type=CAMDODGE_PG_scene)
    bpy.types.Object.camdodge = PointerProperty(type=CAMDODGE_PG_object)


def unregister():
    del bpy.types.Object.camdodge
    del bpy.types.Scene.camdodge
    _unregister_classes()
