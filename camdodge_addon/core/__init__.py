"""bpy-free numeric core: prediction, steering and metrics over all fragments at once."""
