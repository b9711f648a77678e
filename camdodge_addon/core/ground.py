"""The shot's ground as its colliders make it: a layered height field (METHOD.md section 1).

A plane at one height cannot tell a step, a table or a wall from the floor, nor a ledge the
debris flies off. ``HeightField`` keeps, for every cell of a regular XY grid, the solid
layers a vertical line through the cell's centre meets (``bottoms``/``tops``, highest
first): a step, a table top, the floor; a wall is a tall layer. The lowest layer of a cell
reaches down for ever (nothing lies under the floor); a cell with no layer, and everything
outside the grid, is void (a fragment there falls on). The grid comes from the colliders'
world-space triangles (``from_solids``), so this module stays bpy-free.

A fragment has *landed* (its flight is cut) at the first time its lowest point is inside a
layer of the cell under its centre, or has passed down through a layer's top since the
previous sample. Its parabola is sampled at least once per cell it crosses, then the first
such sample is refined by bisection. A fragment's centre stands for its footprint: a wall
met side-on cuts the flight when the centre gets there, a little late (the safe side).

numpy only, vectorized over fragments and samples.
"""

import numpy as np

from ..errors import CamDodgeError

#: Grid cells are at least this wide (m) and at most this many a side.
MIN_CELL_M = 0.05
MAX_CELLS_PER_SIDE = 512
#: At most this many solid layers a cell (more are merged into the lowest kept).
MAX_LAYERS = 4
#: Layers closer than this (m) are one.
MERGE_GAP_M = 1e-6
#: Samples along a flight: at least one per cell crossed, within these bounds.
MIN_SAMPLES, MAX_SAMPLES = 16, 1024
#: Bisection refines the landing time to this (s).
TIME_TOLERANCE_S = 1e-6
#: A fragment whose lowest point is at most this far (m) inside a raised layer's top and
#: that moves faster than SKIM_SPEED_MPS across it skims it: it can leave it over an edge.
SKIM_DEPTH_M = 0.02
SKIM_SPEED_MPS = 0.5
#: Fragments times samples evaluated at once (memory bound of one chunk).
_CHUNK = 1 << 18


class HeightField:
    """Solid layers over a regular XY grid: cell (i, j) covers ``origin + (i, j) * cell``
    to one cell further; ``bottoms``/``tops`` (L, nx, ny), highest layer first, ``-inf``
    where a cell has fewer layers (the lowest real layer's bottom is ``-inf`` too)."""

    def __init__(self, origin, cell, bottoms, tops):
        self.origin = np.asarray(origin, dtype=np.float64).reshape(2)
        self.cell = float(cell)
        tops = np.asarray(tops, dtype=np.float64)
        bottoms = np.asarray(bottoms, dtype=np.float64)
        if tops.ndim != 3 or tops.shape != bottoms.shape or not tops.shape[0]:
            raise CamDodgeError(f"height field layers must be (L, nx, ny), got {tops.shape}")
        if not self.cell > 0.0:
            raise CamDodgeError(f"height field cell must be > 0, got {cell}")
        self.shape = tops.shape[1:]
        # Flat (L, cells + 1): the last column is the void outside the grid.
        void = np.full((tops.shape[0], 1), -np.inf)
        self._tops = np.concatenate((tops.reshape(len(tops), -1), void), axis=1)
        self._bottoms = np.concatenate((bottoms.reshape(len(tops), -1), void), axis=1)
        real = np.isfinite(self._tops[:, :-1])
        self.void_cells = int((~real.any(axis=0)).sum())
        # The lowest top of all: below it every cell is solid (when none is void).
        self.floor_z = float(self._tops[:, :-1][real].min()) if real.any() else -np.inf
        self._lowest_top = self.floor_z  # the floor's height even beside void cells
        if self.void_cells:
            self.floor_z = -np.inf

    @property
    def tops(self):
        return self._tops[:, :-1].reshape(-1, *self.shape)

    @property
    def bottoms(self):
        return self._bottoms[:, :-1].reshape(-1, *self.shape)

    def flat_height(self):
        """The height when every cell holds one layer at one height (a floor), else None."""
        tops = self.tops
        real = np.isfinite(tops)
        if real[1:].any() or not real[0].any():
            return None
        heights = tops[0][real[0]]
        return float(heights[0]) if np.ptp(heights) <= MERGE_GAP_M else None

    def cells(self, x, y):
        """Flat cell index of points (any shape); outside the grid: the void column."""
        nx, ny = self.shape
        i = (np.asarray(x) - self.origin[0]) * (1.0 / self.cell)
        j = (np.asarray(y) - self.origin[1]) * (1.0 / self.cell)
        inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
        index = i.astype(np.intp) * ny + j.astype(np.intp)  # truncation = floor where inside
        return np.where(inside, index, nx * ny)

    def support_height(self, positions, lowest):
        """(N,) the top of the highest layer at or below each lowest point (m; ``-inf``
        over void): the ground under a fragment, at its centre's (x, y)."""
        positions = np.asarray(positions, dtype=np.float64)
        index = self.cells(positions[:, 0], positions[:, 1])
        tops = self._tops[:, index]
        under = tops <= np.asarray(lowest)[None, :] + MERGE_GAP_M
        return np.where(under, tops, -np.inf).max(axis=0)

    def touching(self, positions, lowest, tolerance):
        """(N,) bool: the lowest point lies on a layer's top or inside a layer (within
        ``tolerance`` m) of the cell under the centre."""
        positions = np.asarray(positions, dtype=np.float64)
        index = self.cells(positions[:, 0], positions[:, 1])
        z = np.asarray(lowest, dtype=np.float64)[None, :]
        inside = (z <= self._tops[:, index] + tolerance) & (
            z >= self._bottoms[:, index] - tolerance
        )
        return inside.any(axis=0)

    def _blocked(self, x, y, z, z_before, skimmed=None):
        """Landed at these points: inside a layer, or through its top since ``z_before``;
        not in a layer whose top is at the height ``skimmed`` (NaN: none)."""
        index = self.cells(x, y)
        tops = self._tops[:, index]
        blocked = (z <= tops) & ((z > self._bottoms[:, index]) | (z_before > tops))
        if skimmed is not None:
            blocked &= ~(np.abs(tops - skimmed) <= MERGE_GAP_M)
        return blocked.any(axis=0)

    def _skimmed(self, p, v, depths):
        """(n,) the top each fragment skims (``SKIM_DEPTH_M``, ``SKIM_SPEED_MPS``), NaN for
        the others. Debris sliding fast over a platform, a table or a step flies on over
        its edge: judged landed now, it would never be predicted. The floor (the lowest
        top) is not skimmed: debris sliding on it stays landed (the slide is
        ``core.slide``'s)."""
        index = self.cells(p[:, 0], p[:, 1])
        tops, bottoms = self._tops[:, index], self._bottoms[:, index]
        lowest = p[:, 2] - depths
        inside = (lowest <= tops) & (lowest > bottoms) & (tops - lowest <= SKIM_DEPTH_M)
        inside &= tops > self._lowest_top + MERGE_GAP_M
        top = np.where(inside, tops, -np.inf).max(axis=0)
        moving = np.hypot(v[:, 0], v[:, 1]) > SKIM_SPEED_MPS
        return np.where(moving & np.isfinite(top), top, np.nan)

    def bound_time(self, positions, velocities, gravity, depths, cap):
        """(N,) a time by which each fragment has surely landed, or ``cap``: its lowest point
        below ``floor_z`` while its centre is still over the grid (straight XY flight).
        Cheap; the prediction screens with it before the exact ``landing_time``."""
        positions = np.asarray(positions, dtype=np.float64)
        velocities = np.asarray(velocities, dtype=np.float64)
        gravity = np.asarray(gravity, dtype=np.float64)
        n = len(positions)
        if not np.isfinite(self.floor_z) or np.abs(gravity[:2]).max() > 0.0 or gravity[2] >= 0:
            return np.full(n, cap)
        height = positions[:, 2] - depths - self.floor_z
        vz, gz = velocities[:, 2], gravity[2]
        with np.errstate(invalid="ignore"):
            fall = (vz + np.sqrt(vz * vz - 2.0 * gz * np.maximum(height, 0.0))) / -gz
        fall = np.minimum(np.where(height <= 0.0, 0.0, fall), cap)
        # Over the grid from now to then (straight in XY: the ends' box holds the path).
        lo = self.origin
        hi = self.origin + self.cell * np.array(self.shape)
        inside = np.ones(n, dtype=bool)
        for t in (np.zeros(n), fall):
            xy = positions[:, :2] + velocities[:, :2] * t[:, None]
            inside &= ((xy >= lo) & (xy < hi)).all(axis=1)
        return np.where(inside, fall, cap)

    def landing_time(self, positions, velocities, gravity, depths, until):
        """(N,) seconds until each fragment's lowest point lands in the field, at most
        ``until`` (N,) (a fragment still flying then gets ``until``; 0 if landed now).

        ``depths`` (N,) or scalar: the lowest point's depth below the centre (m)."""
        positions = np.asarray(positions, dtype=np.float64)
        velocities = np.asarray(velocities, dtype=np.float64)
        gravity = np.asarray(gravity, dtype=np.float64)
        n = len(positions)
        depths = np.broadcast_to(np.asarray(depths, dtype=np.float64), (n,))
        until = np.broadcast_to(np.asarray(until, dtype=np.float64), (n,))
        result = np.empty(n)
        if not n:
            return result
        # Past the grid's edge a straight XY flight is over void for good: sample up to there.
        end = (
            np.minimum(until, self._exit_time(positions, velocities))
            if not gravity[:2].any()
            else until
        )
        # One sample per cell crossed (the fastest XY speed over the flight), within bounds.
        speed = np.linalg.norm(velocities[:, :2], axis=1) + np.linalg.norm(gravity[:2]) * end
        reach = float((speed * end).max())
        samples = int(np.clip(np.ceil(reach / self.cell) + 1, MIN_SAMPLES, MAX_SAMPLES))
        step = max(1, _CHUNK // samples)
        for start in range(0, n, step):
            part = slice(start, start + step)
            result[part] = self._landing(
                positions[part], velocities[part], gravity, depths[part], end[part], samples
            )
        # Not landed by the end of the sampled flight: in the air until ``until``.
        return np.where(result < end, result, until)

    def _exit_time(self, positions, velocities):
        """(N,) when a straight XY flight leaves the grid for good (0: never over it)."""
        lo = self.origin
        hi = self.origin + self.cell * np.array(self.shape)
        p, v = positions[:, :2], velocities[:, :2]
        with np.errstate(divide="ignore", invalid="ignore"):
            a, b = (lo - p) / v, (hi - p) / v
        inside = (p >= lo) & (p < hi)
        still = v == 0.0
        enter = np.where(still, np.where(inside, -np.inf, np.inf), np.minimum(a, b)).max(axis=1)
        leave = np.where(still, np.where(inside, np.inf, -np.inf), np.maximum(a, b)).min(axis=1)
        return np.where(enter <= leave, np.maximum(leave, 0.0), 0.0)

    def _landing(self, p, v, g, depths, until, samples):
        fraction = np.linspace(0.0, 1.0, samples + 1)
        t = until[:, None] * fraction[None, :]  # (n, S+1)

        def at(t):
            x = p[:, 0, None] + v[:, 0, None] * t + 0.5 * g[0] * t * t
            y = p[:, 1, None] + v[:, 1, None] * t + 0.5 * g[1] * t * t
            z = p[:, 2, None] + v[:, 2, None] * t + 0.5 * g[2] * t * t - depths[:, None]
            return x, y, z

        x, y, z = at(t)
        before = np.concatenate((z[:, :1], z[:, :-1]), axis=1)  # the previous sample's z
        skimmed = self._skimmed(p, v, depths)
        blocked = self._blocked(x, y, z, before, skimmed[:, None])
        first = np.where(blocked.any(axis=1), blocked.argmax(axis=1), -1)
        landed = until.copy()
        now = first == 0
        landed[now] = 0.0
        rows = np.flatnonzero(first > 0)
        if rows.size:
            k = first[rows]
            lo, hi = t[rows, k - 1], t[rows, k]
            z_lo = z[rows, k - 1]
            pr, vr, dr = p[rows], v[rows], depths[rows]
            # Bisection: blocked at hi, not at lo (judged against the z at lo).
            widest = max(float((hi - lo).max()), TIME_TOLERANCE_S)
            iterations = int(np.ceil(np.log2(widest / TIME_TOLERANCE_S)))
            for _ in range(max(iterations, 0)):
                mid = 0.5 * (lo + hi)
                xm = pr[:, 0] + vr[:, 0] * mid + 0.5 * g[0] * mid * mid
                ym = pr[:, 1] + vr[:, 1] * mid + 0.5 * g[1] * mid * mid
                zm = pr[:, 2] + vr[:, 2] * mid + 0.5 * g[2] * mid * mid - dr
                hit = self._blocked(xm, ym, zm, z_lo, skimmed[rows])
                hi = np.where(hit, mid, hi)
                lo = np.where(hit, lo, mid)
                z_lo = np.where(hit, z_lo, zm)
            landed[rows] = hi
        return landed


_BOX_FACES = np.array([
    (0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
    (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3),
])  # fmt: skip


def box_triangles(low, high):
    """(12,3,3) triangles of the axis-aligned box from corner ``low`` to ``high``."""
    low, high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    corners = np.array([[(low, high)[i][0], (low, high)[j][1], (low, high)[k][2]]
                        for i in (0, 1) for j in (0, 1) for k in (0, 1)])  # fmt: skip
    return corners[_BOX_FACES]


def from_solids(solids, *, bounds=None, cell=None):
    """A HeightField from the colliders' world-space triangles.

    ``solids``: one (T,3,3) array of triangles per collider. A vertical line through a cell
    centre meets a collider's surface at some heights; taken from the top down, they pair
    into solid spans (in, out), an unpaired lowest one is a sheet (a plane floor). Every
    collider's spans in a cell merge into layers. ``bounds`` ((x0, y0), (x1, y1)): the
    region to cover (default: the colliders' own); ``cell``: cell width (default: the
    region's longer side over MAX_CELLS_PER_SIDE, at least MIN_CELL_M).
    Returns None when there are no triangles.
    """
    solids = [np.asarray(s, dtype=np.float64).reshape(-1, 3, 3) for s in solids]
    solids = [s for s in solids if len(s)]
    if not solids:
        return None
    if bounds is None:
        every = np.concatenate(solids).reshape(-1, 3)
        bounds = (every[:, :2].min(axis=0), every[:, :2].max(axis=0))
    lo, hi = (np.asarray(b, dtype=np.float64) for b in bounds)
    size = np.maximum(hi - lo, 0.0)
    if cell is None:
        cell = max(MIN_CELL_M, float(size.max()) / MAX_CELLS_PER_SIDE)
    shape = tuple(int(c) for c in np.maximum(np.ceil(size / cell), 1))
    centres_x = lo[0] + (np.arange(shape[0]) + 0.5) * cell
    centres_y = lo[1] + (np.arange(shape[1]) + 0.5) * cell
    spans = [_spans(triangles, lo, cell, shape, centres_x, centres_y) for triangles in solids]
    cells = np.concatenate([s[0] for s in spans])
    bottoms = np.concatenate([s[1] for s in spans])
    tops = np.concatenate([s[2] for s in spans])
    layer_bottoms, layer_tops = _merge(cells, bottoms, tops, shape[0] * shape[1])
    return HeightField(lo, cell, layer_bottoms.reshape(-1, *shape), layer_tops.reshape(-1, *shape))


def _spans(triangles, lo, cell, shape, centres_x, centres_y):
    """(cells, bottoms, tops) of one collider's solid spans over the cell centres."""
    hit_cells, hit_z = [], []
    ny = shape[1]
    for tri in triangles:
        a, b, c = tri
        e1, e2 = b - a, c - a
        det = e1[0] * e2[1] - e1[1] * e2[0]
        if abs(det) < 1e-12:  # vertical (or degenerate): no line meets it at one height
            continue
        low, high = tri[:, :2].min(axis=0), tri[:, :2].max(axis=0)
        i0, j0 = np.maximum(np.ceil((low - lo) / cell - 0.5), 0).astype(int)
        i1, j1 = np.minimum(np.floor((high - lo) / cell - 0.5), np.array(shape) - 1).astype(int)
        if i1 < i0 or j1 < j0:
            continue
        gx, gy = np.meshgrid(centres_x[i0 : i1 + 1], centres_y[j0 : j1 + 1], indexing="ij")
        dx, dy = gx - a[0], gy - a[1]
        u = (dx * e2[1] - dy * e2[0]) / det
        w = (e1[0] * dy - e1[1] * dx) / det
        eps = 1e-9
        inside = (u >= -eps) & (w >= -eps) & (u + w <= 1.0 + eps)
        if not inside.any():
            continue
        ii, jj = np.nonzero(inside)
        hit_cells.append((ii + i0) * ny + (jj + j0))
        hit_z.append(a[2] + u[inside] * e1[2] + w[inside] * e2[2])
    if not hit_cells:
        return np.zeros(0, dtype=np.intp), np.zeros(0), np.zeros(0)
    cells = np.concatenate(hit_cells)
    z = np.concatenate(hit_z)
    # Top down per cell; a hit on a shared edge counts once.
    order = np.lexsort((-z, cells))
    cells, z = cells[order], z[order]
    keep = np.ones(len(z), dtype=bool)
    keep[1:] = (cells[1:] != cells[:-1]) | (z[:-1] - z[1:] > MERGE_GAP_M)
    cells, z = cells[keep], z[keep]
    start = np.flatnonzero(np.r_[True, cells[1:] != cells[:-1]])
    rank = np.arange(len(z)) - np.repeat(start, np.diff(np.r_[start, len(z)]))
    # Pairs (in, out) top down; an unpaired last hit is a sheet of no thickness.
    entry = rank % 2 == 0
    has_exit = np.r_[cells[1:] == cells[:-1], False] & entry
    tops = z[entry]
    bottoms = np.where(has_exit[entry], np.r_[z[1:], 0.0][entry], z[entry])
    return cells[entry], bottoms, tops


def _merge(cells, bottoms, tops, count):
    """Dense (L, count) layers, highest first, from spans that may overlap; the lowest layer
    of each cell reaches down for ever."""
    order = np.lexsort((-tops, cells))
    cells, bottoms, tops = cells[order], bottoms[order], tops[order]
    start = np.flatnonzero(np.r_[True, cells[1:] != cells[:-1]]) if len(cells) else cells[:0]
    sizes = np.diff(np.r_[start, len(cells)])
    rank = np.arange(len(cells)) - np.repeat(start, sizes)
    depth = int(sizes.max()) if len(sizes) else 0
    span_top = np.full((max(depth, 1), count), -np.inf)
    span_bottom = np.full((max(depth, 1), count), -np.inf)
    span_top[rank, cells] = tops
    span_bottom[rank, cells] = bottoms
    layer_top = np.full((MAX_LAYERS, count), -np.inf)
    layer_bottom = np.full((MAX_LAYERS, count), -np.inf)
    layers = np.zeros(count, dtype=np.intp)  # layers started per cell
    column = np.arange(count)
    for r in range(depth):
        top, bottom = span_top[r], span_bottom[r]
        real = np.isfinite(top)
        current = np.maximum(layers - 1, 0)
        joins = real & (layers > 0) & (top >= layer_bottom[current, column] - MERGE_GAP_M)
        # A new layer where the span is apart from the current one (the last slot takes
        # the rest: spans under it fill the gap, the side that lands a fragment sooner).
        opens = real & ~joins
        full = opens & (layers == MAX_LAYERS)
        joins |= full
        opens &= ~full
        slot = np.where(opens, np.minimum(layers, MAX_LAYERS - 1), current)
        c = column[opens]
        layer_top[slot[opens], c] = top[opens]
        layer_bottom[slot[opens], c] = bottom[opens]
        c = column[joins]
        layer_bottom[slot[joins], c] = np.minimum(layer_bottom[slot[joins], c], bottom[joins])
        layers = layers + opens
    # Nothing lies under the lowest layer: it reaches down for ever.
    lowest = layers - 1
    has = lowest >= 0
    layer_bottom[lowest[has], column[has]] = -np.inf
    used = max(int(layers.max()) if count else 0, 1)
    return layer_bottom[:used], layer_top[:used]
