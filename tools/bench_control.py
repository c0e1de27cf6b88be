"""Benchmark: a coverage step from prefix sums against per-robot boolean masks.

On a synthetic cell (a gently winding band 4096 pixels long, as wide as the
pixel count asks: 1e5 to 1e7 pixels, a 4096-wide map's worth) with 10, 100 and
1000 robots, time in the same run

- ``prefix``: one full controller step (:func:`gvgraster.coverage.control.coverage_step`,
  with its spline evaluations and nearest-point queries) plus the cost
  (:func:`gvgraster.coverage.control.cell_cost`), both from the cell's prefix sums;
- ``naive``: only the region sums that step and cost need (mass, mass centre,
  second moment of every robot's region), by a boolean mask over all the
  cell's pixels per robot. This is a lower bound on a naive step, so the
  ratio is conservative.

It also checks that both give the same H. Usage::

    python tools/bench_control.py            # 1e5, 1e6, 1e7 pixels (~1-2 min)
    python tools/bench_control.py --quick    # 1e5, 1e6 pixels, 10 and 100 robots
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from gvgraster.coverage.control import cell_cost, coverage_step, region_bounds
from gvgraster.coverage.frenet import build_cell_frame

LENGTH = 4096


def band(n_pixels):
    """Pixel centres of a band LENGTH long with about ``n_pixels`` pixels."""
    width = max(3, int(round(n_pixels / LENGTH)))
    amp, period = min(100.0, 0.05 * LENGTH), float(LENGTH)
    x = np.arange(LENGTH) + 0.5
    mid = width / 2 + amp + amp * np.sin(2 * np.pi * x / period)
    # Pixels whose centres lie within width / 2 of the midline (vertically).
    rows = np.arange(int(width + 2 * amp + 2)) + 0.5
    yy, xx = np.meshgrid(rows, x, indexing="ij")
    keep = np.abs(yy - np.interp(xx, x, mid)) < width / 2
    pts = np.c_[xx[keep], yy[keep]]
    edge = np.c_[x, np.floor(mid) + 0.5]
    return edge, pts


def best_time(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def naive_sums(s_pix, m, x, y, lo, hi):
    """Per-robot mask sums: mass, m x, m y, m (x^2 + y^2)."""
    out = np.empty((len(lo), 4))
    for j in range(len(lo)):
        idx = np.flatnonzero((s_pix >= lo[j]) & (s_pix < hi[j]))
        mj, xj, yj = m[idx], x[idx], y[idx]
        out[j] = (mj.sum(), mj @ xj, mj @ yj, mj @ (xj * xj + yj * yj))
    return out


def naive_cost(sums, p):
    m, mx, my, mq2 = sums.T
    return float(np.sum(mq2 - 2 * (p[:, 0] * mx + p[:, 1] * my) + (p * p).sum(1) * m))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1e5 and 1e6 pixels, 10 and 100 robots")
    ap.add_argument("--sizes", type=float, nargs="+", help="pixel counts")
    ap.add_argument("--robots", type=int, nargs="+", help="robot counts")
    ap.add_argument("--repeat", type=int, default=5, help="timing repeats of the prefix step")
    args = ap.parse_args(argv)
    sizes = args.sizes or ([1e5, 1e6] if args.quick else [1e5, 1e6, 1e7])
    robots = args.robots or ([10, 100] if args.quick else [10, 100, 1000])
    rng = np.random.default_rng(0)

    print(f"{'pixels':>10} {'robots':>6} {'prefix ms':>10} {'naive ms':>10} "
          f"{'ratio':>8} {'H rel. diff':>11}")
    for n in sizes:
        edge, pts = band(int(n))
        phi = 1e-8 * ((pts[:, 0] - 1000.0) ** 2 + (pts[:, 1] - 50.0) ** 2) + 1e-4
        t0 = time.perf_counter()
        frame = build_cell_frame(edge, pts, phi, closed=False, resolution=1.0)
        t_build = time.perf_counter() - t0
        # The naive method gets the pixels' s for free, in their own order.
        s_pix = np.empty(frame.n_pixels)
        s_pix[frame.order] = frame.s
        m = phi * frame.pixel_area
        x, y = pts[:, 0] - frame.center[0], pts[:, 1] - frame.center[1]
        print(f"# {frame.n_pixels} pixels, edge {frame.length:.0f} px, "
              f"frame built in {t_build:.1f} s", file=sys.stderr)
        for k in robots:
            s = np.sort(rng.uniform(0, frame.length, k))
            lo_e, hi_e = frame.eps_at(s)
            d = rng.uniform(lo_e, hi_e) * 0.5

            def prefix_step():
                coverage_step(frame, s, d)
                cell_cost(frame, s, d)

            t_prefix = best_time(prefix_step, args.repeat)
            lo, hi = region_bounds(frame, s)
            t0 = time.perf_counter()
            sums = naive_sums(s_pix, m, x, y, lo, hi)
            t_naive = time.perf_counter() - t0
            if t_naive < 0.5:
                # Cheap enough to repeat: take the best, as for the prefix step.
                t_naive = min(t_naive, best_time(
                    lambda: naive_sums(s_pix, m, x, y, lo, hi), args.repeat - 1))
            xy, _, v, _ = frame.curve.evaluate(s)
            p = xy + d[:, None] * v - frame.center
            h_naive = naive_cost(sums, p)
            h_prefix = cell_cost(frame, s, d)
            rel = abs(h_prefix - h_naive) / abs(h_naive)
            print(f"{frame.n_pixels:>10d} {k:>6d} {1e3 * t_prefix:>10.2f} "
                  f"{1e3 * t_naive:>10.1f} {t_naive / t_prefix:>7.0f}x {rel:>11.1e}",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
