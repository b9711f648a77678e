"""Which boxes of one set overlap which boxes of another: a uniform grid, no tree.

Both sets are entered into the buckets of one grid that their boxes touch; the pairs that
share a bucket are the candidates, and the exact box test keeps the real ones. With a
bucket about the size of the smaller boxes the work is proportional to the number of
boxes plus the number of overlapping pairs, not to their product.
"""

import numpy as np


def _bucket_range(low, high, origin, step, shape):
    lo = np.clip(np.floor((low - origin) / step).astype(np.int64), 0, shape - 1)
    hi = np.clip(np.floor((high - origin) / step).astype(np.int64), 0, shape - 1)
    return lo, hi


def _bucket_entries(lo, hi, shape):
    """(owner, bucket) for every grid bucket in each box's bucket range [lo, hi]."""
    span = hi - lo + 1
    count = span.prod(axis=1)
    owner = np.repeat(np.arange(len(lo)), count)
    local = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    lo, span = np.take(lo, owner, 0), np.take(span, owner, 0)
    ix = lo[:, 0] + local % span[:, 0]
    rest = local // span[:, 0]
    iy = lo[:, 1] + rest % span[:, 1]
    iz = lo[:, 2] + rest // span[:, 1]
    return owner, (ix * shape[1] + iy) * shape[2] + iz


def overlapping_pairs(low_a, high_a, low_b, high_b, max_buckets=128):
    """Index pairs (i, j), sorted by i, where box a_i and box b_j overlap (touching too).

    The bucket edge is a quarter of the median ``a`` box or the median ``b`` box, whichever
    is larger. A pair sharing several buckets is reported in one of them only: the first
    bucket of the two ranges' overlap.
    """
    low_a, high_a = np.asarray(low_a, float), np.asarray(high_a, float)
    low_b, high_b = np.asarray(low_b, float), np.asarray(high_b, float)
    if not len(low_a) or not len(low_b):
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    origin = np.minimum(low_a.min(axis=0), low_b.min(axis=0))
    extent = np.maximum(high_a.max(axis=0), high_b.max(axis=0)) - origin
    size_a = np.median((high_a - low_a).max(axis=1)) / 4
    size_b = np.median((high_b - low_b).max(axis=1))
    step = max(size_a, size_b, float(extent.max()) / max_buckets, 1e-300)
    shape = np.maximum(np.ceil(extent / step).astype(np.int64), 1)
    lo_a, hi_a = _bucket_range(low_a, high_a, origin, step, shape)
    lo_b, hi_b = _bucket_range(low_b, high_b, origin, step, shape)
    owner_a, bucket_a = _bucket_entries(lo_a, hi_a, shape)
    owner_b, bucket_b = _bucket_entries(lo_b, hi_b, shape)
    order = np.argsort(bucket_b, kind="stable")
    bucket_b, owner_b = bucket_b[order], owner_b[order]
    start = np.searchsorted(bucket_b, bucket_a, side="left")
    count = np.searchsorted(bucket_b, bucket_a, side="right") - start
    a = np.repeat(owner_a, count)
    bucket = np.repeat(bucket_a, count)
    local = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    b = owner_b[np.repeat(start, count) + local]
    cell = np.stack([bucket // (shape[1] * shape[2]), bucket // shape[2] % shape[1],
                     bucket % shape[2]], axis=1)  # fmt: skip
    # Rows gathered with np.take: numpy's fancy indexing of (n, 3) arrays costs ~4x.
    first = np.all(cell == np.maximum(np.take(lo_a, a, 0), np.take(lo_b, b, 0)), axis=1)
    a, b = a[first], b[first]
    real = np.all(
        (np.take(low_a, a, 0) <= np.take(high_b, b, 0))
        & (np.take(low_b, b, 0) <= np.take(high_a, a, 0)),
        axis=1,
    )
    a, b = a[real], b[real]
    order = np.argsort(a, kind="stable")
    return a[order], b[order]
