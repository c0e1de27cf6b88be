# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""The compiled part of :mod:`gvgraster.coverage.frenet`.

:func:`frenet_project`
    The Newton steps of the Frenet projection
    (:meth:`gvgraster.coverage.frenet.Curve.project`), point by point on the spline's
    polynomial pieces, instead of whole-array B-spline evaluations.
"""

from libc.float cimport DBL_MIN
from libc.math cimport fmod, hypot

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
    Py_ssize_t samples


cdef inline void _frame_at(const Spline* c, double s, Py_ssize_t* hint, Py_ssize_t* piece, double* point,
                           double* tangent, double* kappa) noexcept nogil:
    """gamma(s), tau(s) and kappa(s) as :meth:`gvgraster.coverage.frenet.Curve.evaluate`
    gives them: s (in [0, L]) to the spline's u through the table (``np.interp``;
    on a loop too, u then lies in the spline's base period), then Horner on
    the piece of u. ``hint`` and ``piece`` hold the last table
    interval and piece of the point, where the search for the next starts."""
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
        u = (c.u_samples[j + 1] - c.u_samples[j]) / (c.s_samples[j + 1] - c.s_samples[j]) * (s - c.s_samples[j]) \
            + c.u_samples[j]
    j = _seek(c.breaks, c.pieces + 1, u, piece[0])
    piece[0] = j
    du = u - c.breaks[j]
    a = &c.coef[8 * j]
    for axis in range(2):
        v[axis] = ((a[axis] * du + a[2 + axis]) * du + a[4 + axis]) * du + a[6 + axis]
        d1[axis] = (3.0 * a[axis] * du + 2.0 * a[2 + axis]) * du + a[4 + axis]
        d2[axis] = 6.0 * a[axis] * du + 2.0 * a[2 + axis]
    speed = max(hypot(d1[0], d1[1]), DBL_MIN)
    point[0], point[1] = v[0], v[1]
    tangent[0], tangent[1] = d1[0] / speed, d1[1] / speed
    kappa[0] = (d1[1] * d2[0] - d1[0] * d2[1]) / (speed * speed * speed) if c.curved else 0.0


def frenet_project(const double[::1] breaks, const double[:, :, ::1] coef, bint closed, bint curved, double length,
                   const double[::1] s_samples, const double[::1] u_samples, const double[:, ::1] q,
                   const double[::1] start, const long long[::1] hint, const double[::1] off,
                   const double[::1] lo, const double[::1] hi, int steps):
    """The Newton steps of :meth:`gvgraster.coverage.frenet.Curve.project`, point by
    point: from arc length ``start + off`` (Q,) (``start`` that of the table
    sample ``hint``), ``steps`` steps on ``(q - gamma(s)) . tau(s) = 0``
    with the offset kept in ``[lo, hi]``, then (s, r) there. The curve is
    the spline of its power basis (``breaks``, ``coef`` (L, 4, 2); degree
    >= 2 when ``curved``) read through the arc-length table."""
    cdef Spline c
    c.breaks, c.coef, c.pieces, c.curved = &breaks[0], &coef[0, 0, 0], coef.shape[0], curved
    c.s_samples, c.u_samples, c.samples = &s_samples[0], &u_samples[0], s_samples.shape[0]
    cdef Py_ssize_t nq = q.shape[0], i, at, piece = 0
    cdef int step
    s_ = np.empty(nq)
    r_ = np.empty(nq)
    cdef double[::1] s_out = s_
    cdef double[::1] r_out = r_
    cdef double point[2]
    cdef double tangent[2]
    cdef double kappa, dx, dy, r, x
    with nogil:
        for i in range(nq):
            x = off[i]
            at = hint[i]
            for step in range(steps):
                _frame_at(&c, _wrap(start[i] + x, length, closed), &at, &piece, point, tangent, &kappa)
                dx, dy = q[i, 0] - point[0], q[i, 1] - point[1]
                r = dx * tangent[1] - dy * tangent[0]  # v = (tau_y, -tau_x)
                x = min(max(x + (dx * tangent[0] + dy * tangent[1]) / max(1.0 - r * kappa, 0.1), lo[i]), hi[i])
            s_out[i] = _wrap(start[i] + x, length, closed)
            _frame_at(&c, s_out[i], &at, &piece, point, tangent, &kappa)
            r_out[i] = (q[i, 0] - point[0]) * tangent[1] - (q[i, 1] - point[1]) * tangent[0]
    return s_, r_
