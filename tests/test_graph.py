"""The GVG's graph: gvgraster.gvg.graph.build_graph on a hand-drawn skeleton
with hand-made fields, and gvgraster.gvg.extract.extract_gvg on tiny rooms
whose GVG follows by hand from the definitions (DESIGN.md): a room with one
hole is one loop without a node; with two holes, three edges between two
nodes of degree 3."""

import networkx as nx
import numpy as np
import pytest

from gvgraster.frame import Frame
from gvgraster.gvg.extract import extract_gvg
from gvgraster.gvg.graph import PaddedFrame, build_graph

# --------------------------------------------------------------------------
# build_graph on a plus sign


def plus_fields():
    """A 9 x 9 free image, padded to 11 x 11: a plus sign of 1-px curves
    centred on padded (5, 5) with arms out to the frame's neighbours; obstacle
    0 (the frame) nearest everywhere, the distances and features to the
    frame worked out per pixel."""
    size = 11
    skeleton = np.zeros((size, size), bool)
    skeleton[1:10, 5] = True
    skeleton[5, 1:10] = True
    near_p = np.full((size, size), -1, np.int32)
    near_p[1:-1, 1:-1] = 0
    sqdist = np.zeros((size, size), np.int32)
    feature = np.zeros((size, size), np.int32)
    for r in range(size):
        for c in range(size):
            if near_p[r, c] < 0:
                feature[r, c] = r * size + c
                continue
            # the nearest frame pixel: straight up, left, right or down
            options = [(r, (0, c)), (c, (r, 0)), (size - 1 - c, (r, size - 1)), (size - 1 - r, (size - 1, c))]
            d, (fr, fc) = min(options)
            sqdist[r, c] = d * d
            feature[r, c] = fr * size + fc
    return skeleton, near_p, sqdist, feature


def test_build_graph_of_a_plus_sign_by_hand():
    skeleton, near_p, sqdist, feature = plus_fields()
    frame = PaddedFrame(Frame((9, 9), 1.0, (0.0, 0.0)))
    labels = np.zeros_like(sqdist)
    before = skeleton.copy()
    graph = build_graph(skeleton, near_p, sqdist, feature, frame, labels)
    np.testing.assert_array_equal(skeleton, before)
    assert isinstance(graph, nx.MultiGraph)
    # nodes in raster order of their (image) pixel: the top end, the left
    # end, the centre, the right end, the bottom end
    assert [graph.nodes[n]["pixel"] for n in graph] == [(0, 4), (4, 0), (4, 4), (4, 8), (8, 4)]
    assert [graph.nodes[n]["kind"] for n in graph] == ["end", "end", "junction", "end", "end"]
    for n, d in graph.nodes(data=True):
        r, c = d["pixel"]
        assert d["xy"] == (c + 0.5, 9 - r - 0.5)
    assert graph.nodes[2]["radius"] == 5.0  # padded (5, 5) is 5 from the frame
    assert graph.nodes[0]["radius"] == 1.0
    assert sorted(graph.degree[n] for n in graph) == [1, 1, 1, 1, 4]
    # edges by raster order of their first pixel: up, left, right, down arm
    by_id = {d["id"]: (u, v, d) for u, v, d in graph.edges(data=True)}
    assert sorted(by_id) == [1, 2, 3, 4]
    assert [(by_id[k][0], by_id[k][1]) for k in (1, 2, 3, 4)] == [(0, 2), (1, 2), (2, 3), (2, 4)]
    expected_pixels = {1: [(0, 4), (1, 4), (2, 4)], 2: [(4, 0), (4, 1), (4, 2)],
                       3: [(4, 6), (4, 7), (4, 8)], 4: [(6, 4), (7, 4), (8, 4)]}
    for k, (u, v, d) in by_id.items():
        assert d["pixels"].tolist() == [list(p) for p in expected_pixels[k]]
        assert d["loop"] is False and d["obstacles"] == (0, 0)  # a ridge of the frame alone
        # points: u's position, the path across the centre's cluster, v's position
        np.testing.assert_array_equal(d["points"][0], graph.nodes[u]["xy"])
        np.testing.assert_array_equal(d["points"][-1], graph.nodes[v]["xy"])
        steps = np.hypot(*np.diff(d["points"], axis=0).T)
        assert ((steps == 0) | (steps == 1)).all()
        assert d["length"] == pytest.approx(4.0)  # from the tip (0 or 8) to the centre (4)
        rows, cols = np.array(expected_pixels[k]).T + 1
        assert (labels[rows, cols] == k).all()
    assert np.count_nonzero(labels) == 12  # only the paths; the centre's cluster is not an edge's
    assert graph.graph["removed"] == {"narrow": [], "spurs": [], "trimmed_tips": 0, "fragments": 0}


def test_build_graph_world_frame_and_pruned_spur():
    """At resolution 0.5 and origin (10, 20) every position is x0 + (col +
    0.5) r, y0 + (H - row - 0.5) r. An arm of 2 pixels outside the centre's
    cluster is a spur (< SPUR_PIXELS): pruned, and the centre, left with
    three edges, stays a junction."""
    skeleton, near_p, sqdist, feature = plus_fields()
    skeleton[1, 5] = False  # the up arm is now (2, 5), (3, 5): 2 pixels outside the cluster
    frame = PaddedFrame(Frame((9, 9), 0.5, (10.0, 20.0)))
    graph = build_graph(skeleton, near_p, sqdist, feature, frame, np.zeros_like(sqdist))
    assert graph.number_of_edges() == 3 and graph.number_of_nodes() == 4
    assert [graph.nodes[n]["pixel"] for n in graph] == [(4, 0), (4, 4), (4, 8), (8, 4)]
    for _, d in graph.nodes(data=True):
        r, c = d["pixel"]
        assert d["xy"] == pytest.approx((10 + (c + 0.5) * 0.5, 20 + (9 - r - 0.5) * 0.5))
    assert graph.nodes[1]["radius"] == pytest.approx(2.5)
    for _, _, d in graph.edges(data=True):
        assert d["length"] == pytest.approx(2.0)  # 4 pixels of 0.5
    spurs = graph.graph["removed"]["spurs"]
    assert len(spurs) == 1
    # from the free end, padded (2, 5) = image (1, 4), to the hub (5, 5): 3 pixels of 0.5
    assert spurs[0] == {"x": 12.25, "y": 23.75, "length": 1.5}


def test_build_graph_of_nothing_is_empty():
    skeleton, near_p, sqdist, feature = plus_fields()
    graph = build_graph(np.zeros_like(skeleton), near_p, sqdist, feature, PaddedFrame(Frame((9, 9), 1.0, (0, 0))),
                        np.zeros_like(sqdist))
    assert graph.number_of_nodes() == 0 and graph.number_of_edges() == 0


# --------------------------------------------------------------------------
# extract_gvg on tiny rooms


def frame_points(free):
    """(M, 2) float (row, col) of the one-pixel frame outside the image (obstacle 0)."""
    height, width = free.shape
    frame = [(r, c) for r in range(-1, height + 1) for c in (-1, width)]
    frame += [(r, c) for c in range(width) for r in (-1, height)]
    return np.array(frame, float)


def distance_to(points, pixels):
    """Distance from each pixel (N, 2) to the nearest of ``points`` (M, 2)."""
    return np.sqrt(((pixels[:, None, :] - points[None, :, :]) ** 2).sum(axis=2)).min(axis=1)


def square_room(size=21, hole=(8, 13)):
    free = np.ones((size, size), bool)
    free[hole[0]:hole[1], hole[0]:hole[1]] = False
    return free


def test_one_hole_is_one_loop_without_a_node():
    free = square_room()
    gvg = extract_gvg(free)
    graph = gvg.graph
    assert graph.number_of_edges() == 1 and graph.number_of_nodes() == 1
    (n, d), = graph.nodes(data=True)
    assert d["kind"] == "anchor" and gvg.junctions() == []
    (u, v, e), = graph.edges(data=True)
    assert u == v == n and e["id"] == 1 and e["loop"] is True and e["obstacles"] == (0, 1)
    pixels = e["pixels"]
    assert free[pixels[:, 0], pixels[:, 1]].all()
    assert len({tuple(p) for p in pixels}) == len(pixels)
    step = np.abs(np.diff(np.r_[pixels, pixels[:1]], axis=0)).max(axis=1)
    assert (step == 1).all()  # a closed chain of 8-neighbours
    # every pixel is about as far from the outer wall as from the hole
    hole = np.argwhere(~free).astype(float)
    d_out = distance_to(frame_points(free), pixels.astype(float))
    d_hole = distance_to(hole, pixels.astype(float))
    assert (np.abs(d_out - d_hole) <= 1.5).all()
    # it goes once round the hole: winding number 1 about the room's centre
    angle = np.arctan2(pixels[:, 0] - 10.0, pixels[:, 1] - 10.0)
    turn = np.diff(np.r_[angle, angle[:1]])
    turn = (turn + np.pi) % (2 * np.pi) - np.pi
    assert abs(turn.sum()) == pytest.approx(2 * np.pi)
    # points: the pixel centres, closed on the first; length their sum of steps
    rows, cols = pixels.T
    expected = np.c_[cols + 0.5, 21 - rows - 0.5]
    np.testing.assert_allclose(e["points"], np.r_[expected, expected[:1]])
    assert e["length"] == pytest.approx(np.hypot(*np.diff(e["points"], axis=0).T).sum())
    # the loop lies in the ring between the wall and the hole, half-way: 3.5 from the wall at mid-sides
    assert rows.min() in (3, 4) and cols.min() in (3, 4) and rows.max() in (16, 17) and cols.max() in (16, 17)
    assert (gvg.edge_labels[rows, cols] == 1).all() and np.count_nonzero(gvg.edge_labels) == len(pixels)


def test_one_hole_loop_is_symmetric_to_a_pixel():
    """The room is symmetric under transposing and mirroring; the loop is,
    up to the one-pixel choices of EDT ties and thinning."""
    free = square_room()
    pixels = extract_gvg(free).edges()[0]["pixels"]
    for image in (pixels[:, ::-1], np.c_[20 - pixels[:, 0], pixels[:, 1]], np.c_[pixels[:, 0], 20 - pixels[:, 1]]):
        gap = np.abs(image[:, None, :] - pixels[None, :, :]).max(axis=2).min(axis=1)
        assert gap.max() <= 1


def test_one_hole_in_world_units():
    free = square_room()
    gvg1 = extract_gvg(free)
    gvg2 = extract_gvg(free, resolution=0.25, origin=(-3.0, 5.0))
    e1, e2 = gvg1.edges()[0], gvg2.edges()[0]
    np.testing.assert_array_equal(e1["pixels"], e2["pixels"])
    np.testing.assert_allclose(e2["points"], np.c_[-3.0 + 0.25 * e1["points"][:, 0], 5.0 + 0.25 * e1["points"][:, 1]])
    assert e2["length"] == pytest.approx(0.25 * e1["length"])


def two_holes():
    """21 x 31 room, holes at rows 8-12 of columns 7-11 and 19-23: symmetric
    about row 10 and column 15."""
    free = np.ones((21, 31), bool)
    free[8:13, 7:12] = False
    free[8:13, 19:24] = False
    return free


def test_two_holes_give_three_edges_between_two_junctions():
    """Euler for M = 2 holes: E = 3M - 3 = 3 edges, V = 2M - 2 = 2 nodes of
    degree 3. The nodes lie on the column of symmetry where the wall is as
    far as the holes' near corners: (r + 1)^2 = (8 - r)^2 + 4^2 gives
    r = 79 / 18 = 4.39, and 20 - r = 15.61 below."""
    free = two_holes()
    gvg = extract_gvg(free)
    graph = gvg.graph
    assert gvg.n_obstacles == 3
    assert graph.number_of_nodes() == 2 and graph.number_of_edges() == 3
    assert [graph.degree[n] for n in graph] == [3, 3]
    top, bottom = (graph.nodes[n] for n in sorted(graph))
    assert top["kind"] == bottom["kind"] == "junction"
    assert abs(top["pixel"][0] - 79 / 18) <= 1 and abs(top["pixel"][1] - 15) <= 1
    assert abs(bottom["pixel"][0] - (20 - 79 / 18)) <= 1 and abs(bottom["pixel"][1] - 15) <= 1
    # a node circle's radius is the clearance of its pixel
    walls = np.r_[frame_points(free), np.argwhere(~free)]
    for n, d in graph.nodes(data=True):
        assert d["radius"] == pytest.approx(distance_to(walls, np.array([d["pixel"]], float))[0])
        assert sorted(o for o, _, _ in d["closest"]) == [0, 1, 2]
        for o, x, y in d["closest"]:
            r, c = 21 - y - 0.5, x - 0.5  # the blocked pixel
            left, right = (8 <= r <= 12 and 7 <= c <= 11), (8 <= r <= 12 and 19 <= c <= 23)
            outside = r in (-1, 21) or c in (-1, 31)
            assert {0: outside, 1: left, 2: right}[o]
            assert np.hypot(x - d["xy"][0], y - d["xy"][1]) >= d["radius"] - 1e-9
    # every edge joins the two nodes; the pairs are wall | left, wall | right, left | right
    assert sorted((u, v) for u, v in graph.edges()) == [(0, 1)] * 3
    pairs = {d["obstacles"]: d for _, _, d in graph.edges(data=True)}
    assert sorted(pairs) == [(0, 1), (0, 2), (1, 2)]
    assert sorted(d["id"] for d in pairs.values()) == [1, 2, 3]
    middle = pairs[(1, 2)]["pixels"]
    assert set(middle[:, 1].tolist()) <= {14, 15, 16}  # the column of symmetry, to a pixel
    assert middle[:, 0].min() <= 7 and middle[:, 0].max() >= 13
    assert (pairs[(0, 1)]["pixels"][:, 1] <= 16).all() and (pairs[(0, 2)]["pixels"][:, 1] >= 14).all()


def test_two_holes_edge_attributes():
    free = two_holes()
    gvg = extract_gvg(free)
    graph = gvg.graph
    firsts = []
    for u, v, k, d in graph.edges(keys=True, data=True):
        assert k == d["id"] and d["loop"] is False
        pixels = d["pixels"]
        assert free[pixels[:, 0], pixels[:, 1]].all()
        assert (np.abs(np.diff(pixels, axis=0)).max(axis=1) == 1).all()
        points = d["points"]
        assert len(points) >= len(pixels) + 2
        np.testing.assert_array_equal(points[0], graph.nodes[u]["xy"])
        np.testing.assert_array_equal(points[-1], graph.nodes[v]["xy"])
        assert d["length"] == pytest.approx(np.hypot(*np.diff(points, axis=0).T).sum())
        assert (gvg.edge_labels[pixels[:, 0], pixels[:, 1]] == d["id"]).all()
        # the pixels appear in the points in order, as pixel centres
        centres = np.c_[pixels[:, 1] + 0.5, 21 - pixels[:, 0] - 0.5]
        where = [int(np.flatnonzero((points == c).all(axis=1))[0]) for c in centres]
        assert where == sorted(where)
        firsts.append((d["id"], int((pixels[:, 0] * 31 + pixels[:, 1]).min())))
    # ids in raster order of the edges' first pixel
    assert [k for k, _ in sorted(firsts, key=lambda t: t[1])] == [1, 2, 3]
    # the multigraph holds each edge once, seen from both ends
    assert graph.number_of_edges(0, 1) == graph.number_of_edges(1, 0) == 3


def test_two_holes_mirror_symmetry():
    """The wall | left and wall | right edges are mirror images about column
    15 to a pixel, and so of about the same length."""
    gvg = extract_gvg(two_holes())
    pairs = {d["obstacles"]: d for d in gvg.edges()}
    left, right = pairs[(0, 1)], pairs[(0, 2)]
    mirrored = np.c_[right["pixels"][:, 0], 30 - right["pixels"][:, 1]]
    gap = np.abs(mirrored[:, None, :] - left["pixels"][None, :, :]).max(axis=2).min(axis=1)
    assert gap.max() <= 1
    assert left["length"] == pytest.approx(right["length"], abs=4.0)
    # and each is symmetric about row 10
    for d in (left, right):
        flipped = np.c_[20 - d["pixels"][:, 0], d["pixels"][:, 1]]
        assert np.abs(flipped[:, None, :] - d["pixels"][None, :, :]).max(axis=2).min(axis=1).max() <= 1
