"""The geodesic coverage cost J, against its definition written out in the tests."""

import numpy as np
import pytest

from gvgraster.coverage.geodesic import Grid, coverage_cost
from references import PUBLIC, geodesic_cost, pixel_of, random_hole_map, read_free


def centre(row, col, shape, r=1.0, origin=(0.0, 0.0)):
    return [origin[0] + (col + 0.5) * r, origin[1] + (shape[0] - row - 0.5) * r]


@pytest.mark.parametrize("n,r", [(1, 1.0), (7, 1.0), (25, 0.05), (40, 2.5)])
def test_one_robot_at_the_end_of_a_straight_corridor(n, r):
    covered = np.zeros((3, n + 2), bool)
    covered[1, 1:n + 1] = True
    grid = Grid.from_mask(covered, resolution=r, origin=(-1.0, 2.0))
    j, unreached = coverage_cost(grid, np.ones(n), [centre(1, 1, covered.shape, r, (-1.0, 2.0))])
    # d = 0, r, ..., (n - 1) r: J = r^2 sum (i r)^2 = r^4 (n - 1) n (2n - 1) / 6
    assert j == pytest.approx(r ** 4 * (n - 1) * n * (2 * n - 1) / 6, rel=1e-12)
    assert unreached == 0


def test_a_robot_stands_on_the_pixel_whose_square_contains_it():
    covered = np.ones((1, 4), bool)
    grid = Grid.from_mask(covered)
    # x = 1.99 is still in pixel 1: d = 1, 0, 1, 2
    assert coverage_cost(grid, np.ones(4), [[1.99, 0.01]])[0] == pytest.approx(6.0)
    assert grid.nodes_of([[4.0, 0.5], [-0.01, 0.5], [0.5, 1.01], [0.5, 0.0]]).tolist() == [-1, -1, -1, -1]
    with pytest.raises(ValueError, match="robot 0 .* not on a covered pixel"):
        coverage_cost(grid, np.ones(4), [[4.5, 0.5]])


def test_diagonal_steps_do_not_cut_corners():
    covered = np.array([[1, 1],
                        [0, 1]], bool)
    grid = Grid.from_mask(covered)
    # from (1, 1) to (0, 0): the diagonal passes the blocked (1, 0); the way round is 2
    j, _ = coverage_cost(grid, np.ones(3), [centre(1, 1, covered.shape)])
    assert j == pytest.approx(0 + 1 + 4)
    full = Grid.from_mask(np.ones((2, 2), bool))
    assert coverage_cost(full, np.ones(4), [centre(1, 1, (2, 2))])[0] == pytest.approx(0 + 1 + 1 + 2)


def test_pixels_no_robot_reaches_are_counted_and_left_out():
    covered = np.zeros((3, 9), bool)
    covered[:, :4] = True
    covered[:, 5:] = True  # two components
    grid = Grid.from_mask(covered)
    j, unreached = coverage_cost(grid, np.ones(grid.n), [centre(1, 1, covered.shape)])
    assert unreached == 12
    assert j == pytest.approx(geodesic_cost(covered, np.ones(covered.shape), [centre(1, 1, covered.shape)])[0])


def test_labels_keep_parts_of_a_grid_apart():
    covered = np.ones((2, 6), bool)
    labels = np.repeat([[1, 1, 1, 2, 2, 2]], 2, axis=0)
    grid = Grid.from_mask(covered, labels=labels)
    j, unreached = coverage_cost(grid, np.ones(12), [centre(0, 0, (2, 6))])
    assert unreached == 6
    # the left 2 x 3 block from its corner: 0, 1, 2 and 1, sqrt 2, 1 + sqrt 2
    assert j == pytest.approx(0 + 1 + 4 + 1 + 2 + (1 + 2 ** 0.5) ** 2)


def maps():
    rng = np.random.default_rng(3)
    yield "t_junction", read_free("t_junction"), 1.0, (0.0, 0.0)
    yield "random", random_hole_map(rng, shape=(90, 130), holes=4, gap=8)[0], 0.05, (-3.0, 7.5)
    noisy = rng.random((50, 70)) > 0.25  # many diagonal gaps
    yield "speckle", noisy, 0.5, (1.0, -2.0)


@pytest.mark.parametrize("name,covered,r,origin", list(maps()), ids=[m[0] for m in maps()])
def test_J_matches_the_definition(name, covered, r, origin):
    rng = np.random.default_rng(0)
    rows, cols = np.nonzero(covered)
    pick = rng.choice(rows.size, 6, replace=False)
    xy = np.array([centre(rows[i], cols[i], covered.shape, r, origin) for i in pick])
    xy += rng.uniform(-0.49, 0.49, xy.shape) * r  # anywhere in the pixel's square
    phi = rng.uniform(0.1, 2.0, covered.shape)
    grid = Grid.from_mask(covered, resolution=r, origin=origin)
    got = coverage_cost(grid, phi.ravel()[grid.pixels], xy)
    want = geodesic_cost(covered, phi, xy, r, origin)
    assert got[0] == pytest.approx(want[0], rel=1e-9)
    assert got[1] == want[1]
    assert [tuple(divmod(int(grid.pixels[n]), covered.shape[1])) for n in grid.nodes_of(xy)] == \
        [pixel_of(p, covered.shape, r, origin) for p in xy]


@pytest.mark.skipif(not PUBLIC.is_dir(), reason=f"{PUBLIC} is absent")
@pytest.mark.parametrize("path", ["movingai/maze-32-32-4.map", "movingai/random-64-64-20.map",
                                  "ros-navigation-navigation2/TenByTen.yaml",
                                  "ros-planning-navigation_tutorials/lse_arena.yaml"])
def test_J_of_compare_matches_the_definition_on_public_maps(path, tmp_path):
    import json

    import cv2

    from gvgraster.cli import main
    from gvgraster.io.occupancy import read_map

    out = tmp_path / "c"
    assert main(["compare", str(PUBLIC / path), "--out", str(out), "--quiet", "--no-figures", "--robots", "5",
                 "--steps", "30", "--methods", "gvg-paper,lloyd,geodesic-lloyd"]) == 0
    data = json.loads((out / "compare.json").read_text())
    occ = read_map(PUBLIC / path)
    cover = tmp_path / "v"  # its cells.png gives the covered pixels
    assert main(["cover", str(PUBLIC / path), "--out", str(cover), "--quiet", "--no-figures", "--robots", "5",
                 "--steps", "30", "--method", "paper", "--law", "centroid", "--no-polish"]) == 0
    covered = cv2.imread(str(cover / "cells.png"), cv2.IMREAD_UNCHANGED) > 0
    phi = np.ones(covered.shape)
    run = json.loads((cover / "run.json").read_text())
    start = [m["J_start"] for m in data["methods"]]
    assert len(set(start)) == 1
    for m in data["methods"]:
        want, unreached = geodesic_cost(covered, phi, m["final_positions"], occ.resolution, occ.origin)
        assert m["J_final"] == pytest.approx(want, rel=1e-9), m["name"]
        assert m["unreached_pixels"] == unreached
    gvg_paper = data["methods"][0]
    assert run["J"]["final"] == pytest.approx(gvg_paper["J_final"], rel=1e-9)
    assert run["J"]["start"] == pytest.approx(gvg_paper["J_start"], rel=1e-9)


def test_passes_on_one_grid_reuse_their_records_and_give_a_first_pass_s_answer():
    """A grid keeps the kernel's records from pass to pass (clean again after
    each), and shares them with its split: every pass, one after another or
    two at once, on the grid and on its split, gives what the first pass on
    a new grid gives."""
    from concurrent.futures import ThreadPoolExecutor

    rng = np.random.default_rng(9)
    covered = rng.random((70, 90)) > 0.25
    labels = 1 + (np.arange(90) >= 40) * np.ones((70, 1), int)
    grid = Grid.from_mask(covered)
    split = grid.split(labels)
    sources = [rng.choice(grid.n, k, replace=False) for k in (1, 3, 7, 3, 12, 5)]

    def first_pass(make, nodes):
        return make().nearest(nodes)

    for nodes in sources:
        for reused, make in ((grid, lambda: Grid.from_mask(covered)),
                             (split, lambda: Grid.from_mask(covered, labels=labels))):
            for got, want in zip(reused.nearest(nodes), first_pass(make, nodes)):
                np.testing.assert_array_equal(got, want)
    with ThreadPoolExecutor(max_workers=2) as pool:
        at_once = list(pool.map(grid.nearest, sources))
    for nodes, (dist, owner) in zip(sources, at_once):
        want_dist, want_owner = first_pass(lambda: Grid.from_mask(covered), nodes)
        np.testing.assert_array_equal(dist, want_dist)
        np.testing.assert_array_equal(owner, want_owner)
    assert split.workspace is grid.workspace and split.padded is grid.padded


def test_a_workspace_lends_each_thing_to_one_borrower_at_a_time_and_reuses_it():
    from gvgraster.coverage._geodesic import RECORD_BYTES
    from gvgraster.coverage.geodesic import Workspace

    ws = Workspace()
    with ws.records(10) as (first, clean):
        assert not clean and first.size == 10 * RECORD_BYTES
        with ws.records(10) as (second, clean_too):  # lent at the same time: other memory
            assert second is not first and not clean_too
    with ws.records(10) as (again, clean):
        assert clean and (again is first or again is second)
    with ws.arrays(7) as (dist, owner), ws.arrays(7) as (dist2, owner2):
        assert dist.shape == (7,) and owner.dtype == np.intc and dist2 is not dist and owner2 is not owner
    with ws.arrays(7) as out, ws.arrays(8) as other:
        assert (out[0] is dist or out[0] is dist2) and other[0].shape == (8,)
    with pytest.raises(RuntimeError), ws.records(5):  # the records of a pass that raised are not given back
        raise RuntimeError
    with ws.records(5) as (_, clean):
        assert not clean


@pytest.mark.parametrize("kernel", ["nearest_grid", "grid_route"])
def test_a_pass_touches_only_the_records_of_the_nodes_places(kernel):
    """Records of random bytes, passed as not clean, give a new grid's
    answer; the pass leaves the nodes' records zero (its fields: none
    reached) and every other byte as it was, so that the pages of places
    off the grid are never faulted in; and the next pass, told they are
    clean, gives the same answer again."""
    from gvgraster.coverage import _geodesic

    rng = np.random.default_rng(12)
    covered = np.zeros((40, 50), bool)
    covered[5:30, 8:41] = rng.random((25, 33)) > 0.2
    grid = Grid.from_mask(covered)
    places = np.flatnonzero(grid.padded.ravel() >= 0)
    sources, targets = np.array([0, 5]), np.array([7, 9, 11])

    def run(records, clean):
        if kernel == "nearest_grid":
            return _geodesic.nearest_grid(grid.padded, grid.mask, grid.pixels, 1.0, sources, records, clean)
        return _geodesic.grid_route(grid.padded, grid.mask, grid.pixels, 1.0, 0, targets, -1, records, clean)

    new = Grid.from_mask(covered)
    want = new.nearest(sources) if kernel == "nearest_grid" else new.routes(0, targets)
    records = rng.integers(0, 256, grid.padded.size * _geodesic.RECORD_BYTES, dtype=np.uint8)
    by_place, before = records.reshape(-1, _geodesic.RECORD_BYTES), records.reshape(-1, _geodesic.RECORD_BYTES).copy()
    off = np.ones(grid.padded.size, bool)
    off[places] = False
    for clean in (False, True):
        got = run(records, clean)
        for g, w in zip(got, want):
            if isinstance(w, list):
                assert all(np.array_equal(a, b) for a, b in zip(g, w))
            else:
                np.testing.assert_array_equal(g, w)
        assert not by_place[places, :13].any()  # dist, owner, settled: none reached
        np.testing.assert_array_equal(by_place[off], before[off])


def test_coverage_cost_is_the_same_when_its_arrays_are_reused():
    rng = np.random.default_rng(10)
    covered = rng.random((50, 60)) > 0.2
    grid = Grid.from_mask(covered)
    xy = grid.centres()[rng.choice(grid.n, 4, replace=False)]
    first = coverage_cost(grid, np.ones(grid.n), xy)
    assert coverage_cost(grid, np.ones(grid.n), xy) == first == coverage_cost(Grid.from_mask(covered), np.ones(grid.n),
                                                                              xy)
    assert first[0] == pytest.approx(geodesic_cost(covered, np.ones(covered.shape), xy)[0], rel=1e-12)
