"""Operators of the shot step (filled in by that step's work)."""

import bpy

classes = ()

register, unregister = bpy.utils.register_classes_factory(classes)
