"""Benchmark `gvgraster compare` and one evaluation of J, in one run.

    python tools/bench_compare.py            # 1000 x 1000, 100 obstacles, 20 robots
    python tools/bench_compare.py --size 2000 --obstacles 400

Prints:
* the wall time of whole `gvgraster compare MAP --no-figures` processes with the
  issue's five methods (target: under 60 s at 1000 x 1000) and with every method,
  and the seconds of each method from compare.json;
* one evaluation of J (`gvgraster.coverage.geodesic.coverage_cost`: grid built once, then
  one multi-source Dijkstra pass) in seconds per million covered pixels, the
  median of 5 (target: at most 1 s).
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench import bench_map  # noqa: E402
from realmaps import ROOT  # noqa: E402

sys.path.insert(0, str(ROOT))  # this checkout's gvgraster, in this process as in the processes it runs

FIVE = "gvg-paper,gvg-ideal,gvg-voronoi,lloyd,geodesic-lloyd"


def run_compare(png, out, methods, robots):
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "gvgraster", "compare", str(png), "--out", str(out), "--quiet",
                    "--no-figures", "--robots", str(robots), "--methods", methods], check=True,
                   stdout=subprocess.DEVNULL, cwd=ROOT)
    return time.perf_counter() - t, json.loads((out / "compare.json").read_text())


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=1000)
    parser.add_argument("--obstacles", type=int, default=100)
    parser.add_argument("--robots", type=int, default=20)
    args = parser.parse_args(argv)

    from gvgraster.coverage.geodesic import coverage_cost
    from gvgraster.io.occupancy import read_map
    from gvgraster.pipeline import prepare

    with tempfile.TemporaryDirectory(prefix="bench-compare-") as tmp:
        tmp = Path(tmp)
        png = tmp / "map.png"
        cv2.imwrite(str(png), bench_map(args.size, args.obstacles))
        for label, methods in (("five methods", FIVE), ("every method", None)):
            listed = methods or "gvg-paper,gvg-ideal,gvg-voronoi,gvg-polish,lloyd,geodesic-lloyd"
            wall, data = run_compare(png, tmp / label.replace(" ", "_"), listed, args.robots)
            print(f"compare, {label}: {wall:.1f} s wall (target < 60 s at 1000 x 1000)")
            base = next(m for m in data["methods"] if m["name"] == "geodesic-lloyd")["J_final"]
            for m in data["methods"]:
                print(f"  {m['name']:15s} {m['seconds']:6.1f} s  {m['steps']:4d} steps  "
                      f"J / geodesic-lloyd {m['J_final'] / base:.3f}")

        scene = prepare(read_map(png), {"robots": args.robots, "seed": 0})
        grid, phi = scene.grid, scene.phi_nodes
        times = []
        for _ in range(5):
            t = time.perf_counter()
            coverage_cost(grid, phi, scene.xy0)
            times.append(time.perf_counter() - t)
        per = np.median(times) / (grid.n / 1e6)
        print(f"J: {np.median(times):.3f} s for {grid.n} covered pixels = {per:.3f} s per million "
              f"(target <= 1)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
