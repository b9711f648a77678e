"""The least-push escape in a control step: which edge each candidate leaves by.

``core.escape`` holds the math (the costs, the choice, the memory); this joins it to the
control step (``core.control.ControlStep``): its prediction of this step (the same prospect
arguments, near-clip box and camera windows the candidates came from) is what the costs
are measured with, and its escape floor (``core.steering.Arcs``) says whether an edge clears
within the cap. Only numpy is imported.
"""

import numpy as np

from .camera import camera_axes
from .escape import (
    EscapeMemory,
    checked_exit_shares,
    escape_costs,
    least_push_edges,
    shared_edges,
)
from .prospect import checked_prospect
from .shortfall import cap_acceleration
from .steering import checked_edge_weights


class LeastPush:
    """The escape choice of one shot's control: ``choose`` per step, ``memory`` across."""

    def __init__(self, settings, count):
        self.settings = settings
        self.weights = checked_edge_weights(settings.edge_weights)
        self.memory = EscapeMemory(count)
        #: (4,) the exit mix asked (right, left, top, bottom; summing to 1), or None
        self.shares = checked_exit_shares(settings.exit_shares)
        #: this step's prediction (ControlStep.candidates): prospect arguments, slide
        #: friction, camera windows, lowest-point depths, near-clip box, horizon
        self.view = {}

    def enters(self, positions, fragments):
        """``escape_costs``'s prediction for the candidates ``fragments`` (C,) at
        ``positions`` (N,3): (R,) bool, does row ``rows`` (R,) of them, flying on at
        ``velocities`` (R,3), still enter the protected sphere's reach or the clip box?"""
        from .control import clip_candidates  # (control imports this module)

        s, view = self.settings, self.view
        depths = np.broadcast_to(view["depths"], (len(s.radii),))
        slide = view["slide"]
        radii = np.asarray(s.radii, dtype=np.float64)

        def enters(rows, velocities):
            of = fragments[rows]
            points = np.ascontiguousarray(positions[of], dtype=np.float64)
            velocities = np.ascontiguousarray(velocities, dtype=np.float64)
            hit = np.zeros(len(of), dtype=bool)
            friction = None if slide is None else np.broadcast_to(slide, radii.shape)[of]
            for camera in view["views"]:
                found, _ = checked_prospect(
                    points, velocities, fragment_radius=radii[of], fragment_extent=depths[of],
                    slide_deceleration=friction, **{**view["prospect"], **camera},
                )  # fmt: skip
                hit |= found
            if view.get("box") is not None:
                box_hit, _ = clip_candidates(s, view["box"], points, velocities, depths[of],
                                             view["horizon"], True, fragments=of)  # fmt: skip
                hit |= box_hit
            return hit

        return enters

    def choose(self, idx, positions, velocities, camera, arcs, blocked, keep_edge, masses):
        """(C,) int8 the edge each candidate ``idx`` (C,) leaves by, -1 for the nearest
        edge's rule (a near-clip box candidate, ``keep_edge``: the slab is left by its
        nearest side or not at all). Kept from the last step while it still clears
        (``EscapeMemory.kept``), else the least push (``least_push_edges``); with an exit
        mix asked (``exit_shares``), a candidate pushed for the first time takes the edge
        ``shared_edges`` gives it.
        ``arcs``: the candidates' ``core.steering.Arcs`` or None (no escape floor: every
        edge counts as within the cap); ``blocked`` (C,4) edges into the floor."""
        edges = np.full(len(idx), -1, dtype=np.int8)
        if not self.view:  # pushed without a prediction of this step: nothing to cost
            return edges
        s = self.settings
        right, up, _ = camera_axes(camera)
        axes = np.stack((right, -right, up, -up))
        closed = np.asarray(blocked, dtype=bool) | (self.weights == 0.0)
        limit = np.broadcast_to(cap_acceleration(s.cap, s.cap_mode, masses), (len(idx),))
        needs = np.zeros((len(idx), 4)) if arcs is None else arcs.needs(axes)
        free = ~np.asarray(keep_edge, dtype=bool)
        kept = free & self.memory.kept(idx, needs, limit, closed)
        edges[kept] = self.memory.edge[idx[kept]]
        todo = np.flatnonzero(free & ~kept)
        if todo.size:
            costs = escape_costs(self.enters(positions, idx[todo]), velocities[idx[todo]], axes)
            edges[todo], _ = least_push_edges(
                costs, needs[todo], limit[todo], closed[todo], self.weights
            )
            new = self.memory.edge[idx[todo]] < 0
            if self.shares is not None and new.any():
                # the artist's exit mix, for the candidates pushed for the first time
                rows = todo[new]
                allowed = ~closed[rows] & (needs[rows] <= limit[rows, None])
                pushed = self.memory.edge[self.memory.edge >= 0]
                edges[rows] = shared_edges(
                    costs[new], allowed, self.shares, np.bincount(pushed, minlength=4)
                )
        return edges
