"""Large maps and every public map: run with ``python -m pytest -m slow``."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from gvgraster.cells import gvg_cells
from gvgraster.cli import main
from gvgraster.gvg import extract_gvg, free_components
from references import PUBLIC

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))

pytestmark = pytest.mark.slow


def public_maps():
    if not PUBLIC.is_dir():
        return []
    yamls = sorted(PUBLIC.rglob("*.yaml"))
    named = set()
    for y in yamls:
        for line in y.read_text().splitlines():
            if line.strip().startswith("image:"):
                named.add((y.parent / line.split(":", 1)[1].strip()).resolve())
    images = [p for p in sorted(PUBLIC.rglob("*")) if p.suffix in (".png", ".pgm") and p.resolve() not in named]
    return yamls + sorted(PUBLIC.rglob("*.map")) + images


@pytest.mark.skipif(not PUBLIC.is_dir(), reason=f"{PUBLIC} is absent")
@pytest.mark.parametrize("path", public_maps(), ids=lambda p: str(p.relative_to(PUBLIC)))
def test_cover_with_defaults_on_every_public_map(path, tmp_path, capsys):
    out = tmp_path / "o"
    code = main(["cover", str(path), "--out", str(out), "--no-figures", "--quiet"])
    if path.name == "empty_room.yaml":  # names empty.pgm, which is not there
        assert code == 2 and "empty.pgm" in capsys.readouterr().err
        return
    assert code == 0
    alloc = json.loads((out / "allocation.json").read_text())
    finals = [c["final"] for c in alloc["cells"]]
    assert sum(finals) == 20 and min(finals) >= 1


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
