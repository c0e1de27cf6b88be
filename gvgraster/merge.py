"""Merging the GVG cells: light cells join their neighbours until every
cell's ideal share of the robots is at least one (ours; DESIGN.md, "more cells
than robots"), and the curve of a merged cell.

The cells are the GVG edges' (:func:`gvgraster.gvg.cells.gvg_cells`), their
adjacency :func:`gvgraster.gvg.cells.cell_adjacency`; a merging is ``group``
(E + 1,), the merged cell 1..G of every cell id (0 for none).
"""

import heapq

import networkx as nx
import numpy as np

from gvgraster.exceptions import BalanceError, Param

__all__ = ["merge_cells", "merge_components", "merged_graph", "group_curve"]


def merge_cells(adjacency, masses, robots, *, moments=None, standable=None):
    """Merge adjacent cells until every cell's ideal share of the robots is
    at least one, and every cell has a pixel a robot can stand on.

    A cell's share is ``K*_i = robots m_i / M`` (``M`` the total mass). While
    some cell has ``K*_i < 1``, the lightest such cell joins the neighbour
    with which the merge least increases the polar moment of area about the
    cells' centroids (Ward's criterion): ``A_i A_j / (A_i + A_j) |c_i - c_j|^2``
    with ``A`` the areas and ``c`` the centroids. It prefers small, near
    partners, so that merged cells grow as compact blobs rather than as long
    chains along the GVG or one cell swallowing the rest. Without
    ``moments``, the lightest neighbour. Merging stops as soon as
    every cell can hold a robot: heavy cells are left as they are, and keep
    several robots. Then every cell has ``K*_i >= 1``, so there are at most
    ``robots`` cells. A cell where no robot can stand (``standable``) joins
    a neighbour first, whatever its mass.

    Parameters
    ----------
    adjacency : networkx.Graph
        Cell adjacency on the ids 1..E.
    masses : (E,) float
        Mass of cell id k at index k - 1.
    robots : int
        K.
    moments : (E, 3) float, optional
        Area moments of the cells (:func:`cell_moments`).
    standable : (E,) bool, optional
        Whether a robot can stand in cell id k (index k - 1): it has a
        drivable pixel (:mod:`gvgraster.coverage.cspace`). Default: every cell.

    Returns
    -------
    group : (E + 1,) int32
        ``group[k]`` is the merged cell of cell k (1..G, in order of their
        lowest cell id); ``group[0] == 0``.

    Notes
    -----
    O(E log E) heap operations plus the neighbours scanned at each merge.
    A cell without neighbours is left alone, whatever its share.
    """
    n = len(masses)
    total = float(np.sum(masses))
    need = total / robots if total > 0 else np.inf  # the mass of one robot's share
    parent = list(range(n + 1))

    def find(k):
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    mass = {k: float(masses[k - 1]) for k in range(1, n + 1)}
    held = {k: True if standable is None else bool(standable[k - 1]) for k in range(1, n + 1)}
    mom = None if moments is None else {k: np.asarray(moments[k - 1], float) for k in range(1, n + 1)}
    links = {k: set(adjacency[k]) for k in range(1, n + 1)}

    def ward(a, b):
        area = a[0] + b[0]
        if a[0] <= 0 or b[0] <= 0:
            return 0.0
        d = a[1:3] / a[0] - b[1:3] / b[0]
        return a[0] * b[0] / area * float(d @ d)

    def partner(k):
        if mom is None:
            return min(links[k], key=lambda c: (mass[c], c))
        return min(links[k], key=lambda c: (ward(mom[k], mom[c]), mass[c], c))

    heap = [(held[k], mass[k], k) for k in range(1, n + 1)]  # the cells no robot can stand in first
    heapq.heapify(heap)
    while heap:
        h, m, k = heapq.heappop(heap)
        if k not in mass or m != mass[k] or h != held[k]:
            continue  # merged away, or grown since it was pushed
        if h and m >= need * (1.0 - 1e-12):
            break  # the lightest cell can hold a robot: so can every cell
        if not links[k]:
            continue  # nothing to join
        j = partner(k)
        parent[k] = j
        mass[j] += mass.pop(k)
        held[j] = held[j] or held.pop(k)
        if mom is not None:
            mom[j] = mom[j] + mom.pop(k)
        links[j] = (links[j] | links.pop(k)) - {j, k}
        for c in links[j]:
            links[c] = (links[c] - {k}) | {j}
        heapq.heappush(heap, (held[j], mass[j], j))
    roots = [find(k) for k in range(1, n + 1)]
    first = {}
    for k, r in enumerate(roots, start=1):
        first.setdefault(r, len(first) + 1)
    return np.array([0] + [first[r] for r in roots], np.int32)


def merge_components(adjacency, masses, component_of, robots, *, moments=None, merge=True, standable=None,
                     radius=None):
    """Merge the cells of every free component on its own
    (:func:`merge_cells`), numbering the merged cells one component after
    the other.

    Parameters
    ----------
    adjacency : networkx.Graph
        Cell adjacency on the ids 1..E.
    masses : (E,) float
    component_of : (E + 1,) int
        The free component of every cell id (index 0 unused).
    robots : dict of int to int
        The robots of every component that is covered, in order; the cells
        of the others get group 0.
    moments : (E, 3) float, optional
        See :func:`merge_cells`.
    merge : bool
        Without merging, every cell is kept and needs a robot.
    standable : (E,) bool, optional
        See :func:`merge_cells`.
    radius : float, optional
        The robots' radius, named in the error where a cell has no room.

    Returns
    -------
    group : (E + 1,) int32
        The merged cell (1..G) of every cell id, 0 for the uncovered.
    parts : list of (n,) int
        The cell ids of every covered component.

    Raises
    ------
    BalanceError
        Without ``merge``, if a component has fewer robots than cells, or a
        cell where no robot can stand.
    """
    n_edges = len(masses)
    group = np.zeros(n_edges + 1, np.int32)
    parts = []
    for component, k in robots.items():
        ids = np.flatnonzero(np.asarray(component_of) == component)
        ids = ids[ids > 0]
        if merge:
            sub = nx.relabel_nodes(adjacency.subgraph(ids.tolist()), {c: i + 1 for i, c in enumerate(ids)})
            local = merge_cells(sub, np.asarray(masses)[ids - 1], k,
                                moments=None if moments is None else moments[ids - 1],
                                standable=None if standable is None else np.asarray(standable)[ids - 1])[1:]
        elif k < ids.size:
            raise BalanceError(f"{k} robots for {ids.size} cells: every cell needs a robot; use ",
                               Param("robots", n_edges), " or more, or ", Param("merge", True))
        elif standable is not None and not np.asarray(standable)[ids - 1].all():
            bad = int(ids[np.flatnonzero(~np.asarray(standable)[ids - 1])[0]])
            raise BalanceError(f"cell {bad} has no pixel where a robot fits (clearance >= the robot's radius), "
                               "yet every cell needs a robot; use ", Param("merge", True), ", or a smaller radius "
                               "than ", Param("robot_radius", f"{radius:g}"))
        else:
            local = np.arange(1, ids.size + 1)
        group[ids] = group.max() + local
        parts.append(ids)
    return group, parts


def merged_graph(adjacency, group):
    """The adjacency of the merged cells, on the nodes 0..G-1 (merged cell
    g is node g - 1).

    Parameters
    ----------
    adjacency : networkx.Graph
        Cell adjacency on the ids 1..E.
    group : (E + 1,) int
        The merged cell of every cell id (:func:`merge_components`).
    """
    graph = nx.Graph()
    graph.add_nodes_from(range(int(np.max(group))))
    graph.add_edges_from((group[a] - 1, group[b] - 1) for a, b in adjacency.edges
                         if group[a] != group[b] and group[a] and group[b])
    return graph


def group_curve(graph, edge_ids):
    """A path through the GVG edges of a merged cell, as one polyline.

    The path is the longest one found by a double sweep (farthest node from
    any node, then farthest from that) over the cell's edges weighted by
    length; a cell of one edge is that edge. Pixels of the cell's other
    edges project onto this curve like any other pixel of the cell.

    Returns
    -------
    points : (P, 2) float
        World polyline.
    closed : bool
        True for a single loop edge without a node.
    """
    edges = [(u, v, d) for u, v, d in graph.edges(data=True) if d["id"] in edge_ids]
    if len(edges) == 1:
        return edges[0][2]["points"], bool(edges[0][2]["loop"])
    sub = nx.Graph()
    for u, v, d in edges:
        if u != v and (not sub.has_edge(u, v) or d["length"] < sub[u][v]["length"]):
            sub.add_edge(u, v, length=d["length"], data=d)
    if sub.number_of_edges() == 0:  # loops only: the longest one
        d = max((d for _, _, d in edges), key=lambda d: d["length"])
        return d["points"], False
    start = min(sub.nodes)
    far = nx.single_source_dijkstra_path_length(sub, start, weight="length")
    a = max(far, key=lambda k: (far[k], -k))
    dist, paths = nx.single_source_dijkstra(sub, a, weight="length")
    b = max(dist, key=lambda k: (dist[k], -k))
    nodes = paths[b]
    parts = []
    for u, v in zip(nodes[:-1], nodes[1:]):
        d = sub[u][v]["data"]
        pts = d["points"]
        first_is_u = np.allclose(pts[0], graph.nodes[u]["xy"])
        parts.append(pts if first_is_u else pts[::-1])
    points = np.concatenate([parts[0]] + [p[1:] for p in parts[1:]])
    return points, False
