"""What the last dodge did to each fragment, kept on the fragment (``Object.camdodge``):
threatened, steered (with the frames its push starts and ends) or unavoided. The viewport
overlay draws it, Select Fragments selects by it, and both survive saving the file.
"""

import bpy
import numpy as np

from ..blender import world
from ..blender.bodies import shot_fragments
from ..blender.camera import camera_model
from ..core import overlay
from ..errors import CamDodgeError

#: Select Fragments' choices (also the operator's enum items).
SELECTIONS = (
    ("THREATENED", "Threatened", "Fragments that flew at the camera (steered or not)"),
    ("STEERED", "Steered", "Fragments the dodge pushed"),
    ("UNAVOIDED", "Unavoided", "Fragments that still hit the camera or cross the near clip"),
)

_generation = [0]  # bumped at every change of the marks: the overlay's cache checks it


def store(fragments, candidates, pushes, failed):
    """Mark each fragment: ``candidates`` (N,) ever a collision candidate, ``pushes``
    {frame: (N, 3) acceleration}, ``failed`` (N,) still hit or cut open after the dodge."""
    frames = sorted(pushes)
    stacked = np.stack([pushes[f] for f in frames]) if frames else np.zeros((0, len(fragments), 3))
    first, last = overlay.push_windows(stacked, frames) if frames else (
        np.full(len(fragments), -1), np.full(len(fragments), -1)
    )  # fmt: skip
    states = overlay.fragment_states(candidates, first >= 0, failed)
    for obj, state, start, end in zip(fragments, states, first, last, strict=True):
        marks = obj.camdodge
        marks.dodge_state, marks.push_start, marks.push_end = state, int(start), int(end)
    _generation[0] += 1


def clear(scene):
    """No marks on the scene's fragments (Clear Dodge)."""
    for obj in scene.objects:
        if obj.camdodge.dodge_state != "NONE":
            obj.camdodge.dodge_state = "NONE"
            obj.camdodge.push_start = obj.camdodge.push_end = -1
    _generation[0] += 1


def generation():
    return _generation[0]


def marked(scene, which):
    """The scene's fragments marked ``which`` (THREATENED includes the steered and the
    unavoided: they were threatened too)."""
    wanted = {"THREATENED": {"THREATENED", "STEERED", "UNAVOIDED"}}.get(which, {which})
    if which not in {item[0] for item in SELECTIONS}:
        choices = ", ".join(item[0] for item in SELECTIONS)
        raise CamDodgeError(f"Unknown selection '{which}': use one of {choices}")
    return [o for o in scene.objects if o.camdodge.dodge_state in wanted]


def select_fragments(scene=None, which="UNAVOIDED", view_layer=None):
    """Select exactly the fragments marked ``which`` (the first one active), so the artist
    can isolate them with Blender's own tools; returns them. CamDodgeError when the scene
    was not dodged or none is so marked (the selection then stays as it was)."""
    scene = scene or bpy.context.scene
    view_layer = view_layer or bpy.context.view_layer
    if not scene.camdodge.results.valid:
        raise CamDodgeError("Dodge the shot first: nothing is marked yet")
    chosen = marked(scene, which)
    if not chosen:
        raise CamDodgeError(f"No {which.lower()} fragments in the last dodge")
    for obj in view_layer.objects:
        obj.select_set(False)
    visible = [o for o in chosen if o.name in view_layer.objects]
    for obj in visible:
        obj.select_set(True)
    view_layer.objects.active = visible[0] if visible else None
    return chosen


class ShotOverlay:
    """The overlay's geometry for a dodged, baked scene: the shot read back once (every
    fragment and the camera over the scene's frames), then any frame's geometry at once."""

    def __init__(self, scene):
        if scene.camera is None:
            raise CamDodgeError("The scene has no active camera")
        if scene.rigidbody_world is None or not scene.rigidbody_world.point_cache.is_baked:
            raise CamDodgeError("Bake or dodge the shot first: the overlay draws the baked shot")
        self.scene = scene
        self.fragments = shot_fragments(scene)
        if not self.fragments:
            raise CamDodgeError("The rigid body world has no active bodies")
        self.frames = np.arange(scene.frame_start, scene.frame_end + 1)
        positions, _ = world.read_transforms([*self.fragments, scene.camera], self.frames, scene)
        self.positions, self.camera_positions = positions[:, :-1], positions[:, -1]
        marks = [o.camdodge for o in self.fragments]
        self.states = np.array([m.dodge_state for m in marks], dtype=object)
        self.push_start = np.array([m.push_start for m in marks])
        self.push_end = np.array([m.push_end for m in marks])
        self.generation = generation()

    def at(self, frame):
        """OverlayGeometry at ``frame`` (clamped to the shot)."""
        index = int(np.clip(frame - self.frames[0], 0, len(self.frames) - 1))
        camera = camera_model(self.scene.camera, self.scene, evaluate=False)
        return overlay.overlay_geometry(
            index, self.frames, self.positions, self.camera_positions,
            self.scene.camdodge.dodge.safety_radius, self.states, self.push_start,
            self.push_end, camera=camera,
        )  # fmt: skip
