"""The dodge's settings: ``DodgeOptions`` and its enums."""

import dataclasses
import math

from ..errors import CamDodgeError
from .base import _Options, enum_ids, setting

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
        "at the least push that gives it, within the cap (least push escape; all 0: the "
        "least push alone)",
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
