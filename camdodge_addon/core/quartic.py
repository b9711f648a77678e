"""The earliest time a quartic reaches zero on an interval, for many rows at once.

``earliest_entry`` is the collision prospect's solver (``core.prospect``): the squared
distance test of a parabola against a growing sphere or cone is a quartic in tau. Exact to
better than 1e-9 s, vectorized over the rows; its cost in a frame handler is the count of
numpy calls, so the rows are screened first (Bernstein bounds) and the rest solved together.
Only numpy is imported.
"""

import numpy as np

_NEWTON_MAX_ITERATIONS = 60
_NEWTON_TOLERANCE_S = 1e-9  # step size at exit (s); the error left is far smaller


def _poly(a4, a3, a2, a1, a0, t):
    return (((a4 * t + a3) * t + a2) * t + a1) * t + a0


def _critical_points(a4, a3, a2, a1):
    """Ascending critical points (c_lo, c_mid, c_hi) of a4 t^4 + a3 t^3 + a2 t^2 + a1 t + a0.

    a4 is one scalar for all rows (it is |g|^2/4). With a4 > 0 these are the cubic's roots in
    closed form (three real: min, max, min; one real: the minimum repeated). With a4 == 0 (zero
    gravity, so a3 == 0 too) the quadratic's vertex when it opens upward, else NaN.
    """
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        if a4 == 0.0:
            vertex = np.where(a2 > 0.0, -a1 / (2.0 * a2), np.nan)
            return vertex, vertex, vertex
        # Monic cubic t^3 + b t^2 + c t + d = f'(t) / (4 a4), depressed with t = y - b/3.
        inv = 1.0 / (4.0 * a4)
        b = 3.0 * a3 * inv
        c = 2.0 * a2 * inv
        d = a1 * inv
        b3 = b / 3.0
        p = c - b * b3
        q = (2.0 * b3 * b3 - c) * b3 + d
        half_q = 0.5 * q
        third_p = p / 3.0
        delta = half_q * half_q + third_p * third_p * third_p
        # One real root (delta > 0): u^3 = -q/2 - sign(q) sqrt(delta), y = u - p/(3u).
        u = np.cbrt(-half_q - np.copysign(np.sqrt(np.maximum(delta, 0.0)), q))
        single = np.where(u != 0.0, u - third_p / u, 0.0) - b3
        # Three real roots (delta <= 0, p <= 0): trigonometric form, already in order.
        m = 2.0 * np.sqrt(np.maximum(-third_p, 0.0))
        cos_arg = np.clip(np.where(p < 0.0, -half_q / (-third_p * np.sqrt(-third_p)), 1.0), -1, 1)
        cos3 = np.cos(np.arccos(cos_arg) / 3.0)
        sin3 = np.sqrt(np.maximum(1.0 - cos3 * cos3, 0.0))
        half_sqrt3 = 0.8660254037844386
        y_hi = m * cos3
        y_mid = m * (-0.5 * cos3 + half_sqrt3 * sin3)
        y_lo = m * (-0.5 * cos3 - half_sqrt3 * sin3)
        three = delta <= 0.0
        c_lo = np.where(three, y_lo - b3, single)
        c_mid = np.where(three, y_mid - b3, single)
        c_hi = np.where(three, y_hi - b3, single)
    return c_lo, c_mid, c_hi


def earliest_entry(a4, a3, a2, a1, a0, lo, hi):
    """Earliest t in [lo, hi] with a4 t^4 + a3 t^3 + a2 t^2 + a1 t + a0 <= 0, else +inf.

    a4 is a scalar >= 0 shared by all rows (a4 == 0 needs a3 == 0); the other arguments are
    (K,) arrays, lo may also be a scalar. Rows with lo > hi have no interval and return +inf.
    Exact to better than 1e-9 in t: a safeguarded, cubically convergent Newton-type iteration
    inside a bracket on which the polynomial is monotone.
    """
    a4 = float(a4)
    result = np.full(a0.shape, np.inf)
    lo = np.broadcast_to(np.asarray(lo, dtype=np.float64), a0.shape)
    # Screen: the Bernstein coefficients of the polynomial on [lo, hi] bound it from below, so
    # rows whose coefficients are all positive cannot reach zero. Most rows stop here.
    h = hi - lo
    if not lo.any():
        c0, c1, c2, c3 = a0, a1 * h, a2 * h, a3 * h
    else:  # Taylor coefficients at lo
        c0 = _poly(a4, a3, a2, a1, a0, lo)
        c1 = (((4.0 * a4 * lo + 3.0 * a3) * lo + 2.0 * a2) * lo + a1) * h
        c2 = ((6.0 * a4 * lo + 3.0 * a3) * lo + a2) * h
        c3 = (4.0 * a4 * lo + a3) * h
    # c_k = (Taylor coefficient k) * h^k; the Bernstein coefficients of degree 4 are
    # b0 = c0, b1 = c0 + c1/4, b2 = c0 + c1/2 + c2/6, b3 = c0 + 3c1/4 + c2/2 + c3/4, b4 = sum.
    c2 *= h
    c3 *= h
    c3 *= h
    b = c1 * 0.25
    b += c0
    lowest = np.minimum(c0, b)
    b += c1 * 0.25
    b += c2 * (1.0 / 6.0)
    np.minimum(lowest, b, out=lowest)
    b += c1 * 0.25
    b += c2 * (1.0 / 3.0)
    b += c3 * 0.25
    np.minimum(lowest, b, out=lowest)
    b += c1 * 0.25
    b += c2 * 0.5
    b += c3 * 0.75
    h2 = h * h
    h2 *= h2
    h2 *= a4
    b += h2
    np.minimum(lowest, b, out=lowest)
    maybe = lowest <= 0.0
    maybe &= h >= 0.0
    idx = np.flatnonzero(maybe)
    if idx.size:
        result[idx] = _solve_screened(a4, a3[idx], a2[idx], a1[idx], a0[idx], lo[idx], hi[idx])
    return result


def _solve_screened(a4, a3, a2, a1, a0, lo, hi):
    """earliest_entry for rows with a valid interval (lo <= hi) that passed the screen."""
    result = np.full(a0.shape, np.inf)
    # The polynomial is monotone between consecutive knots lo <= c1 <= c2 <= c3 <= hi: all
    # five knots of every row in one (5, K) evaluation (a frame handler's cost is the count
    # of numpy calls, not their length).
    critical = np.array(_critical_points(a4, a3, a2, a1))
    critical = np.where(np.isnan(critical), lo, critical)
    knots = np.concatenate([lo[None], np.minimum(np.maximum(critical, lo), hi), hi[None]])
    values = _poly(a4, a3, a2, a1, a0, knots)
    inside = values <= 0.0
    inside_now = inside[0]
    result[inside_now] = lo[inside_now]
    # The first knot inside: the entry lies between it and the knot before (outside).
    first = np.argmax(inside[1:], axis=0) + 1
    todo = np.flatnonzero(inside[1:].any(axis=0) & ~inside_now)
    if todo.size:
        after = first[todo]
        lft, rgt = knots[after - 1, todo], knots[after, todo]
        vl, vr = values[after - 1, todo], values[after, todo]
        # Start from the secant through the bracket ends (vl > 0 >= vr).
        start = lft + (rgt - lft) * (vl / (vl - vr))
        result[todo] = _bracketed_newton(
            a4, a3[todo], a2[todo], a1[todo], a0[todo], lft, rgt, start
        )
    return result


def _bracketed_newton(a4, a3, a2, a1, a0, left, right, start):
    """Root of a polynomial that is > 0 at ``left``, <= 0 at ``right``, monotone between.

    Each step solves the local quadratic (second-order Taylor) model instead of the tangent:
    cubic convergence, and no slow crawl toward roots next to a minimum (grazing fragments,
    where plain Newton halves its step each iteration). Steps leaving the bracket bisect.
    """
    root = np.empty_like(left)
    active = np.arange(left.size)
    t = start
    b3, b2 = 3.0 * a3, 2.0 * a2  # derivative coefficients
    c4, c3 = 6.0 * a4, 3.0 * a3  # half second derivative: c4 t^2 + c3 t + a2
    with np.errstate(invalid="ignore", divide="ignore"):
        for _ in range(_NEWTON_MAX_ITERATIONS):
            value = (((a4 * t + a3) * t + a2) * t + a1) * t + a0
            slope = (((4.0 * a4) * t + b3) * t + b2) * t + a1
            half_curve = (c4 * t + c3) * t + a2
            outside = value > 0.0
            np.copyto(left, t, where=outside)
            np.copyto(right, t, where=~outside)
            # Smallest root of value + slope*d + half_curve*d^2 (Newton if it has none).
            disc = np.sqrt(slope * slope - 4.0 * value * half_curve)
            step = 2.0 * value / (slope + np.copysign(disc, slope))
            step = np.where(np.isfinite(step), step, value / slope)
            t_next = t - step
            done = np.abs(step) <= _NEWTON_TOLERANCE_S
            done |= right - left <= _NEWTON_TOLERANCE_S
            usable = (t_next >= left) & (t_next <= right)
            t = np.where(usable, t_next, 0.5 * (left + right))
            if done.any():
                # Never report a time before the entry: the right end is inside.
                root[active[done]] = np.minimum(np.maximum(t[done], left[done]), right[done])
                keep = ~done
                if not keep.any():
                    active = active[keep]
                    break
                active, t, left, right = active[keep], t[keep], left[keep], right[keep]
                a3, a2, a1, a0 = a3[keep], a2[keep], a1[keep], a0[keep]
                b3, b2, c3 = b3[keep], b2[keep], c3[keep]
    if active.size:  # iteration cap reached: the bracket is still a valid answer
        root[active] = right
    return root
