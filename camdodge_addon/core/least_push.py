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
from .exits import predicted_exits
from .nearclip import clip_candidates
from .prospect import checked_prospect, ground_time
from .shortfall import cap_acceleration
from .steering import checked_edge_weights

#: The exit mix gives a candidate an edge only when the velocity that makes it leave by it is
#: at most this share of the cap times the time before it leaves on its own (0.5: a steady
#: push at the cap just makes it). On paper_cube, asking (0.4, 0.4, 0.2, 0): 0.5 gave 0.30,
#: 0.30, 0.28, 0.13 at 190 m/s, 0.25 gave 0.22, 0.25, 0.35, 0.18 at 107 m/s.
EXIT_REACH_SHARE = 0.5


class LeastPush:
    """The escape choice of one shot's control: ``choose`` per step, ``memory`` across."""

    def __init__(self, settings, count):
        self.settings = settings
        self.weights = checked_edge_weights(settings.edge_weights)
        self.memory = EscapeMemory(count)
        #: (4,) the exit mix asked (right, left, top, bottom; summing to 1), or None; (N,)
        #: bool the fragments whose edge the mix gave (``exit_pushes`` sees them out by it)
        self.shares = checked_exit_shares(settings.exit_shares)
        self.shared = np.zeros(count, dtype=bool)
        #: this step's prediction (ControlStep.candidates): prospect arguments, slide
        #: friction, camera windows, lowest-point depths, near-clip box, horizon
        self.view = {}

    def enters(self, positions, fragments, camera=None, edges=None):
        """``escape_costs``'s prediction for the candidates ``fragments`` (C,) at
        ``positions`` (N,3): (R,) bool, does row ``rows`` (R,) of them, flying on at
        ``velocities`` (R,3), still enter the protected sphere's reach or the clip box?
        With a ``camera`` (the exit mix, ``per_edge``), also True where it would not leave
        that camera's frame by the edge of the row (``edges`` (C,): one per candidate,
        None: the direction's own)."""
        s, view = self.settings, self.view
        depths = np.broadcast_to(view["depths"], (len(s.radii),))
        slide = view["slide"]
        radii = np.asarray(s.radii, dtype=np.float64)

        def enters(rows, velocities, which=None):
            of = fragments[rows]
            points = np.ascontiguousarray(positions[of], dtype=np.float64)
            velocities = np.ascontiguousarray(velocities, dtype=np.float64)
            hit = np.zeros(len(of), dtype=bool)
            friction = None if slide is None else np.broadcast_to(slide, radii.shape)[of]
            for lens in view["views"]:
                found, _ = checked_prospect(
                    points, velocities, fragment_radius=radii[of], fragment_extent=depths[of],
                    slide_deceleration=friction, **{**view["prospect"], **lens},
                )  # fmt: skip
                hit |= found
            if view.get("box") is not None:
                box_hit, _ = clip_candidates(s, view["box"], points, velocities, depths[of],
                                             view["horizon"], True, fragments=of)  # fmt: skip
                hit |= box_hit
            if camera is not None:
                wanted = which if edges is None else np.asarray(edges)[rows]
                exits, _ = self._exits(points, velocities, of, camera)
                hit |= exits != wanted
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
                # the artist's exit mix, for the candidates pushed for the first time: the
                # cost of an edge is then what clears the camera and leaves by that edge
                rows = todo[new]
                fragments = idx[rows]
                exit_costs = escape_costs(
                    self.enters(positions, fragments, camera), velocities[fragments], axes,
                    per_edge=True,
                )  # fmt: skip
                allowed = ~closed[rows] & (needs[rows] <= limit[rows, None])
                # what a push within the cap can give before the debris leaves on its own
                _, when = self._exits(positions[fragments], velocities[fragments], fragments,
                                      camera)  # fmt: skip
                left = np.where(np.isfinite(when), when, self.view["horizon"])
                reach = EXIT_REACH_SHARE * limit[rows] * left
                allowed &= exit_costs <= reach[:, None]
                counted = self.memory.edge >= 0
                edges[rows] = shared_edges(
                    exit_costs, allowed, self.shares,
                    np.bincount(self.memory.edge[counted], minlength=4),
                    fallback=edges[rows],
                )  # fmt: skip
                self.shared[fragments] = allowed.any(axis=1)
        return edges

    def exit_pushes(self, positions, velocities, camera, grounded):
        """(N,3) m/s^2: the exit mix's push on the fragments it gave an edge that, in the
        frame, are predicted to leave it by another edge: along their edge, twice the
        velocity that makes them leave by it over the time to their predicted exit (at
        least a frame), within the cap (the least the push along that edge must be)."""
        accel = np.zeros((len(positions), 3))
        if self.shares is None or velocities is None or not self.view:
            return accel
        idx = np.flatnonzero(self.shared & ~grounded)
        if not idx.size:
            return accel
        s = self.settings
        edge = self.memory.edge[idx].astype(np.int64)
        exits, when = self._exits(positions[idx], velocities[idx], idx, camera)
        wrong = (exits != edge) & np.isfinite(when)
        idx, edge, when = idx[wrong], edge[wrong], when[wrong]
        if not idx.size:
            return accel
        right, up, _ = camera_axes(camera)
        axes = np.stack((right, -right, up, -up))
        costs = escape_costs(
            self.enters(positions, idx, camera, edge), velocities[idx], axes[edge][:, None],
            per_edge=True,
        )[:, 0]  # fmt: skip
        limit = cap_acceleration(s.cap, s.cap_mode, np.asarray(s.masses, dtype=float)[idx])
        size = np.minimum(2.0 * costs / np.maximum(when, s.dt), limit)
        accel[idx] = axes[edge] * np.where(np.isfinite(size), size, 0.0)[:, None]
        return accel

    def _exits(self, points, velocities, fragments, camera):
        """``core.exits.predicted_exits`` of the arcs until they land (this step's view)."""
        s, view = self.settings, self.view
        depths = np.broadcast_to(view["depths"], (len(s.radii),))[fragments]
        until = ground_time(
            points, velocities, gravity=s.gravity, ground_z=s.ground_z,
            fragment_radius=depths, horizon=view["horizon"],
        )  # fmt: skip
        track = view.get("track")
        track = None if track is None else track[:2]
        return predicted_exits(points, velocities, s.gravity, camera, until, track=track)
