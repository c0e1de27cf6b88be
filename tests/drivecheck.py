"""An independent check that robots could drive the plan of a ``gvgraster cover`` folder.

Written from the output format alone (nothing of gvgraster is imported): it
reads ``free.png``, ``cells.png``, ``run.json``, ``trajectory.csv`` (or ``.parquet``),
``paths.geojson`` and ``route_graph.geojson`` and measures

* every move of the trajectory, every segment of the paths and every chord of
  the route graph: sampled every 0.25 pixel or closer, does a sample lie on a
  blocked pixel (``through_walls``), on a pixel of clearance below
  ``robot_radius - resolution`` (``too_close``), is the move longer than
  ``max_speed * dt`` (``too_long``, not for chords);
* whether run.json's ``motion.distance`` is the length of the written moves;
* a lower bound of that distance: the least total 8-connected C-space path
  length from the first positions to the last ones over all matchings.

:func:`check_folder` returns the report, :func:`assert_drivable` fails on it.
"""

import csv
import json
import math
from pathlib import Path

import cv2
import numpy as np
from scipy import ndimage as ndi
from scipy.optimize import linear_sum_assignment
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

SAMPLE_STEP = 0.25  # pixels between samples of a move, at most
FLOAT_TOL = 1e-9  # clearance comparisons (world units)
LENGTH_TOL = 1e-5  # move length against max_speed * dt (the rows have 6 decimals)
END_TOL = 1e-6  # a path's ends against the robot's first and last rows
REL_TOL = 1e-6  # written distances against the rows' (plus the same absolute)


def read_folder(folder):
    """Read the map, the settings and the trajectory of an output folder.

    Parameters
    ----------
    folder : str or Path
        A folder written by ``gvgraster cover``.

    Returns
    -------
    dict
        ``free`` and ``covered`` (H, W) bool; ``clearance`` (H, W) float, world
        units; ``frame`` {"resolution", "origin", "yaw", "height", "width"}
        (the size from free.png); ``robot_radius``; ``max_step``
        (max_speed * dt); ``run`` the whole run.json; ``robots`` {robot id:
        {"t": (n,) float, "xy": (n, 2) float}} with the rows sorted by (t, step).
    """
    folder = Path(folder)
    free = cv2.imread(str(folder / "free.png"), cv2.IMREAD_UNCHANGED) > 0
    covered = cv2.imread(str(folder / "cells.png"), cv2.IMREAD_UNCHANGED) > 0
    run = json.loads((folder / "run.json").read_text())
    r = float(run["map"]["resolution"])
    frame = {
        "resolution": r,
        "origin": [float(v) for v in run["map"]["origin"]],
        "yaw": float(run["map"]["yaw"]),
        "height": free.shape[0],
        "width": free.shape[1],
    }
    settings = run["settings"]
    return {
        "free": free,
        "covered": covered,
        "clearance": clearance_of(free, r),
        "frame": frame,
        "robot_radius": float(settings["robot_radius"]),
        "max_step": float(settings["max_speed"]) * float(settings["dt"]),
        "run": run,
        "robots": read_trajectory(trajectory_file(folder)),
    }


def clearance_of(free, resolution):
    """Distance from each pixel centre to the nearest blocked pixel centre.

    Everything outside the image is blocked; blocked pixels have clearance 0.

    Parameters
    ----------
    free : (H, W) bool
    resolution : float
        World units per pixel.

    Returns
    -------
    (H, W) float
        The clearance in world units.
    """
    padded = np.pad(free, 1, constant_values=False)
    return ndi.distance_transform_edt(padded)[1:-1, 1:-1] * resolution


def trajectory_file(folder):
    """The folder's trajectory.csv, or its trajectory.parquet (``--trajectory parquet``)."""
    csv_file = Path(folder) / "trajectory.csv"
    return csv_file if csv_file.exists() else csv_file.with_suffix(".parquet")


def read_trajectory(path):
    """Each robot's rows of trajectory.csv (or of trajectory.parquet, which
    holds the same columns), sorted by (t, step).

    Returns
    -------
    dict
        {robot id: {"t": (n,) float, "xy": (n, 2) float}}.
    """
    path = Path(path)
    rows = {}
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        table = pq.read_table(path, columns=["step", "t", "robot", "x", "y"]).to_pydict()
        records = zip(table["step"], table["t"], table["robot"], table["x"], table["y"])
    else:
        with open(path, newline="") as f:
            records = [(row["step"], row["t"], row["robot"], row["x"], row["y"]) for row in csv.DictReader(f)]
    for step, t, robot, x, y in records:
        rows.setdefault(int(robot), []).append(((float(t), int(step)), float(x), float(y)))
    robots = {}
    for k in sorted(rows):
        ordered = sorted(rows[k])
        robots[k] = {
            "t": np.array([key[0] for key, _, _ in ordered]),
            "xy": np.array([(x, y) for _, x, y in ordered]).reshape(-1, 2),
        }
    return robots


def pixel_of(frame, xy):
    """The pixel (row, col) whose square contains each world point.

    Parameters
    ----------
    frame : dict
        {"resolution", "origin", "yaw", "height", ...} as in :func:`read_folder`.
    xy : (..., 2) array_like
        World points.

    Returns
    -------
    rows, cols : int arrays of shape (...)
        Possibly outside the image.
    """
    xy = np.asarray(xy, float)
    r = frame["resolution"]
    dx = xy[..., 0] - frame["origin"][0]
    dy = xy[..., 1] - frame["origin"][1]
    cos, sin = math.cos(frame["yaw"]), math.sin(frame["yaw"])
    x, y = cos * dx + sin * dy, -sin * dx + cos * dy  # rotated by -yaw
    fr = frame["height"] - 0.5 - y / r
    fc = x / r - 0.5
    return np.floor(fr + 0.5).astype(int), np.floor(fc + 0.5).astype(int)


def pixels_inside(frame, xy):
    """:func:`pixel_of`, and whether each pixel is inside the image.

    Returns
    -------
    rows, cols : int arrays
        The pixels, 0 where outside (so that they can index an image).
    inside : bool array
    """
    rows, cols = pixel_of(frame, xy)
    inside = (rows >= 0) & (rows < frame["height"]) & (cols >= 0) & (cols < frame["width"])
    return np.where(inside, rows, 0), np.where(inside, cols, 0), inside


def sample_segments(starts, ends, resolution):
    """Points every 0.25 pixel or closer on each segment, both ends included.

    A segment of length L pixels gets n = ceil(L / 0.25) + 1 evenly spaced
    samples (at least 2).

    Returns
    -------
    points : (S, 2) float
    segment : (S,) int
        The index of the segment of each point.
    """
    starts = np.asarray(starts, float).reshape(-1, 2)
    ends = np.asarray(ends, float).reshape(-1, 2)
    pixels = np.hypot(*(ends - starts).T) / resolution
    n = np.maximum(np.ceil(pixels / SAMPLE_STEP).astype(int) + 1, 2)
    segment = np.repeat(np.arange(n.size), n)
    k = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    t = (k / (n[segment] - 1))[:, None]
    return starts[segment] * (1 - t) + ends[segment] * t, segment


def check_moves(data, segments, *, check_length=True):
    """Count the segments that go through a wall, too close to one, or too far.

    Parameters
    ----------
    data : dict
        From :func:`read_folder`.
    segments : tuple of two (M, 2) array_like
        Start and end points, world coordinates.
    check_length : bool
        Count ``too_long`` (not for route-graph chords).

    Returns
    -------
    dict
        ``moves`` (M); ``through_walls``: segments with a sample on a blocked
        pixel or outside the image; ``too_close``: segments with a sample on a
        pixel of clearance < robot_radius - resolution (1e-9 tolerance);
        ``too_long`` (if ``check_length``): segments longer than
        max_speed * dt + 1e-5; ``clearance_min``: the least clearance of a
        sampled pixel (world units), None when M = 0.
    """
    starts = np.asarray(segments[0], float).reshape(-1, 2)
    ends = np.asarray(segments[1], float).reshape(-1, 2)
    frame = data["frame"]
    points, segment = sample_segments(starts, ends, frame["resolution"])
    rows, cols, inside = pixels_inside(frame, points)
    blocked = ~inside | ~data["free"][rows, cols]
    clearance = np.where(inside, data["clearance"][rows, cols], 0.0)
    close = clearance < data["robot_radius"] - frame["resolution"] - FLOAT_TOL

    def segments_with(flag):
        return int((np.bincount(segment, weights=flag, minlength=len(starts)) > 0).sum())

    counts = {
        "moves": len(starts),
        "through_walls": segments_with(blocked),
        "too_close": segments_with(close),
        "clearance_min": float(clearance.min()) if len(starts) else None,
    }
    if check_length:
        lengths = np.hypot(*(ends - starts).T)
        counts["too_long"] = int((lengths > data["max_step"] + LENGTH_TOL).sum())
    return counts


def segments_of(lines):
    """The consecutive segments of polylines: (M, 2) starts, (M, 2) ends.

    Parameters
    ----------
    lines : iterable of (n, 2) arrays
        E.g. each robot's positions in order.
    """
    lines = list(lines)
    starts = np.concatenate([np.empty((0, 2))] + [line[:-1] for line in lines])
    ends = np.concatenate([np.empty((0, 2))] + [line[1:] for line in lines])
    return starts, ends


def read_paths(path):
    """paths.geojson as {robot id: (n, 2) LineString coordinates}."""
    features = json.loads(Path(path).read_text())["features"]
    return {int(f["properties"]["robot"]): np.asarray(f["geometry"]["coordinates"], float).reshape(-1, 2)
            for f in features}


def read_route_chords(path):
    """route_graph.geojson's directed edges as chords: (E, 2) starts, (E, 2) ends."""
    features = json.loads(Path(path).read_text())["features"]
    nodes = {f["properties"]["id"]: f["geometry"]["coordinates"] for f in features if f["geometry"]["type"] == "Point"}
    edges = [f["properties"] for f in features if f["geometry"]["type"] == "MultiLineString"]
    starts = [nodes[e["startid"]] for e in edges]
    ends = [nodes[e["endid"]] for e in edges]
    return np.asarray(starts, float).reshape(-1, 2), np.asarray(ends, float).reshape(-1, 2)


def check_paths(data, paths):
    """The segments of paths.geojson, and whether its LineStrings fit the rows.

    Returns
    -------
    dict
        :func:`check_moves`'s counts over all LineString segments, plus
        ``robots_match`` (the LineStrings' robot ids are the trajectory's) and
        ``ends_off`` (sorted ids of the robots whose LineString does not begin
        at their first row or end at their last row, within 1e-6).
    """
    report = check_moves(data, segments_of(paths.values()))
    robots = data["robots"]
    report["robots_match"] = sorted(paths) == sorted(robots)
    report["ends_off"] = sorted(
        k
        for k, line in paths.items()
        if k in robots
        and not (
            np.abs(line[0] - robots[k]["xy"][0]).max() <= END_TOL
            and np.abs(line[-1] - robots[k]["xy"][-1]).max() <= END_TOL
        )
    )
    return report


def agrees(written, measured):
    """Whether a written distance equals a measured one (rel. 1e-6 plus abs. 1e-6)."""
    return abs(written - measured) <= REL_TOL * abs(measured) + REL_TOL


def check_distance(data):
    """run.json's motion.distance against the lengths of the trajectory's moves.

    Returns
    -------
    dict
        ``total`` and ``per_robot`` (list, by robot id) measured from the rows;
        ``total_ok``, ``per_robot_ok``, ``max_ok`` the written values agree
        (``max`` is compared with the max of the written per_robot).
    """
    written = data["run"]["motion"]["distance"]
    robots = data["robots"]
    per_robot = [float(np.hypot(*np.diff(robots[k]["xy"], axis=0).T).sum()) for k in sorted(robots)]
    total = float(sum(per_robot))
    ids_ok = sorted(robots) == list(range(len(robots))) and len(written["per_robot"]) == len(robots)
    return {
        "total": total,
        "per_robot": per_robot,
        "total_ok": agrees(written["total"], total),
        "per_robot_ok": ids_ok and all(agrees(w, m) for w, m in zip(written["per_robot"], per_robot)),
        "max_ok": agrees(written["max"], max(written["per_robot"], default=0.0)),
    }


def cspace_graph(cspace, resolution):
    """The 8-connected grid graph of the C-space pixels, no corner cutting.

    Parameters
    ----------
    cspace : (H, W) bool
    resolution : float

    Returns
    -------
    graph : (N, N) scipy.sparse.csr_matrix
        Symmetric; orthogonal steps weigh ``resolution``, diagonal steps
        ``resolution * sqrt(2)`` and exist only if both pixels beside them are
        C-space too.
    index : (H, W) int
        The node of each C-space pixel, -1 elsewhere.
    """
    height, width = cspace.shape
    index = np.full(cspace.shape, -1)
    index[cspace] = np.arange(int(cspace.sum()))

    def shifted(a, dr, dc, fill):
        """a[r + dr, c + dc] at each (r, c), ``fill`` outside the image."""
        padded = np.pad(a, 1, constant_values=fill)
        return padded[1 + dr:1 + dr + height, 1 + dc:1 + dc + width]

    tails, heads, weights = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        ok = cspace & shifted(cspace, dr, dc, False)
        if dr and dc:
            ok &= shifted(cspace, dr, 0, False) & shifted(cspace, 0, dc, False)
        tails.append(index[ok])
        heads.append(shifted(index, dr, dc, -1)[ok])
        weights.append(np.full(int(ok.sum()), resolution * math.hypot(dr, dc)))
    tails, heads, weights = np.concatenate(tails), np.concatenate(heads), np.concatenate(weights)
    n = index.max() + 1
    graph = coo_matrix((np.r_[weights, weights], (np.r_[tails, heads], np.r_[heads, tails])), shape=(n, n))
    return graph.tocsr(), index


def distance_bound(data):
    """The least total C-space path length from the first to the last positions.

    C-space: covered pixels of clearance >= robot_radius (1e-9 tolerance).
    Each robot's first position goes to one of the robots' last positions,
    the matching of least total 8-connected shortest-path length.

    Returns
    -------
    bound : float or None
        None when a position is off C-space or no matching connects them all.
    problems : list of str
        E.g. "robot 2 first off C-space", "robot 0 last off C-space",
        "last positions unreachable".
    """
    frame = data["frame"]
    cspace = data["covered"] & (data["clearance"] >= data["robot_radius"] - FLOAT_TOL)
    graph, index = cspace_graph(cspace, frame["resolution"])
    ids = sorted(data["robots"])
    nodes, problems = {}, []
    for which, row in (("first", 0), ("last", -1)):
        xy = np.array([data["robots"][k]["xy"][row] for k in ids])
        rows, cols, inside = pixels_inside(frame, xy)
        nodes[which] = np.where(inside, index[rows, cols], -1)
        problems += [f"robot {k} {which} off C-space" for k, node in zip(ids, nodes[which]) if node < 0]
    if problems:
        return None, problems
    cost = dijkstra(graph, indices=nodes["first"])[:, nodes["last"]]
    try:
        assigned = linear_sum_assignment(cost)
    except ValueError:  # "cost matrix is infeasible": no finite matching
        return None, ["last positions unreachable"]
    return float(cost[assigned].sum()), []


def check_folder(folder, *, bound=True):
    """Check every written item of an output folder (without ``bound``, no
    lower bound of the distance: it is the slow part on large maps).

    Returns
    -------
    dict
        ``trajectory``: :func:`check_moves` over the trajectory's moves;
        ``paths``: :func:`check_paths`; ``route_graph``: :func:`check_moves`
        over the chords, without ``too_long``; ``distance``:
        :func:`check_distance`; ``bound``: {"bound", "ratio", "problems"}
        from :func:`distance_bound`, ratio = measured total / bound (1.0 if
        both are 0, None without a bound); ``written``: run.json's
        motion.through_walls and motion.clearance_min, to compare with
        ``trajectory``'s.
    """
    folder = Path(folder)
    data = read_folder(folder)
    distance = check_distance(data)
    bound, problems = distance_bound(data) if bound else (None, ["not computed"])
    if bound is None:
        ratio = None
    elif bound == 0:
        ratio = 1.0 if distance["total"] == 0 else math.inf
    else:
        ratio = distance["total"] / bound
    motion = data["run"]["motion"]
    return {
        "trajectory": check_moves(data, segments_of(p["xy"] for p in data["robots"].values())),
        "paths": check_paths(data, read_paths(folder / "paths.geojson")),
        "route_graph": check_moves(data, read_route_chords(folder / "route_graph.geojson"), check_length=False),
        "distance": distance,
        "bound": {"bound": bound, "ratio": ratio, "problems": problems},
        "written": {"through_walls": motion["through_walls"], "clearance_min": motion["clearance_min"]},
    }


def assert_drivable(report):
    """Raise AssertionError naming the first failing item of a report.

    Checked in order: trajectory, paths, route_graph (through_walls,
    too_close, too_long where counted), the paths' robots and ends, the
    written distances. The bound and the clearances are measurements, not
    checked here.

    Parameters
    ----------
    report : dict
        From :func:`check_folder`.
    """
    for part in ("trajectory", "paths", "route_graph"):
        counts = report[part]
        for key in ("through_walls", "too_close", "too_long"):
            bad = counts.get(key, 0)
            assert bad == 0, f"{part}: {bad} of {counts['moves']} moves {key}"
    paths = report["paths"]
    assert paths["robots_match"], "paths: the LineStrings' robot ids are not the trajectory's"
    assert not paths["ends_off"], f"paths: robots {paths['ends_off']} do not begin and end at their first and last rows"
    distance = report["distance"]
    for key in ("total_ok", "per_robot_ok", "max_ok"):
        assert distance[key], (f"distance: run.json motion.distance.{key[:-3]} is not the rows' (measured total "
                               f"{distance['total']}, per robot {distance['per_robot']})")
