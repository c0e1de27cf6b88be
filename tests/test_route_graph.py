"""route_graph.geojson (the Nav2 route graph) and gvg.graphml.

The validator is written from nav2_route's sources, not from our writer:
its GeoJSON graph file loader (``geojson_graph_file_loader.cpp``), the
planner that uses the loaded graph (``route_planner.cpp``) and the "File
Formats" section of its README. Each rule names where it comes from.

The route graph cuts every GVG edge into a chain of links at "waypoint"
nodes, so that Nav2's straight chords stay in the C-space. The checks
here join the chains again (:func:`contract`, :func:`load_route_graph`)
to find the GVG, and test every chord on their own (:func:`chord_leaves`:
samples every quarter pixel, each sample's pixel found from its world
coordinates by the map frame's formula), not through gvgraster.
"""

import dataclasses
import itertools
import json
import math
from collections import deque

import networkx as nx
import numpy as np
import pytest
from scipy import ndimage as ndi

from gvgraster._raster import segments_clear
from gvgraster.exceptions import GvgrasterWarning, NoGVGError
from gvgraster.frame import Frame
from gvgraster.gvg.extract import GVG
from gvgraster.gvg.route_graph import _chords_clear, route_graph
from gvgraster.gvg.serialise import gvg_to_dict
from gvgraster.io.inputs import read_occupancy
from gvgraster.pipeline import build_map_gvg
from gvgraster.results import write_gvg_files
from gvgraster.settings import defaults
from references import MAPS, PUBLIC, public_maps

UINT_MAX = 2 ** 32 - 1
TRIGGERS = ("NODE", "ON_ENTER", "ON_EXIT")  # NLOHMANN_JSON_SERIALIZE_ENUM(OperationTrigger) in the loader's header
FEW_PUBLIC = ["movingai/room-64-64-8.map", "rtv-Stage/simple_rooms.png", "movingai/den520d.map",
              "ros-planning-navigation_tutorials/lse_arena.yaml"]
# maps whose GVG nodes lie on or by specks, the small obstacles that the cleaning removed (blocked for robots)
SPECKS_PUBLIC = ["aws-robotics-aws-robomaker-small-warehouse-world/002/map.yaml",
                 "ros-navigation-navigation2/depot.yaml"]
STEPS = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc]


def _unsigned(value):
    """A JSON unsigned integer that fits C++'s unsigned int (Node::nodeid,
    DirectionalEdge::edgeid are unsigned int; bool is no integer in JSON)."""
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= UINT_MAX


def _number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _check_metadata(metadata, where):
    """convertMetaDataFromJson: an object whose values are numbers, booleans,
    strings, arrays of those, or nested objects; anything else (null, an
    array of arrays) throws "Failed to convert"."""
    assert isinstance(metadata, dict), f"{where}: metadata is no object"

    def primitive(v):
        return _number(v) or isinstance(v, (bool, str))

    for key, value in metadata.items():
        if isinstance(value, dict):
            _check_metadata(value, f"{where}.{key}")
        elif isinstance(value, list):
            assert all(primitive(v) for v in value), f"{where}.{key}: an array of non-primitives"
        else:
            assert primitive(value), f"{where}.{key}: {value!r} is no number, bool or string"


def _check_properties(props, where):
    if "metadata" in props:
        _check_metadata(props["metadata"], where)
    operations = props.get("operations", [])
    for op in operations.values() if isinstance(operations, dict) else operations:
        # convertOperationFromJson: .at("type"), .at("trigger") as OperationTrigger
        assert isinstance(op.get("type"), str) and op.get("trigger") in TRIGGERS, f"{where}: bad operation {op}"


def validate_nav2(data, *, frame="map"):
    """Assert that nav2_route loads ``data`` as a graph and can plan on it.

    Returns the node coordinates by id and the edge features. Rules:

    1. a ``features`` array (loadGraphFromFile reads ``json_graph["features"]``);
    2. every feature has a ``geometry.type``: ``Point`` is a node,
       ``MultiLineString`` or ``LineString`` an edge (getGraphElements);
       we write nothing else, so any other type is an error here;
    3. at least one node and one edge (loadGraphFromFile: "malformed");
    4. a node's ``properties.id`` is an unsigned int (addNodesToGraph into
       Node::nodeid), its ``coordinates`` hold x, y (convertCoordinatesFromJson
       reads [0] and [1]), its ``frame`` a string (our files: ``"map"``);
    5. an edge's ``id``, ``startid``, ``endid`` are unsigned ints and
       ``startid`` and ``endid`` name nodes (addEdgesToGraph throws
       NoValidGraph "Start id does not exist" / "End id does not exist");
    6. ids are unique across nodes and edges together (README, File
       Formats: "identifiers from each other to be unique"; the planner's
       blocked ids are matched against edge ids and node ids alike, and
       graph_to_id_map keeps one index per node id);
    7. ``cost``, if given, a number > 0 (convertEdgeCostFromJson reads a
       float; RoutePlanner::getTraversalCost throws for cost <= 0),
       ``overridable`` a bool;
    8. ``metadata`` and ``operations`` as the loader converts them.

    And GeoJSON's geometry (RFC 7946; the loader ignores an edge's
    geometry, a viewer does not): a MultiLineString is a list of lines of
    two or more positions; ours run from the start node to the end node.
    """
    features = data.get("features")
    assert data.get("type") == "FeatureCollection" and isinstance(features, list)
    nodes, edges, ids = {}, [], []
    for f in features:
        kind = f["geometry"]["type"]
        props = f["properties"]
        assert kind in ("Point", "MultiLineString", "LineString"), f"feature of geometry {kind}"
        ids.append(props["id"])
        _check_properties(props, f"feature {props['id']}")
        if kind == "Point":
            assert _unsigned(props["id"]), f"node id {props['id']!r} is no unsigned int"
            xy = f["geometry"]["coordinates"]
            assert len(xy) >= 2 and all(_number(c) for c in xy[:2]), f"node {props['id']}: coordinates {xy}"
            assert props.get("frame") == frame
            nodes[props["id"]] = tuple(xy[:2])
        else:
            edges.append(f)
    assert nodes and edges, "Nav2 needs at least one node and one edge"
    assert len(set(ids)) == len(ids), "ids repeat"
    for f in edges:
        props = f["properties"]
        for key in ("id", "startid", "endid"):
            assert _unsigned(props[key]), f"edge {props['id']!r}: {key} is no unsigned int"
        assert props["startid"] in nodes and props["endid"] in nodes, f"edge {props['id']}: unknown node"
        assert _number(props["cost"]) and props["cost"] > 0, f"edge {props['id']}: cost {props['cost']!r}"
        assert isinstance(props.get("overridable", True), bool)
        lines = f["geometry"]["coordinates"]
        lines = [lines] if f["geometry"]["type"] == "LineString" else lines
        assert lines and all(len(line) >= 2 and all(len(p) == 2 and all(map(_number, p)) for p in line)
                             for line in lines)
        assert props["startid"] != props["endid"], "a loop edge: its chord is zero"
        np.testing.assert_allclose(lines[0][0], nodes[props["startid"]], atol=1e-9)
        np.testing.assert_allclose(lines[-1][-1], nodes[props["endid"]], atol=1e-9)
    return nodes, edges


def contract(data):
    """The route graph's links joined again at their waypoints.

    Every directed link has its reverse (the same piece back, with the same
    cost, its piece's length, and metadata; links alike, of edges detoured
    onto one path between two nodes, as many). Every gap of the file's
    ``"gaps"`` ends at two nodes (:func:`gap_ends`). A waypoint has exactly two
    neighbours, both through links of one cell, or one, at an end of a gap
    of its cell. Returns the node coordinates by id and every directed path
    that runs from a node that is no waypoint of two links through those
    only to the next one that is none: ``(start, end, coordinates, cost,
    cell, pieces)``, with ``pieces`` the coordinates of its links in order.
    """
    nodes, edges = validate_nav2(data)
    kinds = {f["properties"]["id"]: f["properties"]["metadata"]["kind"]
             for f in data["features"] if f["geometry"]["type"] == "Point"}
    leaving = {}
    for f in edges:
        leaving.setdefault(f["properties"]["startid"], []).append(f)
    for f in edges:
        p = f["properties"]
        (line,) = f["geometry"]["coordinates"]
        assert p["cost"] == pytest.approx(np.hypot(*np.diff(line, axis=0).T).sum(), abs=1e-6)
        back = [g["properties"] for g in leaving[p["endid"]]
                if g["properties"]["endid"] == p["startid"] and g["geometry"]["coordinates"] == [line[::-1]]]
        alike = [g["properties"] for g in leaving[p["startid"]]
                 if g["properties"]["endid"] == p["endid"] and g["geometry"]["coordinates"] == [line]]
        assert sorted(map(cost_and_metadata, back)) == sorted(map(cost_and_metadata, alike))
    at_gaps = gap_ends(data, nodes)
    through = set()  # the waypoints of two links
    for n in (n for n, kind in kinds.items() if kind == "waypoint"):
        out = [f["properties"] for f in leaving.get(n, [])]
        if len(out) == 1:
            assert (out[0]["metadata"]["cell"], n) in at_gaps, f"waypoint {n}: one link, at no gap"
            continue
        assert len(out) == 2 and out[0]["endid"] != out[1]["endid"]
        assert out[0]["metadata"]["cell"] == out[1]["metadata"]["cell"]
        through.add(n)
    paths, passed = [], set()
    for f in edges:
        if f["properties"]["startid"] in through:
            continue
        chain = [f]
        while chain[-1]["properties"]["endid"] in through:
            here, came = chain[-1]["properties"]["endid"], chain[-1]["properties"]["startid"]
            passed.add(here)
            (onward,) = [g for g in leaving[here] if g["properties"]["endid"] != came]
            chain.append(onward)
        pieces = [g["geometry"]["coordinates"][0] for g in chain]
        coords = pieces[0] + [xy for piece in pieces[1:] for xy in piece[1:]]
        paths.append((f["properties"]["startid"], chain[-1]["properties"]["endid"], coords,
                      sum(g["properties"]["cost"] for g in chain), f["properties"]["metadata"]["cell"], pieces))
    assert passed == through
    return nodes, paths


def cost_and_metadata(properties):
    return properties["cost"], json.dumps(properties["metadata"], sort_keys=True)


def gap_ends(data, nodes):
    """The ``(cell, node id)`` of both ends of every gap in ``data["gaps"]``
    (a list, as the writer always gives it): nodes of ``nodes`` (their
    coordinates by id) where the gap says."""
    gaps = data["gaps"]
    assert isinstance(gaps, list)
    for g in gaps:
        assert g["startid"] != g["endid"]
        assert (nodes[g["startid"]], nodes[g["endid"]]) == (tuple(g["from"]), tuple(g["to"]))
    return {(g["cell"], g[side]) for g in gaps for side in ("startid", "endid")}


def check_ids(data, gvg):
    """Nodes first: the GVG's 0..V-1 (its kinds), then the midpoints, then
    the waypoints; then the links, by cell, each followed by its reverse."""
    features = data["features"]
    ids = [f["properties"]["id"] for f in features]
    assert ids == list(range(len(ids)))
    kinds = [f["properties"]["metadata"]["kind"] for f in features if f["geometry"]["type"] == "Point"]
    v = gvg.graph.number_of_nodes()
    assert kinds[:v] == [gvg.graph.nodes[n]["kind"] for n in range(v)]
    assert kinds[v:] == sorted(kinds[v:])  # "midpoint" < "waypoint"
    links = [f["properties"] for f in features[len(kinds):]]
    assert all(f["geometry"]["type"] == "MultiLineString" for f in features[len(kinds):])
    cells = [p["metadata"]["cell"] for p in links]
    assert cells == sorted(cells)
    assert [(p["startid"], p["endid"]) for p in links[::2]] == [(p["endid"], p["startid"]) for p in links[1::2]]


def check_against_gvg(data, gvg_json, changed=()):
    """The route graph holds the GVG of gvg.json: its nodes where gvg.json
    has them (a node moved: its ``moved_from``), and, its chains
    contracted, both directions of every edge along its polyline (a loop:
    both directions of both halves), but for the cells ``changed``, whose
    polylines differ (:func:`check_cspace` checks those)."""
    nodes, paths = contract(data)
    metadata = {f["properties"]["id"]: f["properties"]["metadata"]
                for f in data["features"] if f["geometry"]["type"] == "Point"}
    for n in gvg_json["nodes"]:
        np.testing.assert_allclose(metadata[n["id"]].get("moved_from", nodes[n["id"]]), (n["x"], n["y"]),
                                   rtol=0, atol=1e-9)
    by_cell = {}
    for path in paths:
        by_cell.setdefault(path[4], []).append(path)
    cells = {e["id"] for e in gvg_json["edges"]}
    assert set(by_cell) <= cells and cells - set(by_cell) <= set(changed)
    for e in gvg_json["edges"]:
        if e["id"] in changed:
            continue
        directed = {(start, end, json.dumps(coords)) for start, end, coords, *_ in by_cell[e["id"]]}
        points = e["points"]
        if e["u"] is not None and e["u"] != e["v"]:
            assert directed == {(e["u"], e["v"], json.dumps(points)), (e["v"], e["u"], json.dumps(points[::-1]))}
            continue
        assert len(directed) == 4  # a loop: two halves, both directions
        for start, end, coords in directed:
            line = json.loads(coords)
            assert (end, start, json.dumps(line[::-1])) in directed
            assert line in (points[:len(line)], points[-len(line):], points[:len(line)][::-1],
                            points[-len(line):][::-1])
        costs = sorted(cost for _, _, _, cost, _, _ in by_cell[e["id"]])
        assert costs[0] + costs[2] == pytest.approx(e["length"], abs=1e-6)


def load_route_graph(data):
    """The route graph as an undirected networkx MultiGraph, by hand.

    Every directed edge is paired with its reverse (the same path back),
    which becomes one undirected edge (links alike, one each); every gap of
    ``data["gaps"]`` one edge between the nodes at its ends; then the
    chains are undone: each ``"waypoint"`` node, whose two edges are of one
    cell, is contracted into one edge between its neighbours; then the loop
    rule: each ``"midpoint"`` node, whose two edges both lead to one node
    u, is contracted into one loop at u. What is left should be the GVG's
    MultiGraph itself, anchors included.
    """
    graph = nx.MultiGraph()
    for f in data["features"]:
        p = f["properties"]
        if f["geometry"]["type"] == "Point":
            graph.add_node(p["id"], kind=p["metadata"]["kind"], xy=tuple(f["geometry"]["coordinates"]))
    back = {}
    for f in data["features"]:
        p = f["properties"]
        if f["geometry"]["type"] != "Point":
            back.setdefault((p["startid"], p["endid"], json.dumps(f["geometry"]["coordinates"])), []).append(p)
    for (s, e, coords), props in back.items():
        (line,) = json.loads(coords)
        mates = back[(e, s, json.dumps([line[::-1]]))]
        assert sorted(map(cost_and_metadata, props)) == sorted(map(cost_and_metadata, mates))
        if s < e:  # one undirected edge per pair (the validator refuses s == e)
            for p in props:
                graph.add_edge(s, e, cell=p["metadata"]["cell"])
    for g in data["gaps"]:
        assert (graph.nodes[g["startid"]]["xy"], graph.nodes[g["endid"]]["xy"]) == (tuple(g["from"]), tuple(g["to"]))
        graph.add_edge(g["startid"], g["endid"], cell=g["cell"])
    for w in [n for n, kind in graph.nodes(data="kind") if kind == "waypoint"]:
        (a, c1), (b, c2) = [(v, d["cell"]) for _, v, d in graph.edges(w, data=True)]
        assert c1 == c2 and w not in (a, b)
        graph.remove_node(w)
        graph.add_edge(a, b, cell=c1)
    for m in [n for n, kind in graph.nodes(data="kind") if kind == "midpoint"]:
        (u, _, c1), (u2, _, c2) = [(v, k, d["cell"]) for _, v, k, d in graph.edges(m, keys=True, data=True)]
        assert u == u2 and c1 == c2
        graph.remove_node(m)
        graph.add_edge(u, u, cell=c1)
    return graph


def same_graph(loaded, gvg, *, edge_id="cell"):
    """Isomorphic by the identity: the same nodes of the same kinds, and
    the same edges (end nodes and id). networkx's isomorphism test (VF2,
    too slow on the largest maps) confirms it on the smaller ones."""
    assert dict(loaded.nodes(data="kind")) == dict(gvg.graph.nodes(data="kind"))
    assert (sorted((min(u, v), max(u, v), d[edge_id]) for u, v, d in loaded.edges(data=True))
            == sorted((min(u, v), max(u, v), d["id"]) for u, v, d in gvg.graph.edges(data=True)))
    if gvg.graph.number_of_nodes() <= 200:
        assert nx.is_isomorphic(loaded, gvg.graph, node_match=lambda a, b: a["kind"] == b["kind"])


def pixels_of(xy, frame):
    """Fractional pixel (row, col) of world points (K, 2), from the map
    frame's formula x = x0 + (col + 0.5) r, y = y0 + (H - row - 0.5) r
    (the maps here have no yaw)."""
    assert frame.yaw == 0
    (x0, y0), r, height = frame.origin, frame.resolution, frame.shape[0]
    xy = np.asarray(xy, float).reshape(-1, 2)
    return np.column_stack([height - 0.5 - (xy[:, 1] - y0) / r, (xy[:, 0] - x0) / r - 0.5])


def whole_pixels(xy, frame):
    """The pixels (K, 2) of world points that are pixel centres."""
    rc = pixels_of(xy, frame)
    assert np.abs(rc - np.rint(rc)).max() < 1e-6
    return np.rint(rc).astype(int)


def chord_leaves(clear, a, b):
    """Whether the straight chord between fractional pixels a and b leaves
    ``clear``: of its samples every 0.25 px or closer (both ends included),
    one lies in a pixel (floor(row + 0.5), floor(col + 0.5)) off it."""
    n = int(np.ceil(np.hypot(*(b - a)) / 0.25)) + 1
    samples = np.floor(a + np.linspace(0, 1, n)[:, None] * (b - a) + 0.5).astype(int)
    inside = ((samples >= 0) & (samples < clear.shape)).all(axis=1)
    return not (inside.all() and clear[samples[:, 0], samples[:, 1]].all())


def touched(p, q):
    """The pixels whose closed squares the segment between the centres of
    pixels p and q meets: of the pixels in their box, those whose four
    corners are not all on one side of the segment's line (the separating
    axis test, exact in half pixels)."""
    (r0, c0), (r1, c1) = p, q
    pixels = []
    for r in range(min(r0, r1), max(r0, r1) + 1):
        for c in range(min(c0, c1), max(c0, c1) + 1):
            sides = [(r1 - r0) * (2 * (c - c0) + dc) - (c1 - c0) * (2 * (r - r0) + dr)
                     for dr in (-1, 1) for dc in (-1, 1)]
            if min(sides) <= 0 <= max(sides):
                pixels.append((r, c))
    return pixels


def step_out(clear, p, q):
    """Whether the step between pixels p and q of a polyline leaves
    ``clear``: a pixel it touches is not clear."""
    return not all(clear[x] for x in touched(p, q))


def distinct(pixels):
    """The pixels (K, 2) without repeats in a row (a GVG's node repeats its path's end pixel)."""
    pixels = np.asarray(pixels)
    return pixels[np.r_[True, (np.diff(pixels, axis=0) != 0).any(axis=1)]]


def forced(clear, piece, frame):
    """Whether a link's piece is one step out of ``clear`` (that nothing goes round)."""
    rc = distinct(whole_pixels(piece, frame)).tolist()
    return len(rc) == 2 and step_out(clear, tuple(rc[0]), tuple(rc[1]))


def go_round(pixels, clear, detour):
    """A pixel polyline as the route graph should follow it, as its pieces
    (lists of pixels) between its gaps and the gaps (pairs of pixels):
    every stretch of steps out of ``clear`` replaced by ``detour``'s path
    if both its ends are clear and it gives one, else, with a detour, a gap
    between its ends; without one, the stretch stays."""
    pixels = [tuple(int(i) for i in p) for p in pixels]
    out = [step_out(clear, p, q) for p, q in zip(pixels, pixels[1:])]
    pieces, gaps, k = [pixels[:1]], [], 0
    while k < len(out):
        b = k + 1
        while out[k] and b < len(out) and out[b]:
            b += 1  # the stretch out runs from vertex k to vertex b
        path = detour(pixels[k], pixels[b]) if out[k] and detour and clear[pixels[k]] and clear[pixels[b]] else None
        if out[k] and detour and path is None:
            gaps.append((pixels[k], pixels[b]))
            pieces.append([pixels[b]])
        else:
            pieces[-1] += pixels[k + 1:b + 1] if path is None else [tuple(int(i) for i in p) for p in path[1:]]
        k = b
    return pieces, gaps


def bfs_detour(clear):
    """A detour for route_graph: a shortest path (breadth first) of
    8-neighbour steps between clear pixels, none past a corner off clear, or
    None if clear does not join the two pixels. ``detour.calls`` lists the
    pixel pairs it was asked for."""
    pieces, _ = ndi.label(clear)  # 4-connected: what those steps join

    def detour(a, b):
        detour.calls.append((a, b))
        if not pieces[a] or pieces[a] != pieces[b]:
            return None
        came = {a: a}
        queue = deque([a])
        while b not in came:
            r, c = queue.popleft()
            for dr, dc in STEPS:
                q = (r + dr, c + dc)
                if (q not in came and 0 <= q[0] < clear.shape[0] and 0 <= q[1] < clear.shape[1]
                        and clear[q] and clear[r, q[1]] and clear[q[0], c]):
                    came[q] = (r, c)
                    queue.append(q)
        path = [b]
        while path[-1] != a:
            path.append(came[path[-1]])
        return np.array(path[::-1])

    detour.calls = []
    return detour


def nearest_clear(clear, pixel):
    """The pixel of ``clear`` nearest ``pixel`` (between centres), ties to
    the lowest row, then column: a brute force over all of them."""
    candidates = np.argwhere(clear)
    sq = ((candidates - pixel) ** 2).sum(axis=1)
    ties = candidates[sq == sq.min()]
    return ties[np.lexsort((ties[:, 1], ties[:, 0]))[0]]


def check_cspace(data, gvg, clear, detour=None):
    """The route graph of ``route_graph(gvg, clear=clear, detour=detour)``.

    Its chains contracted and its gaps put back, it is the GVG. Every node
    (no waypoint) whose pixel is off ``clear`` has moved to the nearest
    pixel of ``clear`` (:func:`nearest_clear`), its ``moved_from`` where
    the GVG has it. Along every GVG edge (every half of a loop), from and to
    the moved nodes, it follows the polyline with its stretches out of
    ``clear`` gone round where ``detour`` joins their ends, else cut, with
    a detour (:func:`go_round`): the file's gaps, in order, whose two ends
    are not in one 4-connected piece of ``clear`` (or off it). With a
    detour every link's chord stays in clear (:func:`chord_leaves`);
    without one, every step left out of clear is a link of its own and
    every other link's chord stays in clear. And no waypoint could go (the
    chord that would replace its two links is not clear by the definition,
    :func:`gvgraster._raster.segments_clear`). Returns the cells whose
    polylines are not the GVG's.
    """
    frame = gvg.frame
    nodes, paths = contract(data)
    check_ids(data, gvg)
    same_graph(load_route_graph(data), gvg)
    metadata = {f["properties"]["id"]: f["properties"]["metadata"]
                for f in data["features"] if f["geometry"]["type"] == "Point"}
    was, now = {}, {}  # the pixel of every node but the waypoints in the GVG, in the route graph
    for n, meta in metadata.items():
        if meta["kind"] == "waypoint":
            continue
        (was[n],), (now[n],) = whole_pixels(meta.get("moved_from", nodes[n]), frame), whole_pixels(nodes[n], frame)
        if n < gvg.graph.number_of_nodes():
            np.testing.assert_allclose(meta.get("moved_from", nodes[n]), gvg.graph.nodes[n]["xy"], rtol=0, atol=1e-9)
        if clear[tuple(was[n])] or not clear.any():
            assert "moved_from" not in meta, f"node {n} moved"
            continue
        assert "moved_from" in meta and clear[tuple(now[n])], f"node {n} off clear"
        np.testing.assert_array_equal(now[n], nearest_clear(clear, was[n]))
        assert meta["radius"] == pytest.approx(np.sqrt(gvg.sqdist_p[now[n][0] + 1, now[n][1] + 1]) * gvg.resolution)

    def end(n):  # a path's end: its node, or "gap" at a gap's waypoint
        return "gap" if metadata[n]["kind"] == "waypoint" else n

    got, changed, joints = {}, set(), []
    for start, stop, coords, _, cell, pieces in paths:
        line = tuple(map(tuple, whole_pixels(coords, frame).tolist()))
        got.setdefault(cell, set()).add((end(start), end(stop), line))
        for piece in pieces:
            if detour is not None or not forced(clear, piece, frame):
                rc = distinct(whole_pixels(piece, frame)).tolist()
                assert not any(step_out(clear, tuple(p), tuple(q)) for p, q in zip(rc, rc[1:])), \
                    f"cell {cell}: a step out of clear inside a link"
                assert not chord_leaves(clear, *pixels_of([piece[0], piece[-1]], frame)), f"cell {cell}: {piece}"
        joints += [(one[0], two[-1]) for one, two in zip(pieces, pieces[1:])  # joined at a waypoint
                   if not (forced(clear, one, frame) or forced(clear, two, frame))]
    if joints:
        ends = whole_pixels(np.reshape(joints, (-1, 2)), frame).astype(float)
        assert not segments_clear(clear, ends[0::2], ends[1::2]).any(), "a waypoint too many"
    edges = sorted(gvg.graph.edges(data=True), key=lambda e: e[2]["id"])
    loops = [d["id"] for u, v, d in edges if u == v]
    gaps = []
    for u, v, d in edges:
        rc = [tuple(p) for p in whole_pixels(d["points"], frame).tolist()]
        halves = [(u, v, rc)]
        if u == v:  # cut at the midpoint, the loop's in the order of the loops' ids
            m = gvg.graph.number_of_nodes() + loops.index(d["id"])
            mid = rc.index(tuple(was[m]), 1)
            halves = [(u, m, rc[:mid + 1]), (m, u, rc[mid:])]
        wanted = set()
        for s, e, line in halves:
            moved = [[tuple(now[n])] if (was[n] != now[n]).any() else [] for n in (s, e)]
            pieces, cut = go_round(moved[0] + line + moved[1], clear, detour)
            one = [len(distinct(piece)) == 1 for piece in pieces]  # no link: its end a gap's
            if one == [True]:  # the ends moved onto one pixel, nothing between
                cut = [(pieces[0][0], pieces[0][0])]
            gaps += [(d["id"], s if k == 0 and one[0] else "gap", e if k == len(cut) - 1 and one[-1] else "gap",
                      a, b) for k, (a, b) in enumerate(cut)]
            for k, piece in enumerate(pieces):
                if not one[k]:
                    a, b = s if k == 0 else "gap", e if k == len(pieces) - 1 else "gap"
                    wanted |= {(a, b, tuple(piece)), (b, a, tuple(piece[::-1]))}
            if pieces != [line]:
                changed.add(d["id"])
        assert got.get(d["id"], set()) == wanted, f"cell {d['id']}"
    assert [(g["cell"], end(g["startid"]), end(g["endid"]),
             *map(tuple, whole_pixels([g["from"], g["to"]], frame).tolist())) for g in data["gaps"]] == gaps
    pieces4, _ = ndi.label(clear)  # 4-connected, what a detour's steps join
    for *_, a, b in gaps:  # nothing joins its ends, or they are one pixel (a link of length 0)
        assert detour is not None and (not clear[a] or not clear[b] or pieces4[a] != pieces4[b] or a == b)
    return changed


def cspace(gvg, radius):
    """The pixels where a robot of ``radius`` (world units) may stand: free,
    at least ``radius`` from the nearest blocked pixel."""
    return gvg.free & (gvg.sqdist_p[1:-1, 1:-1] * gvg.resolution ** 2 >= radius ** 2)


def hand_gvg(free, paths):
    """A GVG by hand on ``free``: an edge along each pixel path (8-connected),
    between nodes (of kind "end", numbered in raster order) at its first and
    last pixels; resolution 0.5 and origin (1, 2), a frame that is no identity."""
    frame = Frame(free.shape, 0.5, (1.0, 2.0))
    sqdist_p = np.rint(ndi.distance_transform_edt(np.pad(free, 1)) ** 2).astype(np.int32)
    ends = sorted({tuple(p[k]) for p in paths for k in (0, -1)})
    graph = nx.MultiGraph()
    for n, (r, c) in enumerate(ends):
        graph.add_node(n, kind="end", pixel=(r, c), xy=tuple(frame.centres([r], [c])[0]),
                       radius=float(np.sqrt(sqdist_p[r + 1, c + 1]) * 0.5), closest=[])
    for eid, path in enumerate(paths, start=1):
        path = np.asarray(path)
        if ends.index(tuple(path[0])) > ends.index(tuple(path[-1])):
            path = path[::-1]  # from u to v, u < v, as the GVG's edges run
        points = frame.centres(path[:, 0], path[:, 1])
        graph.add_edge(ends.index(tuple(path[0])), ends.index(tuple(path[-1])), key=eid, id=eid,
                       pixels=path[1:-1], points=points, length=float(np.hypot(*np.diff(points, axis=0).T).sum()),
                       obstacles=(0, 0), loop=False)
    return GVG(free=free, n_obstacles=1, graph=graph, resolution=0.5, origin=(1.0, 2.0), obstacles_p=None,
               sqdist_p=sqdist_p, feature_p=None, near_p=None, band_p=None, edge_labels_p=None)


def chain_of(data, gvg):
    """The pixels of the nodes along the chain of a route graph of one edge, from node 0."""
    (pieces,) = [path[5] for path in contract(data)[1] if path[0] == 0]
    return [tuple(p) for p in whole_pixels([piece[0] for piece in pieces] + [pieces[-1][-1]], gvg.frame).tolist()]


def fewest_by_brute_force(clear, pixels):
    """The fewest vertices of a pixel polyline, its ends included, whose
    chords are all clear by segments_clear: every subset tried, smallest first."""
    pixels = np.asarray(pixels, float)
    n = len(pixels)
    i, j = np.triu_indices(n, 1)
    ok = np.zeros((n, n), bool)
    ok[i, j] = segments_clear(clear, pixels[i], pixels[j])
    for size in range(2, n + 1):
        for inner in itertools.combinations(range(1, n - 1), size - 2):
            chain = (0, *inner, n - 1)
            if all(ok[a, b] for a, b in zip(chain, chain[1:])):
                return size


def check_graphml(path, gvg):
    """gvg.graphml read back by networkx: the GVG's MultiGraph with equal
    attribute values (clearance against its own definition)."""
    back = nx.read_graphml(path, node_type=int, edge_key_type=int, force_multigraph=True)
    assert isinstance(back, nx.MultiGraph)
    same_graph(back, gvg, edge_id="id")
    for n, d in gvg.graph.nodes(data=True):
        b = back.nodes[n]
        assert (b["x"], b["y"], b["radius"], b["kind"]) == (d["xy"][0], d["xy"][1], d["radius"], d["kind"])
    clearance = np.sqrt(gvg.sqdist_p[1:-1, 1:-1]) * gvg.resolution
    mine = {k: (u, v, d) for u, v, k, d in back.edges(keys=True, data=True)}
    assert sorted(mine) == [d["id"] for d in gvg.edges()]
    for u, v, d in gvg.graph.edges(data=True):
        bu, bv, b = mine[d["id"]]
        assert {bu, bv} == {u, v} and b["id"] == d["id"] and b["length"] == d["length"]
        assert tuple(json.loads(b["obstacles"])) == tuple(d["obstacles"])
        np.testing.assert_array_equal(json.loads(b["points"]), d["points"])
        along = clearance[d["pixels"][:, 0], d["pixels"][:, 1]]
        assert (b["clearance_min"], b["clearance_median"]) == pytest.approx((along.min(), np.median(along)))


def write_and_check(map_gvg, folder):
    """The files of a map's GVG: the route graph, on the map's C-space with
    its detours (as :func:`gvgraster.results.write_gvg_files` writes it), and
    the default one (the free pixels, no detours) hold gvg.json's GVG;
    gvg.graphml is the GVG. The two JSON files, whose point lists the
    writer writes by its compiled loop, are json's text of the plain data."""
    write_gvg_files(folder, map_gvg, figures=False)
    gvg_json = json.loads((folder / "gvg.json").read_text())
    data = json.loads((folder / "route_graph.geojson").read_text())
    cspace = map_gvg.cspace
    data_of = {"gvg.json": gvg_to_dict(map_gvg.gvg),
               "route_graph.geojson": route_graph(map_gvg.gvg, clear=cspace.mask, detour=cspace.detour)}
    for name, content in data_of.items():
        assert (folder / name).read_text() == json.dumps(content, separators=(",", ":")) + "\n", name
    check_against_gvg(data, gvg_json, check_cspace(data, map_gvg.gvg, cspace.mask, cspace.detour))
    plain = route_graph(map_gvg.gvg)
    check_against_gvg(plain, gvg_json, check_cspace(plain, map_gvg.gvg, map_gvg.gvg.free))
    check_graphml(folder / "gvg.graphml", map_gvg.gvg)
    return data


def check_cspaces(gvg, radii):
    """The route graphs on the C-spaces of robots of these radii (world
    units), without detours and with :func:`bfs_detour` (refused where no
    piece of the C-space has two pixels: every stretch a gap)."""
    for radius in radii:
        clear = cspace(gvg, radius)
        check_cspace(route_graph(gvg, clear=clear), gvg, clear)
        detour = bfs_detour(clear)
        pieces, _ = ndi.label(clear)
        if np.bincount(pieces.ravel())[1:].max(initial=0) <= 1:  # no clear chord between two pixels: no link
            with pytest.raises(NoGVGError, match="no stretch of the GVG can be driven in clear"):
                route_graph(gvg, clear=clear, detour=detour)
        else:
            check_cspace(route_graph(gvg, clear=clear, detour=detour), gvg, clear, detour)


@pytest.mark.parametrize("criterion", ["strict", "auto"])
@pytest.mark.parametrize("name", sorted(p.stem for p in MAPS.glob("*.png")))
def test_bundled_maps(name, criterion, tmp_path):
    occupancy = read_occupancy(MAPS / f"{name}.png", defaults("gvg"))
    map_gvg = build_map_gvg(occupancy, gvg=criterion, connected=False)
    write_and_check(map_gvg, tmp_path)
    check_cspaces(map_gvg.gvg, [3 * occupancy.resolution, 6 * occupancy.resolution])


def test_single_hole_gets_its_anchor_a_midpoint_and_a_waypoint_on_each_half(tmp_path):
    map_gvg = build_map_gvg(read_occupancy(MAPS / "single_hole.png", defaults("gvg")))
    data = write_and_check(map_gvg, tmp_path)
    gvg = map_gvg.gvg
    kinds = [f["properties"]["metadata"]["kind"] for f in data["features"] if f["geometry"]["type"] == "Point"]
    assert kinds == ["anchor", "midpoint", "waypoint", "waypoint"]
    assert [f["properties"]["id"] for f in data["features"]] == list(range(12))
    for _, _, coords, *_ in contract(data)[1]:  # each half curves round the hole, which its chord crosses
        assert chord_leaves(gvg.free, *pixels_of([coords[0], coords[-1]], gvg.frame))


def test_t_junction_ids(tmp_path):
    data = write_and_check(build_map_gvg(read_occupancy(MAPS / "t_junction.png", defaults("gvg"))), tmp_path)
    kinds = [f["properties"]["metadata"]["kind"] for f in data["features"] if f["geometry"]["type"] == "Point"]
    assert kinds == ["junction"] * 4 + ["waypoint"] * 2
    edges = [f["properties"] for f in data["features"] if f["geometry"]["type"] != "Point"]
    cells = [1, 1, 2, 2, 3, 3, 3, 3, 4, 4, 5, 5, 5, 5, 6, 6]  # edges 3 and 5 bend, at a waypoint each
    assert [(p["id"], p["metadata"]["cell"]) for p in edges] == [(6 + i, c) for i, c in enumerate(cells)]


def test_a_graph_without_edges_is_refused():
    gvg = build_map_gvg(read_occupancy(MAPS / "t_junction.png", defaults("gvg"))).gvg
    with pytest.raises(NoGVGError, match="at least one node and one edge"):
        route_graph(dataclasses.replace(gvg, graph=nx.MultiGraph()))


def test_a_clear_mask_of_another_shape_is_refused():
    gvg = build_map_gvg(read_occupancy(MAPS / "t_junction.png", defaults("gvg"))).gvg
    with pytest.raises(ValueError, match=r"clear must be a mask of the map's shape \(120, 160\); got shape \(3, 4\)"):
        route_graph(gvg, clear=np.ones((3, 4), bool))


def test_an_l_corridor_bends_at_one_waypoint():
    free = np.zeros((20, 30), bool)
    free[2:7, 2:28] = free[2:18, 23:28] = True  # arms 5 px wide, rows 2-6 and columns 23-27
    path = [(4, c) for c in range(3, 26)] + [(r, 25) for r in range(5, 17)]
    gvg = hand_gvg(free, [path])
    data = route_graph(gvg)
    check_cspace(data, gvg, free)
    assert chord_leaves(free, np.array([4.0, 3]), np.array([16.0, 25]))  # the chord cuts the inner corner
    chain = chain_of(data, gvg)  # so one node more, near the bend, whence both ends are in sight
    assert len(chain) == 3 == fewest_by_brute_force(free, path) and chain[0] == (4, 3) and chain[-1] == (16, 25)
    assert chain[1][0] >= 3 and chain[1][1] >= 22
    assert [f["properties"]["metadata"]["kind"] for f in data["features"][:3]] == ["end", "end", "waypoint"]


def test_a_u_corridor_needs_a_waypoint_at_each_bend():
    free = np.zeros((24, 30), bool)
    free[2:7, 2:28] = free[2:22, 23:28] = free[17:22, 2:28] = True
    path = [(4, c) for c in range(3, 26)] + [(r, 25) for r in range(5, 20)] + [(19, c) for c in range(24, 2, -1)]
    gvg = hand_gvg(free, [path])
    data = route_graph(gvg)
    check_cspace(data, gvg, free)
    # no vertex of the right arm sees both ends, on the left of the top and bottom arms: two waypoints
    assert len(chain_of(data, gvg)) == 4 == fewest_by_brute_force(free, path)


def test_a_curve_round_a_disc_gets_the_fewest_waypoints():
    rows, cols = np.mgrid[:25, :25]
    free = (rows - 12) ** 2 + (cols - 12) ** 2 > 16  # a disc of radius 4
    angle = np.linspace(np.pi, 0, 400)
    arc = np.rint(np.c_[12 - 7 * np.sin(angle), 12 + 7 * np.cos(angle)]).astype(int)
    path = arc[np.r_[True, (np.diff(arc, axis=0) != 0).any(axis=1)]]  # 8-connected, over the top
    gvg = hand_gvg(free, [path])
    data = route_graph(gvg)
    check_cspace(data, gvg, free)
    assert chord_leaves(free, *path[[0, -1]].astype(float))  # the chord crosses the disc
    assert len(chain_of(data, gvg)) == fewest_by_brute_force(free, path) > 2


def corridor():
    """A corridor 31 pixels long, rows 2-10 free: free, and a copy to block pixels of as ``clear``."""
    free = np.zeros((13, 31), bool)
    free[2:11] = True
    return free, free.copy()


def point_features(data, gvg):
    """The Point features by id: (pixel, metadata)."""
    return {f["properties"]["id"]: (tuple(whole_pixels(f["geometry"]["coordinates"], gvg.frame)[0].tolist()),
                                    f["properties"]["metadata"])
            for f in data["features"] if f["geometry"]["type"] == "Point"}


def centre(gvg, pixel):
    """The world coordinates of a pixel's centre, as the route graph writes them."""
    return [round(float(v), 9) for v in gvg.frame.centres([pixel[0]], [pixel[1]])[0]]


@pytest.mark.parametrize("detoured", [False, True])
def test_a_stretch_out_of_clear_goes_round_if_a_detour_can(detoured):
    free, clear = corridor()
    clear[5:8, 12:16] = False  # a blob on its middle row
    path = [(6, c) for c in range(1, 30)]
    gvg = hand_gvg(free, [path])
    detour = bfs_detour(clear) if detoured else None
    data = route_graph(gvg, clear=clear, detour=detour)
    chain = chain_of(data, gvg)
    if detoured:
        assert detour.calls == [((6, 11), (6, 16))]  # the stretch out, between its clear ends
        (line,), gaps = go_round(path, clear, detour)
        assert gaps == [] and len(line) > len(path) and len(chain) == fewest_by_brute_force(clear, line)
        assert not any(chord_leaves(clear, np.array(a, float), np.array(b, float)) for a, b in zip(chain, chain[1:]))
    else:  # every vertex of the stretch a node, joined step by step
        assert chain == [(6, 1), (6, 11), (6, 12), (6, 13), (6, 14), (6, 15), (6, 16), (6, 29)]
    assert data["gaps"] == []
    check_cspace(data, gvg, clear, detour)


@pytest.mark.parametrize("detoured", [False, True])
def test_a_stretch_that_nothing_joins_is_a_gap_with_a_detour_and_stays_without(detoured):
    free, clear = corridor()
    clear[:, 12:16] = False  # across the corridor: clear does not join its two sides
    gvg = hand_gvg(free, [[(6, c) for c in range(1, 30)], [(8, c) for c in range(13, 30)]])
    detour = bfs_detour(clear) if detoured else None
    data = route_graph(gvg, clear=clear, detour=detour)
    if detoured:
        assert detour.calls == [((6, 11), (6, 16)), ((8, 11), (8, 16))]
    check_cspace(data, gvg, clear, detour)
    nodes = point_features(data, gvg)
    # node 2, the end (8, 13) in the band, moves to the nearest clear pixel: 2 to the left, 3 to the right;
    # its radius 3 pixels of 0.5, to row 11
    assert nodes[2] == ((8, 11), {"kind": "end", "radius": 1.5, "moved_from": centre(gvg, (8, 13))})
    pixels = {pixel for pixel, _ in nodes.values()}
    if detoured:  # cut where the band is, no link across it; the moved end keeps none
        assert data["gaps"] == [
            {"cell": 1, "startid": 4, "endid": 5, "from": centre(gvg, (6, 11)), "to": centre(gvg, (6, 16))},
            {"cell": 2, "startid": 2, "endid": 6, "from": centre(gvg, (8, 11)), "to": centre(gvg, (8, 16))}]
        assert pixels == {(6, 1), (6, 11), (6, 16), (6, 29), (8, 11), (8, 16), (8, 29)}
        links = [(nodes[f["properties"]["startid"]][0], nodes[f["properties"]["endid"]][0])
                 for f in data["features"] if f["geometry"]["type"] != "Point"]
        assert sorted(set(links)) == sorted({((6, 1), (6, 11)), ((6, 11), (6, 1)), ((6, 16), (6, 29)),
                                             ((6, 29), (6, 16)), ((8, 16), (8, 29)), ((8, 29), (8, 16))})
    else:  # every vertex of the stretches a node, joined step by step: nothing is known of a way round
        assert data["gaps"] == []
        assert pixels == {(6, 1), (6, 29), (8, 29), (8, 11), *((6, c) for c in range(11, 17)),
                          *((8, c) for c in range(13, 17))}


@pytest.mark.parametrize("detoured", [False, True])
def test_a_node_off_clear_moves_to_the_nearest_clear_pixel_and_a_detour_joins_it(detoured):
    free, clear = corridor()
    clear[5:10, 0:5] = False  # a blob round the end (6, 1)
    gvg = hand_gvg(free, [[(6, c) for c in range(1, 30)]])
    detour = bfs_detour(clear) if detoured else None
    data = route_graph(gvg, clear=clear, detour=detour)
    if detoured:  # from the moved pixel to the first clear vertex, (6, 5)
        assert detour.calls == [((4, 1), (6, 5))]
    check_cspace(data, gvg, clear, detour)
    nodes = point_features(data, gvg)
    # (4, 1) is 2 up; (4, 0) and (4, 2) are sqrt(5) away, (6, 5) 4; 2 from the frame, 3 from row 1
    assert nodes[0] == ((4, 1), {"kind": "end", "radius": 1.0, "moved_from": centre(gvg, (6, 1))})
    assert nodes[1] == ((6, 29), {"kind": "end", "radius": 1.0})
    (_, _, coords, *_), = [path for path in contract(data)[1] if path[0] == 0]
    line = [tuple(p) for p in whole_pixels(coords, gvg.frame).tolist()]
    if detoured:  # round the blob
        assert line[:line.index((6, 5)) + 1] == [tuple(p) for p in bfs_detour(clear)((4, 1), (6, 5)).tolist()]
        chain = chain_of(data, gvg)
        assert not any(chord_leaves(clear, np.array(a, float), np.array(b, float)) for a, b in zip(chain, chain[1:]))
    else:  # the step to (6, 1) and on out of clear, node by node
        assert chain_of(data, gvg) == [(4, 1), (6, 1), (6, 2), (6, 3), (6, 4), (6, 5), (6, 29)]
    assert line[-1] == (6, 29) and data["gaps"] == []


@pytest.mark.parametrize("upper, nearest", [(True, (3, 15)), (False, (6, 12))])
def test_a_tie_between_nearest_clear_pixels_goes_to_the_lowest_row_then_column(upper, nearest):
    free, clear = corridor()
    rows, cols = np.mgrid[:13, :31]
    clear &= (rows - 6) ** 2 + (cols - 15) ** 2 >= 9  # (3, 15), (6, 12), (6, 18), (9, 15) are 3 from (6, 15)
    clear[:6] &= upper  # without the upper half: (6, 12) and (6, 18)
    gvg = hand_gvg(free, [[(6, c) for c in range(15, 30)]])
    detour = bfs_detour(clear)
    data = route_graph(gvg, clear=clear, detour=detour)
    check_cspace(data, gvg, clear, detour)
    assert point_features(data, gvg)[0][0] == nearest


def test_a_node_moves_to_the_nearest_clear_pixel_not_the_nearest_in_a_square_round_it():
    free, clear = corridor()
    rows, cols = np.mgrid[:13, :31]
    clear &= (rows - 6) ** 2 + (cols - 15) ** 2 >= 32  # (2, 11), (2, 19), (10, 11), (10, 19): 4 rows, 4 columns off
    clear[6, 20] = True  # 5 columns off (6, 15): nearer, out of the square of the others
    gvg = hand_gvg(free, [[(6, c) for c in range(15, 30)]])
    detour = bfs_detour(clear)
    data = route_graph(gvg, clear=clear, detour=detour)
    check_cspace(data, gvg, clear, detour)
    assert point_features(data, gvg)[0][0] == (6, 20)
    assert chain_of(data, gvg)[0] == (6, 20)  # its stretch out, (6, 20) to (6, 15) and back to (6, 20), is gone


def test_an_edge_whose_ends_moved_onto_one_pixel_is_a_gap():
    free, clear = corridor()
    clear[4:11, 0:6] = False
    # (6, 2) and (7, 2) move to (3, 2): 3 and 4 above; (7, 2) ties with (7, 6), 4 to the right
    gvg = hand_gvg(free, [[(6, 2), (7, 2)], [(7, c) for c in range(2, 21)]])
    detour = bfs_detour(clear)
    data = route_graph(gvg, clear=clear, detour=detour)
    check_cspace(data, gvg, clear, detour)
    nodes = point_features(data, gvg)
    assert nodes[0][0] == nodes[1][0] == (3, 2)
    assert data["gaps"] == [{"cell": 1, "startid": 0, "endid": 1, "from": centre(gvg, (3, 2)),
                             "to": centre(gvg, (3, 2))}]
    assert {f["properties"]["metadata"]["cell"] for f in data["features"] if f["geometry"]["type"] != "Point"} == {2}


def test_a_route_graph_without_links_is_refused():
    free, clear = corridor()
    gvg = hand_gvg(free, [[(6, c) for c in range(1, 30)]])
    clear[:] = False  # every stretch a gap, with a detour
    with pytest.raises(NoGVGError, match="no stretch of the GVG can be driven in clear"):
        route_graph(gvg, clear=clear, detour=bfs_detour(clear))
    data = route_graph(gvg, clear=clear)  # without one, nothing moves (there is nowhere to) and it stays
    check_cspace(data, gvg, clear)
    assert len(chain_of(data, gvg)) == 29 and data["gaps"] == []


def test_a_detour_must_join_the_pixels_it_was_asked_for():
    free, clear = corridor()
    clear[5:8, 12:16] = False
    gvg = hand_gvg(free, [[(6, c) for c in range(1, 30)]])
    with pytest.raises(ValueError, match=r"detour\(\(6, 11\), \(6, 16\)\) must give a path from \(6, 11\) to "
                                         r"\(6, 16\); got one from \(6, 11\) to \(6, 17\)"):
        route_graph(gvg, clear=clear, detour=lambda a, b: np.array([a, (4, 14), (6, 17)]))


def random_walk(rng, clear, steps):
    """A self-avoiding walk of up to ``steps`` 8-neighbour steps between
    clear pixels, none past a corner off clear."""
    walk = [tuple(int(i) for i in np.argwhere(clear)[rng.integers(clear.sum())])]
    for _ in range(steps):
        r, c = walk[-1]
        onward = [(r + dr, c + dc) for dr, dc in STEPS
                  if 0 <= r + dr < clear.shape[0] and 0 <= c + dc < clear.shape[1] and (r + dr, c + dc) not in walk
                  and clear[r + dr, c + dc] and clear[r + dr, c] and clear[r, c + dc]]
        if not onward:
            break
        walk.append(onward[rng.integers(len(onward))])
    return walk


def test_the_fewest_nodes_against_a_brute_force():
    rng = np.random.default_rng(3)
    greedy_loses = 0
    for _ in range(300):
        clear = rng.random((9, 11)) > 0.25
        path = random_walk(rng, clear, 16)
        if len(path) < 6:
            continue
        gvg = hand_gvg(clear, [path])
        data = route_graph(gvg)
        check_cspace(data, gvg, clear)
        fewest = fewest_by_brute_force(clear, path)
        assert len(chain_of(data, gvg)) == fewest
        at, greedy = 0, 1  # the farthest clear vertex, again and again
        while at < len(path) - 1:
            ok = segments_clear(clear, np.repeat([path[at]], len(path) - at - 1, axis=0).astype(float),
                                np.asarray(path[at + 1:], float))
            at, greedy = at + 1 + np.flatnonzero(ok).max(), greedy + 1
        greedy_loses += greedy > fewest
    assert greedy_loses > 0  # the cases where the farthest vertex in sight is no way to the fewest


@pytest.mark.parametrize("radius", [0.0, 3.0])
def test_chords_are_walked_as_segments_clear_tests_them(radius):
    rng = np.random.default_rng(2)
    gvg = build_map_gvg(read_occupancy(MAPS / "rooms_doors.png", defaults("gvg"))).gvg
    clear = cspace(gvg, radius)
    room = ndi.distance_transform_edt(np.pad(clear, 1))
    pixels = np.argwhere(clear)
    a = pixels[rng.integers(len(pixels), size=4000)]
    b = np.where(rng.random((4000, 1)) < 0.5, pixels[rng.integers(len(pixels), size=4000)],
                 np.clip(a + rng.integers(-5, 6, size=(4000, 2)), 0, np.array(clear.shape) - 1))
    expected = segments_clear(clear, a.astype(float), b.astype(float))
    assert 0.1 < expected.mean() < 0.9
    np.testing.assert_array_equal(_chords_clear(clear, room, a, b), expected)


def cover_map_gvg(path):
    """A public map's GVG as ``cover`` builds it (criterion "auto", its cleaning)."""
    settings = defaults("cover")
    return build_map_gvg(read_occupancy(path, settings), gvg=settings["gvg"],
                         component=settings["component"], min_obstacle_area=settings["min_obstacle_area"],
                         spur_length=settings["spur_length"], robot_radius=settings["robot_radius"])


@pytest.mark.skipif(not PUBLIC.is_dir(), reason=f"{PUBLIC} is absent")
@pytest.mark.parametrize("path", FEW_PUBLIC)
def test_a_few_public_maps(path, tmp_path):
    map_gvg = cover_map_gvg(PUBLIC / path)
    write_and_check(map_gvg, tmp_path)
    check_cspaces(map_gvg.gvg, [defaults("cover")["robot_radius"], 4 * map_gvg.gvg.resolution])
    graph = map_gvg.gvg.graph
    if path == "movingai/den520d.map":  # the loop rule at a junction, not only at an anchor
        assert any(u == v and graph.nodes[u]["kind"] == "junction" for u, v in graph.edges())


@pytest.mark.slow
@pytest.mark.skipif(not PUBLIC.is_dir(), reason=f"{PUBLIC} is absent")
@pytest.mark.parametrize("path", public_maps(), ids=lambda p: str(p.relative_to(PUBLIC)))
def test_every_public_map(path, tmp_path):
    if path.name == "empty_room.yaml":  # names empty.pgm: its own name is read, with a warning
        with pytest.warns(GvgrasterWarning, match="own name"):
            map_gvg = cover_map_gvg(path)
    else:
        map_gvg = cover_map_gvg(path)
    write_and_check(map_gvg, tmp_path)
    check_cspaces(map_gvg.gvg, [defaults("cover")["robot_radius"], 4 * map_gvg.gvg.resolution])


@pytest.mark.skipif(not PUBLIC.is_dir(), reason=f"{PUBLIC} is absent")
@pytest.mark.parametrize("path", SPECKS_PUBLIC)
def test_nodes_on_specks_move_and_every_chord_keeps_off_the_walls(path, tmp_path):
    """The route graph as cover writes it (on the C-space, with its detours):
    of its chords none through a blocked pixel of the map as read (specks
    included), none nearer to one than robot_radius less a pixel (what
    tests/drivecheck.py counts), by :func:`chord_leaves` on the map's own
    distance transform."""
    map_gvg = cover_map_gvg(PUBLIC / path)
    data = write_and_check(map_gvg, tmp_path)
    frame, free = map_gvg.gvg.frame, map_gvg.occupancy.free
    clearance = ndi.distance_transform_edt(np.pad(free, 1))[1:-1, 1:-1] * frame.resolution  # the outside blocked
    far = clearance >= defaults("cover")["robot_radius"] - frame.resolution - 1e-9
    nodes = {f["properties"]["id"]: f["geometry"]["coordinates"] for f in data["features"]
             if f["geometry"]["type"] == "Point"}
    chords = [pixels_of([nodes[f["properties"]["startid"]], nodes[f["properties"]["endid"]]], frame)
              for f in data["features"] if f["geometry"]["type"] != "Point"]
    assert chords and not [c for c in chords if chord_leaves(free, *c)], "through walls"
    assert not [c for c in chords if chord_leaves(far, *c)], "too close"
    assert any("moved_from" in f["properties"]["metadata"] for f in data["features"])
