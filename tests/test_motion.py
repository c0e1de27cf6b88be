"""What the robots drive (gvgraster.coverage.motion): rows by hand, the goals'
assignment against brute force, legs against the definitions."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment

from gvgraster.coverage.cspace import configuration_space
from gvgraster.coverage.geodesic import Grid
from gvgraster.coverage.motion import (Drive, Motion, _closest_approach, assign_goals, corners, legs_between,
                                       measure, paths_geojson)
from gvgraster.frame import Frame
from references import geodesic_distances, random_hole_map, steps_of


def test_corners_keep_the_ends_and_the_turns():
    rc = np.array([[0, 0], [0, 1], [0, 2], [1, 3], [2, 4], [2, 5], [2, 6]])
    assert corners(rc).tolist() == [[0, 0], [0, 2], [2, 4], [2, 6]]
    assert corners(rc[:2]).tolist() == [[0, 0], [0, 1]]


def test_rows_by_hand():
    """Robot 0 drives 3 then 1.5 (speed 1, dt 1): rows at t 1, 2, 3, then
    3.75 and 4.5; robot 1 waits, then in the next step drives 2: a row at
    4.5 where it stood, then 5.5 and 6.5. Robot 2 never moves."""
    drive = Drive([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]], 1.0, 1.0)
    drive.step([(0, np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 1.5]]))], "a")
    drive.step([(1, np.array([[10.0, 0.0], [10.0, 2.0]])), (0, np.array([[3.0, 1.5], [3.0, 1.5]]))], "b")
    m = drive.motion()
    rows = [(t, r, x, y, m.phases[p]) for t, r, (x, y), p in zip(m.t, m.robot, m.xy, m.phase)]
    want = [(0, 0, 0, 0, "start"), (0, 1, 10, 0, "start"), (0, 2, 20, 0, "start"),
            (1, 0, 1, 0, "a"), (2, 0, 2, 0, "a"), (3, 0, 3, 0, "a"), (3.75, 0, 3, 0.75, "a"), (4.5, 0, 3, 1.5, "a"),
            (4.5, 1, 10, 0, "b"), (5.5, 1, 10, 1, "b"), (6.5, 1, 10, 2, "b")]
    assert len(rows) == len(want)
    for got, exp in zip(rows, want):
        assert got[1] == exp[1] and got[4] == exp[4]
        np.testing.assert_allclose([got[0], got[2], got[3]], [exp[0], exp[2], exp[3]], atol=1e-9)  # t, x, y
    assert m.makespan == pytest.approx(6.5) and m.step.tolist() == [0, 0, 0, 1, 2, 3, 4, 5, 5, 6, 7]
    np.testing.assert_allclose(m.last, [[3, 1.5], [10, 2], [20, 0]])
    np.testing.assert_allclose(m.at([5.0])[0], [[3, 1.5], [10, 0.5], [20, 0]])
    a, b, _ = m.moves()
    assert np.hypot(*(b - a).T).max() <= 1.0
    with pytest.raises(ValueError, match="does not start where its robot is"):
        drive.step([(2, np.array([[0.0, 0.0], [1.0, 0.0]]))], "c")


@pytest.mark.parametrize("seed", range(5))
def test_the_assignment_is_the_least_total_geodesic_length(seed):
    rng = np.random.default_rng(seed)
    covered = random_hole_map(rng, shape=(40, 60), holes=4, gap=4)[0]
    grid = Grid.from_mask(covered)
    k = 5
    starts, goals = rng.choice(grid.n, k, replace=False), rng.choice(grid.n, k, replace=False)
    width = covered.shape[1]
    dist = np.array([geodesic_distances(covered, [divmod(int(grid.pixels[s]), width)])[0].ravel()[grid.pixels[goals]]
                     for s in starts])
    best = min(sum(dist[i, p[i]] for i in range(k)) for p in itertools.permutations(range(k)))
    goal, paths = assign_goals(grid, starts, goals)
    assert sorted(goal.tolist()) == list(range(k))
    assert sum(dist[i, goal[i]] for i in range(k)) == pytest.approx(best, abs=1e-9)
    for i, path in enumerate(paths):
        assert path[0] == starts[i] and path[-1] == goals[goal[i]]
        rr, cc = np.divmod(grid.pixels[path], width)
        assert np.hypot(np.diff(rr), np.diff(cc)).sum() == pytest.approx(dist[i, goal[i]], abs=1e-9)


@pytest.mark.parametrize("landmark_after", [1, 10 ** 9])
def test_many_robots_across_walls_get_the_least_total_length(monkeypatch, landmark_after):
    """60 robots in rooms of a floor plan, with and without the landmarks'
    bounds: the total is the optimum of scipy's assignment on the tests' own
    distance matrix, every path is a path of grid steps of its pair's
    length, and a second thread's passes give the same answer."""
    from concurrent.futures import ThreadPoolExecutor

    import gvgraster.coverage.motion as motion

    monkeypatch.setattr(motion, "LANDMARK_AFTER", landmark_after)
    covered = np.ones((48, 64), bool)
    covered[16, :] = covered[32, :] = covered[:, 30] = False  # six rooms
    covered[16, 10:13] = covered[16, 50:53] = covered[32, 20:23] = covered[32, 40:43] = True  # and their doors
    covered[6:9, 30] = covered[38:41, 30] = True
    grid = Grid.from_mask(covered, resolution=0.05)
    rng = np.random.default_rng(2)
    k = 60
    starts, goals = rng.choice(grid.n, k, replace=False), rng.choice(grid.n, k, replace=False)
    width = covered.shape[1]
    dist = np.array([geodesic_distances(covered, [divmod(int(grid.pixels[s]), width)], 0.05)[0].ravel()
                     [grid.pixels[goals]] for s in starts])
    rows, cols = linear_sum_assignment(dist)
    goal, paths = assign_goals(grid, starts, goals)
    with ThreadPoolExecutor(max_workers=1) as pool:
        shared = assign_goals(grid, starts, goals, executor=pool)
    assert np.array_equal(shared[0], goal) and all(np.array_equal(a, b) for a, b in zip(shared[1], paths))
    assert sorted(goal.tolist()) == list(range(k))
    assert dist[np.arange(k), goal].sum() == pytest.approx(dist[rows, cols].sum(), rel=1e-9)
    for i, path in enumerate(paths):
        rr, cc = np.divmod(grid.pixels[path], width)
        assert path[0] == starts[i] and path[-1] == goals[goal[i]]
        for r0, c0, r1, c1 in zip(rr[:-1], cc[:-1], rr[1:], cc[1:]):
            assert (r1, c1) in {(a, b) for a, b, _ in steps_of(covered, r0, c0)}
        assert np.hypot(np.diff(rr), np.diff(cc)).sum() * 0.05 == pytest.approx(dist[i, goal[i]], abs=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_the_landmarks_are_the_extremes_along_the_diagonals(seed):
    from gvgraster.coverage.motion import _diagonal_extremes

    rng = np.random.default_rng(seed)
    covered = rng.random((23, 31)) < [0.05, 0.3, 0.7, 1.0][seed]  # sparse to full: ties on every diagonal
    covered[rng.integers(23), rng.integers(31)] = True
    grid = Grid.from_mask(covered)
    rows, cols = np.nonzero(covered)  # the nodes, in order
    want = []
    for value in (rows + cols, rows - cols, cols - rows, -rows - cols):
        node = int(np.flatnonzero(value == value.max())[0])
        if node not in want:
            want.append(node)
    assert _diagonal_extremes(grid) == want


def test_the_assignment_keeps_to_each_part():
    covered = np.zeros((10, 21), bool)
    covered[1:9, 1:10] = covered[1:9, 11:20] = True  # two rooms, no door
    grid = Grid.from_mask(covered)
    # the goal nearer each start lies across the wall
    starts, goals = grid.node_at([4, 4], [2, 18]), grid.node_at([4, 4], [12, 8])
    parts = ([0, 1], [1, 0])
    goal, _ = assign_goals(grid, starts, goals, parts=parts)
    assert goal.tolist() == [1, 0]


def test_legs_are_straight_where_they_can_be_and_drivable_everywhere():
    free = np.ones((20, 30), bool)
    free[5:15, 14:16] = False  # a wall in the middle
    gvg_sq = np.pad(np.full(free.shape, 100), 1).astype(np.int32)
    cspace = configuration_space(Grid.from_mask(free), gvg_sq, None, 0.0)
    frame = Frame(free.shape, 1.0, (0.0, 0.0))
    a = frame.centres([10, 2], [5, 5])
    b = frame.centres([10, 2], [25, 25])  # through the wall; above it
    legs = legs_between(cspace, a, b)
    assert len(legs[1]) == 2  # the straight segment
    leg = legs[0]
    assert len(leg) > 2 and np.allclose(leg[0], a[0]) and np.allclose(leg[-1], b[0])
    # every piece clear of the wall, by samples every hundredth of a pixel
    for p, q in zip(leg[:-1], leg[1:]):
        pts = p + np.linspace(0, 1, 2000)[:, None] * (q - p)
        rows, cols, inside = frame.pixel_of(pts)
        assert inside.all() and free[rows, cols].all()
    length = np.hypot(*np.diff(leg, axis=0).T).sum()
    want = geodesic_distances(free, [(10, 5)])[0][10, 25]
    assert length == pytest.approx(want, abs=1e-9)  # a shortest path of the grid, by its corners


def test_what_the_rows_measure():
    free = np.ones((10, 10), bool)
    free[:, 5] = False
    frame = Frame(free.shape, 1.0, (0.0, 0.0))
    drive = Drive([[1.5, 2.5], [8.5, 5.5]], 1.0, 1.0)
    drive.step([(0, np.array([[1.5, 2.5], [8.5, 2.5]])), (1, np.array([[8.5, 5.5], [8.5, 3.5]]))], "x")
    m = drive.motion()
    got = measure(m, frame=frame, free=free, clearance=lambda r, c: np.minimum(np.abs(c - 5), 9.0) * 1.0,
                  dt=1.0)
    assert got["distance"]["total"] == pytest.approx(9.0) and got["distance"]["per_robot"] == pytest.approx([7, 2])
    assert got["through_walls"] == 2  # robot 0's moves of one pixel from x 1.5 to 8.5 that meet column 5
    assert got["clearance_min"] == 0.0 and got["makespan"] == pytest.approx(7.0)
    # robot 1 reaches (8.5, 3.5) at t = 2, robot 0 passes x = 8.5 at t = 7: closest then, 1 apart
    close = got["closest_approach"]
    assert close["robots"] == [0, 1] and close["distance"] == pytest.approx(1.0) and close["t"] == pytest.approx(7.0)
    paths = paths_geojson(m, np.array([3, 4]))
    line = paths["features"][1]["geometry"]["coordinates"]
    assert line == [[8.5, 5.5], [8.5, 4.5], [8.5, 3.5]] and paths["features"][1]["properties"]["goal_cell"] == 4


def motion_of(rows, robots):
    """A Motion from rows (t, robot, x, y) in any order."""
    t, robot, x, y = np.array(sorted(rows, key=lambda r: (r[0], r[1])), float).T
    return Motion(t, robot.astype(np.int64), np.stack([x, y], axis=1), np.zeros(t.size, np.int64), ("start",), robots)


def closest_pairs(m):
    """[(distance, i, j, t)] of every pair i < j, by brute force: between
    consecutive times of the two robots' rows both move linearly, and so does
    their relative position p + s v, s in [0, 1], least at s = -p.v / v.v."""
    out = []
    for i, j in itertools.combinations(range(m.robots), 2):
        times = np.union1d(m.rows_of(i)[0], m.rows_of(j)[0])
        pos = m.at(times, [i, j])
        rel = pos[:, 0] - pos[:, 1]
        p, v = rel[:-1], np.diff(rel, axis=0)
        vv = (v * v).sum(axis=1)
        s = np.clip(-(p * v).sum(axis=1) / np.where(vv > 0, vv, 1.0), 0.0, 1.0)
        d = np.r_[np.hypot(*rel[0]), np.hypot(*(p + s[:, None] * v).T)]
        when = np.r_[times[0], times[:-1] + s * np.diff(times)]
        out.append((d.min(), i, j, when[d.argmin()]))
    return out


def check_closest_approach(m, got):
    """``got`` is the least of brute force, of a pair that comes that close, then."""
    pairs = closest_pairs(m)
    least = min(p[0] for p in pairs)
    assert got["distance"] == pytest.approx(least, abs=1e-9)
    i, j = got["robots"]
    assert (i, j) in [(p[1], p[2]) for p in pairs if p[0] <= least + 1e-9]
    where = m.at([got["t"]], [i, j])[0]
    assert np.hypot(*(where[0] - where[1])) == pytest.approx(got["distance"], abs=1e-9)
    assert 0.0 <= got["t"] <= m.makespan


def random_motion(rng, k):
    """Rows on a grid of half-integer times, at integer or at uniform
    positions; some robots still, some with one row, some on top of the
    robot before them, some driving its rows backwards (they cross)."""
    tracks = []
    on_grid = rng.random() < 0.5
    for _ in range(k):
        n = int(rng.integers(1, 8))
        t = np.r_[0.0, np.sort(rng.choice(np.arange(1, 21), n - 1, replace=False)) / 2]
        xy = rng.integers(0, 4, (n, 2)).astype(float) if on_grid else rng.uniform(0, 10, (n, 2))
        kind = rng.random()
        if kind < 0.15:
            xy[:] = xy[0]  # rows, but still
        elif tracks and kind < 0.22:
            t, xy = tracks[-1]
        elif tracks and kind < 0.3:
            t, xy = tracks[-1][0], tracks[-1][1][::-1]
        tracks.append((t, xy))
    return motion_of([(ti, r, x, y) for r, (t, xy) in enumerate(tracks) for ti, (x, y) in zip(t, xy)], k)


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(2, 30), dt=st.sampled_from([0.01, 0.3, 1.0, 20.0]))
def test_the_closest_approach_is_the_least_of_brute_force(seed, k, dt):
    m = random_motion(np.random.default_rng(seed), k)
    got = _closest_approach(m, dt)
    check_closest_approach(m, got)
    i, j = got["robots"]
    same = [(a, b) for a, b in itertools.combinations(range(k), 2)
            if all(np.array_equal(u, v) for u, v in zip(m.rows_of(a), m.rows_of(b)))]
    if same:  # on top of each other all along: ties at 0, exactly, to the smallest pair at its first time
        assert got["distance"] == 0.0 and (i, j) <= min(same)
        assert got["t"] == 0.0 or (i, j) < min(same)


def test_the_closest_approach_of_robots_driving_close_together():
    """An 8 x 8 formation, 1 apart, drives about 200 diagonally, its robots
    ending up to 0.6 out of line, and a robot drives across it: many pairs
    stay near the least distance, and the windows are halved."""
    rng = np.random.default_rng(1)
    start = np.stack(np.meshgrid(np.arange(8.0), np.arange(8.0)), axis=-1).reshape(-1, 2)
    goal = start + 140 + rng.uniform(-0.3, 0.3, start.shape)
    drive = Drive(np.r_[start, [[20.0, -5.0]]], 1.0, 0.5)
    drive.step([(r, np.array([start[r], goal[r]])) for r in range(64)] + [(64, np.array([[20, -5], [100, 160]]))],
               "go")
    m = drive.motion()
    check_closest_approach(m, _closest_approach(m, 0.5))


def test_the_closest_approach_by_hand():
    """Robot 1 drives (0, 0) to (4, 0) in t 0 to 4; robot 2 waits at (3, 1)
    until t = 1 and then drives to (1, 1) by t = 3: between t 1 and 3 robot
    2 is (4 - 2t, 1) from robot 1, 1 apart at t = 2, between their rows.
    Robot 0 stands far away; robots 3 and 4 stand 1.5 apart."""
    rows = [(0, 0, 10, 10), (0, 1, 0, 0), (4, 1, 4, 0), (0, 2, 3, 1), (1, 2, 3, 1), (3, 2, 1, 1),
            (0, 3, -5, 0), (0, 4, -5, 1.5)]
    for dt in (0.1, 1.0, 10.0):
        got = _closest_approach(motion_of(rows, 5), dt)
        assert got["robots"] == [1, 2]
        assert got["distance"] == pytest.approx(1.0, abs=1e-12) and got["t"] == pytest.approx(2.0, abs=1e-12)
    # robot 4 a whole 1 from robot 3: a tie at distance 1, which goes to the smaller pair, at its first time
    rows[-1] = (0, 4, -5, 1)
    assert _closest_approach(motion_of(rows, 5), 1.0) == {"distance": 1.0, "robots": [1, 2], "t": 2.0}
    rows[-1] = (0, 4, -5, 0)
    assert _closest_approach(motion_of(rows, 5), 1.0) == {"distance": 0.0, "robots": [3, 4], "t": 0.0}
    # nobody moves; one robot
    assert _closest_approach(motion_of([(0, 0, 0, 0), (0, 1, 3, 4), (0, 2, 9, 9)], 3), 1.0) == \
        {"distance": 5.0, "robots": [0, 1], "t": 0.0}
    assert _closest_approach(motion_of([(0, 0, 0, 0), (2, 0, 1, 1)], 1), 1.0) is None
