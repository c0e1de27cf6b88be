"""Coverage control along GVG edges: the controller of Theorem 3 and the cost H.

Each cell's robots move in the Frenet frame of the cell's edge
(:mod:`gvgraster.coverage.frenet`): robot ``j`` has state ``(s_j, delta_j)`` and stands
at ``p_j = gamma(s_j) + delta_j v(s_j)``.

Regions
-------
The robots of a cell, ordered by ``s``, split it at the midpoints
``b_j = (s_j + s_{j+1}) / 2`` (the paper's boundaries ``phi_j``, normal lines
through ``gamma(b_j)``): ``O_j`` holds the pixels whose projection ``s`` lies in
``[b_{j-1}, b_j)``. The first and last regions run to the ends of an open edge;
on a loop the regions wrap around and the first and last robots share the
boundary ``(s_K + s_1 + L) / 2`` across ``s = 0``. Equivalently, every pixel
belongs to the robot nearest to it in ``s`` (cyclically on a loop).

Controller
----------
Theorem 3's law (5) is the gradient ``u_j = -k_g M_j (p_j - C_j)`` of H, with
``M_j`` the mass and ``C_j`` the mass centre of ``O_j`` (summing its tangential
and normal integrals gives exactly this); the paper then rewrites it as

    u_j = -k_g [M_tan (p_j^i - p_tan) + M_norm (delta_j - p_norm) v]

(with the normal centroid corrected as in DESIGN item 5): a pull along the edge
toward a tangential target and a pull along the normal toward a normal target.
Two choices of the targets are implemented (``law=``):

``"centroid"`` (default)
    Law (5) itself: the pull ``u_j = C_j - p_j`` toward the mass centre of
    ``O_j`` (a point), split in the Frenet frame at the robot into its
    tangential part ``ds = u_j . tau / (1 - delta_j kappa)`` (the motion of the
    foot point along the edge) and its normal part ``d delta = u_j . v``; both
    rates use ``M_j``. The targets ``s_j + ds`` (clipped to the region's
    s-interval) and ``delta_j + d delta`` are the first-order foot point and
    offset of ``C_j``, so the fixed point is ``p_j = C_j`` where the cell
    allows, the minimiser of ``H_j`` for fixed regions. A step is accepted only
    if it does not move the robot away from ``C_j`` (see the step rule), so
    with the regions fixed every step lowers ``H_j``.
``"rewritten"``
    The paper's rewritten form literally: the tangential target is the
    s-centroid of ``O_j`` under the projected density,
    ``t_j = sum(m s) / sum(m)`` (``m = phi * pixel area``, which already
    carries the Jacobian ``1 - r kappa``), with rate ``M_tan = sum(m)``; the
    normal target is the normal centroid at the robot's new ``s``,
    ``p_norm = sum(m r) / sum(m)`` over the slab ``|s' - s| < h``
    (``h = SLAB_HALF_WIDTH`` pixels), i.e. ``int r phi (1 - r kappa) dr /
    int phi (1 - r kappa) dr``, with rate ``M_norm = sum(m) / (2 h)``, the
    slab's mass per unit length. It ignores how the region's width and density
    vary along it and how it bends, so on curved or uneven cells it settles
    away from ``C_j`` and H can rise (see Cost).

On a straight edge whose cell and density are symmetric about it, the two
laws coincide.

Mass along s
------------
The targets see each pixel's mass spread uniformly over one pixel
(``frame.resolution``) along ``s``, the area it covers, rather than as a point
at its own ``s``: the cumulative mass along the edge is then continuous and the
fixed points are those of the continuous density. With point masses, a
corridor of pixel columns has a whole band of fixed points (region widths may
differ by two columns between neighbours). The cost H is still computed over
the regions as sets of whole pixels.

Step rule
---------
With time step ``dt`` and gain ``k_g``, each step moves the fraction
``f = min(1, k_g M dt)`` of the way to the target (``M`` the rate's mass):

    s     <- s + min(1, k_g M dt) (s_target - s)
    delta <- delta + min(1, k_g M dt) (delta_target - delta)

For ``k_g M dt <= 1`` this is the explicit Euler step of the law; beyond,
Euler would overshoot (and diverge for ``k_g M dt > 2``, which uniform density
reaches at once since ``M`` is then an area in pixels), so the step stops at
the target: a Lloyd step. Both tangential targets lie in the region's
s-interval ``[b_{j-1}, b_j)``, as does ``s_j``, so the new ``s_j`` does too: the
robots keep their order along ``s`` (cyclic order on a loop), and distinct
robots stay distinct. ``delta`` is then clipped to the cell's normal extent
``[eps_lo, eps_hi]`` at the new ``s``.

The step is then checked: the position must satisfy ``inside`` (if given), and
under ``law="centroid"`` it must not be farther from ``C_j`` than the current
one (the first-order split can overshoot where ``C_j`` lies deep inside a bend,
as for a lone robot on a loop). If the full step fails, the normal step is cut
to 1/2, 1/4, 1/8 and 0, then the tangential step likewise; if nothing passes
the robot stays. So a robot never enters an obstacle or leaves its cell. A
region without mass (zero density there) gives no pull: its robot stays.

Cost
----
``H = sum_j sum_{q in O_j} m_q ||q - p_j||^2`` (Eq. (1) with
``f = ||q - p||^2``: pixel sums times pixel area), from prefix sums:
``H_j = S(m |q|^2) - 2 p_j . S(m q) + |p_j|^2 S(m)`` over the s-interval of
``O_j``. Neither law is an exact descent of H: moving the robots moves the
region boundaries, which are normal lines at s-midpoints rather than the
bisectors that would minimise H, and the targets see the spread mass while H
counts whole pixels. Measured on 400 random runs of 150 steps (straight, wavy,
curved and loop cells of 150 to 6000 pixels, 1 to 6 robots, uniform, paper-like
and bump densities; ``tests/test_control.py``):

- ``law="centroid"``: H rose at some step in 121 runs; the sum of the rises
  stayed below 1 % of the run's total decrease (at most 0.8 %, on cells of a
  few hundred pixels, where one pixel is a large part of a region), and no run
  ended above its start. The tests check 1 %.
- ``law="rewritten"``: H rose in 165 runs, by more than 1 % of the total
  decrease in 18, and 2 runs (a lone robot on a curved cell) ended above their
  start.

Complexity
----------
After :func:`gvgraster.coverage.frenet.build_cell_frame`, a step and a cost evaluation
each cost O(K log N) (binary searches into the sorted pixels) plus O(K) spline
evaluations; no step passes over the pixels.

:func:`coverage_step` and :func:`cell_cost` state a step and the cost in numpy,
one cell at a time; their cost is mostly numpy's per-call overhead on small
arrays. :func:`run_coverage` does the same for all cells' robots at once, in
the compiled kernels of :mod:`gvgraster.coverage._control`, with the same
operations in the same order (the curve evaluated as scipy's ``BSpline`` does,
the sums from the same prefix sums), so that it gives the same states, positions
and H to the last bit (``tests/test_control.py`` checks it). There, a region
bound shared by two neighbours is located once, each binary search starts from
the robot's answer of the step before, and the curve is evaluated once per
distinct candidate ``s``. Where every cell's ``inside`` is an
:class:`InLabel` test on one label image, the kernel also tests a robot's
candidates on it, in turn, and makes none after the first that passes. On
the 4096 x 4096 floor plan of ``tools/make_maps.py`` (23 cells, 1000
robots) a step then takes about 2 ms while J's passes run on the other
core (1 ms the regions and costs, 0.75 ms the candidates); 4.8 to 6.4 ms
with an ``inside`` call for each of the 23 cells, which must be given all
nine candidates of every robot; cell by cell with :func:`coverage_step`,
30 to 55 ms.

Shapes: K robots (in one cell, or in all cells for :func:`run_coverage`),
N pixels, C cells, T steps taken.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from gvgraster._validate import positive_number
from gvgraster.coverage import _control
from gvgraster.coverage.frenet import CellFrame
from gvgraster.frame import Frame

__all__ = [
    "SLAB_HALF_WIDTH",
    "CoverageResult",
    "InLabel",
    "place_robots",
    "positions",
    "region_bounds",
    "LAWS",
    "coverage_step",
    "cell_cost",
    "run_coverage",
]

#: Half-width, in pixels, of the slab of pixels around ``s`` whose normal
#: centroid is the normal target.
SLAB_HALF_WIDTH = 1.0

# Masses below this fraction of the cell's mass count as empty (rounding).
_TINY = 1e-12

# Floor of the metric factor 1 - delta kappa (points near the evolute).
_MIN_STRETCH = 0.1

# Fractions of the normal step, then of the tangential step, tried in turn when
# the full step fails its checks (see the module notes).
_NORMAL_FRACTIONS = (1.0, 0.5, 0.25, 0.125, 0.0, 0.0, 0.0, 0.0, 0.0)
_TANGENT_FRACTIONS = (1.0, 1.0, 1.0, 1.0, 1.0, 0.5, 0.25, 0.125, 0.0)


# ---------------------------------------------------------------------------
# validation


def _check_frame(frame):
    if not isinstance(frame, CellFrame):
        raise TypeError(f"frame must be a CellFrame; got {type(frame).__name__}")


def _check_state(frame, s, delta):
    s = np.asarray(s, dtype=float)
    delta = np.asarray(delta, dtype=float)
    if s.ndim != 1:
        raise ValueError(f"s must have shape (K,); got shape {s.shape}")
    if delta.shape != s.shape:
        raise ValueError(f"delta must have shape {s.shape} like s; got {delta.shape}")
    if not (np.all(np.isfinite(s)) and np.all(np.isfinite(delta))):
        raise ValueError("s and delta must be finite")
    if not frame.closed:
        L = frame.length
        out = (s < 0) | (s > L)
        if np.any(out):
            raise ValueError(f"s must lie in [0, L] = [0, {L:g}] on an open edge; "
                             f"got {int(out.sum())} values outside")
    return frame.curve.wrap(s), delta


# ---------------------------------------------------------------------------
# sums over s-intervals


def _interval_sums(frame, lo, hi, cums):
    """Sums of prefix-summed quantities over ``lo <= s < hi``.

    ``lo`` and ``hi`` are arrays of shape (Q,) with ``lo <= hi``. On an open
    edge ``-inf`` and ``+inf`` stand for the ends. On a loop the interval is in
    unwrapped arc length (``hi - lo <= L``), any real values: the pixels are
    repeated with period L. ``cums`` is a sequence of prefix-sum arrays, each
    of a quantity that does not depend on the period (so not ``m s``).
    """
    if not frame.closed:
        i0 = np.searchsorted(frame.s, lo, side="left")
        i1 = np.searchsorted(frame.s, hi, side="left")
        return [c[i1] - c[i0] for c in cums]
    L = frame.length
    n0 = np.floor(lo / L)
    n1 = np.floor(hi / L)
    i0 = np.searchsorted(frame.s, lo - n0 * L, side="left")
    i1 = np.searchsorted(frame.s, hi - n1 * L, side="left")
    return [(n1 - n0) * c[-1] + c[i1] - c[i0] for c in cums]


def _integrals(frame, x, c0, c1, c2=None):
    """Integrals of the cumulative function of a pixel quantity ``a``.

    With ``G(y) = sum of a_i over s_i < y`` (pixels repeated with period L on
    a loop), returns ``I(x) = int_0^x G`` and, if ``c2`` is given,
    ``J(x) = int_0^x y G(y) dy`` (on an open edge ``int_{-inf}^x``, the same up
    to a constant). ``c0, c1, c2`` are the prefix sums of ``a``, ``a s`` and
    ``a s^2``. Differences of I and J give box-smoothed sums (:func:`_smoothed`).
    """
    if not frame.closed:
        i = np.searchsorted(frame.s, x, side="left")
        big_i = x * c0[i] - c1[i]
        if c2 is None:
            return big_i, None
        return big_i, 0.5 * (x * x * c0[i] - c2[i])
    L = frame.length
    n = np.floor(x / L)
    z = x - n * L
    i = np.searchsorted(frame.s, z, side="left")
    t0, t1 = c0[-1], c1[-1]
    i0 = z * c0[i] - c1[i]               # int_0^z G on the base period
    a_full = L * t0 - t1                 # int_0^L G
    tri = 0.5 * n * (n - 1)
    big_i = t0 * L * tri + n * a_full + n * t0 * z + i0
    if c2 is None:
        return big_i, None
    t2 = c2[-1]
    j0 = 0.5 * (z * z * c0[i] - c2[i])   # int_0^z y G on the base period
    b_full = 0.5 * (L * L * t0 - t2)
    sum_k2k1 = n * (n - 1) * (2 * n - 1) / 3.0 + tri
    big_j = (0.5 * t0 * L * L * sum_k2k1 + n * b_full + L * a_full * tri
             + 0.5 * n * t0 * ((n * L + z) ** 2 - (n * L) ** 2) + j0 + n * L * i0)
    return big_i, big_j


def _smoothed(frame, lo, hi, c0, c1, c2=None):
    """Sums over ``lo <= s < hi`` of a pixel quantity spread along s.

    Each pixel's ``a_i`` is spread uniformly over ``[s_i - w/2, s_i + w/2]``
    with ``w = frame.resolution`` (a pixel's extent along the edge), which
    turns the pixels' point masses in ``s`` into a piecewise-linear cumulative
    distribution. Returns the sum of ``a`` and, if ``c2`` is given, of
    ``a s`` over the interval, both of shape (Q,). On an open edge ``-inf`` and
    ``+inf`` stand for the ends; on a loop the bounds are unwrapped.
    """
    w = frame.resolution
    if not frame.closed:
        L = frame.length
        lo = np.clip(lo, -w, L + w)
        hi = np.clip(hi, -w, L + w)
    out = []
    for x in (lo, hi):
        ip, jp = _integrals(frame, x + 0.5 * w, c0, c1, c2)
        im, jm = _integrals(frame, x - 0.5 * w, c0, c1, c2)
        f0 = (ip - im) / w
        f1 = None if c2 is None else (jp - jm - 0.5 * w * (ip + im)) / w
        out.append((f0, f1))
    (f0_lo, f1_lo), (f0_hi, f1_hi) = out
    total = f0_hi - f0_lo
    if c2 is None:
        return total, None
    return total, f1_hi - f1_lo


def region_bounds(frame, s):
    """The s-interval ``[lo_j, hi_j)`` of every robot's region ``O_j``.

    Parameters
    ----------
    frame : CellFrame
    s : array_like, shape (K,)
        Robots' arc lengths, in any order.

    Returns
    -------
    lo, hi : ndarray, shape (K,)
        In the order of ``s``. On an open edge the first and last regions are
        bounded by ``-inf`` and ``+inf`` (all pixels beyond the ends project to
        ``s = 0`` or ``s = L``). On a loop the bounds are unwrapped:
        ``lo_j <= s_j < hi_j`` may leave ``[0, L)``, and ``hi_j - lo_j <= L``.

    Notes
    -----
    Robots at 2, 6 and 9 on an open edge get ``[-inf, 4)``, ``[4, 7.5)`` and
    ``[7.5, inf)``. Cost O(K log K).
    """
    _check_frame(frame)
    s, _ = _check_state(frame, s, np.zeros(np.shape(s)))
    k = len(s)
    order = np.argsort(s, kind="stable")
    ss = s[order]
    lo = np.empty(k)
    hi = np.empty(k)
    if k:
        mids = 0.5 * (ss[:-1] + ss[1:])
        if frame.closed:
            wrap = 0.5 * (ss[-1] + ss[0] + frame.length)
            hi[:-1] = mids
            hi[-1] = wrap
            lo[1:] = mids
            lo[0] = wrap - frame.length
        else:
            hi[:-1] = mids
            hi[-1] = np.inf
            lo[1:] = mids
            lo[0] = -np.inf
    out_lo = np.empty(k)
    out_hi = np.empty(k)
    out_lo[order] = lo
    out_hi[order] = hi
    return out_lo, out_hi


# ---------------------------------------------------------------------------
# positions and placement


def positions(frame, s, delta):
    """World positions ``gamma(s) + delta v(s)`` of robots.

    Parameters
    ----------
    frame : CellFrame
    s, delta : array_like, shape (K,)

    Returns
    -------
    ndarray, shape (K, 2)
    """
    _check_frame(frame)
    s, delta = _check_state(frame, s, delta)
    if len(s) == 0:
        return np.zeros((0, 2))
    xy, _, v, _ = frame.curve.evaluate(s)
    return xy + delta[:, None] * v


@dataclass(frozen=True, eq=False)
class InLabel:
    """An ``inside`` test of a cell given by a label image: whether world
    points lie on pixels of ``labels`` (H, W) equal to ``label`` (and
    ``allowed`` (H, W), where given), in the image ``frame``.
    :func:`run_coverage` tests the candidates of all cells whose tests share
    one ``labels`` and ``allowed`` in its kernel, by the same operations."""

    frame: Frame
    labels: np.ndarray
    label: int
    allowed: np.ndarray | None = None

    def __call__(self, x, y):
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        return self.test(np.stack([x.ravel(), y.ravel()], axis=1), self.label).reshape(x.shape)

    def test(self, xy, label):
        """Whether the points ``xy`` (M, 2) lie on pixels labelled ``label``
        (a scalar, or (M,)) (and allowed)."""
        rows, cols, ok = self.frame.pixel_of(xy)
        out = np.zeros(ok.shape, bool)
        out[ok] = self.labels[rows[ok], cols[ok]] == (label if np.ndim(label) == 0 else label[ok])
        if self.allowed is not None:
            out[ok] &= self.allowed[rows[ok], cols[ok]]
        return out


def _inside(inside, xy):
    ok = np.asarray(inside(xy[:, 0], xy[:, 1]))
    if ok.shape != (len(xy),):
        raise ValueError(f"inside must return a bool array of shape ({len(xy)},); "
                         f"got shape {ok.shape}")
    return ok.astype(bool)


def place_robots(frame, xy, *, inside=None, min_gap=None):
    """Frenet state of robots standing at world positions.

    Parameters
    ----------
    frame : CellFrame
    xy : array_like, shape (K, 2)
        Robots' world positions.
    inside : callable, optional
        ``inside(x, y) -> bool array``: whether world points lie in the cell.
    min_gap : float, optional
        On an open edge, robots closer than this along ``s`` are spread to this
        spacing (default one pixel, ``frame.resolution``), as far as the edge's
        length allows. Two robots at the same end of an edge would otherwise
        stay there for ever: the outer one's region is empty.

    Returns
    -------
    s, delta : ndarray, shape (K,)
        Arc length of each robot's projection and its normal offset, clipped
        to the cell's normal extent there. If an ``inside`` test is given and
        the resulting point fails it, ``delta`` falls back to 0 (the robot's
        projection on the edge) when that point passes.

    Notes
    -----
    The input order of the robots is kept. Inputs are not modified.
    """
    _check_frame(frame)
    q = np.asarray(xy, dtype=float)
    if q.ndim != 2 or q.shape[1] != 2:
        raise ValueError(f"xy must have shape (K, 2); got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError("xy must be finite")
    k = len(q)
    if k == 0:
        return np.zeros(0), np.zeros(0)
    s, r = frame.curve.project(q)
    if min_gap is None:
        gap = frame.resolution
    else:
        gap = float(min_gap)
        if not (np.isfinite(gap) and gap >= 0):
            raise ValueError(f"min_gap must be finite and >= 0; got {min_gap!r}")
    if not frame.closed and k > 1 and gap > 0:
        gap = min(gap, frame.length / (k - 1))
        order = np.argsort(s, kind="stable")
        ss = s[order]
        j = np.arange(k)
        ss = j * gap + np.maximum.accumulate(ss - j * gap)
        ss = np.minimum(ss, frame.length - (k - 1 - j) * gap)
        ss = np.clip(ss, 0.0, frame.length)
        s = np.empty(k)
        s[order] = ss
    lo, hi = frame.eps_at(s)
    delta = np.clip(r, lo, hi)
    if inside is not None:
        bad = ~_inside(inside, positions(frame, s, delta))
        if np.any(bad):
            on_edge = _inside(inside, frame.curve.point(s[bad]))
            d = delta[bad]
            d[on_edge] = 0.0
            delta[bad] = d
        still = np.flatnonzero(~_inside(inside, positions(frame, s, delta)))
        if still.size:  # e.g. the smoothed curve leaves a small cell: nearest pixel state that passes
            cs = np.asarray(frame.s)
            cr = np.clip(frame.r, *frame.eps_at(cs))
            pts = positions(frame, cs, cr)
            ok = np.flatnonzero(_inside(inside, pts))
            for j in still:
                if ok.size:
                    pick = ok[np.argmin(((pts[ok] - q[j]) ** 2).sum(axis=1))]
                    s[j], delta[j] = cs[pick], cr[pick]
    return s, delta


# ---------------------------------------------------------------------------
# controller and cost


LAWS = ("centroid", "rewritten")


def _targets_centroid(frame, s, delta, lo, hi):
    """Targets of law (5): the pull toward the regions' mass centres.

    ``u = C - p`` is split in the Frenet frame at the robot into
    ``ds = u . tau / (1 - delta kappa)`` and ``d delta = u . v``; the targets are
    ``s + ds`` (clipped to the region) and ``delta + d delta``.
    """
    mass, _ = _smoothed(frame, lo, hi, frame.cum_m, frame.cum_ms)
    mx, _ = _smoothed(frame, lo, hi, frame.cum_mx, frame.cum_mxs)
    my, _ = _smoothed(frame, lo, hi, frame.cum_my, frame.cum_mys)
    has = mass > _TINY * frame.mass
    safe = np.where(has, mass, 1.0)
    centre = np.stack([mx / safe, my / safe], axis=1) + frame.center
    xy, tau, v, kappa = frame.curve.evaluate(s)
    u = centre - (xy + delta[:, None] * v)
    stretch = np.maximum(1.0 - delta * kappa, _MIN_STRETCH)
    s_t = np.clip(s + np.einsum("ij,ij->i", u, tau) / stretch, lo, hi)
    if not frame.closed:
        s_t = np.clip(s_t, 0.0, frame.length)
    s_t = np.where(has, s_t, s)
    d_t = np.where(has, delta + np.einsum("ij,ij->i", u, v), delta)
    mass = np.maximum(mass, 0.0)
    return s_t, mass, (lambda s_new: (d_t, mass)), np.where(has[:, None], centre, np.nan)


def _targets_rewritten(frame, s, delta, lo, hi):
    """The paper's rewritten targets: s-centroid and slab normal centroid."""
    mass, ms = _smoothed(frame, lo, hi, frame.cum_m, frame.cum_ms, frame.cum_ms2)
    has = mass > _TINY * frame.mass
    L = frame.length
    # On a loop the bounds, hence the targets, are unwrapped in the chart in
    # which lo <= s < hi, so target - s is the signed way along the loop.
    s_t = np.where(has, ms / np.where(has, mass, 1.0), s)
    if not frame.closed:
        s_t = np.clip(s_t, 0.0, L)
    mass = np.maximum(mass, 0.0)

    def normal(s_new):
        h = SLAB_HALF_WIDTH * frame.resolution
        a, b = s_new - h, s_new + h
        if not frame.closed:
            # Pixels beyond an end sit at s = 0 or s = L: include them.
            a = np.where(a <= 0.0, -np.inf, a)
            b = np.where(b >= L, np.inf, b)
        m_slab, _ = _smoothed(frame, a, b, frame.cum_m, frame.cum_ms)
        mr_slab, _ = _smoothed(frame, a, b, frame.cum_mr, frame.cum_mrs)
        has_slab = m_slab > _TINY * frame.mass
        p_norm = np.where(has_slab, mr_slab / np.where(has_slab, m_slab, 1.0), delta)
        return p_norm, np.maximum(m_slab, 0.0) / (2.0 * h)

    return s_t, mass, normal, None


def coverage_step(frame, s, delta, *, gain=0.1, dt=1.0, inside=None, law="centroid"):
    """One step of the coverage controller in one cell.

    Parameters
    ----------
    frame : CellFrame
    s, delta : array_like, shape (K,)
        Robots' arc lengths and normal offsets, in any order (the regions are
        formed in the order of ``s``; see :func:`region_bounds`).
    gain : float, optional
        ``k_g``, default 0.1 (the paper's).
    dt : float, optional
        Time step, default 1.
    inside : callable, optional
        ``inside(x, y) -> bool array``: whether world points lie in the cell.
        Called once per step, with the ``9 K`` candidate positions.
    law : {"centroid", "rewritten"}, optional
        The targets (see the module notes). Default ``"centroid"``.

    Returns
    -------
    s, delta : ndarray, shape (K,)
        The new state, in the input order.

    Notes
    -----
    See the module notes for the targets and the step rule. Cost O(K log N).
    Inputs are not modified.

    Examples
    --------
    One robot in a uniform 40 x 5 corridor goes to its middle in one step (a
    full Lloyd step, since ``k_g M dt = 0.1 * 200 > 1``):

    >>> import numpy as np
    >>> from gvgraster.coverage.frenet import build_cell_frame
    >>> yy, xx = np.mgrid[0:5, 0:40]
    >>> pts = np.c_[xx.ravel() + 0.5, yy.ravel() + 0.5]
    >>> edge = np.c_[np.arange(40) + 0.5, np.full(40, 2.5)]
    >>> frame = build_cell_frame(edge, pts, np.ones(200), closed=False, resolution=1.0)
    >>> s, d = coverage_step(frame, [3.0], [1.0])
    >>> positions(frame, s, d).round(6).tolist()
    [[20.0, 2.5]]
    """
    _check_frame(frame)
    s, delta = _check_state(frame, s, delta)
    gain = positive_number(gain, "gain")
    dt = positive_number(dt, "dt")
    if law not in LAWS:
        raise ValueError(f"law must be one of {LAWS}; got {law!r}")
    k = len(s)
    if k == 0:
        return s.copy(), delta.copy()

    lo, hi = region_bounds(frame, s)
    targets = _targets_centroid if law == "centroid" else _targets_rewritten
    s_target, m_tan, normal, centre = targets(frame, s, delta, lo, hi)
    step_s = np.minimum(1.0, gain * m_tan * dt) * (s_target - s)
    d_target, m_norm = normal(frame.curve.wrap(s + step_s))
    step_d = np.minimum(1.0, gain * m_norm * dt) * (d_target - delta)

    # Candidates: the full step, then shorter normal steps, then shorter
    # tangential steps, down to staying put; each robot takes the first that
    # passes.
    ft = np.asarray(_TANGENT_FRACTIONS)[:, None]
    fn = np.asarray(_NORMAL_FRACTIONS)[:, None]
    cs = frame.curve.wrap(s[None, :] + ft * step_s[None, :])
    e_lo, e_hi = frame.eps_at(cs.ravel())
    cd = np.clip((delta[None, :] + fn * step_d[None, :]).ravel(), e_lo, e_hi)
    cd = cd.reshape(cs.shape)
    ok = np.ones(cs.shape, dtype=bool)
    if inside is not None or centre is not None:
        xy = positions(frame, cs.ravel(), cd.ravel())
        if inside is not None:
            ok &= _inside(inside, xy).reshape(cs.shape)
        if centre is not None:
            # Law (5) must not raise H_j = M_j |p_j - C_j|^2 + const: the
            # first-order split can overshoot where C_j lies far inside a bend.
            dist = ((xy.reshape(*cs.shape, 2) - centre[None]) ** 2).sum(axis=-1)
            now = ((positions(frame, s, delta) - centre) ** 2).sum(axis=1)
            ok &= ~(dist > now[None, :] * (1.0 + 1e-12))
    first = np.argmax(ok, axis=0)
    any_ok = ok.any(axis=0)
    cols = np.arange(k)
    s_new = np.where(any_ok, cs[first, cols], s)
    d_new = np.where(any_ok, cd[first, cols], delta)
    return s_new, d_new


def cell_cost(frame, s, delta):
    """The coverage cost ``H^i`` of one cell (Eq. (4), ``f = ||q - p||^2``).

    Parameters
    ----------
    frame : CellFrame
    s, delta : array_like, shape (K,)

    Returns
    -------
    float
        ``sum_j sum_{q in O_j} phi(q) A ||q - p_j||^2`` with ``A`` the pixel
        area; 0 when there are no robots (the cell is then uncovered and its
        cost undefined; :func:`run_coverage` documents how it counts it).

    Notes
    -----
    From the prefix sums, O(K log N). The relative rounding error grows with
    the ratio of the cell's extent to the regions' extent (the moments are
    taken about the cell's centre); about 1e-12 on cells of 1e4 pixels.
    """
    _check_frame(frame)
    s, delta = _check_state(frame, s, delta)
    if len(s) == 0:
        return 0.0
    lo, hi = region_bounds(frame, s)
    m, mx, my, mq2 = _interval_sums(
        frame, lo, hi, [frame.cum_m, frame.cum_mx, frame.cum_my, frame.cum_mq2])
    p = positions(frame, s, delta) - frame.center
    hj = mq2 - 2.0 * (p[:, 0] * mx + p[:, 1] * my) + (p * p).sum(axis=1) * m
    return float(hj.sum())


# ---------------------------------------------------------------------------
# the run


@dataclass(frozen=True, eq=False)
class CoverageResult:
    """The trajectory of a coverage run.

    Robots are numbered by cell, in the order of ``starts`` given to
    :func:`run_coverage`.

    Attributes
    ----------
    positions : ndarray, shape (T + 1, K, 2)
        World positions at the start and after each step taken.
    s, delta : ndarray, shape (T + 1, K)
        Frenet state of every robot at each step (in its own cell's frame).
    cost : ndarray, shape (T + 1,)
        Total cost H (the sum of ``cell_cost``) at each step; H itself, not the
        paper's plotted ``1e-3 H``.
    cell_cost : ndarray, shape (T + 1, C)
        Cost of each cell at each step (0 for a cell without robots).
    cell : ndarray of intp, shape (K,)
        Cell index of each robot.
    steps : int
        T, the number of steps taken: the step at which the run stopped.
    converged : bool
        Whether it stopped because the fastest robot moved less than ``tol``
        (otherwise it ran out of steps).
    """

    positions: np.ndarray
    s: np.ndarray | None
    delta: np.ndarray | None
    cost: np.ndarray
    cell_cost: np.ndarray | None
    cell: np.ndarray
    steps: int
    converged: bool


def _per_cell(value, n, name):
    if value is None or callable(value):
        return [value] * n
    seq = list(value)
    if len(seq) != n:
        raise ValueError(f"{name} must be a callable or a sequence of {n} callables "
                         f"(one per cell); got {len(seq)} items")
    for v in seq:
        if v is not None and not callable(v):
            raise TypeError(f"{name} items must be callables or None; "
                            f"got {type(v).__name__}")
    return seq


def _place_all(frames, starts, insides):
    """(state, cell_of): each cell's robots placed, and the cell of each robot."""
    state = []
    cell_of = []
    for i, (f, xy) in enumerate(zip(frames, starts)):
        xy = np.asarray(xy, dtype=float)
        if xy.size == 0:
            xy = np.zeros((0, 2))
        st = place_robots(f, xy, inside=insides[i])
        state.append(st)
        cell_of.append(np.full(len(xy), i, dtype=np.intp))
    cell_of = np.concatenate(cell_of) if cell_of else np.zeros(0, dtype=np.intp)
    return state, cell_of


def _compiled_cells(frames, bounds, law):
    """The frames as :class:`gvgraster.coverage._control.Cells` reads them."""
    cells = []
    for f in frames:
        curve = f.curve
        splines = [b for b in (curve.spline, curve._d1, curve._d2) if b is not None]
        cells.append((f.closed, f.length, f.resolution, _TINY * f.mass, f.center, f.bin_width, f.s, f.eps_lo,
                      f.eps_hi, curve.s_samples, curve.u_samples,
                      [(b.t, b.c, b.k, b.extrapolate == "periodic") for b in splines],
                      [getattr(f, name) for name in _control.CUMS]))
    return _control.Cells(cells, bounds, law == "rewritten", _NORMAL_FRACTIONS, _TANGENT_FRACTIONS, _MIN_STRETCH,
                          SLAB_HALF_WIDTH)


def _steps(frames, state, cell_of, insides, *, gain, dt, law):
    """Yield ``(positions (K, 2), s (K,), delta (K,), cost of each cell (C,))``
    of the placed ``state``, then after every step, without end.

    A step is :func:`coverage_step` in every cell, and the positions and
    costs are those of :func:`positions` and :func:`cell_cost`, to the last
    bit; but all the cells' robots are stepped at once, by the kernels of
    :mod:`gvgraster.coverage._control`, which do the same operations, and
    each ``inside`` is called once a step with all its cell's candidates
    (or, where all are :class:`InLabel` tests on one label image, the kernel
    tests the candidates, each robot's up to the first that passes).
    """
    checked = [_check_state(f, s, d) for f, (s, d) in zip(frames, state)]
    s = np.concatenate([st for st, _ in checked] + [np.zeros(0)])
    delta = np.concatenate([d for _, d in checked] + [np.zeros(0)])
    bounds = np.searchsorted(cell_of, np.arange(len(frames) + 1))  # the robots are numbered by cell
    cells = _compiled_cells(frames, bounds, law)
    rows = np.arange(len(s))
    one = _one_label_image(insides)  # then every robot's cell's label, and the candidates tested in the kernel
    if one is not None:
        labels = np.repeat(np.array([t.label for t in insides], np.int64), np.diff(bounds))
        # as the kernel reads them (int32, else int64; bool), made once, not at every step
        image = np.ascontiguousarray(one.labels, np.int32 if one.labels.dtype == np.int32 else np.int64)
        allowed = None if one.allowed is None else np.ascontiguousarray(one.allowed, bool)
        (x0, y0), yaw = one.frame.origin, one.frame.yaw
        turn = (1.0, 0.0) if yaw == 0.0 else (math.cos(-yaw), math.sin(-yaw))  # frame._turn's, by minus the yaw
        frame = (float(x0), float(y0), float(one.frame.resolution), *turn)
    while True:
        pos, terms, speed = cells.regions(s, delta)
        # cell_cost's sums, by numpy (pairwise), in the robots' order
        costs = np.array([terms[a:b].sum() for a, b in zip(bounds[:-1], bounds[1:])])
        yield pos, s, delta, costs
        if one is not None:  # each robot's first candidate that passes, else it stays
            s, delta = cells.step(s, delta, speed**3, gain, dt, image, labels, allowed, frame)
        else:
            cs, cd, xy, ok = cells.candidates(s, delta, speed**3, gain, dt)
            for inside, a, b in zip(insides, bounds[:-1], bounds[1:]):
                if inside is not None and b > a:
                    ok[a:b] &= _inside(inside, xy[a:b].reshape(-1, 2)).reshape(b - a, -1)
            first = ok.argmax(axis=1)
            take = ok[rows, first]
            s = np.where(take, cs[rows, first], s)
            delta = np.where(take, cd[rows, first], delta)
        if not (np.isfinite(s).all() and np.isfinite(delta).all()):
            raise ValueError("s and delta must be finite")  # as positions() would say of this state


def _one_label_image(insides):
    """The first of ``insides`` if all are :class:`InLabel` tests on one
    label image (and one ``allowed``), else None."""
    if not insides or not all(isinstance(t, InLabel) for t in insides):
        return None
    first = insides[0]
    same = all(t.labels is first.labels and t.allowed is first.allowed and t.frame == first.frame for t in insides)
    return first if same else None


def run_coverage(frames: Sequence[CellFrame], starts: Sequence[ArrayLike], *, gain: float = 0.1, dt: float = 1.0,
                 steps: int = 400, tol: float | None = None, inside: Sequence[Callable] | None = None,
                 progress: Callable[[int, float], None] | None = None, law: str = "centroid") -> CoverageResult:
    """Run the coverage controller in every cell.

    Parameters
    ----------
    frames : sequence of CellFrame, length C
        One frame per cell.
    starts : sequence of array_like, length C
        ``starts[i]`` has shape ``(K_i, 2)``: the initial world positions of the
        robots of cell ``i`` (projected by :func:`place_robots`). ``K_i = 0`` is
        allowed: that cell is uncovered and adds 0 to H.
    gain : float, optional
        ``k_g``, default 0.1.
    dt : float, optional
        Time step, default 1.
    steps : int, optional
        Maximum number of steps, default 400.
    tol : float, optional
        Stop when no robot moves more than ``tol`` (world units) in a step.
        Default a tenth of the smallest cell resolution.
    inside : callable or sequence of callables, optional
        ``inside(x, y) -> bool array`` per cell (or one for every cell): where a
        robot may stand. Without it, robots are only kept within each cell's
        normal extent.
    progress : callable, optional
        Called as ``progress(step, H)`` after the initial state (step 0) and
        after every step.
    law : {"centroid", "rewritten"}, optional
        The controller's targets (see the module notes). Default ``"centroid"``.

    Returns
    -------
    CoverageResult

    Notes
    -----
    Each step costs O(K log N) per cell. Cells do not interact. The steps,
    positions and costs are those of :func:`coverage_step`, :func:`positions`
    and :func:`cell_cost` in every cell, to the last bit, but compiled and
    done for all cells at once (see Complexity in the module notes); each
    ``inside`` is called once a step, with the ``9 K_i`` candidates of its
    cell (or, where all are :class:`InLabel` tests on one label image, the
    kernel tests them, up to each robot's first that passes). The same
    inputs give identical outputs. Inputs are not modified.

    The stopping test looks at the motion, not at the targets: where
    ``k_g M dt`` is small (a light density, such as the paper's
    ``1e-8 r^2``), a robot creeps at ``k_g M dt`` times its distance to its
    target per step and the run stops while it is still about
    ``tol / (k_g M dt)`` away. Lower ``tol`` or raise ``dt`` there.
    """
    frames = list(frames)
    for f in frames:
        _check_frame(f)
    starts = list(starts)
    c = len(frames)
    if len(starts) != c:
        raise ValueError(f"starts must hold one array per frame ({c}); got {len(starts)}")
    try:
        steps = int(steps)
    except (TypeError, ValueError):
        raise TypeError(f"steps must be an integer; got {steps!r}") from None
    if steps < 0:
        raise ValueError(f"steps must be >= 0; got {steps}")
    gain = positive_number(gain, "gain")
    dt = positive_number(dt, "dt")
    if tol is None:
        tol = 0.1 * min((f.resolution for f in frames), default=1.0)
    else:
        tol = float(tol)
        if not (np.isfinite(tol) and tol >= 0):
            raise ValueError(f"tol must be finite and >= 0; got {tol!r}")
    insides = _per_cell(inside, c, "inside")
    if law not in LAWS:
        raise ValueError(f"law must be one of {LAWS}; got {law!r}")
    if progress is not None and not callable(progress):
        raise TypeError(f"progress must be callable; got {type(progress).__name__}")

    state, cell_of = _place_all(frames, starts, insides)
    k = len(cell_of)
    run = _steps(frames, state, cell_of, insides, gain=gain, dt=dt, law=law)
    pos, s_all, d_all, costs = next(run)
    hist_p, hist_s, hist_d, hist_c = [pos], [s_all], [d_all], [costs]
    if progress is not None:
        progress(0, float(costs.sum()))
    converged = False
    taken = 0
    for t in range(1, steps + 1):
        pos, s_all, d_all, costs = next(run)
        moved = np.hypot(*(pos - hist_p[-1]).T).max() if k else 0.0
        hist_p.append(pos)
        hist_s.append(s_all)
        hist_d.append(d_all)
        hist_c.append(costs)
        taken = t
        if progress is not None:
            progress(t, float(costs.sum()))
        if moved < tol:
            converged = True
            break
    cell_costs = np.array(hist_c).reshape(-1, c)
    return CoverageResult(
        positions=np.array(hist_p).reshape(-1, k, 2),
        s=np.array(hist_s).reshape(-1, k),
        delta=np.array(hist_d).reshape(-1, k),
        cost=cell_costs.sum(axis=1),
        cell_cost=cell_costs,
        cell=cell_of,
        steps=taken,
        converged=converged,
    )
