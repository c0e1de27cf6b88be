"""Where two cells meet, against a brute-force search over all edge pairs."""

import numpy as np
import pytest

from gvgraster.gvg import extract_gvg
from gvgraster.transfers import _shared
from references import read_free


def brute_shared(gvg, group, src, dst):
    edges = list(gvg.graph.edges(data=True))
    of = [(u, v, d) for u, v, d in edges if group[d["id"]] == src]
    to = [(u, v, d) for u, v, d in edges if group[d["id"]] == dst]
    return [(node, (u1, v1, e1["id"]), (u2, v2, e2["id"]))
            for u1, v1, e1 in of for u2, v2, e2 in to for node in sorted({u1, v1} & {u2, v2})]


@pytest.mark.parametrize("name", ["paper_four_holes", "rooms_doors"])
def test_shared_nodes_are_every_meeting_in_order(name):
    gvg = extract_gvg(read_free(name))
    rng = np.random.default_rng(0)
    n_edges = gvg.n_edges
    group = np.r_[0, rng.integers(1, 4, n_edges)]  # edges 1..E into 3 merged cells at random
    met = 0
    for src in (1, 2, 3):
        for dst in (1, 2, 3):
            if src != dst:
                got = [(node, (u1, v1, e1["id"]), (u2, v2, e2["id"]))
                       for node, (u1, v1, e1), (u2, v2, e2) in _shared(gvg, group, src, dst)]
                assert got == brute_shared(gvg, group, src, dst)
                met += len(got)
    assert met > 0


def test_a_path_searched_in_its_cell_s_box_is_the_one_searched_in_the_whole_image():
    from gvgraster.paths import free_path
    from gvgraster.transfers import _cell_box

    cells = np.zeros((300, 260), int)
    cells[40:260, 20:60] = cells[40:80, 20:220] = cells[40:260, 180:220] = 3  # a U, 200 pixels wide
    cells[100:200, 100:140] = 5
    a, b = np.array([250, 30]), np.array([250, 210])  # the two feet: no box of 32 pixels round them joins them
    box = _cell_box(cells, 3)
    assert (box[0].start, box[0].stop, box[1].start, box[1].stop) == (40, 260, 20, 220)
    whole = free_path(lambda b_: cells[b_] == 3, a, b, cells.shape)
    boxed = free_path(lambda b_: cells[b_] == 3, a, b, cells.shape, bounds=box)
    np.testing.assert_array_equal(boxed, whole)
    assert (cells[boxed[:, 0], boxed[:, 1]] == 3).all() and boxed[:, 0].min() < 80  # round by the top
