"""The least-push escape in a control step: which edge each candidate leaves by.

``core.escape`` holds the math (the costs, the choice, the memory); this joins it to the
control step (``core.control.ControlStep``): its prediction of this step (the same prospect
arguments, near-clip box and camera windows the candidates came from) is what the costs
are measured with, and its escape floor (``core.steering.Arcs``) says whether an edge clears
within the cap. Only numpy is imported.
"""

import numpy as np

from .camera import camera_axes
from .escape import EscapeMemory, checked_exit_shares, escape_costs, least_push_edges
from .exit_mix import ExitMix
from .exits import predicted_exits
from .nearclip import clip_candidates
from .prospect import checked_prospect, ground_time
from .shortfall import cap_acceleration
from .steering import checked_edge_weights


class LeastPush:
    """The escape choice of one shot's control: ``choose`` per step, ``memory`` across."""

    def __init__(self, settings, count):
        self.settings = settings
        self.weights = checked_edge_weights(settings.edge_weights)
        self.memory = EscapeMemory(count)
        #: (4,) the exit mix asked (right, left, top, bottom; summing to 1), or None; its
        #: members and their edges (``core.exit_mix``), or None
        self.shares = checked_exit_shares(settings.exit_shares)
        self.mix = None if self.shares is None else ExitMix(self.shares, count)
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
                exits, _ = self.exits(points, velocities, of, camera)
                hit |= exits != wanted
            return hit

        return enters

    def choose(self, idx, positions, velocities, camera, arcs, blocked, keep_edge, masses):
        """(C,) int8 the edge each candidate ``idx`` (C,) leaves by, -1 for the nearest
        edge's rule (a near-clip box candidate, ``keep_edge``: the slab is left by its
        nearest side or not at all). Kept from the last step while it still clears
        (``EscapeMemory.kept``), else the least push (``least_push_edges``); with an exit
        mix asked (``exit_shares``, ``core.exit_mix``), a candidate pushed for the first time
        takes the edge the mix places it on, and a member of the mix keeps the mix's edge
        while its escape floor along it is within the cap.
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
        if self.mix is not None:  # a member of the exit mix leaves by its edge when it can
            member = self.mix.edge[idx] >= 0
            mine = np.maximum(self.mix.edge[idx], 0).astype(np.int64)
            rows = np.arange(len(idx))
            by_mix = free & member & ~closed[rows, mine] & (needs[rows, mine] <= limit)
            edges[by_mix] = self.mix.edge[idx[by_mix]]
            kept = (kept & ~member) | by_mix
        todo = np.flatnonzero(free & ~kept)
        if todo.size:
            costs = escape_costs(self.enters(positions, idx[todo]), velocities[idx[todo]], axes)
            edges[todo], _ = least_push_edges(
                costs, needs[todo], limit[todo], closed[todo], self.weights
            )
            if self.mix is not None:
                new = (self.memory.edge[idx[todo]] < 0) & (self.mix.edge[idx[todo]] < 0)
            if self.mix is not None and new.any():
                # the artist's exit mix, for the candidates pushed for the first time: the
                # cost of an edge is then what clears the camera and leaves by that edge
                rows = todo[new]
                fragments = idx[rows]
                exit_costs, allowed, _, _ = self.mix.options(
                    self, fragments, positions, velocities, camera, axes, closed[rows],
                    limit[rows],
                )  # fmt: skip
                allowed &= needs[rows] <= limit[rows, None]
                edges[rows] = self.mix.place(fragments, exit_costs, allowed, edges[rows],
                                             positions, camera)  # fmt: skip
        return edges

    def exit_pushes(self, positions, velocities, camera, grounded, blocked):
        """(N,3) m/s^2: the exit mix's push this step (``core.exit_mix.ExitMix.pushes``;
        zero without a mix). ``grounded`` (N,) bool debris at rest; ``blocked`` (4,) edges
        into the floor."""
        accel = np.zeros((len(positions), 3))
        if self.mix is None or velocities is None or not self.view:
            return accel
        s = self.settings
        right, up, _ = camera_axes(camera)
        axes = np.stack((right, -right, up, -up))
        closed = np.asarray(blocked, dtype=bool) | (self.weights == 0.0)
        limit = np.broadcast_to(
            cap_acceleration(s.cap, s.cap_mode, np.asarray(s.masses, dtype=float)),
            (len(positions),),
        )
        return self.mix.pushes(self, positions, velocities, camera, axes, closed, limit,
                               grounded, s.dt)  # fmt: skip

    def with_exit_pushes(self, forces, positions, velocities, camera, grounded, blocked):
        """(N,3) ``forces`` (N,3), the escape's pushes of this step (N, or m/s^2 times the
        mass), raised along the exit mix's push (``exit_pushes``) to at least it, and kept
        within the cap (or within the escape's own push, past the cap to save the camera)."""
        exits = self.exit_pushes(positions, velocities, camera, grounded, blocked)
        masses = np.asarray(self.settings.masses, dtype=float)
        size = np.linalg.norm(exits, axis=1)
        before = np.linalg.norm(forces, axis=1)
        along = np.einsum("ij,ij->i", forces, exits) / np.maximum(size, 1e-12)
        extra = np.maximum(size * masses - along, 0.0) / np.maximum(size, 1e-12)
        forces = forces + exits * extra[:, None]
        s = self.settings
        cap = np.maximum(cap_acceleration(s.cap, s.cap_mode, masses) * masses, before)
        after = np.linalg.norm(forces, axis=1)
        return forces * np.minimum(1.0, cap / np.maximum(after, 1e-12))[:, None]

    def note_pushed(self, accel):
        """The fragments this step's push ``accel`` (N,3) m/s^2 moved join the exit mix."""
        if self.mix is not None:
            self.mix.pushed |= np.linalg.norm(accel, axis=1) > 0.0

    def exits(self, points, velocities, fragments, camera):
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
