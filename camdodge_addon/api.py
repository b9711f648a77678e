"""The CamDodge Python API: everything the panel does, as plain functions.

    import bpy
    from camdodge_addon import api as cd  # installed: from bl_ext.user_default.camdodge import api

    fragments = cd.fracture(bpy.context.object, method="VORONOI", count=512, seed=1)
    cd.explode(fragments, speed=6.0)
    cd.bake(bpy.context.scene)
    result = cd.dodge(bpy.context.scene, mode="CONE", k=3.0)   # DodgeResult
    metrics = cd.evaluate(bpy.context.scene)                     # dict, as metrics.json
    cd.render(bpy.context.scene, "/tmp/frames", every=6)
    cd.clear_dodge(bpy.context.scene)                            # back to the plain bake
    cd.export(bpy.context.scene, "/tmp/shot.abc")                # or .usd/.usdc/.usda
    cd.bake_to_keyframes(bpy.context.scene)                      # plays without the world

Or all steps at once with the scene's settings: ``cd.make_camera_safe(obj)``.

Every function raises ``CamDodgeError`` (a ``ValueError``) with a message meant for people on
bad input, and then leaves the scene as it was. The operators call these functions and
nothing else, so a script does exactly what the panel does.
"""

from .blender.world import bake, free_bake, read_transforms
from .errors import CamDodgeError
from .settings import DodgeOptions, ExplosionOptions, FractureOptions
from .stages.baselines import add_repel_field, add_wall, remove_baselines
from .stages.dodge import DodgeResult, clear_dodge, dodge
from .stages.evaluate import evaluate
from .stages.explode import explode
from .stages.fracture import fracture, restore_source
from .stages.handoff import bake_to_keyframes, export
from .stages.live import start_live, stop_live
from .stages.pipeline import apply_settings, make_camera_safe, panel_settings
from .stages.render import render

__all__ = [
    "CamDodgeError",
    # the workflow, in order
    "fracture",
    "restore_source",
    "explode",
    "bake",
    "free_bake",
    "dodge",
    "clear_dodge",
    "start_live",
    "stop_live",
    "evaluate",
    "render",
    "export",
    "bake_to_keyframes",
    "make_camera_safe",
    "apply_settings",
    "panel_settings",
    # reading results and settings
    "read_transforms",
    "DodgeResult",
    "FractureOptions",
    "ExplosionOptions",
    "DodgeOptions",
    # the baselines the evaluation compares with
    "add_wall",
    "add_repel_field",
    "remove_baselines",
]
