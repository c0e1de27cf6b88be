"""The transfers: where two cells meet, against a brute-force search over
all edge pairs, and the routes, against the definitions of drivable steps."""

import numpy as np
import pytest
from scipy import ndimage as ndi

from gvgraster.coverage.cspace import configuration_space
from gvgraster.coverage.geodesic import Grid
from gvgraster.coverage.transfers import _shared, route_to_neighbour
from gvgraster.gvg.cells import cell_adjacency, gvg_cells
from gvgraster.gvg.extract import extract_gvg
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


@pytest.mark.parametrize("name, radius", [("paper_four_holes", 0.15), ("rooms_doors", 2.0), ("t_junction", 4.0)])
def test_every_route_is_a_chain_of_drivable_steps_into_its_neighbour(name, radius):
    """Each route, checked by hand: from the robot, 8-adjacent pixel centres
    on drivable pixels (clearance >= the radius, from scipy's EDT of the
    free space with a blocked frame, in the largest 4-connected piece), no
    diagonal step past a pixel that is not, ending in the neighbour cell."""
    free = read_free(name)
    gvg = extract_gvg(free)
    cells = gvg_cells(gvg)
    cspace = configuration_space(Grid.from_mask(cells > 0), gvg.sqdist_p, None, radius)
    clearance = ndi.distance_transform_edt(np.pad(free, 1))[1:-1, 1:-1]
    labels, _ = ndi.label((cells > 0) & (clearance >= radius))
    drivable = labels == np.argmax(np.bincount(labels.ravel())[1:]) + 1
    assert (cspace.drivable == drivable).all()
    rng = np.random.default_rng(4)
    routes = 0
    for src, dst in cell_adjacency(gvg.graph).edges:
        for a, b in ((src, dst), (dst, src)):
            if not (drivable & (cells == a)).any() or not (drivable & (cells == b)).any():
                continue
            rows, cols = np.nonzero(drivable & (cells == a))
            k = rng.integers(rows.size)
            xy = gvg.frame.centres([rows[k]], [cols[k]])[0]
            points = route_to_neighbour(gvg, cspace, cells, a, b, xy)
            np.testing.assert_array_equal(points[0], xy)
            r, c = np.round(gvg.frame.to_pixel(points[:, 0], points[:, 1])).astype(int)
            step = np.abs(np.diff(np.c_[r, c], axis=0))
            assert drivable[r, c].all() and (step.max(axis=1) == 1).all()
            diagonal = np.flatnonzero(step.min(axis=1) == 1)
            assert drivable[r[diagonal], c[diagonal + 1]].all() and drivable[r[diagonal + 1], c[diagonal]].all()
            assert cells[r[-1], c[-1]] == b
            routes += 1
    assert routes >= 4
