"""The exit mix (``exit_shares``): the steered debris out through each edge in the shares asked.

The shares count what ``core.metrics.exit_edges`` counts in the baked shot: every steered
fragment (pushed at all, by its own escape or carried by a neighbour's) that leaves the frame
by an edge. So every fragment pushed joins the mix. Each step, for the members still in
play (in the frame, flying), an edge costs what both clears the camera and makes the
predicted flight leave the frame by it (``core.exits``, along the camera's known way), and
is within reach when a push within the cap can give that before the fragment leaves on its
own (EXIT_REACH_SHARE). The members' edges are then re-balanced (``core.escape.
shared_edges``, from their edges of the step before) against the exits already made: one
whose edge went out of reach (a collision, a prediction that was off) takes another, and
one that can take an edge the mix lacks moves there while the counts gain by it. A member
whose predicted exit is not its edge is pushed on along it. Only numpy is imported.
"""

import numpy as np

from .escape import escape_costs, shared_edges
from .exits import frustum_planes

#: An edge is within reach of a member when the velocity that makes it leave by it is at most
#: this share of the cap times the time before it leaves on its own (0.5: a steady push at
#: the cap just makes it).
EXIT_REACH_SHARE = 0.5
#: A member predicted to leave by another edge than its own is given, in one step (within
#: the cap), this many times the least velocity that makes it leave by its edge: spread
#: over its flight (twice that velocity over the time to its exit), the push comes too late
#: once a neighbour knocks it, and one that just makes it is undone by the next knock. On
#: paper_cube, asking (0.4, 0.4, 0.2, 0): spread, 0.21, 0.25, 0.39, 0.14 (134 m/s added);
#: 1 gave 0.28, 0.31, 0.30, 0.11 (138 m/s);
#: 1.25 0.35, 0.39, 0.24, 0.02 (136 m/s); 1.5 0.37, 0.39, 0.24, 0 (148); 2 the same (157).
EXIT_MARGIN = 1.25
NOT_YET = -1  # ``ExitMix.exited``: still in play
GONE = -2  # came to rest in the frame: leaves by no edge (not counted)
NEAR = 4  # left past the near clip (not counted)


class ExitMix:
    """The mix's members and their edges over one shot's control.

    ``edge`` (N,) int8: each member's edge (-1: not a member); ``exited`` (N,) int8: the
    edge it left the frame by (0-3, NEAR), NOT_YET, or GONE; ``seen`` (N,) bool: in the frame
    since it joined; ``pushed`` (N,) bool: pushed at some step (``ControlStep.push``)."""

    def __init__(self, shares, count):
        self.shares = np.asarray(shares, dtype=np.float64)
        self.edge = np.full(count, -1, dtype=np.int8)
        self.exited = np.full(count, NOT_YET, dtype=np.int8)
        self.seen = np.zeros(count, dtype=bool)
        self.planes = np.zeros((count, 5))  # the frustum's plane values at the last step
        self.pushed = np.zeros(count, dtype=bool)

    def counts(self, skip=None):
        """(4,) the exits the mix counts: members gone out by an edge, and those in play by
        their edge (less the fragments ``skip``, (N,) bool or None)."""
        member = self.edge >= 0 if skip is None else (self.edge >= 0) & ~skip
        gone = member & (self.exited >= 0) & (self.exited < NEAR)
        play = member & (self.exited == NOT_YET)
        return np.bincount(self.exited[gone], minlength=4)[:4] + np.bincount(
            self.edge[play], minlength=4
        )

    def options(self, escape, fragments, positions, velocities, camera, axes, closed, limit):
        """(costs (C,4) m/s, allowed (C,4) bool, own exit (C,) int8, seconds left (C,)) of
        the fragments ``fragments`` (C,): what clears the camera and leaves by each edge
        (``escape.enters`` with the camera), the open edges within reach, the edge their
        flight leaves by unpushed and the time before it does (the horizon when it does not).
        ``escape``: the shot's ``core.least_push.LeastPush``; ``closed`` (C,4); ``limit`` (C,)
        m/s^2 the cap."""
        points, moving = positions[fragments], velocities[fragments]
        costs = escape_costs(
            escape.enters(positions, fragments, camera), moving, axes, per_edge=True
        )
        own, when = escape.exits(points, moving, fragments, camera)
        left = np.where(np.isfinite(when), when, escape.view["horizon"])
        reach = EXIT_REACH_SHARE * np.asarray(limit, dtype=np.float64) * left
        allowed = ~np.asarray(closed, dtype=bool) & (costs <= reach[:, None])
        return costs, allowed, own, left

    def place(self, fragments, costs, allowed, fallback, positions, camera):
        """(C,) int8 the edges of new members ``fragments`` (C,) (``shared_edges`` against
        the exits counted so far); they join the mix."""
        edges = shared_edges(costs, allowed, self.shares, self.counts(), fallback=fallback)
        self.edge[fragments] = edges
        self.planes[fragments] = frustum_planes(positions[fragments], camera)
        self.seen[fragments] = (self.planes[fragments] <= 0.0).all(axis=1)
        return edges

    def note_exits(self, positions, camera, grounded):
        """Members that left the frame since the last step, named as ``core.metrics.
        exit_edges`` names them (the face crossed first between the two steps: the frustum's
        plane values are linear along the segment), or came to rest in it."""
        idx = np.flatnonzero((self.edge >= 0) & (self.exited == NOT_YET))
        if not idx.size:
            return
        now = frustum_planes(positions[idx], camera)
        inside = (now <= 0.0).all(axis=1)
        out = ~inside & self.seen[idx]
        before, after = self.planes[idx[out]], now[out]
        with np.errstate(divide="ignore", invalid="ignore"):
            along = np.where(after > 0.0, np.clip(-before / (after - before), 0.0, 1.0), np.inf)
        self.exited[idx[out]] = np.argmin(along, axis=1)
        self.seen[idx] |= inside
        self.planes[idx] = now
        rest = grounded[idx] & (self.exited[idx] == NOT_YET)
        self.exited[idx[rest]] = GONE

    def pushes(self, escape, positions, velocities, camera, axes, closed, limit, grounded, dt):
        """(N,3) m/s^2: the mix's push this step, after its members' edges are re-balanced:
        along its edge, on a member in the frame predicted to leave by another, EXIT_MARGIN
        times the velocity that makes it leave by its edge, in this step of ``dt`` s, within
        ``limit`` (N,) m/s^2. Fragments pushed before that are not yet members join (their
        own predicted exit is where they start) when they can leave by an edge."""
        accel = np.zeros((len(positions), 3))
        self.note_exits(positions, camera, grounded)
        joining = self.pushed & (self.edge < 0) & ~grounded
        idx = np.flatnonzero(((self.edge >= 0) & (self.exited == NOT_YET) | joining) & ~grounded)
        if not idx.size:
            return accel
        closed = np.broadcast_to(closed, (idx.size, 4))
        costs, allowed, own, left = self.options(
            escape, idx, positions, velocities, camera, axes, closed, limit[idx]
        )
        own_edge = np.where((own >= 0) & (own < NEAR), own, -1)
        new = joining[idx]
        # a fragment joins when it can leave by an edge (its own, or one within reach)
        joins = new & ((own_edge >= 0) | allowed.any(axis=1))
        keep = ~new | joins
        idx, costs, allowed, own = idx[keep], costs[keep], allowed[keep], own[keep]
        left, own_edge, new = left[keep], own_edge[keep], new[keep]
        start = np.where(new, own_edge, self.edge[idx])
        fallback = np.where(own_edge >= 0, own_edge, np.maximum(start, 0))
        playing = np.zeros(len(positions), dtype=bool)
        playing[idx] = True
        edges = shared_edges(costs, allowed, self.shares, self.counts(skip=playing),
                             fallback=fallback, start=start)  # fmt: skip
        self.edge[idx] = edges
        self.planes[idx] = frustum_planes(positions[idx], camera)
        inside = (self.planes[idx] <= 0.0).all(axis=1)
        self.seen[idx] |= inside
        rows = np.arange(idx.size)
        wrong = (own != edges) & inside
        need = EXIT_MARGIN * costs[rows, edges]
        size = np.minimum(need / dt, limit[idx])
        size = np.where(wrong & np.isfinite(size), size, 0.0)
        accel[idx] = axes[edges] * size[:, None]
        return accel
