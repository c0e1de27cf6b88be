"""Tests of gvgraster.coverage.control: regions, the controller, the cost H and runs.

The references are hand computations (centroids, quarter points), a 1D
centroidal fixed point computed here by brute force, H summed pixel by pixel
over boolean masks, invariants on random runs, and, for run_coverage's
compiled steps, the per-cell functions step by step (to the last bit).
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gvgraster.coverage.control import (
    LAWS,
    CoverageResult,
    InLabel,
    cell_cost,
    coverage_step,
    place_robots,
    positions,
    region_bounds,
    run_coverage,
)
from gvgraster.coverage.frenet import build_cell_frame
from gvgraster.frame import Frame


# ---------------------------------------------------------------------------
# synthetic cells: a boolean mask (y up, pixel (row, col) centred at
# (col + 0.5, H - row - 0.5) * res + origin), its pixels and an inside test.


class GridCell:
    def __init__(self, mask, res=1.0, origin=(0.0, 0.0)):
        self.mask = np.asarray(mask, bool)
        self.res = float(res)
        self.origin = np.asarray(origin, float)
        h = self.mask.shape[0]
        r, c = np.nonzero(self.mask)
        self.points = np.c_[self.origin[0] + (c + 0.5) * res,
                            self.origin[1] + (h - r - 0.5) * res]

    def inside(self, x, y):
        h, w = self.mask.shape
        c = np.floor((np.asarray(x) - self.origin[0]) / self.res).astype(np.int64)
        r = np.floor(h - (np.asarray(y) - self.origin[1]) / self.res).astype(np.int64)
        ok = (c >= 0) & (c < w) & (r >= 0) & (r < h)
        out = np.zeros(np.shape(x), bool)
        out[ok] = self.mask[r[ok], c[ok]]
        return out


def corridor(length=100, width=21, res=1.0, origin=(0.0, 0.0)):
    """A length x width rectangle of pixels; the edge runs along its middle."""
    cell = GridCell(np.ones((width, length), bool), res, origin)
    x = origin[0] + (np.arange(length) + 0.5) * res
    edge = np.c_[x, np.full(length, origin[1] + 0.5 * width * res)]
    return cell, edge


def annulus(radius, half_width, n=None, t0=None, t1=None, clockwise=False):
    """An annulus (or a sector of it) and its digital centre circle (arc)."""
    n = n or int(2 * (radius + half_width) + 6)
    c = n / 2
    yy, xx = np.mgrid[0:n, 0:n]
    x, y = xx + 0.5 - c, n - yy - 0.5 - c
    rho, th = np.hypot(x, y), np.arctan2(y, x)
    mask = np.abs(rho - radius) < half_width
    if t0 is None:
        t = np.linspace(0, 2 * np.pi, int(round(2 * np.pi * radius)), endpoint=False)
    else:
        mask &= (th > t0) & (th < t1)
        t = np.linspace(t0, t1, int(round(radius * (t1 - t0))) + 1)
    if clockwise:
        t = t[::-1]
    edge = np.round(np.c_[c + radius * np.cos(t), c + radius * np.sin(t)] - 0.5) + 0.5
    keep = np.r_[True, np.any(np.diff(edge, axis=0) != 0, axis=1)]
    return GridCell(mask), edge[keep]


def frame_of(cell, edge, phi=None, *, closed=False):
    phi = np.ones(len(cell.points)) if phi is None else phi
    return build_cell_frame(edge, cell.points, phi, closed=closed, resolution=cell.res)


def brute_cost(frame, points, phi, s, delta):
    """H by brute force: every pixel goes to the robot nearest in s."""
    q = points[frame.order]
    m = phi[frame.order] * frame.pixel_area
    d = frame.s[:, None] - np.asarray(s)[None, :]
    if frame.closed:
        d = np.mod(d + frame.length / 2, frame.length) - frame.length / 2
    owner = np.argmin(np.abs(d), axis=1)
    xy, _, v, _ = frame.curve.evaluate(np.asarray(s))
    p = xy + np.asarray(delta)[:, None] * v
    total = 0.0
    for j in range(len(s)):
        mask = owner == j
        total += np.sum(m[mask] * ((q[mask] - p[j]) ** 2).sum(axis=1))
    return total


def cyclic_order_kept(s0, s1, length):
    """Whether the robots' cyclic order along a loop is the same."""
    o0, o1 = np.argsort(s0, kind="stable"), np.argsort(s1, kind="stable")
    shift = np.nonzero(o1 == o0[0])[0][0]
    return np.array_equal(np.roll(o1, -shift), o0)


# ---------------------------------------------------------------------------
# exact tiny cases


@pytest.mark.parametrize("law", LAWS)
def test_one_robot_goes_to_the_corridor_centroid(law):
    cell, edge = corridor(100, 21)
    f = frame_of(cell, edge)
    res = run_coverage([f], [[[10.0, 3.0]]], inside=cell.inside, tol=1e-6, law=law)
    assert res.converged
    centroid = cell.points.mean(axis=0)            # (50, 10.5)
    np.testing.assert_allclose(res.positions[-1, 0], centroid, atol=0.05)


@pytest.mark.parametrize("law", LAWS)
def test_two_robots_go_to_the_quarter_points(law):
    cell, edge = corridor(100, 21, res=0.5, origin=(3.0, -7.0))
    f = frame_of(cell, edge)
    starts = [[[8.0, -5.0], [12.0, 2.0]]]
    res = run_coverage([f], starts, inside=cell.inside, tol=1e-6, steps=1000, law=law)
    assert res.converged
    # Quarter points of the 50 x 10.5 rectangle [3, 53] x [-7, 3.5].
    want = np.array([[3 + 12.5, -7 + 5.25], [3 + 37.5, -7 + 5.25]])
    np.testing.assert_allclose(res.positions[-1], want, atol=0.05)


def continuum_fixed_point(column_mass, k, tol=1e-12):
    """1D centroidal configuration of k generators, by brute-force iteration.

    The corridor's mass along x is piecewise constant, ``column_mass[c]`` on
    each column [c, c + 1); its mass and first moment up to x are integrated
    exactly, and Lloyd's map (each generator to the centroid of the interval
    between the midpoints to its neighbours) is iterated to a fixed point.
    """
    cm = np.asarray(column_mass, float)
    n = len(cm)
    mass_before = np.r_[0.0, np.cumsum(cm)]
    moment_before = np.r_[0.0, np.cumsum(cm * (np.arange(n) + 0.5))]

    def integrals(x):
        x = np.clip(x, 0.0, n)
        c = np.minimum(np.floor(x).astype(int), n - 1)
        mass = mass_before[c] + cm[c] * (x - c)
        moment = moment_before[c] + cm[c] * (x * x - c * c) / 2
        return mass, moment

    g = (np.arange(k) + 0.5) * n / k
    for _ in range(100000):
        b = np.r_[0.0, (g[:-1] + g[1:]) / 2, n]
        mass, moment = integrals(b)
        new = np.diff(moment) / np.diff(mass)
        if np.abs(new - g).max() < tol:
            return new
        g = new
    raise AssertionError("reference did not converge")


@pytest.mark.parametrize("law, atol", [("rewritten", 1e-3), ("centroid", 0.1)])
@pytest.mark.parametrize("k", [2, 3, 5])
def test_linear_density_matches_the_1d_centroidal_condition(law, atol, k):
    # The rewritten law's s-centroid of the spread pixel masses is exactly the
    # continuous 1D problem. The centroid law counts a pixel that a boundary
    # cuts at its own centre, which moves its fixed point by a few hundredths
    # of a pixel per robot.
    length, width = 60, 9
    cell, edge = corridor(length, width)
    phi = 0.2 + cell.points[:, 0] / 10.0           # linear along the corridor
    f = frame_of(cell, edge, phi)
    rng = np.random.default_rng(k)
    starts = cell.points[rng.choice(len(cell.points), k, replace=False)]
    res = run_coverage([f], [starts], inside=cell.inside, tol=1e-9, steps=5000, law=law)
    assert res.converged
    column_mass = np.bincount(np.floor(cell.points[:, 0]).astype(int), phi, length)
    want = continuum_fixed_point(column_mass, k)
    got = np.sort(res.positions[-1, :, 0])
    np.testing.assert_allclose(got, want, atol=atol)
    np.testing.assert_allclose(res.positions[-1, :, 1], width / 2, atol=1e-6)


def test_euler_step_below_saturation_and_lloyd_step_above():
    cell, edge = corridor(40, 5)
    phi = np.full(len(cell.points), 1e-3)            # total mass 0.2
    f = frame_of(cell, edge, phi)
    m = phi.sum()
    target = np.sum(phi * (cell.points[:, 0] - 0.5)) / m      # s of the centroid
    s0 = 5.0
    # k_g M dt = 0.1 * 0.2 * 2 = 0.04: an explicit Euler step.
    s1, _ = coverage_step(f, [s0], [0.0], gain=0.1, dt=2.0)
    assert s1[0] == pytest.approx(s0 + 0.1 * m * 2.0 * (target - s0), rel=1e-9)
    # k_g M dt = 100 * 0.2 = 20 > 1: Euler would overshoot; the step stops at
    # the target.
    s2, _ = coverage_step(f, [s0], [0.0], gain=100.0, dt=1.0)
    assert s2[0] == pytest.approx(target, abs=1e-9)


def test_region_bounds_open_and_loop():
    cell, edge = corridor(50, 3)
    f = frame_of(cell, edge)
    lo, hi = region_bounds(f, [30.0, 10.0, 20.0])
    np.testing.assert_allclose(lo, [25.0, -np.inf, 15.0])
    np.testing.assert_allclose(hi, [np.inf, 15.0, 25.0])
    cell, edge = annulus(20.0, 4.0)
    g = frame_of(cell, edge, closed=True)
    L = g.length
    lo, hi = region_bounds(g, [1.0, L - 3.0, 40.0])
    np.testing.assert_allclose(lo, [-1.0, 0.5 * (40 + L - 3), 20.5])
    np.testing.assert_allclose(hi, [20.5, L - 1.0, 0.5 * (40 + L - 3)])
    lo, hi = region_bounds(g, [7.0])
    np.testing.assert_allclose([lo[0], hi[0]], [7 - L / 2, 7 + L / 2])


# ---------------------------------------------------------------------------
# the cost H


def cells_for_cost():
    c1, e1 = corridor(80, 15, res=0.25, origin=(10.0, 20.0))
    c2, e2 = annulus(30.0, 8.0, t0=-1.0, t1=2.0)
    c3, e3 = annulus(25.0, 7.0)
    return [("straight", c1, e1, False), ("curved", c2, e2, False), ("loop", c3, e3, True)]


@pytest.mark.parametrize("name, cell, edge, closed", cells_for_cost(),
                         ids=lambda v: v if isinstance(v, str) else "")
def test_cost_from_prefix_sums_equals_brute_force(name, cell, edge, closed):
    rng = np.random.default_rng(3)
    phi = rng.uniform(0.0, 2.0, len(cell.points))
    f = frame_of(cell, edge, phi, closed=closed)
    for k in (1, 2, 5, 11):
        s = rng.uniform(0, f.length, k)
        delta = rng.uniform(-3, 3, k) * cell.res
        got = cell_cost(f, s, delta)
        want = brute_cost(f, cell.points, phi, s, delta)
        assert got == pytest.approx(want, rel=1e-9), (name, k)


def test_cost_of_no_robots_is_zero():
    cell, edge = corridor(10, 3)
    assert cell_cost(frame_of(cell, edge), [], []) == 0.0


# ---------------------------------------------------------------------------
# loops


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("k", [3, 5])
def test_loop_robots_spread_to_equal_spacing(law, k):
    cell, edge = annulus(35.0, 10.0)
    f = frame_of(cell, edge, closed=True)
    rng = np.random.default_rng(k)
    ang = rng.uniform(0.0, 0.6, k)                   # all bunched on one side
    rad = rng.uniform(28.0, 42.0, k)
    c = cell.mask.shape[0] / 2
    starts = np.c_[c + rad * np.cos(ang), c + rad * np.sin(ang)]
    res = run_coverage([f], [starts], inside=cell.inside, tol=1e-4, steps=3000, law=law)
    assert res.converged
    s = np.sort(res.s[-1])
    gaps = np.diff(np.r_[s, s[0] + f.length])
    np.testing.assert_allclose(gaps, f.length / k, atol=0.5)
    assert cyclic_order_kept(res.s[0], res.s[-1], f.length)


# ---------------------------------------------------------------------------
# invariants on random runs


def random_cell(kind, rng):
    if kind == "corridor":
        length, width = int(rng.integers(30, 90)), int(rng.integers(2, 12)) * 2 + 1
        cell, edge = corridor(length, width)
        closed = False
    elif kind == "wavy":
        w, h = 100, 51
        yy, xx = np.mgrid[0:h, 0:w]
        x, y = xx + 0.5, h - yy - 0.5
        amp, period = rng.uniform(2, 8), rng.uniform(40, 100)
        half = rng.uniform(5, 12) * (1 + 0.4 * np.sin(2 * np.pi * x / 37 + 1))
        mid = 25 + amp * np.sin(2 * np.pi * x / period)
        cell = GridCell(np.abs(y - mid) < half)
        xs = np.arange(w) + 0.5
        edge = np.c_[xs, np.floor(25 + amp * np.sin(2 * np.pi * xs / period)) + 0.5]
        closed = False
    elif kind == "sector":
        cell, edge = annulus(rng.uniform(20, 35), rng.uniform(4, 12), t0=-2.0, t1=1.5,
                             clockwise=bool(rng.integers(2)))
        closed = False
    else:
        cell, edge = annulus(rng.uniform(20, 35), rng.uniform(4, 12),
                             clockwise=bool(rng.integers(2)))
        closed = True
    density = int(rng.integers(3))
    x, y = cell.points.T
    if density == 0:
        phi = np.ones(len(x))
    elif density == 1:                       # the paper's kind: 1e-8 r^2
        phi = 1e-8 * ((x - rng.uniform(0, 100)) ** 2 + (y - rng.uniform(0, 60)) ** 2)
    else:
        bump = (x - rng.uniform(0, 100)) ** 2 + (y - rng.uniform(0, 60)) ** 2
        phi = 0.2 + np.exp(-bump / 300)
    return cell, edge, closed, phi


@settings(max_examples=24, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1),
       kind=st.sampled_from(["corridor", "wavy", "sector", "loop"]),
       k=st.integers(1, 6))
def test_invariants_of_random_runs(seed, kind, k):
    rng = np.random.default_rng(seed)
    cell, edge, closed, phi = random_cell(kind, rng)
    f = frame_of(cell, edge, phi, closed=closed)
    starts = cell.points[rng.choice(len(cell.points), k, replace=False)]
    starts = starts + rng.uniform(-0.4, 0.4, starts.shape)
    before = starts.copy()
    res = run_coverage([f], [starts], inside=cell.inside, steps=150, gain=0.1, dt=1.0)
    again = run_coverage([f], [starts], inside=cell.inside, steps=150, gain=0.1, dt=1.0)

    # Inputs untouched, outputs reproducible.
    np.testing.assert_array_equal(starts, before)
    np.testing.assert_array_equal(res.positions, again.positions)
    np.testing.assert_array_equal(res.cost, again.cost)

    # Robots never leave the cell.
    p = res.positions.reshape(-1, 2)
    assert cell.inside(p[:, 0], p[:, 1]).all()

    # Order along s kept (cyclic order on a loop).
    for t in range(1, res.steps + 1):
        if closed:
            assert cyclic_order_kept(res.s[0], res.s[t], f.length)
        else:
            assert np.array_equal(np.argsort(res.s[t], kind="stable"),
                                  np.argsort(res.s[0], kind="stable"))

    # H falls; any rise is below 1 % of the run's total decrease.
    rises = np.diff(res.cost)
    total_rise = rises[rises > 0].sum()
    decrease = res.cost[0] - res.cost.min()
    assert total_rise <= 0.01 * decrease + 1e-12 * res.cost[0]
    assert res.cost[-1] <= res.cost[0] + 1e-12 * res.cost[0]


def test_rewritten_law_decreases_h_on_symmetric_corridors():
    # Where the paper's rewritten form is a descent law (a straight cell whose
    # density does not vary across it), H must fall at every step.
    rng = np.random.default_rng(11)
    for _ in range(5):
        cell, edge = corridor(int(rng.integers(30, 90)), int(rng.integers(2, 10)) * 2 + 1)
        phi = 0.5 + np.sin(cell.points[:, 0] / rng.uniform(5, 20)) ** 2
        f = frame_of(cell, edge, phi)
        k = int(rng.integers(1, 6))
        starts = cell.points[rng.choice(len(cell.points), k, replace=False)]
        res = run_coverage([f], [starts], inside=cell.inside, law="rewritten")
        rises = np.diff(res.cost)
        assert rises.max() <= 1e-3 * (res.cost[0] - res.cost[-1])


# ---------------------------------------------------------------------------
# runs, placement and errors


def test_run_result_is_consistent():
    cells = cells_for_cost()
    frames = [frame_of(c, e, closed=cl) for _, c, e, cl in cells]
    rng = np.random.default_rng(5)
    starts = [c.points[rng.choice(len(c.points), k, replace=False)]
              for (_, c, _, _), k in zip(cells, (2, 1, 3))]
    calls = []
    res = run_coverage(frames, starts, inside=[c.inside for _, c, _, _ in cells],
                       steps=25, tol=0.0, progress=lambda t, h: calls.append((t, h)))
    assert isinstance(res, CoverageResult)
    assert res.steps == 25 and not res.converged
    assert res.positions.shape == (26, 6, 2)
    assert res.s.shape == res.delta.shape == (26, 6)
    assert res.cost.shape == (26,) and res.cell_cost.shape == (26, 3)
    np.testing.assert_array_equal(res.cell, [0, 0, 1, 2, 2, 2])
    assert [t for t, _ in calls] == list(range(26))
    np.testing.assert_allclose([h for _, h in calls], res.cost)
    for t in (0, 7, 25):
        for i, f in enumerate(frames):
            sel = res.cell == i
            np.testing.assert_allclose(positions(f, res.s[t, sel], res.delta[t, sel]),
                                       res.positions[t, sel])
            assert res.cell_cost[t, i] == pytest.approx(
                cell_cost(f, res.s[t, sel], res.delta[t, sel]), rel=1e-12)
    np.testing.assert_allclose(res.cost, res.cell_cost.sum(axis=1))


def test_run_stops_at_tolerance():
    cell, edge = corridor(40, 5)
    f = frame_of(cell, edge)
    res = run_coverage([f], [[[3.0, 2.5]]], steps=100)
    assert res.converged and res.steps < 5
    moves = np.hypot(*np.diff(res.positions[:, 0], axis=0).T)
    assert moves[-1] < 0.1 and np.all(moves[:-1] >= 0.1)


def test_cell_without_robots_counts_zero():
    cell, edge = corridor(30, 5)
    f = frame_of(cell, edge)
    res = run_coverage([f, f], [np.zeros((0, 2)), [[5.0, 2.5]]], steps=3, tol=0.0)
    assert res.positions.shape == (4, 1, 2)
    np.testing.assert_array_equal(res.cell_cost[:, 0], 0.0)


def test_robots_at_the_same_end_are_spread_and_both_move():
    cell, edge = corridor(60, 5)
    f = frame_of(cell, edge)
    end = edge[-1]
    s, d = place_robots(f, [end, end], inside=cell.inside)
    assert s[0] != s[1] and abs(s[0] - s[1]) == pytest.approx(1.0)
    res = run_coverage([f], [[end, end]], inside=cell.inside, tol=1e-6, steps=500)
    np.testing.assert_allclose(np.sort(res.positions[-1, :, 0]), [15.0, 45.0], atol=0.05)


def test_zero_density_region_holds_its_robot():
    cell, edge = corridor(60, 5)
    phi = (cell.points[:, 0] > 30).astype(float)
    f = frame_of(cell, edge, phi)
    s, d = coverage_step(f, [5.0, 50.0], [0.0, 0.0])
    assert s[0] == 5.0 and s[1] != 50.0


def test_normal_step_is_cut_at_an_obstacle():
    # A corridor with a notch: the slab/centroid target lies in the notch's
    # direction, and the robot must stop at the cell's pixels.
    mask = np.ones((21, 60), bool)
    mask[0:8, 25:35] = False                   # obstacle in the upper middle
    cell = GridCell(mask)
    edge = np.c_[np.arange(60) + 0.5, np.full(60, 10.5)]
    phi = np.where(cell.points[:, 1] > 13, 50.0, 1.0)   # pull toward the top
    f = frame_of(cell, edge, phi)
    for law in LAWS:
        res = run_coverage([f], [[[30.0, 2.0]]], inside=cell.inside, steps=200, law=law)
        p = res.positions.reshape(-1, 2)
        assert cell.inside(p[:, 0], p[:, 1]).all()


def test_inside_none_keeps_delta_within_the_normal_extent():
    cell, edge = corridor(50, 9)
    phi = np.where(cell.points[:, 1] > 8, 100.0, 1.0)   # pull to the top row
    f = frame_of(cell, edge, phi)
    s, d = place_robots(f, [[20.0, 40.0]])
    assert d[0] == pytest.approx(-4.0)          # clipped to the top pixel row
    for _ in range(10):
        s, d = coverage_step(f, s, d)
        lo, hi = f.eps_at(s)
        assert lo[0] <= d[0] <= hi[0]


def test_step_does_not_modify_inputs_and_keeps_order():
    cell, edge = corridor(50, 9)
    f = frame_of(cell, edge)
    s = np.array([30.0, 2.0, 17.0])
    d = np.array([1.0, -2.0, 0.5])
    s0, d0 = s.copy(), d.copy()
    s1, d1 = coverage_step(f, s, d, inside=cell.inside)
    np.testing.assert_array_equal(s, s0)
    np.testing.assert_array_equal(d, d0)
    assert np.array_equal(np.argsort(s1), np.argsort(s))


# ---------------------------------------------------------------------------
# run_coverage's compiled steps against the per-cell functions


def stepwise_run(frames, starts, insides, *, steps, law, gain=0.1, dt=1.0):
    """run_coverage's history, step by step: coverage_step in every cell,
    then positions and cell_cost (the plain statement of the run)."""
    state = [place_robots(f, np.reshape(xy, (-1, 2)), inside=ins) for f, xy, ins in zip(frames, starts, insides)]
    hist = []
    for t in range(steps + 1):
        if t:
            state = [coverage_step(f, s, d, gain=gain, dt=dt, inside=ins, law=law)
                     for f, (s, d), ins in zip(frames, state, insides)]
        hist.append((np.concatenate([positions(f, s, d) for f, (s, d) in zip(frames, state)]),
                     np.concatenate([s for s, _ in state]), np.concatenate([d for _, d in state]),
                     [cell_cost(f, s, d) for f, (s, d) in zip(frames, state)]))
    return [np.array(h) for h in zip(*hist)]


def cells_for_runs():
    """Cells of every kind, with robots where the run's special cases are:
    both ends of an open edge and beyond them, across s = 0 on a loop (whose
    order along s then turns), two robots at one point, a region without
    mass, a cell without robots, and edges of degree 1 and 2."""
    out = []
    cell, edge = corridor(60, 9)
    phi = 0.2 + cell.points[:, 0] / 30.0
    out.append((cell, frame_of(cell, edge, phi), [edge[0], edge[-1], [-3.0, 8.0], [30.0, 1.0]]))
    cell, edge = annulus(20.0, 5.0)
    c = cell.mask.shape[0] / 2
    ang = np.array([-0.3, 0.05, 0.1, 2.0, 2.0])
    out.append((cell, frame_of(cell, edge, closed=True),
                np.c_[c + 21 * np.cos(ang), c + 21 * np.sin(ang)]))
    cell, edge = annulus(25.0, 6.0, t0=-1.5, t1=1.0, clockwise=True)
    x, y = cell.points.T
    out.append((cell, frame_of(cell, edge, 1e-8 * ((x - 10) ** 2 + (y - 40) ** 2)), cell.points[[0, 40, -1]]))
    cell, edge = corridor(40, 5)
    out.append((cell, frame_of(cell, edge), np.zeros((0, 2))))
    phi = (cell.points[:, 0] > 25).astype(float)
    out.append((cell, frame_of(cell, edge, phi), [[5.0, 2.5], [30.0, 2.5]]))
    cell, _ = corridor(4, 3)
    for edge in ([[0.5, 1.5], [3.5, 1.5]], [[0.5, 1.5], [1.5, 1.5], [2.5, 1.5]]):
        out.append((cell, frame_of(cell, np.array(edge)), [[1.0, 1.0], [3.0, 2.0]]))
    return out


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("with_inside", [True, False])
def test_run_equals_the_per_cell_steps_to_the_last_bit(law, with_inside):
    # run_coverage does all cells' steps at once, compiled; the per-cell
    # functions are the reference, and the arithmetic is the same.
    cells = cells_for_runs()
    frames = [f for _, f, _ in cells]
    starts = [xy for _, _, xy in cells]
    assert [f.curve.spline.k for f in frames] == [3, 3, 3, 3, 3, 1, 2] and frames[1].closed
    insides = [cell.inside if with_inside else None for cell, _, _ in cells]
    if with_inside:
        insides[2] = None                       # cells with and without a test in one run
    res = run_coverage(frames, starts, inside=insides, steps=60, tol=0.0, law=law)
    want_p, want_s, want_d, want_c = stepwise_run(frames, starts, insides, steps=60, law=law)
    assert res.steps == 60
    np.testing.assert_array_equal(res.positions, want_p)
    np.testing.assert_array_equal(res.s, want_s)
    np.testing.assert_array_equal(res.delta, want_d)
    np.testing.assert_array_equal(res.cell_cost, want_c)
    np.testing.assert_array_equal(res.cost, want_c.sum(axis=1))
    loop = res.cell == 1                        # its robots' order along s turns
    assert not all(np.array_equal(np.argsort(res.s[0, loop]), np.argsort(st)) for st in res.s[:, loop])
    assert np.ptp(res.positions[:, res.cell == 4][:, 0], axis=0)[0] == 0.0   # no mass: stays


def _two_corridors():
    """Two corridors side by side in one label image, with pixels robots may
    not stand on: (labels, allowed, the image's resolution and origin, the
    cells as GridCells, their frames and starts)."""
    labels = np.zeros((9, 121), np.int64)
    labels[:, :60], labels[:, 61:] = 1, 2
    allowed = np.ones(labels.shape, bool)
    allowed[6:, 20:24] = allowed[:2, 90:] = False
    res, origin = 0.5, (-3.0, 2.0)
    cells = [GridCell((labels == c) & allowed, res, origin) for c in (1, 2)]
    frames = []
    for c in (1, 2):
        whole = GridCell(labels == c, res, origin)  # the frame covers the whole cell
        x = np.unique(whole.points[:, 0])
        frames.append(frame_of(whole, np.c_[x, np.full(x.size, origin[1] + 4.5 * res)],
                               1.3 + np.sin(whole.points[:, 0])))
    starts = [[[1.0, 3.0], [20.0, 5.5], [8.0, 4.0]], [[40.0, 3.0], [55.0, 5.0]]]
    return labels, allowed, res, origin, cells, frames, starts


@pytest.mark.parametrize("law", LAWS)
def test_label_image_tests_are_the_cells_own(law):
    """InLabel tests everywhere, and the run that tests all cells'
    candidates at once in the kernel, equal GridCell's tests and the
    per-cell steps."""
    labels, allowed, res, origin, cells, frames, starts = _two_corridors()
    frame = Frame(labels.shape, res, origin)
    tests = [InLabel(frame, labels, c, allowed) for c in (1, 2)]
    rng = np.random.default_rng(4)
    xy = rng.uniform([-5.0, 0.0], [60.0, 8.0], (5000, 2))  # off the image too
    for cell, test in zip(cells, tests):
        np.testing.assert_array_equal(test(xy[:, 0], xy[:, 1]), cell.inside(xy[:, 0], xy[:, 1]))
    got = run_coverage(frames, starts, inside=tests, steps=40, tol=0.0, law=law)
    want_p, *_, want_c = stepwise_run(frames, starts, [c.inside for c in cells], steps=40, law=law)
    np.testing.assert_array_equal(got.positions, want_p)
    np.testing.assert_array_equal(got.cell_cost, want_c)
    p = got.positions.reshape(-1, 2)
    assert allowed[frame.pixel_of(p)[:2]].all()


@pytest.mark.parametrize("dtype", [np.int32, np.int64])
@pytest.mark.parametrize("yaw", [0.0, 0.01, -0.03])
def test_the_kernels_label_test_is_frame_pixel_of(yaw, dtype):
    """On a turned label image too (a little, so that the cells still lie
    on it), of either integer type the kernel reads, the run whose kernel
    tests the candidates on the label image equals the run that calls the
    same InLabel tests as plain callables (Frame.pixel_of in numpy); and
    the tests matter: without them the run differs."""
    labels, _, res, origin, cells, frames, _ = _two_corridors()
    labels = labels.astype(dtype)
    rng = np.random.default_rng(8)
    allowed = rng.random(labels.shape) > 0.3  # pixel edges everywhere: a candidate near one often
    starts = [cell.points[rng.choice(len(cell.points), 30, replace=False)] for cell in cells]
    frame = Frame(labels.shape, res, origin, yaw)
    tests = [InLabel(frame, labels, c, allowed) for c in (1, 2)]
    kernel = run_coverage(frames, starts, inside=tests, steps=30, tol=0.0)
    called = run_coverage(frames, starts, inside=[lambda x, y, t=t: t(x, y) for t in tests], steps=30, tol=0.0)
    np.testing.assert_array_equal(kernel.positions, called.positions)
    np.testing.assert_array_equal(kernel.cell_cost, called.cell_cost)
    free = run_coverage(frames, starts, steps=30, tol=0.0)
    assert not np.array_equal(free.positions, kernel.positions)


def test_run_equals_the_per_cell_steps_with_gain_and_dt():
    cells = cells_for_runs()[:3]
    frames, starts = [f for _, f, _ in cells], [xy for _, _, xy in cells]
    insides = [cell.inside for cell, _, _ in cells]
    res = run_coverage(frames, starts, inside=insides, steps=30, tol=0.0, gain=0.003, dt=0.7)
    want_p, _, _, want_c = stepwise_run(frames, starts, insides, steps=30, law="centroid", gain=0.003, dt=0.7)
    np.testing.assert_array_equal(res.positions, want_p)
    np.testing.assert_array_equal(res.cell_cost, want_c)


@settings(max_examples=16, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1),
       kinds=st.lists(st.sampled_from(["corridor", "wavy", "sector", "loop"]), min_size=1, max_size=3),
       law=st.sampled_from(LAWS))
def test_random_runs_equal_the_per_cell_steps(seed, kinds, law):
    rng = np.random.default_rng(seed)
    frames, starts, insides = [], [], []
    for i, kind in enumerate(kinds):
        cell, edge, closed, phi = random_cell(kind, rng)
        frames.append(frame_of(cell, edge, phi, closed=closed))
        pick = cell.points[rng.choice(len(cell.points), int(rng.integers(0 if i else 1, 7)), replace=False)]
        starts.append(pick + rng.uniform(-0.4, 0.4, pick.shape))
        insides.append(cell.inside if rng.integers(4) else None)
    res = run_coverage(frames, starts, inside=insides, steps=40, tol=0.0, law=law)
    want_p, want_s, want_d, want_c = stepwise_run(frames, starts, insides, steps=40, law=law)
    np.testing.assert_array_equal(res.positions, want_p)
    np.testing.assert_array_equal(res.s, want_s)
    np.testing.assert_array_equal(res.delta, want_d)
    np.testing.assert_array_equal(res.cell_cost, want_c)


def test_run_with_a_bad_inside_is_refused():
    cell, edge = corridor(20, 3)
    f = frame_of(cell, edge)
    one_answer = lambda x, y: np.ones(1, bool)   # noqa: E731 - right for the one robot's placement only
    with pytest.raises(ValueError, match=r"inside must return a bool array of shape \(9,\)"):
        run_coverage([f], [[[5.0, 1.5]]], inside=[one_answer], steps=2)


@pytest.mark.parametrize(
    "call, error, match",
    [
        (lambda f: coverage_step(f, [1.0, 2.0], [0.0]), ValueError, "delta must have shape"),
        (lambda f: coverage_step(f, [-1.0], [0.0]), ValueError, r"s must lie in \[0, L\]"),
        (lambda f: coverage_step(f, [1.0], [np.nan]), ValueError, "must be finite"),
        (lambda f: coverage_step(f, [1.0], [0.0], gain=0.0), ValueError, "gain must be"),
        (lambda f: coverage_step(f, [1.0], [0.0], dt=-1.0), ValueError, "dt must be"),
        (lambda f: coverage_step(f, [1.0], [0.0], law="x"), ValueError, "law must be one of"),
        (lambda f: coverage_step(f, [1.0], [0.0], inside=lambda x, y: True),
         ValueError, "inside must return a bool array"),
        (lambda f: coverage_step("f", [1.0], [0.0]), TypeError, "frame must be a CellFrame"),
        (lambda f: run_coverage([f], []), ValueError, "starts must hold one array per frame"),
        (lambda f: run_coverage([f], [[[1.0, 1.0]]], steps=-1), ValueError, "steps must be"),
        (lambda f: run_coverage([f], [[[1.0, 1.0]]], inside=[None, None]),
         ValueError, "inside must be a callable or a sequence"),
        (lambda f: run_coverage([f], [[[1.0, 1.0]]], progress=3), TypeError,
         "progress must be callable"),
        (lambda f: place_robots(f, [1.0, 2.0]), ValueError, r"xy must have shape \(K, 2\)"),
    ],
    ids=["delta-shape", "s-range", "nan", "gain", "dt", "law", "inside-shape", "frame",
         "starts", "steps", "inside-list", "progress", "xy-shape"],
)
def test_errors(call, error, match):
    cell, edge = corridor(20, 3)
    f = frame_of(cell, edge)
    with pytest.raises(error, match=match):
        call(f)
