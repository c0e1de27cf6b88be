"""Regression against the pixel-exact goldens of tools/regen_goldens.py.

A failure names the first differing pixel or JSON field. If the change of
output is intended, run ``python tools/regen_goldens.py`` and review the diff.
"""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from gvgraster.gvg.extract import gvg_to_dict
from gvgraster.io.occupancy import read_map
from gvgraster.pipeline import build_map_gvg
from references import MAPS

GOLDEN = Path(__file__).parent / "golden"
NAMES = sorted(p.stem for p in MAPS.glob("*.png"))


def first_pixel_difference(got, want):
    if got.shape != want.shape:
        return f"shape {got.shape} != golden {want.shape}"
    diff = np.argwhere(got != want)
    if diff.size == 0:
        return None
    r, c = diff[0]
    return f"{len(diff)} pixels differ; first at (row {r}, col {c}): {got[r, c]} != golden {want[r, c]}"


def first_field_difference(got, want, where="$"):
    if isinstance(want, dict):
        if not isinstance(got, dict) or got.keys() != want.keys():
            return f"{where}: keys {sorted(got) if isinstance(got, dict) else type(got)} != {sorted(want)}"
        for k in want:
            d = first_field_difference(got[k], want[k], f"{where}.{k}")
            if d:
                return d
        return None
    if isinstance(want, list):
        if not isinstance(got, list) or len(got) != len(want):
            return f"{where}: length {len(got) if isinstance(got, list) else type(got)} != {len(want)}"
        for i, (g, w) in enumerate(zip(got, want)):
            d = first_field_difference(g, w, f"{where}[{i}]")
            if d:
                return d
        return None
    if isinstance(want, float) and isinstance(got, (int, float)):
        return None if abs(got - want) <= 1e-9 * max(1.0, abs(want)) else f"{where}: {got!r} != {want!r}"
    return None if got == want and type(got) is type(want) else f"{where}: {got!r} != {want!r}"


@pytest.fixture(scope="module", params=NAMES)
def case(request):
    name = request.param
    result = build_map_gvg(read_map(MAPS / f"{name}.png"), connected=False)  # as `gvgraster gvg`
    return name, result


def read16(path):
    return cv2.imread(str(path), cv2.IMREAD_UNCHANGED)


def test_goldens_exist_for_every_bundled_map():
    maps = sorted(p.name for p in GOLDEN.iterdir() if p.is_dir() and p.name != "cover_paper")
    assert NAMES and maps == NAMES


def test_gvg_pixels_match_golden(case):
    name, result = case
    diff = first_pixel_difference(result.gvg.edge_labels.astype(np.uint16), read16(GOLDEN / name / "gvg_edges.png"))
    assert diff is None, f"{name} gvg_edges.png: {diff}"


def test_cells_match_golden(case):
    name, result = case
    diff = first_pixel_difference(result.cells.astype(np.uint16), read16(GOLDEN / name / "cells.png"))
    assert diff is None, f"{name} cells.png: {diff}"


def test_gvg_json_matches_golden(case):
    name, result = case
    got = json.loads(json.dumps(gvg_to_dict(result.gvg)))
    want = json.loads((GOLDEN / name / "gvg.json").read_text())
    diff = first_field_difference(got, want)
    assert diff is None, f"{name} gvg.json: {diff}"


def test_difference_reports_name_the_first_pixel_and_field():
    a = np.zeros((3, 4), np.uint16)
    b = a.copy()
    b[2, 1] = 7
    assert "first at (row 2, col 1): 0 != golden 7" in first_pixel_difference(a, b)
    assert first_field_difference({"e": [{"x": 1.0}]}, {"e": [{"x": 2.0}]}) == "$.e[0].x: 1.0 != 2.0"
