"""Tests of gvgraster.coverage.frenet: the fitted edge curve and the cells' Frenet frames.

References are analytic (circles, lines, polar coordinates around an arc) or
brute-force sums written here.
"""

import numpy as np
import pytest

from gvgraster.coverage.frenet import CellFrame, Curve, build_cell_frame, fit_curve


# ---------------------------------------------------------------------------
# helpers


def circle(radius, *, spacing=1.0, clockwise=False, centre=(0.0, 0.0)):
    """Exact samples of a circle, about ``spacing`` apart."""
    n = int(round(2 * np.pi * radius / spacing))
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    if clockwise:
        t = -t
    return np.c_[centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)]


def digital_circle(radius):
    """Pixel centres of a rasterised circle (a staircase), ordered by angle."""
    a = np.linspace(0.0, 2 * np.pi, int(40 * radius), endpoint=False)
    px = np.unique(np.round(radius * np.c_[np.cos(a), np.sin(a)]), axis=0)
    return px[np.argsort(np.arctan2(px[:, 1], px[:, 0]))]


def grid_points(mask, res=1.0, origin=(0.0, 0.0)):
    """World centres of the True pixels of a (H, W) mask (y up)."""
    h = mask.shape[0]
    r, c = np.nonzero(mask)
    return np.c_[origin[0] + (c + 0.5) * res, origin[1] + (h - r - 0.5) * res]


def finite_speed(curve, s, h=1e-4):
    d = (curve.point(s + h) - curve.point(s - h)) / (2 * h)
    return np.hypot(d[:, 0], d[:, 1])


# ---------------------------------------------------------------------------
# fit_curve


@pytest.mark.parametrize("radius", [20.0, 50.0])
@pytest.mark.parametrize("clockwise", [False, True], ids=["ccw", "cw"])
def test_circle_curvature_and_length(radius, clockwise):
    c = fit_curve(circle(radius, clockwise=clockwise), closed=True, resolution=1.0)
    assert isinstance(c, Curve) and c.closed
    assert c.length == pytest.approx(2 * np.pi * radius, rel=0.015)
    s = np.linspace(0, c.length, 500, endpoint=False)
    xy, tau, v, kappa = c.evaluate(s)
    # Sign convention: v = R tau is the right-hand normal; kappa > 0 where
    # the curve bends toward +v (clockwise): there v points to the centre.
    sign = 1.0 if clockwise else -1.0
    np.testing.assert_allclose(kappa * radius, sign, rtol=0.02)
    outward = xy / np.hypot(xy[:, 0], xy[:, 1])[:, None]
    np.testing.assert_allclose(np.einsum("ij,ij->i", v, outward), -sign, atol=1e-3)
    np.testing.assert_allclose(np.hypot(xy[:, 0], xy[:, 1]), radius, atol=0.25)


def test_digital_circle_mean_curvature_and_length():
    radius = 40.0
    c = fit_curve(digital_circle(radius), closed=True, resolution=1.0)
    assert c.length == pytest.approx(2 * np.pi * radius, rel=0.01)
    _, _, _, kappa = c.evaluate(np.linspace(0, c.length, 2000, endpoint=False))
    # Pointwise the staircase leaves wiggles; on average the curvature is 1/R
    # (and its integral is exactly the turning number 2 pi).
    assert np.mean(kappa) * radius == pytest.approx(-1.0, rel=0.02)
    assert np.median(np.abs(kappa)) * radius == pytest.approx(1.0, rel=0.1)


@pytest.mark.parametrize("direction", [(1.0, 0.0), (0.0, 1.0), (1.0, 1.0), (-3.0, 1.0)],
                         ids=["x", "y", "diagonal", "oblique"])
def test_straight_line_has_zero_curvature(direction):
    d = np.asarray(direction) / np.hypot(*direction)
    pts = np.arange(60.0)[:, None] * d + [3.0, -2.0]
    c = fit_curve(pts, closed=False, resolution=1.0)
    assert c.length == pytest.approx(59.0, rel=1e-6)
    s = np.linspace(0, c.length, 300)
    xy, tau, v, kappa = c.evaluate(s)
    assert np.abs(kappa).max() < 1e-6
    np.testing.assert_allclose(tau, np.broadcast_to(d, tau.shape), atol=1e-6)
    np.testing.assert_allclose(xy, pts[0] + s[:, None] * d, atol=1e-6)
    np.testing.assert_allclose(v, np.broadcast_to([d[1], -d[0]], v.shape), atol=1e-6)


def test_digital_line_curvature_is_small():
    x = np.arange(200.0)
    c = fit_curve(np.c_[x, np.round(0.3 * x)], closed=False, resolution=1.0)
    _, _, _, kappa = c.evaluate(np.linspace(0, c.length, 1000))
    assert np.abs(kappa).max() < 0.05
    np.testing.assert_allclose(c.point([0.0, c.length]), [[0, 0], [199, 60]], atol=1e-9)


@pytest.mark.parametrize("closed", [False, True], ids=["open", "loop"])
def test_arc_length_parametrisation(closed):
    if closed:
        pts = digital_circle(25.0) + [100.0, 50.0]
    else:
        t = np.linspace(0, 3, 120)
        pts = np.c_[40 * t, 15 * np.sin(2 * t)]
    c = fit_curve(pts, closed=closed, resolution=1.0)
    s = np.linspace(0.01, c.length - 0.01, 2000)
    np.testing.assert_allclose(finite_speed(c, s), 1.0, atol=1e-3)
    assert c.s_samples[0] == 0.0 and c.s_samples[-1] == pytest.approx(c.length)
    assert np.all(np.diff(c.s_samples) > 0)
    # The table agrees with the chord length of a fine sampling.
    fine = c.point(np.linspace(0, c.length, 200001))
    chord = np.hypot(*np.diff(fine, axis=0).T).sum()
    assert chord == pytest.approx(c.length, rel=1e-6)


def test_loop_is_periodic():
    c = fit_curve(digital_circle(15.0), closed=True, resolution=1.0)
    s = np.array([0.3, 5.0, 17.2])
    np.testing.assert_allclose(c.point(s + c.length), c.point(s), atol=1e-9)
    np.testing.assert_allclose(c.point(s - c.length), c.point(s), atol=1e-9)
    np.testing.assert_allclose(c.wrap(s + 2 * c.length), s, atol=1e-9)
    np.testing.assert_allclose(c.point([0.0]), c.point([c.length]), atol=1e-9)


def test_repeated_first_point_on_a_loop_is_dropped():
    pts = digital_circle(15.0)
    a = fit_curve(pts, closed=True, resolution=1.0)
    b = fit_curve(np.vstack([pts, pts[:1]]), closed=True, resolution=1.0)
    assert a.length == pytest.approx(b.length, rel=1e-12)


@pytest.mark.parametrize(
    "pts, length",
    [
        ([[2.0, 3.0]], 1.0),                                # one point: one pixel
        ([[2.0, 3.0], [2.0, 3.0], [2.0, 3.0]], 1.0),        # one point repeated
        ([[0.0, 0.0], [3.0, 4.0]], 5.0),                    # a segment
        ([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [2.0, 0.0]], 2.0),  # a duplicate
        ([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]], 2 * np.sqrt(2)),   # three points
    ],
    ids=["single", "single-repeated", "segment", "duplicate", "three"],
)
def test_short_polylines(pts, length):
    c = fit_curve(pts, closed=False, resolution=1.0)
    assert c.length == pytest.approx(length, rel=1e-6)
    s = np.linspace(0, c.length, 11)
    xy, tau, v, kappa = c.evaluate(s)
    assert np.all(np.isfinite(xy)) and np.all(np.isfinite(kappa))
    np.testing.assert_allclose(np.hypot(tau[:, 0], tau[:, 1]), 1.0)


def test_tiny_loop_falls_back_to_open():
    c = fit_curve([[0.0, 0.0], [1.0, 0.0]], closed=True, resolution=1.0)
    assert not c.closed and c.length == pytest.approx(1.0)


def test_fit_curve_does_not_modify_input():
    pts = digital_circle(10.0)
    before = pts.copy()
    fit_curve(pts, closed=True, resolution=1.0)
    np.testing.assert_array_equal(pts, before)


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(curve=np.zeros((3, 3))), ValueError, r"curve must have shape \(n, 2\)"),
        (dict(curve=[[0.0, np.nan], [1.0, 0.0]]), ValueError, "curve must be finite"),
        (dict(curve=np.zeros((0, 2))), ValueError, "at least one point"),
        (dict(resolution=0.0), ValueError, "resolution must be finite and positive"),
        (dict(resolution="a"), TypeError, "resolution must be a number"),
        (dict(sigma=-1.0), ValueError, "sigma must be finite and >= 0"),
    ],
    ids=["shape", "nan", "empty", "resolution", "resolution-type", "sigma"],
)
def test_fit_curve_errors(kwargs, error, match):
    args = dict(curve=[[0.0, 0.0], [1.0, 0.0]], closed=False, resolution=1.0)
    args.update(kwargs)
    curve = args.pop("curve")
    with pytest.raises(error, match=match):
        fit_curve(curve, **args)


# ---------------------------------------------------------------------------
# Frenet coordinates


def annulus_sector(radius, half_width, t0, t1, n=161):
    c = n / 2
    yy, xx = np.mgrid[0:n, 0:n]
    x, y = xx + 0.5 - c, n - yy - 0.5 - c
    rho, th = np.hypot(x, y), np.arctan2(y, x)
    mask = (np.abs(rho - radius) < half_width) & (th > t0) & (th < t1)
    return grid_points(mask) - c


@pytest.mark.parametrize("sigma, tol_s, tol_r", [(0.0, 0.02, 0.02), (3.0, 0.6, 0.2)],
                         ids=["exact-arc", "smoothed"])
@pytest.mark.parametrize("clockwise", [False, True], ids=["ccw", "cw"])
def test_frenet_coordinates_on_annulus_sector(sigma, tol_s, tol_r, clockwise):
    R, t0, t1 = 50.0, -0.6, 0.9
    pts = annulus_sector(R, 12.0, t0, t1)
    t = np.linspace(t0, t1, int(R * (t1 - t0)) + 1)
    if clockwise:
        t = t[::-1]
    arc = R * np.c_[np.cos(t), np.sin(t)]
    phi = np.ones(len(pts))
    f = build_cell_frame(arc, pts, phi, closed=False, resolution=1.0, sigma=sigma)
    assert isinstance(f, CellFrame)
    assert f.length == pytest.approx(R * (t1 - t0), abs=2 * tol_s)
    q = pts[f.order]
    rho, th = np.hypot(q[:, 0], q[:, 1]), np.arctan2(q[:, 1], q[:, 0])
    s_ref = R * ((t1 - th) if clockwise else (th - t0))
    r_ref = (R - rho) if clockwise else (rho - R)   # v outward on a ccw arc
    away = (th > t0 + 0.05) & (th < t1 - 0.05)      # off the ends
    np.testing.assert_allclose(f.s[away], s_ref[away], atol=tol_s)
    np.testing.assert_allclose(f.r[away], r_ref[away], atol=tol_r)
    # Normal extent: the annulus is 12 px either side of the arc (pixel centres).
    assert np.median(f.eps_hi) == pytest.approx(11.5, abs=0.6)
    assert np.median(f.eps_lo) == pytest.approx(-11.5, abs=0.6)


def test_points_beyond_the_ends_project_to_the_ends():
    mask = np.ones((9, 30), bool)
    pts = grid_points(mask)
    edge = np.c_[np.arange(5, 25) + 0.5, np.full(20, 4.5)]
    f = build_cell_frame(edge, pts, np.ones(len(pts)), closed=False, resolution=1.0)
    q = pts[f.order]
    np.testing.assert_array_equal(f.s[q[:, 0] < 5], 0.0)
    np.testing.assert_allclose(f.s[q[:, 0] > 25], f.length)
    # r is the normal component: v = R tau = (0, -1) for an edge along +x.
    np.testing.assert_allclose(f.r, -(q[:, 1] - 4.5), atol=1e-9)


def test_loop_frame_s_is_periodic_and_r_is_radial():
    n, R = 121, 35.0
    yy, xx = np.mgrid[0:n, 0:n]
    x, y = xx + 0.5 - n / 2, n - yy - 0.5 - n / 2
    rho = np.hypot(x, y)
    mask = np.abs(rho - R) < 10
    pts = grid_points(mask) - n / 2
    f = build_cell_frame(circle(R), pts, np.ones(len(pts)), closed=True,
                         resolution=1.0, sigma=0.0)
    assert f.closed
    assert np.all(f.s >= 0) and np.all(f.s < f.length)
    q = pts[f.order]
    np.testing.assert_allclose(f.r, np.hypot(q[:, 0], q[:, 1]) - R, atol=0.02)
    th = np.mod(np.arctan2(q[:, 1], q[:, 0]), 2 * np.pi)
    ds = np.abs(f.s - th * R * f.length / (2 * np.pi * R))
    np.testing.assert_array_less(np.minimum(ds, f.length - ds), 0.05)


# ---------------------------------------------------------------------------
# CellFrame contents


@pytest.fixture
def random_cell():
    rng = np.random.default_rng(7)
    t = np.linspace(0, 2.5, 100)
    edge = np.c_[30 * t, 10 * np.sin(1.5 * t)]
    pts = edge[rng.integers(0, len(edge), 3000)] + rng.normal(0, 5, (3000, 2))
    phi = rng.uniform(0, 3, 3000)
    return edge, pts, phi


def test_prefix_sums_match_brute_force(random_cell):
    edge, pts, phi = random_cell
    f = build_cell_frame(edge, pts, phi, closed=False, resolution=0.5, pixel_area=0.3)
    assert np.array_equal(np.sort(f.order), np.arange(len(pts)))
    assert np.all(np.diff(f.s) >= 0)
    np.testing.assert_array_equal(f.phi, phi[f.order])
    m = phi[f.order] * 0.3
    xy = pts[f.order] - f.center
    s, r = f.s, f.r
    quantities = {
        "cum_m": m, "cum_ms": m * s, "cum_ms2": m * s * s,
        "cum_mx": m * xy[:, 0], "cum_mxs": m * xy[:, 0] * s,
        "cum_my": m * xy[:, 1], "cum_mys": m * xy[:, 1] * s,
        "cum_mq2": m * (xy ** 2).sum(axis=1),
        "cum_mr": m * r, "cum_mrs": m * r * s, "cum_mr2": m * r * r,
    }
    rng = np.random.default_rng(1)
    i0, i1 = np.sort(rng.integers(0, len(pts) + 1, (2, 50)), axis=0)
    for name, q in quantities.items():
        cum = getattr(f, name)
        assert cum.shape == (len(pts) + 1,) and cum[0] == 0.0
        got = cum[i1] - cum[i0]
        want = np.array([q[a:b].sum() for a, b in zip(i0, i1)])
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10 * np.abs(q).sum(),
                                   err_msg=name)
    assert f.mass == pytest.approx(m.sum())


def test_frame_s_and_r_reproduce_the_points(random_cell):
    edge, pts, phi = random_cell
    f = build_cell_frame(edge, pts, phi, closed=False, resolution=1.0)
    xy, tau, v, _ = f.curve.evaluate(f.s)
    q = pts[f.order]
    interior = (f.s > 0) & (f.s < f.length)
    back = xy + f.r[:, None] * v
    np.testing.assert_allclose(back[interior], q[interior], atol=1e-4)
    # Lemma 2: gamma(s) is the nearest point of the curve (checked on a fine
    # sampling of the curve, for a subset of the pixels).
    fine = f.curve.point(np.linspace(0, f.length, 20001))
    sub = q[::25]
    d_best = np.sqrt(((sub[:, None, :] - fine[None]) ** 2).sum(-1)).min(axis=1)
    d_got = np.hypot(*(sub - xy[::25]).T)
    np.testing.assert_allclose(d_got, d_best, atol=2e-3)


def test_epsilon_bounds_of_a_corridor():
    mask = np.ones((11, 40), bool)
    pts = grid_points(mask)
    edge = np.c_[np.arange(40) + 0.5, np.full(40, 5.5)]
    f = build_cell_frame(edge, pts, np.ones(len(pts)), closed=False, resolution=1.0)
    assert len(f.eps_lo) == 39
    np.testing.assert_allclose(f.eps_lo, -5.0)
    np.testing.assert_allclose(f.eps_hi, 5.0)
    lo, hi = f.eps_at([0.0, 17.3, f.length])
    np.testing.assert_allclose(lo, -5.0)
    np.testing.assert_allclose(hi, 5.0)


def test_frame_is_read_only_and_inputs_unchanged(random_cell):
    edge, pts, phi = random_cell
    copies = [a.copy() for a in (edge, pts, phi)]
    f = build_cell_frame(edge, pts, phi, closed=False, resolution=1.0)
    for a, b in zip((edge, pts, phi), copies):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError):
        f.cum_m[0] = 1.0
    with pytest.raises(AttributeError):
        f.resolution = 2.0


def test_build_from_fitted_curve_is_identical(random_cell):
    edge, pts, phi = random_cell
    a = build_cell_frame(edge, pts, phi, closed=False, resolution=1.0)
    b = build_cell_frame(a.curve, pts, phi, closed=False, resolution=1.0)
    np.testing.assert_array_equal(a.s, b.s)
    np.testing.assert_array_equal(a.cum_mq2, b.cum_mq2)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(phi=-np.ones(4)), "phi must be finite and non-negative"),
        (dict(phi=np.ones(3)), r"phi must have shape \(4,\)"),
        (dict(points=np.zeros((0, 2)), phi=np.zeros(0)), "at least one pixel"),
        (dict(pixel_area=-1.0), "pixel_area must be finite and positive"),
    ],
    ids=["negative-phi", "phi-shape", "no-pixels", "pixel-area"],
)
def test_build_cell_frame_errors(kwargs, match):
    args = dict(points=np.array([[0.0, 0.0], [1, 0], [2, 0], [3, 1]]), phi=np.ones(4),
                closed=False, resolution=1.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        build_cell_frame([[0.0, 0.0], [3.0, 0.0]], **args)


def newton_by_arrays(curve, points, steps=3):
    """The projection's Newton steps written with Curve.evaluate (whole arrays,
    the spline evaluated by scipy), from the nearest coarse sample as a k-d
    tree gives it: the reference for the compiled steps."""
    from scipy.spatial import cKDTree

    q = np.asarray(points, float)
    idx = curve._coarse_index
    _, j = cKDTree(curve.xy_samples[idx]).query(q)
    s_c = curve.s_samples[idx]
    s_i = s_c[j]
    ds = np.einsum("ij,ij->i", q - curve.xy_samples[idx[j]], curve.tangent_samples[idx[j]])
    lo = s_c[np.maximum(j - 1, 0)] - s_i
    hi = s_c[np.minimum(j + 1, len(idx) - 1)] - s_i
    if curve.closed:
        lo = np.where(j > 0, lo, s_c[-1] - curve.length)
        hi = np.where(j < len(idx) - 1, hi, curve.length - s_i)
    off = np.clip(ds, lo, hi)
    for _ in range(steps):
        xy, tau, v, kappa = curve.evaluate(curve.wrap(s_i + off))
        d = q - xy
        r = np.einsum("ij,ij->i", d, v)
        off = np.clip(off + np.einsum("ij,ij->i", d, tau) / np.maximum(1.0 - r * kappa, 0.1), lo, hi)
    s = curve.wrap(s_i + off)
    xy, _, v, _ = curve.evaluate(s)
    return s, np.einsum("ij,ij->i", q - xy, v)


@pytest.mark.parametrize("shape", ["loop", "wave", "three points", "two points", "clockwise loop"])
def test_compiled_projection_equals_the_array_newton(shape):
    t = np.linspace(0, 2 * np.pi, 157, endpoint=False)
    curve = {"loop": (25 * np.c_[np.cos(t), np.sin(t)], True),
             "clockwise loop": (25 * np.c_[np.cos(t), -np.sin(t)] + [3.0, -7.0], True),
             "wave": (np.c_[np.arange(80.0), 8 * np.sin(np.arange(80.0) / 9)], False),
             "three points": ([[0.0, 0.0], [0.8, 0.3], [1.6, 0.0]], False),  # a quadratic
             "two points": ([[0.0, 0.0], [12.0, 5.0]], False)}[shape]
    fitted = fit_curve(curve[0], closed=curve[1], resolution=1.0)
    rng = np.random.default_rng(len(shape))
    points = rng.uniform(-45, 95, (4000, 2))  # near and far, beyond the ends of the open ones
    s, r = fitted.project(points)
    want_s, want_r = newton_by_arrays(fitted, points)
    np.testing.assert_allclose(s, want_s, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r, want_r, rtol=0, atol=1e-9)
    assert fitted.spline.k == {"three points": 2, "two points": 1}.get(shape, 3)
