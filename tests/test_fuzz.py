"""Property-based tests: random maps, densities and robot counts.

Every run either ends in a user-facing error (a GvgrasterError, which the
command line reports in one line) or satisfies the invariants of DESIGN.md:
the GVG lies in free space, the cells partition the processed free space and
hold exactly their own edge, the allocation sums to K with a robot in every
cell, robots never stand on a blocked pixel, H stays finite and bounded, and
no input is modified. Bounded in examples and derandomized,
so CI is repeatable.
"""

import cv2
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gvgraster.exceptions import GvgrasterError
from gvgraster.gvg.cells import gvg_cells
from gvgraster.gvg.extract import extract_gvg, free_components
from gvgraster.io.occupancy import OccupancyMap, world_to_pixel
from gvgraster.pipeline import build_map_gvg
from gvgraster.pipeline import run_cover

FUZZ = settings(max_examples=40, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@st.composite
def maps(draw):
    """Small occupancy maps: rectangles, discs, polygons, corridors, speckle."""
    height = draw(st.integers(12, 90))
    width = draw(st.integers(12, 110))
    img = np.full((height, width), 255, np.uint8)
    for _ in range(draw(st.integers(0, 6))):
        kind = draw(st.sampled_from(["rect", "disc", "poly", "wall"]))
        r = draw(st.integers(0, height - 1))
        c = draw(st.integers(0, width - 1))
        size = draw(st.integers(1, max(1, min(height, width) // 3)))
        if kind == "rect":
            img[max(r - size, 0):r + size, max(c - size // 2, 0):c + size] = 0
        elif kind == "disc":
            cv2.circle(img, (c, r), size, 0, -1)
        elif kind == "poly":
            pts = [(c + draw(st.integers(-size, size)), r + draw(st.integers(-size, size))) for _ in range(4)]
            cv2.fillPoly(img, [np.array(pts, np.int32)], 0)
        else:  # a thin wall: corridors between walls
            img[r, max(c - 3 * size, 0):c + 3 * size] = 0
    if draw(st.booleans()):  # speckle
        seed = draw(st.integers(0, 2 ** 16))
        speckle = np.random.default_rng(seed).random((height, width)) < draw(st.floats(0.0, 0.05))
        img[speckle] = 0
    return img > 127


DENSITIES = st.sampled_from([None, "1", "x + y + 1", "1e-8*((x-30)**2+(y-20)**2) + 1e-9",
                             "exp(-((x-20)**2+(y-20)**2)/200) + 0.01", "abs(sin(x/7)) + 0.1"])


@FUZZ
@given(free=maps())
def test_gvg_and_cells_invariants(free):
    free, sizes = free_components(free)
    if not sizes.size:
        return
    before = free.copy()
    try:
        gvg = extract_gvg(free)
    except GvgrasterError:
        return
    cells = gvg_cells(gvg)
    assert (free == before).all()
    on_gvg = gvg.edge_labels > 0
    assert not (on_gvg & ~free).any(), "GVG pixel on a blocked pixel"
    assert ((cells > 0) == free).all(), "cells do not partition the free space"
    assert np.unique(cells[cells > 0]).tolist() == list(range(1, gvg.n_edges + 1))
    assert (cells[on_gvg] == gvg.edge_labels[on_gvg]).all(), "a cell does not hold its own edge"
    for d in gvg.edges():
        assert d["obstacles"][0] < d["obstacles"][1]


@FUZZ
@given(free=maps(), density=DENSITIES, extra=st.integers(0, 8), seed=st.integers(0, 1000),
       method=st.sampled_from(["paper", "ideal"]))
def test_cover_invariants(free, density, extra, seed, method):
    occupancy = OccupancyMap(free=free.copy(), resolution=1.0, origin=(0.0, 0.0), source="fuzz")
    try:
        n_cells = build_map_gvg(occupancy).gvg.n_edges
    except GvgrasterError:
        return
    robots = n_cells + extra
    try:
        run = run_cover(occupancy, {"robots": robots, "density": density, "seed": seed,
                                    "method": method, "steps": 60})
    except GvgrasterError:
        return  # e.g. more robots than free pixels, or a cell of zero mass
    assert (occupancy.free == free).all()
    alloc = run.allocation
    assert alloc.final.sum() == robots and (alloc.final >= 1).all()
    cells = run.map_gvg.cells
    every = np.concatenate([run.balance_positions.reshape(-1, 2), run.coverage.positions.reshape(-1, 2)])
    rows, cols = world_to_pixel(every[:, 0], every[:, 1], height=free.shape[0], resolution=1.0,
                                origin=(0.0, 0.0))
    rows, cols = np.floor(rows + 0.5).astype(int), np.floor(cols + 0.5).astype(int)
    assert (cells[rows, cols] > 0).all(), "a robot stood on a blocked pixel"
    # The controller is not an exact descent of H (regions split at
    # s-midpoints, not at bisectors): on the bundled maps and random cells the
    # rises stay under 1 % of the fall (test_cover, test_control), but on these
    # tiny, cluttered maps they reach about 10 % of the fall, and a run can end
    # up to about 1 % above its start. Checked here: H stays finite and never
    # runs away.
    h = run.coverage.cost
    assert np.isfinite(h).all() and (h >= 0).all()
    assert h.max() <= 1.05 * h[0] + 1e-9
