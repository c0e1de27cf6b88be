import networkx as nx
import numpy as np
import pytest

from gvgraster.gvg.cells import cell_adjacency, cell_areas, gvg_cells
from gvgraster.gvg.extract import extract_gvg
from references import random_hole_map, ray_parents_by_arrays, read_free, retraction_labels

BUNDLED = ["paper_four_holes", "corridor", "t_junction", "single_hole", "rooms_doors"]


def check_partition(gvg, cells):
    assert cells.dtype == np.int32 and cells.shape == gvg.free.shape
    assert ((cells > 0) == gvg.free).all()
    ids = np.unique(cells[cells > 0])
    assert ids.tolist() == list(range(1, gvg.n_edges + 1))
    for d in gvg.edges():
        r, c = d["pixels"].T
        assert (cells[r, c] == d["id"]).all()


@pytest.mark.parametrize("name", BUNDLED)
def test_cells_partition_the_free_space_and_hold_their_edge(name):
    gvg = extract_gvg(read_free(name))
    check_partition(gvg, gvg_cells(gvg))


@pytest.mark.parametrize("seed", range(8))
def test_cells_partition_random_maps(seed):
    free, _ = random_hole_map(seed, holes=int(np.random.default_rng(seed).integers(1, 7)))
    gvg = extract_gvg(free)
    check_partition(gvg, gvg_cells(gvg))


def agreement(free, seed=0, sample=6000):
    gvg = extract_gvg(free)
    cells = gvg_cells(gvg)
    pts = np.argwhere(free)
    pts = pts[np.random.default_rng(seed).permutation(len(pts))[:sample]]
    ref, alternative = retraction_labels(free, gvg.edge_labels, pts)
    resolved = ref > 0
    got = cells[pts[resolved, 0], pts[resolved, 1]]
    return np.mean((got == ref[resolved]) | (got == alternative[resolved])), resolved.mean()


@pytest.mark.parametrize("name", ["paper_four_holes", "corridor", "t_junction", "single_hole"])
def test_cells_agree_with_exact_retraction(name):
    agree, resolved = agreement(read_free(name))
    assert resolved > 0.99
    assert agree >= 0.995  # measured 0.997-1.0


@pytest.mark.parametrize("seed", range(4))
def test_cells_agree_with_exact_retraction_on_random_maps(seed):
    """Maps of the paper's size; the disagreements lie along the cut
    segments and staircased obstacle faces, where both labellings round."""
    free, _ = random_hole_map(50 + seed, shape=(247, 372), holes=4 + seed % 3)
    agree, resolved = agreement(free, seed)
    assert resolved > 0.99
    assert agree >= 0.995  # measured 0.9967-0.9983


@pytest.mark.parametrize("seed", range(8))
def test_cells_agree_with_exact_retraction_on_small_maps(seed):
    """160 x 220 maps, where node circles and cut segments are a larger
    share of the pixels: measured 0.994-0.998 on these seeds, 0.9898 at
    worst over seeds 0-39 (seed 13: a staircased polygon face)."""
    free, _ = random_hole_map(seed, holes=int(np.random.default_rng(seed).integers(2, 7)))
    agree, resolved = agreement(free, seed)
    assert resolved > 0.99
    assert agree >= 0.99


def test_cell_boundaries_are_the_node_cut_segments():
    """Points just either side of a node's cut segment (node -> closest point)
    lie in different cells, and each side's cell is an edge at that node."""
    gvg = extract_gvg(read_free("paper_four_holes"))
    cells = gvg_cells(gvg)
    height = gvg.free.shape[0]
    for n, d in gvg.junctions():
        incident = {e["id"] for _, _, e in gvg.graph.edges(n, data=True)}
        x0, y0 = d["xy"]
        for _, x1, y1 in d["closest"]:
            direction = np.array([x1 - x0, y1 - y0]) / np.hypot(x1 - x0, y1 - y0)
            normal = np.array([-direction[1], direction[0]])
            mid = np.array([x0, y0]) + 0.5 * d["radius"] * direction
            sides = []
            for sign in (-1, 1):
                x, y = mid + sign * 4.0 * normal
                sides.append(cells[int(height - y), int(x)])
            assert sides[0] != sides[1]
            assert set(sides) <= incident


def test_cell_adjacency_of_a_theta_graph():
    gvg = extract_gvg(read_free("corridor"))
    adj = cell_adjacency(gvg.graph)
    assert nx.utils.graphs_equal(adj, nx.complete_graph([1, 2, 3]))


def test_cell_adjacency_paper_map():
    gvg = extract_gvg(read_free("paper_four_holes"))
    adj = cell_adjacency(gvg.graph)
    assert sorted(adj.nodes) == list(range(1, 10))
    assert nx.is_connected(adj)
    # every node joins three cells pairwise: 6 nodes x 3 pairs, minus shared pairs
    pairs = set()
    for n in gvg.graph.nodes:
        ids = sorted(e["id"] for _, _, e in gvg.graph.edges(n, data=True))
        pairs |= {(a, b) for i, a in enumerate(ids) for b in ids[i + 1:]}
    assert set(map(tuple, map(sorted, adj.edges))) == pairs


def test_cell_areas_sum_to_the_free_area():
    free = read_free("t_junction")
    gvg = extract_gvg(free, resolution=0.05)
    cells = gvg_cells(gvg)
    areas = cell_areas(cells, gvg.n_edges, pixel_area=0.05 ** 2)
    assert areas.shape == (6,)
    assert areas.sum() == pytest.approx(free.sum() * 0.05 ** 2)
    assert (areas > 0).all()


def test_a_disconnected_strict_gvg_keeps_every_piece_unless_asked():
    """Two discs far apart in a narrow map: the points between them are
    nearest the side walls, one obstacle with the frame, so no GVG curve joins
    the discs' two loops. ``connected=False`` (``gvgraster gvg``) keeps both;
    coverage keeps the larger."""
    rows, cols = np.mgrid[:300, :100]
    free = (np.hypot(rows - 50, cols - 50) > 10) & (np.hypot(rows - 250, cols - 50) > 10)
    gvg = extract_gvg(free, connected=False)
    assert sorted(d["obstacles"] for d in gvg.edges()) == [(0, 1), (0, 2)]
    assert all(d["loop"] for d in gvg.edges()) and not gvg.junctions()
    check_partition(gvg, gvg_cells(gvg))
    assert gvg_cells(gvg)[30, 50] != gvg_cells(gvg)[270, 50]
    largest = extract_gvg(free)
    assert largest.n_edges == 1 and largest.graph.graph["removed"]["fragments"] == 1


@pytest.mark.parametrize("name", ["rooms_doors", "paper_four_holes", "random"])
def test_ray_parents_are_those_of_the_array_statement(monkeypatch, name):
    """The compiled rays' parents equal the whole-array statement's, on the
    pixels and arrays the cells really ask about."""
    from gvgraster.gvg import _cells

    asked = []
    compiled = _cells.ray_parents

    def recording(idx, feat, sq, near, width, tan):
        got = compiled(idx, feat, sq, near, width, tan)
        asked.append((idx, feat, sq, near, width, got.copy()))  # (the caller fills in the steepest ascents)
        return got

    monkeypatch.setattr(_cells, "ray_parents", recording)
    free = random_hole_map(5, holes=6)[0] if name == "random" else read_free(name)
    gvg_cells(extract_gvg(free))
    assert asked and asked[0][0].size > 100
    for idx, feat, sq, near, width, got in asked:
        np.testing.assert_array_equal(got, ray_parents_by_arrays(idx, feat, sq, near, width))
