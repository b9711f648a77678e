"""Every setting of the three stages, written once: defaults, enums, limits and checks.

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

import dataclasses
import math

from .errors import CamDodgeError

# Upper bound on fragments per fracture; documented in the README.
MAX_FRAGMENTS = 20000


def setting(default, label, description="", *, panel=True, **limits):
    """A dataclass field with the panel's metadata: min, max, soft_max, items, unit, ..."""
    return dataclasses.field(
        default=default,
        metadata={"label": label, "description": description, "panel": panel, **limits},
    )


def enum_ids(items):
    return tuple(item[0] for item in items)


class _Options:
    """Shared conversions: from a dict, from and to a property group, to a dict."""

    STAGE = ""

    @classmethod
    def fields(cls, panel_only=False):
        return [f for f in dataclasses.fields(cls) if f.metadata.get("panel") or not panel_only]

    @classmethod
    def names(cls, panel_only=False):
        return tuple(f.name for f in cls.fields(panel_only))

    @classmethod
    def from_values(cls, values=None, **overrides):
        """Options from a dict of setting names (defaults for the rest), checked."""
        values = {**(values or {}), **overrides}
        unknown = set(values) - set(cls.names())
        if unknown:
            raise CamDodgeError(f"Unknown {cls.STAGE} setting(s): {', '.join(sorted(unknown))}")
        options = cls(**values)
        options.check()
        return options

    @classmethod
    def from_group(cls, group, **overrides):
        """Options from a panel property group (its fields), with ``overrides``, checked."""
        values = {name: _plain(getattr(group, name)) for name in cls.names(panel_only=True)}
        return cls.from_values(values, **overrides)

    def write_group(self, group):
        """Write the panel's fields of these options into ``group``."""
        for name in self.names(panel_only=True):
            setattr(group, name, getattr(self, name))

    def to_dict(self, panel_only=False):
        return {name: getattr(self, name) for name in self.names(panel_only)}

    def check(self):
        """Raise CamDodgeError for values outside the fields' enums and hard limits."""
        for f in self.fields():
            value = getattr(self, f.name)
            items = f.metadata.get("items")
            if items is not None and value not in enum_ids(items):
                raise CamDodgeError(
                    f"Unknown {f.metadata['label'].lower()} {value!r}: use one of "
                    f"{', '.join(enum_ids(items))}"
                )


def _plain(value):
    """Property-group arrays as tuples; everything else as it is."""
    return tuple(value) if hasattr(value, "__len__") and not isinstance(value, str) else value


def _finite_at_least(name, value, minimum=0.0):
    if not isinstance(value, int | float) or not math.isfinite(value) or value < minimum:
        raise CamDodgeError(f"{name} must be a number >= {minimum:g}, got {value}")


# --- fracture ---------------------------------------------------------------------------------

FRACTURE_METHODS = (
    ("VORONOI", "Voronoi", "Cells around random seed points"),
    ("GRID", "Grid", "n x n x n boxes clipped to the mesh (the paper's set-up)"),
)


def grid_size(count):
    """The n of the n x n x n grid nearest to ``count`` boxes (at least 2)."""
    return max(2, int(round(count ** (1.0 / 3.0))))


@dataclasses.dataclass
class FractureOptions(_Options):
    STAGE = "fracture"

    method: str = setting(
        "VORONOI", "Method", "How the mesh breaks: into Voronoi cells or grid boxes",
        items=FRACTURE_METHODS,
    )  # fmt: skip
    count: int = setting(
        125,
        "Fragments",
        "Number of Voronoi cells, or total boxes for Grid (rounded to n^3)",
        min=2,
        max=MAX_FRAGMENTS,
        soft_max=4096,
    )
    seed: int = setting(0, "Seed", "Same seed, same fragments", min=0)
    cluster: float = setting(
        0.0,
        "Cluster",
        "Pull seed points toward the blast centre: smaller pieces near the blast",
        min=0.0,
        max=1.0,
        subtype="FACTOR",
    )
    noise: float = setting(
        0.0,
        "Noise",
        "Jitter of seed points (grid) or of cell walls, as a share of cell size",
        min=0.0,
        max=1.0,
        subtype="FACTOR",
    )
    density: float = setting(
        1000.0,
        "Density",
        "Mass per volume in kg/m^3; each fragment gets volume x density",
        min=1e-6,
        soft_max=10000.0,
    )
    grid: int | None = setting(
        None, "Grid", "n for an n x n x n grid (overrides count)", panel=False
    )

    def check(self):
        super().check()
        grid, count = self.grid, self.count
        if grid is not None:
            if int(grid) != grid or grid < 2 or grid**3 > MAX_FRAGMENTS:
                limit = int(MAX_FRAGMENTS ** (1 / 3))
                raise CamDodgeError(f"Grid size must be a whole number from 2 to {limit}")
        elif int(count) != count or not 2 <= count <= MAX_FRAGMENTS:
            raise CamDodgeError(
                f"Fragment count must be a whole number from 2 to {MAX_FRAGMENTS} (got {count})"
            )
        if self.method == "GRID" and grid is None and grid_size(count) ** 3 > MAX_FRAGMENTS:
            raise CamDodgeError(f"A grid for {count} fragments exceeds the {MAX_FRAGMENTS} limit")
        if int(self.seed) != self.seed or self.seed < 0:
            raise CamDodgeError(f"Seed must be a whole number >= 0 (got {self.seed})")
        if not 0.0 <= self.cluster <= 1.0:
            raise CamDodgeError(f"Cluster must be between 0 and 1 (got {self.cluster})")
        if not 0.0 <= self.noise <= 1.0:
            raise CamDodgeError(f"Noise must be between 0 and 1 (got {self.noise})")
        if not self.density > 0:
            raise CamDodgeError(f"Density must be positive (got {self.density} kg/m^3)")


# --- explosion --------------------------------------------------------------------------------

LAUNCH_METHODS = (
    ("HANDOFF", "Exact Velocity", "Animated-to-dynamic hand-off: exact, mass-independent"),
    ("FIELD", "Force Field", "A classic one-frame force-field impulse"),
)
COLLISION_SHAPES = (
    ("CONVEX_HULL", "Convex Hull", "Each fragment collides as its own convex shape (true to it)"),
    ("BOX", "Box", "Each fragment collides as its bounding box (about 1.5x faster to bake)"),
)


@dataclasses.dataclass
class ExplosionOptions(_Options):
    STAGE = "explosion"

    use_cursor_center: bool = setting(
        False,
        "Centre at 3D Cursor",
        "Blast from the 3D cursor instead of the source object's centre",
    )
    speed: float = setting(
        6.0,
        "Speed",
        "Launch speed in m/s at the reference distance from the blast centre",
        min=0.0,
        soft_max=100.0,
        unit="VELOCITY",
    )
    falloff: float = setting(
        0.0,
        "Falloff",
        "0: speed grows with distance (self-similar burst); 1: speed falls off",
        min=0.0,
        max=1.0,
        subtype="FACTOR",
    )
    randomness: float = setting(
        0.05,
        "Randomness",
        "Random share added to each launch velocity",
        min=0.0,
        max=1.0,
        subtype="FACTOR",
    )
    up_bias: float = setting(
        0.2, "Upward Bias", "Extra upward velocity as a share of the speed", min=-1.0, max=2.0
    )
    spin: float = setting(4.0, "Spin", "Random angular speed in rad/s", min=0.0, soft_max=50.0)
    start_frame: int = setting(1, "Blast Frame", "Frame of the blast")
    method: str = setting(
        "HANDOFF", "Launch", "How the blast gives the fragments their speed", items=LAUNCH_METHODS
    )
    collision_shape: str = setting(
        "CONVEX_HULL", "Shape", "The shape Bullet collides each fragment as",
        items=COLLISION_SHAPES,
    )  # fmt: skip
    add_ground: bool = setting(
        True,
        "Ground Plane",
        "Add a passive ground plane (otherwise your own passive objects are used)",
    )
    ground_z: float = setting(
        0.0, "Ground Height", "Height of the ground, used by the prediction", unit="LENGTH"
    )
    substeps: int = setting(
        10, "Substeps", "Simulation steps per frame: more is steadier and slower", min=1, max=100
    )
    iterations: int = setting(
        10, "Solver Iterations", "Contact solver passes per step: more is stiffer and slower",
        min=1, max=1000,
    )  # fmt: skip
    seed: int = setting(0, "Seed", "Same seed, same launch", panel=False, min=0)

    def check(self):
        if self.method not in enum_ids(LAUNCH_METHODS):
            raise CamDodgeError(
                f"Unknown launch method '{self.method}': use one of "
                f"{', '.join(enum_ids(LAUNCH_METHODS))}"
            )
        if self.collision_shape not in enum_ids(COLLISION_SHAPES):
            raise CamDodgeError(
                f"Unknown collision shape '{self.collision_shape}': use one of "
                f"{', '.join(enum_ids(COLLISION_SHAPES))}"
            )
        for name in ("speed", "falloff", "randomness", "spin"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                raise CamDodgeError(f"{name} must be a number >= 0, got {value}")
        if not math.isfinite(self.up_bias):
            raise CamDodgeError(f"up_bias must be a number, got {self.up_bias}")
        if int(self.substeps) < 1 or int(self.iterations) < 1:
            raise CamDodgeError("substeps and iterations must be at least 1")


# --- dodge ------------------------------------------------------------------------------------

PREDICTION_MODES = (
    ("CONE", "Reach Cone", "The camera needs time to travel: fewer false alarms"),
    ("SPHERE", "Reach Sphere", "The paper's region: anywhere the camera could get to"),
    ("PATH", "Camera Path", "The camera's own animation plus a growing margin"),
)
CAP_MODES = (("ACCELERATION", "Acceleration", "Cap in m/s^2"), ("FORCE", "Force", "Cap in newtons"))
ESCAPE_RULES = (
    ("LEAST_PUSH", "Least Push", "Out by the frame edge whose escape needs the least added "
     "velocity, predicted as the candidates are; kept until it no longer clears"),
    ("NEAREST_EDGE", "Nearest Edge", "The paper's rule: out by the frame edge nearest to "
     "the fragment in the image"),
)  # fmt: skip
# The hard ceiling of CAP_POLICIES' NEVER_HIT is core.escape.RESCUE_CEILING_MPS2 (50 g).
CAP_POLICIES = (
    ("NEVER_HIT", "Never Hit", "A fragment no escape within the cap clears is pushed past "
     "it, as hard as it needs up to 50 g (490 m/s^2), and reported"),
    ("STRICT", "Strict Cap", "Never past the cap: a hit rather than a jolt"),
)  # fmt: skip
ACTUATE = (("DANGER", "In Danger", "Fragments a plain bake shows near the camera"),
           ("ALL", "All", "Every fragment"))  # fmt: skip
ACTUATORS = (
    ("MOTORS", "Motors", "Saturated motor constraints on hidden helper bodies (fastest)"),
    ("FIELDS", "Force Fields", "One keyed wind field per steered fragment, visible and "
     "editable; its push spills onto neighbours within its reach"),
)  # fmt: skip
DANGER_SOURCES = (
    ("AUTO", "Automatic", "The plain shot in the cache when there is one (and the before "
     "figures from it), else Explode's launch state: no plain bake first"),
    ("PLAIN", "From Plain Bake", "The danger set and the before figures come from the plain "
     "shot: the one in the cache, else it is baked first"),
    ("LAUNCH", "From Launch", "Predict which fragments need motors from Explode's launch "
     "state: no plain bake first, no before figures (a fragment or two may differ)"),
)  # fmt: skip
# Camera speed assumed in live mode when the camera is not animated (m/s).
LIVE_DEFAULT_CAMERA_SPEED = 2.0


@dataclasses.dataclass
class DodgeOptions(_Options):
    STAGE = "dodge"

    k: float = setting(
        3.0,
        "Strength k",
        "Push = k / time-to-impact (acceleration in m/s^2 when scaled by mass)",
        min=0.0,
        soft_max=50.0,
    )
    camera_speed: float = setting(
        0.0,
        "Camera Speed",
        "Top camera speed in m/s assumed by the prediction (0: measure the shot)",
        min=0.0,
        soft_max=50.0,
        unit="VELOCITY",
    )
    safety_radius: float = setting(
        0.35,
        "Safety Radius",
        "Camera body + near clip + margin, in metres",
        min=0.0,
        soft_max=5.0,
        unit="LENGTH",
    )
    mode: str = setting(
        "CONE", "Prediction", "Where the camera may be when a fragment arrives",
        items=PREDICTION_MODES,
    )  # fmt: skip
    paper_bookkeeping: bool = setting(
        False,
        "Frozen Candidates",
        "The paper's option: after the first step re-test only earlier candidates",
    )
    cap: float = setting(
        60.0, "Cap", "Largest push: an acceleration in m/s^2 or a force in N (Cap Mode)", min=0.0
    )
    cap_mode: str = setting(
        "ACCELERATION", "Cap Mode", "Whether the cap limits acceleration (m/s^2) or force (N)",
        items=CAP_MODES,
    )  # fmt: skip
    escape: str = setting(
        "LEAST_PUSH",
        "Escape",
        "Which frame edge a fragment in danger leaves by: the one whose escape needs the least "
        "added velocity, or the nearest one in the image (the paper)",
        items=ESCAPE_RULES,
    )
    exit_shares: tuple = setting(
        (0.0, 0.0, 0.0, 0.0),
        "Exit Shares",
        "Share of the steered debris leaving through the right, left, top and bottom edges, "
        "at the least push that gives it (least push escape; all 0: the least push alone). "
        "Not yet the shares asked (docs/RESULTS.md): API, CLI and batch only",
        panel=False,
        size=4,
        min=0.0,
        soft_max=1.0,
    )
    cap_policy: str = setting(
        "NEVER_HIT",
        "Over the Cap",
        "NEVER_HIT: past the cap, up to 50 g, for a fragment nothing within it clears (reported); "
        "STRICT: the cap holds, and such a fragment hits",
        items=CAP_POLICIES,
    )
    scale_by_mass: bool = setting(
        True, "Scale by Mass", "Push = mass x k / tau, so heavy and light fragments swerve alike"
    )
    use_impact_point: bool = setting(
        False,
        "Edge from Impact Point",
        "Pick the frame edge from the predicted impact point, not the current one",
    )
    edge_weights: tuple = setting(
        (1.0, 1.0, 1.0, 1.0),
        "Edge Weights",
        "Bias toward right, left, top, bottom edges (0 disables an edge)",
        size=4,
        min=0.0,
        soft_max=4.0,
    )
    danger_from: str = setting(
        "AUTO",
        "Danger Set",
        "Where the fragments that need steering are found",
        items=DANGER_SOURCES,
    )
    actuator: str = setting(
        "MOTORS", "Actuator", "What pushes the steered fragments in the simulation",
        items=ACTUATORS,
    )  # fmt: skip
    verify: bool = setting(
        False,
        "Verify by Re-simulation",
        "After the steered pass, simulate the shot again from the keys alone (a second bake) "
        "and report the largest difference; the result is the same either way (tested)",
    )
    selected_only: bool = setting(
        False,
        "Selected Only",
        "Dodge, measure and steer only the selected rigid bodies (else every active body)",
    )
    margin: float = setting(
        0.1,
        "Margin",
        "Extra radius the prediction keeps clear beyond the protected sphere",
        panel=False,
        min=0.0,
        unit="LENGTH",
    )
    frame_start: int | None = setting(None, "Frame Start", panel=False)
    frame_end: int | None = setting(None, "Frame End", panel=False)
    actuate: str = setting("DANGER", "Actuate", panel=False, items=ACTUATE)
    path_margin_rate: float = setting(
        0.5, "Path Margin Rate", "PATH mode margin growth for later camera edits (m/s)", panel=False
    )
    escape_floor: bool = setting(
        True,
        "Escape Floor",
        "Push a fragment in danger at least as hard as keeping it out of the protected "
        "sphere takes from now, along its push; one the cap cannot clear through its "
        "nearest edge goes by another (off: the paper's k / tau alone, nearest edge)",
        panel=False,
    )
    rest_in_way: bool = setting(
        True,
        "Debris At Rest",
        "Slide debris at rest out of the way of a camera that drives on into it (the "
        "camera's keys; live mode: the way it moves now, 1 s ahead). Off: the paper's "
        "method, which forgets debris once it has come to rest",
        panel=False,
    )
    tau_floor_frames: float = setting(
        1.0,
        "Tau Floor",
        "The push is k / max(tau_C, this many frames): its bound when impact is near or now",
        panel=False,
    )

    def check(self):
        super().check()  # every enum (escape, cap_policy, ...)
        if self.mode not in enum_ids(PREDICTION_MODES):
            raise CamDodgeError(
                f"Unknown mode '{self.mode}'; use one of {', '.join(enum_ids(PREDICTION_MODES))}"
            )
        if self.cap_mode not in enum_ids(CAP_MODES):
            raise CamDodgeError(
                f"Unknown cap mode '{self.cap_mode}'; use {' or '.join(enum_ids(CAP_MODES))}"
            )
        if self.actuator not in enum_ids(ACTUATORS):
            raise CamDodgeError(
                f"Unknown actuator '{self.actuator}'; use {' or '.join(enum_ids(ACTUATORS))}"
            )
        if self.actuate not in enum_ids(ACTUATE):
            raise CamDodgeError("actuate must be 'DANGER' or 'ALL'")
        for name in ("k", "camera_speed", "safety_radius", "margin", "cap", "path_margin_rate"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise CamDodgeError(
                    f"Dodge setting {name} must be a finite number >= 0, not {value}"
                )
        if self.safety_radius <= 0:
            raise CamDodgeError("Safety radius must be greater than 0")
        if not math.isfinite(self.tau_floor_frames) or self.tau_floor_frames <= 0:
            raise CamDodgeError(
                f"tau_floor_frames must be a finite number > 0, not {self.tau_floor_frames}"
            )
        weights = tuple(self.edge_weights)
        if len(weights) != 4 or not all(math.isfinite(w) and w >= 0 for w in weights):
            raise CamDodgeError("Edge weights must be four numbers >= 0 (right, left, top, bottom)")
        if not any(w > 0 for w in weights):
            raise CamDodgeError("At least one edge weight must be greater than 0")
        shares = tuple(self.exit_shares)
        if len(shares) != 4 or not all(math.isfinite(v) and v >= 0 for v in shares):
            raise CamDodgeError("Exit shares must be four numbers >= 0 (right, left, top, bottom)")
        if any(v > 0 for v in shares) and self.escape != "LEAST_PUSH":
            raise CamDodgeError("Exit shares need the least push escape (escape='LEAST_PUSH')")

    def resolve_camera_speed(self, measured_mps, *, live=False):
        """The top camera speed the prediction assumes: the setting, else the measured one.

        0 means "measure the shot"; a still camera measures 0, which live mode cannot use
        (the camera may be moved by hand), so there it falls back to a walking pace.
        """
        speed = self.camera_speed or float(measured_mps)
        return speed or (LIVE_DEFAULT_CAMERA_SPEED if live else 0.0)


STAGES = {"fracture": FractureOptions, "explosion": ExplosionOptions, "dodge": DodgeOptions}
