"""The CamDodge Python API: everything the panel does, as plain functions.

    import camdodge_addon.api as cd          # or: from bl_ext.user_default.camdodge import api
    fragments = cd.fracture(bpy.context.object, method="VORONOI", count=512, seed=1)
    cd.explode(fragments, speed=6.0)
    cd.bake(bpy.context.scene)
    result = cd.dodge(bpy.context.scene)

Every function raises ``CamDodgeError`` (a ``ValueError``) with a message meant for people on
bad input, and then leaves the scene as it was.
"""

from .baselines import add_repel_field, add_wall, remove_baselines
from .errors import CamDodgeError
from .explosion import bake, explode, free_bake, read_transforms
from .fracture import fracture, restore_source
from .render import render

__all__ = ["CamDodgeError", "explode", "bake", "free_bake", "read_transforms"]
__all__ += ["add_wall", "add_repel_field", "remove_baselines", "render"]
__all__ += ["fracture", "restore_source"]
