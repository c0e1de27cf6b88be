import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from gvgraster import settings as table
from gvgraster.cli import main
from references import MAPS

BAD = sorted((MAPS.parent / "tests" / "bad_inputs").glob("*"))
BAD = [p for p in BAD if p.suffix != ".md" and p.name != "tiny.pgm" and p.is_file()]


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(err):
    lines = err.strip().splitlines()
    assert lines and lines[-1].startswith("gvgraster: error: "), err
    assert "Traceback" not in err
    return lines[-1]


def test_gvg_writes_its_files(tmp_path, capsys):
    out = tmp_path / "res"
    code, stdout, _ = run(["gvg", MAPS / "paper_four_holes.png", "--out", out], capsys)
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "cells.png", "fig_gvg.png", "free.png", "gvg.graphml", "gvg.json", "route_graph.geojson"]
    assert stdout.count("\n") == 1 and "5 obstacles, 6 nodes, 9 edges, 9 cells" in stdout
    data = json.loads((out / "gvg.json").read_text())
    assert data["map"] == {"width": 372, "height": 247, "resolution": 1.0, "origin": [0.0, 0.0], "yaw": 0.0}
    assert [e["id"] for e in data["edges"]] == list(range(1, 10))
    cells = cv2.imread(str(out / "cells.png"), cv2.IMREAD_UNCHANGED)
    free = cv2.imread(str(out / "free.png"), cv2.IMREAD_UNCHANGED)
    src = cv2.imread(str(MAPS / "paper_four_holes.png"), cv2.IMREAD_GRAYSCALE)
    assert cells.dtype == np.uint16 and free.dtype == np.uint8
    assert ((free == 255) == (src > 127)).all()
    assert ((cells > 0) == (free == 255)).all()
    assert set(np.unique(cells)) == set(range(10))


def test_gvg_default_out_and_no_figures(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, _ = run(["gvg", MAPS / "corridor.png", "--no-figures"], capsys)
    assert code == 0
    assert sorted(p.name for p in (tmp_path / "gvgraster-out" / "corridor").iterdir()) == [
        "cells.png", "free.png", "gvg.graphml", "gvg.json", "route_graph.geojson"]


def test_gvg_world_frame_from_flags(tmp_path, capsys):
    out = tmp_path / "res"
    code, _, _ = run(["gvg", MAPS / "corridor.png", "--out", out, "--no-figures",
                      "--resolution", "0.05", "--origin", "-1", "2"], capsys)
    assert code == 0
    data = json.loads((out / "gvg.json").read_text())
    assert data["map"]["resolution"] == 0.05 and data["map"]["origin"] == [-1.0, 2.0]
    xs = [p[0] for e in data["edges"] for p in e["points"]]
    ys = [p[1] for e in data["edges"] for p in e["points"]]
    assert -1 < min(xs) and max(xs) < -1 + 200 * 0.05
    assert 2 < min(ys) and max(ys) < 2 + 60 * 0.05


def test_existing_result_is_kept_unless_force(tmp_path, capsys):
    out = tmp_path / "res"
    assert run(["gvg", MAPS / "corridor.png", "--out", out, "--no-figures"], capsys)[0] == 0
    (out / "mine.txt").write_text("keep me")
    code, _, err = run(["gvg", MAPS / "t_junction.png", "--out", out, "--no-figures"], capsys)
    assert code == 2 and "--force" in one_error_line(err)
    assert (out / "mine.txt").read_text() == "keep me"
    assert run(["gvg", MAPS / "t_junction.png", "--out", out, "--no-figures", "--force"], capsys)[0] == 0
    assert not (out / "mine.txt").exists()  # replaced whole
    assert len(json.loads((out / "gvg.json").read_text())["edges"]) == 6


def test_out_naming_a_file_is_refused(tmp_path, capsys):
    target = tmp_path / "file.txt"
    target.write_text("x")
    code, _, err = run(["gvg", MAPS / "corridor.png", "--out", target], capsys)
    assert code == 2 and "is a file" in one_error_line(err)
    assert target.read_text() == "x"


def test_map_without_gvg_is_a_clean_error(tmp_path, capsys):
    empty = tmp_path / "empty.png"
    cv2.imwrite(str(empty), np.full((40, 50), 255, np.uint8))
    out = tmp_path / "res"
    code, _, err = run(["gvg", empty, "--out", out], capsys)
    assert code == 2 and "GVG" in one_error_line(err)
    assert not out.exists()
    assert not list(tmp_path.glob(".res*"))  # no temporary folder left behind


@pytest.mark.parametrize("path", BAD, ids=[p.name for p in BAD])
def test_bad_map_files_exit_2_with_one_line(path, tmp_path, capsys):
    out = tmp_path / "res"
    code, stdout, err = run(["gvg", path, "--out", out], capsys)
    assert code == 2
    one_error_line(err)
    assert stdout == ""
    assert not out.exists()


@pytest.mark.parametrize("argv, fragment", [
    (["gvg"], "the following arguments are required: map"),
    (["gvg", "x.png", "--bogus"], "unrecognized arguments: --bogus"),
    (["gvg", "x.png", "--resolution", "-1"], "must be a positive"),
    (["gvg", "x.png", "--resolution", "abc"], "expected a number"),
    (["gvg", "x.png", "--max-pixels", "0"], "must be positive"),
    (["nothing"], "invalid choice"),
    (["gvg", "x.png", "--out", ""], "--out is empty"),
], ids=["missing-map", "unknown-flag", "negative-resolution", "bad-resolution", "zero-max-pixels",
        "unknown-command", "empty-out"])
def test_usage_errors(argv, fragment, capsys):
    code, _, err = run(argv, capsys)
    assert code == 2
    assert fragment in one_error_line(err)


@pytest.mark.parametrize("command", ["gvg", "balance", "cover", "compare", "sweep"])
def test_help_of_every_command(command):
    # Through a process, as a user runs it: argparse formats the help late, so
    # a % in a setting's words or an empty flag group fails only here.
    done = subprocess.run([sys.executable, "-m", "gvgraster", command, "--help"], capture_output=True, text=True)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    assert done.stdout.startswith(f"usage: gvgraster {command} ")
    if command == "cover":
        assert all(s.flag in done.stdout for s in table.SETTINGS if "cover" in s.commands)


def test_oversized_image_refused_before_decoding(tmp_path, capsys):
    big = tmp_path / "big.png"
    cv2.imwrite(str(big), np.full((300, 400), 255, np.uint8))
    code, _, err = run(["gvg", big, "--max-pixels", "1000", "--out", tmp_path / "r"], capsys)
    assert code == 2 and "120000 pixels, more than max_pixels=1000" in one_error_line(err)


def test_python_dash_m_entry_point(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "gvgraster", "gvg", str(MAPS / "single_hole.png"),
                           "--out", str(tmp_path / "r"), "--no-figures"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "1 edges" in proc.stdout  # flushed into the pipe before the process ends at once (cli.run)
    proc = subprocess.run([sys.executable, "-m", "gvgraster", "gvg", str(tmp_path / "missing.png"),
                           "--out", str(tmp_path / "r2")], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stdout == ""
    assert "missing.png: no such file" in one_error_line(proc.stderr)


def test_force_never_replaces_the_folder_holding_the_map(tmp_path, capsys):
    import shutil

    folder = tmp_path / "mine"
    folder.mkdir()
    shutil.copy(MAPS / "corridor.png", folder / "corridor.png")
    code, _, err = run(["gvg", folder / "corridor.png", "--out", folder, "--force"], capsys)
    assert code == 2 and "holds the input" in one_error_line(err)
    assert (folder / "corridor.png").read_bytes() == (MAPS / "corridor.png").read_bytes()


def test_a_map_warning_is_one_line_and_the_run_goes_on(tmp_path, capsys):
    (tmp_path / "paper.png").write_bytes((MAPS / "paper_four_holes.png").read_bytes())
    (tmp_path / "paper.yaml").write_text("image: paper_map.png\nresolution: 0.1\norigin: [0, 0, 0]\n")
    code, out, err = run(["gvg", tmp_path / "paper.yaml", "--out", tmp_path / "out", "--no-figures"], capsys)
    assert code == 0 and "9 edges" in out
    assert err.splitlines() == [f"gvgraster: warning: {tmp_path / 'paper.yaml'}: its image: key names "
                                "'paper_map.png', which does not exist; reading paper.png, the image of "
                                "the YAML's own name (fix the image: key to silence this)"]


def test_two_runs_into_one_folder_at_once_one_wins(tmp_path):
    out = tmp_path / "same"
    cmd = [sys.executable, "-m", "gvgraster", "cover", str(MAPS / "paper_four_holes.png"), "--no-figures",
           "--quiet", "--out", str(out)]  # about a second of work after the check
    runs = [subprocess.Popen(cmd + ["--seed", str(seed)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True) for seed in (1, 2)]
    results = [(p.wait(timeout=120), p.stdout.read(), p.stderr.read()) for p in runs]
    for p in runs:
        p.stdout.close()
        p.stderr.close()
    codes = sorted(code for code, _, _ in results)
    assert codes == [0, 2], results
    loser = next(err for code, _, err in results if code == 2).strip().splitlines()
    assert len(loser) == 1 and loser[0].startswith("gvgraster: error: ") and "already holds a result" in loser[0]
    winner = next(i for i, (code, _, _) in enumerate(results) if code == 0)
    run = json.loads((out / "run.json").read_text())
    assert run["seed"] == (1, 2)[winner]  # the winner's whole result
    assert sorted(p.name for p in tmp_path.iterdir()) == ["same"]  # no partial folder left


def test_config_settings_of_the_map_reader_are_honoured(tmp_path, capsys):
    config = tmp_path / "c.toml"
    config.write_text("max_pixels = 10\n")
    out = tmp_path / "o"
    assert main(["cover", str(MAPS / "t_junction.png"), "--config", str(config), "--out", str(out), "--quiet"]) == 2
    assert "more than max_pixels=10" in capsys.readouterr().err and not out.exists()
    # a flag still beats the config
    assert main(["cover", str(MAPS / "t_junction.png"), "--config", str(config), "--max-pixels", "1000000",
                 "--robots", "4", "--steps", "5", "--no-figures", "--out", str(out), "--quiet"]) == 0
    assert json.loads((out / "run.json").read_text())["map"]["width"] > 0


def test_config_unknown_free_reads_unknown_pixels_as_free(tmp_path):
    img = np.full((60, 80), 255, np.uint8)
    img[:, 40:] = 205  # unknown (between the thresholds)
    img[20:30, 10:20] = 0
    cv2.imwrite(str(tmp_path / "u.pgm"), img)
    (tmp_path / "c.toml").write_text('unknown = "free"\n')
    for name, extra in (("flag", ["--unknown", "free"]), ("config", ["--config", str(tmp_path / "c.toml")])):
        assert main(["cover", str(tmp_path / "u.pgm"), "--out", str(tmp_path / f"c-{name}"), "--quiet",
                     "--no-figures", "--robots", "3", "--steps", "5"] + extra) == 0
    a, b = (cv2.imread(str(tmp_path / f"c-{n}" / "free.png"), cv2.IMREAD_UNCHANGED) for n in ("flag", "config"))
    assert (a > 0).mean() > 0.9 and (a == b).all()


def test_balance_refuses_a_negative_seed(tmp_path, capsys):
    graph = tmp_path / "g.json"
    graph.write_text(json.dumps({"cells": [{"id": 1, "mass": 1, "initial": 2}, {"id": 2, "mass": 3, "initial": 1}],
                                 "adjacency": [[1, 2]]}))
    assert main(["balance", str(graph), "--robots", "3", "--seed", "-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--seed" in err[0] and ">= 0" in err[0]


def test_the_second_of_two_overlapping_writers_fails_and_leaves_nothing(tmp_path):
    from gvgraster.exceptions import OutputError
    from gvgraster.io.output import atomic_output_dir

    out = tmp_path / "o"
    first, second = atomic_output_dir(out), atomic_output_dir(out)  # both pass the check
    a, b = first.__enter__(), second.__enter__()
    (a / "run.json").write_text("first")
    (b / "run.json").write_text("second")
    first.__exit__(None, None, None)
    with pytest.raises(OutputError, match="already holds a result"):
        second.__exit__(None, None, None)
    assert (out / "run.json").read_text() == "first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]
