"""The skeleton step of the GVG: thinning, pinhole filling and tracing,
on hand-drawn arrays whose answers are worked out by hand."""

import numpy as np
import pytest
from scipy import ndimage as ndi

from gvgraster.gvg.skeleton import fill_pinholes, thin, trace

EIGHT = np.ones((3, 3), bool)


def drawn(rows):
    """A bool image from strings of '#' (True) and '.' (False)."""
    return np.array([[ch == "#" for ch in row] for row in rows])


def neighbours(img):
    """Number of 8-neighbours of every pixel of a bool image."""
    return ndi.convolve(img.astype(int), np.array([[1, 1, 1], [1, 0, 1], [1, 1, 1]]), mode="constant") * img


def one_pixel_wide(img):
    """No 2 x 2 block is all set."""
    return not (img[:-1, :-1] & img[1:, :-1] & img[:-1, 1:] & img[1:, 1:]).any()


# --------------------------------------------------------------------------
# thin


def test_thin_three_wide_bar_becomes_its_middle_row():
    """Rows 2-4 of columns 2-11. By hand, sub-field by sub-field: (even row,
    even col) deletes the even columns of rows 2 and 4 (boundary pixels of
    the bar, simple, with 2 or more neighbours); (even row, odd col) then
    deletes the rest of rows 2 and 4; in row 3 the two end pixels now have
    one neighbour (end points, kept) and the others two that they join
    (not simple, kept). A second pass changes nothing."""
    mask = np.zeros((7, 14), bool)
    mask[2:5, 2:12] = True
    expected = np.zeros_like(mask)
    expected[3, 2:12] = True
    np.testing.assert_array_equal(thin(mask), expected)


def test_thin_cross_is_a_one_pixel_plus_inside_the_cross():
    mask = drawn([
        ".........",
        "...###...",
        "...###...",
        ".#######.",
        ".#######.",
        ".#######.",
        "...###...",
        "...###...",
        ".........",
    ])
    out = thin(mask)
    assert out.dtype == bool and out.shape == mask.shape
    assert not (out & ~mask).any()
    assert ndi.label(out, EIGHT)[1] == 1
    assert one_pixel_wide(out)
    assert out[4, 4]  # the centre
    n = neighbours(out)
    assert (n[out] >= 1).all()
    assert (n == 1).sum() == 4  # one tip per arm
    for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):  # each arm reaches at least 2 px out
        assert out[4 + 2 * dr, 4 + 2 * dc]


def test_thin_keeps_an_isolated_pixel():
    mask = np.zeros((5, 5), bool)
    mask[2, 2] = True
    np.testing.assert_array_equal(thin(mask), mask)


@pytest.mark.parametrize("rows", [
    [".......", ".#####.", "......."],
    [".......", ".#.....", "..#....", "...#...", "....#..", "......."],
    ["......", "..#...", ".#.#..", "..#...", "......"],
    ["........", "..##....", ".#..#...", ".#...#..", "..###...", "........"],
], ids=["straight", "diagonal", "diamond-loop", "octagon-loop"])
def test_thin_leaves_an_already_thin_curve_unchanged(rows):
    """Lines and 8-connected rings without a simple non-end pixel: nothing
    to delete (a ring pixel's removal would join its hole to the outside)."""
    mask = drawn(rows)
    np.testing.assert_array_equal(thin(mask), mask)


def test_thin_keeps_the_hole_of_a_thick_ring():
    """A 3-wide square ring thins to a closed curve around the same hole
    (with short spurs at the corners, which became end points on the way)."""
    mask = np.zeros((13, 13), bool)
    mask[2:11, 2:11] = True
    mask[5:8, 5:8] = False
    out = thin(mask)
    assert not (out & ~mask).any()
    assert one_pixel_wide(out)
    assert ndi.label(out, EIGHT)[1] == 1
    background, n = ndi.label(~out)  # 4-connected background: outside and the hole
    assert n == 2 and background[6, 6] != background[0, 0]


def test_thin_refuses_pixels_on_the_border():
    mask = np.zeros((5, 5), bool)
    mask[0, 2] = True
    with pytest.raises(ValueError, match="border"):
        thin(mask)


# --------------------------------------------------------------------------
# fill_pinholes


def test_fill_pinholes_fills_the_free_pixels_ringed_by_the_band():
    band = drawn([
        ".......",
        "..#....",
        ".#.#...",
        "..#.#..",
        "...#...",
        ".......",
    ])
    free = np.ones_like(band)
    before = band.copy()
    out = fill_pinholes(band, free)
    expected = band.copy()
    expected[2, 2] = expected[3, 3] = True  # each has band pixels N, S, W and E
    np.testing.assert_array_equal(out, expected)
    np.testing.assert_array_equal(band, before)  # the input is not modified


def test_fill_pinholes_needs_all_four_neighbours_and_a_free_pixel():
    band = drawn([
        ".......",
        "..#....",
        ".#.#...",
        ".......",
        "....#..",
        "...#.#.",
        "....#..",
        ".......",
    ])
    free = np.ones_like(band)
    free[5, 4] = False
    # (2, 2) lacks its south neighbour; (5, 4) is ringed but blocked
    assert fill_pinholes(band, free) is band


# --------------------------------------------------------------------------
# trace


def traced(rows):
    """trace() of a drawing, with its edges as (u pixel, v pixel, path) in
    (row, col) and the node kinds by pixel."""
    img = drawn(rows)
    width = img.shape[1]
    edges, nodes = trace(np.flatnonzero(img.ravel()), width)

    def rc(flat):
        return tuple(int(x) for x in divmod(int(flat), width))

    out = [(rc(nodes[e.u][1]), rc(nodes[e.v][1]), [rc(p) for p in e.path], e.loop) for e in edges]
    kinds = {rc(px): kind for kind, px in nodes.values()}
    assert len(kinds) == len(nodes)
    return out, kinds, edges, nodes


def canonical(edge):
    """An edge (u, v, path, loop) oriented so that u <= v."""
    u, v, path, loop = edge
    return (u, v, path, loop) if u <= v else (v, u, path[::-1], loop)


def test_trace_plus_sign():
    """The centre and its four 4-neighbours have three or more neighbours
    (the arm pixels next to the centre see it and its two diagonal
    neighbours): one junction cluster, whose pixel nearest its mean is the
    centre. Each arm's two outer pixels are a path from an end to it."""
    edges, kinds, _, _ = traced([
        ".........",
        "....#....",
        "....#....",
        "....#....",
        ".#######.",
        "....#....",
        "....#....",
        "....#....",
        ".........",
    ])
    assert kinds == {(4, 4): "junction", (1, 4): "end", (7, 4): "end", (4, 1): "end", (4, 7): "end"}
    expected = [
        ((1, 4), (4, 4), [(1, 4), (2, 4)], False),
        ((4, 1), (4, 4), [(4, 1), (4, 2)], False),
        ((4, 4), (4, 7), [(4, 6), (4, 7)], False),
        ((4, 4), (7, 4), [(6, 4), (7, 4)], False),
    ]
    assert sorted(canonical(e) for e in edges) == expected


def test_trace_t_junction():
    """The bar's pixel over the stem and its two bar neighbours (each sees
    the stem's top diagonally) and the stem's top are the junction cluster;
    its mean is (2.25, 4), nearest (2, 4)."""
    edges, kinds, _, nodes = traced([
        ".........",
        ".........",
        ".#######.",
        "....#....",
        "....#....",
        "....#....",
        "....#....",
        ".........",
    ])
    assert kinds == {(2, 4): "junction", (2, 1): "end", (2, 7): "end", (6, 4): "end"}
    assert nodes[0] == ("junction", 2 * 9 + 4)  # junctions come first
    expected = [
        ((2, 1), (2, 4), [(2, 1), (2, 2)], False),
        ((2, 4), (2, 7), [(2, 6), (2, 7)], False),
        ((2, 4), (6, 4), [(4, 4), (5, 4), (6, 4)], False),
    ]
    assert sorted(canonical(e) for e in edges) == expected


def test_trace_h_shape_has_an_edge_between_two_junctions():
    edges, kinds, _, nodes = traced([
        "...........",
        "..#.....#..",
        "..#.....#..",
        "..#.....#..",
        "..#######..",
        "..#.....#..",
        "..#.....#..",
        "..#.....#..",
        "...........",
    ])
    assert kinds == {(4, 2): "junction", (4, 8): "junction",
                     (1, 2): "end", (7, 2): "end", (1, 8): "end", (7, 8): "end"}
    assert [nodes[0], nodes[1]] == [("junction", 4 * 11 + 2), ("junction", 4 * 11 + 8)]
    canon = [canonical(e) for e in edges]
    bar = ((4, 2), (4, 8), [(4, 4), (4, 5), (4, 6)], False)
    assert len(canon) == 5 and bar in canon
    assert sorted(c for c in canon if c != bar) == [
        ((1, 2), (4, 2), [(1, 2), (2, 2)], False),
        ((1, 8), (4, 8), [(1, 8), (2, 8)], False),
        ((4, 2), (7, 2), [(6, 2), (7, 2)], False),
        ((4, 8), (7, 8), [(6, 8), (7, 8)], False),
    ]


def test_trace_one_pixel_between_two_junction_clusters():
    """An H whose bar is three pixels: its outer two belong to the clusters
    of the posts, so the middle one alone joins them (not a spur)."""
    edges, kinds, _, _ = traced([
        ".........",
        "..#...#..",
        "..#...#..",
        "..#...#..",
        "..#####..",
        "..#...#..",
        "..#...#..",
        "..#...#..",
        ".........",
    ])
    assert sorted(p for p, k in kinds.items() if k == "junction") == [(4, 2), (4, 6)]
    canon = [canonical(e) for e in edges]
    assert len(canon) == 5
    assert ((4, 2), (4, 6), [(4, 4)], False) in canon


def test_trace_closed_loop_without_a_junction_is_an_anchored_loop():
    """An octagon ring: every pixel has two neighbours, so no junction and
    no end; one loop edge carried by an anchor at its lowest pixel, its
    path the ring in order."""
    img = drawn([
        "........",
        "..##....",
        ".#..#...",
        ".#...#..",
        "..###...",
        "........",
    ])
    width = img.shape[1]
    pix = np.flatnonzero(img.ravel())
    edges, nodes = trace(pix, width)
    assert nodes == {0: ("anchor", pix[0])}
    assert len(edges) == 1
    e = edges[0]
    assert (e.u, e.v, e.loop) == (0, 0, True)
    assert sorted(e.path.tolist()) == pix.tolist() and e.path[0] == pix[0]
    rc = np.stack(np.divmod(e.path, width), axis=1)
    step = np.abs(np.diff(np.r_[rc, rc[:1]], axis=0)).max(axis=1)
    assert (step == 1).all()  # consecutive pixels, and the last next to the first


def test_trace_straight_line_is_one_edge_between_two_ends():
    img = drawn([
        "........",
        ".######.",
        "........",
    ])
    pix = np.flatnonzero(img.ravel())
    edges, nodes = trace(pix, img.shape[1])
    assert sorted(nodes.values()) == [("end", pix[0]), ("end", pix[-1])]
    assert len(edges) == 1
    e = edges[0]
    assert not e.loop and {nodes[e.u][1], nodes[e.v][1]} == {pix[0], pix[-1]}
    path = e.path if nodes[e.u][1] == pix[0] else e.path[::-1]
    np.testing.assert_array_equal(path, pix)  # an end node's pixel is the first of its path


def test_trace_single_pixel_is_a_one_pixel_edge():
    edges, nodes = trace(np.array([4]), 3)
    assert len(edges) == 1 and edges[0].path.tolist() == [4]
    assert [kind for kind, _ in nodes.values()] == ["end", "end"]
    assert edges[0].u != edges[0].v
