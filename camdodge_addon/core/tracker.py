"""The paper's bookkeeping of collision candidates from step to step (METHOD.md section 1),
over ``core.prospect``'s prediction. Only numpy is imported."""

import numpy as np

from ..errors import CamDodgeError
from .prospect import _finite_array, _per_fragment, _slide_decelerations, checked_prospect


def touching_ground(positions, *, ground_z, fragment_radius=0.0, tolerance=1e-3):
    """(N,) bool: the fragment's lowest point (centre z - radius, m) is within ``tolerance`` m
    of the ground plane or below it. A helper for ProspectTracker's ``grounded`` mask."""
    positions = _finite_array("positions", positions, (3,))
    return positions[:, 2] - fragment_radius - ground_z <= tolerance


class ProspectTracker:
    """The paper's bookkeeping of collision candidates over the control steps of one shot.

    ``tracker = ProspectTracker(n)``, then per control step
    ``candidate, tau_c = tracker.update(positions, velocities, camera_position, grounded=mask,
    camera_speed=..., gravity=..., ...)`` with the keyword arguments of collision_prospect.

    The first update tests every fragment. Afterwards, with ``paper_bookkeeping=True`` only
    the previous step's candidates are re-tested (the paper: the count can only fall); by
    default every airborne fragment is re-tested, because collisions between fragments change
    their paths. A fragment whose ``grounded`` entry was True once is dropped for good.
    ``history`` lists the candidate count of each update (the paper's Fig. 7).
    """

    def __init__(self, n, *, paper_bookkeeping=False):
        n = int(n)
        if n < 0:
            raise CamDodgeError(f"fragment count must be >= 0, got {n}")
        self.n = n
        self.paper_bookkeeping = bool(paper_bookkeeping)
        self.reset()

    def reset(self):
        """Forget everything: the next update tests all fragments again."""
        self.grounded = np.zeros(self.n, dtype=bool)
        self.candidate = np.zeros(self.n, dtype=bool)
        self.tau_c = np.full(self.n, np.inf)
        self.window = np.full(self.n, -1)
        self.history = []

    def tested_mask(self):
        """(N,) bool: the fragments the next update will test (before its grounded mask)."""
        mask = ~self.grounded
        if self.paper_bookkeeping and self.history:
            mask &= self.candidate
        return mask

    def include(self, candidate, tau_c):
        """Add the candidates (N,) bool, entry times (N,) s of another protected region
        (the near-clip box of the camera active now: window 0) to the last update's, its
        count in ``history`` too."""
        earlier = np.asarray(candidate, dtype=bool) & (np.asarray(tau_c) < self.tau_c)
        self.window = np.where(earlier, 0, self.window)
        self.candidate = self.candidate | candidate
        self.tau_c = np.minimum(self.tau_c, tau_c)
        if self.history:
            self.history[-1] = int(np.count_nonzero(self.candidate))

    def update(
        self, positions, velocities, camera_position, grounded=None, skip=None, windows=None,
        **prospect_kwargs,
    ):  # fmt: skip
        """Test the fragments still in play; returns (candidate (N,) bool, tau_c (N,) s).

        ``grounded`` drops fragments for good; ``skip`` (N,) leaves some out of this step
        only (still animated, not yet free). ``windows``: camera cuts, a list of
        collision_prospect arguments per camera window (camera_position, window,
        camera_path), replacing ``camera_position``; the earliest entry over them counts and
        ``self.window`` (N,) says which window it is in (-1: none)."""
        positions = _finite_array("positions", positions, (3,), n=self.n)
        velocities = _finite_array("velocities", velocities, (3,), n=self.n)
        if grounded is not None:
            grounded = np.asarray(grounded, dtype=bool)
            if grounded.shape != (self.n,):
                raise CamDodgeError(f"grounded must have shape ({self.n},), got {grounded.shape}")
        tested = self.tested_mask()
        if grounded is not None:
            tested &= ~grounded
        if skip is not None:
            tested &= ~np.asarray(skip, dtype=bool)
        idx = np.flatnonzero(tested)
        radius = prospect_kwargs.pop("fragment_radius", 0.0)
        radius = _per_fragment("fragment_radius", radius, self.n, minimum=0.0)
        if not np.isscalar(radius):
            radius = radius[idx]
        extent = _per_fragment("fragment_extent", prospect_kwargs.pop("fragment_extent", 0.0),
                               self.n)  # fmt: skip
        if not np.isscalar(extent):
            extent = extent[idx]
        slide = prospect_kwargs.pop("slide_deceleration", None)
        if slide is not None and not np.isscalar(slide):
            slide = _slide_decelerations(slide, self.n)[idx]
        # One camera, or (camera cuts) one prospect per camera window, the earliest entry.
        views = windows if windows is not None else [{"camera_position": camera_position}]
        sub_tau = np.full(idx.size, np.inf)
        sub_window = np.full(idx.size, -1)
        for number, view in enumerate(views):
            _, tau = checked_prospect(
                positions[idx], velocities[idx], fragment_radius=radius,
                fragment_extent=extent, slide_deceleration=slide, **{**prospect_kwargs, **view},
            )  # fmt: skip
            sub_window = np.where(tau < sub_tau, number, sub_window)
            sub_tau = np.minimum(sub_tau, tau)
        sub_candidate = np.isfinite(sub_tau)
        # Commit state only after the prospect succeeded (bad kwargs leave the tracker as it was).
        if grounded is not None:
            self.grounded |= grounded
        self.candidate = np.zeros(self.n, dtype=bool)
        self.tau_c = np.full(self.n, np.inf)
        self.candidate[idx] = sub_candidate
        self.tau_c[idx] = sub_tau
        self.window = np.full(self.n, -1)
        self.window[idx] = sub_window
        self.history.append(int(np.count_nonzero(self.candidate)))
        return self.candidate.copy(), self.tau_c.copy()
