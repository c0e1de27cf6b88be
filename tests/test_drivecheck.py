"""The drivability checker (tests/drivecheck.py) on tiny hand-made output folders.

Unless a test says otherwise: resolution 1, origin (0, 0), yaw 0, so the
centre of pixel (row, col) of an H-row map is (col + 0.5, H - row - 0.5).
"""

import csv
import json
import math

import cv2
import numpy as np
import pytest

from drivecheck import assert_drivable, check_folder, pixel_of

SQRT2 = math.sqrt(2.0)


def centre(row, col, height):
    """World centre of pixel (row, col) at resolution 1, origin (0, 0), yaw 0."""
    return (col + 0.5, height - row - 0.5)


def path_of(points):
    """A robot's LineString: its positions without consecutive repeats, [p, p] if it never moves."""
    kept = [p for i, p in enumerate(points) if i == 0 or p != points[i - 1]]
    return kept if len(kept) > 1 else kept * 2


def write_folder(folder, free, rows, *, covered=None, radius=0.5, max_speed=10.0, dt=1.0,
                 resolution=1.0, origin=(0.0, 0.0), yaw=0.0, distance=None, paths=None, chords=()):
    """Write an output folder by hand.

    ``rows``: (t, robot, (x, y)) tuples. ``distance``: run.json's
    motion.distance, by default the rows' lengths. ``paths``: {robot: [[x, y],
    ...]}, by default each robot's positions. ``chords``: ((x, y), (x, y))
    route-graph edges, each between two new nodes.
    """
    covered = free if covered is None else covered
    cv2.imwrite(str(folder / "free.png"), np.where(free, 255, 0).astype(np.uint8))
    cv2.imwrite(str(folder / "cells.png"), covered.astype(np.uint16))
    positions = {}
    for t, k, xy in sorted(rows):
        positions.setdefault(k, []).append(xy)
    if distance is None:
        per_robot = [sum(math.dist(p, q) for p, q in zip(pts, pts[1:])) for _, pts in sorted(positions.items())]
        distance = {"total": sum(per_robot), "max": max(per_robot), "per_robot": per_robot}
    height, width = free.shape
    run = {
        "map": {"resolution": resolution, "origin": list(origin), "yaw": yaw, "width": width, "height": height},
        "settings": {"robot_radius": radius, "max_speed": max_speed, "dt": dt},
        "motion": {"distance": distance, "makespan": max(t for t, _, _ in rows), "through_walls": 0,
                   "clearance_min": 0.0, "closest_approach": {}},
    }
    (folder / "run.json").write_text(json.dumps(run))
    times = sorted({t for t, _, _ in rows})
    with open(folder / "trajectory.csv", "w", newline="") as f:
        out = csv.writer(f)
        out.writerow(["step", "t", "phase", "robot", "x", "y", "cell"])
        for t, k, (x, y) in rows:
            out.writerow([times.index(t), t, "move", k, f"{x:.6f}", f"{y:.6f}", 0])
    if paths is None:
        paths = {k: path_of(pts) for k, pts in positions.items()}
    features = [{"type": "Feature", "geometry": {"type": "LineString", "coordinates": [list(p) for p in line]},
                 "properties": {"robot": k, "length": 0.0, "start": list(line[0]), "goal": list(line[-1]),
                                "goal_cell": 0, "frame": "map"}} for k, line in paths.items()]
    (folder / "paths.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": features}))
    features = []
    for i, (a, b) in enumerate(chords):
        for node, xy in ((2 * i, a), (2 * i + 1, b)):
            features.append({"type": "Feature", "geometry": {"type": "Point", "coordinates": list(xy)},
                             "properties": {"id": node}})
        features.append({"type": "Feature",
                         "geometry": {"type": "MultiLineString", "coordinates": [[list(a), list(b)]]},
                         "properties": {"id": i, "startid": 2 * i, "endid": 2 * i + 1}})
    (folder / "route_graph.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": features}))
    return folder


def drive(folder, free, waypoints, **kwargs):
    """Check a folder where robot 0 drives through ``waypoints``, one row per time unit."""
    rows = [(float(t), 0, xy) for t, xy in enumerate(waypoints)]
    return check_folder(write_folder(folder, free, rows, **kwargs))


def wall_map():
    """5 x 7, column 3 blocked on rows 0-3: a one-pixel wall with a gap at row 4."""
    free = np.ones((5, 7), bool)
    free[0:4, 3] = False
    return free


def test_a_move_across_a_wall_goes_through_it(tmp_path):
    report = drive(tmp_path, wall_map(), [centre(1, 1, 5), centre(1, 5, 5)])
    # the samples at x = 3.0 ... 3.75 (y = 3.5) lie on the blocked pixel (1, 3)
    assert report["trajectory"] == {"moves": 1, "through_walls": 1, "too_close": 0, "too_long": 0, "clearance_min": 0.0}
    with pytest.raises(AssertionError, match=r"trajectory: 1 of 1 moves through_walls"):
        assert_drivable(report)


def test_going_round_the_wall_is_drivable(tmp_path):
    waypoints = [centre(1, 1, 5), centre(4, 1, 5), centre(4, 5, 5), centre(1, 5, 5)]
    report = drive(tmp_path, wall_map(), waypoints)
    # row 4 is one pixel from the frame below: the least clearance sampled is 1
    assert report["trajectory"] == {"moves": 3, "through_walls": 0, "too_close": 0, "too_long": 0, "clearance_min": 1.0}
    assert report["paths"]["through_walls"] == 0
    assert_drivable(report)


def corner_map(*blocked, size=3):
    free = np.ones((size, size), bool)
    for pixel in blocked:
        free[pixel] = False
    return free


@pytest.mark.parametrize(
    "free, a, b, expected",
    [
        # (0, 1) and (1, 0) blocked: (0, 0) -> (1, 1) passes exactly through their shared
        # corner (1.0, 2.0); fr = fc = 0.5 round up to pixel (1, 1), which is free, and the
        # other samples lie in (0, 0) or (1, 1): the sampling rule sees no wall
        (corner_map((0, 1), (1, 0)), (0, 0), (1, 1), 0),
        # (0, 0) and (1, 1) blocked: (0, 1) -> (1, 0) passes through the same corner, which
        # belongs to the blocked (1, 1)
        (corner_map((0, 0), (1, 1)), (0, 1), (1, 0), 1),
        # a diagonal wall (0, 4), (1, 3), ..., (4, 0): (1, 1) -> (3, 3) passes through the
        # centre of the blocked (2, 2)
        (corner_map(*[(i, 4 - i) for i in range(5)], size=5), (1, 1), (3, 3), 1),
    ],
)
def test_diagonal_moves_between_diagonally_touching_blocked_pixels(tmp_path, free, a, b, expected):
    height = free.shape[0]
    report = drive(tmp_path, free, [centre(*a, height), centre(*b, height)])
    assert report["trajectory"]["through_walls"] == expected


@pytest.mark.parametrize(
    "a, b, expected",
    [
        # 3 x 3 with the centre (1, 1) blocked; each move ends on an edge of it. A point on
        # an edge belongs to the pixel right of it or below it (halves round up).
        ((0.5, 1.5), (1.0, 1.5), 1),  # from the left to x = 1: fc = 0.5, column 1
        ((2.5, 1.5), (2.0, 1.5), 0),  # from the right to x = 2: fc = 1.5, column 2
        ((1.5, 2.5), (1.5, 2.0), 1),  # from above to y = 2: fr = 0.5, row 1
        ((1.5, 0.5), (1.5, 1.0), 0),  # from below to y = 1: fr = 1.5, row 2
    ],
)
def test_a_point_on_a_pixel_edge_belongs_to_the_pixel_right_or_below(tmp_path, a, b, expected):
    report = drive(tmp_path, corner_map((1, 1)), [a, b])
    assert report["trajectory"]["through_walls"] == expected


def test_the_image_border_is_a_wall(tmp_path):
    free = np.ones((4, 10), bool)
    # along row 0, one pixel from the frame above: clearance 1 < 3 - 1
    report = drive(tmp_path, free, [centre(0, 3, 4), centre(0, 6, 4)], radius=3.0)
    assert report["trajectory"]["too_close"] == 1
    assert report["trajectory"]["clearance_min"] == 1.0
    # from (1, 1) to x = -0.5, column -1: outside the image
    report = drive(tmp_path, free, [centre(1, 1, 4), (-0.5, 2.5)])
    assert report["trajectory"]["through_walls"] == 1


@pytest.mark.parametrize(
    "row, radius, expected",
    [
        (1, 3.0, 1),  # clearance 1 < 3 - 1
        (1, 1.5, 0),  # clearance 1 >= 1.5 - 1
        (2, 3.0, 0),  # clearance 2 >= 3 - 1: exactly the margin
    ],
)
def test_a_move_hugging_a_wall_is_too_close(tmp_path, row, radius, expected):
    free = np.ones((6, 10), bool)
    free[0, :] = False  # the wall; the move runs along `row`, from column 3 to 6
    report = drive(tmp_path, free, [centre(row, 3, 6), centre(row, 6, 6)], radius=radius)
    assert report["trajectory"]["too_close"] == expected
    assert report["trajectory"]["clearance_min"] == row


def test_positions_off_cspace_leave_no_bound(tmp_path):
    free = np.ones((6, 10), bool)
    free[0, :] = False
    report = drive(tmp_path, free, [centre(1, 3, 6), centre(1, 6, 6)], radius=3.0)
    # clearance 1 < robot_radius 3 at both ends
    assert report["bound"] == {"bound": None, "ratio": None,
                               "problems": ["robot 0 first off C-space", "robot 0 last off C-space"]}


@pytest.mark.parametrize(
    "end, expected",
    [
        ((4.5, 5.5), 0),  # (3, 4) from (1.5, 1.5): length 5 = max_speed * dt
        ((4.5, 5.500004), 0),  # 5 + 3.2e-6: within the 1e-5 of the 6-decimal rows
        ((4.5, 5.6), 1),  # sqrt(9 + 4.1^2) = 5.08
    ],
)
def test_a_move_longer_than_max_speed_dt_is_too_long(tmp_path, end, expected):
    report = drive(tmp_path, np.ones((10, 10), bool), [(1.5, 1.5), end], max_speed=0.5, dt=10.0)
    assert report["trajectory"]["too_long"] == expected
    assert report["paths"]["too_long"] == expected


def distance_rows():
    """Robot 0 drives 5 then 2; robot 1 stays (a zero-length move): total 7."""
    return [(0.0, 0, (1.5, 1.5)), (1.0, 0, (4.5, 5.5)), (2.0, 0, (4.5, 7.5)),
            (0.0, 1, (8.5, 8.5)), (2.0, 1, (8.5, 8.5))]


@pytest.mark.parametrize(
    "distance, failing",
    [
        ({"total": 7.0, "max": 7.0, "per_robot": [7.0, 0.0]}, None),
        ({"total": 7.000005, "max": 7.0, "per_robot": [7.0, 0.0]}, None),  # within 1e-6 * 7 + 1e-6
        ({"total": 7.5, "max": 7.0, "per_robot": [7.0, 0.0]}, "total"),
        ({"total": 7.0, "max": 7.0, "per_robot": [7.0, 0.5]}, "per_robot"),
        ({"total": 7.0, "max": 7.0, "per_robot": [7.0]}, "per_robot"),
        ({"total": 7.0, "max": 5.0, "per_robot": [7.0, 0.0]}, "max"),
    ],
)
def test_the_written_distance_must_be_the_rows(tmp_path, distance, failing):
    report = check_folder(write_folder(tmp_path, np.ones((10, 10), bool), distance_rows(), distance=distance))
    assert report["distance"]["total"] == pytest.approx(7.0)
    assert report["distance"]["per_robot"] == pytest.approx([7.0, 0.0])
    if failing is None:
        assert_drivable(report)
    else:
        with pytest.raises(AssertionError, match=rf"distance: run.json motion.distance.{failing} is not"):
            assert_drivable(report)


def test_the_bound_takes_the_uncrossed_matching(tmp_path):
    # 3 x 12, all free; robot_radius 2: the C-space is row 1, columns 1-10 (the frame
    # is 2 away above and below, 1 + col and 12 - col at the sides)
    free = np.ones((3, 12), bool)
    rows = [(0.0, 0, centre(1, 2, 3)), (1.0, 0, centre(1, 9, 3)),
            (0.0, 1, centre(1, 4, 3)), (1.0, 1, centre(1, 3, 3))]
    report = check_folder(write_folder(tmp_path, free, rows, radius=2.0))
    # as driven: 7 + 1 = 8; robot 0 -> column 3 and robot 1 -> column 9: 1 + 5 = 6
    assert report["distance"]["total"] == pytest.approx(8.0)
    assert report["bound"]["bound"] == pytest.approx(6.0)
    assert report["bound"]["ratio"] == pytest.approx(8.0 / 6.0)
    assert report["bound"]["problems"] == []
    assert_drivable(report)


def test_a_robot_that_stays_has_ratio_one(tmp_path):
    report = check_folder(write_folder(tmp_path, np.ones((3, 12), bool), [(0.0, 0, centre(1, 5, 3))], radius=2.0))
    assert report["bound"] == {"bound": 0.0, "ratio": 1.0, "problems": []}
    assert report["trajectory"]["moves"] == 0 and report["paths"]["moves"] == 1  # the path [p, p]


def test_the_bound_through_an_l_corridor(tmp_path):
    # free 7 x 7; covered an L: rows 1-2 x columns 1-5 and rows 1-5 x columns 4-5.
    # robot_radius 1 (every free pixel has clearance >= 1): the C-space is the L.
    free = np.ones((7, 7), bool)
    covered = np.zeros((7, 7), bool)
    covered[1:3, 1:6] = True
    covered[1:6, 4:6] = True
    waypoints = [centre(1, 1, 7), centre(2, 2, 7), centre(2, 4, 7), centre(5, 4, 7)]
    report = drive(tmp_path, free, waypoints, covered=covered, radius=1.0)
    # (1, 1) -> (5, 4): one diagonal (1, 1) -> (2, 2), then 2 right and 3 down: 5 + sqrt 2;
    # the diagonal (2, 3) -> (3, 4) would cut the corner of (3, 3), not in the L
    # (that would give 3 + 2 sqrt 2); 4-connected would give 7
    assert report["bound"]["bound"] == pytest.approx(5.0 + SQRT2)
    assert report["distance"]["total"] == pytest.approx(5.0 + SQRT2)
    assert report["bound"]["ratio"] == pytest.approx(1.0)
    assert_drivable(report)


@pytest.mark.parametrize(
    "paths, robots_match, ends_off",
    [
        ({0: [(1.5, 1.5), (4.5, 5.5000005)]}, True, []),  # within 1e-6
        ({0: [(1.5, 1.5), (4.5, 5.0)]}, True, [0]),  # ends short of the last row
        ({1: [(1.5, 1.5), (4.5, 5.5)]}, False, []),  # robot 1 has no rows
    ],
)
def test_paths_must_begin_and_end_at_the_rows(tmp_path, paths, robots_match, ends_off):
    report = drive(tmp_path, np.ones((10, 10), bool), [(1.5, 1.5), (4.5, 5.5)], paths=paths)
    assert report["paths"]["robots_match"] == robots_match
    assert report["paths"]["ends_off"] == ends_off
    if robots_match and not ends_off:
        assert_drivable(report)
    else:
        with pytest.raises(AssertionError, match=r"paths: (robots \[0\] do not|the LineStrings' robot ids)"):
            assert_drivable(report)


@pytest.mark.parametrize("through", [False, True])
def test_route_graph_chords_through_a_wall(tmp_path, through):
    inside = [(centre(1, 1, 5), centre(4, 1, 5)), (centre(4, 1, 5), centre(4, 5, 5)),
              (centre(4, 5, 5), centre(1, 5, 5))]
    chords = inside + [(centre(1, 1, 5), centre(1, 5, 5))] * through
    # max_speed * dt = 1 is shorter than every chord: chords' lengths are not checked
    report = drive(tmp_path, wall_map(), [centre(1, 1, 5)], max_speed=1.0, chords=chords)
    assert report["route_graph"] == {"moves": len(chords), "through_walls": int(through), "too_close": 0,
                                     "clearance_min": 0.0 if through else 1.0}
    if through:
        with pytest.raises(AssertionError, match=r"route_graph: 1 of 4 moves through_walls"):
            assert_drivable(report)
    else:
        assert_drivable(report)


def test_a_rotated_frame_maps_a_point_by_hand():
    # resolution 0.5, origin (1, 2), yaw 90 degrees, 4 rows: the centre of pixel (1, 4) is
    # (X, Y) = ((4 + 0.5) 0.5, (4 - 1 - 0.5) 0.5) = (2.25, 1.25) un-rotated, rotated
    # (-1.25, 2.25), in the world (1 - 1.25, 2 + 2.25) = (-0.25, 4.25)
    frame = {"resolution": 0.5, "origin": [1.0, 2.0], "yaw": math.pi / 2, "height": 4, "width": 6}
    rows, cols = pixel_of(frame, [(-0.25, 4.25), (-0.15, 4.45)])
    # the second point is (X, Y) = (2.45, 1.15): col floor(4.9) = 4, row floor(4 - 2.3) = 1
    assert rows.tolist() == [1, 1] and cols.tolist() == [4, 4]


@pytest.mark.parametrize("row, expected", [(1, 1), (2, 0)])
def test_a_rotated_frame_finds_the_wall(tmp_path, row, expected):
    # the frame above with pixel (1, 4) blocked; a move along `row` from column 2 to 5
    # (Y = (4 - row - 0.5) 0.5 and X = 1.25 ... 2.75, so x = 1 - Y and y = 2 + X);
    # with the yaw ignored, x < 1 would be left of the image, through a wall either way
    free = np.ones((4, 6), bool)
    free[1, 4] = False
    y_offset = (4 - row - 0.5) * 0.5
    waypoints = [(1.0 - y_offset, 3.25), (1.0 - y_offset, 4.75)]
    report = drive(tmp_path, free, waypoints, radius=0.25, resolution=0.5, origin=(1.0, 2.0), yaw=math.pi / 2)
    assert report["trajectory"]["through_walls"] == expected
