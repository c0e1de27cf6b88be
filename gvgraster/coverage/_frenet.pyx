# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""The compiled part of :mod:`gvgraster.coverage.frenet`.

:func:`nearest_samples`
    The nearest of a curve's samples to each of many points, by a hierarchy
    of capsules along the curve.

:func:`frame_sums`
    A cell's pixels sorted along the edge and the prefix sums of their
    moments, in one pass.
:func:`frenet_project`
    The Newton steps of the Frenet projection
    (:meth:`gvgraster.coverage.frenet.Curve.project`), point by point on the spline's
    polynomial pieces, instead of whole-array B-spline evaluations.
"""

from libc.float cimport DBL_MIN
from libc.math cimport fmod, isfinite, sqrt

import numpy as np


cdef inline Py_ssize_t _seek(const double* xs, Py_ssize_t m, double x, Py_ssize_t at) noexcept nogil:
    """The interval j of increasing ``xs`` (m > 1) with xs[j] <= x < xs[j + 1],
    clamped to 0..m - 2: walked to from ``at`` (the answer for a point near
    x), by halving when it is far."""
    cdef Py_ssize_t lo, hi, mid, steps = 0
    at = min(max(at, 0), m - 2)
    while steps < 16:
        if at > 0 and xs[at] > x:
            at -= 1
        elif at < m - 2 and xs[at + 1] <= x:
            at += 1
        else:
            return at
        steps += 1
    lo, hi = 0, m - 1  # xs[lo] <= x < xs[hi], or the ends
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xs[mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo


cdef inline double _mod(double x, double period) noexcept nogil:
    """``x % period`` as numpy takes it for period > 0 (the sign of the period)."""
    cdef double m = fmod(x, period)
    return m + period if m < 0.0 else m


cdef inline double _wrap(double s, double length, bint closed) noexcept nogil:
    """:meth:`gvgraster.coverage.frenet.Curve.wrap` of one arc length."""
    cdef double w
    if closed:
        w = _mod(s, length)
        return 0.0 if w >= length else w
    return min(max(s, 0.0), length)


cdef struct Spline:
    const double* breaks  # (L + 1,) the knot intervals' ends
    const double* coef  # (L, 4, 2) each interval's power basis: (u - breaks[j])^3, ^2, ^1, ^0
    Py_ssize_t pieces  # L
    bint curved  # degree >= 2
    const double* s_samples  # the arc-length table
    const double* u_samples
    const double* slopes  # (u[j + 1] - u[j]) / (s[j + 1] - s[j]) of its intervals
    Py_ssize_t samples


cdef inline void _frame_at(const Spline* c, double s, Py_ssize_t* hint, Py_ssize_t* piece, double* point,
                           double* tangent, double* kappa) noexcept nogil:
    """gamma(s), tau(s) and kappa(s) as :meth:`gvgraster.coverage.frenet.Curve.evaluate`
    gives them: s (in [0, L]) to the spline's u through the table (``np.interp``;
    on a loop too, u then lies in the spline's base period), then Horner on
    the piece of u (kappa where ``kappa`` is not NULL). ``hint`` and ``piece``
    hold the last table interval and piece of the point, where the search
    for the next starts. The speed |gamma'| is ``sqrt(x*x + y*y)``, where
    Curve.evaluate takes ``hypot``: libm's hypot took 30 % of the
    projection's time, and C libraries may round its last bit each their
    own way, where these three operations are IEEE's. The two differ by
    one unit in the last place at most, far inside what the Newton steps
    leave (see frenet_project)."""
    cdef Py_ssize_t j = _seek(c.s_samples, c.samples, s, hint[0])
    cdef double u, du, speed
    cdef const double* a
    cdef double v[2]
    cdef double d1[2]
    cdef double d2[2]
    cdef int axis
    hint[0] = j
    if s <= c.s_samples[0]:
        u = c.u_samples[0]
    elif s >= c.s_samples[c.samples - 1]:
        u = c.u_samples[c.samples - 1]
    elif s == c.s_samples[j]:
        u = c.u_samples[j]
    else:
        u = c.slopes[j] * (s - c.s_samples[j]) + c.u_samples[j]
    j = _seek(c.breaks, c.pieces + 1, u, piece[0])
    piece[0] = j
    du = u - c.breaks[j]
    a = &c.coef[8 * j]
    for axis in range(2):
        v[axis] = ((a[axis] * du + a[2 + axis]) * du + a[4 + axis]) * du + a[6 + axis]
        d1[axis] = (3.0 * a[axis] * du + 2.0 * a[2 + axis]) * du + a[4 + axis]
        d2[axis] = 6.0 * a[axis] * du + 2.0 * a[2 + axis]
    speed = max(sqrt(d1[0] * d1[0] + d1[1] * d1[1]), DBL_MIN)
    point[0], point[1] = v[0], v[1]
    tangent[0], tangent[1] = d1[0] / speed, d1[1] / speed
    if kappa != NULL:
        kappa[0] = (d1[1] * d2[0] - d1[0] * d2[1]) / (speed * speed * speed) if c.curved else 0.0


def frenet_project(const double[::1] breaks, const double[:, :, ::1] coef, bint closed, bint curved, double length,
                   const double[::1] s_samples, const double[::1] u_samples, const double[:, ::1] xy_samples,
                   const double[:, ::1] tangent_samples, const long long[::1] coarse, const double[:, ::1] q,
                   const long long[::1] nearest, int steps):
    """The projection of :meth:`gvgraster.coverage.frenet.Curve.project`, point
    by point: from the table sample ``coarse[nearest]`` of every point of
    ``q`` (Q, 2) (the nearest of the coarse samples ``coarse``), one step
    along its tangent, then ``steps`` Newton steps on
    ``(q - gamma(s)) . tau(s) = 0``, the offset from that sample's arc
    length kept between the neighbouring coarse samples'; then (s, r) there.
    The curve is the spline of its power basis (``breaks``, ``coef``
    (L, 4, 2); degree >= 2 when ``curved``) read through the arc-length
    table."""
    cdef Spline c
    c.breaks, c.coef, c.pieces, c.curved = &breaks[0], &coef[0, 0, 0], coef.shape[0], curved
    c.s_samples, c.u_samples, c.samples = &s_samples[0], &u_samples[0], s_samples.shape[0]
    cdef Py_ssize_t nq = q.shape[0], nc = coarse.shape[0], i, j, at, piece = 0
    slopes_ = np.empty(c.samples)
    cdef double[::1] slopes = slopes_
    for j in range(c.samples - 1):  # the divisions of np.interp's, made once
        slopes[j] = (u_samples[j + 1] - u_samples[j]) / (s_samples[j + 1] - s_samples[j])
    c.slopes = &slopes[0]
    cdef int step
    s_ = np.empty(nq)
    r_ = np.empty(nq)
    cdef double[::1] s_out = s_
    cdef double[::1] r_out = r_
    cdef double point[2]
    cdef double tangent[2]
    cdef double kappa, dx, dy, r, x, moved, start, lo, hi
    with nogil:
        for i in range(nq):
            j = nearest[i]
            at = coarse[j]
            start = s_samples[at]
            lo = s_samples[coarse[max(j - 1, 0)]] - start
            hi = s_samples[coarse[min(j + 1, nc - 1)]] - start
            if closed:  # the coarse samples cover [0, L); the neighbours wrap around
                if j == 0:
                    lo = s_samples[coarse[nc - 1]] - length
                if j == nc - 1:
                    hi = length - start
            x = (q[i, 0] - xy_samples[at, 0]) * tangent_samples[at, 0] \
                + (q[i, 1] - xy_samples[at, 1]) * tangent_samples[at, 1]
            x = min(max(x, lo), hi)
            for step in range(steps):
                _frame_at(&c, _wrap(start + x, length, closed), &at, &piece, point, tangent, &kappa)
                dx, dy = q[i, 0] - point[0], q[i, 1] - point[1]
                r = dx * tangent[1] - dy * tangent[0]  # v = (tau_y, -tau_x)
                moved = min(max(x + (dx * tangent[0] + dy * tangent[1]) / max(1.0 - r * kappa, 0.1), lo), hi)
                if moved == x:  # a fixed point: the steps left would give x again (the hints change no result)
                    break
                x = moved
            s_out[i] = _wrap(start + x, length, closed)
            _frame_at(&c, s_out[i], &at, &piece, point, tangent, NULL)
            r_out[i] = (q[i, 0] - point[0]) * tangent[1] - (q[i, 1] - point[1]) * tangent[0]
    return s_, r_


cdef inline double _to_segment2(double px, double py, double ax, double ay, double bx, double by) noexcept nogil:
    """The squared distance of point p to the segment a-b (a point when a == b)."""
    cdef double dx = bx - ax, dy = by - ay, length2 = dx * dx + dy * dy, f = 0.0
    if length2 > 0.0:
        f = min(max(((px - ax) * dx + (py - ay) * dy) / length2, 0.0), 1.0)
    dx, dy = px - ax - f * dx, py - ay - f * dy
    return dx * dx + dy * dy


cdef enum:
    _BRANCH = 8  # samples of a leaf, and children of a node of the hierarchy
    _TILE = 8  # a tile's side, in spacings of the points (see nearest_samples)
    _ONE_BY_ONE = 256  # fewer points than this are looked up one by one


cdef struct Runs:  # the hierarchy of capsules over a curve's samples (see nearest_samples)
    const double* xy  # (m, 2) the samples
    Py_ssize_t m, levels
    const long long* span  # (levels,) samples of a run at each level
    const long long* offset  # (levels + 1,) the first run of each level in radius
    const double* radius  # every run's capsule radius
    long long* stack  # (level, run) pairs still to open


cdef inline bint _ruled_out(const Runs* h, Py_ssize_t depth, Py_ssize_t node, double qx, double qy,
                            double reach) noexcept nogil:
    """Whether no sample of run ``node`` of level ``depth`` is within ``reach`` of q."""
    cdef Py_ssize_t lo = node * h.span[depth], hi = min((node + 1) * h.span[depth], h.m) - 1
    cdef double bound = reach + h.radius[h.offset[depth] + node]
    return _to_segment2(qx, qy, h.xy[2 * lo], h.xy[2 * lo + 1], h.xy[2 * hi], h.xy[2 * hi + 1]) > bound * bound


cdef inline Py_ssize_t _push_children(const Runs* h, Py_ssize_t depth, Py_ssize_t node, Py_ssize_t top) noexcept nogil:
    """Push the runs of level ``depth - 1`` inside run ``node`` (the last first,
    so that they are opened in order); the new top of the stack."""
    cdef Py_ssize_t lo = node * h.span[depth], hi = min((node + 1) * h.span[depth], h.m) - 1, k
    for k in range(min(_BRANCH, (hi - lo) // h.span[depth - 1] + 1) - 1, -1, -1):
        h.stack[top], h.stack[top + 1] = depth - 1, node * _BRANCH + k
        top += 2
    return top


cdef inline Py_ssize_t _push_roots(const Runs* h) noexcept nogil:
    cdef Py_ssize_t top = 0, node
    for node in range(h.offset[h.levels] - h.offset[h.levels - 1] - 1, -1, -1):
        h.stack[top], h.stack[top + 1] = h.levels - 1, node
        top += 2
    return top


cdef Py_ssize_t _search(const Runs* h, double qx, double qy, Py_ssize_t best, double reach,
                        long long* out) noexcept nogil:
    """Without ``out``: the nearest sample to q, the first of equally near
    ones, searched from the sample ``best`` (the answer for a point near q).
    With ``out``: the samples within ``reach`` of q, in order, into
    ``out``; how many."""
    cdef Py_ssize_t top = _push_roots(h), depth, node, j, lo, hi, n = 0
    cdef double best2 = 0.0, d2
    if out == NULL:
        best2 = (qx - h.xy[2 * best]) ** 2 + (qy - h.xy[2 * best + 1]) ** 2
        reach = sqrt(best2) * (1.0 + 1e-12)
    while top:
        top -= 2
        depth, node = h.stack[top], h.stack[top + 1]
        if _ruled_out(h, depth, node, qx, qy, reach):
            continue
        if depth:
            top = _push_children(h, depth, node, top)
            continue
        lo, hi = node * _BRANCH, min((node + 1) * _BRANCH, h.m) - 1
        for j in range(lo, hi + 1):
            d2 = (qx - h.xy[2 * j]) ** 2 + (qy - h.xy[2 * j + 1]) ** 2
            if out != NULL:
                if d2 <= reach * reach:
                    out[n] = j
                    n += 1
            elif d2 < best2 or (d2 == best2 and j < best):
                best2, best = d2, j
                reach = sqrt(best2) * (1.0 + 1e-12)
    return best if out == NULL else n


def nearest_samples(const double[:, ::1] samples, const double[:, ::1] q):
    """The index of the nearest of ``samples`` (M, 2), points in order
    along a curve, to every point of ``q`` (Q, 2); of equally near ones the
    first: the exact nearest, like a k-d tree's, found faster for the
    pixels of a wide cell, far from its curve.

    The samples are grouped into runs of 8 consecutive ones, those into
    runs of 8 runs, and so on: every run is bounded by a capsule, the
    segment from its first to its last sample and the greatest distance of
    its samples from it, so that no sample of the run is nearer to a point
    than the point's distance to the segment less that radius; a search
    opens only the runs that this bound cannot rule out.

    The points are dealt into square tiles, about 8 of their spacings wide
    (``sqrt(area of their bounding box / Q)``). A tile's candidates are the
    samples that can be the nearest to a point of it: with k the nearest
    sample to its centre c and h its half-diagonal, every point p of it has
    ``d(p, nearest) <= d(p, k) <= d(c, k) + h``, so its nearest sample lies
    within ``d(c, k) + 2 h`` of c; of those, a sample j stays if ``d(p, j)
    <= d(p, k)`` somewhere in the tile (``d(p, j)^2 - d(p, k)^2`` is linear
    in p: its least value is at a corner). A point then takes the nearest
    of its tile's candidates (they are in order: the first of equally near
    ones), with the distances the exact search compares; both tests keep a
    margin for rounding, so the answer is the exact one. Fewer than 256
    points are looked up one by one."""
    cdef Py_ssize_t m = samples.shape[0], nq = q.shape[0], i, k, j, lo, hi, node, best, tile, n_near, n_cand
    cdef Py_ssize_t levels, tx, ty, ntx, nty, first
    cdef double bound, width, x0, y0, x1, y1, side, half, diag, cx, cy, kx, ky, reach, gap, tol, d2, best2
    out = np.zeros(nq, np.int64)
    if m == 0 or nq == 0:
        return out
    cdef long long[::1] found = out
    # the hierarchy: level l has runs of _BRANCH ** (l + 1) samples; its capsules' radii
    spans = []
    span = _BRANCH
    while True:
        spans.append(span)
        if span >= m:
            break
        span *= _BRANCH
    levels = len(spans)
    cdef long long[::1] span_of = np.array(spans, np.int64)
    offsets = np.zeros(levels + 1, np.int64)
    for k in range(levels):
        offsets[k + 1] = offsets[k] + (m + spans[k] - 1) // spans[k]
    cdef long long[::1] offset = offsets
    radius_ = np.zeros(offsets[levels])
    cdef double[::1] radius = radius_
    width = 0.0
    for k in range(m):
        width = max(width, abs(samples[k, 0]), abs(samples[k, 1]))
    cdef double slack = 1e-12 * max(width, 1.0)  # for the rounding of the distances
    with nogil:
        for k in range(levels):
            for node in range(offset[k + 1] - offset[k]):
                lo, hi = node * span_of[k], min((node + 1) * span_of[k], m) - 1
                bound = 0.0
                for j in range(lo, hi + 1):
                    bound = max(bound, sqrt(_to_segment2(samples[j, 0], samples[j, 1], samples[lo, 0],
                                                         samples[lo, 1], samples[hi, 0], samples[hi, 1])))
                radius[offset[k] + node] = bound + slack
    # (level, node) pairs, flat: the roots, then at most _BRANCH children a level
    stack_ = np.zeros(2 * (offsets[levels] - offsets[levels - 1] + levels * _BRANCH), np.int64)
    cdef long long[::1] stack = stack_
    cdef Runs h
    h.xy, h.m, h.levels, h.span, h.offset = &samples[0, 0], m, levels, &span_of[0], &offset[0]
    h.radius, h.stack = &radius[0], &stack[0]

    x0, y0 = np.min(q[:, 0]), np.min(q[:, 1])
    x1, y1 = np.max(q[:, 0]), np.max(q[:, 1])
    side = _TILE * sqrt((x1 - x0) * (y1 - y0) / nq)
    if side == 0.0:
        side = _TILE * max(x1 - x0, y1 - y0) / nq
    if nq < _ONE_BY_ONE or not (side > 0.0 and isfinite(side)):  # (no extent, or none that a float holds)
        best = 0
        with nogil:
            for i in range(nq):
                best = _search(&h, q[i, 0], q[i, 1], best, 0.0, NULL)
                found[i] = best
        return out

    # the points by tile, tiles in raster order
    ntx, nty = int((x1 - x0) / side) + 1, int((y1 - y0) / side) + 1
    tile_of = (np.minimum(((np.asarray(q[:, 1]) - y0) / side).astype(np.int64), nty - 1) * ntx
               + np.minimum(((np.asarray(q[:, 0]) - x0) / side).astype(np.int64), ntx - 1))
    by_tile_ = np.argsort(tile_of, kind="stable")
    cdef long long[::1] by_tile = by_tile_
    cdef long long[::1] tiles = tile_of[by_tile_]
    near_ = np.empty(m, np.int64)
    cand_ = np.empty(m, np.int64)
    cdef long long[::1] near = near_
    cdef long long[::1] cand = cand_
    half = 0.5 * side * (1.0 + 1e-9) + slack  # the tile's half-width, widened for the rounding of its points'
    diag = sqrt(2.0) * half
    best = 0
    with nogil:
        first = 0
        while first < nq:
            tile = tiles[first]
            ty, tx = tile // ntx, tile % ntx
            cx, cy = x0 + (tx + 0.5) * side, y0 + (ty + 0.5) * side
            best = _search(&h, cx, cy, best, 0.0, NULL)
            kx, ky = samples[best, 0], samples[best, 1]
            reach = (sqrt((cx - kx) ** 2 + (cy - ky) ** 2) + 2.0 * diag) * (1.0 + 1e-9) + slack
            tol = 1e-9 * reach * reach + slack
            n_near = _search(&h, cx, cy, 0, reach, &near[0])
            n_cand = 0
            for k in range(n_near):
                j = near[k]
                gap = ((cx - samples[j, 0]) ** 2 + (cy - samples[j, 1]) ** 2 - (cx - kx) ** 2 - (cy - ky) ** 2
                       - 2.0 * half * (abs(samples[j, 0] - kx) + abs(samples[j, 1] - ky)))
                if gap <= tol:
                    cand[n_cand] = j
                    n_cand += 1
            while first < nq and tiles[first] == tile:
                i = by_tile[first]
                j = cand[0]
                best2 = (q[i, 0] - samples[j, 0]) ** 2 + (q[i, 1] - samples[j, 1]) ** 2
                for k in range(1, n_cand):
                    d2 = (q[i, 0] - samples[cand[k], 0]) ** 2 + (q[i, 1] - samples[cand[k], 1]) ** 2
                    if d2 < best2:
                        best2, j = d2, cand[k]
                found[i] = j
                first += 1
    return out


def frame_sums(const long long[::1] order, const double[::1] s, const double[::1] r, const double[::1] phi,
               const double[:, ::1] points, double cx, double cy, double area):
    """What :func:`gvgraster.coverage.frenet.build_cell_frame` keeps of a cell's
    pixels in the order ``order`` (N,): their ``s``, ``r`` and ``phi`` in
    that order, and the prefix sums (N + 1,), with a leading zero, of
    ``m``, ``m s``, ``m s s``, ``m x``, ``m x s``, ``m y``, ``m y s``,
    ``m (x x + y y)``, ``m r``, ``m r s`` and ``m r r``, where ``m = phi
    area`` and (x, y) is the point less (cx, cy): each product and sum
    rounded as numpy's would be (``np.cumsum`` adds in order)."""
    cdef Py_ssize_t n = order.shape[0], i, k, q
    out = np.empty((3, n)), np.empty((11, n + 1))
    cdef double[:, ::1] sorted_ = out[0]
    cdef double[:, ::1] cum = out[1]
    cdef double m, si, ri, x, y, v[11]
    cdef double* row[11]
    cdef double* out_s = &sorted_[0, 0]
    cdef double* out_r = &sorted_[1, 0]
    cdef double* out_phi = &sorted_[2, 0]
    for q in range(11):
        row[q] = &cum[q, 0]
    with nogil:
        for q in range(11):
            row[q][0] = 0.0
        for i in range(n):
            k = order[i]
            si, ri, x, y = s[k], r[k], points[k, 0] - cx, points[k, 1] - cy
            m = phi[k] * area
            out_s[i], out_r[i], out_phi[i] = si, ri, phi[k]
            v[0] = m
            v[1] = m * si
            v[2] = v[1] * si
            v[3] = m * x
            v[4] = v[3] * si
            v[5] = m * y
            v[6] = v[5] * si
            v[7] = m * (x * x + y * y)
            v[8] = m * ri
            v[9] = v[8] * si
            v[10] = v[8] * ri
            if i == 0:  # as np.cumsum has it: the value itself (a -0.0 stays -0.0)
                for q in range(11):
                    row[q][1] = v[q]
            else:
                for q in range(11):
                    row[q][i + 1] = row[q][i] + v[q]
    return out
