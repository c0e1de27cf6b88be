"""Real-map features: the "auto" GVG criterion, cleaning, merging cells."""

import cv2
import networkx as nx
import numpy as np
import pytest
from scipy import ndimage as ndi

from gvgraster.gvg.cells import cell_adjacency, gvg_cells
from gvgraster.gvg.extract import extract_gvg
from gvgraster.io.occupancy import OccupancyMap
from gvgraster.merge import merge_cells
from gvgraster.pipeline import build_map_gvg, remove_small_obstacles
from references import PUBLIC, random_hole_map, read_free


def rooms_map():
    """Six rooms off a corridor, every wall joined to the outer wall: one
    obstacle, so the paper's GVG is empty."""
    img = np.zeros((160, 300), np.uint8)
    img[10:150, 10:290] = 255
    img[70:90, :] = 0          # corridor walls ...
    img[74:86, 10:290] = 255   # ... and the corridor
    for c in (100, 200):       # walls between rooms
        img[:, c:c + 6] = 0
    img[74:86, :] = 255
    img[10:150, [0, -1]] = 0
    for c0 in (40, 140, 240):  # doors
        img[70:74, c0:c0 + 14] = 255
        img[86:90, c0 + 5:c0 + 19] = 255
    return img > 127


@pytest.mark.parametrize("name", ["paper_four_holes", "corridor", "t_junction", "single_hole", "rooms_doors"])
def test_auto_equals_strict_on_maps_with_convex_holes(name):
    free = read_free(name)
    strict, auto = extract_gvg(free), extract_gvg(free, criterion="auto")
    assert ((strict.edge_labels > 0) == (auto.edge_labels > 0)).all()


@pytest.mark.parametrize("seed", range(4))
def test_auto_equals_strict_on_random_hole_maps(seed):
    free, _ = random_hole_map(200 + seed, shape=(247, 372), holes=5)
    strict, auto = extract_gvg(free), extract_gvg(free, criterion="auto")
    assert ((strict.edge_labels > 0) == (auto.edge_labels > 0)).all()


def test_auto_contains_strict_where_holes_are_not_convex():
    free = read_free("paper_four_holes").copy()
    free[150:160, 200:330] = False  # an L: the rotated box gets an arm
    strict, auto = extract_gvg(free), extract_gvg(free, criterion="auto")
    ours = auto.edge_labels > 0
    near = cv2.dilate(ours.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    assert near[strict.edge_labels > 0].mean() > 0.99


def test_auto_gives_rooms_a_connected_roadmap_without_corner_spurs():
    free = rooms_map()
    with pytest.raises(Exception, match="only 1 obstacle"):
        extract_gvg(free)
    gvg = extract_gvg(free, criterion="auto")
    assert nx.is_connected(gvg.graph)
    on = gvg.edge_labels > 0
    rooms = [(slice(10, 70), slice(10, 100)), (slice(10, 70), slice(106, 200)), (slice(10, 70), slice(206, 290)),
             (slice(90, 150), slice(10, 100)), (slice(90, 150), slice(106, 200)), (slice(90, 150), slice(206, 290))]
    for box in rooms:
        assert on[box].any(), "a room without roadmap"
    # no spur into any room corner: the roadmap keeps away from the corners
    dist = cv2.distanceTransform(free.astype(np.uint8), cv2.DIST_L2, 5)
    assert dist[on].min() >= 4
    cells = gvg_cells(gvg)
    assert ((cells > 0) == free).all()


def test_an_ellipse_gets_its_central_ridge():
    img = np.zeros((120, 120), np.uint8)
    cv2.ellipse(img, (60, 60), (50, 30), 0, 0, 360, 255, -1)
    gvg = extract_gvg(img > 127, criterion="auto")
    assert gvg.n_edges == 1
    (edge,) = gvg.edges()
    rows, cols = edge["pixels"].T
    assert np.ptp(rows) <= 1 and abs(rows.mean() - 60) <= 1 and abs(cols.mean() - 60) <= 2
    # within the medial axis, which spans 2 (a - b^2 / a) = 64 px
    assert 20 <= edge["length"] <= 64


def test_a_disc_gets_its_principal_axis():
    img = np.zeros((120, 120), np.uint8)
    cv2.circle(img, (60, 60), 50, 255, -1)
    free = img > 127
    gvg = extract_gvg(free, criterion="auto")
    assert gvg.n_edges == 1
    (edge,) = gvg.edges()
    r, c = edge["pixels"].T
    assert np.hypot(r - 60, c - 60).min() <= 1  # through the centre
    assert edge["length"] > 90  # across the disc
    assert (gvg_cells(gvg)[free] == 1).all()


def test_remove_small_obstacles():
    free = np.ones((30, 30), bool)
    free[5:7, 5:7] = False      # 4 px: removed
    free[15:20, 15:20] = False  # 25 px: kept
    free[0:2, 10:12] = False    # touches the border: part of the outer wall, kept
    out, removed = remove_small_obstacles(free, 10)
    np.testing.assert_allclose(removed, [[5.5, 5.5, 4]])  # centroid (row, col), area
    assert out[5:7, 5:7].all() and not out[15:20, 15:20].any() and not out[0:2, 10:12].any()
    assert not free[5:7, 5:7].any()  # input unchanged


def test_robot_radius_cuts_a_leaf_back_to_where_a_robot_fits():
    """A 2-px slit (a scan streak) out of a room: its ridge is kept at
    radius 0 and cut back to clearance >= the radius otherwise."""
    free = np.zeros((60, 220), bool)
    free[10:50, 10:150] = True   # a room, clearance up to 20 px
    free[29:31, 150:200] = True  # the slit, clearance 1 px
    clearance = ndi.distance_transform_edt(np.pad(free, 1))[1:-1, 1:-1]
    bare = extract_gvg(free, criterion="auto")
    assert (bare.edge_labels[:, 150:] > 0).sum() >= 45
    for radius in (3.0, 6.0):
        gvg = extract_gvg(free, criterion="auto", robot_radius=radius)
        on = gvg.edge_labels > 0
        assert not on[:, 150:].any()
        assert clearance[on].max() == 20  # still through the room
        ends = [d["pixel"] for _, d in gvg.graph.nodes(data=True) if d["kind"] == "end"]
        assert all(clearance[r, c] >= radius for r, c in ends)
        assert gvg.graph.graph["removed"]["trimmed_tips"] >= 1


def test_robot_radius_drops_edges_through_cracks_narrower_than_the_robot():
    """Two rooms joined by a 15-px door and a 2-px crack: the wall piece
    between them is an obstacle of its own, so the GVG loops round it
    through both; a robot of radius 3 px only fits through the door."""
    free = np.zeros((60, 240), bool)
    free[10:50, 10:150] = True
    free[10:50, 160:230] = True
    free[20:35, 150:160] = True  # the door
    free[44:46, 150:160] = True  # the crack
    bare = extract_gvg(free, criterion="auto")
    assert (bare.edge_labels[44:46, 150:160] > 0).any()
    gvg = extract_gvg(free, criterion="auto", robot_radius=3.0)
    assert not (gvg.edge_labels[44:46, 150:160] > 0).any()
    assert (gvg.edge_labels[20:35, 150:160] > 0).sum() == 10  # straight through the door
    assert nx.is_connected(gvg.graph)
    # listed at its narrowest pixel, in world units (resolution 1, origin 0)
    crack = [d for d in gvg.graph.graph["removed"]["narrow"] if d["length"] > 10]
    assert len(crack) == 1
    row, col = 60 - crack[0]["y"] - 0.5, crack[0]["x"] - 0.5
    assert 44 <= row <= 45 and 150 <= col <= 159


def test_removed_obstacles_and_spurs_are_listed_in_world_units():
    free = np.zeros((40, 60), bool)
    free[2:38, 2:58] = True
    free[9:11, 19:21] = False  # 4 px at 0.5 m/px: 1 m^2, removed below 1.5
    free[20:30, 30:40] = False  # 25 m^2, kept
    occupancy = OccupancyMap(free=free, resolution=0.5, origin=(1.0, 2.0), source="<array>")
    result = build_map_gvg(occupancy, gvg="auto", min_obstacle_area=1.5, spur_length=1.0)
    # centroid (row 9.5, col 19.5); y counts up from the lower edge, 40 rows
    assert result.removed_obstacles == [{"x": 1.0 + 20 * 0.5, "y": 2.0 + (40 - 10) * 0.5, "area": 1.0}]
    assert result.gvg.n_obstacles == 2
    spurs = result.gvg.graph.graph["removed"]["spurs"]
    assert spurs and all(0 < s["length"] < 20 for s in spurs)
    assert all(2 <= s["x"] <= 1 + 30 and 3 <= s["y"] <= 2 + 20 for s in spurs)  # inside the map


def test_merge_cells_joins_light_cells_until_each_holds_a_robot():
    path = nx.path_graph([1, 2, 3, 4])
    masses = np.array([1.0, 5.0, 2.0, 7.0])  # M = 15
    # 3 robots: a share needs mass 5. 1 joins 2 (6); 3 (2) joins the lighter
    # of {1, 2} (6) and 4 (7); then the lightest, 4 (7), holds a robot
    assert merge_cells(path, masses, 3).tolist() == [0, 1, 1, 1, 2]
    assert merge_cells(path, masses, 1).tolist() == [0, 1, 1, 1, 1]
    # 20 robots: a share needs 0.75, every cell has it; nothing merges
    assert merge_cells(path, masses, 20).tolist() == [0, 1, 2, 3, 4]


def test_merge_cells_prefers_the_compact_union():
    from gvgraster.gvg.cells import cell_moments

    labels = np.zeros((30, 60), np.int32)
    labels[0:10, 0:10] = 1   # the light cell
    labels[0:10, 10:20] = 2  # beside it: the union is a 10 x 20 block
    labels[10:12, 0:60] = 3  # below it, a long strip: the union is an L, lighter than 2
    adjacency = nx.Graph([(1, 2), (1, 3)])
    masses = np.array([1.0, 100.0, 80.0])
    moments = cell_moments(labels, 3)
    assert moments[:, 0].tolist() == [100, 100, 120]
    assert merge_cells(adjacency, masses, 3, moments=moments).tolist() == [0, 1, 1, 2]
    assert merge_cells(adjacency, masses, 3).tolist() == [0, 1, 2, 1]  # without moments: the lightest


def test_merged_cells_are_connected_and_hold_a_robot_each():
    gvg = extract_gvg(read_free("paper_four_holes"))
    adjacency = cell_adjacency(gvg.graph)
    rng = np.random.default_rng(4)
    for k in range(1, 12):
        masses = rng.uniform(0.1, 3.0, 9)
        group = merge_cells(adjacency, masses, k)
        merged = np.bincount(group[1:], weights=masses)[1:]
        assert group.max() <= k and (k * merged / masses.sum() >= 1 - 1e-12).all()
        for g in range(1, group.max() + 1):
            members = [c for c in range(1, 10) if group[c] == g]
            assert nx.is_connected(adjacency.subgraph(members))
            # only cells short of a robot join others: a merged cell holds at
            # most one cell that had a share of one robot on its own
            assert (k * masses[np.array(members) - 1] / masses.sum() >= 1).sum() <= 1


@pytest.mark.skipif(not PUBLIC.is_dir(), reason=f"{PUBLIC} is absent")
@pytest.mark.parametrize("path", ["rtv-Stage/simple_rooms.png", "ros-planning-navigation_tutorials/lse_arena.yaml",
                                  "rtv-Stage/rink.png", "movingai/room-64-64-8.map"])
def test_cover_runs_on_real_maps(path, tmp_path):
    import json

    from gvgraster.cli import main

    out = tmp_path / "o"
    assert main(["cover", str(PUBLIC / path), "--out", str(out), "--no-figures", "--quiet", "--steps", "40"]) == 0
    alloc = json.loads((out / "allocation.json").read_text())
    assert sum(c["final"] for c in alloc["cells"]) == 20 and min(c["final"] for c in alloc["cells"]) >= 1


def two_rooms_png(path):
    img = np.full((120, 260), 255, np.uint8)
    img[:, 120:140] = 0  # a wall: two free components
    cv2.circle(img, (50, 60), 15, 0, -1)
    cv2.rectangle(img, (80, 20), (100, 40), 0, -1)
    cv2.circle(img, (200, 50), 20, 0, -1)
    cv2.circle(img, (190, 95), 10, 0, -1)
    cv2.rectangle(img, (230, 80), (245, 100), 0, -1)
    cv2.imwrite(str(path), img)


def test_component_all_covers_every_component_without_passing_robots(tmp_path):
    import csv
    import json

    from gvgraster.cli import main

    two_rooms_png(tmp_path / "two.png")
    out = tmp_path / "o"
    assert main(["cover", str(tmp_path / "two.png"), "--component", "all", "--out", str(out), "--quiet",
                 "--no-figures", "--steps", "30"]) == 0
    cells = cv2.imread(str(out / "cells.png"), cv2.IMREAD_UNCHANGED)
    assert ((cells > 0) == (cv2.imread(str(tmp_path / "two.png"), cv2.IMREAD_GRAYSCALE) > 127)).all()
    edges = cv2.imread(str(out / "gvg_cells.png"), cv2.IMREAD_UNCHANGED)
    assert len(set(np.unique(edges[:, :120])) - {0}) == 3  # 3M - 3 GVG cells on each side
    assert len(set(np.unique(edges[:, 140:])) - {0}) == 6
    left, right = set(np.unique(cells[:, :120])) - {0}, set(np.unique(cells[:, 140:])) - {0}
    assert left and right and not left & right  # merged cells never span the wall
    alloc = json.loads((out / "allocation.json").read_text())
    final = {c["id"]: c["final"] for c in alloc["cells"]}
    assert sum(final.values()) == 20 and min(final.values()) >= 1
    side = {}
    with open(out / "trajectory.csv") as handle:
        for row in csv.DictReader(handle):
            side.setdefault(row["robot"], set()).add(float(row["x"]) < 130)
    assert all(len(s) == 1 for s in side.values())  # no robot changes component
    assert sum(final[c] for c in left) == sum(1 for s in side.values() if True in s)
    # the default still covers the largest component only
    out2 = tmp_path / "o2"
    assert main(["cover", str(tmp_path / "two.png"), "--out", str(out2), "--quiet", "--no-figures",
                 "--steps", "5"]) == 0
    only = cv2.imread(str(out2 / "cells.png"), cv2.IMREAD_UNCHANGED)
    assert (only[:, :120] > 0).any() != (only[:, 140:] > 0).any()  # one side, not both


def test_component_all_fills_free_specks(tmp_path):
    import json

    from gvgraster.cli import main

    two_rooms_png(tmp_path / "two.png")
    img = cv2.imread(str(tmp_path / "two.png"), cv2.IMREAD_GRAYSCALE)
    for r in (20, 50, 80):
        img[r:r + 2, 125:127] = 255  # three 4-px free pockets inside the wall
    cv2.imwrite(str(tmp_path / "two.png"), img)
    out = tmp_path / "o"
    assert main(["cover", str(tmp_path / "two.png"), "--component", "all", "--robots", "4",
                 "--min-obstacle-area", "10", "--out", str(out), "--no-figures", "--quiet"]) == 0
    run = json.loads((out / "run.json").read_text())
    assert run["removed"]["free_specks"] == 3
    assert len(run["free_components"]) == 2 and run["uncovered_components"] == []
    assert not cv2.imread(str(out / "cells.png"), cv2.IMREAD_UNCHANGED)[:, 120:140].any()


def test_component_all_with_too_few_robots_leaves_the_lightest_out(tmp_path, capsys):
    import json

    from gvgraster.cli import main

    two_rooms_png(tmp_path / "two.png")
    out = tmp_path / "o"
    assert main(["cover", str(tmp_path / "two.png"), "--component", "all", "--robots", "1",
                 "--out", str(out), "--no-figures"]) == 0
    stdout, err = capsys.readouterr()
    assert err.splitlines() == ["gvgraster: warning: 1 robots for 2 free components: 1 get no robot "
                                "and are not covered (listed in run.json); add robots to cover them"]
    assert "1 free components without a robot" in stdout
    # the left room, less of it blocked, is the heavier under the uniform density
    run = json.loads((out / "run.json").read_text())
    sizes = run["free_components"]
    assert run["uncovered_components"] == [sizes[1]] and sizes[0] > sizes[1]
    cells = cv2.imread(str(out / "cells.png"), cv2.IMREAD_UNCHANGED)
    assert cells[:, :120].any() and not cells[:, 140:].any()
    # J leaves the room without a robot out and counts its pixels (no specks here)
    assert run["J"]["unreached_pixels"] == sizes[1]
