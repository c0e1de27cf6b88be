"""Frenet frames of GVG edges: the curve gamma(s) and each pixel's (s, r).

Section IV of the paper represents a GVG edge as a C2 curve
``gamma : [0, L] -> R^2`` parametrised by arc length, with unit tangent
``tau = dgamma/ds``, normal ``v = R tau`` where ``R = [[0, 1], [-1, 0]]``
(``tau`` turned clockwise by 90 degrees) and curvature ``kappa``. Every point of
the edge's cell is written ``q = gamma(s) + r v(s)`` (Lemma 2: ``gamma(s)`` is the
point of the edge nearest to ``q``), and the area element is
``dq = (1 - r kappa) ds dr``.

This module builds that frame once per cell:

- :func:`fit_curve` smooths the edge's pixel polyline into a spline and
  re-parametrises it by arc length (:class:`Curve`);
- :func:`build_cell_frame` projects the cell's pixels onto the curve, sorts them
  by ``s`` and stores prefix sums of their mass moments (:class:`CellFrame`), so
  that the controller (:mod:`gvgraster.coverage.control`) finds the mass and centroid of
  any interval of ``s`` with two binary searches.

All coordinates are world coordinates (x right, y up).

Shapes: P polyline points, M dense curve samples, N pixels, B s-bins,
Q query points or parameters.

Sign of the curvature
---------------------
``kappa`` is signed so that the Jacobian of ``(s, r) -> q`` is ``1 - r kappa``:
``kappa > 0`` where the curve bends toward ``+v`` (a clockwise turn, since ``v``
is the right-hand normal). On a circle traversed clockwise, ``v`` points to the
centre and ``kappa = +1/R``; counter-clockwise, ``v`` points outward and
``kappa = -1/R``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike
from scipy.ndimage import gaussian_filter1d

from gvgraster._validate import positive_number
from gvgraster.coverage import _frenet

if TYPE_CHECKING:
    from scipy.interpolate import BSpline  # imported where a spline is fitted: only the Frenet laws need it

__all__ = [
    "Curve",
    "CellFrame",
    "fit_curve",
    "build_cell_frame",
]

#: Default width, in pixels, of the Gaussian that smooths a polyline.
DEFAULT_SIGMA = 3.0

#: Dense samples per pixel of curve length, for the arc-length table (the
#: nearest-point search starts from every SAMPLES_PER_PIXEL-th of them).
SAMPLES_PER_PIXEL = 8

# Newton steps that refine a projection after the nearest-sample guess.
_NEWTON_STEPS = 3

# Pixel arc lengths are rounded to multiples of this many pixels.
_S_QUANTUM = 2.0**-20

# Three-point Gauss-Legendre rule on [-1, 1], for the arc length of each
# sample interval.
_GAUSS_X = np.array([-np.sqrt(3.0 / 5.0), 0.0, np.sqrt(3.0 / 5.0)])
_GAUSS_W = np.array([5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0])


def _readonly(a):
    a = np.asarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Curve:
    """A C2 curve ``gamma(s)`` parametrised by arc length ``s``.

    Built by :func:`fit_curve`. The geometry is a B-spline ``g(u)`` in its own
    parameter ``u``; a dense table maps arc length to ``u``, so evaluating at
    ``s`` lands exactly on the spline, at the place whose arc length from the
    start is ``s`` to within about ``1e-6`` pixel.

    Attributes
    ----------
    spline : scipy.interpolate.BSpline
        ``g(u)``, values of shape (2,) (periodic for loops).
    closed : bool
        True for a loop: ``s`` is periodic in ``[0, length)``.
    length : float
        ``L``, the arc length of the curve, in world units.
    resolution : float
        The pixel size the curve was fitted at.
    s_samples : ndarray, shape (M,)
        Increasing arc length of the dense samples, from 0 to ``length``.
    u_samples : ndarray, shape (M,)
        Spline parameter of the dense samples.
    xy_samples : ndarray, shape (M, 2)
        ``gamma(s_samples)``.
    tangent_samples : ndarray, shape (M, 2)
        ``tau(s_samples)``.
    """

    spline: BSpline
    closed: bool
    length: float
    resolution: float
    s_samples: np.ndarray
    u_samples: np.ndarray
    xy_samples: np.ndarray
    tangent_samples: np.ndarray
    _d1: BSpline
    _d2: BSpline | None
    _coarse_xy: np.ndarray
    _coarse_index: np.ndarray

    @cached_property
    def _pieces(self):
        """The spline's polynomial pieces (:func:`_power_basis`), made once
        for every projection onto the curve."""
        return _power_basis(self.spline)

    # -- evaluation ---------------------------------------------------------
    def wrap(self, s):
        """Map arc lengths to the curve's range.

        Parameters
        ----------
        s : array_like, shape (Q,)

        Returns
        -------
        ndarray, shape (Q,)
            ``s mod L`` for a loop (in ``[0, L)``), ``s`` clipped to ``[0, L]``
            otherwise.
        """
        s = np.asarray(s, dtype=float)
        if self.closed:
            w = np.mod(s, self.length)
            # np.mod can return L itself for tiny negative inputs.
            return np.where(w >= self.length, 0.0, w)
        return np.clip(s, 0.0, self.length)

    def _u(self, s):
        return np.interp(self.wrap(s), self.s_samples, self.u_samples)

    def evaluate(self, s):
        """Point, tangent, normal and curvature at arc lengths ``s``.

        Parameters
        ----------
        s : array_like, shape (Q,)
            Arc lengths (wrapped or clipped as by :meth:`wrap`).

        Returns
        -------
        xy : ndarray, shape (Q, 2)
            ``gamma(s)``.
        tau : ndarray, shape (Q, 2)
            Unit tangent.
        v : ndarray, shape (Q, 2)
            Unit normal ``R tau = (tau_y, -tau_x)``.
        kappa : ndarray, shape (Q,)
            Signed curvature (see the module notes: the Jacobian is
            ``1 - r kappa``).
        """
        u = self._u(np.atleast_1d(s))
        xy = self.spline(u)
        d1 = self._d1(u)
        speed = np.hypot(d1[:, 0], d1[:, 1])
        speed = np.maximum(speed, np.finfo(float).tiny)
        tau = d1 / speed[:, None]
        v = np.stack([tau[:, 1], -tau[:, 0]], axis=1)
        if self._d2 is None:
            kappa = np.zeros(len(u))
        else:
            d2 = self._d2(u)
            kappa = (d1[:, 1] * d2[:, 0] - d1[:, 0] * d2[:, 1]) / speed**3
        return xy, tau, v, kappa

    def point(self, s):
        """``gamma(s)``, shape (Q, 2), for arc lengths ``s`` of shape (Q,)."""
        return self.spline(self._u(np.atleast_1d(s)))

    # -- projection ---------------------------------------------------------
    def project(self, points):
        """Frenet coordinates of world points (the Lemma 2 projection).

        Parameters
        ----------
        points : array_like, shape (Q, 2)
            World points.

        Returns
        -------
        s : ndarray, shape (Q,)
            Arc length of the point of the curve nearest to each point.
        r : ndarray, shape (Q,)
            Signed offset ``(q - gamma(s)) . v(s)`` along the normal.

        Notes
        -----
        The nearest of the coarse samples (one per pixel of length, found
        by :func:`gvgraster.coverage._frenet.nearest_samples`, fastest for
        points in raster order) is refined by one step along its tangent
        and Newton steps on ``(q - gamma(s)) . tau(s) = 0``, all kept
        between the neighbouring coarse samples (compiled, point by point,
        on the spline's pieces). Points beyond an end of an open curve
        project onto that end (``s = 0`` or ``s = L``); their ``r`` is then
        the normal component of ``q - gamma(s)``. Cost O(Q log M).
        """
        q = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 2))
        breaks, coef = self._pieces
        return _frenet.frenet_project(breaks, coef, self.closed, self.spline.k >= 2, self.length, self.s_samples,
                                      self.u_samples, self.xy_samples, self.tangent_samples, self._coarse_index, q,
                                      _frenet.nearest_samples(self._coarse_xy, q), _NEWTON_STEPS)


def _power_basis(spline):
    """The pieces of a B-spline of degree <= 3 with values (2,) between its
    knots: their ends (L + 1,) and, of each, the coefficients (L, 4, 2) of
    ``(u - start)^3, ^2, ^1, ^0`` (its Taylor expansion at its start, as
    ``scipy.interpolate.PPoly.from_spline`` makes them)."""
    k = spline.k
    n = len(spline.t) - k - 1
    breaks = np.ascontiguousarray(spline.t[k:n + 1], float)
    coef = np.zeros((n - k, 4, 2))
    factorial = 1.0
    for d in range(k + 1):
        factorial *= max(d, 1)
        coef[:, 3 - d] = spline.derivative(d)(breaks[:-1]) / factorial if d else spline(breaks[:-1])
    return breaks, coef


def _as_points(a, name):
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"{name} must have shape (n, 2); got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        bad = int(np.count_nonzero(~np.isfinite(a).all(axis=1)))
        raise ValueError(f"{name} must be finite; got NaN or inf at {bad} points")
    return a


def _linear_spline(u, pts, periodic):
    """Degree-1 B-spline through ``pts`` at parameters ``u`` (both (m, ...))."""
    from scipy.interpolate import BSpline

    t = np.concatenate([[u[0]], u, [u[-1]]])
    return BSpline(t, pts, 1, extrapolate="periodic" if periodic else True)


def _presmooth(pts, closed, sigma):
    """Gaussian smoothing of the polyline (P, 2), ``sigma`` in points.

    Loops wrap around; open curves are padded by point reflection through their
    end points (``2 p0 - p_k``), which keeps the ends in place and leaves
    straight runs straight.
    """
    if sigma <= 0:
        return pts
    if closed:
        return gaussian_filter1d(pts, sigma, axis=0, mode="wrap")
    k = min(len(pts) - 1, int(np.ceil(4 * sigma)))
    pre = 2 * pts[0] - pts[k:0:-1]
    post = 2 * pts[-1] - pts[-2:-k - 2:-1]
    ext = np.vstack([pre, pts, post])
    return gaussian_filter1d(ext, sigma, axis=0, mode="nearest")[k:k + len(pts)]


def _dedupe(pts, tol):
    keep = np.concatenate([[True], np.abs(np.diff(pts, axis=0)).max(axis=1) > tol])
    return pts[keep]


def _fit_spline(pts, closed, sigma, tol):
    """Interpolating B-spline through the smoothed polyline ``pts`` (P, 2)."""
    from scipy.interpolate import BSpline, splprep

    sm = _dedupe(_presmooth(pts, closed, sigma), tol)
    if closed:
        while len(sm) > 1 and np.abs(sm[-1] - sm[0]).max() <= tol:
            sm = sm[:-1]
    if len(sm) >= 3 or (not closed and len(sm) >= 2):
        pts = sm
    if closed:
        pts_fit = np.vstack([pts, pts[:1]])
    else:
        pts_fit = pts
    chord = np.hypot(*np.diff(pts_fit, axis=0).T)
    u = np.concatenate([[0.0], np.cumsum(chord)])
    k = min(3, len(pts) - 1)
    if k >= 2:
        try:
            with warnings.catch_warnings():
                # FITPACK reports a poor fit as a RuntimeWarning: fall back.
                warnings.simplefilter("error")
                tck, _ = splprep(pts_fit.T, u=u, k=k, s=0.0,
                                 per=1 if closed else 0, quiet=1)
            t, c, k = tck
            spline = BSpline(np.asarray(t), np.asarray(c).T, k,
                             extrapolate="periodic" if closed else True)
            if np.all(np.isfinite(spline.c)):
                return spline
        except (ValueError, RuntimeWarning, TypeError):
            pass
    return _linear_spline(u, pts_fit, closed)


def _resample(pts, closed, spacing):
    """Points at uniform chord-length ``spacing`` along the polyline (P, 2)."""
    ring = np.vstack([pts, pts[:1]]) if closed else pts
    chord = np.hypot(*np.diff(ring, axis=0).T)
    u = np.concatenate([[0.0], np.cumsum(chord)])
    total = u[-1]
    n = max(int(np.ceil(total / spacing)), 2 if not closed else 3)
    if closed:
        t = np.linspace(0.0, total, n, endpoint=False)
    else:
        t = np.linspace(0.0, total, n + 1)
    return np.stack([np.interp(t, u, ring[:, 0]), np.interp(t, u, ring[:, 1])], axis=1)


def fit_curve(curve, *, closed, resolution, sigma=DEFAULT_SIGMA):
    """Fit a C2 arc-length curve to a GVG edge's pixel polyline.

    Parameters
    ----------
    curve : array_like, shape (P, 2)
        World coordinates of the edge's pixel centres, ordered from one end to
        the other. For a loop (``closed=True``) the last point neighbours the
        first; a repeated first point at the end is accepted and dropped.
    closed : bool
        Whether the edge is a loop.
    resolution : float
        Pixel size in world units (about the spacing of the polyline).
    sigma : float, optional
        Width, in pixels, of the Gaussian that smooths the polyline before the
        spline is fitted (default 3). It removes the staircase of a 1-px curve;
        it also shrinks a circle of radius ``R`` by a factor of about
        ``1 - sigma**2 / (2 R**2)`` (0.6 % at ``R = 20`` pixels). On a loop it
        is capped at ``P / (8 pi)`` pixels (a quarter of the loop's radius).
        0 disables it (the spline then interpolates the points).

    Returns
    -------
    Curve
        The fitted curve; ``Curve.length`` is its arc length.

    Notes
    -----
    The polyline is resampled at one-pixel chord spacing, smoothed by the
    Gaussian (wrapping around a loop; at the ends of an open curve the points
    are reflected through the end point, so the ends stay put and straight
    runs stay straight) and interpolated by a cubic B-spline (periodic for a
    loop). The arc length is tabulated on ``SAMPLES_PER_PIXEL`` samples per
    pixel by Gauss-Legendre quadrature.

    Curvature is a pixel-scale quantity on a digital curve: on a staircase the
    smoothed curve still bends by up to about ``0.2 / sigma**2`` per pixel
    around the long steps of shallow slopes, whatever the true curvature. On
    smooth input (exact samples of a circle) ``kappa`` is within 1 % of
    ``1 / R`` for ``R >= 20`` pixels.

    FITPACK's own smoothing (``splprep(s=...)`` with ``s`` about
    ``P * (0.5 * resolution)**2``) was tried first and rejected: it spends the
    residual budget on dropping knots, and bends a circle of radius 20 by up
    to 50 % in curvature even on exact samples.

    Consecutive duplicate points are dropped. Fallbacks for short polylines:
    two distinct points give a straight segment, three a quadratic (a loop of
    fewer than three distinct points is treated as open); a single point (or a
    polyline of one repeated point) becomes a segment of one pixel length
    along +x centred on it. If FITPACK fails, the polyline itself (degree 1,
    curvature 0) is used.

    Cost O(P + M) with M = ``SAMPLES_PER_PIXEL * L / resolution`` dense samples.

    Examples
    --------
    A counter-clockwise circle of radius 50 sampled about a pixel apart:

    >>> import numpy as np
    >>> t = np.linspace(0, 2 * np.pi, 314, endpoint=False)
    >>> c = fit_curve(50 * np.c_[np.cos(t), np.sin(t)], closed=True, resolution=1.0)
    >>> round(c.length / (2 * np.pi * 50), 2)
    1.0
    >>> xy, tau, v, kappa = c.evaluate([0.0])
    >>> round(float(kappa[0]) * 50, 2), round(float(v[0, 0]), 3)   # v points outward
    (-1.0, 1.0)
    """
    pts = _as_points(curve, "curve")
    resolution = positive_number(resolution, "resolution")
    closed = bool(closed)
    try:
        sigma = float(sigma)
    except (TypeError, ValueError):
        raise TypeError(f"sigma must be a number; got {sigma!r}") from None
    if not (np.isfinite(sigma) and sigma >= 0):
        raise ValueError(f"sigma must be finite and >= 0; got {sigma!r}")
    if len(pts) == 0:
        raise ValueError("curve must hold at least one point; got 0")
    tol = 1e-9 * resolution
    pts = _dedupe(pts, tol)
    if closed:
        while len(pts) > 1 and np.abs(pts[-1] - pts[0]).max() <= tol:
            pts = pts[:-1]
        if len(pts) < 3:
            closed = False
    if len(pts) == 1:
        half = np.array([0.5 * resolution, 0.0])
        pts = np.vstack([pts[0] - half, pts[0] + half])
    if len(pts) >= 3:
        pts = _dedupe(_resample(pts, closed, resolution), tol)
    if closed:
        sigma = min(sigma, len(pts) / (8 * np.pi))
    else:
        sigma = min(sigma, (len(pts) - 1) / 4.0)

    spline = _fit_spline(pts, closed, sigma, tol)
    k = spline.k
    n = len(spline.t) - k - 1
    u0, u1 = float(spline.t[k]), float(spline.t[n])
    d1 = spline.derivative(1)
    d2 = spline.derivative(2) if k >= 2 else None

    # Dense table of arc length: Gauss-Legendre on each sample interval.
    chord_len = float(np.hypot(*np.diff(pts, axis=0).T).sum())
    m = max(64, int(np.ceil(SAMPLES_PER_PIXEL * chord_len / resolution))) + 1
    u = np.linspace(u0, u1, m)
    h = np.diff(u)
    mid = 0.5 * (u[:-1] + u[1:])
    ug = mid[:, None] + 0.5 * h[:, None] * _GAUSS_X[None, :]
    sp = np.hypot(*np.moveaxis(d1(ug.ravel()), -1, 0)).reshape(ug.shape)
    # einsum, not BLAS's matrix product, whose result depends on its thread count
    s = np.concatenate([[0.0], np.cumsum(0.5 * h * np.einsum("ij,j->i", sp, _GAUSS_W))])
    length = float(s[-1])
    if not length > 0:
        raise ValueError("curve has zero length after fitting")
    xy = spline(u)
    if closed:
        xy[-1] = xy[0]
    # Coarse samples for the nearest-point search, about one per pixel.
    step = max(1, int(round((m - 1) * resolution / length)))
    coarse = np.arange(0, m - 1, step)
    if not closed:
        coarse = np.append(coarse, m - 1)
    d = d1(u)
    tau = d / np.maximum(np.hypot(d[:, 0], d[:, 1]), np.finfo(float).tiny)[:, None]
    return Curve(
        spline=spline,
        closed=closed,
        length=length,
        resolution=resolution,
        s_samples=_readonly(s),
        u_samples=_readonly(u),
        xy_samples=_readonly(np.ascontiguousarray(xy)),
        tangent_samples=_readonly(np.ascontiguousarray(tau)),
        _d1=d1,
        _d2=d2,
        _coarse_xy=_readonly(np.ascontiguousarray(xy[coarse])),
        _coarse_index=_readonly(coarse.astype(np.int64)),
    )


@dataclass(frozen=True, eq=False)
class CellFrame:
    """One GVG cell in the Frenet frame of its edge, ready for the controller.

    Built once per cell by :func:`build_cell_frame`. The pixels are sorted by
    ``s``; ``cum_*`` are prefix sums over that order with a leading zero, so the
    sum of a quantity over sorted pixels ``i0 <= i < i1`` is
    ``cum[i1] - cum[i0]``, and over the pixels with ``a <= s < b`` it is
    ``cum[searchsorted(s, b)] - cum[searchsorted(s, a)]``.

    Masses are ``m = phi * pixel_area``; ``x, y`` in the moments are relative to
    ``center`` (which keeps the second moments well conditioned).

    Attributes
    ----------
    curve : Curve
        The fitted edge.
    resolution, pixel_area : float
        Pixel size and area (world units).
    center : ndarray, shape (2,)
        Reference point subtracted from the pixel coordinates in the moments
        (the mean of the pixel centres).
    order : ndarray of intp, shape (N,)
        ``order[i]`` is the index, in the ``points`` given to
        :func:`build_cell_frame`, of the i-th pixel by increasing ``s``.
    s : ndarray, shape (N,)
        Sorted arc length of each pixel's projection (``[0, L]``; ``[0, L)``
        for a loop).
    r : ndarray, shape (N,)
        Normal offset of each pixel, in the same order.
    phi : ndarray, shape (N,)
        Density at each pixel, in the same order.
    bin_width : float
        Width of the s-bins of the epsilon bounds (about one pixel).
    eps_lo, eps_hi : ndarray, shape (B,)
        Smallest and largest ``r`` of the cell's pixel centres in each s-bin
        and its two neighbours (``eps_lo <= 0 <= eps_hi``); empty bins are
        interpolated from their neighbours. The paper's ``-epsilon(s)`` and
        ``epsilon(s)``, one per side.
    cum_m, cum_ms, cum_ms2 : ndarray, shape (N + 1,)
        Prefix sums of ``m``, ``m s`` and ``m s^2`` (masses and s-centroids).
    cum_mx, cum_mxs, cum_my, cum_mys : ndarray, shape (N + 1,)
        Prefix sums of ``m x``, ``m x s``, ``m y`` and ``m y s`` (centroids).
    cum_mq2 : ndarray, shape (N + 1,)
        Prefix sum of ``m (x^2 + y^2)`` (with the two above, the cost H).
    cum_mr, cum_mrs, cum_mr2 : ndarray, shape (N + 1,)
        Prefix sums of ``m r``, ``m r s`` (normal centroids) and ``m r^2``.

    The ``* s`` sums let the controller spread each pixel's mass over one
    pixel along ``s`` (see :mod:`gvgraster.coverage.control`).
    """

    curve: Curve
    resolution: float
    pixel_area: float
    center: np.ndarray
    order: np.ndarray
    s: np.ndarray
    r: np.ndarray
    phi: np.ndarray
    bin_width: float
    eps_lo: np.ndarray
    eps_hi: np.ndarray
    cum_m: np.ndarray
    cum_ms: np.ndarray
    cum_ms2: np.ndarray
    cum_mx: np.ndarray
    cum_mxs: np.ndarray
    cum_my: np.ndarray
    cum_mys: np.ndarray
    cum_mq2: np.ndarray
    cum_mr: np.ndarray
    cum_mrs: np.ndarray
    cum_mr2: np.ndarray

    @property
    def length(self):
        """Arc length ``L`` of the edge."""
        return self.curve.length

    @property
    def closed(self):
        """Whether the edge is a loop."""
        return self.curve.closed

    @property
    def n_pixels(self):
        """N, the number of pixels of the cell."""
        return len(self.s)

    @property
    def mass(self):
        """Total mass ``sum(phi) * pixel_area`` of the cell."""
        return float(self.cum_m[-1])

    def eps_at(self, s):
        """Normal extent of the cell at arc lengths ``s``.

        Parameters
        ----------
        s : array_like, shape (Q,)

        Returns
        -------
        lo, hi : ndarray, shape (Q,)
            ``eps_lo`` and ``eps_hi`` of the s-bin of each ``s``.
        """
        s = self.curve.wrap(np.atleast_1d(s))
        b = np.clip((s / self.bin_width).astype(np.intp), 0, len(self.eps_lo) - 1)
        return self.eps_lo[b], self.eps_hi[b]


def _epsilon_bounds(s_sorted, r_sorted, length, resolution, closed):
    nb = max(1, int(round(length / resolution)))
    width = length / nb
    edges = np.arange(nb) * width
    starts = np.searchsorted(s_sorted, edges, side="left")
    ends = np.append(starts[1:], len(s_sorted))
    full = ends > starts
    lo = np.zeros(nb)
    hi = np.zeros(nb)
    if np.any(full):
        # Segments of reduceat run from one non-empty bin's start to the next,
        # so each holds exactly one bin's pixels.
        idx = starts[full]
        centres = (np.arange(nb) + 0.5) * width
        lo = np.interp(centres, centres[full], np.minimum.reduceat(r_sorted, idx))
        hi = np.interp(centres, centres[full], np.maximum.reduceat(r_sorted, idx))
        if nb > 2:
            # Pixels are sparse in s where 1 - r kappa < 1 (the concave side of
            # a bend), so a one-pixel bin can miss the far pixels: widen by one
            # bin on each side.
            mode = "wrap" if closed else "edge"
            lo_p = np.pad(lo, 1, mode=mode)
            hi_p = np.pad(hi, 1, mode=mode)
            lo = np.minimum(np.minimum(lo_p[:-2], lo_p[1:-1]), lo_p[2:])
            hi = np.maximum(np.maximum(hi_p[:-2], hi_p[1:-1]), hi_p[2:])
    return width, np.minimum(lo, 0.0), np.maximum(hi, 0.0)


def build_cell_frame(curve: ArrayLike, points: ArrayLike, phi: ArrayLike, *, closed: bool, resolution: float,
                     pixel_area: float | None = None, sigma: float = DEFAULT_SIGMA) -> CellFrame:
    """Project a cell's pixels onto its edge and precompute prefix sums.

    Parameters
    ----------
    curve : array_like, shape (P, 2)
        The cell's GVG edge as an ordered polyline of world points (see
        :func:`fit_curve`), or an already fitted :class:`Curve`.
    points : array_like, shape (N, 2)
        World coordinates of the centres of the cell's pixels.
    phi : array_like, shape (N,)
        Density at those pixels, finite and ``>= 0``.
    closed : bool
        Whether the edge is a loop (ignored when ``curve`` is a :class:`Curve`).
    resolution : float
        Pixel size in world units.
    pixel_area : float, optional
        Area of one pixel; default ``resolution**2``.
    sigma : float, optional
        Smoothing width in pixels, passed to :func:`fit_curve`.

    Returns
    -------
    CellFrame

    Notes
    -----
    Cost O(N log N) (the nearest-point search and the sort), done once per
    cell; afterwards a sum over any s-interval costs O(log N). Inputs are not
    modified.
    """
    pts = _as_points(points, "points")
    n = len(pts)
    if n == 0:
        raise ValueError("points must hold at least one pixel; got 0")
    phi = np.asarray(phi, dtype=float)
    if phi.shape != (n,):
        raise ValueError(f"phi must have shape ({n},) like points; got {phi.shape}")
    bad = ~np.isfinite(phi) | (phi < 0)
    if np.any(bad):
        raise ValueError("phi must be finite and non-negative; "
                         f"got NaN, inf or negative values at {int(bad.sum())} pixels")
    resolution = positive_number(resolution, "resolution")
    area = resolution**2 if pixel_area is None else positive_number(pixel_area, "pixel_area")

    if isinstance(curve, Curve):
        crv = curve
    else:
        crv = fit_curve(curve, closed=closed, resolution=resolution, sigma=sigma)

    s, r = crv.project(pts)
    # Snap s to a fine grid so that pixels that share a projection up to
    # rounding (a column of pixels across a straight edge) share it exactly and
    # fall on the same side of every interval bound.
    quantum = _S_QUANTUM * resolution
    s = crv.wrap(np.round(s / quantum) * quantum)
    order = np.argsort(s, kind="stable")
    center = pts.mean(axis=0)
    (s, r, ph), cum = _frenet.frame_sums(order, s, r, np.ascontiguousarray(phi), np.ascontiguousarray(pts),
                                         center[0], center[1], area)
    width, eps_lo, eps_hi = _epsilon_bounds(s, r, crv.length, resolution, crv.closed)
    return CellFrame(
        curve=crv,
        resolution=resolution,
        pixel_area=area,
        center=_readonly(center),
        order=_readonly(order),
        s=_readonly(s),
        r=_readonly(r),
        phi=_readonly(ph),
        bin_width=width,
        eps_lo=_readonly(eps_lo),
        eps_hi=_readonly(eps_hi),
        cum_m=_readonly(cum[0]),
        cum_ms=_readonly(cum[1]),
        cum_ms2=_readonly(cum[2]),
        cum_mx=_readonly(cum[3]),
        cum_mxs=_readonly(cum[4]),
        cum_my=_readonly(cum[5]),
        cum_mys=_readonly(cum[6]),
        cum_mq2=_readonly(cum[7]),
        cum_mr=_readonly(cum[8]),
        cum_mrs=_readonly(cum[9]),
        cum_mr2=_readonly(cum[10]),
    )
