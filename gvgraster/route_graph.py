"""The GVG for other programs: a Nav2 route graph and a GraphML graph.

:func:`route_graph` gives the content of ``route_graph.geojson``, the
GeoJSON graph file that the Nav2 route server (nav2_route's GeoJSON graph
loader) reads; :func:`graphml_graph` gives the GVG with plain attributes
only, which :func:`networkx.write_graphml` writes as ``gvg.graphml`` for
networkx, Gephi or yEd. :func:`edge_clearance` is the clearance both carry.

Shapes: V nodes (anchors included); E edges; P points of one edge.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import networkx as nx
import numpy as np

from gvgraster.exceptions import NoGVGError

if TYPE_CHECKING:
    from gvgraster.gvg import GVG

__all__ = ["edge_clearance", "route_graph", "graphml_graph"]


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


def _line(points):
    return np.round(points, 9).tolist()


def route_graph(gvg: GVG, *, frame_id: str = "map") -> dict:
    """The GVG as a Nav2 route graph: the content of ``route_graph.geojson``.

    A GeoJSON ``FeatureCollection`` in the map's world frame. Every GVG
    node is a ``Point`` feature with ``properties`` ``id`` (the node's
    number, as in gvg.json), ``frame`` (``frame_id``) and ``metadata`` ``{"kind",
    "radius"}``. Every GVG edge becomes two directed ``MultiLineString``
    features, u -> v along its polyline and v -> u along the reversed one,
    with ``properties`` ``id``, ``startid``, ``endid``, ``cost`` (the
    polyline's length, world units) and ``metadata`` ``{"cell", "obstacles",
    "clearance_min", "clearance_median"}``; ``cell`` is the GVG edge's id
    (its cell in gvg_cells.png, or in cells.png if cells were not merged).

    Loops. A loop (an edge from a node back to itself, or a closed loop
    without a node) is cut at the first vertex of its polyline at or past
    half its length, which becomes a node of kind ``"midpoint"``; its two halves are
    two edges between the loop's node and the midpoint, each written in
    both directions (four features, of one ``cell``). A loop without a node
    gets the node of its anchor (kind ``"anchor"``) at its polyline's first
    point. So no edge starts and ends at one node, and every edge's straight
    chord (what Nav2's distance scorer measures) is not zero.

    Ids are unique across nodes and edges together, as Nav2 requires: the
    GVG's nodes keep their numbers 0..V-1 (anchors last), the midpoints
    follow in the order of their loops' ids, then the edge features, by GVG
    edge id, u -> v before v -> u.

    Parameters
    ----------
    gvg : gvgraster.gvg.GVG
    frame_id : str
        The TF frame of the coordinates, written as every node's ``frame``
        (Nav2 transforms nodes of other frames into its ``route_frame``).

    Returns
    -------
    dict
        Plain data for :func:`json.dump`.

    Raises
    ------
    NoGVGError
        If the GVG has no edge: Nav2 needs at least one node and one edge.
        (:func:`gvgraster.gvg.extract_gvg` never returns such a GVG.)

    Notes
    -----
    ``cost`` is what the route server uses when it has no edge scorer, or
    for an edge marked ``overridable: false`` (not written: the scorers
    decide). O(V + total points), one loop over the edges.
    """
    graph = gvg.graph
    if graph.number_of_edges() == 0:
        raise NoGVGError("the GVG has no edge; a Nav2 route graph needs at least one node and one edge")
    edges = sorted(graph.edges(data=True), key=lambda e: e[2]["id"])
    clearance = edge_clearance(gvg)
    sqdist = gvg.sqdist_p
    position = {n: d["xy"] for n, d in graph.nodes(data=True)}
    kinds = {n: d["kind"] for n, d in graph.nodes(data=True)}
    radius = {n: d["radius"] for n, d in graph.nodes(data=True)}
    pieces = []  # (start node, end node, points, GVG edge attributes)
    next_id = graph.number_of_nodes()
    for u, v, d in edges:
        points = d["points"]
        if u != v:
            pieces.append((u, v, points, d))
            continue
        cum = np.r_[0.0, np.cumsum(np.hypot(*np.diff(points, axis=0).T))]
        mid = int(np.clip(np.searchsorted(cum, cum[-1] / 2), 1, len(points) - 2))
        m, next_id = next_id, next_id + 1
        kinds[m] = "midpoint"
        for n, xy in ((m, points[mid]), (u, points[0])) if kinds[u] == "anchor" else ((m, points[mid]),):
            row, col, _ = gvg.frame.pixel_of(xy)
            position[n], radius[n] = tuple(xy), float(np.sqrt(sqdist[row[0] + 1, col[0] + 1]) * gvg.resolution)
        pieces += [(u, m, points[:mid + 1], d), (m, u, points[mid:], d)]
    features = [{"type": "Feature",
                 "properties": {"id": int(n), "frame": frame_id,
                                "metadata": {"kind": kinds[n], "radius": _r(radius[n])}},
                 "geometry": {"type": "Point", "coordinates": [_r(position[n][0]), _r(position[n][1])]}}
                for n in sorted(position)]
    for u, v, points, d in pieces:
        low, median = clearance[d["id"] - 1]
        cost = _r(np.hypot(*np.diff(points, axis=0).T).sum())
        metadata = {"cell": int(d["id"]), "obstacles": [int(o) for o in d["obstacles"]],
                    "clearance_min": _r(low), "clearance_median": _r(median)}
        line = _line(points)
        for start, end, coords in ((u, v, line), (v, u, line[::-1])):
            features.append({"type": "Feature",
                             "properties": {"id": next_id, "startid": int(start), "endid": int(end),
                                            "cost": cost, "metadata": metadata},
                             "geometry": {"type": "MultiLineString", "coordinates": [coords]}})
            next_id += 1
    return {"type": "FeatureCollection", "name": "gvg", "features": features}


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
    gvg : gvgraster.gvg.GVG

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
