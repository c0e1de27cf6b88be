"""The configuration space of robots with a body (gvgraster.coverage.cspace), against
scipy's EDT, brute-force geometry and hand-made cases; and what cover does
where a robot does not fit."""

import dataclasses
import json

import numpy as np
import pytest
from scipy import ndimage as ndi

import drivecheck
from gvgraster._raster import segments_clear
from gvgraster.cli import main
from gvgraster.coverage.cspace import configuration_space, min_sqdist
from gvgraster.coverage.geodesic import Grid
from gvgraster.gvg.extract import extract_gvg
from references import MAPS, random_hole_map, read_free, read_trajectory


@pytest.mark.parametrize("radius, resolution, want", [(0.0, 1.0, 0), (0.15, 1.0, 1), (1.0, 1.0, 1), (1.5, 1.0, 3),
                                                      (2.0, 1.0, 4), (0.15, 0.05, 9), (0.1, 0.05, 4),
                                                      (0.151, 0.05, 10), (0.3, 0.1, 9)])
def test_min_sqdist_is_the_least_squared_distance_of_that_clearance(radius, resolution, want):
    assert min_sqdist(radius, resolution) == want
    assert np.sqrt(want) * resolution >= radius and (want == 0 or np.sqrt(want - 1) * resolution < radius)


def _independent(covered, free, radius, resolution=1.0, specks=None):
    """Covered pixels of clearance >= radius (scipy's EDT of the map with a
    blocked frame, the specks blocked), and of those the largest 4-connected piece."""
    blocked = ~free if specks is None else ~free | specks
    clearance = ndi.distance_transform_edt(np.pad(~blocked, 1))[1:-1, 1:-1] * resolution
    cspace = covered & (clearance >= radius)
    labels, n = ndi.label(cspace)
    if n == 0:
        return cspace, cspace
    return cspace, labels == 1 + np.argmax(np.bincount(labels.ravel())[1:])


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("radius", [1.0, 2.5, 4.0])
def test_the_cspace_is_the_edt_s_and_its_largest_piece(seed, radius):
    free, _ = random_hole_map(np.random.default_rng(seed), shape=(70, 90), holes=5, gap=3)
    gvg = extract_gvg(free)
    specks = np.zeros_like(free)
    if seed % 2:  # specks blocked in the map, free to the GVG's EDT
        rows, cols = np.nonzero(free)
        pick = np.random.default_rng(seed).choice(rows.size, 6, replace=False)
        specks[rows[pick], cols[pick]] = True
    cspace = configuration_space(Grid.from_mask(free), gvg.sqdist_p, specks if seed % 2 else None, radius)
    want, drivable = _independent(free & ~specks, free, radius, specks=specks if seed % 2 else None)
    np.testing.assert_array_equal(cspace.mask, want)
    np.testing.assert_array_equal(cspace.drivable, drivable)
    assert cspace.left_out["pixels"] == want.sum() - drivable.sum()


@pytest.mark.parametrize("seed", [1, 2, 5])
def test_detour_is_the_whole_images_path(seed):
    """CSpace.detour searches a box about its first pixel that grows until
    no route out of it can be as short: its path is the one the whole
    image's C-space grid gives, step for step, for near and far pairs,
    joined or not (the C-space in pieces), and as long as scipy's shortest
    path on the 8-connected graph of the C-space without cut corners."""
    from scipy.sparse.csgraph import dijkstra

    rng = np.random.default_rng(seed)
    free, _ = random_hole_map(rng, shape=(160, 200), holes=40, gap=3)
    cspace = configuration_space(Grid.from_mask(free), extract_gvg(free).sqdist_p, None, 3.5)
    pieces = ndi.label(cspace.mask)[0]
    assert pieces.max() > 1  # pieces that no route joins
    graph, index = drivecheck.cspace_graph(cspace.mask, 1.0)
    pixels = np.argwhere(cspace.mask)
    pairs = 0
    for k in range(60):
        a = pixels[rng.integers(len(pixels))]
        if k % 4 == 1:  # in another piece
            others = pixels[pieces[tuple(pixels.T)] != pieces[tuple(a)]]
            b = others[rng.integers(len(others))]
        else:  # anywhere, or near
            near = pixels[np.abs(pixels - a).max(axis=1) <= (400 if k % 4 == 0 else rng.integers(1, 25))]
            b = near[rng.integers(len(near))]
        got = cspace.detour(tuple(a), tuple(b))
        want = cspace.path(tuple(a), tuple(b), grid=cspace.mask_grid, ends=cspace.mask)
        length = dijkstra(graph, indices=index[tuple(a)])[index[tuple(b)]]
        if want is None:
            assert got is None and np.isinf(length)
        else:
            np.testing.assert_array_equal(got, want)
            assert np.hypot(*np.diff(got, axis=0).T).sum() == pytest.approx(length, rel=1e-12, abs=1e-12)
            pairs += 1
    assert 0 < pairs < 60


@pytest.mark.parametrize("turn", range(4))
@pytest.mark.parametrize("inner", [True, False])
def test_detour_leaves_its_first_box_for_a_shorter_way(turn, inner):
    """By hand: a wall between a and b with a door at row 72, outside the
    first box (rows 30-70), about 46 pixels away; and with ``inner`` a door
    inside it, reached round a second wall, about 75. The detour goes
    through the outer door, the map turned by 0, 90, 180 and 270 degrees."""
    free = np.ones((100, 100), bool)
    free[:, 43] = False
    free[72, 43] = True
    free[32, 43] = inner
    free[45, 22:43] = False  # the way to the inner door: round the left end of this wall
    a, b, door, other = (np.array(p) for p in ((50, 40), (50, 46), (72, 43), (32, 43)))
    for _ in range(turn):  # np.rot90 takes (r, c) to (99 - c, r)
        free = np.rot90(free)
        a, b, door, other = ((99 - p[1], p[0]) for p in (a, b, door, other))
    clearance = np.zeros((102, 102), np.int32)  # robots of radius 0: the C-space is every free pixel
    cspace = configuration_space(Grid.from_mask(np.ascontiguousarray(free)), clearance, None, 0.0)
    path = cspace.detour(tuple(a), tuple(b))
    assert list(door) in path.tolist() and list(other) not in path.tolist()
    np.testing.assert_array_equal(path, cspace.path(tuple(a), tuple(b), grid=cspace.mask_grid, ends=cspace.mask))


def test_several_components_each_get_their_largest_piece():
    free = np.zeros((30, 60), bool)
    free[2:28, 2:28] = True  # a room of 26 px ...
    free[2:28, 34:58] = True
    free[14, 28:34] = False  # (two rooms, apart)
    free[2:28, 13:15] = False  # the left one cut by a wall into two halves
    free[14, 13:15] = True  # with a door too narrow for radius 2
    free[2:5, 40:43] = False
    labels, _ = ndi.label(free)
    gvg_free = free
    sq = np.pad(ndi.distance_transform_edt(np.pad(gvg_free, 1))[1:-1, 1:-1] ** 2, 1).round().astype(np.int32)
    cspace = configuration_space(Grid.from_mask(free), sq, None, 2.0, components=labels)
    left, right = labels == labels[5, 5], labels == labels[5, 50]
    assert cspace.drivable[left].any() and cspace.drivable[right].any()
    assert not (cspace.drivable & left & (np.arange(60) < 13)).any() or not (
        cspace.drivable & left & (np.arange(60) > 14)).any()  # one half of the left room only
    assert cspace.rooms == tuple(sorted({int(labels[5, 5]), int(labels[5, 50])}))


def _touches_by_sampling(mask, a, b):
    """Brute force: sample the segment every 1e-3 px and look at every pixel
    whose square (closed) holds a sample."""
    n = int(np.ceil(np.hypot(*(b - a)) / 1e-3)) + 1
    p = a + np.linspace(0, 1, n)[:, None] * (b - a)
    ok = True
    for dr in (-0.5, 0.5):
        for dc in (-0.5, 0.5):  # a sample on a side or corner lies in both or all four squares
            r, c = np.floor(p[:, 0] + 0.5 + dr * 1e-7).astype(int), np.floor(p[:, 1] + 0.5 + dc * 1e-7).astype(int)
            inside = (r >= 0) & (r < mask.shape[0]) & (c >= 0) & (c < mask.shape[1])
            ok &= inside.all() and mask[r[inside], c[inside]].all()
    return ok


def test_segments_clear_against_brute_force():
    rng = np.random.default_rng(3)
    mask = rng.random((12, 15)) > 0.15
    a = rng.uniform([-0.4, -0.4], [11.4, 14.4], (300, 2))
    b = a + rng.normal(0, 3, (300, 2))
    got = segments_clear(mask, a, b)
    want = np.array([_touches_by_sampling(mask, p, q) for p, q in zip(a, b)])
    np.testing.assert_array_equal(got, want)
    assert got.any() and not got.all()


def test_segments_clear_by_hand():
    mask = np.ones((3, 3), bool)
    mask[0, 1] = False
    a = np.array([[1.0, 0.0], [1.0, 0.0], [2.0, 0.0], [0.0, 0.0], [2.0, 0.0], [1.0, 1.0], [0.0, 0.0]])
    b = np.array([[1.0, 2.0], [0.0, 1.0], [0.0, 2.0], [2.0, 2.0], [2.0, 2.0], [1.0, 1.0], [1.4, 0.4]])
    # along the middle row; up into the blocked pixel; both diagonals, each grazing a corner of it;
    # along the bottom row; a point; a segment that passes 0.1 px from its square
    assert segments_clear(mask, a, b).tolist() == [True, False, False, False, True, True, True]
    assert not segments_clear(mask, np.array([[0.0, 0.0]]), np.array([[0.0, 3.0]]))[0]  # leaves the image


def test_the_drivable_grid_cuts_no_corner():
    covered = np.ones((3, 3), bool)
    drivable = np.zeros((3, 3), bool)
    drivable[0, 0] = drivable[1, 1] = drivable[1, 0] = True  # (0, 1) beside the diagonal is not drivable
    sq = np.full((5, 5), 100, np.int32)
    cspace = configuration_space(Grid.from_mask(covered), sq, None, 0.0)
    cspace = dataclasses.replace(cspace, mask=drivable, drivable=drivable)
    path = cspace.path((0, 0), (1, 1))
    assert path.tolist() == [[0, 0], [1, 0], [1, 1]]  # round, not across the corner


def test_a_start_off_the_cspace_drives_onto_it_with_a_warning(tmp_path, capsys):
    free = read_free("corridor")
    rows, cols = np.nonzero(free)
    at_wall = np.flatnonzero(~ndi.binary_erosion(free, border_value=0)[rows, cols])[[0, -1]]
    inside = np.flatnonzero(ndi.binary_erosion(free, iterations=6, border_value=0)[rows, cols])[[0, -1]]
    pick = np.r_[at_wall, inside]
    start = tmp_path / "start.csv"
    start.write_text("x,y\n" + "".join(f"{cols[k] + 0.5},{free.shape[0] - rows[k] - 0.5}\n" for k in pick))
    out = tmp_path / "o"
    assert main(["cover", str(MAPS / "corridor.png"), "--start", str(start), "--robot-radius", "3",
                 "--out", str(out), "--no-figures", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert err.count("gvgraster: warning:") == 2 and "closer to a wall than the robot's radius 3" in err
    run = json.loads((out / "run.json").read_text())
    assert [e["robot"] for e in run["motion"]["entries"]] == [0, 1]
    step, t, phase, robot, xy, _ = read_trajectory(out / "trajectory.csv")
    data = drivecheck.read_folder(out)
    enter = [xy[(robot == k) & np.isin(phase, ("start", "enter"))] for k in (0, 1)]
    # the way in touches no blocked pixel (its clearance is below the radius: that is why it is taken)
    assert drivecheck.check_moves(data, drivecheck.segments_of(enter), check_length=False)["through_walls"] == 0
    for k, e in zip((0, 1), enter):  # it ends on the C-space, where the robot's other moves begin
        np.testing.assert_allclose(e[-1], run["motion"]["entries"][k]["entry"], atol=1e-6)
        assert data["clearance"][drivecheck.pixel_of(data["frame"], e[-1])] >= 3
    later = [xy[(robot == k) & ~np.isin(phase, ("start", "enter"))] for k in range(4)]
    later = [np.r_[e[-1:], rest] for e, rest in zip(enter, later[:2])] + later[2:]
    counts = drivecheck.check_moves(data, drivecheck.segments_of(later))
    assert counts["through_walls"] == counts["too_close"] == counts["too_long"] == 0


def test_cells_where_no_robot_fits_are_merged_or_refused(tmp_path, capsys):
    """--gvg strict keeps the doors' edges; at radius 12 px only one room has
    room for a robot: its cells take the others in (every merged cell then
    has a drivable pixel, by scipy's EDT), and without merging it is an error."""
    argv = ["cover", str(MAPS / "rooms_doors.png"), "--gvg", "strict", "--robot-radius", "12", "--robots", "8",
            "--no-figures", "--quiet"]
    out = tmp_path / "o"
    assert main(argv + ["--out", str(out)]) == 0
    import cv2

    cells = cv2.imread(str(out / "cells.png"), cv2.IMREAD_UNCHANGED).astype(int)
    free = cv2.imread(str(out / "free.png"), cv2.IMREAD_UNCHANGED) > 0
    _, drivable = _independent(cells > 0, free, 12.0)
    assert (np.bincount(cells[drivable], minlength=cells.max() + 1)[1:] > 0).all()
    run = json.loads((out / "run.json").read_text())
    assert run["cells"] < run["cells_before_merge"] and run["motion"]["cspace"]["left_out"]["pixels"] > 0
    edges = cv2.imread(str(out / "gvg_cells.png"), cv2.IMREAD_UNCHANGED).astype(int)
    without = sorted(set(range(1, edges.max() + 1)) - set(np.unique(edges[drivable]).tolist()))
    assert run["motion"]["cspace"]["gvg_cells_without_room"] == without and without
    drivecheck.assert_drivable(drivecheck.check_folder(out))
    # the strict GVG's edges through the doors are narrower than the robot, with no way round:
    # the route graph leaves them out and lists them
    assert json.loads((out / "route_graph.geojson").read_text())["gaps"]
    assert main(argv + ["--no-merge", "--out", str(tmp_path / "n")]) == 2
    assert "has no pixel where a robot fits" in capsys.readouterr().err
    assert not (tmp_path / "n").exists()


def test_no_robot_fits_anywhere_is_one_clear_error(tmp_path, capsys):
    assert main(["cover", str(MAPS / "t_junction.png"), "--robot-radius", "50", "--out", str(tmp_path / "o"),
                 "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no robot fits anywhere" in err[0] and "--robot-radius" in err[0]
