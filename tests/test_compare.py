"""`gvgraster compare` and the J of `cover`: same start, every method, by J."""

import csv
import json

import cv2
import numpy as np
import pytest

from gvgraster.cli import METHODS_DEFAULT, main
from gvgraster.compare import METHODS
from references import MAPS, first_and_last, geodesic_cost, read_trajectory

T_JUNCTION = MAPS / "t_junction.png"


def read_rows(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp") / "out"
    assert main(["compare", str(T_JUNCTION), "--robots", "6", "--seed", "2", "--steps", "60",
                 "--out", str(out), "--quiet"]) == 0
    return out


def cover(tmp_path_factory, *flags):
    out = tmp_path_factory.mktemp("cov") / "out"
    assert main(["cover", str(T_JUNCTION), "--robots", "6", "--seed", "2", "--steps", "60", "--out", str(out),
                 "--quiet", "--no-figures", *flags]) == 0
    return out


@pytest.fixture(scope="module")
def covered(tmp_path_factory):
    """cover with the defaults: gvg-polish."""
    return cover(tmp_path_factory)


@pytest.fixture(scope="module")
def in_cells(tmp_path_factory):
    """cover --no-polish: gvg-voronoi."""
    return cover(tmp_path_factory, "--no-polish")


def test_the_default_methods_are_every_method():
    assert METHODS_DEFAULT == tuple(METHODS)


def test_compare_writes_every_method_from_the_same_start(compared, covered, in_cells):
    data = json.loads((compared / "compare.json").read_text())
    assert [m["name"] for m in data["methods"]] == list(METHODS)
    assert data["robots"] == 6 and data["seed"] == 2 and data["map"] == "t_junction.png"
    assert len({m["J_start"] for m in data["methods"]}) == 1
    cells = cv2.imread(str(covered / "cells.png"), cv2.IMREAD_UNCHANGED).astype(int)
    mask = cells > 0
    phi = np.ones(mask.shape)
    start, _, _ = first_and_last(covered / "trajectory.csv")
    assert data["methods"][0]["J_start"] == pytest.approx(geodesic_cost(mask, phi, start)[0], rel=1e-9)
    for m in data["methods"]:
        assert len(m["final_positions"]) == 6
        want, unreached = geodesic_cost(mask, phi, m["final_positions"])
        assert m["J_final"] == pytest.approx(want, rel=1e-9) and m["unreached_pixels"] == unreached == 0
        assert m["J_final"] < m["J_start"], m["name"]
    by = {m["name"]: m for m in data["methods"]}
    assert all(by[name]["through_walls"] == 0 for name in METHODS if name != "lloyd")
    assert by["lloyd"]["through_walls"] > 0  # the textbook Lloyd jumps across the T's holes
    assert all(m["distance_max"] <= m["distance_total"] and m["makespan"] > 0 for m in data["methods"])
    # gvg-polish is cover with the defaults, gvg-voronoi with --no-polish, from the same seed
    for name, out in (("gvg-polish", covered), ("gvg-voronoi", in_cells)):
        run = json.loads((out / "run.json").read_text())
        assert run["J"]["final"] == pytest.approx(by[name]["J_final"], rel=1e-12), name
        assert run["motion"]["distance"]["total"] == pytest.approx(by[name]["distance_total"], rel=1e-12), name
        assert run["motion"]["makespan"] == pytest.approx(by[name]["makespan"], rel=1e-12), name
    rows = read_rows(compared / "compare.csv")
    assert [r["method"] for r in rows] == list(METHODS)
    assert float(rows[-1]["J_final"]) == by["geodesic-lloyd"]["J_final"]
    assert (compared / "fig_compare.png").stat().st_size > 10_000


def test_compare_is_deterministic(compared, tmp_path):
    out = tmp_path / "again"
    assert main(["compare", str(T_JUNCTION), "--robots", "6", "--seed", "2", "--steps", "60",
                 "--out", str(out), "--quiet"]) == 0
    a, b = (json.loads((d / "compare.json").read_text()) for d in (compared, out))
    for m in a["methods"] + b["methods"]:
        m.pop("seconds")
    assert a == b
    assert (compared / "fig_compare.png").read_bytes() == (out / "fig_compare.png").read_bytes()


def test_cover_reports_J_start_balanced_and_final(covered):
    run = json.loads((covered / "run.json").read_text())
    assert set(run["J"]) == {"start", "balanced", "final", "unreached_pixels"}
    assert run["J"]["final"] <= run["J"]["start"] and run["J"]["unreached_pixels"] == 0
    assert run["settings"]["law"] == "voronoi" and run["settings"]["polish"] is True
    assert run["settings"]["method"] == "ideal"
    # the polish ends where its J is lowest, and starts where the cells' coverage ended
    assert run["J"]["final"] <= run["polish"]["J_before"]
    cells = cv2.imread(str(covered / "cells.png"), cv2.IMREAD_UNCHANGED).astype(int)
    mask = cells > 0
    _, final, _ = first_and_last(covered / "trajectory.csv")
    assert run["J"]["final"] == pytest.approx(geodesic_cost(mask, np.ones(mask.shape), final)[0], rel=1e-9)
    _, _, phase, _, xy, cell = read_trajectory(covered / "trajectory.csv")
    assert set(phase) == {"start", "drive"}  # the plan: every robot drives once, to its goal
    # every row's cell is the cell under the robot
    assert (cells[cells.shape[0] - 1 - np.floor(xy[:, 1]).astype(int), np.floor(xy[:, 0]).astype(int)] == cell).all()


@pytest.mark.parametrize("argv,message", [
    (["--methods", "gvg-paper,foo"], "--methods: unknown method 'foo'"),
    (["--methods", ""], "--methods: no method named"),
    (["--methods", " , "], "--methods: no method named"),
    (["--robots", "100000"], "robots do not fit"),
])
def test_bad_compare_input_is_one_line_and_writes_nothing(argv, message, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["compare", str(T_JUNCTION), "--out", str(out), "--quiet"] + argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("gvgraster: error: ") and message in err[0]
    assert not out.exists() and not list(tmp_path.iterdir())


def test_voronoi_law_keeps_robots_in_their_cells_and_lowers_its_cost(tmp_path_factory):
    """Driven as computed (motion phases), every robot stays in its cell
    through the coverage: its rows there are in the cell it ends in."""
    out = cover(tmp_path_factory, "--no-polish", "--motion", "phases")
    _, _, phase, robot, _, cell = read_trajectory(out / "trajectory.csv")
    _, _, final_cell = first_and_last(out / "trajectory.csv")
    cov = phase == "coverage"
    assert cov.any() and (cell[cov] == final_cell[robot[cov]]).all()
    h = np.array([float(r["H"]) for r in read_rows(out / "cost.csv")])
    assert h[-1] == h.min() < h[0]


@pytest.mark.parametrize("seed", range(4))
def test_cover_with_defaults_never_makes_coverage_worse(seed, tmp_path):
    from references import random_hole_map

    free, _ = random_hole_map(np.random.default_rng(100 + seed), shape=(120, 170), holes=3 + seed, gap=8)
    cv2.imwrite(str(tmp_path / "m.png"), free.astype(np.uint8) * 255)
    out = tmp_path / "o"
    assert main(["cover", str(tmp_path / "m.png"), "--robots", str(5 + 3 * seed), "--seed", str(seed),
                 "--density", "1 + x / 50", "--out", str(out), "--quiet", "--no-figures"]) == 0
    run = json.loads((out / "run.json").read_text())
    assert run["J"]["final"] < run["J"]["start"]
    cells = cv2.imread(str(out / "cells.png"), cv2.IMREAD_UNCHANGED).astype(int)
    mask = cells > 0
    x = np.broadcast_to(np.arange(mask.shape[1]) + 0.5, mask.shape)
    _, final, _ = first_and_last(out / "trajectory.csv")
    assert run["J"]["final"] == pytest.approx(geodesic_cost(mask, 1 + x / 50, final)[0], rel=1e-9)


def test_compare_writes_beside_cover_by_default(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["compare", str(T_JUNCTION), "--robots", "3", "--steps", "5", "--methods", "lloyd",
                 "--no-figures", "--quiet"]) == 0
    folder = tmp_path / "gvgraster-out" / "t_junction-compare"
    assert sorted(p.name for p in folder.iterdir()) == ["compare.csv", "compare.json"]


def test_the_euclidean_lloyd_beside_the_other_methods_changes_no_row():
    """compare runs the Euclidean lloyd on a second thread beside the other
    methods (threads 2): every row, the final positions too, is that of the
    run that makes every method in turn in one thread, seconds apart."""
    from gvgraster.compare import compare
    from gvgraster.io.occupancy import read_map

    settings, occupancy = {"robots": 6, "seed": 2, "steps": 60}, read_map(T_JUNCTION)
    one, two = (compare(occupancy, settings, list(METHODS), threads=threads).methods for threads in (1, 2))
    assert [row.name for row in two] == list(METHODS)
    for a, b in zip(one, two):
        a, b = vars(a).copy(), vars(b).copy()
        np.testing.assert_array_equal(a.pop("final_positions"), b.pop("final_positions"))
        a.pop("seconds"), b.pop("seconds")
        assert a == b


def test_methods_that_share_their_cells_work_change_no_row(monkeypatch):
    """compare's cover runs keep for each other what they make alike for the
    same merged cells (run_cover's keep: the Frenet frames, the cells' split
    grid): gvg-ideal builds no frame after gvg-paper, and every row, the
    final positions too, is that of the runs that keep nothing."""
    import gvgraster.compare as compare_module
    from gvgraster.coverage import simulate
    from gvgraster.io.occupancy import read_map

    built = []
    build = simulate.build_cell_frame
    monkeypatch.setattr(simulate, "build_cell_frame", lambda *a, **k: built.append(1) or build(*a, **k))
    settings, occupancy = {"robots": 6, "seed": 2, "steps": 60}, read_map(T_JUNCTION)
    methods = ["gvg-paper", "gvg-ideal"]
    kept = compare_module.compare(occupancy, settings, methods, threads=1).methods
    frames = len(built)
    run_cover = compare_module.run_cover
    monkeypatch.setattr(compare_module, "run_cover", lambda *a, keep=None, **k: run_cover(*a, **k))
    alone = compare_module.compare(occupancy, settings, methods, threads=1).methods
    assert frames > 0 and len(built) == 3 * frames  # once with keep, twice without
    for a, b in zip(kept, alone):
        a, b = vars(a).copy(), vars(b).copy()
        np.testing.assert_array_equal(a.pop("final_positions"), b.pop("final_positions"))
        a.pop("seconds"), b.pop("seconds")
        assert a == b
