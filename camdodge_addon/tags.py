"""Every custom-property key and role CamDodge writes on the artist's data, in one place.

Keys are stored in the .blend, so renaming one breaks files made before: add, never rename.
bpy-free: the helpers take any object that behaves like an ID with custom properties.
"""

# Object.camdodge.role (ui/properties.py): what an object is to CamDodge.
ROLES = (
    ("NONE", "None", ""),
    ("SOURCE", "Source", "An object that was fractured (hidden, kept)"),
    ("FRAGMENT", "Fragment", "A fragment made by CamDodge"),
    ("HELPER", "Helper", "Ground, anchor or actuator made by CamDodge"),
)

# Fragments (fracture, explode).
MASS = "camdodge_mass"  # kg: volume x density, read by explode
REST_LOCATION = "camdodge_rest_location"  # the pose before the blast (explode)
REST_ROTATION = "camdodge_rest_rotation"  # its quaternion, w first
FRAGMENTS_OF = "camdodge_fragments_of"  # on a fragment collection: its source object
# On a source that was a rigid body: the world's collection it left while fractured.
LEFT_SIMULATION = "camdodge_left_simulation"
# On a source: its (hide_viewport, hide_render, hidden) before the fracture hid it.
SOURCE_VISIBILITY = "camdodge_source_visibility"

# Helpers CamDodge made: HELPER names the job.
HELPER = "camdodge_helper"
GROUND = "GROUND"
BLAST_FIELD = "BLAST_FIELD"

# Motors (blender/motors.py).
ACTUATOR = "camdodge_actuator"  # "anchor", "motor" or "field"
ANCHOR = "anchor"
MOTOR = "motor"
MOTOR_FRAGMENT = "camdodge_fragment"  # the fragment's name when the motor was made
MOTOR_AXIS = "camdodge_axis"  # index of the motor's axis: the order survives renames
MOTOR_DIRECTION = "camdodge_direction"  # world direction it pushes along
# Force-field actuators (blender/fields.py): ACTUATOR = FIELD, MOTOR_FRAGMENT names the
# fragment; their collection carries ACTUATOR = FIELDS_COLLECTION.
FIELD = "field"
FIELDS_COLLECTION = "fields"

# On a scene whose camera-safe shot was turned into keyframes (stages/handoff.py).
KEYFRAMED = "camdodge_keyframed"

# On live mode's reading collection (stages/live.py): the session_uid of its scene.
READING_POOL = "camdodge_reading_pool"

# On the scene while it is dodged: where the dodge took its danger set ("PLAIN" or
# "LAUNCH"), so that dodging again (AUTO) takes it from the same place.
DANGER_SOURCE = "camdodge_danger_source"

# Baselines of the comparison (stages/compare.py): "wall" or "repel".
BASELINE = "camdodge_baseline"


def helper_kind(obj):
    """The job of a helper CamDodge made (GROUND, BLAST_FIELD, BASELINE_...), or None."""
    return obj.get(HELPER)


def find_helper(objects, kind):
    """The first object of ``objects`` that is the helper ``kind``, or None."""
    return next((obj for obj in objects if obj.get(HELPER) == kind), None)


def is_actuator(obj):
    return obj.get(ACTUATOR) is not None
