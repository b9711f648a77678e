"""Every setting of the three stages, written once: defaults, enums, limits and checks.

One module per stage (``fracture``, ``explosion``, ``dodge``) over ``base``; everything is
named here too.

bpy-free. One dataclass per stage (``FractureOptions``, ``ExplosionOptions``,
``DodgeOptions``); each field's metadata holds what the panel shows (label, description,
limits, enum items, unit). The panel's property groups are generated from these fields
(``ui/properties.py``), the API functions take the same names as keyword arguments, and
the CLI, the shot files and the batch files read and write them by name:

    options = DodgeOptions.from_values({"k": 4.0})         # checked; unknown keys refused
    options = DodgeOptions.from_group(scene.camdodge.dodge)  # what the panel holds
    options.write_group(scene.camdodge.dodge)               # back into the panel

A field whose metadata says ``panel=False`` is an API-only knob (not in the panel).
"""

from .base import MAX_FRAGMENTS, _Options, enum_ids, setting  # noqa: F401
from .dodge import (  # noqa: F401
    ACTUATE,
    ACTUATORS,
    CAP_MODES,
    CAP_POLICIES,
    DANGER_SOURCES,
    ESCAPE_RULES,
    LIVE_DEFAULT_CAMERA_SPEED,
    PREDICTION_MODES,
    DodgeOptions,
)
from .explosion import COLLISION_SHAPES, LAUNCH_METHODS, ExplosionOptions  # noqa: F401
from .fracture import FRACTURE_METHODS, FractureOptions, grid_size  # noqa: F401

STAGES = {"fracture": FractureOptions, "explosion": ExplosionOptions, "dodge": DodgeOptions}
