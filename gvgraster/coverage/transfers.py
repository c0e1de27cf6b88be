"""The transfers stage: robots passed between cells drive along the GVG.

Algorithm 2 (and the ideal method) only say that cell i passes a robot to its
neighbour h. Here a real robot makes that move: the robot of cell i nearest
the node that i's edge shares with h's edge drives onto its own edge (through
its cell where it can), along it to the shared node, and into h's edge,
stopping inside h's cell. A robot has a body (:mod:`gvgraster.coverage.cspace`): the
route keeps to drivable pixels, going round the stretches of the GVG where
the robot does not fit (a narrow spot, a speck that cleaning removed) by
shortest drivable paths, and every step between its pixels is one of the
drivable grid's (no corner cut).

Shapes: K robots; P points of a route.
"""

import functools
from collections import defaultdict

import networkx as nx
import numpy as np

__all__ = ["Route", "net_transfers", "plan_transfers", "route_to_neighbour"]


class Route:
    """One robot's drive from cell ``src`` to cell ``dst`` in ``round``.

    Attributes
    ----------
    round : int
    robot : int
    src, dst : int
        Cell ids (1..E).
    points : (P, 2) float
        World polyline from the robot's position to its arrival point.
    """

    __slots__ = ("round", "robot", "src", "dst", "points")

    def __init__(self, round, robot, src, dst, points):
        self.round, self.robot, self.src, self.dst, self.points = round, robot, src, dst, points


def _onto_edge(gvg, cspace, in_cells, cells, cell, xy, path):
    """Pixels from the robot at ``xy`` to the nearest drivable pixel of its
    edge in its cell (its edge ``path`` (P, 2)), through its cell's drivable
    pixels where they join, and that pixel's index in ``path``."""
    (r0,), (c0,), _ = gvg.frame.pixel_of(xy)
    drivable = cspace.drivable
    mine = np.flatnonzero(drivable[path[:, 0], path[:, 1]] & (cells[path[:, 0], path[:, 1]] == cell))
    mine = mine if mine.size else np.arange(len(path))  # none: the nearest pixel, which _connect goes round
    k = int(mine[np.argmin((path[mine, 0] - r0) ** 2 + (path[mine, 1] - c0) ** 2)])
    target = path[k]
    n = int(max(abs(target[0] - r0), abs(target[1] - c0))) + 1
    line = np.rint(np.linspace([r0, c0], target, n + 1)).astype(int)
    if (cells[line[:, 0], line[:, 1]] == cell).all() and drivable[line[:, 0], line[:, 1]].all():
        return line, k
    # the straight line leaves the cell's drivable pixels: the shortest path
    # through them, or _connect's through all drivable pixels
    inside = cspace.path((r0, c0), target, grid=in_cells()) if drivable[tuple(target)] else None
    return (np.array([[r0, c0], target]) if inside is None else inside), k


def _connect(cspace, pixels):
    """A pixel route made drivable: its pixels where a robot does not fit
    are dropped (a narrow spot, a removed speck under the GVG), and each
    step that is not a step of the drivable grid (a gap, or a diagonal that
    cuts a corner) is bridged by the shortest path of drivable pixels."""
    drivable = cspace.drivable
    pixels = pixels[drivable[pixels[:, 0], pixels[:, 1]]]
    pixels = pixels[np.r_[True, (np.diff(pixels, axis=0) != 0).any(axis=1)]]
    step = np.diff(pixels, axis=0)
    a = pixels[:-1]
    far = np.abs(step).max(axis=1) > 1
    beside = drivable[a[:, 0] + step[:, 0], a[:, 1]] & drivable[a[:, 0], a[:, 1] + step[:, 1]]
    cut = ~far & (step != 0).all(axis=1) & ~beside
    gaps = np.flatnonzero(far | cut)
    if not gaps.size:
        return pixels
    parts, last = [], 0
    for g in gaps:
        parts += [pixels[last:g], _bridge(cspace, pixels[g], pixels[g + 1])[:-1]]
        last = g + 1
    parts.append(pixels[last:])
    return np.concatenate(parts)


def _bridge(cspace, a, b):
    """The shortest drivable path from pixel a to pixel b, which a drivable
    component joins."""
    path = cspace.path(a, b)
    if path is None:
        raise RuntimeError(f"no drivable path joins pixels {tuple(a)} and {tuple(b)} of one component")
    return path


def _toward(path, k, at_start):
    """Pixels of an edge path from index k to the end at its start (or its end)."""
    return path[k::-1] if at_start else path[k:]


def _edges_of(gvg, group, cell):
    """(u, v, attributes) of the GVG edges that make up a (merged) cell."""
    return [(u, v, d) for u, v, d in gvg.graph.edges(data=True)
            if (d["id"] if group is None else group[d["id"]]) == cell]


def _shared(gvg, group, src, dst):
    """(node, edge of src, edge of dst) for every node where the cells meet,
    by edge of src, then edge of dst, then node."""
    theirs = _edges_of(gvg, group, dst)
    at = defaultdict(set)  # node: the edges of dst that end there
    for j, (u2, v2, _) in enumerate(theirs):
        at[u2].add(j)
        at[v2].add(j)
    out = []
    for u1, v1, e1 in _edges_of(gvg, group, src):
        for j in sorted(at[u1] | at[v1]):
            u2, v2, e2 = theirs[j]
            for node in sorted({u1, v1} & {u2, v2}):
                out.append((node, (u1, v1, e1), (u2, v2, e2)))
    return out


def route_to_neighbour(gvg, cspace, cells, src, dst, xy, *, group=None, in_cells=None):
    """World route of a robot at ``xy`` in cell ``src`` into the adjacent cell ``dst``.

    Parameters
    ----------
    gvg : gvgraster.gvg.extract.GVG
    cspace : gvgraster.coverage.cspace.CSpace
        Where the robot fits; ``xy`` is on a drivable pixel, and so is some
        pixel of ``dst``.
    cells : (H, W) int32
        Cell labels (merged cells, when ``group`` is given).
    src, dst : int
        Cell ids; some edge of one must share a node with some edge of the other.
    xy : (2,) float
        The robot's world position, in cell ``src``.
    group : (E + 1,) int, optional
        The merged cell of every GVG edge id (:func:`gvgraster.merge.merge_cells`).
    in_cells : callable, optional
        Gives ``cspace.split(cells)``, made when first needed.

    Returns
    -------
    (P, 2) float
        From ``xy`` onto the edge of ``src`` at the shared node nearest the
        robot, along it to that node, and into the edge of ``dst`` there up
        to the node circle's radius (or half the edge), on drivable pixels;
        every piece between two points is a step of the drivable grid, and
        the last point is in ``dst``.
    """
    meets = _shared(gvg, group, src, dst)
    if not meets:
        raise ValueError(f"cells {src} and {dst} are not adjacent")
    node, (u1, v1, e1), (u2, v2, e2) = min(
        meets, key=lambda m: np.hypot(*(np.asarray(gvg.graph.nodes[m[0]]["xy"]) - xy)))
    in_cells = functools.cache(lambda: cspace.split(cells)) if in_cells is None else in_cells
    lead, k = _onto_edge(gvg, cspace, in_cells, cells, src, xy, e1["pixels"])
    path1 = e1["pixels"]
    options = ([True] if node == u1 else []) + ([False] if node == v1 else [])
    along = min((_toward(path1, k, at_start) for at_start in options), key=len)
    node_rc = np.array([gvg.graph.nodes[node]["pixel"]])
    path2 = e2["pixels"] if node == u2 else e2["pixels"][::-1]
    reach = min(gvg.graph.nodes[node]["radius"], e2["length"] / 2) / gvg.resolution
    steps = np.r_[0.0, np.cumsum(np.hypot(*np.diff(path2, axis=0).T))]
    into = path2[: max(1, int(np.searchsorted(steps, reach)) + 1)]
    pixels = _connect(cspace, np.concatenate([lead, along, node_rc, into]))
    if cells[tuple(pixels[-1])] != dst:  # no drivable pixel of dst on the way: on to the one nearest the node
        rows, cols = np.nonzero((cells == dst) & cspace.drivable)
        at = int(np.argmin((rows - node_rc[0, 0]) ** 2 + (cols - node_rc[0, 1]) ** 2))
        pixels = np.concatenate([pixels, _bridge(cspace, pixels[-1], (rows[at], cols[at]))[1:]])
    points = gvg.frame.centres(*pixels.T)
    points[0] = xy
    return points


def net_transfers(transfers):
    """The moves that realise the net effect of a log of passes.

    Algorithm 2 keeps passing robots back and forth between neighbours (the
    paper's vibrating K_i). Driving every pass would send robots to and fro
    for nothing, so only the net flow of robots over each pair of adjacent
    cells is driven: cycles of the flow are cancelled, and the rest is
    driven in topological order of the cells, so that a cell has received
    its robots before it passes them on (every cell then holds a robot for
    each pass it makes). Each move's round is its depth in that order.

    Parameters
    ----------
    transfers : sequence of (round, src, dst)

    Returns
    -------
    list of (round, src, dst)
        Same net effect on the counts; round numbers start at 1.
    """
    flow = nx.DiGraph()
    for _, a, b in transfers:
        if flow.has_edge(b, a):
            flow[b][a]["n"] -= 1
            if flow[b][a]["n"] == 0:
                flow.remove_edge(b, a)
        elif flow.has_edge(a, b):
            flow[a][b]["n"] += 1
        else:
            flow.add_edge(a, b, n=1)
    while True:
        try:
            cycle = nx.find_cycle(flow)
        except nx.NetworkXNoCycle:
            break
        least = min(flow[a][b]["n"] for a, b in cycle)
        for a, b in cycle:
            flow[a][b]["n"] -= least
            if flow[a][b]["n"] == 0:
                flow.remove_edge(a, b)
    depth = {}
    moves = []
    for cell in nx.lexicographical_topological_sort(flow):
        depth[cell] = 1 + max((depth[p] for p in flow.predecessors(cell)), default=0)
        for nxt in sorted(flow.successors(cell)):
            moves += [(depth[cell], cell, nxt)] * flow[cell][nxt]["n"]
    return sorted(moves)


def plan_transfers(gvg, cspace, cells, positions, robot_cell, transfers, *, group=None, keep=None):
    """Turn the cell-level transfers of a balancing run into robot routes.

    Parameters
    ----------
    gvg : gvgraster.gvg.extract.GVG
    cspace : gvgraster.coverage.cspace.CSpace
        Where the robots fit; they stand on drivable pixels.
    cells : (H, W) int32
    positions : (K, 2) float
        World positions of the robots before balancing.
    robot_cell : (K,) int
        Cell id of every robot before balancing.
    transfers : sequence of (round, src, dst)
        Cell ids, in round order, as Algorithm 2 passed them.
    group : (E + 1,) int, optional
        The merged cell of every GVG edge id, if cells were merged.
    keep : dict, optional
        Where ``cspace.split(cells)``, made only if a robot's way onto its
        edge needs it, is kept (as ``"in_cells"``) for later calls with the
        same ``cells``, and taken from if an earlier call kept it there.

    Returns
    -------
    routes : list of Route
    positions : (K, 2) float
        The positions after every transfer.
    robot_cell : (K,) int
        The cells after every transfer.

    Notes
    -----
    The robot that leaves cell i for h is the one of cell i nearest the node
    that their edges share: the cheapest to move. A Python loop over
    transfers; each route costs O(P) plus, rarely, path searches that stop
    at their ends.
    """
    positions = np.array(positions, float)
    robot_cell = np.array(robot_cell, int)
    kept = {} if keep is None else keep

    def in_cells():  # made if a robot's way onto its edge needs it
        if "in_cells" not in kept:
            kept["in_cells"] = cspace.split(cells)
        return kept["in_cells"]

    routes = []
    for rnd, src, dst in transfers:
        nodes = sorted({m[0] for m in _shared(gvg, group, src, dst)})
        node_xy = np.array([gvg.graph.nodes[n]["xy"] for n in nodes])
        members = np.flatnonzero(robot_cell == src)
        if members.size == 0:
            raise ValueError(f"round {rnd}: cell {src} has no robot to pass to cell {dst}")
        d = np.hypot(positions[members, None, 0] - node_xy[None, :, 0],
                     positions[members, None, 1] - node_xy[None, :, 1]).min(axis=1)
        robot = int(members[np.argmin(d)])
        points = route_to_neighbour(gvg, cspace, cells, src, dst, positions[robot], group=group, in_cells=in_cells)
        routes.append(Route(rnd, robot, src, dst, points))
        positions[robot] = points[-1]
        robot_cell[robot] = dst
    return routes, positions, robot_cell
