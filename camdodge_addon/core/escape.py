"""Least-push escape: out through the frame edge whose escape costs least (METHOD.md section 4).

The paper asks to push each candidate out of frame "with the minimum force" and takes the
nearest frame edge as its heuristic for that minimum. On a wide frame the nearest edge of
debris near the centre is nearly always the top one, and lifting it over the lens costs
several times the cheapest escape. Here the cost of each edge is a prediction: the least
velocity added now along the edge's outward direction (the camera's right, left, up or down
axis) after which the controller's own prospect (same gravity, ground, camera reach or path,
near-clip box) no longer sees the fragment enter. The controller pushes a candidate until its
prediction clears, so that velocity is what the push adds, give or take its delivery.

``escape_costs`` finds it for every candidate and edge at once (a doubling scan, then a
bisection); ``least_push_edges`` picks the edge (``shared_edges`` when the artist asks for
a share of the exits per edge, ``exit_shares``); ``EscapeMemory`` keeps each fragment's edge
from step to step and counts the changes (an edge is kept while a push within the cap along
it still clears the protected sphere, so debris does not flip-flop between edges).

Never hit by default: a candidate that no escape within the cap clears is pushed past it, as
hard as its least escape needs, up to ``RESCUE_CEILING_MPS2`` (50 g); the ``STRICT`` cap
policy keeps the cap whatever it costs. Only numpy is imported.
"""

import numpy as np

ESCAPES = ("LEAST_PUSH", "NEAREST_EDGE")
CAP_POLICIES = ("NEVER_HIT", "STRICT")
STANDARD_GRAVITY_MPS2 = 9.80665
#: The hard ceiling of a rescue past the cap (m/s^2): 50 g, a jolt an artist may see in one
#: fragment for a frame or two; past it, a hit is reported as unavoidable (above the cap).
RESCUE_CEILING_MPS2 = 50.0 * STANDARD_GRAVITY_MPS2
#: The escape costs are searched up to this added velocity (m/s); above it an edge costs inf.
DV_MAX_MPS = 64.0
#: The doubling scan's levels (DV_MAX_MPS / 2^12 = 0.016 m/s the smallest) and the
#: bisection's rounds inside the first clearing level (0.8% of its bracket).
DV_LEVELS = 13
DV_ROUNDS = 7
#: A kept edge already past the cap (no edge within it) stays while its need is within this
#: factor of the least need: two edges needing nearly the same do not trade every step.
KEEP_OVER_CAP_FACTOR = 1.25


def escape_costs(enters, velocities, directions, *, dv_max=DV_MAX_MPS, per_edge=False):
    """(C,D) the least velocity (m/s) added now along each of ``directions`` (D,3 unit, or
    (C,D,3) per candidate) after which the prediction no longer sees each candidate enter;
    inf where even ``dv_max`` does not clear it (inside already, or out of reach).

    ``enters(rows, velocities)``: the controller's prospect, (R,) bool for the candidates
    ``rows`` (R,) (indices into the C) flying on with ``velocities`` (R,3) from where they
    are now; ``per_edge``: called ``enters(rows, velocities, edges)`` with the direction
    index (R,) of each row too (the exit mix: clear, and out by that edge).
    ``velocities`` (C,3): the candidates' velocities now.

    A doubling scan of the added velocity (DV_LEVELS levels up to ``dv_max``) finds the
    first level that clears, a bisection between it and the level before refines it: the
    least clearing velocity to DV_ROUNDS halvings of that bracket (the scan finds the first
    clearing interval, so a prospect that clears, enters and clears again as the push grows
    gives its least).
    """
    velocities = np.asarray(velocities, dtype=np.float64)
    count = len(velocities)
    directions = np.asarray(directions, dtype=np.float64)
    if directions.ndim == 2:
        directions = np.broadcast_to(directions, (count,) + directions.shape)
    edges = directions.shape[1]
    if not count:
        return np.zeros((0, edges))
    levels = dv_max * 2.0 ** -np.arange(DV_LEVELS - 1, -1, -1, dtype=np.float64)  # ascending
    grid = np.indices((count, edges, len(levels))).reshape(3, -1)
    tried = velocities[:, None, None, :] + levels[None, None, :, None] * directions[:, :, None, :]
    extra = (grid[1],) if per_edge else ()
    clear = ~enters(grid[0], tried.reshape(-1, 3), *extra).reshape(count, edges, len(levels))
    found = clear.any(axis=2)
    first = np.argmax(clear, axis=2)
    high = levels[first]
    low = np.where(first > 0, levels[np.maximum(first - 1, 0)], 0.0)
    rows, which = np.indices((count, edges)).reshape(2, -1)
    extra = (which,) if per_edge else ()
    for _ in range(DV_ROUNDS):
        middle = 0.5 * (low + high)
        pushed = velocities[:, None, :] + middle[..., None] * directions
        ok = ~enters(rows, pushed.reshape(-1, 3), *extra).reshape(count, edges)
        high = np.where(ok, middle, high)
        low = np.where(ok, low, middle)
    return np.where(found, high, np.inf)


def least_push_edges(costs, needs, limit, closed, weights):
    """(C,) int8 the edge (0 right, 1 left, 2 top, 3 bottom) each candidate leaves by, and
    (C,) bool: no open edge clears it within ``limit``.

    ``costs`` (C,4) the escape costs (m/s, ``escape_costs``), divided by the edge
    ``weights`` (4,) (0: never); ``needs`` (C,4) the steady acceleration each edge's escape
    needs to clear the protected sphere (``core.steering.Arcs``; None: not known, every edge
    within the limit); ``limit`` (C,) m/s^2 the cap; ``closed`` (C,4) bool edges it may not
    leave by (the floor in the way). The least weighted cost among the open edges within
    the limit; when none of those clears the prospect at all, the least need among them;
    when no open edge is within the limit, the least need among the open ones (the rescue's
    or the strict cap's best); with every edge closed, the least need of all.
    """
    costs = np.asarray(costs, dtype=np.float64)
    weights = np.asarray(weights, dtype=np.float64)
    closed = np.asarray(closed, dtype=bool) | (weights == 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        weighted = np.where(weights > 0.0, costs / weights, np.inf)
    needs = np.zeros_like(costs) if needs is None else np.asarray(needs, dtype=np.float64)
    within = ~closed & (needs <= np.asarray(limit, dtype=np.float64)[:, None])
    some_within = within.any(axis=1)
    cheapest = np.where(within, weighted, np.inf)
    by_cost = np.isfinite(cheapest).any(axis=1)
    choice = np.argmin(cheapest, axis=1)
    open_needs = np.where(within | (~some_within[:, None] & ~closed), needs, np.inf)
    usable = np.isfinite(open_needs).any(axis=1)
    by_need = np.where(usable, np.argmin(open_needs, axis=1), np.argmin(needs, axis=1))
    return np.where(by_cost, choice, by_need).astype(np.int8), ~some_within


def checked_exit_shares(shares):
    """(4,) the exit mix (right, left, top, bottom) scaled to sum 1, or None for none asked
    (None or all 0). Raises CamDodgeError for anything but four finite numbers >= 0."""
    from ..errors import CamDodgeError

    if shares is None:
        return None
    values = np.asarray(shares, dtype=np.float64)
    if values.shape != (4,) or not np.isfinite(values).all() or (values < 0).any():
        raise CamDodgeError(
            "exit_shares must be four finite numbers >= 0 (right, left, top, bottom)"
        )
    return values / values.sum() if values.sum() > 0 else None


def shared_edges(costs, allowed, shares, assigned, fallback=None, start=None):
    """(C,) int8 edges for C candidates that bring the exits toward ``shares`` (4,)
    (right, left, top, bottom, summing to 1) at the least added cost.

    ``costs`` (C,4) m/s, ``allowed`` (C,4) bool the edges each may take (open, clearing
    within the cap, a finite cost); ``assigned`` (4,) how many fragments already leave by
    each edge. A candidate with no allowed edge keeps ``fallback`` (C,) (None: its cheapest
    edge), one with a single allowed edge takes it: both count as assigned.

    New candidates (``start`` None): each starts at its cheapest allowed edge; their quota
    per edge is what brings the counts of all (assigned and new) nearest to the shares
    (largest remainders), and while an edge is over its quota the move from it to an edge
    under its quota that adds the least cost is made (a greedy transport). When the quotas
    cannot be met (too many candidates can leave by few edges only), ``_balanced`` then
    moves them while that brings the counts nearer the shares (their squared distance).
    Candidates already placed (``start`` (C,) their edges, kept where still allowed):
    ``_balanced`` only, so an edge changes only when the mix gains by it.
    """
    costs = np.asarray(costs, dtype=np.float64)
    count = len(costs)
    allowed = np.asarray(allowed, dtype=bool) & np.isfinite(costs)
    usable = allowed.any(axis=1)
    edges = np.argmin(np.where(allowed, costs, np.inf), axis=1)
    if start is not None:
        start = np.asarray(start, dtype=np.int64)
        keep = (start >= 0) & allowed[np.arange(count), np.maximum(start, 0)]
        edges = np.where(keep, start, edges)
    if fallback is None:
        fallback = np.argmin(costs, axis=1)
    edges[~usable] = np.asarray(fallback)[~usable]
    shares = np.asarray(shares, dtype=np.float64)
    # the candidates that cannot be placed, or by one edge only, leave by it: counted as
    # assigned, the quotas are the others'
    movable = allowed.sum(axis=1) > 1
    assigned = np.asarray(assigned) + np.bincount(edges[~movable], minlength=4)
    if start is None:
        quota = _quotas(shares, assigned, int(movable.sum()))
        for _ in range(count * 4):
            load = np.bincount(edges[movable], minlength=4)
            over, under = load > quota, load < quota
            if not over.any() or not under.any():
                break
            rows = np.flatnonzero(movable & over[edges])
            now = costs[rows, edges[rows]][:, None]
            extra = np.where(allowed[rows] & under, costs[rows], np.inf) - now
            if not rows.size or not np.isfinite(extra).any():
                break
            row, edge = np.unravel_index(np.argmin(extra), extra.shape)
            edges[rows[row]] = edge
    _balanced(edges, movable, costs, allowed, shares, assigned)
    return edges.astype(np.int8)


def _balanced(edges, movable, costs, allowed, shares, assigned):
    """Move ``movable`` candidates between ``allowed`` edges (in place) while a move brings
    the counts of all (``assigned`` (4,) and theirs) nearer to ``shares`` (4,): by d, each
    edge's count less its share of the total, moving one from edge a to edge b gains
    d_a - d_b - 1 in half the squared distance, so a move is made when d_a - d_b > 1 (the
    largest gain first; among equal gains, the least added cost). A move is one candidate
    from a to b, or a chain through the other edges (one from a to c, another from c to b;
    or through two), when a's candidates cannot go to b: the counts then end nearest the
    shares that the allowed edges permit (the squared distance is separable and convex, so
    no chain gaining means no change of the counts gains)."""
    rows = np.flatnonzero(movable)
    if not rows.size:
        return
    total = assigned.sum() + rows.size
    for _ in range(rows.size * 4):
        d = assigned + np.bincount(edges[rows], minlength=4) - shares * total
        # the cheapest single move from each edge to each other one (extra cost, >= 0)
        step = np.full((4, 4), np.inf)
        who = np.full((4, 4), -1)
        extra = np.maximum(costs[rows] - costs[rows, edges[rows]][:, None], 0.0)
        extra = np.where(allowed[rows], extra, np.inf)
        for a in range(4):
            at = np.flatnonzero(edges[rows] == a)
            if at.size:
                best = np.argmin(extra[at], axis=0)
                step[a] = extra[at][best, np.arange(4)]
                who[a] = rows[at[best]]
        np.fill_diagonal(step, np.inf)
        gain = d[:, None] - d[None, :]
        best_move = None
        for a in range(4):
            for b in range(4):
                if a == b or gain[a, b] <= 1.0 + 1e-9:
                    continue
                others = [c for c in range(4) if c not in (a, b)]
                paths = [(step[a, b], ((a, b),))]
                paths += [(step[a, c] + step[c, b], ((a, c), (c, b))) for c in others]
                paths += [(step[a, c] + step[c, e] + step[e, b], ((a, c), (c, e), (e, b)))
                          for c in others for e in others if e != c]  # fmt: skip
                cost, path = min(paths, key=lambda item: item[0])
                if np.isfinite(cost):
                    key = (-gain[a, b], cost)
                    if best_move is None or key < best_move[0]:
                        best_move = (key, path)
        if best_move is None:
            return
        for a, b in best_move[1]:
            edges[who[a, b]] = b


def _quotas(shares, assigned, count):
    """(4,) how many of ``count`` new exits each edge takes so that, with ``assigned``,
    the counts come nearest to ``shares`` (largest remainders, never below 0)."""
    total = assigned.sum() + count
    wanted = np.maximum(shares * total - assigned, 0.0)
    if wanted.sum() > 0:
        wanted *= count / wanted.sum()
    quota = np.floor(wanted).astype(int)
    order = np.argsort(-(wanted - quota), kind="stable")
    quota[order[: count - quota.sum()]] += 1
    return quota


class EscapeMemory:
    """Each fragment's edge from step to step, and how often it changed.

    ``edge`` (N,) int8: the edge of its last push (-1: never pushed); ``changes`` (N,) int:
    how many times a push went out by another edge than the one before it."""

    def __init__(self, count):
        self.edge = np.full(count, -1, dtype=np.int8)
        self.changes = np.zeros(count, dtype=np.int64)

    def kept(self, idx, needs, limit, closed):
        """(C,) bool: the candidates ``idx`` (C,) whose last edge still clears: open, and
        its need (``needs`` (C,4) m/s^2) within ``limit`` (C,), or, when no open edge is
        within it, within KEEP_OVER_CAP_FACTOR of the least open need."""
        previous = self.edge[idx].astype(np.int64)
        had = previous >= 0
        pick = np.maximum(previous, 0)
        rows = np.arange(len(idx))
        limit = np.asarray(limit, dtype=np.float64)
        open_prev = ~np.asarray(closed, dtype=bool)[rows, pick]
        need_prev = needs[rows, pick]
        open_needs = np.where(closed, np.inf, needs)
        none_within = ~(open_needs <= limit[:, None]).any(axis=1)
        close_to_best = need_prev <= KEEP_OVER_CAP_FACTOR * open_needs.min(axis=1)
        return had & open_prev & ((need_prev <= limit) | (none_within & close_to_best))

    def note(self, idx, edges):
        """Record the edges (C,) of this step's pushes on the fragments ``idx`` (C,)."""
        edges = np.asarray(edges, dtype=np.int8)
        previous = self.edge[idx]
        self.changes[idx] += (previous >= 0) & (previous != edges)
        self.edge[idx] = edges

    @property
    def total_changes(self):
        return int(self.changes.sum())
