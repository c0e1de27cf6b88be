import numpy as np
import pytest
from scipy import ndimage as ndi

from gvgraster._raster import RING, bounding_box
from gvgraster.exceptions import NoGVGError
from gvgraster.gvg.cells import gvg_cells
from gvgraster.gvg.extract import (
    _nearest,
    extract_gvg,
    free_components,
    gvg_to_dict,
    obstacle_labels,
    thin,
)
from gvgraster.gvg.skeleton import _removable_lut
from gvgraster.gvg.labels import padded_obstacles
from gvgraster.io.occupancy import read_map
from gvgraster.pipeline import build_map_gvg, prepare, run_settings
from references import MAPS, random_hole_map, read_free, symmetric_distances, voronoi_gvg

HOLE_MAPS = {"paper_four_holes": 4, "corridor": 2, "t_junction": 3}


def junction_degrees(gvg):
    return [gvg.graph.degree(n) for n, d in gvg.graph.nodes(data=True) if d["kind"] == "junction"]


def test_obstacle_labels_outer_boundary_and_holes():
    free = np.ones((7, 9), bool)
    free[0, 3] = False  # touches the border: part of C0
    free[3, 2] = False  # hole 1
    free[3, 6] = free[4, 7] = False  # hole 2, diagonal pixels are one obstacle
    obstacles, n = obstacle_labels(free)
    assert n == 3
    assert obstacles[0, 3] == 0
    assert obstacles[3, 2] == 1
    assert obstacles[3, 6] == obstacles[4, 7] == 2
    assert (obstacles[free] == -1).all()


def test_free_components_largest_first():
    free = np.zeros((5, 9), bool)
    free[1:4, 0:2] = True  # 6 px
    free[1:4, 4:9] = True  # 15 px
    free[0, 3] = True  # 1 px, 4-separated from the others
    largest, sizes = free_components(free)
    assert sizes.tolist() == [15, 6, 1]
    assert (largest == (np.arange(9) >= 4)[None, :] & free).all()


def test_removable_lut_matches_brute_force_simple_points():
    """Deletable = removing the centre changes neither the 8-connected
    foreground nor the 4-connected background of the 3x3 window (a simple
    point), and the centre is not an end point."""
    lut = _removable_lut()
    four = ndi.generate_binary_structure(2, 1)
    for code in range(256):
        win = np.zeros((3, 3), bool)
        for k, (dr, dc) in enumerate(RING):
            win[1 + dr, 1 + dc] = bool(code >> k & 1)
        with_c = win.copy()
        with_c[1, 1] = True
        # simple point test on a 5x5 canvas, background padded around
        a = np.pad(with_c, 1)
        b = np.pad(win, 1)
        fg_a = ndi.label(a, np.ones((3, 3)))[1]
        fg_b = ndi.label(b, np.ones((3, 3)))[1]
        bg_a = ndi.label(~a, four)[1]
        bg_b = ndi.label(~b, four)[1]
        neighbours = int(win.sum())
        simple = fg_a == fg_b and bg_a == bg_b and neighbours > 0
        assert lut[code] == (simple and neighbours >= 2), code


@pytest.mark.parametrize("seed", range(6))
def test_thin_preserves_topology_and_is_thin(seed):
    rng = np.random.default_rng(seed)
    mask = ndi.binary_dilation(rng.random((60, 80)) < 0.02, iterations=int(rng.integers(1, 4)))
    mask[[0, -1], :] = mask[:, [0, -1]] = False
    out = thin(mask)
    assert not (out & ~mask).any()
    eight, four = np.ones((3, 3)), ndi.generate_binary_structure(2, 1)
    assert ndi.label(out, eight)[1] == ndi.label(mask, eight)[1]
    assert ndi.label(~out, four)[1] == ndi.label(~mask, four)[1]
    # nothing left to delete: no removable pixel remains
    lut = _removable_lut()
    rows, cols = np.nonzero(out)
    code = sum(out[rows + dr, cols + dc].astype(int) << k for k, (dr, dc) in enumerate(RING))
    assert not lut[code].any()


def test_thin_does_not_modify_input():
    mask = np.zeros((10, 10), bool)
    mask[3:7, 2:8] = True
    before = mask.copy()
    thin(mask)
    assert (mask == before).all()


def test_single_hole_is_one_loop_without_node():
    gvg = extract_gvg(read_free("single_hole"))
    assert gvg.n_edges == 1
    assert junction_degrees(gvg) == []
    (edge,) = gvg.edges()
    assert edge["loop"] and edge["obstacles"] == (0, 1)
    data = gvg_to_dict(gvg)
    assert data["nodes"] == []
    assert data["edges"][0]["u"] is None and data["edges"][0]["v"] is None
    # a closed polyline
    assert data["edges"][0]["points"][0] == data["edges"][0]["points"][-1]


@pytest.mark.parametrize("name", HOLE_MAPS)
def test_bundled_hole_maps_have_euler_counts(name):
    m = HOLE_MAPS[name]
    gvg = extract_gvg(read_free(name))
    assert gvg.n_obstacles == m + 1
    assert gvg.n_edges == 3 * m - 3
    assert junction_degrees(gvg) == [3] * (2 * m - 2)


@pytest.mark.parametrize("seed", range(24))
def test_random_hole_maps_have_euler_counts(seed):
    """Euler: with every node of degree 3, E = 3M - 3 and V = 2M - 2. Where
    two Voronoi vertices lie closer than the raster resolves (four obstacles
    nearly on one circle; seed 10 has one), the node is split again."""
    free, m = random_hole_map(seed, holes=int(np.random.default_rng(seed).integers(2, 7)))
    gvg = extract_gvg(free)
    assert gvg.n_obstacles == m + 1
    assert gvg.n_edges == 3 * m - 3
    assert junction_degrees(gvg) == [3] * (2 * m - 2)
    # the GVG of holes is connected: nothing detached was dropped (a split
    # node's new edge once counted as -1 fragment)
    assert gvg.graph.graph["removed"]["fragments"] == 0


@pytest.mark.parametrize("name", list(HOLE_MAPS) + ["single_hole", "rooms_doors"])
def test_gvg_matches_polygon_voronoi_reference(name):
    free = read_free(name)
    gvg = extract_gvg(free)
    ours = np.argwhere(gvg.edge_labels > 0).astype(float)
    ref = voronoi_gvg(free)
    d_ours, d_ref = symmetric_distances(ours, ref)
    assert np.percentile(d_ours, 95) <= 1.5
    assert np.percentile(d_ref, 95) <= 1.5


@pytest.mark.parametrize("seed", range(4))
def test_random_maps_match_polygon_voronoi_reference(seed):
    free, _ = random_hole_map(100 + seed, holes=5)
    gvg = extract_gvg(free)
    d_ours, d_ref = symmetric_distances(np.argwhere(gvg.edge_labels > 0).astype(float), voronoi_gvg(free))
    assert np.percentile(d_ours, 95) <= 1.5
    assert np.percentile(d_ref, 95) <= 1.5


def test_graph_schema_and_frame():
    free = read_free("paper_four_holes")
    gvg = extract_gvg(free, resolution=0.5, origin=(-10.0, 20.0))
    height = free.shape[0]
    for n, d in gvg.junctions():
        r, c = d["pixel"]
        assert free[r, c]
        assert d["xy"] == pytest.approx((-10 + (c + 0.5) * 0.5, 20 + (height - r - 0.5) * 0.5))
        assert d["radius"] == pytest.approx(gvg.clearance[r, c])
        # one closest point on each of the three obstacles, on the node circle
        assert len({o for o, _, _ in d["closest"]}) == 3
        for _, x, y in d["closest"]:
            assert np.hypot(x - d["xy"][0], y - d["xy"][1]) == pytest.approx(d["radius"], abs=1.5 * 0.5)
    for u, v, d in gvg.graph.edges(data=True):
        path = d["pixels"]
        assert free[path[:, 0], path[:, 1]].all()
        assert (np.abs(np.diff(path, axis=0)).max(axis=1) == 1).all()  # 8-connected, in order
        assert (gvg.edge_labels[path[:, 0], path[:, 1]] == d["id"]).all()
        assert np.allclose(d["points"][0], gvg.graph.nodes[u]["xy"])
        assert np.allclose(d["points"][-1], gvg.graph.nodes[v]["xy"])
        assert d["length"] == pytest.approx(np.linalg.norm(np.diff(d["points"], axis=0), axis=1).sum())
        assert d["obstacles"][0] < d["obstacles"][1]
    assert sorted(d["id"] for d in gvg.edges()) == list(range(1, gvg.n_edges + 1))


def test_bounding_box_by_hand():
    mask = np.zeros((10, 12), bool)
    mask[3, 4] = mask[5, 9] = True
    assert bounding_box(mask) == (slice(3, 6), slice(4, 10))
    assert bounding_box(mask, pad=1) == (slice(2, 7), slice(3, 11))
    assert bounding_box(mask, pad=4) == (slice(0, 10), slice(0, 12))  # as far as the image goes
    assert bounding_box(mask, pad=1, relative=0.5) == (slice(1, 8), slice(2, 12))  # 0.5 * 5 columns: 2
    assert bounding_box(np.zeros((3, 3), bool)) is None


@pytest.mark.parametrize("seed", range(6))
def test_nearest_blocked_pixels_from_the_free_box_are_scipys_on_the_whole_image(seed):
    """_nearest runs the feature transform on the free pixels' bounding box:
    its features, ties included, must be those of the whole image."""
    rng = np.random.default_rng(seed)
    for _ in range(40):
        height, width = rng.integers(5, 60, 2)
        free = np.zeros((height, width), bool)
        h, w = rng.integers(1, height + 1), rng.integers(1, width + 1)
        top, left = rng.integers(0, height - h + 1), rng.integers(0, width - w + 1)
        free[top:top + h, left:left + w] = rng.random((h, w)) < rng.uniform(0.5, 1.0)  # many equal distances
        free_p = np.pad(free, 1)
        feature_flat, sqdist, _ = _nearest(free_p, padded_obstacles(free))
        rows, cols = ndi.distance_transform_edt(free_p, return_distances=False, return_indices=True)
        own_rows, own_cols = np.indices(free_p.shape)
        np.testing.assert_array_equal(feature_flat, rows * free_p.shape[1] + cols)
        np.testing.assert_array_equal(sqdist, (rows - own_rows) ** 2 + (cols - own_cols) ** 2)


def test_after_cells_keeps_only_the_clearance():
    free = read_free("t_junction")
    gvg = extract_gvg(free)
    lean = gvg.after_cells()
    assert np.array_equal(lean.sqdist_p, gvg.sqdist_p)
    assert not np.shares_memory(lean.sqdist_p, gvg.feature_p)  # the feature transform's array can go
    assert np.array_equal(lean.clearance, ndi.distance_transform_edt(np.pad(free, 1))[1:-1, 1:-1])
    assert lean.graph is gvg.graph and lean.n_edges == gvg.n_edges
    for name in ("obstacles_p", "feature_p", "near_p", "band_p", "edge_labels_p"):
        assert getattr(lean, name) is None
    with pytest.raises(ValueError, match="near_p was let go"):
        lean.nearest_obstacle
    with pytest.raises(ValueError, match="near_p was let go"):
        gvg_cells(lean)


def test_a_cover_scene_keeps_its_gvg_after_the_cells():
    occupancy = read_map(MAPS / "t_junction.png")
    scene = prepare(occupancy, run_settings({"robots": 3}))
    gvg = scene.map_gvg.gvg
    assert gvg.feature_p is None and gvg.near_p is None
    assert scene.cspace.sqdist_p is gvg.sqdist_p  # the C-space holds nothing of the feature transform
    assert np.array_equal(gvg.sqdist_p, build_map_gvg(occupancy).gvg.sqdist_p)


def test_edge_obstacle_pairs_are_the_nearest_obstacles_along_the_edge():
    gvg = extract_gvg(read_free("t_junction"))
    near = gvg.nearest_obstacle
    for d in gvg.edges():
        r, c = d["pixels"][len(d["pixels"]) // 2]
        seen = set(near[r - 1:r + 2, c - 1:c + 2].ravel()) - {-1}
        assert seen == set(d["obstacles"])


def test_one_pixel_gap_between_two_holes_carries_their_edge():
    """Every pixel of a 1-px gap is at distance 1 from both holes: the edge
    between them runs through it, and Euler's counts hold (M = 2)."""
    free = np.ones((40, 62), bool)
    free[15:25, 10:30] = False
    free[15:25, 31:51] = False  # column 30 is the gap
    gvg = extract_gvg(free)
    assert gvg.n_edges == 3 and junction_degrees(gvg) == [3, 3]
    (gap,) = [d for d in gvg.edges() if d["obstacles"] == (1, 2)]
    assert (gap["pixels"][:, 1] == 30).sum() >= 9


def test_auto_roadmap_runs_through_a_one_pixel_door():
    free = np.zeros((30, 61), bool)
    free[1:29, 1:30] = True
    free[1:29, 31:60] = True
    free[14, 30] = True  # the door in the wall between two rooms
    gvg = extract_gvg(free, criterion="auto")
    on = gvg.edge_labels > 0
    assert on[14, 29:32].all()
    assert on[:, :30].any() and on[:, 31:].any()  # into both rooms


def test_no_hole_means_no_gvg():
    free = np.ones((30, 40), bool)
    with pytest.raises(NoGVGError, match="only 1 obstacle"):
        extract_gvg(free)


def test_no_hole_error_names_the_parameter_not_a_flag():
    with pytest.raises(NoGVGError, match="or use criterion=auto$"):
        extract_gvg(np.ones((30, 40), bool))


def test_the_cli_names_the_flag_instead(tmp_path, capsys):
    import cv2

    from gvgraster.cli import main

    cv2.imwrite(str(tmp_path / "open.png"), np.full((30, 40), 255, np.uint8))
    assert main(["gvg", str(tmp_path / "open.png"), "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.strip().endswith("or use --gvg auto")


@pytest.mark.parametrize("kwargs, error, match", [
    ({"criterion": "exact"}, ValueError, r"criterion must be one of \('strict', 'auto'\), got 'exact'"),
    ({"resolution": 0.0}, ValueError, "resolution must be finite and positive; got 0.0"),
    ({"resolution": "fine"}, TypeError, "resolution must be a number; got 'fine'"),
    ({"ratio": -1.0}, ValueError, "ratio must be finite and non-negative; got -1.0"),
    ({"spur_length": float("nan")}, ValueError, "spur_length must be finite and non-negative; got nan"),
    ({"robot_radius": float("inf")}, ValueError, "robot_radius must be finite and non-negative; got inf"),
    ({"components": np.ones((3, 3), np.int32)}, ValueError,
     r"components must have the shape of free, \(30, 40\); got \(3, 3\)"),
], ids=["criterion", "resolution", "resolution-type", "ratio", "spur_length", "robot_radius", "components"])
def test_extract_gvg_checks_arguments_before_any_work(kwargs, error, match, monkeypatch):
    def no_work(*args):
        raise AssertionError("the distance transform ran before the arguments were checked")

    monkeypatch.setattr("gvgraster.gvg.extract._nearest", no_work)
    with pytest.raises(error, match=match):
        extract_gvg(np.ones((30, 40), bool), **kwargs)


def test_extract_gvg_wants_a_2d_free_space():
    with pytest.raises(ValueError, match=r"free must be a 2-D array; got shape \(5,\)"):
        extract_gvg(np.ones(5, bool))


def test_extract_gvg_does_not_modify_input():
    free = read_free("corridor")
    before = free.copy()
    extract_gvg(free)
    assert (free == before).all()


def test_degree_two_pixels_never_become_nodes():
    gvg = extract_gvg(read_free("paper_four_holes"))
    skeleton = gvg.edge_labels > 0
    for n, d in gvg.junctions():
        r, c = d["pixel"]
        win = skeleton[r - 1:r + 2, c - 1:c + 2]
        assert win.sum() >= 3  # three edges leave every node
    assert all(d["kind"] != "end" for _, d in gvg.junctions())
