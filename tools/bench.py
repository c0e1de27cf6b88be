"""Benchmark gvgraster as a user runs it: whole processes, in one run.

    python tools/bench.py                      # gvg at 4096 x 4096, about 400 obstacles
    python tools/bench.py --sizes 1024,2048,4096,8192 --skip-naive   # the linear-cost table
    python tools/bench.py --cover ../shared/maps-public/nav2/100by100_20.yaml   # cover against one EDT
    python tools/bench.py --sizes "" --repeat 1 --public    # cover on every public map, worst ratio first
    python tools/bench.py --sizes "" --kernel ../shared/maps-public/nav2/100by100_20.yaml   # one Dijkstra pass
    python tools/bench.py --sizes "" --cover MAP --against OTHER/bin/python   # cover against another version
    python tools/bench.py --sizes 1024,2048,4096 --skip-naive --cover MAP --doc docs/performance.md   # regenerate it
    python tools/bench.py --sizes "" --scale 4096 --repeat 3   # the paper's controller, 1000 robots, a floor plan
    python tools/bench.py --sizes "" --cover MAP --mirrored 8192 --repeat 3   # cover's memory at 8192^2
    python tools/bench.py --sizes "" --compare ../shared/maps-public/nav2/100by100_20.yaml   # compare's time
    python tools/bench.py --sizes "" --sweep ../shared/maps-public/nav2/100by100_20.yaml --against OLD/bin/python

Every figure is the median of ``--repeat`` interleaved runs (this machine's
timings vary by a factor of 1.5 from run to run) of a fresh process,
imports, reading and writing included:

* ``edt``: a process that reads the map's image with OpenCV and runs
  ``scipy.ndimage.distance_transform_edt(free, return_indices=True)``, the
  primitive that no GVG can avoid; ``edt-nohuge`` the same with
  ``NUMPY_MADVISE_HUGEPAGE=0``, as the ``gvgraster`` command runs numpy (see
  the ``gvgraster`` console script, gvgraster/cli.py's ``run``). Every ratio
  is to the faster of the two, so that the setting the command makes for
  itself cannot make the reference look slow;
* ``gvg``: ``gvgraster gvg MAP --no-figures``;
* ``naive``: the naive chain, that EDT + skimage skeletonize of the free
  space + skimage watershed of -clearance seeded by the skeleton;
* ``cover``: ``gvgraster cover MAP --no-figures`` (with ``--cover``, or
  ``--public`` for every public map as tools/realmaps.py finds them, with
  their resolution flags);

and the ratios gvg / edt (target <= 1.5 at 4096^2 with 400 obstacles),
naive / gvg (target >= 4) and cover / edt (target <= 3.5 on nav2's
100by100_20, <= 8 on every public map),
the peak memory of each gvg process (target <= 2.5 GB at 8192^2) and, with
several sizes, the time per pixel against the smallest size's.
``--hugepages`` also times ``gvg`` and ``cover`` with
``NUMPY_MADVISE_HUGEPAGE=1`` (``gvg-huge``, ``cover-huge``): numpy's own
default, which the command turns off. ``--against PYTHON`` also times
``cover`` as another Python runs it (``cover-against``: the venv of another
checkout, such as the last release) and prints cover over it, so that a
change's cost is measured in one interleaved run.

``--scale SIZE`` times the paper's controller at scale: ``gvgraster cover``
with 1000 robots, ``--method paper --law centroid --no-polish --no-merge
--steps 201`` on tools/make_maps.py's floor plan of SIZE x SIZE pixels,
interleaved with the EDT process on it, and prints, besides the whole
process against the EDT (target <= 7), run.json's ``seconds.frames``
(target <= 5 s at 4096) and ``seconds.coverage`` per step (target <= 5 ms),
trajectory.csv's size (target <= 30 MB) and the time its writer takes for
the same rows in this process (target <= 1 s), checked to give the run's
file byte for byte.

``--mirrored SIZE`` times ``gvgraster cover --no-figures`` on the floor
plan of SIZE / 2 mirrored into four closed copies (SIZE x SIZE pixels, one
copy covered), interleaved with the EDT process on it, and prints its peak
memory (target <= 4.5 GB at 8192) and its time per covered pixel against
that of the first ``--cover`` map (target <= 1.2x that on 100by100_20).

``--compare MAP`` times ``gvgraster compare MAP --no-figures`` with its
default methods, interleaved with the EDT process on the map (target <= 15 s
on 100by100_20); with ``--against``, also as that Python runs it, and says
whether the two wrote the same compare.json, ``seconds`` apart.

``--sweep MAP`` times the 8-run sweep ``gvgraster sweep MAP --seed 0:4
--method paper,ideal --law voronoi`` on the local cluster (target: at
least 1.8x faster than the code before its runs shared a map's work), and
with ``--against``, also as that Python runs it, and says whether the two
wrote the same sweep.csv, ``seconds`` apart.

``--kernel MAP`` times, in this process, one multi-source Dijkstra pass over
the map's free pixels from 1, 20 and 200 random sources: scipy's
``dijkstra(min_only=True)`` on the grid's sparse matrix against
gvgraster's kernel on that matrix and on the grid itself (the pass J and
geodesic Lloyd make), checks that the distances are equal and prints the
ratios.

``--doc PATH`` then writes what was printed, with the command line, the
date, the cores and the Python and numpy versions, into the markdown file
PATH between the lines ``<!-- bench:start -->`` and ``<!-- bench:end -->``
(appended with them if it has none, created if absent), leaving the rest of
the file as it was.
"""

import argparse
import csv
import json
import os
import platform
import resource
import shlex
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from functools import partial
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_maps import floor_plan  # noqa: E402
from realmaps import DEFAULT_MAPS, ROOT, find_maps  # noqa: E402

# The reference processes: read the map's image with OpenCV (a ROS YAML's
# image: key names it; a MovingAI .map is text, '.', 'G' and 'S' free) and
# threshold it, then the primitive.
_READ = """
import sys
from pathlib import Path
import cv2, numpy as np, yaml
from scipy import ndimage as ndi
p = Path(sys.argv[1])
if p.suffix == '.map':
    rows = p.read_text().split('map', 1)[1].split()
    free = np.isin(np.frombuffer(''.join(rows).encode(), np.uint8).reshape(len(rows), -1), list(b'.GS'))
else:
    if p.suffix == '.yaml':  # the image it names, or one of its own name (as gvgraster reads it)
        named = p.parent / yaml.safe_load(p.read_text())['image']
        p = named if named.exists() else p.with_suffix(named.suffix)
    free = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) > 127
"""
EDT = _READ + "ndi.distance_transform_edt(free, return_indices=True)\n"
NAIVE = (_READ + "from skimage.morphology import skeletonize; from skimage.segmentation import watershed\n"
         "d = ndi.distance_transform_edt(free, return_indices=True)[0]\n"
         "m = ndi.label(skeletonize(free), structure=np.ones((3, 3)))[0]\nwatershed(-d, markers=m, mask=free)\n")

START, END = "<!-- bench:start -->", "<!-- bench:end -->"
PRINTED = []  # every line say() printed, for --doc


def say(line):
    """Print ``line`` and keep it for --doc."""
    print(line)
    PRINTED.append(line)


def shown(path):
    """``path`` as the command is run, from the repository (``docs/...``, ``../shared/...``) if it lies under the
    repository's parent folder, else ``.../`` and its name: never a path of this machine."""
    full = Path(os.path.abspath(path))
    full = full.parent.resolve() / full.name  # the folders' links resolved, not a python's own link
    if full.is_relative_to(ROOT.parent):
        return Path(os.path.relpath(full, ROOT)).as_posix()
    return f".../{full.name}"


def marked(path, text):
    """The indices of the marker lines among ``text``'s lines, or None if it has none."""
    lines = [line.strip() for line in text.splitlines()]
    starts = [i for i, line in enumerate(lines) if line == START]
    ends = [i for i, line in enumerate(lines) if line == END]
    if not starts and not ends:
        return None
    if len(starts) != 1 or len(ends) != 1 or ends[0] < starts[0]:
        raise SystemExit(f"{path}: expected one {START} line, then one {END} line")
    return starts[0], ends[0]


def write_doc(path, command, printed):
    """Write ``printed`` between the markers of the markdown file ``path``, atomically."""
    block = [START,
             f"Measured with `{command}` on {datetime.now(timezone.utc):%Y-%m-%d} (UTC), {os.cpu_count()} cores, "
             f"Python {platform.python_version()}, numpy {np.__version__}:",
             "", "```text", *printed, "```", END]
    block = "".join(line + "\n" for line in block)
    text = path.read_text() if path.exists() else "# Performance\n"
    where = marked(path, text)
    if where is None:
        text += ("\n" if text.endswith("\n") else "\n\n") + block
    else:
        lines = text.splitlines(keepends=True)
        text = "".join(lines[:where[0]]) + block + "".join(lines[where[1] + 1:])
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "x") as f:
            f.write(text)
        if path.exists():
            os.chmod(tmp, path.stat().st_mode & 0o7777)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def command_line(argv, args):
    """``python tools/bench.py`` and ``argv``, its paths as shown()."""
    named = [*args.cover, args.public, args.kernel, args.compare, args.sweep, args.doc]
    paths = {Path(p) for p in named if p is not None}
    if args.against and "/" in args.against:  # a python on the PATH stays as it was named
        paths.add(Path(args.against))
    words = []
    for word in argv:
        option, eq, value = word.partition("=") if word.startswith("-") else ("", "", word)
        words.append(option + eq + shown(value) if value and Path(value) in paths else word)
    return shlex.join(["python", "tools/bench.py", *words])


def bench_map(size, obstacles, seed=0):
    """A square map with random discs and boxes (white free, black blocked)."""
    rng = np.random.default_rng(seed)
    img = np.full((size, size), 255, np.uint8)
    scale = size / 4096
    for _ in range(obstacles):
        r, c = rng.integers(0, size, 2)
        radius = int(rng.integers(10, 60) * scale) + 2
        if rng.random() < 0.5:
            cv2.circle(img, (int(c), int(r)), radius, 0, -1)
        else:
            cv2.rectangle(img, (int(c) - radius, int(r) - radius // 2),
                          (int(c) + radius, int(r) + radius // 2), 0, -1)
    return img


def run(cmd):
    """Seconds and peak memory (MB) of one process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t = time.perf_counter()
    proc = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    seconds = time.perf_counter() - t
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, cmd))} failed: {proc.stderr.strip()}")
    # ru_maxrss of children is the largest so far: a process smaller than an earlier one reports that one's
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return seconds, (peak if peak > before else float("nan")) / 1024


def medians(commands, repeat, tmp):
    """{name: (median seconds, [seconds], peak MB)} of interleaved runs."""
    times = {name: [] for name in commands}
    peaks = {name: 0.0 for name in commands}
    for k in range(repeat):
        for name, make in commands.items():
            seconds, peak = run(make(tmp / f"{name}-{k}"))
            times[name].append(seconds)
            peaks[name] = max(peaks[name], peak) if peak == peak else peaks[name]
    return {name: (float(np.median(t)), t, peaks[name]) for name, t in times.items()}


def gvgraster(*args):
    return [sys.executable, "-m", "gvgraster", *map(str, args), "--quiet"]


def huge_pages(value, command):
    """``command`` with numpy's NUMPY_MADVISE_HUGEPAGE set to ``value``."""
    return ["env", f"NUMPY_MADVISE_HUGEPAGE={value}", *command]


def references(path):
    """The EDT processes of ``path``, as numpy runs by default and without huge pages."""
    edt = [sys.executable, "-c", EDT, str(path)]
    return {"edt": lambda out: edt, "edt-nohuge": lambda out: huge_pages(0, edt)}


def reference(results):
    """The faster EDT process's median seconds."""
    return min(results["edt"][0], results["edt-nohuge"][0])


def show(results):
    for name, (median, all_times, peak) in results.items():
        mem = f", peak {peak:.0f} MB" if peak else ""
        say(f"  {name:10s} {median:7.2f} s  ({', '.join(f'{t:.2f}' for t in all_times)}{mem})")


def bench_gvg(path, repeat, naive, hugepages, tmp):
    def gvg_process(out):
        return gvgraster("gvg", path, "--out", out, "--no-figures")

    commands = {**references(path), "gvg": gvg_process}
    if hugepages:
        commands["gvg-huge"] = lambda out: huge_pages(1, gvg_process(out))
    if naive:
        commands["naive"] = lambda out: [sys.executable, "-c", NAIVE, str(path)]
    results = medians(commands, repeat, tmp)
    show(results)
    edt, gvg = reference(results), results["gvg"][0]
    say(f"  ratio gvg / edt   = {gvg / edt:5.2f}  (target <= 1.5 at 4096 with 400 obstacles)")
    if naive:
        say(f"  ratio naive / gvg = {results['naive'][0] / gvg:5.2f}  (target >= 4)")
    return results


def run_by(python, args):
    """The command line of ``args`` (``-m gvgraster ...``) as this Python
    runs it, or as another ``python`` does, from a neutral folder (so that
    this checkout's gvgraster/ does not shadow its own)."""
    return [sys.executable, *args] if python is None else ["env", "-C", tempfile.gettempdir(), python, *args]


def cover_process(path, extra, out, python=None, command="cover"):
    """``gvgraster cover`` (or another ``command``), as :func:`run_by` runs it."""
    return run_by(python, ["-m", "gvgraster", command, str(Path(path).resolve()), "--out", str(out), "--no-figures",
                           "--quiet", *map(str, extra)])


def against_run(name, path, repeat, tmp, process, against, table):
    """``process(out, python=None)`` interleaved with the EDT process on
    ``path``, and with ``against``, as that Python runs it (``name``-against):
    the results, and whether the two wrote the same ``table(folder)``."""
    commands = {**references(path), name: process}
    if against:
        commands[f"{name}-against"] = partial(process, python=against)
    results = medians(commands, repeat, tmp)
    show(results)
    last = {key: sorted(tmp.glob(f"{key}-[0-9]*"))[-1] for key in (name, f"{name}-against") if key in commands}
    same = against and table(last[name]) == table(last[f"{name}-against"])
    return results, "the same table" if same else "OTHER TABLES"


def bench_compare(path, repeat, tmp, against=None):
    """``gvgraster compare`` with its default methods (see --compare), and
    with ``against``, as that Python's gvgraster runs it: whether the two
    give the same compare.json, ``seconds`` apart."""
    def table(folder):
        methods = json.loads((folder / "compare.json").read_text())["methods"]
        return [{key: value for key, value in row.items() if key != "seconds"} for row in methods]

    say(f"compare {shown(path)}:")
    results, same = against_run("compare", path, repeat, tmp, partial(cover_process, path, [], command="compare"),
                                against, table)
    say(f"  compare: {results['compare'][0]:.2f} s (target <= 15 on 100by100_20), "
        f"ratio to edt = {results['compare'][0] / reference(results):5.2f}")
    if against:
        say(f"  ratio compare / compare-against = {results['compare'][0] / results['compare-against'][0]:5.2f} "
            f"({same}, seconds apart)")


SWEEP = ["--seed", "0:4", "--method", "paper,ideal", "--law", "voronoi"]


def sweep_process(path, out, python=None):
    """The 8-run sweep of ``path`` (see --sweep), as :func:`run_by` runs it."""
    return run_by(python, ["-m", "gvgraster", "sweep", str(Path(path).resolve()), "--out", str(out), "--quiet", *SWEEP])


def bench_sweep(path, repeat, tmp, against=None):
    """The 8-run sweep (see --sweep), and with ``against``, as that Python's
    gvgraster runs it: whether the two give the same sweep.csv, ``seconds`` apart."""
    def table(folder):
        with open(folder / "sweep.csv", newline="") as handle:
            return [{key: value for key, value in row.items() if key != "seconds"} for row in csv.DictReader(handle)]

    say(f"sweep {shown(path)} {' '.join(SWEEP)}:")
    results, same = against_run("sweep", path, repeat, tmp, partial(sweep_process, path), against, table)
    say(f"  sweep: {results['sweep'][0]:.2f} s, ratio to edt = {results['sweep'][0] / reference(results):5.2f}")
    if against:
        say(f"  ratio sweep-against / sweep = {results['sweep-against'][0] / results['sweep'][0]:5.2f} "
            f"(target >= 1.8 against the code before the shared map work; {same}, seconds apart)")


def bench_kernel(path, repeat):
    """Seconds of one Dijkstra pass: scipy, gvgraster's kernel on the CSR
    matrix and on the grid, from 1, 20 and 200 sources."""
    from scipy.sparse.csgraph import dijkstra

    sys.path.insert(0, str(ROOT))  # this checkout's gvgraster, as the processes run it
    from gvgraster.coverage.geodesic import Grid, nearest_sources
    from gvgraster.io.occupancy import read_map

    occ = read_map(path)
    grid = Grid.from_mask(occ.free, resolution=occ.resolution)
    graph = grid.graph
    rng = np.random.default_rng(0)
    say(f"one Dijkstra pass over the {grid.n} free pixels of {shown(path)}, medians of {repeat}:")
    for k in (1, 20, 200):
        sources = rng.choice(grid.n, k, replace=False)
        passes = {"scipy": lambda: dijkstra(graph, directed=True, indices=sources, min_only=True),
                  "csr": lambda: nearest_sources(graph, sources)[0],
                  "grid": lambda: grid.nearest(sources)[0]}
        seconds, dists = {}, {}
        for name, one in passes.items():
            times = []
            for _ in range(repeat):
                t = time.perf_counter()
                dists[name] = one()
                times.append(time.perf_counter() - t)
            seconds[name] = float(np.median(times))
        same = all(np.array_equal(dists["scipy"], d) for d in dists.values())
        say(f"  {k:3d} sources: scipy {seconds['scipy']:.3f} s, kernel on the CSR {seconds['csr']:.3f} s "
            f"({seconds['scipy'] / seconds['csr']:.2f}x), on the grid {seconds['grid']:.3f} s "
            f"({seconds['scipy'] / seconds['grid']:.2f}x); equal distances: {same}")


SCALE = ["--robots", 1000, "--seed", 3, "--method", "paper", "--law", "centroid", "--no-polish", "--no-merge",
         "--steps", 201]


def trajectory_writer_seconds(folder):
    """Seconds that gvgraster's writer takes for the rows of
    ``folder``/trajectory.csv, in this process; and whether it wrote the
    same bytes."""
    import pyarrow.csv

    sys.path.insert(0, str(ROOT))  # this checkout's gvgraster, as the processes run it
    from gvgraster.io.output import write_csv

    path = folder / "trajectory.csv"
    table = pyarrow.csv.read_csv(path, convert_options=pyarrow.csv.ConvertOptions(
        column_types={"t": "string", "x": "string", "y": "string"}))  # the written digits, as written
    cols = {name: table[name].to_numpy() for name in table.column_names}
    words, phase = np.unique(cols["phase"].astype(str), return_inverse=True)
    columns = [cols["step"], cols["t"].astype(float), phase, cols["robot"], cols["x"].astype(float),
               cols["y"].astype(float), cols["cell"]]
    again = folder.parent / f"{folder.name}-trajectory.csv"
    t = time.perf_counter()
    write_csv(again, "step,t,phase,robot,x,y,cell", columns, "dfwdffd", list(words))
    seconds = time.perf_counter() - t
    same = again.read_bytes() == path.read_bytes()
    again.unlink()
    return seconds, same


def bench_scale(size, repeat, tmp, against=None):
    """The paper's controller with 1000 robots on a floor plan (see --scale),
    and with ``against``, as that Python's gvgraster runs it."""
    path = tmp / f"floor{size}.png"
    cv2.imwrite(str(path), floor_plan(size))
    say(f"cover on the {size} x {size} floor plan, {' '.join(map(str, SCALE))}:")
    commands = {**references(path), "cover": partial(cover_process, path, SCALE)}
    if against:
        commands["cover-against"] = partial(cover_process, path, SCALE, python=against)
    results = medians(commands, repeat, tmp)
    show(results)
    for name in ("cover", "cover-against") if against else ("cover",):
        runs = sorted(tmp.glob(f"{name}-[0-9]*"))
        seconds = [json.loads((out / "run.json").read_text())["seconds"] for out in runs]
        frames = float(np.median([s["frames"] for s in seconds]))
        step = float(np.median([s["coverage"] for s in seconds])) / 201
        megabytes = (runs[-1] / "trajectory.csv").stat().st_size / 1e6
        say(f"  {name}: ratio to edt = {results[name][0] / reference(results):5.2f}  (target <= 7)")
        say(f"  {name}: frames {frames:.2f} s (target <= 5), a coverage step {1e3 * step:.2f} ms (target <= 5), "
            f"motion {np.median([s['motion'] for s in seconds]):.2f} s, trajectory.csv {megabytes:.1f} MB "
            "(target <= 30)")
    writer, same = trajectory_writer_seconds(sorted(tmp.glob("cover-[0-9]*"))[-1])
    say(f"  trajectory.csv written in {writer:.2f} s (target <= 1; {'the same bytes' if same else 'OTHER BYTES'})")
    if against:
        say(f"  ratio cover / cover-against = {results['cover'][0] / results['cover-against'][0]:5.2f}")


def mirrored_floor_plan(size):
    """tools/make_maps.py's floor plan of ``size`` / 2 and its three mirror
    images, side by side: four closed copies."""
    quarter = floor_plan(size // 2)
    return np.block([[quarter, quarter[:, ::-1]], [quarter[::-1], quarter[::-1, ::-1]]])


def seconds_per_covered_pixel(results, tmp, name="cover"):
    """The median seconds of ``name`` over the pixels its last run covered
    (cells.png > 0)."""
    last = sorted(tmp.glob(f"{name}-[0-9]*"))[-1]
    covered = np.count_nonzero(cv2.imread(str(last / "cells.png"), cv2.IMREAD_UNCHANGED))
    return results[name][0] / covered, covered


def bench_mirrored(size, repeat, tmp, per_pixel_of=None):
    """cover on the mirrored floor plan (see --mirrored); its time per
    covered pixel against ``per_pixel_of`` (seconds, map) if given."""
    path = tmp / f"mirrored{size}.png"
    cv2.imwrite(str(path), mirrored_floor_plan(size))
    say(f"cover on the {size // 2} x {size // 2} floor plan mirrored into {size} x {size}:")
    results = medians({**references(path), "cover": partial(cover_process, path, [])}, repeat, tmp)
    show(results)
    per_pixel, covered = seconds_per_covered_pixel(results, tmp)
    say(f"  cover: peak {results['cover'][2] / 1024:.2f} GB (target <= 4.5 GB at 8192), "
        f"ratio to edt = {results['cover'][0] / reference(results):5.2f}")
    line = f"  cover: {1e9 * per_pixel:.0f} ns per covered pixel ({covered} covered)"
    if per_pixel_of is not None:
        line += f", {per_pixel / per_pixel_of[0]:.2f}x that on {shown(per_pixel_of[1])} (target <= 1.2)"
    say(line)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="4096", help="comma-separated map sizes (default 4096)")
    parser.add_argument("--obstacles", type=int, default=400, help="obstacles at 4096^2, scaled by area")
    parser.add_argument("--skip-naive", action="store_true", help="skip the slow naive chain")
    parser.add_argument("--repeat", type=int, default=5, help="interleaved repetitions (default 5)")
    parser.add_argument("--cover", nargs="*", default=[], metavar="MAP", help="also time cover on these maps")
    parser.add_argument("--public", nargs="?", const=DEFAULT_MAPS, type=Path, metavar="DIR",
                        help=f"also time cover on every public map (default folder {DEFAULT_MAPS})")
    parser.add_argument("--kernel", type=Path, metavar="MAP", help="time one Dijkstra pass on this map")
    parser.add_argument("--scale", type=int, metavar="SIZE",
                        help="time the paper's controller with 1000 robots on a SIZE x SIZE floor plan")
    parser.add_argument("--mirrored", type=int, metavar="SIZE",
                        help="time cover on the SIZE / 2 floor plan mirrored into SIZE x SIZE: its peak memory and "
                        "its time per covered pixel against the first --cover map's")
    parser.add_argument("--compare", type=Path, metavar="MAP",
                        help="time compare on this map with its default methods (and --against)")
    parser.add_argument("--sweep", type=Path, metavar="MAP",
                        help="time the 8-run sweep of this map (and --against)")
    parser.add_argument("--hugepages", action="store_true",
                        help="also time gvg and cover with numpy's huge pages (its default, off in the command)")
    parser.add_argument("--against", metavar="PYTHON",
                        help="also time cover (and --scale, --compare, --sweep) with this Python's gvgraster (another "
                        "checkout's venv)")
    parser.add_argument("--doc", type=Path, metavar="PATH",
                        help=f"then write the printed tables, the command, date, cores and versions into the "
                        f"markdown file PATH between its {START} and {END} lines (e.g. docs/performance.md)")
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    if args.doc:  # fail now, not after the benchmark
        if not args.doc.parent.is_dir():
            parser.error(f"--doc: no folder {args.doc.parent}")
        if args.doc.exists():
            marked(args.doc, args.doc.read_text())
    if args.kernel:
        bench_kernel(args.kernel, args.repeat)
    covers = [(Path(path), []) for path in args.cover] + (find_maps(args.public) if args.public else [])

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        per_pixel = {}
        for size in (int(s) for s in args.sizes.split(",") if s.strip()):
            path = tmp / f"bench{size}.png"
            obstacles = max(1, round(args.obstacles * (size / 4096) ** 2))
            cv2.imwrite(str(path), bench_map(size, obstacles))
            say(f"map {size} x {size}, {obstacles} obstacles:")
            (tmp / f"size{size}").mkdir()
            results = bench_gvg(path, args.repeat, not args.skip_naive, args.hugepages, tmp / f"size{size}")
            per_pixel[size] = results["gvg"][0] / size ** 2
        if len(per_pixel) > 1:
            first = min(per_pixel)
            say("size   gvg seconds per Mpx   / at the smallest size")
            for size, t in per_pixel.items():
                say(f"{size:5d}  {t * 1e6:8.3f}              {t / per_pixel[first]:5.2f}")
        if args.scale:
            (tmp / "scale").mkdir()
            bench_scale(args.scale, args.repeat, tmp / "scale", args.against)
        ratios, per_pixel_of = {}, None
        for i, (path, extra) in enumerate(covers):
            say(f"cover {shown(path)} {' '.join(extra)}:")
            (tmp / f"cover{i}").mkdir()
            commands = {**references(path), "cover": partial(cover_process, path, extra)}
            if args.hugepages:
                commands["cover-huge"] = lambda out: huge_pages(1, cover_process(path, extra, out))
            if args.against:
                commands["cover-against"] = partial(cover_process, path, extra, python=args.against)
            results = medians(commands, args.repeat, tmp / f"cover{i}")
            show(results)
            ratios[path] = results["cover"][0] / reference(results), results["cover"][0]
            if per_pixel_of is None:
                per_pixel_of = seconds_per_covered_pixel(results, tmp / f"cover{i}")[0], path
            say(f"  ratio cover / edt = {ratios[path][0]:5.2f}  "
                "(target <= 3.5 on 100by100_20, <= 8 on every public map)")
            if args.against:
                say(f"  ratio cover / cover-against = {results['cover'][0] / results['cover-against'][0]:5.2f}")
        if len(ratios) > 1:
            say(f"cover / edt over {len(ratios)} maps, worst first: median "
                f"{np.median([r for r, _ in ratios.values()]):.2f}, "
                f"{sum(r > 8 for r, _ in ratios.values())} above 8")
            for path, (ratio, seconds) in sorted(ratios.items(), key=lambda item: -item[1][0]):
                say(f"  {ratio:6.2f}  {seconds:7.2f} s  {shown(path)}")
        if args.compare:
            (tmp / "compare").mkdir()
            bench_compare(args.compare, args.repeat, tmp / "compare", args.against)
        if args.sweep:
            (tmp / "sweep").mkdir()
            bench_sweep(args.sweep, args.repeat, tmp / "sweep", args.against)
        if args.mirrored:
            (tmp / "mirrored").mkdir()
            bench_mirrored(args.mirrored, args.repeat, tmp / "mirrored", per_pixel_of)
    if args.doc:
        write_doc(args.doc, command_line(argv, args), PRINTED)
        print(f"wrote {args.doc}")


if __name__ == "__main__":
    main()
