"""The transfers stage: robots passed between cells drive along the GVG.

Algorithm 2 (and the ideal method) only say that cell i passes a robot to its
neighbour h. Here a real robot makes that move: the robot of cell i nearest
the node that i's edge shares with h's edge drives onto its own edge, along
it to the shared node, and into h's edge, stopping inside h's cell. Every
point of the route is on a free pixel of cell i or h, or on a GVG pixel.

Shapes: K robots; P points of a route.
"""

from collections import defaultdict

import networkx as nx
import numpy as np

from gvgraster.paths import free_path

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


def _onto_edge(gvg, cells, cell, xy, path):
    """Pixels from the robot at ``xy`` to the nearest pixel of its edge, through its cell."""
    (r0,), (c0,), _ = gvg.frame.pixel_of(xy)
    k = int(np.argmin((path[:, 0] - r0) ** 2 + (path[:, 1] - c0) ** 2))
    target = path[k]
    n = int(max(abs(target[0] - r0), abs(target[1] - c0))) + 1
    line = np.rint(np.linspace([r0, c0], target, n + 1)).astype(int)
    if (cells[line[:, 0], line[:, 1]] == cell).all():
        return line, k
    # the straight line leaves the cell: the shortest path through the cell,
    # or through the free space if the cell is in pieces
    try:
        return free_path(lambda box: cells[box] == cell, np.array([r0, c0]), target, cells.shape,
                         bounds=_cell_box(cells, cell)), k
    except ValueError:
        return free_path(lambda box: gvg.free[box], np.array([r0, c0]), target, cells.shape), k


def _cell_box(cells, cell):
    """The bounding box (rows, cols) of the pixels of ``cell``."""
    inside = cells == cell
    rows, cols = np.flatnonzero(inside.any(axis=1)), np.flatnonzero(inside.any(axis=0))
    return slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1)


def _connect(cells, pixels):
    """Make a pixel route 8-connected through the cells: its pixels outside
    them (a removed speck under the GVG) are dropped, and each gap
    (also from a node pixel to an edge's first pixel across the junction) is
    bridged by the shortest path through the cells. Driving between
    8-neighbours then never crosses a blocked pixel."""
    pixels = pixels[cells[pixels[:, 0], pixels[:, 1]] > 0]
    gaps = np.flatnonzero(np.abs(np.diff(pixels, axis=0)).max(axis=1) > 1)
    if not gaps.size:
        return pixels
    parts, last = [], 0
    for g in gaps:
        a, b = pixels[g], pixels[g + 1]
        parts += [pixels[last:g], free_path(lambda box: cells[box] > 0, a, b, cells.shape)[:-1]]
        last = g + 1
    parts.append(pixels[last:])
    return np.concatenate(parts)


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


def route_to_neighbour(gvg, cells, src, dst, xy, *, group=None):
    """World route of a robot at ``xy`` in cell ``src`` into the adjacent cell ``dst``.

    Parameters
    ----------
    gvg : gvgraster.gvg.GVG
    cells : (H, W) int32
        Cell labels (merged cells, when ``group`` is given).
    src, dst : int
        Cell ids; some edge of one must share a node with some edge of the other.
    xy : (2,) float
        The robot's world position, in cell ``src``.
    group : (E + 1,) int, optional
        The merged cell of every GVG edge id (:func:`gvgraster.cells.merge_cells`).

    Returns
    -------
    (P, 2) float
        From ``xy`` onto the edge of ``src`` at the shared node nearest the
        robot, along it to that node, and into the edge of ``dst`` there up
        to the node circle's radius (or half the edge).
    """
    meets = _shared(gvg, group, src, dst)
    if not meets:
        raise ValueError(f"cells {src} and {dst} are not adjacent")
    node, (u1, v1, e1), (u2, v2, e2) = min(
        meets, key=lambda m: np.hypot(*(np.asarray(gvg.graph.nodes[m[0]]["xy"]) - xy)))
    lead, k = _onto_edge(gvg, cells, src, xy, e1["pixels"])
    path1 = e1["pixels"]
    options = ([True] if node == u1 else []) + ([False] if node == v1 else [])
    along = min((_toward(path1, k, at_start) for at_start in options), key=len)
    node_rc = np.array([gvg.graph.nodes[node]["pixel"]])
    path2 = e2["pixels"] if node == u2 else e2["pixels"][::-1]
    reach = min(gvg.graph.nodes[node]["radius"], e2["length"] / 2) / gvg.resolution
    steps = np.r_[0.0, np.cumsum(np.hypot(*np.diff(path2, axis=0).T))]
    into = path2[: max(1, int(np.searchsorted(steps, reach)) + 1)]
    pixels = np.concatenate([lead, along, node_rc, into])
    keep = np.r_[True, (np.diff(pixels, axis=0) != 0).any(axis=1)]
    points = gvg.frame.centres(*_connect(cells, pixels[keep]).T)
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


def plan_transfers(gvg, cells, positions, robot_cell, transfers, *, group=None):
    """Turn the cell-level transfers of a balancing run into robot routes.

    Parameters
    ----------
    gvg : gvgraster.gvg.GVG
    cells : (H, W) int32
    positions : (K, 2) float
        World positions of the robots before balancing.
    robot_cell : (K,) int
        Cell id of every robot before balancing.
    transfers : sequence of (round, src, dst)
        Cell ids, in round order, as Algorithm 2 passed them.
    group : (E + 1,) int, optional
        The merged cell of every GVG edge id, if cells were merged.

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
    transfers; each route costs O(P) plus, rarely, a path search in the
    robot's cell.
    """
    positions = np.array(positions, float)
    robot_cell = np.array(robot_cell, int)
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
        points = route_to_neighbour(gvg, cells, src, dst, positions[robot], group=group)
        routes.append(Route(rnd, robot, src, dst, points))
        positions[robot] = points[-1]
        robot_cell[robot] = dst
    return routes, positions, robot_cell
