"""Shot settings (``Scene.camdodge``) and per-object roles (``Object.camdodge``).

Settings are grouped by workflow step: ``scene.camdodge.fracture``, ``.explosion``,
``.dodge`` and ``.results``. The API functions take the same names as keyword arguments;
the operators fill those from here.
"""

import bpy
from bpy.props import (
    BoolProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
)

# Upper bound on fragments per fracture; documented in the README.
MAX_FRAGMENTS = 20000


class CAMDODGE_PG_fracture(bpy.types.PropertyGroup):
    method: EnumProperty(
        name="Method",
        items=(
            ("VORONOI", "Voronoi", "Cells around random seed points"),
            ("GRID", "Grid", "n x n x n boxes clipped to the mesh (the paper's set-up)"),
        ),
        default="VORONOI",
    )
    count: IntProperty(
        name="Fragments",
        description="Number of Voronoi cells, or total boxes for Grid (rounded to n^3)",
        default=125,
        min=2,
        max=MAX_FRAGMENTS,
        soft_max=4096,
    )
    seed: IntProperty(name="Seed", description="Same seed, same fragments", default=0, min=0)
    cluster: FloatProperty(
        name="Cluster",
        description="Pull seed points toward the blast centre: smaller pieces near the blast",
        default=0.0,
        min=0.0,
        max=1.0,
        subtype="FACTOR",
    )
    noise: FloatProperty(
        name="Noise",
        description="Jitter of seed points (grid) or of cell walls, as a share of cell size",
        default=0.0,
        min=0.0,
        max=1.0,
        subtype="FACTOR",
    )
    density: FloatProperty(
        name="Density",
        description="Mass per volume in kg/m^3; each fragment gets volume x density",
        default=1000.0,
        min=1e-6,
        soft_max=10000.0,
        unit="NONE",
    )


class CAMDODGE_PG_explosion(bpy.types.PropertyGroup):
    use_cursor_center: BoolProperty(
        name="Centre at 3D Cursor",
        description="Blast from the 3D cursor instead of the source object's centre",
        default=False,
    )
    speed: FloatProperty(
        name="Speed",
        description="Launch speed in m/s at the reference distance from the blast centre",
        default=6.0,
        min=0.0,
        soft_max=100.0,
        unit="VELOCITY",
    )
    falloff: FloatProperty(
        name="Falloff",
        description="0: speed grows with distance (self-similar burst); 1: speed falls off",
        default=0.0,
        min=0.0,
        max=1.0,
        subtype="FACTOR",
    )
    randomness: FloatProperty(
        name="Randomness",
        description="Random share added to each launch velocity",
        default=0.05,
        min=0.0,
        max=1.0,
        subtype="FACTOR",
    )
    up_bias: FloatProperty(
        name="Upward Bias",
        description="Extra upward velocity as a share of the speed",
        default=0.2,
        min=-1.0,
        max=2.0,
    )
    spin: FloatProperty(
        name="Spin",
        description="Random angular speed in rad/s",
        default=4.0,
        min=0.0,
        soft_max=50.0,
    )
    start_frame: IntProperty(name="Blast Frame", description="Frame of the blast", default=1)
    method: EnumProperty(
        name="Launch",
        items=(
            ("HANDOFF", "Exact Velocity", "Animated-to-dynamic hand-off: exact, mass-independent"),
            ("FIELD", "Force Field", "A classic one-frame force-field impulse"),
        ),
        default="HANDOFF",
    )
    collision_shape: EnumProperty(
        name="Shape",
        items=(("CONVEX_HULL", "Convex Hull", ""), ("BOX", "Box", "")),
        default="CONVEX_HULL",
    )
    add_ground: BoolProperty(
        name="Ground Plane",
        description="Add a passive ground plane (otherwise your own passive objects are used)",
        default=True,
    )
    ground_z: FloatProperty(
        name="Ground Height",
        description="Height of the ground, used by the prediction",
        default=0.0,
        unit="LENGTH",
    )
    substeps: IntProperty(name="Substeps", default=10, min=1, max=100)
    iterations: IntProperty(name="Solver Iterations", default=10, min=1, max=1000)


class CAMDODGE_PG_dodge(bpy.types.PropertyGroup):
    k: FloatProperty(
        name="Strength k",
        description="Push = k / time-to-impact (acceleration in m/s^2 when scaled by mass)",
        default=3.0,
        min=0.0,
        soft_max=50.0,
    )
    camera_speed: FloatProperty(
        name="Camera Speed",
        description="Top camera speed in m/s assumed by the prediction (0: measure the shot)",
        default=0.0,
        min=0.0,
        soft_max=50.0,
        unit="VELOCITY",
    )
    safety_radius: FloatProperty(
        name="Safety Radius",
        description="Camera body + near clip + margin, in metres",
        default=0.35,
        min=0.0,
        soft_max=5.0,
        unit="LENGTH",
    )
    mode: EnumProperty(
        name="Prediction",
        items=(
            ("CONE", "Reach Cone", "The camera needs time to travel: fewer false alarms"),
            ("SPHERE", "Reach Sphere", "The paper's region: anywhere the camera could get to"),
            ("PATH", "Camera Path", "The camera's own animation plus a growing margin"),
        ),
        default="CONE",
    )
    paper_bookkeeping: BoolProperty(
        name="Frozen Candidates",
        description="The paper's option: after the first step re-test only earlier candidates",
        default=False,
    )
    cap: FloatProperty(name="Cap", description="Largest push", default=60.0, min=0.0)
    cap_mode: EnumProperty(
        name="Cap Mode",
        items=(
            ("ACCELERATION", "Acceleration", "Cap in m/s^2"),
            ("FORCE", "Force", "Cap in newtons"),
        ),
        default="ACCELERATION",
    )
    scale_by_mass: BoolProperty(
        name="Scale by Mass",
        description="Push = mass x k / tau, so heavy and light fragments swerve alike",
        default=True,
    )
    use_impact_point: BoolProperty(
        name="Edge from Impact Point",
        description="Pick the frame edge from the predicted impact point, not the current one",
        default=False,
    )
    edge_weights: FloatVectorProperty(
        name="Edge Weights",
        description="Bias toward right, left, top, bottom edges (0 disables an edge)",
        size=4,
        default=(1.0, 1.0, 1.0, 1.0),
        min=0.0,
        soft_max=4.0,
    )
    live: BoolProperty(
        name="Live",
        description="Steer while the timeline plays (unbaked cache); the camera may be moved",
        default=False,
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
    effort_dv: FloatProperty(name="Added Velocity", unit="VELOCITY")
    rebake_max_deviation_m: FloatProperty(name="Re-bake Deviation", unit="LENGTH")


class CAMDODGE_PG_scene(bpy.types.PropertyGroup):
    fracture: PointerProperty(type=CAMDODGE_PG_fracture)
    explosion: PointerProperty(type=CAMDODGE_PG_explosion)
    dodge: PointerProperty(type=CAMDODGE_PG_dodge)
    results: PointerProperty(type=CAMDODGE_PG_results)


class CAMDODGE_PG_object(bpy.types.PropertyGroup):
    role: EnumProperty(
        name="Role",
        items=(
            ("NONE", "None", ""),
            ("SOURCE", "Source", "An object that was fractured (hidden, kept)"),
            ("FRAGMENT", "Fragment", "A fragment made by CamDodge"),
            ("HELPER", "Helper", "Ground, anchor or actuator made by CamDodge"),
        ),
        default="NONE",
    )
    source: PointerProperty(name="Source", type=bpy.types.Object)
    fragment_index: IntProperty(name="Fragment Index", default=-1)
    volume: FloatProperty(name="Volume", default=0.0)


def as_kwargs(group, names):
    """Settings of a PropertyGroup as keyword arguments of the API (arrays as tuples)."""
    values = {}
    for name in names:
        value = getattr(group, name)
        values[name] = (
            tuple(value) if hasattr(value, "__len__") and not isinstance(value, str) else value
        )
    return values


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
