"""The explosion's settings: ``ExplosionOptions``."""

import dataclasses
import math

from ..errors import CamDodgeError
from .base import _Options, enum_ids, setting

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
