"""The GVG for other programs: a Nav2 route graph and a GraphML graph.

:func:`route_graph` gives the content of ``route_graph.geojson``, the
GeoJSON graph file that the Nav2 route server (nav2_route's GeoJSON graph
loader) reads. Nav2 drives a route edge along the straight chord between
its two nodes, so every GVG edge, a curve, is written as a chain of links
cut at vertices of its polyline (``"waypoint"`` nodes), as few as keep
every chord in the C-space where the curve itself is; a node off the
C-space moves onto it, and a stretch that no robot can drive is left out
(a gap, listed in the file). :func:`graphml_graph`
gives the GVG itself with plain attributes only, which
:func:`networkx.write_graphml` writes as ``gvg.graphml`` for networkx,
Gephi or yEd. :func:`edge_clearance` is the clearance both carry.

Shapes: (H, W) the image; V nodes (anchors included); E edges; P points
of one edge; M chords.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import cv2
import networkx as nx
import numpy as np

from gvgraster._raster import segments_clear
from gvgraster.exceptions import NoGVGError
from gvgraster.gvg.serialise import point_list

if TYPE_CHECKING:
    from collections.abc import Callable

    from gvgraster.gvg.extract import GVG

__all__ = ["edge_clearance", "route_graph", "graphml_graph"]

# How much shorter (pixels) than the distance to the nearest pixel off the
# C-space a chord is walked in one step: room for the float32 distances.
_MARGIN = 1e-3
# Where a chord is read before it is walked (fractions of its length): most
# chords that leave the C-space show it at one of these.
_PROBES = np.arange(1, 16) / 16


def edge_clearance(gvg: GVG) -> np.ndarray:
    """(E, 2) minimum and median clearance (world units) of every edge.

    Row ``e - 1`` belongs to edge id ``e``: the clearance of the pixels of
    its path (its ``pixels``; an edge without one takes its end nodes').

    Notes
    -----
    One sort of all the edges' path pixels, O(N log N) for N path pixels.
    """
    edges = gvg.edges()
    if not edges:
        return np.zeros((0, 2))
    nodes = gvg.graph.nodes
    ends = {d["id"]: [nodes[u]["pixel"], nodes[v]["pixel"]] for u, v, d in gvg.graph.edges(data=True)}
    pixels = [d["pixels"] if len(d["pixels"]) else np.array(ends[d["id"]]) for d in edges]
    counts = np.array([len(p) for p in pixels])
    rc = np.concatenate(pixels) + 1  # padded
    values = np.sqrt(gvg.sqdist_p[rc[:, 0], rc[:, 1]]) * gvg.resolution
    edge = np.repeat(np.arange(len(edges)), counts)
    values = values[np.lexsort((values, edge))]  # sorted within each edge
    first = np.r_[0, np.cumsum(counts)[:-1]]
    median = (values[first + (counts - 1) // 2] + values[first + counts // 2]) / 2
    return np.column_stack([values[first], median])


def _r(value):
    return round(float(value), 9)


def _xy(point):
    return [_r(point[0]), _r(point[1])]


def route_graph(gvg: GVG, *, frame_id: str = "map", clear: np.ndarray | None = None,
                detour: Callable[[tuple[int, int], tuple[int, int]], np.ndarray | None] | None = None,
                line: Callable[[np.ndarray], object] = point_list) -> dict:
    """The GVG as a Nav2 route graph: the content of ``route_graph.geojson``.

    A GeoJSON ``FeatureCollection`` in the map's world frame. Every GVG
    node is a ``Point`` feature with ``properties`` ``id`` (the node's
    number, as in gvg.json), ``frame`` (``frame_id``) and ``metadata``
    ``{"kind", "radius"}`` (and ``"moved_from"``, below). Every GVG edge
    becomes a chain of links (below), each written as two directed
    ``MultiLineString`` features, one along its piece of the polyline and
    one back, with ``properties`` ``id``, ``startid``, ``endid``, ``cost``
    (the piece's length, world units) and ``metadata`` ``{"cell",
    "obstacles", "clearance_min", "clearance_median"}`` of the whole GVG
    edge; ``cell`` is its id (its cell in gvg_cells.png, or in cells.png if
    cells were not merged).

    Loops. A loop (an edge from a node back to itself, or a closed loop
    without a node) is cut at the first vertex of its polyline at or past
    half its length, which becomes a node of kind ``"midpoint"``; its two
    halves are two edges between the loop's node and the midpoint. A loop
    without a node gets the node of its anchor (kind ``"anchor"``) at its
    polyline's first point. So no edge starts and ends at one node.

    Nodes off ``clear``. A node (of the GVG, an anchor or a midpoint) whose
    pixel is not in ``clear`` moves to the pixel of ``clear`` nearest it
    (the distance between pixel centres; ties to the lowest row, then the
    lowest column), if ``clear`` has one: its coordinates are that pixel's
    centre, its ``radius`` the clearance there, and its metadata gains
    ``"moved_from": [x, y]``, its position in the GVG. The polylines from
    and to it start and end at its new position: the stretch from there to
    the polyline's first vertex in ``clear`` is out of ``clear``, detoured
    or cut (below). Nothing moves with the default ``clear``, on which the
    GVG lies.

    Chains. Nav2 drives an edge as the straight chord between its two
    nodes, so every edge (every half of a loop) is cut at vertices of its
    polyline, nodes of kind ``"waypoint"``, into links whose chords stay
    in ``clear``: the chord of a link is clear when
    :func:`gvgraster._raster.segments_clear` says so. Where the polyline's
    own steps leave ``clear``, the stretch between two vertices in
    ``clear`` is replaced by ``detour``'s path between them, if it gives
    one. Elsewhere the chain has the fewest nodes whose links' chords are
    all clear. The pieces of a chain, in order, make up the (detoured)
    polyline from ``u`` to ``v``, but for its gaps (below).

    Gaps. With a ``detour``, a stretch out of ``clear`` that it does not
    join (it gives None, or an end is not in ``clear``: only where
    ``clear`` is empty) is no robot's way: no link is written for it. The
    chain is cut there, its sides end at the stretch's two ends (a
    waypoint with a single link, or the edge's end node, which may be left
    without links), and every chord written is clear. An edge (a half of
    a loop) whose two nodes moved onto one pixel, detoured to nothing in
    between, is a gap too: Nav2 refuses a link of length 0. The member
    ``"gaps"`` of the FeatureCollection lists them, ``{"cell", "startid",
    "endid", "from": [x, y], "to": [x, y]}`` (the nodes at the two ends,
    their coordinates), in the order of the edges and along them; ``[]``
    when there are none. nav2_route's loader reads ``features`` only: the
    file is still a plain route graph. Without a ``detour`` nothing is
    known of the ways round: a stretch out of ``clear`` keeps all its
    vertices as nodes, joined step by step, and there are no gaps.

    Ids are unique across nodes and edges together, as Nav2 requires: the
    GVG's nodes keep their numbers 0..V-1 (anchors last), the midpoints
    follow in the order of their loops' ids, then the waypoints in the
    order of their edges and along them, then the edge features, by GVG
    edge id and along its chain, each link start -> end before end -> start.

    Parameters
    ----------
    gvg : gvgraster.gvg.extract.GVG
    frame_id : str
        The TF frame of the coordinates, written as every node's ``frame``
        (Nav2 transforms nodes of other frames into its ``route_frame``).
    clear : (H, W) bool, optional
        Where a robot's centre may be (the C-space). Default: ``gvg.free``,
        a robot of radius 0.
    detour : callable, optional
        ``detour(a, b)`` of two pixels (row, col) gives a (P, 2) int array,
        a shortest 8-connected path of ``clear`` pixels from ``a`` to ``b``
        (both included, no diagonal step past a corner off ``clear``), or
        None if there is none. Default: no detours.
    line : callable, optional
        What a link's coordinates are, of its points (P, 2)
        (:func:`gvgraster.gvg.serialise.point_list`).

    Returns
    -------
    dict
        Plain data for :func:`json.dump` (with the default ``line``).

    Raises
    ------
    NoGVGError
        If the GVG has no edge, or no link is left between the gaps: Nav2
        needs at least one node and one edge. (:func:`gvgraster.gvg.extract.extract_gvg`
        never returns a GVG without edges.)
    ValueError
        If ``clear`` is not of the map's shape, or a detour does not run
        between the pixels it was asked for.

    Notes
    -----
    ``cost`` is what the route server uses when it has no edge scorer, or
    for an edge marked ``overridable: false`` (not written: the scorers
    decide).

    The fewest nodes come from a breadth-first search over the vertices of
    every stretch between two nodes that must be (a polyline's ends, the
    ends of its steps out of ``clear``), one level per link, all stretches
    of the map at once: a level tests the chords from the vertices first
    reached at the level before to the stretch's end, then, if none is
    clear, to the vertices not reached yet, the nearest first, each vertex
    only until a chord to it is clear. That is exact, where taking the
    farthest vertex in sight is not; a stretch of n vertices costs at most
    n (n - 1) / 2 chord tests, about n per link where it seldom bends. A
    chord of length L costs O(1 + L / c), c the distance from it to the
    nearest pixel off ``clear``: it is read at 15 points, then walked in
    steps as long as that distance allows (one exact distance transform of
    ``clear``, O(H W)); only its half pixels beside pixels off ``clear`` go
    to ``segments_clear``. A node moves by a search in a window round it,
    twice as wide each time until it holds the disc out to the nearest
    pixel of ``clear`` found: O(d^2) for a node d pixels off ``clear``. The
    rest is O(V + total points).
    """
    graph = gvg.graph
    if graph.number_of_edges() == 0:
        raise NoGVGError("the GVG has no edge; a Nav2 route graph needs at least one node and one edge")
    if clear is None:
        clear = gvg.free
    clear = np.asarray(clear, dtype=bool)
    if clear.shape != gvg.free.shape:
        raise ValueError(f"clear must be a mask of the map's shape {gvg.free.shape}; got shape {clear.shape}")
    clearance = edge_clearance(gvg)
    frame = gvg.frame
    sqdist = gvg.sqdist_p
    pieces, position, kinds, radius, moved_from = _nodes_and_pieces(gvg, clear)
    next_id = len(position)

    def polyline(u, v, points):  # from a moved node's new position, to one
        before = [position[u]] if u in moved_from else []
        after = [position[v]] if v in moved_from else []
        return np.concatenate([np.reshape(before, (-1, 2)), points, np.reshape(after, (-1, 2))])

    # distance (pixels) from every pixel centre to the nearest one off clear, the image's outside included
    room = cv2.distanceTransform(np.pad(clear, 1).view(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    lines = _go_round(frame, clear, room, detour, [polyline(u, v, points) for u, v, points, _ in pieces])
    begin = np.cumsum([0] + [len(line[0]) for line in lines])  # where every piece's polyline starts, then the total
    points = np.concatenate([line[0] for line in lines])
    pixels = np.concatenate([line[1] for line in lines])
    # whether the step from a vertex to the next leaves clear, is cut (False at a polyline's end)
    out, cut = (np.concatenate([x for line in lines for x in (line[i], [False])]) for i in (2, 3))
    at = _fewest_nodes(clear, room, pixels, begin, out)
    node = np.zeros(len(points), np.int64)  # the node id of every chain node's vertex
    node[begin[:-1]], node[begin[1:] - 1] = [u for u, _, _, _ in pieces], [v for _, v, _, _ in pieces]
    ways = at[~np.isin(at, begin[:-1]) & ~np.isin(at, begin[1:] - 1)]
    node[ways] = np.arange(next_id, next_id + len(ways))
    next_id += len(ways)
    widths = np.sqrt(sqdist[pixels[ways, 0] + 1, pixels[ways, 1] + 1]) * gvg.resolution
    for n, xy, width in zip(node[ways].tolist(), points[ways], widths.tolist()):
        kinds[n], position[n], radius[n] = "waypoint", tuple(xy), width
    features = []
    for n in sorted(position):
        meta = {"kind": kinds[n], "radius": _r(radius[n])}
        if n in moved_from:
            meta["moved_from"] = _xy(moved_from[n])
        features.append({"type": "Feature", "properties": {"id": int(n), "frame": frame_id, "metadata": meta},
                         "geometry": {"type": "Point", "coordinates": _xy(position[n])}})
    metadata = []
    for _, _, _, d in pieces:
        low, median = clearance[d["id"] - 1]
        metadata.append({"cell": int(d["id"]), "obstacles": [int(o) for o in d["obstacles"]],
                         "clearance_min": _r(low), "clearance_median": _r(median)})
    along = np.r_[0.0, np.cumsum(np.hypot(*np.diff(points, axis=0).T))].tolist()
    head, tail = at[:-1], at[1:]
    crossed = np.r_[0, np.cumsum(cut)]  # the cut steps before every vertex
    links = ~np.isin(head, begin[1:] - 1)  # consecutive chain nodes of one piece
    gap = links & (crossed[tail] > crossed[head])
    links &= ~gap
    if not links.any():
        raise NoGVGError("no stretch of the GVG can be driven in clear; a Nav2 route graph needs at least one edge")
    piece = np.searchsorted(begin, head, side="right") - 1
    # a piece of one chain node: its ends moved onto one pixel, nothing between
    alone = np.flatnonzero(np.bincount(np.searchsorted(begin, at, side="right") - 1, minlength=len(pieces)) == 1)
    cuts = list(zip(head[gap].tolist(), piece[gap].tolist(), node[head[gap]].tolist(), node[tail[gap]].tolist()))
    cuts += [(begin[k], k, pieces[k][0], pieces[k][1]) for k in alone.tolist()]  # (where, piece, ends)
    gaps = [{"cell": metadata[k]["cell"], "startid": int(a), "endid": int(b), "from": _xy(position[a]),
             "to": _xy(position[b])} for _, k, a, b in sorted(cuts)]
    for k, first, last in zip(piece[links].tolist(), head[links].tolist(), tail[links].tolist()):
        cost, link = _r(along[last] - along[first]), points[first:last + 1]
        start, end = int(node[first]), int(node[last])
        for a, b, path in ((start, end, line(link)), (end, start, line(link[::-1]))):
            features.append({"type": "Feature",
                             "properties": {"id": next_id, "startid": a, "endid": b,
                                            "cost": cost, "metadata": metadata[k]},
                             "geometry": {"type": "MultiLineString", "coordinates": [path]}})
            next_id += 1
    return {"type": "FeatureCollection", "name": "gvg", "features": features, "gaps": gaps}


def _nodes_and_pieces(gvg, clear):
    """The nodes before the chains and the pieces of polyline between them:
    the loops cut at their midpoints (and an anchor for a loop without a
    node), every node off ``clear`` moved to the nearest clear pixel.

    Returns
    -------
    pieces : list of (start node, end node, (P, 2) world points, GVG edge attributes)
    position, kinds, radius : dict
        Of every node: its world position, kind and clearance (world units).
    moved_from : dict
        The GVG position of every node that moved.
    """
    graph, frame = gvg.graph, gvg.frame
    position = {n: d["xy"] for n, d in graph.nodes(data=True)}
    kinds = {n: d["kind"] for n, d in graph.nodes(data=True)}
    radius = {n: d["radius"] for n, d in graph.nodes(data=True)}

    def add_node(n, kind, xy):
        row, col, _ = frame.pixel_of(xy)
        kinds[n], position[n] = kind, tuple(xy)
        radius[n] = float(np.sqrt(gvg.sqdist_p[row[0] + 1, col[0] + 1]) * gvg.resolution)

    pieces = []
    next_id = graph.number_of_nodes()
    for u, v, d in sorted(graph.edges(data=True), key=lambda e: e[2]["id"]):
        points = d["points"]
        if u != v:
            pieces.append((u, v, points, d))
            continue
        cum = np.r_[0.0, np.cumsum(np.hypot(*np.diff(points, axis=0).T))]
        mid = int(np.clip(np.searchsorted(cum, cum[-1] / 2), 1, len(points) - 2))
        m, next_id = next_id, next_id + 1
        add_node(m, "midpoint", points[mid])
        if kinds[u] == "anchor":
            add_node(u, "anchor", points[0])
        pieces += [(u, m, points[:mid + 1], d), (m, u, points[mid:], d)]
    ids = np.array(sorted(position))
    rows, cols, _ = frame.pixel_of(np.array([position[n] for n in ids]))
    off = ~clear[rows, cols] & clear.any()
    moved_from = {}
    for n, (row, col) in zip(ids[off].tolist(), _nearest_clear(clear, np.column_stack([rows[off], cols[off]]))):
        moved_from[n] = position[n]
        add_node(n, kinds[n], frame.centres([row], [col])[0])
    return pieces, position, kinds, radius, moved_from


def _steps_out(clear, room, lines):
    """For every polyline of pixels (P, 2), whether each of its P - 1 steps
    leaves ``clear`` (one batched test)."""
    out = ~_chords_clear(clear, room, np.concatenate([p[:-1] for p in lines]),
                         np.concatenate([p[1:] for p in lines]))
    return np.split(out, np.cumsum([len(p) - 1 for p in lines])[:-1])


def _go_round(frame, clear, room, detour, polylines):
    """Every world polyline as (points, pixels, out, cut): its stretches out
    of ``clear`` replaced by ``detour``'s paths where it has one, else (with
    a detour) by one step between their ends, which is cut (no link); the
    pixels (P, 2) of its points; whether each step still leaves ``clear``
    (a cut one counts as leaving) and whether it is cut."""
    rows, cols, _ = frame.pixel_of(np.concatenate(polylines))
    pixels = np.split(np.stack([rows, cols], axis=1), np.cumsum([len(p) for p in polylines])[:-1])
    lines = [(points, rc, out, np.zeros_like(out)) for points, rc, out in
             zip(polylines, pixels, _steps_out(clear, room, pixels))]
    if detour is None:
        return lines
    changed = []
    for k, (points, rc, out, _) in enumerate(lines):
        if not out.any():
            continue
        change = np.diff(out.view(np.int8), prepend=0, append=0)  # stretches out of clear: vertices a..b
        keep, last = [], 0  # (points, pixels, whether the step from each is cut) in order
        for a, b in zip(np.flatnonzero(change == 1), np.flatnonzero(change == -1)):
            ends = (tuple(int(i) for i in rc[a]), tuple(int(i) for i in rc[b]))
            path = detour(*ends) if clear[ends[0]] and clear[ends[1]] else None
            if path is None:
                world, path, cut = points[[a, b]], rc[[a, b]], np.array([True, False])
            else:
                path = np.asarray(path, np.int64).reshape(-1, 2)
                got = (tuple(path[0].tolist()), tuple(path[-1].tolist()))
                if got != ends:
                    raise ValueError(f"detour{ends} must give a path from {ends[0]} to {ends[1]}; "
                                     f"got one from {got[0]} to {got[1]}")
                world, cut = frame.centres(*path.T), np.zeros(len(path), bool)
                world[0], world[-1] = points[a], points[b]
            keep += [(points[last:a], rc[last:a], np.zeros(a - last, bool)), (world, path, cut)]
            last = b + 1
        keep.append((points[last:], rc[last:], np.zeros(len(points) - last, bool)))
        lines[k] = tuple(np.concatenate(x) for x in zip(*keep))
        changed.append(k)
    if changed:  # their steps anew
        for k, out in zip(changed, _steps_out(clear, room, [lines[k][1] for k in changed])):
            points, rc, cut = lines[k]
            lines[k] = (points, rc, out | cut[:-1], cut[:-1])
    return lines


def _nearest_clear(clear, pixels):
    """The pixel (row, col) of ``clear`` nearest each pixel (K, 2), by the
    distance between centres, ties to the lowest row, then column: the
    pixels of ``clear`` in a window round it, twice as wide each time until
    it holds the disc out to the nearest of them (``clear`` must have one).
    O(d^2) for d the distance found."""
    nearest = []
    for row, col in pixels.tolist():
        reach = 1
        while True:
            r0, c0 = max(row - reach, 0), max(col - reach, 0)
            found = np.argwhere(clear[r0:row + reach + 1, c0:col + reach + 1]) + (r0, c0)
            sq = ((found - (row, col)) ** 2).sum(axis=1)
            if len(found) and sq.min() <= reach ** 2:
                break
            reach *= 2
        nearest.append(found[np.argmin(sq)].tolist())  # row by row: the first of the nearest is the lowest
    return nearest


def _fewest_nodes(clear, room, rc, begin, steps_out):
    """The chain nodes of every polyline, as indices into ``rc``: both ends,
    both ends of every step out of ``clear``, and between those the fewest
    vertices whose chords are clear (a breadth-first search, one level per
    link, over all the polylines at once; see :func:`route_graph`).

    ``rc`` (N, 2) the pixels of the polylines one after the other, ``begin``
    where every one starts (and N), ``steps_out`` (N,) whether the step
    from a vertex to the next leaves ``clear`` (False at a polyline's end).
    """
    # a point repeated (a GVG node on its path's end pixel) is one vertex, its first
    kept = np.ones(len(rc), bool)
    kept[1:] = (rc[1:] != rc[:-1]).any(axis=1)
    kept[begin[:-1]] = True
    kept = np.flatnonzero(kept)
    pixels = rc[kept]
    first = np.searchsorted(kept, begin)
    last = first[1:] - 1
    out = np.append(steps_out[kept[1:] - 1], False)  # the step from vertex k to the next leaves clear
    out[last] = False
    node = np.zeros(len(pixels), bool)
    node[first[:-1]] = node[last] = node[out] = node[np.flatnonzero(out) + 1] = True
    stops = np.flatnonzero(node)
    runs = ~np.isin(stops[:-1], last) & ~out[stops[:-1]]  # inside a polyline and clear
    start, end = stops[:-1][runs], stops[1:][runs]
    parent = np.full(len(pixels), -1)
    frontier = [np.array([s]) for s in start]
    todo = np.arange(len(start))
    while todo.size:  # one level: the frontiers' chords to their ends, then to what is left
        i = np.concatenate([frontier[r] for r in todo])
        j = end[np.repeat(todo, [len(frontier[r]) for r in todo])]
        seen = _chords_clear(clear, room, pixels[i], pixels[j])
        parent[j[seen]] = i[seen]
        todo = todo[parent[end[todo]] < 0]
        if not todo.size:
            break
        pairs, later = [], {}
        for r in todo:
            f = frontier[r]
            later[r] = np.arange(f[0] + 1, end[r])
            later[r] = later[r][parent[later[r]] < 0]
            k, j = np.nonzero(f[:, None] < later[r])
            pairs.append((f[k], later[r][j], np.searchsorted(f, later[r][j]) - 1 - k))
        i, j, rank = (np.concatenate(x) for x in zip(*pairs))  # rank 0: the nearest frontier vertex before j
        low = 0
        while low <= rank.max():  # ranks 0, 1-2, 3-6, ...: a vertex once seen is not tested again
            band = (rank >= low) & (rank <= 2 * low) & (parent[j] < 0)
            seen = _chords_clear(clear, room, pixels[i[band]], pixels[j[band]])
            parent[j[band][seen]] = i[band][seen]
            low = 2 * low + 1
        for r in todo:
            frontier[r] = later[r][parent[later[r]] >= 0]
    at = end.copy()
    while (at != start).any():
        at = np.where(at == start, at, parent[at])
        node[at] = True
    at = kept[node]
    at[np.searchsorted(at, begin[1:]) - 1] = begin[1:] - 1  # a polyline's last node: its last vertex
    return at


def _chords_clear(clear, room, a, b):
    """``segments_clear(clear, a, b)`` for chords between pixel centres,
    walked: from each point of a chord, the next ``room - 1/sqrt(2)`` (less
    the point's offset from its pixel centre) is clear; where that is less
    than half a pixel, that half pixel goes to ``segments_clear``.
    ``room``: (H + 2, W + 2) the distance from each pixel centre to the
    nearest one off ``clear`` (the image's outside included), 0 off it."""
    a = a.astype(float)
    d = b - a
    length = np.hypot(d[:, 0], d[:, 1])
    unit = d / np.maximum(length, 1)[:, None]
    ok = np.ones(len(a), bool)
    for f in _PROBES:
        centre = np.floor(a + f * d + 0.5).astype(np.int64)
        ok &= room[centre[:, 0] + 1, centre[:, 1] + 1] > 0
    t = np.zeros(len(a))
    walk = np.flatnonzero(ok & (length > 0))
    near = []  # (chord, from, to) of the half pixels to test
    while walk.size:
        x = a[walk] + t[walk, None] * unit[walk]
        centre = np.floor(x + 0.5)
        r = room[centre[:, 0].astype(np.int64) + 1, centre[:, 1].astype(np.int64) + 1]
        ok[walk[r == 0]] = False
        step = r - np.sqrt(0.5) - np.hypot(*(x - centre).T) - _MARGIN
        close = (step < 0.5) & (r > 0)
        near.append((walk[close], t[walk[close]], np.minimum(t[walk[close]] + 0.5, length[walk[close]])))
        t[walk] += np.maximum(step, 0.5)
        walk = walk[ok[walk] & (t[walk] < length[walk])]
    chord, t0, t1 = (np.concatenate(n) for n in zip(*near)) if near else (np.zeros(0, int),) * 3
    chord, t0, t1 = chord[ok[chord]], t0[ok[chord]], t1[ok[chord]]
    ends = a[chord] + t0[:, None] * unit[chord], a[chord] + t1[:, None] * unit[chord]
    ok[chord[~segments_clear(clear, *ends)]] = False
    return ok


def graphml_graph(gvg: GVG) -> nx.MultiGraph:
    """The GVG with GraphML's plain attributes: what ``gvg.graphml`` holds.

    The GVG's MultiGraph (anchors and loops included) with node attributes
    ``x``, ``y``, ``radius`` and ``kind``, and edge attributes (key = id)
    ``id``, ``length``, ``obstacles`` (JSON text ``[i, j]``),
    ``clearance_min``, ``clearance_median`` and ``points``, the world
    polyline from ``u`` to ``v`` as JSON text ``[[x, y], ...]``: GraphML has
    no list type. :func:`networkx.read_graphml` with ``node_type=int``,
    ``edge_key_type=int`` and ``force_multigraph=True`` reads it back.

    Parameters
    ----------
    gvg : gvgraster.gvg.extract.GVG

    Returns
    -------
    networkx.MultiGraph
    """
    clearance = edge_clearance(gvg)
    out = nx.MultiGraph()
    for n, d in sorted(gvg.graph.nodes(data=True)):
        out.add_node(int(n), x=float(d["xy"][0]), y=float(d["xy"][1]), radius=float(d["radius"]), kind=d["kind"])
    for u, v, d in sorted(gvg.graph.edges(data=True), key=lambda e: e[2]["id"]):
        eid = int(d["id"])
        out.add_edge(int(u), int(v), key=eid, id=eid, length=float(d["length"]),
                     obstacles=json.dumps([int(o) for o in d["obstacles"]]),
                     clearance_min=float(clearance[eid - 1, 0]), clearance_median=float(clearance[eid - 1, 1]),
                     points=json.dumps(d["points"].tolist(), separators=(",", ":")))
    return out
