"""The whole run: invariants of `gvgraster cover`, its goldens, determinism."""

import csv
import json

import numpy as np
import pytest

from gvgraster.cli import main
from gvgraster.io.occupancy import world_to_pixel
from references import MAPS, first_and_last, read_free, read_trajectory
from test_golden import GOLDEN, first_field_difference

PAPER = ["cover", MAPS / "paper_four_holes.png", "--config", MAPS / "paper_four_holes.toml"]


def cover(tmp_path_factory, argv, name):
    out = tmp_path_factory.mktemp(name) / "out"
    assert main([str(a) for a in argv] + ["--out", str(out), "--quiet"]) == 0
    return out


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    return cover(tmp_path_factory, PAPER, "paper")


@pytest.fixture(scope="module")
def t_uniform(tmp_path_factory):
    """The paper's controller with a uniform density."""
    return cover(tmp_path_factory, ["cover", MAPS / "t_junction.png", "--robots", "9", "--seed", "3",
                                    "--law", "centroid", "--no-polish", "--no-figures"], "t")


@pytest.fixture(scope="module")
def t_default(tmp_path_factory):
    return cover(tmp_path_factory, ["cover", MAPS / "t_junction.png", "--robots", "9", "--seed", "3",
                                    "--no-figures"], "t_default")


def read_rows(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def cells_image(out):
    import cv2

    return cv2.imread(str(out / "cells.png"), cv2.IMREAD_UNCHANGED).astype(int)


@pytest.mark.parametrize("run", ["paper", "t_uniform", "t_default"])
def test_every_trajectory_point_is_free_and_in_its_cell(run, request):
    out = request.getfixturevalue(run)
    cells = cells_image(out)
    step, t, phase, robot, xy, cell = read_trajectory(out / "trajectory.csv")
    rows, cols = world_to_pixel(xy[:, 0], xy[:, 1], height=cells.shape[0], resolution=1.0, origin=(0, 0))
    rows, cols = np.floor(rows + 0.5).astype(int), np.floor(cols + 0.5).astype(int)
    assert ((rows >= 0) & (rows < cells.shape[0]) & (cols >= 0) & (cols < cells.shape[1])).all()
    label = cells[rows, cols]
    assert (label > 0).all(), "a robot stood on a blocked pixel"
    assert (label == cell).all()  # the cell under the robot
    # rows in order of step, then robot; step numbers the distinct times (rounded alike in t)
    assert ((np.diff(step) == 1) | ((np.diff(step) == 0) & (np.diff(robot) > 0))).all() and step[0] == 0
    assert (np.diff(t) >= 0).all() and (np.diff(t)[np.diff(step) == 0] == 0).all()
    # every robot starts at t = 0, then its rows follow the phases in order
    k = robot.max() + 1
    assert (robot[:k] == np.arange(k)).all() and (t[:k] == 0).all() and (phase[:k] == "start").all()
    order = {"start": 0, "enter": 1, "balance": 2, "coverage": 3, "polish": 4, "drive": 5}
    for r in range(k):
        assert (np.diff([order[p] for p in phase[robot == r]]) >= 0).all()
    motion = json.loads((out / "run.json").read_text())["settings"]["motion"]
    assert set(phase) <= ({"start", "drive"} if motion == "plan" else {"start", "balance", "coverage", "polish"})


@pytest.mark.parametrize("run", ["paper", "t_uniform"])
def test_robots_end_in_their_allocated_cells(run, request):
    out = request.getfixturevalue(run)
    alloc = json.loads((out / "allocation.json").read_text())
    _, _, cell = first_and_last(out / "trajectory.csv")
    counts = np.bincount(cell, minlength=len(alloc["cells"]) + 1)[1:]
    assert counts.tolist() == [c["final"] for c in alloc["cells"]]
    assert sum(c["final"] for c in alloc["cells"]) == alloc["robots"]
    assert all(c["final"] >= 1 for c in alloc["cells"])


@pytest.mark.parametrize("run", ["paper", "t_uniform"])
def test_cost_falls_and_robots_converge(run, request):
    out = request.getfixturevalue(run)
    h = np.array([float(r["H"]) for r in read_rows(out / "cost.csv")])
    rise = np.clip(np.diff(h), 0, None).sum()
    fall = h[0] - h.min()
    assert h[-1] < h[0]
    assert rise < 0.01 * fall, f"H rose by {rise:.4g} against a fall of {fall:.4g}"
    run_info = json.loads((out / "run.json").read_text())
    assert run_info["coverage"]["converged"] and run_info["coverage"]["steps"] <= 400
    assert len(h) == run_info["coverage"]["steps"] + 1


def test_paper_scenario_matches_goldens(paper):
    want = json.loads((GOLDEN / "cover_paper" / "allocation.json").read_text())
    got = json.loads((paper / "allocation.json").read_text())
    diff = first_field_difference(got, want)
    assert diff is None, f"allocation.json: {diff}"
    for name in ("cost.csv",):
        got = read_rows(paper / name)
        want = read_rows(GOLDEN / "cover_paper" / name)
        assert len(got) == len(want), name
        for g, w in zip(got, want):
            assert g["coverage_step"] == w["coverage_step"]
            assert float(g["H"]) == pytest.approx(float(w["H"]), rel=1e-9), f"{name} step {w['coverage_step']}"
    _, last, _ = first_and_last(paper / "trajectory.csv")
    final = read_rows(GOLDEN / "cover_paper" / "final.csv")
    assert [int(r["robot"]) for r in final] == list(range(len(last)))
    want = np.array([[float(r["x"]), float(r["y"])] for r in final])
    np.testing.assert_allclose(last, want, atol=1e-6)


def test_paper_scenario_writes_the_figures(paper):
    names = sorted(p.name for p in paper.iterdir())
    assert names == ["allocation.json", "cells.png", "cost.csv", "fig_allocation.png", "fig_balance.png",
                     "fig_cost.png", "fig_coverage.png", "fig_gvg.png", "free.png", "gvg.graphml",
                     "gvg.json", "paths.geojson", "route_graph.geojson", "run.json", "trajectory.csv"]
    info = json.loads((paper / "run.json").read_text())
    assert info["settings"]["density"] == "1e-8*((x-186)**2+(y-86)**2)"
    assert info["settings"]["robots"] == 20 and info["seed"] == 1
    assert set(info["seconds"]) >= {"gvg", "cells", "cspace", "balance", "transfers", "coverage", "motion"}
    assert "numpy" in info["versions"]


def test_same_command_same_bytes(paper, tmp_path):
    again = tmp_path / "again"
    assert main([str(a) for a in PAPER] + ["--out", str(again), "--quiet"]) == 0
    for path in sorted(paper.iterdir()):
        if path.name == "run.json":
            a = json.loads(path.read_text())
            b = json.loads((again / path.name).read_text())
            a.pop("seconds"), b.pop("seconds")
            a["map"].pop("source"), b["map"].pop("source")
            assert a == b
        else:
            assert path.read_bytes() == (again / path.name).read_bytes(), path.name


def test_another_seed_gives_another_start(tmp_path):
    out = tmp_path / "s2"
    assert main([str(a) for a in PAPER] + ["--seed", "2", "--out", str(out), "--quiet", "--no-figures",
                                           "--steps", "5"]) == 0
    _, last, _ = first_and_last(out / "trajectory.csv")
    ref = read_rows(GOLDEN / "cover_paper" / "final.csv")
    assert not np.allclose(last[:3], [[float(r["x"]), float(r["y"])] for r in ref[:3]])


def test_flags_override_config(tmp_path):
    config = tmp_path / "c.toml"
    config.write_text('robots = 12\nsteps = 3\ndensity = "x + 1"\nseed = 4\n')
    out = tmp_path / "o"
    assert main(["cover", str(MAPS / "t_junction.png"), "--config", str(config), "--robots", "7",
                 "--out", str(out), "--no-figures", "--quiet"]) == 0
    info = json.loads((out / "run.json").read_text())
    assert info["settings"]["robots"] == 7 and info["settings"]["steps"] == 3
    assert info["settings"]["density"] == "x + 1" and info["seed"] == 4


def test_start_positions_from_csv(tmp_path):
    free = read_free("corridor")
    rows, cols = np.nonzero(free)
    pick = [0, len(rows) // 3, len(rows) // 2, -1]
    start = tmp_path / "start.csv"
    start.write_text("x,y\n" + "".join(f"{cols[k] + 0.5},{free.shape[0] - rows[k] - 0.5}\n" for k in pick))
    out = tmp_path / "o"
    assert main(["cover", str(MAPS / "corridor.png"), "--start", str(start), "--out", str(out),
                 "--no-figures", "--quiet", "--steps", "2"]) == 0
    first, _, _ = first_and_last(out / "trajectory.csv")
    np.testing.assert_allclose(first, [[cols[k] + 0.5, free.shape[0] - rows[k] - 0.5] for k in pick])


@pytest.mark.parametrize("argv, fragment", [
    (["--robots", "5", "--no-merge"], "5 robots for 9 cells"),
    (["--density", "x +"], "density"),
    (["--density", "__import__('os').system('touch pwned')"], "density"),
    (["--density", "-1"], "non-negative"),
    (["--density", "0"], "zero"),
    (["--gain", "0"], "must be a positive"),
    (["--steps", "-3"], "must be positive"),
    (["--method", "best"], "invalid choice"),
], ids=["too-few-robots", "density-syntax", "density-injection", "density-negative", "density-zero",
        "gain", "steps", "method"])
def test_cover_errors_exit_2_and_write_nothing(argv, fragment, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "o"
    code = main(["cover", str(MAPS / "paper_four_holes.png"), "--out", str(out), "--no-figures"] + argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert err[-1].startswith("gvgraster: error: ") and fragment in err[-1]
    assert not out.exists() and not (tmp_path / "pwned").exists()


def test_bad_config_is_a_usage_error(tmp_path, capsys):
    config = tmp_path / "c.toml"
    config.write_text("robotz = 3\n")
    code = main(["cover", str(MAPS / "t_junction.png"), "--config", str(config), "--out", str(tmp_path / "o")])
    assert code == 2 and "unknown setting 'robotz'" in capsys.readouterr().err


def test_balance_command_on_the_papers_table(tmp_path, capsys):
    ideal = [2.33, 3.39, 1.20, 1.12, 1.41, 1.57, 0.50, 4.77, 3.70]
    graph = {"cells": [{"id": i + 1, "mass": m, "initial": 3 if i < 2 else 2} for i, m in enumerate(ideal)],
             "adjacency": [[i, i + 1] for i in range(1, 9)]}
    path = tmp_path / "g.json"
    path.write_text(json.dumps(graph))
    assert main(["balance", str(path), "--robots", "20", "--method", "ideal", "--seed", "5"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [c["final"] for c in out["cells"]] == [2, 3, 1, 1, 1, 2, 1, 5, 4]
    assert out["S_final"] == pytest.approx(out["S_ideal"])
    assert main(["balance", str(path), "--robots", "20", "--seed", "5"]) == 0
    out = json.loads(capsys.readouterr().out)
    finals = [c["final"] for c in out["cells"]]
    assert sum(finals) == 20 and min(finals) >= 1
    assert all(c["final"] - int(c["ideal"]) in (0, 1) for c in out["cells"])


def test_fewer_robots_than_cells_merges_cells_until_each_holds_a_robot(tmp_path):
    import cv2

    out = tmp_path / "m"
    assert main(["cover", str(MAPS / "paper_four_holes.png"), "--robots", "4", "--out", str(out),
                 "--quiet", "--steps", "60", "--density", "x + 1"]) == 0
    cells = cv2.imread(str(out / "cells.png"), cv2.IMREAD_UNCHANGED).astype(int)
    edges = cv2.imread(str(out / "gvg_cells.png"), cv2.IMREAD_UNCHANGED)
    n = cells.max()
    assert 1 <= n <= 4 and set(np.unique(cells)) == set(range(n + 1)) and set(np.unique(edges)) == set(range(10))
    # every merged cell's share K m_i / M of the 4 robots is at least one (x + 1 at the pixel centres)
    x = np.broadcast_to(np.arange(cells.shape[1]) + 0.5 + 1.0, cells.shape)
    mass = np.bincount(cells.ravel(), weights=x.ravel())[1:]
    assert (4 * mass / mass.sum() >= 1).all()
    assert ((cells > 0) == (edges > 0)).all()
    alloc = json.loads((out / "allocation.json").read_text())
    groups = [c["edges"] for c in alloc["cells"]]
    assert sorted(e for g in groups for e in g) == list(range(1, 10))  # a partition of the edges
    for c in alloc["cells"]:  # a merged cell is the union of its edges' cells
        assert set(np.unique(edges[cells == c["id"]])) == set(c["edges"])
    assert sum(c["final"] for c in alloc["cells"]) == 4 and min(c["final"] for c in alloc["cells"]) >= 1
    info = json.loads((out / "run.json").read_text())
    assert info["cells"] == n and info["cells_before_merge"] == 9
    _, _, _, _, xy, cell = read_trajectory(out / "trajectory.csv")
    rows, cols = world_to_pixel(xy[:, 0], xy[:, 1], height=cells.shape[0], resolution=1.0, origin=(0, 0))
    label = cells[np.floor(rows + 0.5).astype(int), np.floor(cols + 0.5).astype(int)]
    assert (label > 0).all() and (label == cell).all()


def test_figures_show_the_cells_bounding_box_with_a_margin():
    from gvgraster.figures import _view
    from gvgraster.frame import Frame

    cells = np.zeros((100, 200), np.int32)
    cells[40:60, 50:90] = 1  # 20 x 40 px; margin 5 % of 39 -> at least 2 px
    box, frame = _view(cells, Frame(cells.shape, 0.5, (10.0, 20.0)))
    assert box == (slice(38, 62), slice(48, 92))
    # lower-left corner of that part: column 48, the 38 rows below row 62
    assert frame.origin == (10.0 + 48 * 0.5, 20.0 + 38 * 0.5) and frame.shape == (24, 44)
    box, frame = _view(np.ones((5, 5), np.int32), Frame((5, 5), 1.0, (0.0, 0.0)))
    assert (box, frame.origin) == ((slice(0, 5), slice(0, 5)), (0.0, 0.0))


def test_no_robot_drives_over_a_removed_speck(tmp_path):
    """Specks (2 x 2 px) on every 6th pixel of the GVG are removed before the
    GVG is computed, so its edges run over them; drives and coverage go
    round them and cells.png leaves them 0."""
    import cv2
    from scipy import ndimage as ndi

    from gvgraster.gvg.extract import extract_gvg

    free = read_free("t_junction")
    clearance = ndi.distance_transform_edt(free)
    specks = np.zeros_like(free)
    for d in extract_gvg(free).edges():
        for r, c in d["pixels"][::6]:
            if clearance[r, c] > 4:
                specks[r:r + 2, c:c + 2] = True
    cv2.imwrite(str(tmp_path / "specks.png"), np.where(free & ~specks, 255, 0).astype(np.uint8))
    out = tmp_path / "out"
    assert main(["cover", str(tmp_path / "specks.png"), "--robots", "9", "--seed", "3", "--min-obstacle-area",
                 "20", "--gvg", "strict", "--out", str(out), "--quiet", "--no-figures"]) == 0
    run = json.loads((out / "run.json").read_text())
    assert sum(o["area"] for o in run["removed"]["obstacles"]) == specks.sum()
    assert len(run["removed"]["obstacles"]) > 20
    cells = cells_image(out)
    assert not cells[specks].any() and (cells[free & ~specks] > 0).all()
    _, _, phase, _, xy, _ = read_trajectory(out / "trajectory.csv")
    r, c = world_to_pixel(xy[:, 0], xy[:, 1], height=cells.shape[0], resolution=1.0, origin=(0, 0))
    on = specks[np.floor(r + 0.5).astype(int), np.floor(c + 0.5).astype(int)]
    assert not on.any()
    assert (phase == "drive").sum() > 9  # the robots drove


def test_in_cell_graph_built_ahead_runs_law_voronoi_as_its_own_would(monkeypatch):
    from gvgraster.coverage.geodesic import Grid
    import gvgraster.coverage.lloyd as baselines
    from gvgraster.coverage.simulate import cover_voronoi, in_cell_graph

    monkeypatch.setattr(baselines, "COARSE_ABOVE", 0)
    monkeypatch.setattr(baselines, "COARSE_NODES", 16)
    covered = np.ones((60, 90), bool)
    covered[:, 44:46] = False
    cells = np.where(covered, 1 + (np.arange(90) >= 45), 0) * np.ones((60, 1), int)
    grid = Grid.from_mask(covered)
    phi = np.random.default_rng(2).random(covered.shape) * covered
    xy = np.array([[3.5, 3.5], [5.5, 50.5], [60.5, 10.5], [80.5, 55.5]])
    cell_of = np.array([1, 1, 2, 2])
    ahead = in_cell_graph(grid, cells, phi, len(xy))
    assert ahead is not None and ahead.pixels.grid.labels is not None
    own, _ = cover_voronoi(grid, cells, phi, xy, cell_of, steps=50, coarse=in_cell_graph(grid, cells, phi, len(xy)),
                           refine=False)
    given, _ = cover_voronoi(grid, cells, phi, xy, cell_of, steps=50, coarse=ahead, refine=False)
    np.testing.assert_array_equal(given.positions, own.positions)
    np.testing.assert_array_equal(given.cost, own.cost)
    on_nodes, _ = cover_voronoi(grid, cells, phi.ravel()[grid.pixels], xy, cell_of, steps=50, refine=False,
                                coarse=in_cell_graph(grid, cells, phi.ravel()[grid.pixels], len(xy)))
    np.testing.assert_array_equal(on_nodes.positions, own.positions)
    np.testing.assert_array_equal(on_nodes.cost, own.cost)
    with pytest.raises(ValueError, match="not the in_cell_graph of this grid"):
        cover_voronoi(Grid.from_mask(covered), cells, phi, xy, cell_of, steps=50, coarse=ahead)


def test_coarse_setting_reaches_every_geodesic_lloyd(monkeypatch):
    """With the coarse threshold lowered to this small map, ``coarse`` decides
    whether law voronoi and the polish start coarse, and compare's baseline too."""
    import gvgraster
    from gvgraster.compare import compare
    import gvgraster.coverage.lloyd as baselines
    from gvgraster.io.occupancy import read_map

    monkeypatch.setattr(baselines, "COARSE_ABOVE", 0)
    monkeypatch.setattr(baselines, "COARSE_NODES", 16)
    seen, refines, shared = [], [], []
    real = baselines.geodesic_lloyd

    def spy(*args, **kwargs):
        result = real(*args, **kwargs)
        seen.append((kwargs["coarse"] is not None, result.coarse))
        shared.append(isinstance(kwargs["coarse"], baselines.CoarseGraph))
        refines.append(kwargs.get("refine", True))
        return result

    for module in ("gvgraster.coverage.simulate", "gvgraster.pipeline"):  # compare's go through Scene.geodesic_lloyd
        monkeypatch.setattr(f"{module}.geodesic_lloyd", spy)
    for coarse in (True, False):
        seen.clear()
        run = gvgraster.cover(str(MAPS / "rooms_doors.png"), robots=6, coarse=coarse)
        assert [c for c, _ in seen] == [coarse, coarse]  # law voronoi, then the polish
        assert refines[-2:] == [False, True]  # the polish goes on where the cells' coverage stopped coarse
        assert shared[-2:] == [coarse, coarse]  # both start on coarse graphs built ahead (in_cell_graph, the scene's)
        assert run.steps == run.trajectory().shape[0] - 1
        assert (run.polish.coarse > 0) == coarse and all((n > 0) <= coarse for _, n in seen)
        seen.clear()
        compare(read_map(MAPS / "rooms_doors.png"), {"robots": 6, "coarse": coarse},
                methods=("gvg-polish", "geodesic-lloyd"))
        assert [c for c, _ in seen] == [coarse] * 3
        assert shared[-2:] == [coarse, coarse]  # compare's polish and baseline share one
    unpolished = gvgraster.cover(str(MAPS / "rooms_doors.png"), robots=6, polish=False)
    assert refines[-1]  # no polish: the cells' coverage goes on over the pixels
    assert unpolished.steps == unpolished.trajectory().shape[0] - 1


def test_prepare_takes_the_start_as_an_array_and_reads_no_file(tmp_path):
    from gvgraster.io.inputs import read_inputs, read_occupancy
    from gvgraster.pipeline import prepare, run_settings

    start = tmp_path / "start.csv"
    start.write_text("x,y\n20.5,60.5\n100.5,60.5\n")
    settings = run_settings({"start": str(start)})
    occupancy = read_occupancy(MAPS / "t_junction.png", settings)
    with pytest.raises(ValueError, match="start file is read by gvgraster.io.inputs.read_inputs"):
        prepare(occupancy, settings)
    arrays = read_inputs(settings, occupancy.free.shape)
    np.testing.assert_array_equal(arrays["xy0"], [[20.5, 60.5], [100.5, 60.5]])
    assert arrays["phi_image"] is None
    from_file = prepare(occupancy, settings, **arrays)
    given = prepare(occupancy, run_settings({}), xy0=np.array([[20.5, 60.5], [100.5, 60.5]]))
    np.testing.assert_array_equal(from_file.xy0, given.xy0)
    np.testing.assert_array_equal(given.xy0, [[20.5, 60.5], [100.5, 60.5]])


@pytest.mark.parametrize("law", ["voronoi", "centroid"])
def test_a_run_on_one_thread_gives_what_a_run_on_two_gives(law, monkeypatch):
    """threads=1 (a sweep worker's core) makes in this thread what a second
    thread makes otherwise: the in-cell coarse graph, J's passes, the polish's
    start, half of the Frenet frames."""
    import gvgraster.coverage.lloyd as lloyd
    from gvgraster.io.occupancy import read_map
    from gvgraster.pipeline import run_cover

    monkeypatch.setattr(lloyd, "COARSE_ABOVE", 0)  # coarse graphs on this small map too
    monkeypatch.setattr(lloyd, "COARSE_NODES", 16)
    occupancy = read_map(MAPS / "rooms_doors.png")
    runs = [run_cover(occupancy, {"robots": 6, "seed": 2, "law": law}, threads=n) for n in (1, 2)]
    assert runs[0].J == runs[1].J and runs[0].polish.coarse > 0
    np.testing.assert_array_equal(runs[0].motion.xy, runs[1].motion.xy)
    np.testing.assert_array_equal(runs[0].coverage.cost, runs[1].coverage.cost)


def test_a_run_without_J_after_the_balancing_makes_one_pass_less_and_the_same_run(monkeypatch):
    """balanced_J=False (compare's rows, a sweep's without run files) leaves
    J["balanced"] None, makes one J pass over the pixels fewer, and changes
    nothing else."""
    import gvgraster.pipeline as pipeline
    from gvgraster.io.occupancy import read_map

    passes = []
    cost = pipeline.coverage_cost
    monkeypatch.setattr(pipeline, "coverage_cost", lambda *a, **k: passes.append(1) or cost(*a, **k))
    occupancy = read_map(MAPS / "rooms_doors.png")
    runs, made = [], []
    for balanced_J in (True, False):
        passes.clear()
        runs.append(pipeline.run_cover(occupancy, {"robots": 6, "seed": 2}, threads=1, balanced_J=balanced_J))
        made.append(len(passes))
    assert made[0] == made[1] + 1
    full, lean = runs
    assert lean.J["balanced"] is None and full.J["balanced"] > full.J["final"]
    assert {k: v for k, v in lean.J.items() if k != "balanced"} == {k: v for k, v in full.J.items() if k != "balanced"}
    np.testing.assert_array_equal(lean.motion.xy, full.motion.xy)


@pytest.mark.parametrize("motion", ["plan", "phases"])
def test_trajectory_csv_rebuilds_every_position_of_the_run(motion, tmp_path):
    """Every robot's position at every step of trajectory.csv, interpolated
    from its own rows as the README says, is the run's own (to the file's six
    decimals); with --motion phases the run's every coverage configuration is
    among each robot's rows, in order."""
    import gvgraster
    from gvgraster.results import write_results

    run = gvgraster.cover(str(MAPS / "t_junction.png"), robots=9, seed=3, law="centroid", polish=False,
                          motion=motion, steps=40)
    write_results(run, tmp_path / "out", figures=False)
    step, t, _, robot, xy, _ = read_trajectory(tmp_path / "out" / "trajectory.csv")
    times = t[np.r_[0, np.flatnonzero(np.diff(step)) + 1]]  # one time a step
    assert len(times) == step[-1] + 1 and (np.diff(times) >= 0).all()  # distinct times, to six decimals
    rebuilt = np.stack([np.stack([np.interp(times, t[robot == k], xy[robot == k, a]) for a in (0, 1)], axis=1)
                        for k in range(9)], axis=1)
    np.testing.assert_allclose(rebuilt, run.motion.at(times), rtol=0, atol=2e-6)
    # still robots cost nothing: a repeated row (where a robot sets off again after waiting) is followed by a
    # move (in the rows themselves: the file's six decimals hide the controller's last creeping moves)
    for k in range(9):
        moved = np.abs(np.diff(run.motion.rows_of(k)[1], axis=0)).max(axis=1) > 0
        assert moved[-1] and not (~moved[:-1] & ~moved[1:]).any()
    if motion == "phases":
        configurations = run.coverage.positions[:, np.argsort(run.robot_order)]
        for k in range(9):
            mine, at = xy[robot == k], 0
            for p in configurations[:, k]:
                while np.abs(mine[at] - p).max() > 1e-6:
                    at += 1  # raises IndexError if a configuration is missing or out of order
