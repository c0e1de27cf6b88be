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

from gvgraster.cspace import segments_clear
from gvgraster.exceptions import GvgrasterWarning, NoGVGError
from gvgraster.files import write_gvg_files
from gvgraster.frame import Frame
from gvgraster.gvg import GVG
from gvgraster.pipeline import build_map_gvg, read_occupancy
from gvgraster.route_graph import _chords_clear, route_graph
from gvgraster.settings import defaults
from references import MAPS, PUBLIC, public_maps

UINT_MAX = 2 ** 32 - 1
TRIGGERS = ("NODE", "ON_ENTER", "ON_EXIT")  # NLOHMANN_JSON_SERIALIZE_ENUM(OperationTrigger) in the loader's header
FEW_PUBLIC = ["movingai/room-64-64-8.map", "rtv-Stage/simple_rooms.png", "movingai/den520d.map",
              "ros-planning-navigation_tutorials/lse_arena.yaml"]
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
    cost, its piece's length, and metadata), and a waypoint exactly two
    neighbours, both through links of one cell. Returns the node
    coordinates by id and every directed path that runs from a node that
    is no waypoint through waypoints only to the next one that is none:
    ``(start, end, coordinates, cost, cell, pieces)``, with ``pieces`` the
    coordinates of its links in order.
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
        assert [(b["cost"], b["metadata"]) for b in back] == [(p["cost"], p["metadata"])]
    for n in (n for n, kind in kinds.items() if kind == "waypoint"):
        out = [f["properties"] for f in leaving[n]]
        assert len(out) == 2 and out[0]["endid"] != out[1]["endid"]
        assert out[0]["metadata"]["cell"] == out[1]["metadata"]["cell"]
    paths, passed = [], set()
    for f in edges:
        if kinds[f["properties"]["startid"]] == "waypoint":
            continue
        chain = [f]
        while kinds[chain[-1]["properties"]["endid"]] == "waypoint":
            here, came = chain[-1]["properties"]["endid"], chain[-1]["properties"]["startid"]
            passed.add(here)
            (onward,) = [g for g in leaving[here] if g["properties"]["endid"] != came]
            chain.append(onward)
        pieces = [g["geometry"]["coordinates"][0] for g in chain]
        coords = pieces[0] + [xy for piece in pieces[1:] for xy in piece[1:]]
        paths.append((f["properties"]["startid"], chain[-1]["properties"]["endid"], coords,
                      sum(g["properties"]["cost"] for g in chain), f["properties"]["metadata"]["cell"], pieces))
    assert passed == {n for n, kind in kinds.items() if kind == "waypoint"}
    return nodes, paths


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


def check_against_gvg(data, gvg_json, detoured=()):
    """The route graph holds the GVG of gvg.json: its nodes where gvg.json
    has them, and, its chains contracted, both directions of every edge
    along its polyline (a loop: both directions of both halves), but for
    the polylines of the cells ``detoured`` (:func:`check_cspace` checks
    those)."""
    nodes, paths = contract(data)
    for n in gvg_json["nodes"]:
        np.testing.assert_allclose(nodes[n["id"]], (n["x"], n["y"]), rtol=0, atol=1e-9)
    by_cell = {}
    for path in paths:
        by_cell.setdefault(path[4], []).append(path)
    assert sorted(by_cell) == [e["id"] for e in gvg_json["edges"]]
    for e in gvg_json["edges"]:
        directed = {(start, end, json.dumps(coords)) for start, end, coords, *_ in by_cell[e["id"]]}
        points = e["points"]
        if e["id"] in detoured:
            assert len(directed) == (2 if e["u"] is not None and e["u"] != e["v"] else 4)
            continue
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
    which becomes one undirected edge; then the chains are undone: each
    ``"waypoint"`` node, whose two edges are of one cell, is contracted
    into one edge between its neighbours; then the loop rule: each
    ``"midpoint"`` node, whose two edges both lead to one node u, is
    contracted into one loop at u. What is left should be the GVG's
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
        assert len(props) == len(mates) == 1
        if s < e:  # one undirected edge per pair (the validator refuses s == e)
            graph.add_edge(s, e, cell=props[0]["metadata"]["cell"])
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
    """A pixel polyline as the route graph should follow it: every stretch
    of steps out of ``clear`` replaced by ``detour``'s path if both its ends
    are clear and it gives one."""
    pixels = [tuple(int(i) for i in p) for p in pixels]
    out = [step_out(clear, p, q) for p, q in zip(pixels, pixels[1:])]
    result, k = pixels[:1], 0
    while k < len(out):
        b = k + 1
        while out[k] and b < len(out) and out[b]:
            b += 1  # the stretch out runs from vertex k to vertex b
        path = detour(pixels[k], pixels[b]) if out[k] and detour and clear[pixels[k]] and clear[pixels[b]] else None
        result += pixels[k + 1:b + 1] if path is None else [tuple(int(i) for i in p) for p in path[1:]]
        k = b
    return result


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


def check_cspace(data, gvg, clear, detour=None):
    """The route graph of ``route_graph(gvg, clear=clear, detour=detour)``.

    Its chains contracted, it is the GVG; along every GVG edge (every half
    of a loop) it follows the polyline with its stretches out of ``clear``
    gone round where ``detour`` joins their ends (:func:`go_round`); every
    step left out of clear is a link of its own; every other link's chord
    stays in clear (:func:`chord_leaves`); and no waypoint could go (the
    chord that would replace its two links is not clear by the definition,
    :func:`gvgraster.cspace.segments_clear`). Returns the cells whose
    polylines were detoured.
    """
    frame = gvg.frame
    nodes, paths = contract(data)
    check_ids(data, gvg)
    same_graph(load_route_graph(data), gvg)
    got, detoured, joints = {}, set(), []
    for start, end, coords, _, cell, pieces in paths:
        got.setdefault(cell, set()).add((start, end, tuple(map(tuple, whole_pixels(coords, frame).tolist()))))
        for piece in pieces:
            if not forced(clear, piece, frame):
                rc = distinct(whole_pixels(piece, frame)).tolist()
                assert not any(step_out(clear, tuple(p), tuple(q)) for p, q in zip(rc, rc[1:])), \
                    f"cell {cell}: a step out of clear inside a link"
                assert not chord_leaves(clear, *pixels_of([piece[0], piece[-1]], frame)), f"cell {cell}: {piece}"
        joints += [(one[0], two[-1]) for one, two in zip(pieces, pieces[1:])  # joined at a waypoint
                   if not (forced(clear, one, frame) or forced(clear, two, frame))]
    if joints:
        ends = whole_pixels(np.reshape(joints, (-1, 2)), frame).astype(float)
        assert not segments_clear(clear, ends[0::2], ends[1::2]).any(), "a waypoint too many"
    for u, v, d in gvg.graph.edges(data=True):
        rc = whole_pixels(d["points"], frame).tolist()
        halves = [(u, v, rc)]
        if u == v:  # cut where the route graph put the midpoint
            (m,) = {e for s, e, _, _, c, _ in paths if c == d["id"] and s == u}
            mid = rc.index(whole_pixels(nodes[m], frame)[0].tolist(), 1)
            halves = [(u, m, rc[:mid + 1]), (m, u, rc[mid:])]
        wanted = set()
        for s, e, line in halves:
            round_ = tuple(go_round(line, clear, detour))
            wanted |= {(s, e, round_), (e, s, round_[::-1])}
            if round_ != tuple(map(tuple, line)):
                detoured.add(d["id"])
        assert got[d["id"]] == wanted, f"cell {d['id']}"
    return detoured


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
    its detours (as :func:`gvgraster.files.write_gvg_files` writes it), and
    the default one (the free pixels, no detours) hold gvg.json's GVG;
    gvg.graphml is the GVG."""
    write_gvg_files(folder, map_gvg, figures=False)
    gvg_json = json.loads((folder / "gvg.json").read_text())
    data = json.loads((folder / "route_graph.geojson").read_text())
    cspace = map_gvg.cspace
    check_against_gvg(data, gvg_json, check_cspace(data, map_gvg.gvg, cspace.mask, cspace.detour))
    plain = route_graph(map_gvg.gvg)
    check_against_gvg(plain, gvg_json, check_cspace(plain, map_gvg.gvg, map_gvg.gvg.free))
    check_graphml(folder / "gvg.graphml", map_gvg.gvg)
    return data


def check_cspaces(gvg, radii):
    """The route graphs on the C-spaces of robots of these radii (world
    units), without detours and with :func:`bfs_detour`."""
    for radius in radii:
        clear = cspace(gvg, radius)
        check_cspace(route_graph(gvg, clear=clear), gvg, clear)
        detour = bfs_detour(clear)
        check_cspace(route_graph(gvg, clear=clear, detour=detour), gvg, clear, detour)


@pytest.mark.parametrize("criterion", ["strict", "auto"])
@pytest.mark.parametrize("name", sorted(p.stem for p in MAPS.glob("*.png")))
def test_bundled_maps(name, criterion, tmp_path):
    occupancy = read_occupancy(MAPS / f"{name}.png", defaults("gvg"))
    map_gvg = build_map_gvg(occupancy, criterion=criterion, connected=False)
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


@pytest.mark.parametrize("detoured", [False, True])
def test_a_stretch_out_of_clear_goes_round_if_a_detour_can(detoured):
    free = np.zeros((13, 31), bool)
    free[2:11] = True  # a corridor, rows 2-10
    clear = free.copy()
    clear[5:8, 12:16] = False  # a blob on its middle row
    path = [(6, c) for c in range(1, 30)]
    gvg = hand_gvg(free, [path])
    detour = bfs_detour(clear) if detoured else None
    data = route_graph(gvg, clear=clear, detour=detour)
    chain = chain_of(data, gvg)
    if detoured:
        assert detour.calls == [((6, 11), (6, 16))]  # the stretch out, between its clear ends
        line = go_round(path, clear, detour)
        assert len(line) > len(path) and len(chain) == fewest_by_brute_force(clear, line)
        assert not any(chord_leaves(clear, np.array(a, float), np.array(b, float)) for a, b in zip(chain, chain[1:]))
    else:  # every vertex of the stretch a node, joined step by step
        assert chain == [(6, 1), (6, 11), (6, 12), (6, 13), (6, 14), (6, 15), (6, 16), (6, 29)]
    check_cspace(data, gvg, clear, detour)


def test_a_stretch_out_of_clear_stays_where_nothing_goes_round():
    free = np.zeros((13, 31), bool)
    free[2:11] = True
    clear = free.copy()
    clear[:, 12:16] = False  # across the corridor: clear does not join its two sides
    gvg = hand_gvg(free, [[(6, c) for c in range(1, 30)], [(8, c) for c in range(13, 30)]])
    detour = bfs_detour(clear)
    data = route_graph(gvg, clear=clear, detour=detour)
    assert detour.calls == [((6, 11), (6, 16))]  # not asked for the second edge, whose end (8, 13) is not clear
    check_cspace(data, gvg, clear, detour)
    nodes = {tuple(p) for p in whole_pixels([f["geometry"]["coordinates"] for f in data["features"]
                                             if f["geometry"]["type"] == "Point"], gvg.frame).tolist()}
    assert nodes == {(6, 1), (6, 29), (8, 29), *((6, c) for c in range(11, 17)), *((8, c) for c in range(13, 17))}


def test_a_detour_must_join_the_pixels_it_was_asked_for():
    free = np.zeros((13, 31), bool)
    free[2:11] = True
    clear = free.copy()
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
    return build_map_gvg(read_occupancy(path, settings), criterion=settings["gvg"],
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
