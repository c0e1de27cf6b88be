"""The public functions of gvgraster.coverage.transfers: net_transfers on
hand-made logs of passes, and route_to_neighbour / plan_transfers on the
bundled T junction, built as gvgraster.pipeline.run_cover builds their
arguments, checked against the map itself (free pixels sampled along every
step, the clearance from scipy's EDT, the cell labels)."""

import functools

import numpy as np
import pytest
from scipy import ndimage as ndi

from gvgraster.coverage.transfers import net_transfers, plan_transfers, route_to_neighbour
from gvgraster.gvg.cells import cell_adjacency
from gvgraster.io.occupancy import OccupancyMap
from gvgraster.pipeline import build_map_gvg
from references import read_free

# --------------------------------------------------------------------------
# net_transfers


@pytest.mark.parametrize("log, expected", [
    ([], []),
    ([(1, 1, 2)], [(1, 1, 2)]),
    ([(4, 1, 2), (4, 1, 2), (7, 1, 2)], [(1, 1, 2)] * 3),  # rounds renumbered from 1
    ([(1, 1, 2), (2, 2, 1)], []),  # to and fro cancel
    ([(1, 1, 2), (2, 2, 1), (3, 1, 2), (4, 1, 2), (5, 2, 1)], [(1, 1, 2)]),  # net one
    ([(1, 1, 2), (2, 2, 3)], [(1, 1, 2), (2, 2, 3)]),  # a chain stays, cell by cell
    ([(1, 2, 3), (2, 1, 2)], [(1, 1, 2), (2, 2, 3)]),  # driven in order: 2 receives before it passes
    ([(1, 1, 2), (1, 2, 3), (1, 3, 1)], []),  # a cycle cancels
    ([(1, 1, 2), (1, 1, 2), (2, 2, 3), (3, 3, 1)], [(1, 1, 2)]),  # the cycle's least flow cancels
    ([(1, 1, 2), (1, 3, 2), (2, 2, 4)], [(1, 1, 2), (1, 3, 2), (2, 2, 4)]),  # depth: 1, 3 then 2
    ([(1, 5, 4), (1, 4, 3), (1, 3, 2)], [(1, 5, 4), (2, 4, 3), (3, 3, 2)]),  # depth down a chain
], ids=["empty", "one", "repeated", "cancel", "net-one", "chain", "chain-reversed", "cycle", "cycle-rest",
        "merge", "depths"])
def test_net_transfers_by_hand(log, expected):
    assert net_transfers(log) == expected


def replay(counts, moves):
    """Counts after each move in order; None if a cell would pass a robot it has not got."""
    counts = dict(counts)
    for _, a, b in moves:
        if counts.get(a, 0) == 0:
            return None
        counts[a] -= 1
        counts[b] = counts.get(b, 0) + 1
    return counts


@pytest.mark.parametrize("seed", range(30))
def test_net_transfers_keep_the_counts_and_are_drivable(seed):
    """Random feasible logs of passes between neighbours of a small cell
    graph: the net moves give the same counts, each goes over a pair the
    log passed over in that direction, no pair is driven both ways, and
    driven in order no cell passes a robot it does not hold."""
    rng = np.random.default_rng(seed)
    pairs = [(1, 2), (2, 3), (3, 4), (4, 1), (2, 4), (4, 5)]
    counts = {c: int(rng.integers(0, 3)) for c in range(1, 6)}
    counts[int(rng.integers(1, 6))] += 1
    log, now = [], dict(counts)
    for rnd in range(1, 40):
        a, b = pairs[rng.integers(len(pairs))]
        if rng.random() < 0.5:
            a, b = b, a
        if now[a] > 0:
            now[a] -= 1
            now[b] += 1
            log.append((rnd, a, b))
    moves = net_transfers(log)
    assert moves == sorted(moves)
    assert all(r >= 1 for r, _, _ in moves)
    passed = {(a, b) for _, a, b in log}
    assert {(a, b) for _, a, b in moves} <= passed
    assert not any((b, a) in {(x, y) for _, x, y in moves} for _, a, b in moves)
    assert replay(counts, moves) == replay(counts, log) == now
    assert len(moves) <= len(log)


# --------------------------------------------------------------------------
# route_to_neighbour and plan_transfers


@functools.cache
def t_junction(radius, resolution=0.05, origin=(-3.0, 2.0)):
    """The bundled T junction in a world frame that is not the identity, as
    the pipeline builds it: its MapGVG, cells and configuration space."""
    free = read_free("t_junction")
    occupancy = OccupancyMap(free=free, resolution=resolution, origin=origin, source="t_junction")
    map_gvg = build_map_gvg(occupancy, robot_radius=radius * resolution)
    clearance = ndi.distance_transform_edt(np.pad(free, 1))[1:-1, 1:-1]  # pixels, to the nearest blocked centre
    return map_gvg, free, clearance


def to_pixel(gvg, points):
    """Fractional (row, col) of world points, worked out from the frame by hand."""
    (x0, y0), r, height = gvg.origin, gvg.resolution, gvg.free.shape[0]
    cols = (points[:, 0] - x0) / r - 0.5
    rows = height - (points[:, 1] - y0) / r - 0.5
    return np.c_[rows, cols]


def samples(points_rc, step=0.25):
    """Points every ``step`` pixels (at most) along each segment of a polyline, its ends included."""
    out = [points_rc[:1]]
    for a, b in zip(points_rc[:-1], points_rc[1:]):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / step)))
        out.append(a + np.linspace(0, 1, n + 1)[1:, None] * (b - a))
    return np.concatenate(out)


def check_route(map_gvg, free, clearance, points, xy, dst):
    gvg, cells = map_gvg.gvg, map_gvg.cells
    np.testing.assert_array_equal(points[0], xy)
    rc = to_pixel(gvg, points)
    end = np.floor(rc[-1] + 0.5).astype(int)
    assert cells[end[0], end[1]] == dst
    pix = np.floor(samples(rc) + 0.5).astype(int)
    height, width = free.shape
    assert ((pix >= 0) & (pix < [height, width])).all()
    assert free[pix[:, 0], pix[:, 1]].all()
    # and where the robot fits: the points (pixel centres after the first) are
    # at least its radius from every blocked pixel
    radius = map_gvg.robot_radius / gvg.resolution
    inner = np.round(rc[1:]).astype(int)
    assert (clearance[inner[:, 0], inner[:, 1]] >= radius - 1e-9).all()


@pytest.mark.parametrize("radius", [0.0, 3.0], ids=["point", "radius-3px"])
def test_every_route_starts_at_the_robot_and_ends_in_its_neighbour(radius):
    map_gvg, free, clearance = t_junction(radius)
    gvg, cells = map_gvg.gvg, map_gvg.cells
    cspace = map_gvg.cspace
    rng = np.random.default_rng(7)
    n_routes = 0
    for a, b in cell_adjacency(gvg.graph).edges:
        for src, dst in ((a, b), (b, a)):
            rows, cols = np.nonzero((cells == src) & (clearance >= radius))
            for k in rng.choice(rows.size, 2, replace=False):
                dr, dc = rng.uniform(-0.45, 0.45, 2)  # anywhere in the pixel, not only its centre
                xy = np.array([gvg.origin[0] + (cols[k] + 0.5 + dc) * gvg.resolution,
                               gvg.origin[1] + (free.shape[0] - rows[k] - 0.5 - dr) * gvg.resolution])
                points = route_to_neighbour(gvg, cspace, cells, src, dst, xy)
                assert points.ndim == 2 and points.shape[1] == 2 and len(points) >= 2
                check_route(map_gvg, free, clearance, points, xy, dst)
                n_routes += 1
    assert n_routes == 2 * 2 * 12  # the T junction's 6 cells meet in 12 pairs


def test_route_to_a_cell_that_is_not_a_neighbour_is_refused():
    map_gvg, free, _ = t_junction(0.0)
    gvg = map_gvg.gvg
    edges = {d["id"]: {u, v} for u, v, d in gvg.graph.edges(data=True)}
    apart = [(i, j) for i in edges for j in edges if i < j and not edges[i] & edges[j]]
    assert apart  # edges 1 and 6 share no node
    src, dst = apart[0]
    rows, cols = np.nonzero(map_gvg.cells == src)
    xy = gvg.frame.centres(rows[:1], cols[:1])[0]
    with pytest.raises(ValueError, match=f"cells {src} and {dst} are not adjacent"):
        route_to_neighbour(gvg, map_gvg.cspace, map_gvg.cells, src, dst, xy)


def shared_nodes(gvg, a, b):
    ends = {d["id"]: {u, v} for u, v, d in gvg.graph.edges(data=True)}
    return sorted(ends[a] & ends[b])


@pytest.mark.parametrize("radius", [0.0, 3.0], ids=["point", "radius-3px"])
def test_plan_transfers_moves_the_nearest_robot_and_only_it(radius):
    map_gvg, free, clearance = t_junction(radius)
    gvg, cells = map_gvg.gvg, map_gvg.cells
    rng = np.random.default_rng(3)
    ids = list(range(1, gvg.n_edges + 1))
    robot_cell = np.array(ids + [1, 2, 2, 5])  # one robot per cell, and a few more
    positions = []
    for c in robot_cell:
        rows, cols = np.nonzero((cells == c) & (clearance >= radius + 1))
        k = rng.integers(rows.size)
        positions.append(gvg.frame.centres(rows[k:k + 1], cols[k:k + 1])[0] + rng.uniform(-0.02, 0.02, 2))
    positions = np.array(positions)
    adjacent = set(cell_adjacency(gvg.graph).edges)
    transfers = [(1, 1, 2), (1, 5, 6), (2, 2, 4), (2, 6, 3), (3, 4, 1)]
    assert all((min(a, b), max(a, b)) in adjacent for _, a, b in transfers)
    before = positions.copy(), robot_cell.copy()

    routes, after, after_cell = plan_transfers(gvg, map_gvg.cspace, cells, positions, robot_cell, transfers)

    np.testing.assert_array_equal(positions, before[0])  # the inputs are not modified
    np.testing.assert_array_equal(robot_cell, before[1])
    assert [(r.round, r.src, r.dst) for r in routes] == transfers
    # replayed here: each time, the robot of the source cell nearest a node
    # that the two cells' edges share
    where, cell_of = positions.copy(), robot_cell.copy()
    for route, (_, src, dst) in zip(routes, transfers):
        node_xy = np.array([gvg.graph.nodes[n]["xy"] for n in shared_nodes(gvg, src, dst)])
        members = np.flatnonzero(cell_of == src)
        dist = np.hypot(*(where[members, None, :] - node_xy[None, :, :]).transpose(2, 0, 1)).min(axis=1)
        assert route.robot == members[np.argmin(dist)]
        check_route(map_gvg, free, clearance, route.points, where[route.robot], dst)
        where[route.robot] = route.points[-1]
        cell_of[route.robot] = dst
    np.testing.assert_array_equal(after, where)
    np.testing.assert_array_equal(after_cell, cell_of)
    moved = {r.robot for r in routes}
    still = np.array([k for k in range(len(positions)) if k not in moved])
    assert still.size >= len(positions) - len(transfers)
    np.testing.assert_array_equal(after[still], positions[still])  # not transferred: not moved
    np.testing.assert_array_equal(after_cell[still], robot_cell[still])


def test_plan_transfers_refuses_a_pass_from_an_empty_cell():
    map_gvg, _, _ = t_junction(0.0)
    gvg, cells = map_gvg.gvg, map_gvg.cells
    rows, cols = np.nonzero(cells == 1)
    positions = gvg.frame.centres(rows[:1], cols[:1])
    with pytest.raises(ValueError, match="round 1: cell 2 has no robot to pass to cell 1"):
        plan_transfers(gvg, map_gvg.cspace, cells, positions, np.array([1]), [(1, 2, 1)])


def test_plan_transfers_with_no_transfer_moves_nobody():
    map_gvg, _, _ = t_junction(0.0)
    gvg, cells = map_gvg.gvg, map_gvg.cells
    rows, cols = np.nonzero(cells == 3)
    positions = gvg.frame.centres(rows[:2], cols[:2])
    routes, after, after_cell = plan_transfers(gvg, map_gvg.cspace, cells, positions, [3, 3], [])
    assert routes == []
    np.testing.assert_array_equal(after, positions)
    np.testing.assert_array_equal(after_cell, [3, 3])
