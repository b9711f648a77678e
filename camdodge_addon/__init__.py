# SPDX-License-Identifier: GPL-3.0-or-later
"""CamDodge: rigid-body explosions whose fragments swerve around the camera.

Importing this package does not import ``bpy``: the numeric core in ``core/`` runs and is
tested without Blender. Blender-facing modules are imported by ``register()``, in the order
below, and unregistered in reverse.
"""

import importlib

# Registration order matters: properties before the operators and panels that use them.
_MODULE_NAMES = (
    "ui.properties",
    "ui.handlers",
    "ui.operators.fracture",
    "ui.operators.explosion",
    "ui.operators.dodge",
    "ui.operators.shot",
    "ui.operators.handoff",
    "ui.operators.inspect",
    "ui.overlay",
    "ui.presets",
    "ui.panels",
)

_registered_modules = []


def _modules():
    return [importlib.import_module(f".{name}", __name__) for name in _MODULE_NAMES]


def register():
    try:
        for module in _modules():
            module.register()
            _registered_modules.append(module)
    except Exception:
        unregister()  # leave nothing half-registered, then let the error show
        raise


def unregister():
    while _registered_modules:
        _registered_modules.pop().unregister()
