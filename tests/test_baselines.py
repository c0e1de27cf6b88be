"""The Lloyd baselines: hand cases, descent, and an independent geodesic Lloyd."""

import numpy as np
import pytest

from gvgraster.coverage.geodesic import Grid, coverage_cost
from gvgraster.coverage.lloyd import coarse_factor, geodesic_lloyd, lloyd
from gvgraster.coverage.motion import through_walls
from gvgraster.frame import Frame
from references import PUBLIC, geodesic_cost, plain_geodesic_lloyd, random_hole_map, read_free


def centre(row, col, shape):
    return [col + 0.5, shape[0] - row - 0.5]


def random_starts(covered, k, seed):
    rng = np.random.default_rng(seed)
    rows, cols = np.nonzero(covered)
    pick = rng.choice(rows.size, k, replace=False)
    return np.array([centre(rows[i], cols[i], covered.shape) for i in pick])


def test_lloyd_puts_one_robot_at_the_mass_centre():
    covered = np.ones((10, 40), bool)
    grid = Grid.from_mask(covered)
    res = lloyd(grid, np.ones(grid.n), [[3.5, 2.5]])
    np.testing.assert_allclose(res.positions[-1], [[20.0, 5.0]])
    assert res.converged and res.steps == 2  # one jump, then a step that moves nothing


def test_lloyd_takes_the_nearest_pixel_of_the_region_when_the_centre_is_blocked():
    covered = np.ones((21, 21), bool)
    covered[5:16, 5:16] = False  # a square ring: the mass centre (10.5, 10.5) is blocked
    grid = Grid.from_mask(covered)
    res = lloyd(grid, np.ones(grid.n), [[0.5, 0.5]], steps=1)
    x, y = res.positions[-1, 0]
    assert grid.nodes_of([[x, y]])[0] >= 0
    # the ring's pixels nearest the centre are the middles of the hole's sides, 6 from it
    assert np.hypot(x - 10.5, y - 10.5) == pytest.approx(6.0)


def test_two_robots_in_a_corridor_end_near_the_best_pair():
    covered = np.ones((1, 40), bool)
    grid = Grid.from_mask(covered)
    x = np.arange(40) + 0.5
    # J of every pair of pixel centres, by brute force: the optimum is near the quarter points
    d = np.minimum(np.abs(x[:, None, None] - x[None, :, None]), np.abs(x[:, None, None] - x[None, None, :]))
    best = (d ** 2).sum(axis=0).min()
    for run in (lloyd, geodesic_lloyd):
        res = run(grid, np.ones(40), [[0.5, 0.5], [1.5, 0.5]])
        j, _ = coverage_cost(grid, np.ones(40), res.positions[-1])
        assert best <= j <= 1.05 * best, run.__name__
        np.testing.assert_allclose(np.sort(res.positions[-1][:, 0]), [10, 30], atol=1.5)


def _moves(traj):
    """The moves (start, end) of every robot between consecutive steps of (T + 1, K, 2)."""
    return traj[:-1].reshape(-1, 2), traj[1:].reshape(-1, 2)


def test_through_walls_counts_moves_that_cross_a_blocked_pixel():
    free = np.ones((5, 9), bool)
    free[:, 4] = False  # a wall at x in [4, 5)
    traj = np.array([[[1.5, 2.5], [1.5, 0.5]],
                     [[7.5, 2.5], [3.5, 0.5]],   # robot 0 jumps the wall; robot 1 moves on its side
                     [[7.5, 2.5], [3.5, 0.5]]])  # nobody moves
    assert through_walls(Frame(free.shape, 1.0, (0.0, 0.0)), free, *_moves(traj)) == 1
    assert through_walls(Frame(free.shape, 1.0, (0.0, 0.0)), free, *_moves(traj[:, 1:])) == 0
    # the same in a frame of 0.5 m per pixel, origin (-2, 3)
    world = traj * 0.5 + np.array([-2.0, 3.0])
    assert through_walls(Frame(free.shape, 0.5, (-2.0, 3.0)), free, *_moves(world)) == 1


def test_lloyd_jumps_through_walls_where_geodesic_lloyd_goes_round():
    covered = np.zeros((22, 44), bool)
    covered[1:21, 1:21] = covered[1:21, 23:43] = True  # two rooms, a wall at columns 21-22
    covered[1:4, 21:23] = True  # and a door at the top
    grid = Grid.from_mask(covered)
    start = [[5.5, 10.5], [15.5, 10.5]]  # both in the left room, at mid height
    res = lloyd(grid, np.ones(grid.n), start, steps=1)
    # the right robot's Euclidean region holds the right room: its mass centre is there
    assert res.positions[-1, 1, 0] > 23
    assert through_walls(Frame(covered.shape, 1.0, (0.0, 0.0)), covered, *_moves(res.positions)) == 1
    geo = geodesic_lloyd(grid, np.ones(grid.n), start)
    # geodesic regions: one robot goes through the door into the right room
    assert (geo.positions[-1, :, 0] > 23).sum() == 1 and (geo.positions[-1, :, 0] < 21).sum() == 1
    assert geo.cost[-1] == geo.cost.min() < geo.cost[0]


def hole_maps():
    rng = np.random.default_rng(11)
    for k in range(3):
        yield f"random{k}", random_hole_map(rng, shape=(70, 100), holes=3 + k, gap=6)[0]
    yield "t_junction", read_free("t_junction")[::3, ::3]


@pytest.mark.parametrize("name,covered", list(hole_maps()), ids=[m[0] for m in hole_maps()])
def test_geodesic_lloyd_descends_and_matches_an_independent_one(name, covered):
    from scipy import ndimage as ndi

    lab, _ = ndi.label(covered)
    covered = lab == np.argmax(np.bincount(lab.ravel())[1:]) + 1
    grid = Grid.from_mask(covered)
    phi = np.ones(covered.shape)
    for seed in range(2):
        start = random_starts(covered, 6, seed)
        res = geodesic_lloyd(grid, phi.ravel()[grid.pixels], start)
        j0, _ = geodesic_cost(covered, phi, start)
        assert res.cost[0] == pytest.approx(j0, rel=1e-9)
        assert res.cost[-1] == res.cost.min() <= res.cost[0]
        assert res.cost[-1] == pytest.approx(geodesic_cost(covered, phi, res.positions[-1])[0], rel=1e-9)
        ref = plain_geodesic_lloyd(covered, phi, start)
        j_ref, _ = geodesic_cost(covered, phi, [centre(r, c, covered.shape) for r, c in ref])
        assert res.cost[-1] <= 1.05 * j_ref, (res.cost[-1], j_ref)


@pytest.mark.skipif(not PUBLIC.is_dir(), reason=f"{PUBLIC} is absent")
@pytest.mark.parametrize("path", ["movingai/maze-32-32-4.map", "movingai/room-64-64-8.map"])
def test_geodesic_lloyd_matches_an_independent_one_on_public_maps(path):
    from gvgraster.io.occupancy import read_map

    free = read_map(PUBLIC / path).free
    grid = Grid.from_mask(free)
    phi = np.ones(free.shape)
    start = random_starts(free, 8, 1)
    res = geodesic_lloyd(grid, phi.ravel()[grid.pixels], start)
    ref = plain_geodesic_lloyd(free, phi, start)
    j_ref, _ = geodesic_cost(free, phi, [centre(r, c, free.shape) for r, c in ref])
    assert res.cost[-1] <= res.cost[0] and res.cost[-1] <= 1.05 * j_ref
    assert coverage_cost(grid, phi.ravel()[grid.pixels], res.positions[-1])[0] == pytest.approx(res.cost[-1])


@pytest.mark.parametrize("k", [7, 100])
def test_euclidean_regions_by_blocks_equal_the_nearest_robot(k):
    """Against every robot's distance: the nearest robot of every pixel, by
    blocks of every size; up to BRUTE_ROBOTS robots (the compiled loop) the
    first of equals too, with robots doubled and robots a pixel centre is
    exactly halfway between; the regions' masses and mass centres the same
    floats as the sums made apart from the owners."""
    from scipy.spatial import cKDTree

    from gvgraster.coverage.lloyd import BRUTE_ROBOTS, _blocks, _centres_of, _euclidean_regions

    rng = np.random.default_rng(5)
    covered = rng.random((83, 121)) > 0.3
    for r, origin in ((1.0, (0.0, 0.0)), (0.05, (-3.0, 2.0))):
        grid = Grid.from_mask(covered, resolution=r, origin=origin)
        centres = grid.centres()
        robots = centres[rng.choice(grid.n, k, replace=False)] + rng.uniform(-0.4, 0.4, (k, 2)) * r
        robots[1] = robots[0]  # equals
        middle = centres[grid.n // 2]  # the centres above and below it are as near one as the other
        robots[2], robots[3] = middle + [-2 * r, 0.3 * r], middle + [2 * r, 0.3 * r]
        d2 = ((centres[:, None, :] - robots[None]) ** 2).sum(axis=2)
        if r == 1.0:
            assert ((d2 == d2.min(axis=1, keepdims=True)).sum(axis=1) > 1).sum() > 10  # the ties are there
        phi = rng.random(grid.n) * 10 ** rng.uniform(-3, 3, grid.n)  # sums whose order shows in the last bits
        for tile in (1, 4, 8, 16):
            got, mass, centre = _euclidean_regions(_blocks(grid, tile), centres, robots, phi)
            assert (d2[np.arange(grid.n), got] == d2.min(axis=1)).all()
            if k <= BRUTE_ROBOTS:
                np.testing.assert_array_equal(got, d2.argmin(axis=1))
            want_mass, want_centre = _centres_of(got, phi, centres, k)  # the same floats as the separate sums
            np.testing.assert_array_equal(mass, want_mass)
            np.testing.assert_array_equal(centre, want_centre)
        got = _euclidean_regions(_blocks(grid, 8), centres, robots, phi)[0]
        assert (cKDTree(robots).query(centres)[1] == got).mean() > 0.99


def test_nearest_member_of_each_region_by_brute_force():
    from gvgraster.coverage.lloyd import _nearest_member

    rng = np.random.default_rng(8)
    covered = rng.random((40, 60)) > 0.2
    grid = Grid.from_mask(covered)
    centres = grid.centres()
    owner = rng.integers(-1, 6, grid.n)  # 6 regions (-1: unreached), scattered
    owner[owner == 4] = -1  # region 4 is empty
    points = rng.uniform(-5, 65, (6, 2))  # mostly not on their region's pixels
    got = _nearest_member(grid.nodes_of, owner, centres, points)
    for j in range(6):
        mine = np.flatnonzero(owner == j)
        if not mine.size:
            assert got[j] == -1
            continue
        d2 = ((centres[mine] - points[j]) ** 2).sum(axis=1)
        assert got[j] == mine[np.flatnonzero(d2 == d2.min())[0]]


def test_coarse_factor_by_hand():
    from gvgraster.coverage.lloyd import COARSE_ABOVE, COARSE_NODES

    assert coarse_factor(COARSE_ABOVE, 20) == 1  # small grids run on their pixels only
    assert coarse_factor(36 * COARSE_NODES, 20) == 6  # about COARSE_NODES blocks of 6 x 6 pixels
    assert coarse_factor(36 * COARSE_NODES, 2304) == 2  # but at least 256 blocks per robot: 36 / 9 = 4 pixels
    assert coarse_factor(COARSE_ABOVE + 1, 10 ** 6) == 1


def test_coarse_pieces_never_join_across_a_wall_and_keep_every_step_between_them():
    from scipy.sparse.csgraph import connected_components

    from gvgraster.coverage.lloyd import _coarsen, _Graph

    rng = np.random.default_rng(3)
    covered = rng.random((37, 53)) > 0.25
    covered[:, 20] = False  # a wall one pixel thick, inside blocks of 3 or 4: it must cut them
    covered[10, 20] = True  # with a one-pixel door
    labels = np.where(np.arange(53)[None, :] < 40, 1, 2) * np.ones((37, 1), int)  # and a cell boundary
    for split in (None, labels):
        grid = Grid.from_mask(covered, labels=split)
        phi = rng.random(grid.n)
        for factor in (3, 4):
            built = _coarsen(_Graph.of_pixels(grid, phi), factor)
            coarse, piece, stand = built.graph, built.piece, built.stand
            rows, cols = np.divmod(grid.pixels, grid.shape[1])
            m = piece.max() + 1
            for p in range(m):  # a piece: pixels of one block, connected by the grid's own steps
                mine = np.flatnonzero(piece == p)
                assert np.unique(rows[mine] // factor).size == np.unique(cols[mine] // factor).size == 1
                sub = grid.graph[mine][:, mine]
                assert connected_components(sub, directed=False)[0] == 1
                assert piece[stand[p]] == p
            # pieces of one block that a step joins would be one piece
            tail, head = grid.graph.nonzero()
            same_block = (rows[tail] // factor == rows[head] // factor) & (cols[tail] // factor == cols[head] // factor)
            assert (piece[tail][same_block] == piece[head][same_block]).all()
            # a coarse edge exactly where a step joins two pieces, as long as their standing points are apart
            want = {(a, b) for a, b in zip(piece[tail], piece[head]) if a != b}
            got = set(zip(*coarse.graph.nonzero()))
            assert got == want
            a, b = coarse.graph.nonzero()
            np.testing.assert_allclose(np.asarray(coarse.graph[a, b]).ravel(),
                                       np.hypot(*(coarse.centres[a] - coarse.centres[b]).T))
            # the coarse graph joins exactly what the pixels join
            assert connected_components(coarse.graph)[0] == connected_components(grid.graph)[0]
            np.testing.assert_allclose(coarse.mass, np.bincount(piece, phi))


def _coarse_everywhere(monkeypatch):
    """Make coarse graphs on the small grids of these tests."""
    import gvgraster.coverage.lloyd as baselines

    monkeypatch.setattr(baselines, "COARSE_ABOVE", 0)
    monkeypatch.setattr(baselines, "COARSE_NODES", 16)


def coarse_lloyd(grid, phi, start, **options):
    """geodesic_lloyd started on a coarse graph of its own."""
    from gvgraster.coverage.lloyd import coarse_graph

    return geodesic_lloyd(grid, phi, start, coarse=coarse_graph(grid, phi, len(start), allowed=options.get("allowed")),
                          **options)


@pytest.mark.parametrize("name,covered", list(hole_maps())[:3], ids=[m[0] for m in hole_maps()][:3])
def test_coarse_start_ends_with_true_J_below_the_start(name, covered, monkeypatch):
    _coarse_everywhere(monkeypatch)
    from scipy import ndimage as ndi

    lab, _ = ndi.label(covered)
    covered = lab == np.argmax(np.bincount(lab.ravel())[1:]) + 1
    grid = Grid.from_mask(covered)
    phi = np.random.default_rng(0).random(covered.shape)
    start = random_starts(covered, 3, 0)
    assert coarse_factor(grid.n, 3) > 1
    res = coarse_lloyd(grid, phi.ravel()[grid.pixels], start)
    # every cost after the coarse steps is J, from the independent Dijkstra
    for t in [0] + list(range(res.coarse + 1, res.steps + 1)):
        assert res.cost[t] == pytest.approx(geodesic_cost(covered, phi, res.positions[t])[0], rel=1e-9)
    assert res.cost[-1] < res.cost[0]
    assert (grid.nodes_of(res.positions.reshape(-1, 2)) >= 0).all()
    ref = plain_geodesic_lloyd(covered, phi, start)
    j_ref, _ = geodesic_cost(covered, phi, [centre(r, c, covered.shape) for r, c in ref])
    assert res.cost[-1] <= 1.1 * j_ref, (res.cost[-1], j_ref)


def _two_walls():
    """A room with two walls in it, and its grid."""
    covered = np.ones((80, 140), bool)
    covered[20:60, 40:48] = covered[:50, 90:96] = False
    return covered, Grid.from_mask(covered)


def test_without_refine_it_stops_at_the_coarse_best_with_its_true_J(monkeypatch):
    _coarse_everywhere(monkeypatch)
    covered, grid = _two_walls()
    phi = np.random.default_rng(1).random(covered.shape)
    start = random_starts(covered, 3, 2)
    assert coarse_factor(grid.n, 3) > 1
    res = coarse_lloyd(grid, phi.ravel()[grid.pixels], start, refine=False)
    refined = coarse_lloyd(grid, phi.ravel()[grid.pixels], start)
    assert res.coarse > 0 and res.steps == res.coarse + 1  # no step on the pixels after the coarse ones
    np.testing.assert_array_equal(res.positions, refined.positions[:res.steps + 1])  # the same coarse steps
    for t in (0, res.steps):  # J on the pixels, from the independent Dijkstra
        assert res.cost[t] == pytest.approx(geodesic_cost(covered, phi, res.positions[t])[0], rel=1e-9)
    assert res.cost[-1] < res.cost[0] and refined.cost[-1] <= res.cost[-1]


def test_coarse_steps_whose_passes_redo_only_what_moved_are_those_of_whole_passes(monkeypatch):
    """On a coarse graph each pass starts from the last one's and redoes what
    the robots that moved change: the same steps and J as whole passes."""
    from gvgraster.coverage import geodesic

    _coarse_everywhere(monkeypatch)
    covered, grid = _two_walls()
    phi = np.random.default_rng(3).random(grid.n)
    start = random_starts(covered, 5, 4)
    runs = []
    for share in (-1.0, 1.0):  # never, always made again
        monkeypatch.setattr(geodesic, "AGAIN_AT_MOST", share)
        runs.append(coarse_lloyd(grid, phi, start))
    assert runs[0].coarse > 3
    np.testing.assert_array_equal(runs[0].positions, runs[1].positions)
    np.testing.assert_array_equal(runs[0].cost, runs[1].cost)


def _wall_map(seed):
    """A room with a wall in it, its grid and a random density on its nodes."""
    covered = np.ones((80, 140), bool)
    covered[20:60, 40:48] = False
    grid = Grid.from_mask(covered)
    return covered, grid, np.random.default_rng(seed).random(grid.n)


def test_a_coarse_graph_built_once_starts_runs_as_their_own_would(monkeypatch):
    _coarse_everywhere(monkeypatch)
    from gvgraster.coverage.lloyd import coarse_graph

    covered, grid, phi = _wall_map(3)
    shared = coarse_graph(grid, phi, 3)
    for seed in (0, 1):
        start = random_starts(covered, 3, seed)
        own, reused = coarse_lloyd(grid, phi, start), geodesic_lloyd(grid, phi, start, coarse=shared)
        assert own.coarse > 0
        np.testing.assert_array_equal(reused.positions, own.positions)
        np.testing.assert_array_equal(reused.cost, own.cost)
    with pytest.raises(ValueError, match="another grid, density, robot count or standing mask"):
        geodesic_lloyd(grid, phi.copy(), start, coarse=shared)
    with pytest.raises(ValueError, match="another grid, density, robot count or standing mask"):
        geodesic_lloyd(grid, phi, start[:1], coarse=shared)
    with pytest.raises(ValueError, match="another grid, density, robot count or standing mask"):
        geodesic_lloyd(grid, phi, start, coarse=shared, allowed=np.ones(grid.n, np.uint8))
    assert coarse_graph(Grid.from_mask(np.ones((8, 8), bool)), np.ones(64), 3) is None  # runs on its pixels


def test_a_given_executor_makes_the_start_pass_and_is_left_open(monkeypatch):
    _coarse_everywhere(monkeypatch)
    from concurrent.futures import ThreadPoolExecutor

    covered, grid, phi = _wall_map(4)
    start = random_starts(covered, 3, 5)
    submitted = []

    class Counting(ThreadPoolExecutor):
        def submit(self, fn, *args, **kwargs):
            submitted.append(args)
            return super().submit(fn, *args, **kwargs)

    with Counting(max_workers=1) as pool:
        given = coarse_lloyd(grid, phi, start, executor=pool)
        assert len(submitted) == 1 and np.array_equal(submitted[0][0], grid.nodes_of(start))
        assert pool.submit(int, 7).result() == 7  # not shut down
    own = coarse_lloyd(grid, phi, start)
    assert given.coarse > 0
    np.testing.assert_array_equal(given.positions, own.positions)
    np.testing.assert_array_equal(given.cost, own.cost)


def test_coarse_start_keeps_every_robot_in_its_label(monkeypatch):
    _coarse_everywhere(monkeypatch)
    covered = np.ones((60, 90), bool)
    labels = 1 + (np.arange(90)[None, :] >= 31) + (np.arange(90)[None, :] >= 62) * np.ones((60, 1), int)
    grid = Grid.from_mask(covered, labels=labels)
    start = [[1.5, 1.5], [2.5, 1.5], [40.5, 58.5], [88.5, 0.5], [87.5, 30.5]]
    res = coarse_lloyd(grid, np.ones(grid.n), start)
    assert res.coarse > 0
    rows, cols, _ = grid.frame.pixel_of(res.positions.reshape(-1, 2))
    own = labels[rows, cols].reshape(res.positions.shape[:2])
    assert (own == own[0]).all()


def test_a_coarse_start_that_ends_higher_stays_at_the_start(monkeypatch):
    _coarse_everywhere(monkeypatch)
    grid = Grid.from_mask(np.ones((64, 64), bool))
    # the best pixel for one robot on a uniform square is a middle one; blocks of 4 stand elsewhere
    res = coarse_lloyd(grid, np.ones(grid.n), [[31.5, 31.5]])
    assert res.steps == 0 and res.converged
    np.testing.assert_array_equal(res.positions, [[[31.5, 31.5]]])
    assert res.cost[0] == pytest.approx(geodesic_cost(np.ones((64, 64), bool), np.ones((64, 64)), [[31.5, 31.5]])[0])
