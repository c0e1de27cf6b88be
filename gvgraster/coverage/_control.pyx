# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""The compiled step of :func:`gvgraster.coverage.control.run_coverage`.

:class:`Cells` holds the frames of a run's cells, and its robots' order
along s and search hints. A step of all robots of all cells is

1. :meth:`Cells.regions` at the current state: each robot's region, its term
   of the cost H, the spread mass sums of its targets, and the curve at it;
2. :meth:`Cells.candidates`: the targets and the nine candidate states of
   each robot (see the module notes of :mod:`gvgraster.coverage.control`),
   their positions and, under law (5), whether they come no farther from the
   mass centre;

the caller tests the candidates with the cells' ``inside`` and keeps each
robot's first that passes.

Each quantity is computed with the operations, in the order, of the numpy
code of :func:`~gvgraster.coverage.control.coverage_step` and
:func:`~gvgraster.coverage.control.cell_cost`, so the results are the same to
the last bit: the curve as scipy's ``BSpline`` evaluates it (the parameter of
an arc length as ``np.interp`` gives it, then de Boor's recursion, scipy's
``_deBoor_D``), sums over s-intervals from the same prefix sums. The one
operation whose rounding depends on numpy's build, ``speed**3`` (a vectorised
pow), is left to numpy.

What a step waits for is memory: a few reads in the prefix sums (of millions
of pixels) per bound of a region. A bound between two robots' regions is
located once, for both; the binary searches start from each robot's answers
of the step before (robots move little) and take a probe or two; and all the
bounds of a cell are located before their sums are read, the reads asked for
(prefetched) as soon as they are known, so that they overlap.
"""

from libc.float cimport DBL_MIN
from libc.math cimport INFINITY, NAN, floor, fmod, hypot
from libc.stdlib cimport free, malloc

import numpy as np

cdef extern from *:
    """
    #if defined(__GNUC__)
    #define GVG_PREFETCH(p) __builtin_prefetch(p)
    #else
    #define GVG_PREFETCH(p) ((void)0)
    #endif
    """
    void _prefetch "GVG_PREFETCH"(const void* p) noexcept nogil

# the prefix sums of a cell, in this order (CellFrame's cum_* attributes)
CUMS = ("cum_m", "cum_ms", "cum_ms2", "cum_mx", "cum_mxs", "cum_my", "cum_mys", "cum_mq2", "cum_mr", "cum_mrs")
cdef enum:
    M, MS, MS2, MX, MXS, MY, MYS, MQ2, MR, MRS, NCUM
# what regions() leaves for candidates(), per robot: the region's bounds, its
# spread mass and moments (m x, m y; law "rewritten": m s), gamma, the tangent
# and the curvature's numerator at the robot, and its position
cdef enum:
    W_LO, W_HI, W_MASS, W_M1, W_M2, W_GX, W_GY, W_TX, W_TY, W_KNUM, W_PX, W_PY, NWORK
# a robot's search hints (answers of the last step): the three pixel searches
# of the upper bound of its region (x + w/2, x - w/2, x; and of the lower one,
# for the first robot of a cell), the four of its slab (law "rewritten"), and
# the curve's: its table and the pieces of its three splines
cdef enum:
    H_UPPER = 0
    H_LOWER = 3
    H_SLAB = 6
    H_CURVE = 10
    NHINT = 14

cdef enum:
    NCAND = 9  # candidates per robot and step


cdef struct Spline:
    const double* t  # knots (nt,)
    const double* c  # coefficients (at least nt - k - 1, 2)
    Py_ssize_t nt
    int k
    bint periodic


cdef struct Cell:
    bint closed
    bint curved  # degree >= 2: the curvature is not 0
    double length, res, tiny, cx, cy, bin_width
    Py_ssize_t n, nb, samples
    const double* s  # the pixels' sorted s (n,)
    const double* cum[NCUM]  # (n + 1,) each
    const double* eps_lo
    const double* eps_hi
    const double* s_samples
    const double* u_samples
    Spline g[3]  # gamma(u), its first and second derivatives


cdef struct Bound:
    # a bound x of an s-interval, located among the pixels: x = n L + z on a
    # loop (n = 0 on an open edge), and the first pixel i with s_i >= z
    double x, n, z
    Py_ssize_t i


# ---------------------------------------------------------------------------
# numpy's elementwise operations, as numpy rounds them


cdef inline double _max(double a, double b) noexcept nogil:
    """np.maximum and np.clip's lower bound."""
    return a if (a >= b or a != a) else b


cdef inline double _min(double a, double b) noexcept nogil:
    return a if (a <= b or a != a) else b


cdef inline double _mod(double x, double period) noexcept nogil:
    """``x % period`` as numpy takes it for period > 0."""
    cdef double m = fmod(x, period)
    if m == 0.0:
        return 0.0
    return m + period if m < 0.0 else m


cdef inline double _wrap(const Cell* c, double s) noexcept nogil:
    """:meth:`gvgraster.coverage.frenet.Curve.wrap` of one arc length."""
    cdef double w
    if c.closed:
        w = _mod(s, c.length)
        return 0.0 if w >= c.length else w
    return _min(_max(s, 0.0), c.length)


cdef inline Py_ssize_t _search(const double* a, Py_ssize_t n, double x, bint right, Py_ssize_t* hint) noexcept nogil:
    """``np.searchsorted(a[:n], x, side)``: the first i with a[i] >= x (a[i] > x
    if ``right``), n if none; galloping from ``hint``, which it then holds."""
    cdef Py_ssize_t lo, hi, mid, step = 1
    cdef Py_ssize_t at = min(max(hint[0], 0), n)
    if at < n and (a[at] <= x if right else a[at] < x):  # the answer is in (at, n]
        lo = at + 1
        hi = lo
        while hi < n and (a[hi] <= x if right else a[hi] < x):
            lo = hi + 1
            hi = lo + step
            step *= 2
        hi = min(hi, n)
    else:  # the answer is in [0, at]
        hi = at
        lo = hi
        while lo > 0 and not (a[lo - 1] <= x if right else a[lo - 1] < x):
            hi = lo - 1
            lo = hi - step
            step *= 2
        lo = max(lo, 0)
    while lo < hi:
        mid = lo + (hi - lo) // 2
        if (a[mid] <= x if right else a[mid] < x):
            lo = mid + 1
        else:
            hi = mid
    hint[0] = lo
    return lo


# ---------------------------------------------------------------------------
# the curve, as Curve.evaluate gives it


cdef inline double _interp(const Cell* c, double s, Py_ssize_t* hint) noexcept nogil:
    """``np.interp(s, s_samples, u_samples)``."""
    cdef const double* xs = c.s_samples
    cdef const double* ys = c.u_samples
    cdef Py_ssize_t j
    if s <= xs[0]:
        return ys[0]
    if s >= xs[c.samples - 1]:
        return ys[c.samples - 1]
    j = _search(xs, c.samples, s, True, hint) - 1
    if xs[j] == s:
        return ys[j]
    return (ys[j + 1] - ys[j]) / (xs[j + 1] - xs[j]) * (s - xs[j]) + ys[j]


cdef inline void _spline(const Spline* b, double u, Py_ssize_t* hint, double* out) noexcept nogil:
    """``BSpline.__call__`` at one point, values (2,): the same periodic
    mapping, interval and de Boor recursion (scipy's ``_find_interval``,
    ``_deBoor_D`` and ``_evaluate_spline``)."""
    cdef double h[8]
    cdef double xa, xb, w, saved
    cdef Py_ssize_t n = b.nt - b.k - 1, ell, i
    cdef int j, m, a
    if b.periodic:
        u = b.t[b.k] + _mod(u - b.t[b.k], b.t[n] - b.t[b.k])
        if u < b.t[b.k] or u > b.t[n]:
            out[0] = out[1] = NAN
            return
    ell = min(max(_search(b.t, b.nt, u, True, hint) - 1, b.k), n - 1)
    hint[0] = ell + 1
    h[0] = 1.0
    for j in range(1, b.k + 1):
        saved = 0.0
        for m in range(1, j + 1):
            xb = b.t[ell + m]
            xa = b.t[ell + m - j]
            if xb == xa:
                h[m - 1] = saved
                saved = 0.0
                continue
            w = h[m - 1] / (xb - xa)
            h[m - 1] = saved + w * (xb - u)
            saved = w * (u - xa)
        h[j] = saved
    for i in range(2):
        out[i] = 0.0
        for a in range(b.k + 1):
            out[i] = out[i] + b.c[2 * (ell + a - b.k) + i] * h[a]


cdef inline void _frame(const Cell* c, double s, Py_ssize_t* hints, bint second, double* xy, double* tau,
                        double* speed, double* knum) noexcept nogil:
    """gamma(s), tau(s), the speed |g'(u)| and (if ``second``) the curvature's
    numerator ``g'_y g''_x - g'_x g''_y`` (0 on a polyline); kappa is
    ``knum / speed**3``. ``hints``: the table's, then the three splines'."""
    cdef double u = _interp(c, s, &hints[0])
    cdef double d1[2]
    cdef double d2[2]
    _spline(&c.g[0], u, &hints[1], xy)
    _spline(&c.g[1], u, &hints[2], d1)
    speed[0] = _max(hypot(d1[0], d1[1]), DBL_MIN)
    tau[0] = d1[0] / speed[0]
    tau[1] = d1[1] / speed[0]
    knum[0] = 0.0
    if second and c.curved:
        _spline(&c.g[2], u, &hints[3], d2)
        knum[0] = d1[1] * d2[0] - d1[0] * d2[1]


# ---------------------------------------------------------------------------
# sums over s-intervals (control._interval_sums, _integrals, _smoothed)


cdef inline void _locate(const Cell* c, double x, Py_ssize_t* hint, Bound* b) noexcept nogil:
    b.x = x
    if c.closed:
        b.n = floor(x / c.length)
        b.z = x - b.n * c.length
    else:
        b.n = 0.0
        b.z = x
    b.i = _search(c.s, c.n, b.z, False, hint)


cdef inline double _sum(const Cell* c, const Bound* lo, const Bound* hi, int q) noexcept nogil:
    """Sum of pixel quantity q over lo <= s < hi (_interval_sums)."""
    cdef const double* a = c.cum[q]
    if c.closed:
        return (hi.n - lo.n) * a[c.n] + a[hi.i] - a[lo.i]
    return a[hi.i] - a[lo.i]


cdef inline double _big_i(const Cell* c, const Bound* b, const double* c0, const double* c1) noexcept nogil:
    """I(x) of _integrals."""
    cdef double t0, L, n, z, tri
    if not c.closed:
        return b.x * c0[b.i] - c1[b.i]
    t0, L, n, z = c0[c.n], c.length, b.n, b.z
    tri = 0.5 * n * (n - 1)
    return t0 * L * tri + n * (L * t0 - c1[c.n]) + n * t0 * z + (z * c0[b.i] - c1[b.i])


cdef inline double _big_j(const Cell* c, const Bound* b, const double* c0, const double* c1,
                          const double* c2) noexcept nogil:
    """J(x) of _integrals."""
    cdef double t0, t2, L, n, z, i0, a_full, tri
    if not c.closed:
        return 0.5 * (b.x * b.x * c0[b.i] - c2[b.i])
    t0, t2, L, n, z = c0[c.n], c2[c.n], c.length, b.n, b.z
    i0 = z * c0[b.i] - c1[b.i]
    a_full = L * t0 - c1[c.n]
    tri = 0.5 * n * (n - 1)
    return (0.5 * t0 * L * L * (n * (n - 1) * (2 * n - 1) / 3.0 + tri) + n * (0.5 * (L * L * t0 - t2))
            + L * a_full * tri + 0.5 * n * t0 * ((n * L + z) * (n * L + z) - (n * L) * (n * L))
            + 0.5 * (z * z * c0[b.i] - c2[b.i]) + n * L * i0)


# the quantities of the cost, and the quantity pairs of the spread sums: the
# regions' mass and moments (law "centroid"), their mass (law "rewritten"),
# a slab's mass and m r
cdef int COST[4]
cdef int CENTROID_PAIRS[6]
cdef int MASS_PAIR[2]
cdef int SLAB_PAIRS[4]
COST[:] = [M, MX, MY, MQ2]
CENTROID_PAIRS[:] = [M, MS, MX, MXS, MY, MYS]
MASS_PAIR[:] = [M, MS]
SLAB_PAIRS[:] = [M, MS, MR, MRS]


cdef struct PixelTest:
    const int* labels32  # (H, W), the labels as int32, or NULL and
    const long long* labels64  # as int64
    const unsigned char* allowed  # (H, W), or NULL: every pixel
    Py_ssize_t height, width
    double x0, y0, res, cos_yaw, sin_yaw
    bint turned


cdef inline bint _on_label(const PixelTest* t, double x, double y, long long label) noexcept nogil:
    """Whether the world point (x, y) lies on a pixel of ``label`` (and
    allowed): the pixel of :meth:`gvgraster.frame.Frame.pixel_of`, by
    :func:`gvgraster.frame.world_to_pixel`'s operations in their order."""
    cdef double dx, dy, rows, cols
    cdef Py_ssize_t at
    if t.turned:  # frame._turn by minus the yaw
        dx, dy = x - t.x0, y - t.y0
        x = t.x0 + t.cos_yaw * dx - t.sin_yaw * dy
        y = t.y0 + t.sin_yaw * dx + t.cos_yaw * dy
    # world_to_pixel's cols and rows, then pixel_of's floor(. + 0.5): in
    # floating point the - 0.5 + 0.5 is not nothing
    cols = floor((x - t.x0) / t.res - 0.5 + 0.5)
    rows = floor((t.height - 0.5) - (y - t.y0) / t.res + 0.5)
    if not (0.0 <= rows < t.height and 0.0 <= cols < t.width):  # false for a NaN too
        return False
    at = <Py_ssize_t>rows * t.width + <Py_ssize_t>cols
    if (t.labels32[at] if t.labels32 != NULL else t.labels64[at]) != label:
        return False
    return t.allowed == NULL or t.allowed[at] != 0


cdef struct Edge:
    # a bound x of regions: x itself located for the sums over pixels
    # (cell_cost), x + w/2 and x - w/2 for the spread masses (_smoothed),
    # and those: f[q] = (I(x + w/2) - I(x - w/2)) / w of quantity pair q
    # and, under law "rewritten", f1 = (J(x + w/2) - J(x - w/2)
    # - w/2 (I(x + w/2) + I(x - w/2))) / w of the mass
    Bound at, plus, minus
    double f[3]
    double f1


cdef inline void _find(const Cell* c, double x, const int* pairs, int n_pairs, bint moment, bint locate,
                       Py_ssize_t* hints, Edge* e) noexcept nogil:
    """Locate x + w/2 and x - w/2 (``hints[0:2]``; x clipped to [-w, L + w]
    on an open edge) and, if ``locate``, x itself (``hints[2]``); and ask for
    the prefix sums that :func:`_sums` and :func:`_sum` will read there, of
    the ``n_pairs`` quantity pairs (q, q s) of ``pairs``. Those reads are what
    a step waits for; asked for together, they overlap."""
    cdef double w = c.res
    cdef int q
    e.at.x = x
    if locate:
        _locate(c, x, &hints[2], &e.at)
        for q in range(4):
            _prefetch(&c.cum[COST[q]][e.at.i])
    if not c.closed:
        x = _min(_max(x, -w), c.length + w)
    _locate(c, x + 0.5 * w, &hints[0], &e.plus)
    _locate(c, x - 0.5 * w, &hints[1], &e.minus)
    for q in range(2 * n_pairs):
        _prefetch(&c.cum[pairs[q]][e.plus.i])
        _prefetch(&c.cum[pairs[q]][e.minus.i])
    if moment:
        _prefetch(&c.cum[MS2][e.plus.i])
        _prefetch(&c.cum[MS2][e.minus.i])


cdef inline void _sums(const Cell* c, const int* pairs, int n_pairs, bint moment, Edge* e) noexcept nogil:
    """e.f (and e.f1) at an Edge that :func:`_find` located."""
    cdef double w = c.res, ip, im
    cdef const double* c0
    cdef const double* c1
    cdef int q
    for q in range(n_pairs):
        c0, c1 = c.cum[pairs[2 * q]], c.cum[pairs[2 * q + 1]]
        ip, im = _big_i(c, &e.plus, c0, c1), _big_i(c, &e.minus, c0, c1)
        e.f[q] = (ip - im) / w
        if moment and q == 0:
            e.f1 = (_big_j(c, &e.plus, c0, c1, c.cum[MS2]) - _big_j(c, &e.minus, c0, c1, c.cum[MS2])
                    - 0.5 * w * (ip + im)) / w


cdef inline void _sort(Py_ssize_t* order, Py_ssize_t a, Py_ssize_t b, const double* s) noexcept nogil:
    """Sort ``order[a:b]`` by (s, robot number), as ``np.argsort(s, kind="stable")``
    sorts a cell's robots in region_bounds: by insertion, from the order of
    the step before (robots keep their order along s, but on a loop the
    first and last change places across s = 0)."""
    cdef Py_ssize_t i, j, r
    for i in range(a + 1, b):
        r = order[i]
        j = i - 1
        while j >= a and (s[order[j]] > s[r] or (s[order[j]] == s[r] and order[j] > r)):
            order[j + 1] = order[j]
            j -= 1
        order[j + 1] = r


# ---------------------------------------------------------------------------


cdef class Cells:
    """The frames of a run's cells, and its robots' order along s and search hints.

    Parameters
    ----------
    cells : sequence of tuples, one per cell
        ``(closed, length, resolution, tiny, center, bin_width, s, eps_lo,
        eps_hi, s_samples, u_samples, splines, cums)``: a CellFrame's
        attributes, ``tiny`` the mass below which a region counts as empty,
        ``splines`` the ``(t, c, k, periodic)`` of gamma and of its first and
        (degree >= 2) second derivatives, ``cums`` the prefix sums named by
        :data:`CUMS`.
    bounds : array of int, shape (C + 1,)
        The robots of cell i are ``bounds[i]:bounds[i + 1]``.
    rewritten : bool
        The law: "rewritten", else "centroid".
    normal, tangent : sequence of 9 floats
        The fractions of the normal and of the tangential step of the
        candidates, in the order in which they are tried.
    min_stretch : float
        The floor of the metric factor ``1 - delta kappa``.
    slab : float
        The half-width, in pixels, of the slab of the normal target (law
        "rewritten").
    """

    cdef Cell* cells
    cdef Edge* edges  # the bounds of one cell's regions (K_i + 1,)
    cdef Py_ssize_t n_cells, k
    cdef bint rewritten
    cdef double normal[NCAND]
    cdef double tangent[NCAND]
    cdef double min_stretch, slab
    cdef list keep
    cdef Py_ssize_t[::1] bounds
    cdef Py_ssize_t[::1] order  # the robots of each cell by (s, number), cell after cell
    cdef Py_ssize_t[:, ::1] hints
    cdef double[:, ::1] work  # (K, NWORK)

    def __cinit__(self):
        self.cells = NULL
        self.edges = NULL

    def __init__(self, cells, bounds, bint rewritten, normal, tangent, double min_stretch, double slab):
        cdef Cell* c
        cdef Py_ssize_t i, q
        if len(normal) != NCAND or len(tangent) != NCAND:
            raise ValueError(f"normal and tangent must hold {NCAND} fractions")
        for q in range(NCAND):
            self.normal[q], self.tangent[q] = normal[q], tangent[q]
        self.min_stretch, self.slab = min_stretch, slab
        self.keep = []
        cells = list(cells)
        self.n_cells = len(cells)
        self.bounds = np.ascontiguousarray(bounds, dtype=np.intp)
        if (self.bounds.shape[0] != self.n_cells + 1 or self.bounds[0] != 0
                or np.any(np.diff(self.bounds) < 0)):
            raise ValueError("bounds must rise from 0, one entry more than cells")
        self.k = self.bounds[self.n_cells]
        self.rewritten = rewritten
        self.cells = <Cell*> malloc(max(self.n_cells, 1) * sizeof(Cell))
        if self.cells == NULL:
            raise MemoryError()
        for i, (closed, length, res, tiny, center, bin_width, s, eps_lo, eps_hi, s_samples, u_samples, splines,
                cums) in enumerate(cells):
            c = &self.cells[i]
            c.closed, c.length, c.res, c.tiny = closed, length, res, tiny
            c.cx, c.cy, c.bin_width = center[0], center[1], bin_width
            c.s, c.n = self._array(s), len(s)
            for q in range(NCUM):
                if len(cums[q]) != c.n + 1:
                    raise ValueError("a prefix sum must hold one more entry than the pixels")
                c.cum[q] = self._array(cums[q])
            c.eps_lo, c.eps_hi, c.nb = self._array(eps_lo), self._array(eps_hi), len(eps_lo)
            c.s_samples, c.u_samples, c.samples = self._array(s_samples), self._array(u_samples), len(s_samples)
            if len(u_samples) != c.samples or c.samples < 2 or c.n < 1 or c.nb < 1 or len(eps_hi) != c.nb:
                raise ValueError("malformed cell")
            if not 2 <= len(splines) <= 3:
                raise ValueError("a cell needs the splines of gamma, gamma' and (degree >= 2) gamma''")
            c.curved = len(splines) > 2
            for q, (t, coef, k, periodic) in enumerate(splines):
                coef = np.asarray(coef, dtype=np.float64)
                if coef.ndim != 2 or coef.shape[1] != 2 or not 0 <= k <= 7 or coef.shape[0] < len(t) - k - 1:
                    raise ValueError("malformed spline")
                c.g[q].t, c.g[q].nt, c.g[q].k, c.g[q].periodic = self._array(t), len(t), k, periodic
                c.g[q].c = self._array(coef.ravel())
        self.edges = <Edge*> malloc((self.k + 1) * sizeof(Edge))
        if self.edges == NULL:
            raise MemoryError()
        self.order = np.arange(self.k, dtype=np.intp)
        self.hints = np.zeros((self.k, NHINT), dtype=np.intp)
        self.work = np.zeros((self.k, NWORK))

    def __dealloc__(self):
        free(self.cells)
        free(self.edges)

    cdef const double* _array(self, a) except NULL:
        cdef const double[::1] view = np.ascontiguousarray(a, dtype=np.float64)
        if view.shape[0] == 0:
            raise ValueError("empty array")
        self.keep.append(view)
        return &view[0]

    def regions(self, const double[::1] s, const double[::1] delta):
        """Regions, cost terms and the targets' sums at the state ``(s, delta)``.

        Parameters
        ----------
        s, delta : arrays, shape (K,)
            Arc lengths (wrapped) and offsets.

        Returns
        -------
        positions : ndarray, shape (K, 2)
            ``gamma(s) + delta v(s)`` (:func:`~gvgraster.coverage.control.positions`).
        cost : ndarray, shape (K,)
            Each robot's term ``H_j`` of the cost (``cell_cost`` sums them,
            per cell, in the robots' order).
        speed : ndarray, shape (K,)
            ``|g'(u)|`` at each robot: its cube, by numpy, goes to
            :meth:`candidates`.
        """
        cdef Py_ssize_t k = self.k, ci, a, b, jj, j
        cdef const Cell* c
        cdef double x, px, py, m, mx, my, mq2
        cdef double xy[2]
        cdef double tau[2]
        cdef Edge* lower
        cdef Edge* upper
        cdef const int* pairs = &CENTROID_PAIRS[0]
        cdef int n_pairs = 3, q
        if self.rewritten:
            pairs, n_pairs = &MASS_PAIR[0], 1
        cdef Py_ssize_t* hint
        cdef double* w
        if s.shape[0] != k or delta.shape[0] != k:
            raise ValueError("s and delta must have shape (K,)")
        pos_ = np.empty((k, 2))
        cost_ = np.empty(k)
        speed_ = np.empty(k)
        cdef double[:, ::1] pos = pos_
        cdef double[::1] cost = cost_
        cdef double[::1] speed = speed_
        cdef Py_ssize_t[::1] order = self.order
        with nogil:
            for ci in range(self.n_cells):
                c = &self.cells[ci]
                a, b = self.bounds[ci], self.bounds[ci + 1]
                if a == b:
                    continue
                _sort(&order[0], a, b, &s[0])
                # the bounds of the regions: bound r of the cell is robot r's
                # lower and robot r - 1's upper one (in the order of s), each
                # found where it was the step before, then their sums
                for jj in range(a, b + 1):
                    hint = &self.hints[order[a], H_LOWER] if jj == a else &self.hints[order[jj - 1], H_UPPER]
                    for q in range(3):
                        _prefetch(&c.s[min(max(hint[q], 0), c.n - 1)])
                for jj in range(a, b + 1):
                    # region_bounds: the midpoints to the neighbours in s; on
                    # a loop the last and first regions meet across s = 0
                    if a < jj < b:
                        x = 0.5 * (s[order[jj - 1]] + s[order[jj]])
                    elif c.closed:
                        x = 0.5 * (s[order[b - 1]] + s[order[a]] + c.length) - (c.length if jj == a else 0.0)
                    else:
                        x = -INFINITY if jj == a else INFINITY
                    hint = &self.hints[order[a], H_LOWER] if jj == a else &self.hints[order[jj - 1], H_UPPER]
                    _find(c, x, pairs, n_pairs, self.rewritten, True, hint, &self.edges[jj - a])
                for jj in range(a, b + 1):
                    _sums(c, pairs, n_pairs, self.rewritten, &self.edges[jj - a])
                for jj in range(a, b):
                    j = order[jj]
                    lower, upper = &self.edges[jj - a], &self.edges[jj - a + 1]
                    w = &self.work[j, 0]
                    w[W_LO], w[W_HI] = lower.at.x, upper.at.x
                    # positions: the curve at the robot
                    _frame(c, s[j], &self.hints[j, H_CURVE], not self.rewritten, xy, tau, &speed[j], &w[W_KNUM])
                    w[W_GX], w[W_GY], w[W_TX], w[W_TY] = xy[0], xy[1], tau[0], tau[1]
                    px = xy[0] + delta[j] * tau[1]  # v = (tau_y, -tau_x)
                    py = xy[1] + delta[j] * -tau[0]
                    pos[j, 0], pos[j, 1] = px, py
                    w[W_PX], w[W_PY] = px, py
                    # cell_cost: H_j from the sums over the region's pixels
                    m = _sum(c, &lower.at, &upper.at, M)
                    mx = _sum(c, &lower.at, &upper.at, MX)
                    my = _sum(c, &lower.at, &upper.at, MY)
                    mq2 = _sum(c, &lower.at, &upper.at, MQ2)
                    px, py = px - c.cx, py - c.cy
                    cost[j] = mq2 - 2.0 * (px * mx + py * my) + (px * px + py * py) * m
                    # the targets' sums over the region, of the spread masses
                    w[W_MASS] = upper.f[0] - lower.f[0]
                    if self.rewritten:
                        w[W_M1] = upper.f1 - lower.f1
                    else:
                        w[W_M1] = upper.f[1] - lower.f[1]
                        w[W_M2] = upper.f[2] - lower.f[2]
        return pos_, cost_, speed_

    cdef Py_ssize_t _try(self, const Cell* c, Py_ssize_t j, double sj, double dj, double speed_cubed, double gain,
                         double dt, const PixelTest* test, long long label, double* cs_out, double* cd_out,
                         double* xy_out, unsigned char* ok_out) noexcept nogil:
        """Robot ``j``'s candidates (:meth:`candidates`) in order into
        ``cs_out``, ``cd_out``, ``xy_out`` (x, y) and ``ok_out`` (the law's
        check): without a ``test`` (NULL) all nine, and -1; with one, up to
        the first that is ok and that ``test`` puts on a pixel of ``label``,
        and its index (-1 where none is)."""
        cdef double mass, cx = 0.0, cy = 0.0, kappa, ux, uy, f, s_t, d_t, step_s, step_d, cs, cd
        cdef double now = 0.0, s_new, width, m_slab, px, py, prev, speed, knum, lo, hi
        cdef double xy[2]
        cdef double tau[2]
        cdef bint has, check
        cdef Edge lower, upper
        cdef Py_ssize_t curve[4]
        cdef Py_ssize_t q, bin
        cdef Py_ssize_t* hint = &self.hints[j, 0]
        cdef const double* w = &self.work[j, 0]
        mass = w[W_MASS]
        has = mass > c.tiny
        if self.rewritten:
            # _targets_rewritten: the s-centroid, then the normal
            # centroid of the slab at the new s
            s_t = w[W_M1] / mass if has else sj
            if not c.closed:
                s_t = _min(_max(s_t, 0.0), c.length)
            step_s = _min(1.0, gain * _max(mass, 0.0) * dt) * (s_t - sj)
            width = self.slab * c.res
            s_new = _wrap(c, sj + step_s)
            lo, hi = s_new - width, s_new + width
            if not c.closed:
                lo = -INFINITY if lo <= 0.0 else lo
                hi = INFINITY if hi >= c.length else hi
            _find(c, lo, &SLAB_PAIRS[0], 2, False, False, &hint[H_SLAB], &lower)
            _find(c, hi, &SLAB_PAIRS[0], 2, False, False, &hint[H_SLAB + 2], &upper)
            _sums(c, &SLAB_PAIRS[0], 2, False, &lower)
            _sums(c, &SLAB_PAIRS[0], 2, False, &upper)
            m_slab = upper.f[0] - lower.f[0]
            d_t = (upper.f[1] - lower.f[1]) / m_slab if m_slab > c.tiny else dj
            step_d = _min(1.0, gain * (_max(m_slab, 0.0) / (2.0 * width)) * dt) * (d_t - dj)
            check = False
        else:
            # _targets_centroid: the pull u = C - p toward the mass
            # centre, split in the Frenet frame at the robot
            px, py = w[W_PX], w[W_PY]
            cx = w[W_M1] / (mass if has else 1.0) + c.cx
            cy = w[W_M2] / (mass if has else 1.0) + c.cy
            ux, uy = cx - px, cy - py
            kappa = w[W_KNUM] / speed_cubed if c.curved else 0.0
            s_t = sj + (ux * w[W_TX] + uy * w[W_TY]) / _max(1.0 - dj * kappa, self.min_stretch)
            s_t = _min(_max(s_t, w[W_LO]), w[W_HI])
            if not c.closed:
                s_t = _min(_max(s_t, 0.0), c.length)
            if not has:
                s_t = sj
            d_t = dj + (ux * w[W_TY] + uy * -w[W_TX]) if has else dj  # u . v, v = (tau_y, -tau_x)
            f = _min(1.0, gain * _max(mass, 0.0) * dt)
            step_s = f * (s_t - sj)
            step_d = f * (d_t - dj)
            # law (5) must not take the robot farther from C
            check = has
            now = (px - cx) * (px - cx) + (py - cy) * (py - cy)
        # the candidates: shorter normal, then tangential steps;
        # the curve is evaluated once per distinct s
        for q in range(4):
            curve[q] = hint[H_CURVE + q]
        prev, xy[0], xy[1], tau[0], tau[1] = sj, w[W_GX], w[W_GY], w[W_TX], w[W_TY]
        for q in range(NCAND):
            cs = _wrap(c, sj + self.tangent[q] * step_s)
            bin = min(max(<Py_ssize_t> (cs / c.bin_width), 0), c.nb - 1)  # CellFrame.eps_at
            cd = _min(_max(dj + self.normal[q] * step_d, c.eps_lo[bin]), c.eps_hi[bin])
            if not cs == prev:
                _frame(c, cs, curve, False, xy, tau, &speed, &knum)
                prev = cs
            px = xy[0] + cd * tau[1]
            py = xy[1] + cd * -tau[0]
            cs_out[q], cd_out[q], xy_out[2 * q], xy_out[2 * q + 1] = cs, cd, px, py
            ok_out[q] = not (check and (px - cx) * (px - cx) + (py - cy) * (py - cy) > now * (1.0 + 1e-12))
            if test != NULL and ok_out[q] and _on_label(test, px, py, label):
                return q
        return -1

    def candidates(self, const double[::1] s, const double[::1] delta, const double[::1] speed_cubed, double gain,
                   double dt):
        """The nine candidate states of every robot (after :meth:`regions`
        at the same state).

        Parameters
        ----------
        s, delta : arrays, shape (K,)
            The state given to :meth:`regions`.
        speed_cubed : array, shape (K,)
            ``speed**3`` of what :meth:`regions` returned.
        gain, dt : float

        Returns
        -------
        s, delta : ndarray, shape (K, 9)
            The candidates, in the order in which they are tried.
        positions : ndarray, shape (K, 9, 2)
        ok : ndarray of bool, shape (K, 9)
            Under law "centroid", whether the candidate is no farther from
            the region's mass centre than the robot is (True where the region
            has no mass, and under law "rewritten").
        """
        cdef Py_ssize_t k = self.k, ci, j
        if s.shape[0] != k or delta.shape[0] != k or speed_cubed.shape[0] != k:
            raise ValueError("s, delta and speed_cubed must have shape (K,)")
        cs_ = np.empty((k, NCAND))
        cd_ = np.empty((k, NCAND))
        xy_ = np.empty((k, NCAND, 2))
        ok_ = np.empty((k, NCAND), dtype=bool)
        cdef double[:, ::1] cs_out = cs_
        cdef double[:, ::1] cd_out = cd_
        cdef double[:, :, ::1] xy_out = xy_
        cdef unsigned char[:, ::1] ok = ok_.view(np.uint8)
        with nogil:
            for ci in range(self.n_cells):
                for j in range(self.bounds[ci], self.bounds[ci + 1]):
                    self._try(&self.cells[ci], j, s[j], delta[j], speed_cubed[j], gain, dt, NULL, 0, &cs_out[j, 0],
                              &cd_out[j, 0], &xy_out[j, 0, 0], &ok[j, 0])
        return cs_, cd_, xy_, ok_

    def step(self, const double[::1] s, const double[::1] delta, const double[::1] speed_cubed, double gain,
             double dt, labels, const long long[::1] label, allowed, tuple frame):
        """The state after one step (after :meth:`regions` at ``s``,
        ``delta``): every robot at the first of its :meth:`candidates` that
        is ok and whose point lies on a pixel of ``labels`` (H, W) int (read
        as they are if int32) equal to its ``label`` (K,) (and ``allowed``
        (H, W) bool, unless None), else
        where it is. The same as testing all nine with
        :class:`gvgraster.coverage.control.InLabel` and taking the first
        that passes, but a robot's later candidates are not made.

        ``frame`` is ``(x0, y0, resolution, cos, sin)``: the image's origin,
        its pixel size, and the cosine and sine of minus its yaw, so that a
        point's pixel is :meth:`gvgraster.frame.Frame.pixel_of`'s, by the
        same operations.

        Returns
        -------
        s, delta : ndarray, shape (K,)
        """
        cdef Py_ssize_t k = self.k, ci, j, q
        if s.shape[0] != k or delta.shape[0] != k or speed_cubed.shape[0] != k or label.shape[0] != k:
            raise ValueError("s, delta, speed_cubed and label must have shape (K,)")
        cdef PixelTest test
        cdef const unsigned char[:, ::1] allowed_view
        cdef const int[:, ::1] labels32
        cdef const long long[:, ::1] labels64
        labels = np.asarray(labels)
        if labels.ndim != 2:
            raise ValueError("labels must be an (H, W) image")
        test.labels32 = test.labels64 = NULL
        if labels.dtype == np.int32:
            labels32 = np.ascontiguousarray(labels)
            test.labels32 = &labels32[0, 0]
        else:
            labels64 = np.ascontiguousarray(labels, dtype=np.int64)
            test.labels64 = &labels64[0, 0]
        test.height, test.width, test.allowed = labels.shape[0], labels.shape[1], NULL
        if allowed is not None:
            allowed_view = np.ascontiguousarray(allowed, dtype=bool).view(np.uint8)
            if allowed_view.shape[0] != labels.shape[0] or allowed_view.shape[1] != labels.shape[1]:
                raise ValueError("allowed must have the shape of labels")
            test.allowed = &allowed_view[0, 0]
        test.x0, test.y0, test.res, test.cos_yaw, test.sin_yaw = frame
        test.turned = not (test.cos_yaw == 1.0 and test.sin_yaw == 0.0)
        s_ = np.array(s, dtype=np.float64)
        delta_ = np.array(delta, dtype=np.float64)
        cdef double[::1] s_new = s_
        cdef double[::1] d_new = delta_
        cdef double cs[NCAND]
        cdef double cd[NCAND]
        cdef double xy[2 * NCAND]
        cdef unsigned char ok[NCAND]
        with nogil:
            for ci in range(self.n_cells):
                for j in range(self.bounds[ci], self.bounds[ci + 1]):
                    q = self._try(&self.cells[ci], j, s[j], delta[j], speed_cubed[j], gain, dt, &test, label[j],
                                  cs, cd, xy, ok)
                    if q >= 0:
                        s_new[j], d_new[j] = cs[q], cd[q]
        return s_, delta_
