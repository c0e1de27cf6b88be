"""The settings table: every setting reaches a run the same way by flag, by
config key and by API keyword, and every bad value is one clear error."""

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from gvgraster import settings as table
import gvgraster
from gvgraster.cli import main
from references import MAPS

MAP = MAPS / "t_junction.png"
BASE = {"robots": 8, "steps": 5}  # small runs; 8 robots for its 6 cells, also unmerged
RESULT_FILES = ("trajectory.csv", "allocation.json", "cost.csv", "cells.png", "gvg.json", "route_graph.geojson",
                "gvg.graphml", "paths.geojson")


def _inputs(tmp_path):
    """A density image of the map's size and a start CSV on its free pixels."""
    free = cv2.imread(str(MAP), cv2.IMREAD_GRAYSCALE) > 127
    ramp = np.tile(np.linspace(20, 255, free.shape[1]).astype(np.uint8), (free.shape[0], 1))
    cv2.imwrite(str(tmp_path / "phi.png"), ramp)
    rows, cols = np.nonzero(free)
    pick = np.linspace(len(rows) // 10, len(rows) - len(rows) // 10, 8).astype(int)
    (tmp_path / "start.csv").write_text("x,y\n" + "".join(
        f"{cols[k] + 0.5},{free.shape[0] - rows[k] - 0.5}\n" for k in pick))


#: A value other than the default for every setting of cover.
SAMPLES = {
    "unknown": "free", "max_pixels": 10_000_000, "resolution": 0.5, "origin": (2.0, -3.0), "gvg": "strict",
    "min_obstacle_area": 0.5, "spur_length": 2.0, "robot_radius": 0.3, "component": "all", "robots": 9,
    "density": "x + 1", "density_image": "phi.png", "start": "start.csv", "seed": 3, "merge": False,
    "method": "paper", "rounds": 10, "law": "centroid", "polish": False, "coarse": False, "steps": 3, "gain": 0.2,
    "dt": 0.5, "max_speed": 2.0, "motion": "phases", "out": "elsewhere", "figures": True, "animate": "gif",
    "trajectory": "parquet",
}
PATHS = ("density_image", "start", "out")


def test_every_setting_has_a_sample():
    assert set(SAMPLES) == set(table.names("cover"))


@pytest.mark.parametrize("setting", table.SETTINGS, ids=lambda s: s.name)
def test_the_table_is_whole(setting):
    assert setting.help and setting.kind in ("int", "float", "choice", "bool", "text", "path", "pair")
    assert (setting.kind == "choice") == bool(setting.choices)
    assert setting.check(setting.default) == setting.default  # the default is a valid value
    assert setting.group in ("read", "gvg", "run", "output") and set(setting.commands) <= set(table.COMMANDS)


def _flag(name, value):
    flag = "--" + name.replace("_", "-")
    if isinstance(value, bool):
        return [flag if value else "--no-" + flag[2:]]
    if isinstance(value, tuple):
        return [flag] + [str(v) for v in value]
    return [flag, str(value)]


def _toml(name, value):
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, (str, tuple)):
        text = json.dumps(list(value) if isinstance(value, tuple) else value)
    else:
        text = repr(value)
    return f"{name} = {text}\n"


def _result(folder):
    run = json.loads((folder / "run.json").read_text())
    del run["seconds"]
    return run, {name: (folder / name).read_bytes() for name in RESULT_FILES}


def _cli(argv):
    assert main(["cover", str(MAP), "--quiet", "--no-figures"] + [str(a) for a in argv]) == 0


@pytest.mark.parametrize("name", table.names("cover", groups=("read", "gvg", "run")))
def test_flag_config_and_keyword_give_the_same_run(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _inputs(tmp_path)
    value = SAMPLES[name]
    if name in PATHS:
        value = str(tmp_path / value)
    base = sum((_flag(k, v) for k, v in BASE.items() if k != name), [])

    _cli(base + _flag(name, value) + ["--out", tmp_path / "flag"])
    config = tmp_path / "c.toml"
    config.write_text(_toml(name, SAMPLES[name]))  # paths relative to the config's folder
    _cli(base + ["--config", config, "--out", tmp_path / "config"])
    run = gvgraster.cover(str(MAP), **{k: v for k, v in BASE.items() if k != name}, **{name: value})
    gvgraster.write_results(run, tmp_path / "api", figures=False)

    by_flag, files = _result(tmp_path / "flag")
    assert by_flag["settings"][name] == (list(value) if isinstance(value, tuple) else value)
    # run.json lists every setting that changes the result, the map reader's too
    assert sorted(by_flag["settings"]) == sorted(table.names("cover", groups=("read", "gvg", "run")))
    for other in ("config", "api"):
        got, got_files = _result(tmp_path / other)
        assert got == by_flag, other
        assert got_files == files, other


@pytest.mark.parametrize("name, value", [("out", "elsewhere"), ("figures", True), ("animate", "gif")])
def test_output_settings_by_flag_and_config(name, value, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    base = sum((_flag(k, v) for k, v in BASE.items()), [])
    out = [] if name == "out" else ["--out", "here"]
    assert main(["cover", str(MAP), "--quiet"] + base + _flag(name, value) + out) == 0
    (tmp_path / "c.toml").write_text(_toml(name, value if name != "out" else "from-config"))
    assert main(["cover", str(MAP), "--quiet", "--config", "c.toml"] + base
                + ([] if name == "out" else ["--out", "there"])) == 0
    a, b = ((tmp_path / "elsewhere", tmp_path / "from-config") if name == "out"
            else (tmp_path / "here", tmp_path / "there"))
    assert sorted(p.name for p in a.iterdir()) == sorted(p.name for p in b.iterdir())
    assert (a / "fig_coverage.png").exists()
    assert (a / "coverage.gif").exists() == (name == "animate")


#: A bad value of every setting (bools have no bad flag value).
BAD = {
    "unknown": "maybe", "max_pixels": 0, "resolution": -1.0, "origin": (1.0, float("inf")), "gvg": "loose",
    "min_obstacle_area": -1.0, "spur_length": -0.5, "robot_radius": -2.0, "component": "some", "robots": 0,
    "density": "x +", "density_image": "missing.png", "start": "missing.csv", "seed": -1, "merge": "yes",
    "method": "best", "rounds": 0, "law": "fast", "polish": 1, "coarse": "no", "steps": -3, "gain": 0.0,
    "dt": -1.0, "max_speed": 0.0, "motion": "teleport", "out": "", "figures": "no", "animate": "avi",
    "trajectory": "json",
}


def test_every_setting_has_a_bad_sample():
    assert set(BAD) == set(table.names("cover"))


def _one_error(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("gvgraster: error: "), err
    return err[0]


@pytest.mark.parametrize("name", table.names("cover"))
def test_a_bad_value_is_one_line_and_exit_2(name, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    value = BAD[name]
    base = ["cover", str(MAP), "--robots", "8", "--steps", "2", "--no-figures"]
    flag = "--" + name.replace("_", "-")
    out = [] if name == "out" else ["--out", "o"]
    if not isinstance(table.defaults()[name], bool):
        if name == "origin":
            args = [flag, "1", "inf"]
        else:
            args = [flag, str(value)]
        assert main(base + args + out) == 2
        line = _one_error(capsys)
        assert flag in line or name in ("density", "density_image"), line
    text = _toml(name, value) if not (isinstance(value, float) and not np.isfinite(value)) else ""
    if name == "origin":
        text = "origin = [1.0, inf]\n"
    (tmp_path / "c.toml").write_text(text)
    assert main(base + ["--config", "c.toml"] + out) == 2
    _one_error(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml"]  # nothing written
    if table.names("cover", groups=("output",)).count(name) == 0:
        with pytest.raises((ValueError, TypeError, gvgraster.exceptions.GvgrasterError)):
            gvgraster.cover(str(MAP), robots=8, steps=2, **{name: value})


def test_a_misspelt_keyword_is_a_type_error_that_names_it():
    with pytest.raises(TypeError, match=r"unknown setting 'robtos'; did you mean 'robots'\?"):
        gvgraster.cover(str(MAP), robtos=3)
    with pytest.raises(TypeError, match="'figures'"):
        gvgraster.cover(str(MAP), figures=False)  # written by write_results, not cover
    from gvgraster.pipeline import run_cover

    with pytest.raises(TypeError, match="robtos"):
        run_cover(gvgraster.read_map(MAP), {"robtos": 3})


def test_help_shows_every_parameter_of_cover():
    text = subprocess.run([sys.executable, "-c", "import gvgraster; help(gvgraster.cover)"], capture_output=True,
                          text=True, check=True, env={"PAGER": "cat", "TERM": "dumb"}).stdout
    for name in table.names("cover", groups=("read", "gvg", "run")):
        assert f"{name}=" in text and f"{name} :" in text, name


def test_later_layers_win_and_exclusive_settings_clear_each_other():
    merged = table.merge("cover", {"robots": 5, "density": "x"}, {"robots": 7, "density_image": "a.png"})
    assert merged["robots"] == 7 and merged["density"] is None and merged["density_image"] == "a.png"
    assert table.merge("gvg")["gvg"] == "strict" and table.merge("cover")["gvg"] == "auto"
    with pytest.raises(ValueError, match="not both"):
        table.check_all({"density": "x", "density_image": "a.png"})


def test_a_map_already_read_takes_no_reader_setting():
    occupancy = gvgraster.read_map(MAP)
    with pytest.raises(ValueError, match="unknown applies when map is a file"):
        gvgraster.cover(occupancy, unknown="free", robots=8, steps=2)
    assert gvgraster.cover(occupancy, robots=8, steps=2).trajectory().shape[1] == 8
