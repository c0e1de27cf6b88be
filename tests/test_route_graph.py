"""route_graph.geojson (the Nav2 route graph) and gvg.graphml.

The validator is written from nav2_route's sources, not from our writer:
its GeoJSON graph file loader (``geojson_graph_file_loader.cpp``), the
planner that uses the loaded graph (``route_planner.cpp``) and the "File
Formats" section of its README. Each rule names where it comes from.
"""

import dataclasses
import json
import math

import networkx as nx
import numpy as np
import pytest

from gvgraster.exceptions import GvgrasterWarning, NoGVGError
from gvgraster.files import write_gvg_files
from gvgraster.pipeline import build_map_gvg, read_occupancy
from gvgraster.route_graph import route_graph
from gvgraster.settings import defaults
from references import MAPS, PUBLIC, public_maps

UINT_MAX = 2 ** 32 - 1
TRIGGERS = ("NODE", "ON_ENTER", "ON_EXIT")  # NLOHMANN_JSON_SERIALIZE_ENUM(OperationTrigger) in the loader's header
FEW_PUBLIC = ["movingai/room-64-64-8.map", "rtv-Stage/simple_rooms.png", "movingai/den520d.map",
              "ros-planning-navigation_tutorials/lse_arena.yaml"]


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


def check_against_gvg(data, gvg_json):
    """The route graph holds the GVG of gvg.json: its nodes where gvg.json
    has them, and both directions of every edge along its polyline (a loop:
    both directions of both halves)."""
    nodes, edges = validate_nav2(data)
    for n in gvg_json["nodes"]:
        np.testing.assert_allclose(nodes[n["id"]], (n["x"], n["y"]), rtol=0, atol=1e-9)
    by_cell = {}
    for f in edges:
        by_cell.setdefault(f["properties"]["metadata"]["cell"], []).append(f)
    assert sorted(by_cell) == [e["id"] for e in gvg_json["edges"]]
    for e in gvg_json["edges"]:
        directed = {(f["properties"]["startid"], f["properties"]["endid"], json.dumps(f["geometry"]["coordinates"]))
                    for f in by_cell[e["id"]]}
        points = e["points"]
        if e["u"] is not None and e["u"] != e["v"]:
            wanted = {(e["u"], e["v"], json.dumps([points])), (e["v"], e["u"], json.dumps([points[::-1]]))}
            assert directed == wanted
            continue
        assert len(directed) == 4  # a loop: two halves, both directions
        for start, end, coords in directed:
            (line,) = json.loads(coords)
            assert (end, start, json.dumps([line[::-1]])) in directed
            assert line in (points[:len(line)], points[-len(line):], points[:len(line)][::-1],
                            points[-len(line):][::-1])
        costs = sorted(f["properties"]["cost"] for f in by_cell[e["id"]])
        assert costs[0] + costs[2] == pytest.approx(e["length"], abs=1e-6)


def load_route_graph(data):
    """The route graph as an undirected networkx MultiGraph, by hand.

    Every directed edge is paired with its reverse (the same path back),
    which becomes one undirected edge; then the loop rule is undone: each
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
    write_gvg_files(folder, map_gvg, figures=False)
    data = json.loads((folder / "route_graph.geojson").read_text())
    check_against_gvg(data, json.loads((folder / "gvg.json").read_text()))
    same_graph(load_route_graph(data), map_gvg.gvg)
    check_graphml(folder / "gvg.graphml", map_gvg.gvg)
    return data


@pytest.mark.parametrize("criterion", ["strict", "auto"])
@pytest.mark.parametrize("name", sorted(p.stem for p in MAPS.glob("*.png")))
def test_bundled_maps(name, criterion, tmp_path):
    occupancy = read_occupancy(MAPS / f"{name}.png", defaults("gvg"))
    write_and_check(build_map_gvg(occupancy, criterion=criterion, connected=False), tmp_path)


def test_single_hole_gets_its_anchor_and_a_midpoint(tmp_path):
    data = write_and_check(build_map_gvg(read_occupancy(MAPS / "single_hole.png", defaults("gvg"))), tmp_path)
    kinds = [f["properties"]["metadata"]["kind"] for f in data["features"] if f["geometry"]["type"] == "Point"]
    assert kinds == ["anchor", "midpoint"]
    assert [f["properties"]["id"] for f in data["features"]] == list(range(6))


def test_t_junction_ids(tmp_path):
    data = write_and_check(build_map_gvg(read_occupancy(MAPS / "t_junction.png", defaults("gvg"))), tmp_path)
    edges = [f["properties"] for f in data["features"] if f["geometry"]["type"] != "Point"]
    assert [(p["id"], p["metadata"]["cell"]) for p in edges] == [(4 + i, 1 + i // 2) for i in range(12)]


def test_a_graph_without_edges_is_refused():
    gvg = build_map_gvg(read_occupancy(MAPS / "t_junction.png", defaults("gvg"))).gvg
    with pytest.raises(NoGVGError, match="at least one node and one edge"):
        route_graph(dataclasses.replace(gvg, graph=nx.MultiGraph()))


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
