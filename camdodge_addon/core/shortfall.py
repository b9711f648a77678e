"""What a dodge could not avoid, and why: the fragments that still hit the camera or cross
its near-clip box after the steered pass, each with one reason.

Reasons, in the order they are given (a fragment gets the first that applies):

- ``push_off``: k or the cap is 0, nothing is pushed;
- ``inside_at_start``: already inside the protected region when first predicted (a camera
  inside the blast);
- ``no_motor``: it became a candidate without a motor (knocked into danger by others);
- ``not_predicted``: never a candidate (knocked in by a collision the prediction did not
  see coming, or the camera moved faster than its assumed speed);
- ``above_cap``: even its best chance needed a sideways acceleration above the cap, or with
  the NEVER_HIT cap policy above the rescue's ceiling (``ControlStep.needed``: 2 d / tau^2
  to clear by the predicted entry);
- ``at_cap``: pushed at its cap from its first push on: the need was within the cap, too
  close to it for what gravity and the neighbours in contact take (a higher cap helps);
- ``other``: a push within the cap would have done at its best step, but the pushes
  (k / tau_c) and the collisions on the way did not.

Only numpy is imported.
"""

import numpy as np

REASONS = (
    "push_off", "inside_at_start", "no_motor", "not_predicted", "above_cap", "at_cap", "other",
)  # fmt: skip
#: A push this close to its cap is at it (the cap clamps it exactly; keys round it).
AT_CAP_SHARE = 0.999

_TEXT = {
    "push_off": "the push is off (k or cap 0)",
    "inside_at_start": "already inside when first predicted",
    "no_motor": "a candidate without a motor",
    "not_predicted": "never predicted (knocked in by collisions?)",
    "at_cap": "pushed at the cap from their first push, still short (a higher cap helps)",
    "other": "within the cap at their best step, yet not kept out (still being launched "
    "then, or knocked by others)",
}


def cap_acceleration(cap, cap_mode, masses):
    """(N,) the largest acceleration (m/s^2) the cap allows each fragment."""
    masses = np.asarray(masses, dtype=np.float64)
    cap = np.inf if cap is None else float(cap)
    return np.broadcast_to(cap if cap_mode == "ACCELERATION" else cap / masses, masses.shape)


def reach_acceleration(cap_accel, cap_policy):
    """(N,) the largest acceleration a push may reach (m/s^2): the cap, or past it up to
    ``core.escape.RESCUE_CEILING_MPS2`` (at least the cap) with cap_policy NEVER_HIT."""
    from .escape import RESCUE_CEILING_MPS2

    cap_accel = np.asarray(cap_accel, dtype=np.float64)
    return np.maximum(cap_accel, RESCUE_CEILING_MPS2) if cap_policy == "NEVER_HIT" else cap_accel


def first_push_at_cap(pushes, cap_accel):
    """(N,) bool: each fragment's first push (the first nonzero row of ``pushes`` (F,N,3)
    accelerations, m/s^2, in frame order) was at its cap ``cap_accel`` (N,)."""
    pushes = np.asarray(pushes, dtype=np.float64)
    if not pushes.size:
        return np.zeros(pushes.shape[1:2], dtype=bool)
    size = np.linalg.norm(pushes, axis=2)  # (F,N)
    pushed = size > 0.0
    first = np.argmax(pushed, axis=0)
    first_size = size[first, np.arange(size.shape[1])]
    return pushed.any(axis=0) & (first_size >= AT_CAP_SHARE * np.asarray(cap_accel))


def unavoided(failed, *, needed, cap_accel, unactuated, inside_at_start, push_off=False,
              at_cap=None):  # fmt: skip
    """Summary of the ``failed`` (N,) fragments: ``dict(count, reasons={reason: count},
    needed_max_mps2, cap_mps2)``; needed_max is the largest best-step acceleration needed
    among those above the cap (None when none is), cap the smallest such fragment's cap.
    ``at_cap`` (N,) bool: pushed at the cap from the first push (``first_push_at_cap``)."""
    failed = np.asarray(failed, dtype=bool)
    needed = np.asarray(needed, dtype=np.float64)
    cap_accel = np.broadcast_to(np.asarray(cap_accel, dtype=np.float64), failed.shape)
    rules = (
        np.full(failed.shape, bool(push_off)),
        np.asarray(inside_at_start, dtype=bool),
        np.asarray(unactuated, dtype=bool),
        ~np.isfinite(needed),
        needed > cap_accel,
        np.zeros(failed.shape, dtype=bool) if at_cap is None else np.asarray(at_cap, dtype=bool),
        np.ones(failed.shape, dtype=bool),
    )
    left = failed.copy()
    reasons = {}
    above = np.zeros(failed.shape, dtype=bool)
    for name, rule in zip(REASONS, rules, strict=True):
        hit = left & rule
        if hit.any():
            reasons[name] = int(hit.sum())
        if name == "above_cap":
            above = hit
        left &= ~hit
    return {
        "count": int(failed.sum()),
        "reasons": reasons,
        "needed_max_mps2": float(needed[above].max()) if above.any() else None,
        "cap_mps2": float(cap_accel[above].min()) if above.any() else None,
    }


def describe(summary):
    """One sentence: how many could not be avoided and why ('' when none)."""
    if not summary["count"]:
        return ""
    parts = []
    for name, count in summary["reasons"].items():
        if name == "above_cap":
            excess = summary["needed_max_mps2"] - summary["cap_mps2"]
            text = (
                f"needed up to {summary['needed_max_mps2']:.3g} m/s^2, {excess:.3g} m/s^2 "
                f"above the cap of {summary['cap_mps2']:.3g} m/s^2"
            )
        else:
            text = _TEXT[name]
        parts.append(f"{count} {text}")
    return f"{summary['count']} fragment(s) could not be avoided: " + "; ".join(parts)
