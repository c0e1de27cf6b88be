"""The compiled kernels (the _*.pyx beside their wrappers), against references written
here: heapq Dijkstra from every source alone, components by scipy, nearest
samples by brute force, prefix sums by numpy, CSV rows formatted by Python and JSON
points by json."""

import heapq
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment
from scipy.sparse import csr_matrix, random as sparse_random
from scipy.sparse.csgraph import connected_components

from gvgraster.coverage import _assign, _frenet, _geodesic, _lloyd
from gvgraster.coverage.geodesic import Grid, nearest_sources
from gvgraster.exceptions import MapError
from gvgraster.gvg import _cells
from gvgraster.gvg.band import _boundary_arcs, ridge_band
from gvgraster.gvg.extract import _nearest
from gvgraster.gvg.labels import padded_obstacles
from gvgraster.io._rows import csv_rows, json_points
from references import geodesic_distances, random_hole_map, steps_of


def single_source(graph, source):
    """Shortest-path lengths from one node, summed along the path as Dijkstra
    sums them (so equal as floats to any correct Dijkstra's)."""
    dist = np.full(graph.shape[0], np.inf)
    dist[source] = 0.0
    heap = [(0.0, source)]
    while heap:
        d, u = heapq.heappop(heap)
        if d > dist[u]:
            continue
        for e in range(graph.indptr[u], graph.indptr[u + 1]):
            v, nd = graph.indices[e], d + graph.data[e]
            if nd < dist[v]:
                dist[v] = nd
                heapq.heappush(heap, (nd, v))
    return dist


def reference_nearest(graph, sources):
    """Distance to the nearest source and the lowest index of those nearest."""
    each = np.array([single_source(graph, s) for s in sources])
    dist = each.min(axis=0)
    owner = np.where(np.isfinite(dist), np.argmax(each == dist, axis=0), -1)
    return dist, owner


def random_graph(rng, n, density, low, high):
    upper = sparse_random(n, n, density=density, random_state=rng, data_rvs=lambda k: rng.uniform(low, high, k))
    return csr_matrix(upper + upper.T)


@pytest.mark.parametrize("low,high", [(1.0, 1.0), (1.0, 2 ** 0.5), (0.01, 100.0), (3.0, 3.5)])
def test_nearest_is_the_nearest_source_and_the_lowest_of_equals(low, high):
    rng = np.random.default_rng(int(low * 100))
    for _ in range(5):
        graph = random_graph(rng, 120, 0.03, low, high)
        # integer weights, as on a grid, make many exact ties
        graph.data = np.round(graph.data) if low >= 1 else graph.data
        sources = rng.choice(120, 6, replace=False)
        got = nearest_sources(graph, sources)
        want = reference_nearest(graph, sources)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])


@pytest.mark.parametrize("low,high", [(1.0, 1.0), (1.0, 2 ** 0.5), (0.01, 100.0)])
def test_a_pass_made_again_after_sources_moved_is_the_reference(low, high, monkeypatch):
    """nearest_sources(previous=) redoes only what the sources that moved
    change, from the last pass: the reference's answer after every share of
    moves, repeated sources and unreached nodes included."""
    from gvgraster.coverage import geodesic

    made_again = []
    again = _geodesic.nearest_again
    monkeypatch.setattr(geodesic, "AGAIN_AT_MOST", 1.0)  # however many moved
    monkeypatch.setattr(_geodesic, "nearest_again", lambda *a: made_again.append(1) or again(*a))
    rng = np.random.default_rng(int(low * 100) + 7)
    calls = 0
    for _ in range(6):
        graph = random_graph(rng, 120, 0.03, low, high)
        graph.data = np.round(graph.data) if low >= 1 else graph.data
        sources = rng.choice(120, 8)  # with repeats
        last = (sources, *nearest_sources(graph, sources))
        for share in (0.0, 0.125, 0.5, 1.0, 0.25):
            new = last[0].copy()
            moved = rng.random(8) < share
            new[moved] = rng.choice(120, np.count_nonzero(moved))
            got = nearest_sources(graph, new, previous=last)
            calls += 1
            want = reference_nearest(graph, new)
            np.testing.assert_array_equal(got[0], want[0])
            np.testing.assert_array_equal(got[1], want[1])
            last = (new, *got)
    assert len(made_again) == calls


def test_looser_bounds_give_the_same_answer():
    """The kernel's ring of buckets, made from bounds on the weights, works
    with any bounds that hold, not only the tightest."""
    rng = np.random.default_rng(1)
    graph = random_graph(rng, 200, 0.02, 0.5, 2.0)
    sources = rng.choice(200, 4, replace=False).astype(np.int64)
    want = reference_nearest(graph, sources)
    low, high = graph.data.min(), graph.data.max()
    for bounds in [(low, high), (low / 5, high), (low, 20 * high), (low / 100, 100 * high)]:
        got = _geodesic.nearest(graph.indptr, graph.indices, graph.data, sources, *bounds)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])


def test_a_repeated_source_keeps_its_first_index_and_no_source_reaches_nothing():
    graph = csr_matrix(np.array([[0, 1.0, 0], [1.0, 0, 0], [0, 0, 0]]))
    dist, owner = nearest_sources(graph, [1, 1, 0])
    np.testing.assert_array_equal(dist, [0.0, 0.0, np.inf])
    np.testing.assert_array_equal(owner, [2, 0, -1])
    dist, owner = nearest_sources(graph, [])
    assert np.isinf(dist).all() and (owner == -1).all()


def test_bad_sources_and_weights_are_refused():
    graph = csr_matrix(np.array([[0, 1.0], [1.0, 0]]))
    with pytest.raises(ValueError, match="sources must be nodes 0..1"):
        nearest_sources(graph, [2])
    with pytest.raises(ValueError, match="sources must be nodes"):
        nearest_sources(graph, [-1])
    zero = csr_matrix((np.array([0.0, 0.0]), np.array([1, 0]), np.array([0, 1, 2])), shape=(2, 2))
    with pytest.raises(ValueError, match="positive"):
        nearest_sources(zero, [0])
    with pytest.raises(ValueError, match="previous must be what nearest_sources gave on this graph"):
        nearest_sources(graph, [0], previous=(np.array([1]), np.zeros(3), np.zeros(3, np.intc)))


@pytest.mark.parametrize("seed,split", [(0, False), (1, False), (2, True)])
def test_grid_distances_equal_the_tests_own_grid_dijkstra(seed, split):
    """On a pixel grid, with the tests' Dijkstra over the image (corner rule
    and all) as the reference, every source alone; on a grid split into a
    left and a right part (where no diagonal step has a side in the other
    part), every source over the pixels of its own part."""
    rng = np.random.default_rng(seed)
    covered = random_hole_map(rng, shape=(60, 80), holes=3, gap=6)[0] & (rng.random((60, 80)) > 0.1)
    labels = np.broadcast_to(np.arange(80) >= (37 if split else 80), covered.shape)
    grid = Grid.from_mask(covered, resolution=0.05, labels=labels if split else None)
    sources = rng.choice(grid.n, 5, replace=False)
    rc = [divmod(int(grid.pixels[s]), covered.shape[1]) for s in sources]
    each = np.array([geodesic_distances(covered & (labels == labels[p]), [p], 0.05)[0].ravel()[grid.pixels]
                     for p in rc])
    dist, owner = grid.nearest(sources)
    # the same floats: each distance is a sum of the same steps, in path order
    np.testing.assert_array_equal(dist, each.min(axis=0))
    reached = np.isfinite(dist)
    np.testing.assert_array_equal(owner[reached], np.argmax(each == dist, axis=0)[reached])
    assert (owner[~reached] == -1).all()
    # and the pass over the grid's sparse matrix gives the same
    for got, want in zip(nearest_sources(grid.graph, sources), (dist, owner)):
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("seed,split", [(0, False), (1, False), (2, True), (3, True)])
def test_block_pieces_are_the_components_inside_blocks(seed, split):
    rng = np.random.default_rng(seed)
    covered = rng.random((30, 41)) > 0.3
    grid = Grid.from_mask(covered, labels=rng.integers(0, 2, covered.shape) if split else None)
    rows, cols = np.divmod(grid.pixels, covered.shape[1])
    block = (rows // 4) * 11 + cols // 4  # 11 blocks of 4 x 4 pixels a row, the last one cut
    piece, pairs = _lloyd.block_pieces(grid.padded, grid.mask, grid.pixels, 4)
    steps = grid.graph.tocoo()  # its steps are checked in test_grid_steps_are_the_tests_own_steps
    inside = block[steps.row] == block[steps.col]
    within = csr_matrix((steps.data[inside], (steps.row[inside], steps.col[inside])), shape=steps.shape)
    m, want = connected_components(within, directed=False)
    assert piece.max() + 1 == m
    # the same partition, numbered in the order of each piece's lowest node
    firsts = np.unique(want, return_index=True)[1]
    relabel = np.empty(m, np.int64)
    relabel[np.argsort(np.argsort(firsts))] = np.arange(m)
    np.testing.assert_array_equal(piece, relabel[want])
    # a pair for exactly the pieces that a step between blocks joins
    a, b = piece[steps.row[~inside]], piece[steps.col[~inside]]
    want_pairs = {(min(x, y), max(x, y)) for x, y in zip(a.tolist(), b.tolist())}
    assert set(map(tuple, pairs.tolist())) == want_pairs
    assert (pairs[:, 0] < pairs[:, 1]).all()


def test_grid_steps_are_the_tests_own_steps():
    rng = np.random.default_rng(5)
    covered = rng.random((23, 31)) > 0.3  # many diagonal gaps
    grid = Grid.from_mask(covered, resolution=0.5)
    width = covered.shape[1]
    node = np.cumsum(covered.ravel()) - 1  # the covered pixels numbered in order
    for i, pixel in enumerate(grid.pixels):
        r, c = divmod(int(pixel), width)
        row = slice(grid.graph.indptr[i], grid.graph.indptr[i + 1])
        got = sorted(zip(grid.graph.indices[row].tolist(), grid.graph.data[row].tolist()))
        want = sorted((int(node[rr * width + cc]), 0.5 * step) for rr, cc, step in steps_of(covered, r, c))
        assert got == want


def test_split_keeps_exactly_the_steps_between_equal_labels():
    rng = np.random.default_rng(6)
    covered = rng.random((20, 25)) > 0.2
    labels = rng.integers(0, 3, covered.shape)
    grid = Grid.from_mask(covered)
    split = grid.split(labels)
    own = labels.ravel()[grid.pixels]
    full = grid.graph.tocoo()
    keep = own[full.row] == own[full.col]
    want = csr_matrix((full.data[keep], (full.row[keep], full.col[keep])), shape=full.shape)
    assert (split.graph != want).nnz == 0
    assert split.graph.nnz == keep.sum()


def test_split_with_sides_cuts_no_corner_of_another_label():
    """With ``sides``, a diagonal step needs both pixels beside it of its own
    label: the split grid's steps are those of the label's own grid."""
    rng = np.random.default_rng(9)
    covered = rng.random((20, 25)) > 0.1
    labels = rng.random(covered.shape) > 0.3
    split = Grid.from_mask(covered).split(labels, sides=True)
    for value in (False, True):
        alone = Grid.from_mask(covered & (labels == value))
        mine = labels.ravel()[split.pixels] == value
        sub = split.graph[mine][:, mine]  # node order: both grids list their pixels ascending
        assert (sub != alone.graph).nnz == 0
    assert split.graph.nnz == sum(Grid.from_mask(covered & (labels == v)).graph.nnz for v in (False, True))


@pytest.mark.parametrize("seed", range(4))
def test_routes_are_shortest_paths_of_steps_and_stop_at_their_goal(seed):
    """grid_route against the tests' own Dijkstra: the distance of every target
    settled (the same floats), a path of the grid's steps from the source whose
    length is that distance, every target no nearer than its lower bound (its
    distance where settled, inf exactly where unreachable); the aimed pass's
    paths and distances the same as the whole pass's; and the records left
    clean (a whole pass afterwards is a first pass's)."""
    rng = np.random.default_rng(seed)
    covered = random_hole_map(rng, shape=(50, 70), holes=3, gap=5)[0] & (rng.random((50, 70)) > 0.15)
    grid = Grid.from_mask(covered, resolution=0.5)
    width = covered.shape[1]
    for _ in range(4):
        source = int(rng.integers(grid.n))
        targets = rng.choice(grid.n, 7, replace=False)
        until = int(rng.integers(-1, 7))
        want = geodesic_distances(covered, [divmod(int(grid.pixels[source]), width)], 0.5)[0].ravel()[grid.pixels]
        dist, low, paths = grid.routes(source, targets, until=until)
        settled = np.isfinite(dist)
        np.testing.assert_array_equal(dist[settled], want[targets][settled])
        needed = settled if until < 0 else np.arange(7) == until
        assert settled[needed & np.isfinite(want[targets])].all()
        np.testing.assert_array_equal(low[settled], dist[settled])
        assert (want[targets] >= low).all()
        np.testing.assert_array_equal(np.isinf(low), np.isinf(want[targets]))
        whole = grid.routes(source, targets)
        for j in np.flatnonzero(settled):
            assert whole[0][j] == dist[j] and np.array_equal(whole[2][j], paths[j])
        for j in np.flatnonzero(settled):
            rr, cc = np.divmod(grid.pixels[paths[j]], width)
            assert paths[j][0] == source and paths[j][-1] == targets[j]
            for r0, c0, r1, c1 in zip(rr[:-1], cc[:-1], rr[1:], cc[1:]):  # every step one of the grid's
                assert (r1, c1) in {(a, b) for a, b, _ in steps_of(covered, r0, c0)}
            assert np.hypot(np.diff(rr), np.diff(cc)).sum() * 0.5 == pytest.approx(dist[j], abs=1e-9)
        assert not any(p is not None for p in np.array(paths, dtype=object)[~settled])
    np.testing.assert_array_equal(grid.nearest([0])[0], Grid.from_mask(covered, resolution=0.5).nearest([0])[0])


@pytest.mark.parametrize("resolution, split", [(1.0, False), (0.05, False), (0.5, True)])
def test_an_aimed_route_is_the_whole_pass_route(resolution, split):
    """The A* pass (until >= 0) settles, for every target it settles, the
    whole Dijkstra pass's float and path, bit for bit: on open floors, where
    equal paths abound and the estimate is exact, and round holes, at a
    resolution whose steps round, on a grid split in two (diagonals cut)."""
    rng = np.random.default_rng(11)
    covered = random_hole_map(rng, shape=(60, 90), holes=4, gap=6)[0]
    covered[:, 40:43] &= rng.random((60, 3)) > 0.6  # a wall with random gaps
    grid = Grid.from_mask(covered, resolution=resolution)
    if split:
        grid = grid.split(np.broadcast_to(np.arange(90) > 45, covered.shape), sides=True)
    settled_others = 0
    for _ in range(40):
        source = int(rng.integers(grid.n))
        targets = rng.choice(grid.n, 12, replace=False)
        whole_dist, _, whole_paths = grid.routes(source, targets)
        for until in range(12):
            dist, low, paths = grid.routes(source, targets, until=until)
            assert dist[until] == whole_dist[until]  # the same float, inf where unreachable
            for j in np.flatnonzero(np.isfinite(dist)):
                assert dist[j] == whole_dist[j] and np.array_equal(paths[j], whole_paths[j])
            assert (low <= whole_dist).all()
            settled_others += np.isfinite(dist).sum() - np.isfinite(dist[until])
    assert settled_others > 0  # the passes settled more than their aim, and those were checked too


def _one_bend(r0, c0, r1, c1, diagonal_first):
    """The pixels of the octile path of one bend from (r0, c0) to (r1, c1)."""
    dr, dc = r1 - r0, c1 - c0
    diagonal, short = (np.sign(dr), np.sign(dc)), min(abs(dr), abs(dc))
    straight = (np.sign(dr), 0) if abs(dr) > abs(dc) else (0, np.sign(dc))
    runs = [(diagonal, short), (straight, max(abs(dr), abs(dc)) - short)]
    pixels = [(r0, c0)]
    for (sr, sc), n in runs if diagonal_first else runs[::-1]:
        for _ in range(n):
            pixels.append((pixels[-1][0] + sr, pixels[-1][1] + sc))
    return pixels


def test_bends_are_the_shortest_paths_of_one_bend_the_steps_allow():
    """bends against the tests' own steps: a pair is given a bend exactly where
    a path of one bend (diagonal run first, else straight first, built here
    pixel by pixel) takes only steps of the grid, and bend_path is that path,
    as long as the tests' Dijkstra's distance."""
    rng = np.random.default_rng(5)
    covered = random_hole_map(rng, shape=(40, 60), holes=3, gap=5)[0] & (rng.random((40, 60)) > 0.02)
    grid = Grid.from_mask(covered, resolution=0.5)
    sources, targets = rng.integers(grid.n, size=400), rng.integers(grid.n, size=400)
    which = grid.bends(sources, targets)
    assert set(np.unique(which)) == {0, 1, 2}
    for s, t, w in zip(sources, targets, which):
        (r0, r1), (c0, c1) = np.divmod(grid.pixels[[s, t]], 60)
        allowed = [all((b[0], b[1]) in {(r, c) for r, c, _ in steps_of(covered, *a)} for a, b in zip(p[:-1], p[1:]))
                   for p in (_one_bend(r0, c0, r1, c1, True), _one_bend(r0, c0, r1, c1, False))]
        assert w == (1 if allowed[0] else 2 if allowed[1] else 0)
        if w:
            path = grid.bend_path(int(s), int(t), int(w))
            rr, cc = np.divmod(grid.pixels[path], 60)
            assert list(zip(rr, cc)) == _one_bend(r0, c0, r1, c1, w == 1)
            want = geodesic_distances(covered, [(r0, c0)], 0.5)[0][r1, c1]
            assert np.hypot(np.diff(rr), np.diff(cc)).sum() * 0.5 == pytest.approx(want, abs=1e-9)


def test_routes_refuse_bad_nodes():
    grid = Grid.from_mask(np.ones((4, 4), bool))
    with pytest.raises(ValueError, match="nodes 0..15"):
        grid.routes(16, [0])
    with pytest.raises(ValueError, match="nodes 0..15"):
        grid.routes(0, [3, 99])
    with pytest.raises(ValueError, match="until must be -1 or an index"):
        grid.routes(0, [3], until=1)


def test_region_sums_are_bincounts_to_the_last_bit():
    rng = np.random.default_rng(7)
    owner = rng.integers(-1, 6, 5000)
    weight = rng.random(5000) * 10 ** rng.uniform(-3, 3, 5000)  # sums whose order shows in the last bits
    points = rng.normal(size=(5000, 2)) * 1e4
    mine = owner >= 0
    for w in [weight, None]:  # None: unit weights
        got = _lloyd.region_sums(owner, w, points, 7)
        ones = np.ones(5000) if w is None else w
        for row, values in zip(got, [ones, ones * points[:, 0], ones * points[:, 1]]):
            np.testing.assert_array_equal(row, np.bincount(owner[mine], weights=values[mine], minlength=7))
        assert (got[:, 6] == 0).all()  # a region without nodes
    strided = np.asfortranarray(points)  # the points' columns, not rows, contiguous
    np.testing.assert_array_equal(_lloyd.region_sums(owner, weight, strided, 7),
                                  _lloyd.region_sums(owner, weight, points, 7))


def test_nearest_members_is_the_lowest_of_the_nearest():
    rng = np.random.default_rng(8)
    piece = rng.integers(-1, 5, 400)  # -1: in no group
    centres = rng.integers(0, 4, (400, 2)).astype(float)  # on a lattice: many equal distances
    centroid = rng.integers(0, 4, (6, 2)).astype(float) + 0.5
    got = _lloyd.nearest_members(piece, centres, centroid)
    for p in range(6):
        nodes = np.flatnonzero(piece == p)
        if nodes.size == 0:
            assert got[p] == -1
            continue
        d2 = ((centres[nodes] - centroid[p]) ** 2).sum(axis=1)
        assert got[p] == nodes[np.flatnonzero(d2 == d2.min())[0]]
    allowed = (rng.random(400) > 0.5).astype(np.uint8)  # only these nodes may be chosen
    got = _lloyd.nearest_members(piece, centres, centroid, allowed)
    for p in range(6):
        nodes = np.flatnonzero((piece == p) & (allowed > 0))
        if nodes.size == 0:
            assert got[p] == -1
            continue
        d2 = ((centres[nodes] - centroid[p]) ** 2).sum(axis=1)
        assert got[p] == nodes[np.flatnonzero(d2 == d2.min())[0]]
    wanted = np.array([1, 0, 1, 1, 0, 0], np.uint8)  # the others get -1
    np.testing.assert_array_equal(_lloyd.nearest_members(piece, centres, centroid, allowed, wanted),
                                  np.where(wanted > 0, got, -1))


def test_an_image_too_large_for_32_bit_places_is_refused():
    covered = np.lib.stride_tricks.as_strided(np.array([True]), shape=(50_000, 50_000), strides=(0, 0))
    with pytest.raises(MapError, match="50000 x 50000 pixels is too large"):
        Grid.from_mask(covered)


def ridge_band_by_arrays(free_p, obstacles_p, feature_flat, sqdist, ratio):
    """The ridge band as whole-image array work over the two 4-neighbour
    pairs, in float32 (the formula of gvgraster.gvg.band.ridge_band)."""
    contour, arc, lengths = _boundary_arcs(obstacles_p)
    cid, pos = contour[feature_flat], arc[feature_flat]
    clearance = np.sqrt(sqdist, dtype=np.float32)
    length = lengths.astype(np.float32)
    band = np.zeros_like(free_p)
    for a, b in (((slice(None), slice(None, -1)), (slice(None), slice(1, None))),
                 ((slice(None, -1), slice(None)), (slice(1, None), slice(None)))):
        gap = np.abs(pos[a] - pos[b])
        gap = np.minimum(gap, length[np.maximum(cid[a], 0)] - gap)
        width = np.where(free_p[a], clearance[a], clearance[b])
        wide = (cid[a] != cid[b]) | (gap > np.float32(ratio) * np.maximum(width, np.float32(1.0)))
        band[a] |= wide & free_p[a]
        band[b] |= wide & free_p[b]
    return band


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("ratio", [0.5, 3.0, 7.25])
def test_ridge_band_equals_the_array_formula(seed, ratio):
    free = random_hole_map(seed, shape=(90, 130), holes=3)[0]
    if seed % 2:  # an obstacle touching the frame, and a hole in a hole: contours of several kinds
        free[:30, :8] = False
        free[60:64, 60:64] = True
    free_p, obstacles_p = np.pad(free, 1), padded_obstacles(free)
    feature_flat, sqdist, _ = _nearest(free_p, obstacles_p)
    band = ridge_band(free_p, obstacles_p, feature_flat, sqdist, ratio)
    assert band.dtype == bool and band.shape == free_p.shape
    expected = ridge_band_by_arrays(free_p, obstacles_p, feature_flat, sqdist, ratio)
    assert expected.any() and not expected.all()
    np.testing.assert_array_equal(band, expected)


def test_label_moments_by_hand_and_against_bincount():
    labels = np.array([[0, 1, 1],
                       [2, 0, 1],
                       [2, 7, 3]], np.int32)
    # label 1 at (0, 1), (0, 2), (1, 2); label 2 at (1, 0), (2, 0); label 3 at (2, 2); 7 > k is left out
    np.testing.assert_array_equal(_cells.label_moments(labels, 3), [[3, 1, 5], [2, 3, 0], [1, 2, 2]])
    labels = np.random.default_rng(5).integers(0, 40, (123, 77)).astype(np.int32)
    rows, cols = np.indices(labels.shape)
    expected = np.stack([np.bincount(labels.ravel(), weights=w, minlength=40)[1:]
                         for w in (None, rows.ravel(), cols.ravel())], axis=1)
    np.testing.assert_array_equal(_cells.label_moments(labels, 39), expected)


# -- the rows of trajectory.csv as text


def python_rows(columns, kinds, words):
    """The CSV text of the rows by Python's own formatting: the reference."""
    cells = {"d": lambda v: str(int(v)), "f": lambda v: f"{float(v):.6f}", "w": lambda v: words[int(v)]}
    return "".join(",".join(cells[k](v) for k, v in zip(kinds, row)) + "\n" for row in zip(*columns))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=1, max_size=40),
       st.lists(st.integers(-2**63, 2**63 - 1), min_size=1, max_size=40))
def test_csv_rows_are_pythons_text(floats, ints):
    n = min(len(floats), len(ints))
    f, i = np.array(floats[:n]), np.array(ints[:n], np.int64)
    words = ["start", "drive", ""]
    w = np.abs(i) % 3
    assert csv_rows([i, f, w, f[::-1].copy()], "dfwf", words).decode() == python_rows([i, f, w, f[::-1]], "dfwf",
                                                                                    words)


def test_csv_rows_round_near_halves_as_python():
    # values within a rounding error of a half of the sixth decimal take the exact path; the rest the fast one
    rng = np.random.default_rng(0)
    base = np.round(rng.uniform(-1e6, 1e6, 20000), 6) + 5e-7
    f = np.concatenate([base, np.nextafter(base, np.inf), np.nextafter(base, -np.inf), rng.uniform(-1e7, 1e7, 20000),
                        [0.0, -0.0, 1e-7, -1e-7, 5e-7, 2.5e-6, 999999.9999995, 1e6, 1e300, -np.inf, np.nan]])
    assert csv_rows([f], "f", []).decode() == python_rows([f], "f", [])


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1e200, 1e200, width=64), min_size=2, max_size=40))
def test_json_points_are_jsons_text_of_numpys_rounding(values):
    xy = np.array(values[:len(values) // 2 * 2]).reshape(-1, 2)
    assert json_points(xy) == json.dumps(np.round(xy, 9).tolist(), separators=(",", ":")).encode()


def test_json_points_at_every_scale_and_the_exponents_of_repr():
    """Points of every magnitude, where repr has an exponent (below 1e-4,
    from 1e16) and where it has none, halves of the ninth decimal, signed
    zeros; and a point JSON cannot write is refused as json refuses it."""
    rng = np.random.default_rng(3)
    scale = 10.0 ** rng.integers(-12, 18, (20000, 2))
    xy = np.concatenate([rng.uniform(-1, 1, (20000, 2)) * scale, np.round(rng.uniform(-1e3, 1e3, (5000, 2)), 9) + 5e-10,
                         [[0.0, -0.0], [-1e-10, 4e-10], [1e-4, -9.99999e-5], [1e15, 1e16], [0.1, 2.0]]])
    assert json_points(xy) == json.dumps(np.round(xy, 9).tolist(), separators=(",", ":")).encode()
    for bad in (np.nan, np.inf):
        with pytest.raises(ValueError, match="not JSON compliant"):
            json_points(np.array([[0.0, bad]]))


def test_csv_rows_refuse_bad_columns():
    with pytest.raises(ValueError, match="word index"):
        csv_rows([np.array([0, 3])], "w", ["a", "b"])
    with pytest.raises(ValueError, match="one column for each kind"):
        csv_rows([np.zeros(2), np.zeros(3)], "ff", [])
    assert csv_rows([np.zeros(0)], "f", []) == b""


# -- the Frenet frames' kernels


def brute_nearest(samples, q):
    """The index of the nearest sample to every point, the first of equally near ones."""
    d2 = ((q[:, None, :] - samples[None, :, :]) ** 2).sum(axis=2)
    return np.argmin(d2, axis=1)


@pytest.mark.parametrize("shape", ["wave", "circle", "zigzag", "random", "one", "repeated"])
def test_nearest_samples_is_the_nearest(shape):
    rng = np.random.default_rng(7)
    x = np.linspace(0, 300, 301)
    samples = {"wave": np.c_[x, 40 * np.sin(x / 25)],
               "circle": 80 * np.c_[np.cos(x / 48), np.sin(x / 48)],  # a loop, once round and on
               "zigzag": np.c_[x, np.where(x.astype(int) % 20 < 10, x % 10, 10 - x % 10)],
               "random": rng.uniform(-100, 100, (300, 2)),
               "one": np.array([[3.0, 4.0]]),
               "repeated": np.repeat(rng.integers(-50, 50, (30, 2)).astype(float), 4, axis=0)}[shape]
    yy, xx = np.mgrid[-130:140:3, -110:320:3]  # a raster, far off the curve too, in raster order
    q = np.c_[xx.ravel() + 0.5, yy.ravel()].astype(float)
    q = np.concatenate([q, samples, rng.permutation(q)[:2000]])  # on the samples; out of raster order
    got = _frenet.nearest_samples(np.ascontiguousarray(samples), np.ascontiguousarray(q))
    np.testing.assert_array_equal(got, brute_nearest(samples, q))


@pytest.mark.parametrize("points", ["few", "line", "same", "far", "ties"])
def test_nearest_samples_of_tiles_and_one_by_one(points):
    """Under 256 points are looked up one by one; more are dealt into tiles,
    which have no area when the points lie on a line or on one point."""
    rng = np.random.default_rng(11)
    x = np.linspace(0, 200, 201)
    samples = np.ascontiguousarray(np.c_[x, 30 * np.sin(x / 15)])
    q = {"few": rng.uniform(-50, 250, (200, 2)),
         "line": np.c_[np.linspace(-40, 240, 3000), np.full(3000, 7.5)],
         "same": np.repeat([[60.5, 12.0]], 500, axis=0),
         "far": rng.uniform(-5000, 5000, (3000, 2)),
         # pixel centres between integer samples: equal distances everywhere
         "ties": np.c_[np.tile(np.arange(-20, 20) + 0.5, 40), np.repeat(np.arange(40.0), 40)]}[points]
    if points == "ties":
        samples = np.ascontiguousarray(np.c_[np.arange(-30.0, 30.0), np.zeros(60)])
    got = _frenet.nearest_samples(samples, np.ascontiguousarray(q))
    np.testing.assert_array_equal(got, brute_nearest(samples, q))


def test_nearest_samples_breaks_ties_by_the_first():
    samples = np.array([[0.0, 0.0], [2.0, 0.0], [4.0, 0.0], [2.0, 0.0]])
    q = np.array([[1.0, 5.0], [3.0, -1.0], [2.0, 3.0], [5.0, 0.0], [1.0, 5.0]])
    np.testing.assert_array_equal(_frenet.nearest_samples(samples, q), [0, 1, 1, 2, 0])


def test_frame_sums_are_numpys():
    rng = np.random.default_rng(3)
    n = 5000
    s, r, phi = rng.uniform(0, 90, n), rng.normal(0, 4, n), rng.exponential(1.0, n)
    r[:3], phi[3] = -0.0, 0.0  # zeros of either sign stay as numpy leaves them
    points = rng.uniform(-20, 60, (n, 2))
    order = np.argsort(s, kind="stable")
    centre, area = points.mean(axis=0), 0.25
    (s_sorted, r_sorted, phi_sorted), cum = _frenet.frame_sums(order, s, r, phi, points, *centre, area)
    m, ss, rr = phi[order] * area, s[order], r[order]
    xy = points[order] - centre
    moments = [m, m * ss, m * ss * ss, m * xy[:, 0], m * xy[:, 0] * ss, m * xy[:, 1], m * xy[:, 1] * ss,
               m * (xy[:, 0] ** 2 + xy[:, 1] ** 2), m * rr, m * rr * ss, m * rr * rr]
    for got, want in zip([s_sorted, r_sorted, phi_sorted], [ss, rr, phi[order]]):
        np.testing.assert_array_equal(got, want)
    for got, v in zip(cum, moments):
        want = np.r_[0.0, np.cumsum(v)]
        np.testing.assert_array_equal(got, want)
        assert (np.signbit(got) == np.signbit(want)).all()


# -- the plan's matching


@pytest.mark.parametrize("n", [1, 2, 7, 60])
@pytest.mark.parametrize("kind", ["uniform", "ties", "walls"])
def test_matching_keeps_the_least_total_as_entries_rise(n, kind):
    """Solve after solve, with entries rising in a few rows (and, once, one
    falling): a perfect matching of scipy's least total, for uniform
    costs, many equal ones, and entries of inf."""
    rng = np.random.default_rng(n)
    cost = rng.uniform(0, 10, (n, n))
    if kind == "ties":
        cost = np.round(cost / 3)
    if kind == "walls":
        cost[rng.random((n, n)) < 0.4] = np.inf
        cost[np.arange(n), rng.permutation(n)] = rng.uniform(0, 10, n)  # a finite matching remains
    matching = _assign.Matching(n)
    for solve in range(8):
        got = matching.solve(cost)
        assert sorted(got.tolist()) == list(range(n))
        rows, cols = linear_sum_assignment(cost)
        assert cost[np.arange(n), got].sum() == pytest.approx(cost[rows, cols].sum(), rel=1e-12)
        rise = rng.choice(n, max(1, n // 8), replace=False)
        cost = cost.copy()
        cost[rise] += rng.uniform(0, 4, (rise.size, n)) * (rng.random((rise.size, n)) < 0.6)
        if solve == 5:
            cost[rise[0], got[rise[0]]] -= 3.0  # a fall: the next solve starts afresh


def test_matching_refuses_a_matrix_without_a_finite_matching():
    cost = np.array([[1.0, np.inf, np.inf], [2.0, np.inf, np.inf], [1.0, 1.0, 1.0]])
    matching = _assign.Matching(3)
    with pytest.raises(ValueError, match="no matching of finite total"):
        matching.solve(cost)
    cost[1, 1] = 5.0
    assert matching.solve(cost).tolist() == [0, 1, 2]
    with pytest.raises(ValueError, match=r"must be \(3, 3\)"):
        matching.solve(np.zeros((2, 3)))
