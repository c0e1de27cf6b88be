"""``gvgraster sweep``: the engines agree with each other and with single
``cover`` runs, a real Dask cluster gives the same table, faults lose no row,
and a sweep resumes."""

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pandas as pd
import pytest

from gvgraster import sweep
from gvgraster.cli import main
from references import MAPS

MAPS3 = [str(MAPS / f"{name}.png") for name in ("corridor", "single_hole", "t_junction")]
ARGS = ["--seed", "0:2", "--method", "paper,ideal", "--robots", "8", "--steps", "50"]


def sweep_cli(out, *extra, maps=MAPS3):
    return main(["sweep", *maps, *ARGS, "--out", str(out), "--quiet", *extra])


def table(folder):
    """sweep.parquet without the timings, sorted by the key."""
    df = pd.read_parquet(folder / "sweep.parquet").drop(columns="seconds")
    return df.sort_values(["map", "robots", "seed", "method", "law", "baseline"]).reset_index(drop=True)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The 12-run sweep in this process, one run after another."""
    out = tmp_path_factory.mktemp("sweep") / "none"
    assert sweep_cli(out, "--scheduler", "none") == 0
    return table(out)


def test_the_reference_is_the_cross_product(reference):
    assert len(reference) == 12 and (reference["status"] == "ok").all()
    assert set(map(tuple, reference[["method", "law"]].to_numpy())) == {("paper", "voronoi"), ("ideal", "voronoi")}
    assert sorted(set(reference["seed"])) == [0, 1]


def test_a_local_cluster_gives_the_same_table(reference, tmp_path):
    assert sweep_cli(tmp_path / "local", "--scheduler", "local", "--workers", "2") == 0
    pd.testing.assert_frame_equal(table(tmp_path / "local"), reference)


def test_every_row_is_that_of_a_cover_run(reference, tmp_path):
    for row in reference.itertuples():
        out = tmp_path / f"{row.Index}"
        assert main(["cover", row.map, "--robots", str(row.robots), "--seed", str(row.seed), "--method", row.method,
                     "--law", row.law, "--steps", "50", "--out", str(out), "--quiet", "--no-figures"]) == 0
        run = json.loads((out / "run.json").read_text())
        assert (run["J"]["start"], run["J"]["final"]) == (row.J_start, row.J_final)
        assert (run["coverage"]["H_initial"], run["coverage"]["H_final"]) == (row.H_start, row.H_final)
        assert (run["balance"]["S_final"], run["cells"]) == (pytest.approx(row.S_final, abs=1e-9), row.cells)
        assert run["cells_before_merge"] == row.gvg_edges


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for(test, timeout=60.0, what="it", poll=0.1):
    end = time.monotonic() + timeout
    while not test():
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(poll)


def test_a_real_cluster_gives_the_same_table(reference, tmp_path):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    scheduler = subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port",
                                  str(port), "--no-dashboard"], **quiet)
    worker = None
    try:
        worker = subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nthreads", "1",
                                   "--nworkers", "1", "--no-dashboard"], **quiet)
        assert sweep_cli(tmp_path / "cluster", "--scheduler", address) == 0
    finally:
        for proc in (worker, scheduler):
            if proc is not None:
                proc.terminate()
        for proc in (worker, scheduler):
            if proc is not None:
                proc.wait(timeout=30)
    pd.testing.assert_frame_equal(table(tmp_path / "cluster"), reference)


def test_killing_a_worker_loses_no_row_and_duplicates_none(tmp_path):
    from distributed import Client, LocalCluster

    maps = [str(MAPS / "paper_four_holes.png"), str(MAPS / "rooms_doors.png")]
    args = ["--seed", "0:3", "--method", "paper,ideal", "--robots", "12", "--steps", "150"]
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        out = tmp_path / "faults"
        codes = []
        thread = threading.Thread(target=lambda: codes.append(main(
            ["sweep", *maps, *args, "--out", str(out), "--quiet", "--scheduler", cluster.scheduler_address])))
        thread.start()
        _wait_for(lambda: (out / "sweep.csv").exists(), what="the first row")
        pids = client.run(os.getpid)
        os.kill(next(iter(pids.values())), signal.SIGKILL)  # one worker dies; the other runs on
        thread.join(timeout=300)
    assert codes == [0]
    got = table(out)
    assert len(got) == 12 and not got.duplicated(["map", "robots", "seed", "method", "law"]).any()
    assert (got["status"] == "ok").all()
    csv_rows = pd.read_csv(out / "sweep.csv")
    assert len(csv_rows) == 12


def test_an_unreadable_map_gives_error_rows_and_the_rest_run(tmp_path, capsys):
    bad = tmp_path / "broken.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n not really")
    code = sweep_cli(tmp_path / "s", "--scheduler", "none", maps=[MAPS3[0], str(bad)])
    assert code == 1
    got = table(tmp_path / "s")
    assert len(got) == 8
    errors = got[got["map"] == str(bad)]
    assert (errors["status"] == "error").all() and len(errors) == 4
    assert errors["error"].str.contains("broken.png").all() and errors["J_final"].isna().all()
    assert (got[got["map"] == MAPS3[0]]["status"] == "ok").all()
    assert "4 failed" in capsys.readouterr().out


def test_a_second_run_does_no_work(tmp_path, monkeypatch):
    out = tmp_path / "again"
    assert sweep_cli(out, "--scheduler", "none") == 0
    before = (out / "sweep.csv").read_bytes()

    def refuse(*args, **kwargs):
        raise AssertionError("a finished row was run again")

    monkeypatch.setattr(sweep, "run_one", refuse)
    for engine in ("none", "local"):  # a local cluster is not even started
        assert sweep_cli(out, "--scheduler", engine) == 0
    assert (out / "sweep.csv").read_bytes() == before


def test_an_interrupted_sweep_completes_when_run_again(tmp_path):
    out = tmp_path / "cut"
    # 400 steps a run (the default), so that most of the sweep is still to run when the first row is there
    cmd = [sys.executable, "-m", "gvgraster", "sweep", *MAPS3, "--seed", "0:2", "--method", "paper,ideal",
           "--robots", "8", "--out", str(out), "--scheduler", "none", "--verbose"]
    # a shell that started this suite in the background may have left SIGINT ignored: Ctrl-C's default back
    first = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    _wait_for(lambda: (out / "sweep.csv").exists() and len((out / "sweep.csv").read_text().splitlines()) >= 2,
              what="the first row", poll=0.01)
    first.send_signal(signal.SIGINT)
    _, err = first.communicate(timeout=60)
    kept = pd.read_csv(out / "sweep.csv")
    assert first.returncode == 130 and "interrupted" in err
    assert 1 <= len(kept) < 12  # every finished row was kept, readable
    second = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert second.returncode == 0, second.stderr
    ran = [line for line in second.stderr.splitlines() if ": ok, J " in line]
    assert len(ran) == 12 - len(kept)  # each run done exactly once
    got = table(out)
    assert len(got) == 12 and not got.duplicated(["map", "robots", "seed", "method", "law"]).any()


def test_another_sweeps_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "s"
    assert sweep_cli(out, "--scheduler", "none") == 0
    capsys.readouterr()
    assert sweep_cli(out, "--scheduler", "none", "--gain", "0.2") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds a sweep with other settings" in err[0] and "--out" in err[0]


def test_runs_figures_summary_and_baselines(tmp_path):
    out = tmp_path / "s"
    assert main(["sweep", MAPS3[2], "--robots", "6", "--seed", "0", "--steps", "20", "--baselines",
                 "lloyd,geodesic-lloyd", "--keep-runs", "--out", str(out), "--quiet", "--scheduler", "none"]) == 0
    got = table(out)
    assert sorted(got["method"]) == ["", "", "ideal"] and sorted(got["baseline"]) == ["", "geodesic-lloyd", "lloyd"]
    base = got[got["baseline"] == "lloyd"].iloc[0]
    assert base["law"] == "" and pd.isna(base["H_final"]) and pd.isna(base["cells"]) and base["J_final"] > 0
    cover = got[got["method"] == "ideal"].iloc[0]
    assert cover["baseline"] == "" and base["gvg_edges"] == cover["gvg_edges"] >= cover["cells"] > 0
    # the baselines start where the GVG run starts (the same seed)
    assert got["J_start"].nunique() == 1
    runs = sorted(p.name for p in (out / "runs").iterdir())
    assert runs == ["t_junction-r6-s0-ideal-voronoi"]
    assert "fig_coverage.png" not in {p.name for p in (out / "runs" / runs[0]).iterdir()}
    assert (out / "fig_sweep.png").stat().st_size > 0
    summary = (out / "summary.md").read_text()
    assert "| geodesic-lloyd | 1 |" in summary and "| ideal / voronoi | 1 |" in summary


def test_lists_seeds_and_maps(tmp_path):
    assert sweep.parse_seeds("0:3,5,1") == [0, 1, 2, 5]
    assert sweep.parse_list("10, 20,10", int) == [10, 20]
    with pytest.raises(ValueError, match="empty range"):
        sweep.parse_seeds("4:2")
    (tmp_path / "a.yaml").write_text("image: a.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    (tmp_path / "a.pgm").write_bytes(b"P5 1 1 255\n\x00")
    (tmp_path / "b.png").write_bytes(b"")
    (tmp_path / "notes.txt").write_text("")
    assert sweep.expand_maps([str(tmp_path)]) == [str(tmp_path / "a.yaml"), str(tmp_path / "b.png")]
    assert sweep.expand_maps([str(tmp_path / "*.pgm")]) == [str(tmp_path / "a.pgm")]
    with pytest.raises(ValueError, match="no map matches"):
        sweep.expand_maps([str(tmp_path / "*.map")])


def test_the_bar_shows_done_failures_elapsed_and_eta():
    import io

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    stream = Terminal()
    bar = sweep.Bar(verbose=True, stream=stream)
    bar(2, 6, 0, None)  # two rows were there already
    bar(3, 6, 1, {"map": "m.png", "robots": 4, "seed": 0, "method": "paper", "law": "voronoi", "baseline": "",
                  "status": "error", "error": "bad map"})
    text = stream.getvalue()
    assert "m.png r4 s0 paper / voronoi: error, bad map\n" in text
    assert "3/6, 1 failed" in text and "elapsed" in text and "ETA" in text and "?" not in text.split("ETA")[-1]
    quiet = io.StringIO()  # not a terminal: no bar, and without verbose nothing at all
    sweep.Bar(stream=quiet)(1, 6, 0, {"map": "m", "robots": 1, "seed": 0, "method": "paper", "law": "",
                                      "status": "ok", "error": "", "J_final": 1.0})
    assert quiet.getvalue() == ""


@pytest.mark.parametrize("argv, fragment", [
    (["--method", "best"], "--method best: method must be one of"),
    (["--seed", "3:1"], "--seed 3:1: 3:1 is an empty range"),
    (["--baselines", "foo"], "'foo' is no baseline"),
    (["--robots", "0"], "--robots 0: robots must be positive"),
    (["--law", "centroid,fast"], "law must be one of"),
], ids=["method", "seeds", "baseline", "robots", "law"])
def test_bad_lists_are_one_line_and_exit_2(argv, fragment, tmp_path, capsys):
    assert main(["sweep", MAPS3[0], "--out", str(tmp_path / "s"), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and fragment in err[0], err
    assert not (tmp_path / "s").exists()


def test_no_map_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["sweep", str(tmp_path / "none*.png"), "--out", str(tmp_path / "s")]) == 2
    assert "no map matches" in capsys.readouterr().err and not (tmp_path / "s").exists()


def test_a_row_cut_short_by_a_kill_is_run_again(tmp_path):
    out = tmp_path / "s"
    assert sweep_cli(out, "--scheduler", "none") == 0
    lines = (out / "sweep.csv").read_text().splitlines()
    (out / "sweep.csv").write_text("\n".join(lines[:-1] + [lines[-1][:40]]) + "\n")  # the last line, cut
    assert sweep_cli(out, "--scheduler", "none") == 0
    again = (out / "sweep.csv").read_text().splitlines()
    assert [r.rsplit(",", 1)[0] for r in again] == [r.rsplit(",", 1)[0] for r in lines]  # the seconds aside


@pytest.mark.parametrize("address, fragment", [
    ("nonsense", "--scheduler nonsense is no scheduler address (missing port number"),
    ("tcp://127.0.0.1", "--scheduler tcp://127.0.0.1 is no scheduler address"),
    ("tcp://127.0.0.1:{port}", "no Dask scheduler answers at tcp://127.0.0.1:{port} within 1 s"),
], ids=["word", "no-port", "nobody-listens"])
def test_a_bad_scheduler_address_is_one_line_exit_2_and_writes_nothing(address, fragment, tmp_path, capsys):
    port = _free_port()
    address, fragment = address.format(port=port), fragment.format(port=port)
    out = tmp_path / "s"
    start = time.monotonic()
    assert main(["sweep", MAPS3[0], "--scheduler", address, "--connect-timeout", "1", "--out", str(out),
                 "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("gvgraster: error: ") and fragment in err[0], err
    assert "--scheduler local" in err[0] and not out.exists()
    assert time.monotonic() - start < 10


def test_the_connect_timeout_must_be_a_positive_number(tmp_path, capsys):
    assert main(["sweep", MAPS3[0], "--connect-timeout", "0", "--out", str(tmp_path / "s")]) == 2
    assert "expected a positive number of seconds, got '0'" in capsys.readouterr().err


def test_a_worker_does_a_map_s_work_once_for_its_rows_and_the_rows_do_not_change(tmp_path, monkeypatch):
    """The runs on one map share its GVG, cells, density, C-space and coarse
    graphs (two seeds, two methods and a baseline each: the map's work done
    once), and their rows are those of runs that each did it anew."""
    import gvgraster.pipeline

    built = []
    real = gvgraster.pipeline.build_map_gvg
    monkeypatch.setattr(gvgraster.pipeline, "build_map_gvg", lambda *a, **k: built.append(1) or real(*a, **k))
    args = ["--robots", "6", "--steps", "40", "--baselines", "geodesic-lloyd", "--scheduler", "none", "--quiet"]

    class Anew(sweep._Scenes):
        def prepare(self, task, values):
            self.key = None  # nothing kept
            return super().prepare(task, values)

    tables = []
    for scenes in (sweep._Scenes(), Anew()):
        monkeypatch.setattr(sweep, "_SCENES", scenes)
        built.clear()
        out = tmp_path / type(scenes).__name__
        assert main(["sweep", MAPS3[1], *ARGS, *args, "--out", str(out)]) == 0
        tables.append(table(out))
        assert scenes.built == len(built) == (1 if type(scenes) is sweep._Scenes else 6)
    assert len(tables[0]) == 6  # two seeds: two methods and the baseline each
    pd.testing.assert_frame_equal(tables[0], tables[1])


def test_a_worker_keeps_what_runs_share_for_the_last_cells_only(tmp_path, monkeypatch):
    """What the runs keep for each other for their merged cells (their split
    grid) is that of the last run's cells: two robot counts, two mergings,
    one kept."""
    scenes = sweep._Scenes()
    monkeypatch.setattr(sweep, "_SCENES", scenes)
    args = ["--seed", "0", "--method", "ideal", "--robots", "3,8", "--steps", "20", "--scheduler", "none", "--quiet"]
    assert main(["sweep", str(MAPS / "rooms_doors.png"), *args, "--out", str(tmp_path / "out")]) == 0
    rows = table(tmp_path / "out")
    assert rows["cells"].nunique() == 2 and len(scenes.keep) == 1
