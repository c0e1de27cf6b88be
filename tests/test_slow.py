"""Large maps and every public map: run with ``python -m pytest -m slow``."""

import json
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy import ndimage as ndi

from gvgraster.cli import main
from gvgraster.gvg.cells import gvg_cells
from gvgraster.gvg.extract import extract_gvg, free_components
from references import PUBLIC, first_and_last, geodesic_cost, public_maps, read_trajectory

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))

pytestmark = pytest.mark.slow


@pytest.mark.skipif(not PUBLIC.is_dir(), reason=f"{PUBLIC} is absent")
@pytest.mark.parametrize("path", public_maps(), ids=lambda p: str(p.relative_to(PUBLIC)))
def test_cover_with_defaults_on_every_public_map(path, tmp_path, capsys):
    """Issue 5's acceptance, checked on the files alone."""
    out = tmp_path / "o"
    code = main(["cover", str(path), "--out", str(out), "--no-figures", "--quiet"])
    assert code == 0
    if path.name == "empty_room.yaml":  # names empty.pgm: its own name is read, with a warning
        assert "gvgraster: warning:" in capsys.readouterr().err
    run = json.loads((out / "run.json").read_text())
    free = cv2.imread(str(out / "free.png"), cv2.IMREAD_UNCHANGED) > 0
    cells = cv2.imread(str(out / "cells.png"), cv2.IMREAD_UNCHANGED)
    assert json.loads((out / "gvg.json").read_text())["edges"]
    # the cells label whole 4-connected free components, the largest among
    # them (a removed speck may join a pocket it enclosed to it)
    labels, n = ndi.label(free)
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    labelled = np.bincount(labels[(cells > 0) & free], minlength=n + 1)
    assert ((labelled == 0) | (labelled == sizes))[1:].all()
    assert labelled[1 + np.argmax(sizes[1:])] > 0
    alloc = json.loads((out / "allocation.json").read_text())
    finals = [c["final"] for c in alloc["cells"]]
    assert sum(finals) == 20 and min(finals) >= 1 and len(finals) == cells.max()
    # every trajectory point on a free pixel (DESIGN.md's frame, by hand; the moves: test_drivable.py)
    xy = read_trajectory(out / "trajectory.csv")[4]
    res, (x0, y0) = run["map"]["resolution"], run["map"]["origin"]
    rows = np.floor(free.shape[0] - (xy[:, 1] - y0) / res).astype(int)
    cols = np.floor((xy[:, 0] - x0) / res).astype(int)
    assert free[rows, cols].all()
    # issue 10: cover never makes coverage worse, and its J is the definition's
    assert run["J"]["final"] <= run["J"]["start"]
    covered = cells > 0
    if covered.sum() < 300_000:  # the pure-Python reference takes about 10 s per 1e5 pixels
        final = first_and_last(out / "trajectory.csv")[1]
        want, unreached = geodesic_cost(covered, np.ones(covered.shape), final, res, (x0, y0))
        assert run["J"]["final"] == pytest.approx(want, rel=1e-9)
        assert run["J"]["unreached_pixels"] == unreached


def test_large_random_map_invariants():
    from bench import bench_map

    free, _ = free_components(bench_map(2048, 100) > 127)
    gvg = extract_gvg(free)
    cells = gvg_cells(gvg)
    assert ((cells > 0) == free).all()
    assert not (gvg.edge_labels.astype(bool) & ~free).any()
    on = gvg.edge_labels > 0
    assert (cells[on] == gvg.edge_labels[on]).all()
    assert np.unique(cells[cells > 0]).size == gvg.n_edges
