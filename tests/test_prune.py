"""Editing the traced graph (gvgraster.gvg.prune) on hand-made nodes and
Edge records, built as gvgraster.gvg.skeleton.trace builds them: flat
pixels of an image of WIDTH columns, an end node's pixel the first (or
last) of its path, a junction's pixel outside every path."""

import numpy as np
import pytest

from gvgraster.gvg.prune import (SPUR_PIXELS, TINY_LOOP_PIXELS, drop_narrow, largest_component, pixel_length,
                                 prune_and_merge)
from gvgraster.gvg.skeleton import Edge

WIDTH = 30
HEIGHT = 30


def px(r, c):
    return r * WIDTH + c


def row_path(r, c0, c1):
    """Flat pixels of row r from column c0 to c1, both included, in that order."""
    step = 1 if c1 >= c0 else -1
    return np.array([px(r, c) for c in range(c0, c1 + step, step)], np.int64)


def col_path(c, r0, r1):
    step = 1 if r1 >= r0 else -1
    return np.array([px(r, c) for r in range(r0, r1 + step, step)], np.int64)


def oriented(edge, nodes):
    """(u pixel, v pixel, path) with u's pixel the lower."""
    a, b = nodes[edge.u][1], nodes[edge.v][1]
    return (a, b, edge.path.tolist()) if a <= b else (b, a, edge.path[::-1].tolist())


def star(spur):
    """A junction at (10, 10) with arms west and east of 8 pixels each
    and a spur of ``spur`` pixels going north."""
    nodes = {0: ("junction", px(10, 10)), 1: ("end", px(10, 2)), 2: ("end", px(10, 18)),
             3: ("end", px(10 - spur, 10))}
    west = Edge(1, 0, row_path(10, 2, 9), False)
    east = Edge(0, 2, row_path(10, 11, 18), False)
    north = Edge(0, 3, col_path(10, 9, 10 - spur), False)
    return [west, east, north], nodes


# --------------------------------------------------------------------------
# pixel_length


def test_pixel_length_by_hand():
    line = [px(1, 1), px(1, 2), px(2, 3), px(3, 3), px(5, 3)]  # steps 1, sqrt 2, 1, 2
    assert pixel_length(line, WIDTH) == pytest.approx(4 + np.sqrt(2), abs=1e-12)
    assert pixel_length(np.array([px(4, 4)]), WIDTH) == 0.0
    assert pixel_length([px(0, WIDTH - 1), px(1, 0)], WIDTH) == pytest.approx(np.hypot(1, WIDTH - 1))


# --------------------------------------------------------------------------
# prune_and_merge


def test_short_spur_is_pruned_and_its_junction_merged():
    """A spur of 2 pixels (< SPUR_PIXELS) goes; the junction is left with
    two edges, which become one: the west path, the junction's pixel, the
    east path."""
    assert 2 < SPUR_PIXELS
    edges, nodes = star(2)
    north = edges[2]
    out, pruned, trimmed = prune_and_merge(edges, nodes)
    assert trimmed == 0
    assert nodes == {1: ("end", px(10, 2)), 2: ("end", px(10, 18))}
    assert len(out) == 1 and not out[0].loop
    assert oriented(out[0], nodes) == (px(10, 2), px(10, 18), row_path(10, 2, 18).tolist())
    assert len(pruned) == 1
    line = pruned[0]
    assert line[0] == px(8, 10) and line[-1] == px(10, 10)  # from the free end to the hub
    assert set(line.tolist()) == {px(8, 10), px(9, 10), px(10, 10)}
    assert north not in out


def test_spur_of_spur_pixels_is_kept():
    edges, nodes = star(SPUR_PIXELS)
    before = [oriented(e, nodes) for e in edges]
    out, pruned, _ = prune_and_merge(edges, nodes)
    assert pruned == [] and len(out) == 3
    assert sorted(oriented(e, nodes) for e in out) == sorted(before)
    assert nodes[0] == ("junction", px(10, 10))


def test_min_leaf_prunes_longer_leaves_with_sqdist():
    """With sqdist, a leaf shorter than min_leaf goes (here 5 pixels < 6),
    and the others (8 pixels) stay."""
    edges, nodes = star(5)
    sqdist = np.ones((HEIGHT, WIDTH), np.int32)  # node circles of radius 1
    out, pruned, _ = prune_and_merge(edges, nodes, sqdist, min_leaf=6.0)
    assert len(out) == 1 and len(pruned) == 1
    assert oriented(out[0], nodes) == (px(10, 2), px(10, 18), row_path(10, 2, 18).tolist())
    edges, nodes = star(5)
    out, pruned, _ = prune_and_merge(edges, nodes, sqdist, min_leaf=5.0)  # 5 is not shorter than 5
    assert len(out) == 3 and pruned == []


def test_a_leaf_shorter_than_its_node_circle_is_pruned():
    edges, nodes = star(5)
    sqdist = np.ones((HEIGHT, WIDTH), np.int32)
    sqdist.flat[px(10, 10)] = 36  # node circle of radius 6 > 5 pixels of spur
    out, pruned, _ = prune_and_merge(edges, nodes, sqdist)
    assert len(out) == 1 and len(pruned) == 1


def test_narrow_leaf_by_median_clearance():
    """min_width prunes a leaf of median clearance below it; the tip of a
    leaf that is narrow only near its end is cut back instead."""
    edges, nodes = star(5)
    sqdist = np.full((HEIGHT, WIDTH), 16, np.int32)  # clearance 4 everywhere
    sqdist[5:10, 10] = 1  # the north spur: clearance 1
    out, pruned, trimmed = prune_and_merge(edges, nodes, sqdist, min_width=2.0)
    assert len(out) == 1 and len(pruned) == 1 and trimmed == 0

    edges, nodes = star(5)
    sqdist = np.full((HEIGHT, WIDTH), 16, np.int32)
    sqdist[10, 2:4] = 1  # the west arm's two outer pixels are narrow
    out, pruned, trimmed = prune_and_merge(edges, nodes, sqdist, min_width=2.0)
    assert trimmed == 1 and pruned == [] and len(out) == 3
    west = [e for e in out if px(10, 9) in e.path.tolist()][0]
    tip = west.u if nodes[west.u][0] == "end" else west.v
    assert nodes[tip] == ("end", px(10, 4))  # the first pixel, from the tip, with clearance >= 2
    assert oriented(west, nodes) == (px(10, 4), px(10, 10), row_path(10, 5, 9).tolist())


def test_two_edges_at_a_degree_two_junction_merge_into_one():
    nodes = {0: ("end", px(3, 3)), 1: ("junction", px(3, 8)), 2: ("end", px(9, 8))}
    a = Edge(0, 1, row_path(3, 3, 7), False)
    b = Edge(2, 1, col_path(8, 9, 4), False)  # stored from its end towards the junction
    out, pruned, trimmed = prune_and_merge([a, b], nodes)
    assert pruned == [] and trimmed == 0
    assert nodes == {0: ("end", px(3, 3)), 2: ("end", px(9, 8))}
    assert len(out) == 1
    expected = row_path(3, 3, 7).tolist() + [px(3, 8)] + col_path(8, 4, 9).tolist()
    assert oriented(out[0], nodes) == (px(3, 3), px(9, 8), expected)


def test_a_junction_left_with_only_its_loop_becomes_an_anchor():
    """A loop of 12 pixels at a junction with a 2-pixel spur: the spur goes,
    and the loop through the junction alone becomes a loop without a node
    whose path starts at the former junction's pixel."""
    ring = [px(4, 5), px(4, 6), px(5, 7), px(6, 7), px(7, 7), px(8, 6), px(8, 5), px(8, 4), px(7, 3),
            px(6, 3), px(5, 3)]  # from next to the node pixel (4, 4) round to it
    assert len(ring) + 1 >= TINY_LOOP_PIXELS
    nodes = {0: ("junction", px(4, 4)), 1: ("end", px(2, 2))}
    loop = Edge(0, 0, np.array(ring, np.int64), False)
    spur = Edge(1, 0, np.array([px(2, 2), px(3, 3)], np.int64), False)
    out, pruned, _ = prune_and_merge([loop, spur], nodes)
    assert len(pruned) == 1 and len(out) == 1
    e = out[0]
    assert e.loop and e.u == e.v == 0
    assert nodes == {0: ("anchor", px(4, 4))}
    assert e.path.tolist() == [px(4, 4)] + ring


def test_tiny_loop_at_a_junction_is_pruned():
    edges, nodes = star(SPUR_PIXELS + 2)  # a spur long enough to stay
    tiny = Edge(0, 0, np.array([px(11, 11), px(12, 11), px(12, 10), px(12, 9), px(11, 9)]), False)
    assert tiny.path.size < TINY_LOOP_PIXELS
    out, pruned, _ = prune_and_merge(edges + [tiny], nodes)
    assert tiny not in out and len(out) == 3 and len(pruned) == 1
    assert nodes[0] == ("junction", px(10, 10))


def test_the_last_edge_is_never_pruned():
    nodes = {0: ("end", px(5, 5)), 1: ("end", px(5, 6))}
    only = Edge(0, 1, np.array([px(5, 5), px(5, 6)]), False)
    out, pruned, _ = prune_and_merge([only], nodes)
    assert out == [only] and pruned == []
    assert nodes == {0: ("end", px(5, 5)), 1: ("end", px(5, 6))}


def test_only_the_shortest_spur_at_a_node_goes_per_round():
    """Two spurs of 1 and 2 pixels at a junction with one long arm: the
    1-pixel spur goes first; the junction then has degree 2 and its edges
    merge into one leaf of 2 + 1 + 8 pixels, too long to prune."""
    nodes = {0: ("junction", px(10, 10)), 1: ("end", px(10, 18)), 2: ("end", px(9, 10)), 3: ("end", px(11, 9))}
    arm = Edge(0, 1, row_path(10, 11, 18), False)
    one = Edge(0, 2, np.array([px(9, 10)]), False)
    two = Edge(0, 3, np.array([px(11, 10), px(11, 9)]), False)
    out, pruned, _ = prune_and_merge([arm, one, two], nodes)
    assert len(pruned) == 1 and pruned[0][0] == px(9, 10)
    assert len(out) == 1
    assert oriented(out[0], nodes) == (px(10, 18), px(11, 9),
                                       row_path(10, 18, 11).tolist() + [px(10, 10), px(11, 10), px(11, 9)])


# --------------------------------------------------------------------------
# largest_component


def test_largest_component_keeps_the_piece_with_the_most_pixels():
    nodes = {0: ("end", px(2, 2)), 1: ("end", px(2, 12)), 2: ("end", px(20, 2)), 3: ("end", px(20, 5)),
             4: ("end", px(25, 2)), 5: ("junction", px(25, 6)), 6: ("end", px(25, 9)), 7: ("end", px(28, 6))}
    big = Edge(0, 1, row_path(2, 2, 12), False)  # 11 pixels
    small = Edge(2, 3, row_path(20, 2, 5), False)  # 4 pixels
    star_edges = [Edge(4, 5, row_path(25, 2, 5), False), Edge(5, 6, row_path(25, 7, 9), False),
                  Edge(5, 7, col_path(6, 26, 28), False)]  # 4 + 3 + 3 = 10 pixels
    out = largest_component([small, *star_edges, big], nodes)
    assert out == [big]
    assert nodes == {0: ("end", px(2, 2)), 1: ("end", px(2, 12))}


def test_largest_component_of_one_piece_is_unchanged():
    nodes = {0: ("end", px(2, 2)), 1: ("junction", px(2, 6)), 2: ("end", px(2, 9)), 3: ("end", px(6, 6))}
    edges = [Edge(0, 1, row_path(2, 2, 5), False), Edge(1, 2, row_path(2, 7, 9), False),
             Edge(1, 3, col_path(6, 3, 6), False)]
    before = dict(nodes)
    assert largest_component(list(edges), nodes) == edges
    assert nodes == before


def test_largest_component_per_free_component():
    """With component labels, the largest piece of each component stays."""
    components = np.zeros((HEIGHT, WIDTH), np.int32)
    components[:15] = 1
    components[15:] = 2
    nodes = {0: ("end", px(2, 2)), 1: ("end", px(2, 12)), 2: ("end", px(5, 2)), 3: ("end", px(5, 5)),
             4: ("end", px(20, 2)), 5: ("end", px(20, 4))}
    big1 = Edge(0, 1, row_path(2, 2, 12), False)  # component 1, 11 pixels
    small1 = Edge(2, 3, row_path(5, 2, 5), False)  # component 1, 4 pixels
    only2 = Edge(4, 5, row_path(20, 2, 4), False)  # component 2, 3 pixels
    out = largest_component([big1, small1, only2], nodes, components)
    assert out == [big1, only2]
    assert sorted(nodes) == [0, 1, 4, 5]
    out = largest_component([big1, small1, only2], dict(nodes) | {2: ("end", px(5, 2)), 3: ("end", px(5, 5))})
    assert out == [big1]  # without labels, one piece overall


# --------------------------------------------------------------------------
# drop_narrow


def test_drop_narrow_drops_a_crack_and_merges_what_it_leaves():
    edges, nodes = star(5)
    north = edges[2]
    sqdist = np.full((HEIGHT, WIDTH), 25, np.int32)  # clearance 5
    sqdist[7, 10] = 3  # one pixel of the north spur: clearance sqrt 3 < 2
    out, narrow = drop_narrow(edges, nodes, sqdist, 2.0)
    assert north not in out and len(out) == 1
    assert oriented(out[0], nodes) == (px(10, 2), px(10, 18), row_path(10, 2, 18).tolist())
    assert 0 not in nodes and 3 not in nodes
    assert len(narrow) == 1
    where, length = narrow[0]
    assert where == px(7, 10)
    assert length == pytest.approx(4.0)  # the 5 pixels of its path, 4 steps


def test_drop_narrow_keeps_edges_of_exactly_the_width():
    edges, nodes = star(5)
    sqdist = np.full((HEIGHT, WIDTH), 4, np.int32)  # clearance 2 everywhere: not below 2
    out, narrow = drop_narrow(edges, nodes, sqdist, 2.0)
    assert narrow == [] and len(out) == 3


def test_drop_narrow_junction_left_with_one_edge_becomes_an_end():
    """A junction with three edges, two of them cracks: one edge is left,
    and its junction is now an end."""
    nodes = {0: ("end", px(2, 2)), 1: ("junction", px(2, 8)), 2: ("end", px(2, 14)), 3: ("end", px(8, 8))}
    edges = [Edge(0, 1, row_path(2, 2, 7), False), Edge(1, 2, row_path(2, 9, 14), False),
             Edge(1, 3, col_path(8, 3, 8), False)]
    sqdist = np.full((HEIGHT, WIDTH), 25, np.int32)
    sqdist[2, 9:15] = 0
    sqdist[3:9, 8] = 0
    out, narrow = drop_narrow(edges, nodes, sqdist, 1.0)
    assert out == [edges[0]] and len(narrow) == 2
    assert nodes == {0: ("end", px(2, 2)), 1: ("end", px(2, 8))}


def test_drop_narrow_drops_nothing_if_every_edge_is_narrow():
    edges, nodes = star(5)
    sqdist = np.zeros((HEIGHT, WIDTH), np.int32)
    before = dict(nodes)
    out, narrow = drop_narrow(edges, nodes, sqdist, 1.0)
    assert out is edges and narrow == [] and nodes == before
