"""Issue 22's acceptance, read from the written files alone: every move in
trajectory.csv and paths.geojson is a drivable straight segment (no blocked
pixel, clearance at least robot_radius less one pixel, no longer than
max_speed * dt), the route graph's chords are too, run.json's distances are
the rows', and default cover drives little more than the assignment lower
bound. The checker (tests/drivecheck.py) imports nothing of gvgraster.

Default cover plans the final configuration and drives to it; the paper's
method (``--method paper --law centroid --no-polish --motion phases``)
drives its transfers along the GVG and every step of its controller;
``--motion phases`` with the defaults drives every geodesic Lloyd step.
"""

import csv
import json

import numpy as np
import pytest

import drivecheck
from gvgraster.cli import main
from references import MAPS, PUBLIC, public_maps

PAPER = ["--method", "paper", "--law", "centroid", "--no-polish", "--motion", "phases"]
FEW_PUBLIC = ["movingai/room-64-64-8.map", "ros-planning-navigation_tutorials/lse_arena.yaml",
              "ros-navigation-navigation2/smoothers_world.yaml", "rtv-Stage/cave_compact.png"]
#: Default cover's distance over the lower bound: at most this on any map, and on the median map.
WORST, MEDIAN = 1.5, 1.15


def _cover(path, out, flags):
    assert main(["cover", str(path), "--out", str(out), "--quiet", "--no-figures"] + flags) == 0
    return out


def _drivable(out, *, bound):
    report = drivecheck.check_folder(out, bound=bound)
    drivecheck.assert_drivable(report)
    # what run.json measured agrees with the checker's own measurement
    assert report["written"]["through_walls"] == 0
    assert report["written"]["clearance_min"] == pytest.approx(report["trajectory"]["clearance_min"], abs=1e-9)
    return report


def _ratio(report):
    ratio = report["bound"]["ratio"]
    assert ratio is not None, report["bound"]["problems"]
    assert ratio <= WORST, f"drives {ratio:.3f}x the lower bound"
    return ratio


@pytest.mark.parametrize("name", sorted(p.stem for p in MAPS.glob("*.png")))
@pytest.mark.parametrize("mode", ["default", "paper", "phases"])
def test_bundled_maps(name, mode, tmp_path):
    flags = {"default": [], "paper": PAPER + (["--no-merge"] if name == "paper_four_holes" else []),
             "phases": ["--motion", "phases"]}[mode]
    report = _drivable(_cover(MAPS / f"{name}.png", tmp_path / "o", ["--robots", "12"] + flags),
                       bound=mode == "default")
    if mode == "default":
        _ratio(report)


def test_a_robot_with_a_body_on_a_plain_map(tmp_path):
    """robot_radius 3 px on t_junction: starts and moves keep 3 px from the
    walls, and every cell has room for a robot or was merged."""
    out = _cover(MAPS / "t_junction.png", tmp_path / "o", ["--robots", "8", "--robot-radius", "3", "--max-speed", "2"])
    report = _drivable(out, bound=True)
    assert report["trajectory"]["clearance_min"] >= 3.0 and _ratio(report) <= 1.0 + 1e-9
    run = json.loads((out / "run.json").read_text())
    assert run["motion"]["longest_move"] <= 2.0


@pytest.mark.skipif(not PUBLIC.is_dir(), reason=f"{PUBLIC} is absent")
@pytest.mark.parametrize("mode", ["default", "paper"])
@pytest.mark.parametrize("path", FEW_PUBLIC)
def test_a_few_public_maps(path, mode, tmp_path):
    report = _drivable(_cover(PUBLIC / path, tmp_path / "o", PAPER if mode == "paper" else []),
                       bound=mode == "default")
    if mode == "default":
        _ratio(report)


@pytest.mark.slow
@pytest.mark.skipif(not PUBLIC.is_dir(), reason=f"{PUBLIC} is absent")
@pytest.mark.parametrize("path", public_maps(), ids=lambda p: str(p.relative_to(PUBLIC)))
def test_the_papers_method_on_every_public_map(path, tmp_path):
    _drivable(_cover(path, tmp_path / "o", PAPER), bound=False)


@pytest.mark.slow
@pytest.mark.skipif(not PUBLIC.is_dir(), reason=f"{PUBLIC} is absent")
def test_default_cover_on_every_public_map(tmp_path):
    """Every map drivable, and the distance over its lower bound at most
    1.5 on every map and 1.15 on the median one."""
    ratios = {}
    for i, path in enumerate(public_maps()):
        ratios[str(path.relative_to(PUBLIC))] = _ratio(_drivable(_cover(path, tmp_path / str(i), []), bound=True))
    assert np.median(list(ratios.values())) <= MEDIAN, ratios


def test_trajectory_parquet_holds_the_csvs_rows_exactly(tmp_path):
    """--trajectory parquet writes trajectory.parquet instead of trajectory.csv: the
    same rows, their exact values (the CSV's to six decimals), and as drivable."""
    import pyarrow.parquet as pq

    flags = ["--robots", "12", "--motion", "phases"]
    as_csv = _cover(MAPS / "rooms_doors.png", tmp_path / "csv", flags)
    as_parquet = _cover(MAPS / "rooms_doors.png", tmp_path / "parquet", flags + ["--trajectory", "parquet"])
    assert not (as_parquet / "trajectory.csv").exists() and not (as_csv / "trajectory.parquet").exists()
    table = pq.read_table(as_parquet / "trajectory.parquet").to_pydict()
    with open(as_csv / "trajectory.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert list(table) == list(rows[0]) and len(table["t"]) == len(rows)
    for name in ("step", "robot", "cell"):
        assert table[name] == [int(row[name]) for row in rows]
    assert table["phase"] == [row["phase"] for row in rows]
    for name in ("t", "x", "y"):
        assert [f"{v:.6f}" for v in table[name]] == [row[name] for row in rows]
    assert len(set(table["x"]) - {float(row["x"]) for row in rows}) > 0  # more than six decimals
    _drivable(as_parquet, bound=False)
