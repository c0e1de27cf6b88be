"""Run `gvgraster compare` on every public map and write docs/compare.md.

    python tools/compare_maps.py [--maps DIR] [--out DOC] [--robots 20] [--jobs 1] [--methods LIST]
    python tools/compare_maps.py --render-only     # the document again from its results.json

The maps are found as tools/realmaps.py finds them (read in place, never
copied). For each map, `gvgraster compare MAP --out TMP/<name> --quiet` runs
in a subprocess with the default settings (uniform density, seed 0); its
compare.json is read back. Then `gvgraster cover MAP` runs twice, with its
default motion (plan, then drive) and with `--motion phases`, and the tests'
independent checker (tests/drivecheck.py, which imports nothing of
gvgraster) reads what each wrote: moves through walls, too near them or too
long, and the distance over its lower bound.

The document reports, per method, J_final relative to that of
`geodesic-lloyd` from the same start: first the distribution over maps
(median, worst, best, how many maps end above their start), then what the
robots drive (the checker's counts and the distance over the bound, worst
maps first), default cover's J against the previous run of this script,
every map worst first for cover's default (`gvg-polish`), and the
fig_compare.png of the worst, the median and the best map. The raw numbers
go to <DOC folder>/<DOC stem>/results.json.
"""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from realmaps import DEFAULT_MAPS, ROOT, find_maps, safe_name, thumbnail  # noqa: E402

sys.path.insert(0, str(ROOT / "tests"))
import drivecheck  # noqa: E402

DEFAULT_DOC = ROOT / "docs" / "compare.md"
BASE = "geodesic-lloyd"
FIGURE_WIDTH = 1000  # px of the figures in the document
DEFAULT = "gvg-polish"  # cover's default: --method ideal --law voronoi --polish
MOTIONS = {"plan": [], "phases": ["--motion", "phases"]}  # cover's motions, checked from their files


def run_one(path, extra, rel, maps_dir, tmp, robots, methods, timeout):
    name = safe_name(rel)
    out = tmp / name
    cmd = [sys.executable, "-m", "gvgraster", "compare", str(path), "--out", str(out), "--quiet",
           "--robots", str(robots), "--methods", methods] + extra
    row = {"map": rel.as_posix(), "name": name}
    t = time.perf_counter()
    try:
        proc = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        row.update(seconds=time.perf_counter() - t, error=f"timed out after {timeout:g} s")
        return row
    row["seconds"] = time.perf_counter() - t
    if proc.returncode != 0:
        lines = [line for line in proc.stderr.splitlines() if line.strip()]
        row["error"] = (lines[-1] if lines else "(no stderr)").replace(str(maps_dir), "maps-public")
        return row
    data = json.loads((out / "compare.json").read_text())
    for m in data["methods"]:
        m.pop("final_positions")
    row["methods"] = {m["name"]: m for m in data["methods"]}
    row["figure"] = str(out / "fig_compare.png")
    row["drives"] = {}
    for motion, flags in MOTIONS.items():
        folder = tmp / f"{name}-{motion}"
        proc = subprocess.run([sys.executable, "-m", "gvgraster", "cover", str(path), "--out", str(folder), "--quiet",
                               "--no-figures", "--robots", str(robots)] + extra + flags,
                              check=False, capture_output=True, text=True, timeout=timeout)
        if proc.returncode != 0:
            row["drives"][motion] = {"error": proc.stderr.strip().splitlines()[-1:]}
            continue
        report = drivecheck.check_folder(folder)
        try:
            drivecheck.assert_drivable(report)
            verdict = "drivable"
        except AssertionError as exc:
            verdict = str(exc)
        run = json.loads((folder / "run.json").read_text())
        row["drives"][motion] = {
            "verdict": verdict, "ratio": report["bound"]["ratio"], "bound": report["bound"]["bound"],
            "distance": report["distance"]["total"], "makespan": run["motion"]["makespan"],
            "J_final": run["J"]["final"],
            **{f"{part}_{key}": report[part][key] for part in ("trajectory", "route_graph")
               for key in ("moves", "through_walls", "too_close")},
            "too_long": report["trajectory"]["too_long"]}
    return row


def ratios(rows, method):
    return [r["methods"][method]["J_final"] / r["methods"][BASE]["J_final"] for r in rows
            if "methods" in r and method in r["methods"]]


def summary_table(rows, methods):
    lines = ["| method | median | worst | best | maps > 1 | maps ending above their start "
             "| through-wall moves (all maps) | seconds per method (median) |",
             "|---|---|---|---|---|---|---|---|"]
    ok = [r for r in rows if "methods" in r]
    for m in methods:
        q = ratios(ok, m)
        if not q:
            continue
        worse = sum(1 for r in ok if r["methods"][m]["J_final"] > r["methods"][m]["J_start"])
        walls = sum(r["methods"][m]["through_walls"] for r in ok)
        secs = statistics.median(r["methods"][m]["seconds"] for r in ok)
        lines.append(f"| `{m}` | {statistics.median(q):.3f} | {max(q):.3f} | {min(q):.3f} | "
                     f"{sum(v > 1 for v in q)} of {len(q)} | {worse} | {walls} | {secs:.1f} |")
    return lines


def drive_tables(rows, methods):
    """What default cover drives (plan) and with --motion phases: the checker's
    counts over all maps, the distance over its lower bound, and every map,
    worst ratio first."""
    ok = [r for r in rows if all("ratio" in r.get("drives", {}).get(m, {}) for m in MOTIONS)]
    lines = ["| cover | maps drivable | moves through walls | too near a wall | too long | route-graph chords "
             "through walls / too near | distance / bound: median | worst |", "|---|---|---|---|---|---|---|---|"]
    for motion in MOTIONS:
        d = [r["drives"][motion] for r in ok]
        q = [x["ratio"] for x in d if x["ratio"] is not None]
        lines.append(f"| `--motion {motion}` | {sum(x['verdict'] == 'drivable' for x in d)} of {len(d)} | "
                     f"{sum(x['trajectory_through_walls'] for x in d)} | {sum(x['trajectory_too_close'] for x in d)} | "
                     f"{sum(x['too_long'] for x in d)} | {sum(x['route_graph_through_walls'] for x in d)} / "
                     f"{sum(x['route_graph_too_close'] for x in d)} | "
                     f"{statistics.median(q):.3f} | {max(q):.3f} |")
    per_map = ["| map | plan: distance / bound | phases: distance / bound | plan: distance, makespan | "
               "phases: distance, makespan | " + " | ".join(f"`{m}` distance" for m in methods) + " |",
               "|---|---|---|---|---|" + "---|" * len(methods)]
    for r in sorted(ok, key=lambda r: -(r["drives"]["plan"]["ratio"] or 0)):
        plan, phases = r["drives"]["plan"], r["drives"]["phases"]
        per_map.append(f"| `{r['map']}` | {plan['ratio']:.4f} | {phases['ratio']:.3f} | "
                       f"{plan['distance']:.4g}, {plan['makespan']:.4g} | {phases['distance']:.4g}, "
                       f"{phases['makespan']:.4g} | "
                       + " | ".join(f"{r['methods'][m]['distance_total']:.4g}" if m in r.get("methods", {}) else "-"
                                    for m in methods) + " |")
    for r in rows:
        if r not in ok:
            per_map.append(f"| `{r['map']}` | not checked: {r.get('error') or r.get('drives')} |")
    return lines, per_map


def rise_lines(rows, previous):
    """Default cover's J_final against the previous run of this script, map by map."""
    rises = {r["map"]: r["methods"][DEFAULT]["J_final"] / previous[r["map"]] - 1 for r in rows
             if "methods" in r and DEFAULT in r["methods"] and r["map"] in previous}
    if not rises:
        return ["No previous run to compare with."]
    top = sorted(rises.items(), key=lambda kv: -kv[1])[:6]
    return [f"Over {len(rises)} maps, default cover's J_final rose by a median of "
            f"{100 * statistics.median(rises.values()):+.2f} % against the previous run (robots now stand on "
            "the C-space only); the largest rises: "
            + ", ".join(f"`{m}` {100 * v:+.2f} %" for m, v in top) + "."]


def map_table(rows, methods):
    head = "| map | " + " | ".join(f"`{m}`" for m in methods) + " | J start | through-wall moves | seconds |"
    lines = [head, "|---|" + "---|" * (len(methods) + 3)]
    ok = [r for r in rows if "methods" in r]
    key = DEFAULT if all(DEFAULT in r["methods"] for r in ok) else methods[0]
    ok.sort(key=lambda r: -r["methods"][key]["J_final"] / r["methods"][BASE]["J_final"])
    for r in ok:
        base = r["methods"][BASE]["J_final"]
        cells = [f"{r['methods'][m]['J_final'] / base:.3f}" if m in r["methods"] else "-" for m in methods]
        start = r["methods"][BASE]["J_start"] / base
        walls = ", ".join(f"{m} {r['methods'][m]['through_walls']}" for m in methods
                          if r["methods"].get(m, {}).get("through_walls")) or "0"
        lines.append(f"| `{r['map']}` | " + " | ".join(cells) + f" | {start:.2f} | {walls} | "
                     f"{r['seconds']:.1f} |")
    for r in rows:
        if "methods" not in r:
            lines.append(f"| `{r['map']}` | not run: {r['error']} |" + " |" * (len(methods) + 2))
    return lines, ok, key


def write_doc(doc, rows, methods, robots, jobs, date, previous):
    figs = doc.parent / doc.stem
    drive_summary, drive_maps = drive_tables(rows, methods)
    lines, ordered, key = map_table(rows, methods)
    picks = []
    if ordered:
        picks = [("worst", ordered[0]), ("median", ordered[len(ordered) // 2]), ("best", ordered[-1])]
    for label, r in picks:
        if "figure" in r:  # not when re-rendering from results.json: the figures are already there
            thumbnail(r["figure"], figs / f"{label}.png", width=FIGURE_WIDTH)
    text = [
        "# Coverage by J: every method next to geodesic Lloyd",
        "",
        "Generated by `python tools/compare_maps.py`; do not edit by hand.",
        "",
        f"Every public map in `maps-public/` (read in place, not part of this repository) was run through "
        f"`gvgraster compare MAP --robots {robots}` with the default settings: uniform density, seed 0, "
        f"the same random start for every method. Numbers are J_final of each method divided by J_final of "
        f"`{BASE}` from the same start (lower is better; below 1 beats it). J is the geodesic coverage cost "
        "r^2 sum phi d^2 over the covered pixels (README). `gvg-polish` is `cover`'s default. On maps of "
        "more than 2^18 covered pixels every geodesic Lloyd (the polish, law voronoi and `geodesic-lloyd`) "
        "starts on a coarse graph (`gvgraster.coverage.lloyd`), which ends up to 2.2 % higher than pixel steps "
        "alone would (nav2's 100by100_20). "
        f"Run on {date}, {jobs} map(s) at a time; seconds are whole `compare` processes (every method "
        "and the figure).",
        "",
        "## Over all maps",
        "",
        *summary_table(rows, methods),
        "",
        "## What the robots drive",
        "",
        "`gvgraster cover MAP --robots " + str(robots) + "` on every map, with its default motion (plan, "
        "then drive: every robot once to its goal) and with `--motion phases` (every stage driven as "
        "computed), checked from the written files by tests/drivecheck.py: every move of trajectory.csv "
        "and paths.geojson and every chord of route_graph.geojson sampled every quarter pixel (through a "
        "blocked pixel of free.png; at a clearance below robot_radius less one pixel), every move against "
        "max_speed * dt, and the distance over its lower bound: the least total length of shortest "
        "C-space paths (scipy's Dijkstra on the 8-connected grid without corner cutting) from the starts "
        "to the same final positions over all matchings (scipy's linear_sum_assignment).",
        "",
        *drive_summary,
        "",
        *rise_lines(rows, previous),
        "",
        "Every map, worst distance over the bound first for the default; the last columns are the "
        "distances that `compare` measured for each method (`lloyd` jumps in straight lines, through "
        "walls where its jumps go).",
        "",
        *drive_maps,
        "",
        "## Every map, worst first for `" + key + "`",
        "",
        "J start is the start's J over the final J of geodesic Lloyd; through-wall moves are the "
        "straight moves of each method that cross a blocked pixel (methods with none left out).",
        "",
        *lines,
        "",
        "## Figures",
        "",
    ]
    for label, r in picks:
        ratio = r["methods"][key]["J_final"] / r["methods"][BASE]["J_final"]
        text += [f"### {label} for `{key}`: `{r['map']}` ({ratio:.3f})", "",
                 f"![{label}]({figs.name}/{label}.png)", ""]
    doc.write_text("\n".join(text))
    plain = [{k: v for k, v in r.items() if k != "figure"} for r in rows]  # no temporary paths
    run = {"date": date, "robots": robots, "jobs": jobs, "methods": methods, "rows": plain, "previous": previous}
    (figs / "results.json").write_text(json.dumps(run, indent=1) + "\n")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", type=Path, default=DEFAULT_MAPS)
    parser.add_argument("--out", type=Path, default=DEFAULT_DOC)
    parser.add_argument("--robots", type=int, default=20)
    parser.add_argument("--jobs", type=int, default=1, help="maps at once (more distorts the timings)")
    parser.add_argument("--methods", default="gvg-paper,gvg-ideal,gvg-voronoi,gvg-polish,lloyd,geodesic-lloyd")
    parser.add_argument("--only", help="run only the maps whose path contains this text")
    parser.add_argument("--timeout", type=float, default=1800)
    parser.add_argument("--render-only", action="store_true",
                        help="rewrite the document from <DOC stem>/results.json without running anything")
    args = parser.parse_args(argv)
    doc = args.out.resolve()
    methods = args.methods.split(",")
    if args.render_only:  # as the run that made results.json: its date, robots, jobs and methods
        run = json.loads((doc.parent / doc.stem / "results.json").read_text())
        write_doc(doc, run["rows"], run["methods"], run["robots"], run["jobs"], run["date"], run["previous"])
        print(f"wrote {doc}", file=sys.stderr)
        return 0
    maps_dir = args.maps.resolve()
    if not maps_dir.is_dir():
        sys.exit(f"compare_maps: no maps folder at {maps_dir} (pass --maps DIR)")
    maps = [(p, e) for p, e in find_maps(maps_dir) if args.only is None or args.only in str(p)]
    if BASE not in methods:
        sys.exit(f"compare_maps: --methods must include {BASE}, the yardstick")
    (doc.parent / doc.stem).mkdir(parents=True, exist_ok=True)
    date = time.strftime("%Y-%m-%d", time.gmtime())
    results = doc.parent / doc.stem / "results.json"
    previous = {r["map"]: r["methods"][DEFAULT]["J_final"] for r in json.loads(results.read_text())["rows"]
                if DEFAULT in r.get("methods", {})} if results.exists() else {}
    with tempfile.TemporaryDirectory(prefix="compare-") as tmp:
        tmp = Path(tmp)

        def job(item):
            path, extra = item
            rel = path.relative_to(maps_dir)
            row = run_one(path, extra, rel, maps_dir, tmp, args.robots, args.methods, args.timeout)
            got = row.get("methods", {})
            line = " ".join(f"{m} {got[m]['J_final'] / got[BASE]['J_final']:.3f}" for m in methods
                            if m in got) if got else row["error"]
            print(f"{row['seconds']:7.1f} s  {rel}: {line}", file=sys.stderr, flush=True)
            return row

        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            rows = list(pool.map(job, maps))
        write_doc(doc, rows, methods, args.robots, args.jobs, date, previous)
    print(f"wrote {doc}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
