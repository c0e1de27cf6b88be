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
