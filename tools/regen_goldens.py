"""Regenerate the pixel-exact goldens under tests/golden/ from maps/.

Run from the repository root after a deliberate change of output:

    python tools/regen_goldens.py

For every map in maps/*.png it writes tests/golden/<map>/ with
``gvg_edges.png`` (16-bit: the edge id of every GVG pixel), ``cells.png`` and
``gvg.json``, as ``gvgraster gvg`` computes them; and tests/golden/cover_paper/
with ``allocation.json``, ``cost.csv`` and ``final.csv`` (every robot's last
row of trajectory.csv) of the bundled paper scenario. Review the diff before
committing: a golden is only as good as the change that produced it.
"""

import shutil
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "golden"


def main():
    sys.path.insert(0, str(ROOT))
    from gvgraster.gvg.serialise import gvg_to_dict
    from gvgraster.io.occupancy import read_map
    from gvgraster.io.output import write_json, write_png
    from gvgraster.pipeline import build_map_gvg

    for path in sorted((ROOT / "maps").glob("*.png")):
        result = build_map_gvg(read_map(path), connected=False)  # as `gvgraster gvg`
        out = GOLDEN / path.stem
        shutil.rmtree(out, ignore_errors=True)
        out.mkdir(parents=True)
        write_png(out / "gvg_edges.png", result.gvg.edge_labels.astype(np.uint16))
        write_png(out / "cells.png", result.cells.astype(np.uint16))
        write_json(out / "gvg.json", gvg_to_dict(result.gvg))
        print(out.relative_to(ROOT), f"{result.gvg.n_edges} edges")

    # the paper's scenario, seeded: allocation, cost and final positions
    from gvgraster.cli import main as gvgraster

    out = GOLDEN / "cover_paper"
    shutil.rmtree(out, ignore_errors=True)
    tmp = GOLDEN / ".cover_paper.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    code = gvgraster(["cover", str(ROOT / "maps" / "paper_four_holes.png"), "--config",
                      str(ROOT / "maps" / "paper_four_holes.toml"), "--out", str(tmp), "--no-figures",
                      "--quiet"])
    assert code == 0
    out.mkdir()
    for name in ("allocation.json", "cost.csv"):
        shutil.copy(tmp / name, out / name)
    rows = (tmp / "trajectory.csv").read_text().splitlines()
    header = rows[0].split(",")
    robot = header.index("robot")
    last = {}  # every robot's last row (a robot stands still after it)
    for row in rows[1:]:
        fields = row.split(",")
        last[int(fields[robot])] = row
    (out / "final.csv").write_text("\n".join([rows[0]] + [last[k] for k in sorted(last)]) + "\n")
    shutil.rmtree(tmp)
    print(out.relative_to(ROOT))


if __name__ == "__main__":
    main()
