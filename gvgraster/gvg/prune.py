"""Editing the traced graph: pruning, the real-map criteria and four-way nodes.

The steps work on the nodes and :class:`~gvgraster.gvg.skeleton.Edge` records
of :func:`gvgraster.gvg.skeleton.trace`, in the order that
:func:`gvgraster.gvg.graph.build_graph` applies them:

* :func:`drop_narrow`: edges too narrow for the robot somewhere (cracks);
* :func:`prune_and_merge`: leaf edges that are thinning spurs (or, on real
  maps, too short or too narrow), tiny loops, and the nodes of degree 2 that
  their removal leaves, with narrow tips cut back first;
* :func:`largest_component`: the connected piece the robots can drive;
* :func:`split_fours`: the nodes where four obstacles meet, split in two.

Each takes and returns the list of edges and edits ``nodes`` in place.
Python loops over edges and nodes only.

Shapes: (H, W) the padded image; P pixels of one edge.
"""

import networkx as nx
import numpy as np

from gvgraster.gvg.skeleton import Edge

__all__ = ["SPUR_PIXELS", "TINY_LOOP_PIXELS", "drop_narrow", "largest_component", "pixel_length",
           "prune_and_merge", "split_fours"]

#: Leaf edges shorter than this many pixels are thinning artefacts and pruned.
SPUR_PIXELS = 3
#: Loops at a node shorter than this enclose no obstacle (EDT ties): pruned.
TINY_LOOP_PIXELS = 8


def pixel_length(line, width):
    """Length in pixels of a path of flat pixel indices in an image of ``width`` columns."""
    rows, cols = np.divmod(np.asarray(line), width)
    return float(np.hypot(np.diff(rows), np.diff(cols)).sum())


def drop_narrow(edges, nodes, sqdist, min_width):
    """Drop the edges that pass somewhere closer than ``min_width`` pixels to
    an obstacle (a crack no robot fits through); junctions left with one edge
    become ends. If every edge is that narrow, none is dropped.

    Returns
    -------
    edges : list of Edge
    narrow : list of (int, float)
        The narrowest pixel and the length (pixels) of each dropped edge.
    """
    narrow = [e for e in edges if e.path.size and sqdist.flat[e.path].min() < min_width ** 2]
    if len(narrow) == len(edges):
        return edges, []
    gone = {id(e) for e in narrow}
    kept = _merge_twos([e for e in edges if id(e) not in gone], nodes)
    return kept, [(e.path[np.argmin(sqdist.flat[e.path])], pixel_length(e.path, sqdist.shape[1]))
                  for e in narrow]


def prune_and_merge(edges, nodes, sqdist=None, min_leaf=0.0, min_width=0.0):
    """Drop short leaf edges, then merge edges through nodes left with degree 2.

    Leaf edges shorter than :data:`SPUR_PIXELS` are thinning spurs; with
    ``sqdist``, leaves shorter than ``min_leaf`` pixels or than the radius of
    the node circle they hang from, or of median clearance below
    ``min_width`` pixels, go too. Leaf edges are first cut back to where
    their clearance reaches ``min_width``. Loops at a node shorter than
    :data:`TINY_LOOP_PIXELS` go. Each round prunes the shortest spur at
    each node and merges before judging again; the last edge is never pruned.

    Returns
    -------
    edges : list of Edge
    pruned : list of (P,) int64
        The pruned edges' pixel lines, from the free end to the hub.
    trimmed : int
        How many tips were cut back.
    """

    def hub(e):
        return e.u if nodes[e.v][0] == "end" else e.v

    def prunable_leaf(e):
        if e.u == e.v or "end" not in (nodes[e.u][0], nodes[e.v][0]):
            return False
        limit = SPUR_PIXELS
        if sqdist is not None:
            limit = max(limit, min_leaf, np.sqrt(sqdist.flat[nodes[hub(e)][1]]))
            if min_width > 0:
                if e.median_clearance is None:
                    e.median_clearance = float(np.median(np.sqrt(sqdist.flat[e.path])))
                if e.median_clearance < min_width:
                    return True
        return e.path.size < limit

    pruned, trimmed = [], 0
    while True:
        if sqdist is not None and min_width > 0:
            trimmed += sum(_trim_narrow_tips(e, nodes, sqdist, min_width) for e in edges)
        spurs = [e for e in edges if not e.loop and (
            prunable_leaf(e) or (e.u == e.v and e.path.size < TINY_LOOP_PIXELS))]
        if len(spurs) >= len(edges):
            spurs = spurs[:len(edges) - 1]  # never prune the last edge
        if not spurs:
            break
        # the shortest spur at each node per round, so that a node's other
        # edges are merged (and judged again) before more of it is pruned
        best = {}
        for e in sorted(spurs, key=lambda e: (e.path.size, int(e.path.min()))):
            best.setdefault(hub(e) if e.u != e.v else e.u, e)
        gone = {id(e) for e in best.values()}
        edges = [e for e in edges if id(e) not in gone]
        for e in best.values():  # the pixel line from the free end to the hub
            line = np.r_[nodes[e.u][1], e.path, nodes[e.v][1]]
            pruned.append(line[::-1] if nodes[e.v][0] == "end" else line)
        edges = _merge_twos(edges, nodes)
    return _merge_twos(edges, nodes), pruned, trimmed


def _trim_narrow_tips(e, nodes, sqdist, min_width):
    """Cut a leaf edge back from its free end to its first pixel of clearance
    at least ``min_width`` (where a robot fits), in place: the end node moves
    there. An edge narrow all along is left whole (the median rule prunes it).
    Returns how many of its ends were cut back."""
    if e.loop or e.u == e.v:
        return 0
    cut = 0
    for k in (0, 1):
        w = e.end(k)
        if nodes[w][0] != "end":
            continue
        tip_first = e.path if k == 0 else e.path[::-1]  # the path from the tip inwards
        line = np.r_[nodes[w][1], tip_first]
        wide = np.flatnonzero(sqdist.flat[line] >= min_width ** 2)
        if not wide.size or wide[0] == 0 or wide[0] == line.size - 1:
            continue
        nodes[w] = ("end", line[wide[0]])
        rest = line[wide[0] + 1:]
        e.path = rest if k == 0 else rest[::-1]
        e.median_clearance = None  # the path changed
        cut += 1
    return cut


def _merge_twos(edges, nodes):
    """Tidy the nodes after edges were removed: drop the nodes left without
    an edge, make junctions left with one edge ends, and merge the two edges
    at every junction left with degree 2."""
    while True:
        degree = {}
        for e in edges:
            degree[e.u] = degree.get(e.u, 0) + 1
            degree[e.v] = degree.get(e.v, 0) + 1
        for w in [w for w in nodes if w not in degree]:
            del nodes[w]
        for w in [w for w, d in degree.items() if d == 1 and nodes[w][0] == "junction"]:
            nodes[w] = ("end", nodes[w][1])
        twos = [w for w, d in degree.items() if d == 2 and nodes[w][0] == "junction"]
        if not twos:
            return edges
        w = twos[0]
        incident = [e for e in edges if e.u == w or e.v == w]
        node_px = np.array([nodes[w][1]])
        if len(incident) == 1:  # a loop through w only: it becomes a loop without a node
            e = incident[0]
            nodes[w] = ("anchor", nodes[w][1])
            e.path = np.r_[node_px, e.path]
            e.loop = True
            e.median_clearance = None  # the path changed
            continue
        e1, e2 = incident
        p1 = e1.path if e1.v == w else e1.path[::-1]
        o1 = e1.u if e1.v == w else e1.v
        p2 = e2.path if e2.u == w else e2.path[::-1]
        o2 = e2.v if e2.u == w else e2.u
        edges = [e for e in edges if e is not e1 and e is not e2]
        edges.append(Edge(o1, o2, np.r_[p1, node_px, p2], False))
        del nodes[w]


def largest_component(edges, nodes, components=None):
    """Keep the connected part of the graph with the most pixels.

    With ``components`` ((H, W) int32 padded labels of several free
    components), the largest part in each component is kept. This is the
    roadmap that robots can drive. Detached parts are digitisation noise (a
    few pixels at an image corner or a jagged wall), ridges that break under
    "auto", or strict GVG pieces that no curve joins.
    """
    graph = nx.MultiGraph()
    graph.add_nodes_from({w for e in edges for w in (e.u, e.v)})
    for k, e in enumerate(edges):
        graph.add_edge(e.u, e.v, key=k, size=e.path.size, region=0 if components is None
                       else int(components.flat[e.path[0]]))
    parts = list(nx.connected_components(graph))
    if len(parts) <= 1:
        return edges
    best = {}
    for p in parts:
        part_edges = list(graph.subgraph(p).edges(data=True))
        size = sum(d["size"] for _, _, d in part_edges)
        region = part_edges[0][2]["region"] if part_edges else 0
        if region not in best or size > best[region][0]:
            best[region] = (size, p)
    keep = set().union(*(p for _, p in best.values()))
    for w in [w for w in nodes if w not in keep]:
        del nodes[w]
    return [e for e in edges if e.u in keep]


def split_fours(edges, nodes, pairs, near_p, feature_flat, radius=3):
    """Split each node where four obstacles meet into the two nodes of
    degree 3 that the raster could not separate (two Voronoi vertices closer
    than about two pixels), joined by a short edge.

    Around such a node the incident edges separate A|B, B|C, C|D and D|A.
    The short edge separates either A|C (the node splits into {A|B, B|C} and
    {C|D, D|A}) or B|D; the pair whose regions touch more often around the
    node (4-adjacent pixels with those two nearest obstacles) wins.

    Parameters
    ----------
    edges : list of Edge
    nodes : dict
    pairs : list of (int, int)
        The obstacle pair that each edge separates, in the order of ``edges``.
    near_p : (H, W) int32
        Nearest obstacle of every free pixel, -1 on blocked pixels.
    feature_flat : (H, W) int32
        Flat index of the nearest blocked pixel.
    radius : int, optional
        Half the side of the window looked at around a node, in pixels.
    """
    pair_of = {id(e): p for e, p in zip(edges, pairs)}
    ends_at = {w: ([], []) for w in nodes}  # a split only moves ends to the new node
    for e in edges:
        ends_at[e.u][0].append((e, 0))
        ends_at[e.v][1].append((e, 1))
    for w in [w for w, (kind, _) in list(nodes.items()) if kind == "junction"]:
        ends = ends_at[w][0] + ends_at[w][1]
        if len(ends) != 4 or any(e.u == e.v for e, _ in ends):
            continue
        ps = [pair_of[id(e)] for e, _ in ends]
        obstacles = sorted({o for p in ps for o in p})
        if len(obstacles) != 4 or len(set(ps)) != 4 or any(a == b for a, b in ps):
            continue
        count = {o: sum(o in p for p in ps) for o in obstacles}
        if any(c != 2 for c in count.values()):
            continue
        # the obstacles that do not share an incident edge with each other
        opposite = [(a, b) for i, a in enumerate(obstacles) for b in obstacles[i + 1:] if (a, b) not in ps]
        if len(opposite) != 2:
            continue
        inner = _inner_pair(opposite, near_p, feature_flat, nodes[w][1], radius)
        if inner is None:
            continue
        side = [o for o in obstacles if o not in inner][0]  # edges touching it go to the new node
        moved = [(e, k) for (e, k), p in zip(ends, ps) if side in p]
        # the new node stands on the first pixel of one moved edge, next to the cluster
        e0, k0 = moved[0]
        anchor_px = int(e0.path[0] if k0 == 0 else e0.path[-1])
        w2 = max(nodes) + 1
        nodes[w2] = ("junction", anchor_px)
        for e, k in moved:
            e.set_end(k, w2)
        edges.append(Edge(w, w2, np.array([nodes[w][1]]), False))
    return edges


def _inner_pair(opposite, near_p, feature_flat, node_px, radius):
    """Of two pairs of opposite obstacles around a node, the one the short
    edge separates: the pair whose regions touch more often in the window
    around the node, or, touching nowhere, the Delaunay diagonal of the four
    closest points. None if that cannot be told."""
    width = near_p.shape[1]
    r0, c0 = divmod(int(node_px), width)
    win = near_p[r0 - radius:r0 + radius + 1, c0 - radius:c0 + radius + 1]
    touch = {}
    for a, b in ((win[:, :-1], win[:, 1:]), (win[:-1, :], win[1:, :])):
        ok = (a >= 0) & (b >= 0) & (a != b)
        for lo, hi in zip(np.minimum(a, b)[ok].tolist(), np.maximum(a, b)[ok].tolist()):
            touch[(lo, hi)] = touch.get((lo, hi), 0) + 1
    scores = [touch.get(p, 0) for p in opposite]
    if scores[0] != scores[1]:
        return opposite[int(np.argmax(scores))]
    return _delaunay_diagonal(opposite, feature_flat, near_p.ravel(), node_px, width, radius)


def _delaunay_diagonal(opposite, feature_flat, near, node_px, width, radius):
    """Of two pairs of opposite obstacles around a node, the pair whose
    closest points (the nearest feature pixel of each) form the Delaunay
    diagonal of the four: the Voronoi edge between the two vertices
    separates exactly that pair."""
    r0, c0 = divmod(int(node_px), width)
    idx = np.array([(r0 + dr) * width + c0 + dc for dr in range(-radius, radius + 1)
                    for dc in range(-radius, radius + 1)])
    idx = idx[(idx >= 0) & (idx < near.size)]
    ids, feats = near[idx], feature_flat.ravel()[idx]
    point = {}
    for o in {o for p in opposite for o in p}:
        f = feats[ids == o]
        if not f.size:
            return None
        fr, fc = np.divmod(f, width)
        k = np.argmin((fr - r0) ** 2 + (fc - c0) ** 2)
        point[o] = np.array([fr[k], fc[k]], float)
    (a, c), (b, d) = opposite
    pa, pb, pc, pd = point[a], point[b], point[c], point[d]
    # order a, b, c, d around the node, then the in-circle test of d against a, b, c
    centre = (pa + pb + pc + pd) / 4
    order = sorted([a, b, c, d], key=lambda o: np.arctan2(*(point[o] - centre)))
    if {order[0], order[2]} != {a, c}:
        return None  # the pairs do not alternate around the node
    m = np.array([[*(point[o] - point[order[3]]), ((point[o] - point[order[3]]) ** 2).sum()]
                  for o in order[:3]])
    incircle = np.linalg.det(m)  # > 0: order[3] inside the circle of the first three (ccw)
    if abs(incircle) < 1e-9:
        return None
    u, v = point[order[1]] - point[order[0]], point[order[2]] - point[order[0]]
    ccw = u[0] * v[1] - u[1] * v[0] > 0
    inside = (incircle > 0) == ccw
    # inside: the diagonal order[1]-order[3] is Delaunay, else order[0]-order[2]
    pair = tuple(sorted((order[1], order[3]) if inside else (order[0], order[2])))
    return pair if pair in opposite else None
