"""The files of a run: every result written.

``gvg`` writes gvg.json, route_graph.geojson (for the Nav2 route server),
gvg.graphml, cells.png, free.png (and fig_gvg.png); ``cover``
adds allocation.json, trajectory.csv, paths.geojson, cost.csv, run.json, its
figures (and coverage.gif or coverage.mp4 when animated);
``compare`` writes compare.json, compare.csv and fig_compare.png. Each job
also has its one summary line. A result goes into a folder that appears
whole or not at all (:mod:`gvgraster.io.output`).
"""

from __future__ import annotations

import csv
import importlib.metadata
import importlib.util
import os
import platform
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING

import networkx as nx
import numpy as np

from gvgraster.balance import allocation_to_dict
from gvgraster.coverage.motion import measure, paths_geojson
from gvgraster.exceptions import MapError, OutputError, Param
from gvgraster.gvg.route_graph import graphml_graph, route_graph
from gvgraster.gvg.serialise import gvg_to_dict
from gvgraster.io.output import JSONPoints, atomic_output_dir, write_csv, write_json, write_png
from gvgraster.settings import check

if TYPE_CHECKING:
    from gvgraster.compare import Comparison
    from gvgraster.pipeline import CoverRun, MapGVG

__all__ = ["write_gvg_files", "gvg_summary", "write_cover_files", "run_json", "cover_summary",
           "check_animate", "write_results", "compare_to_dict", "write_compare_files", "compare_summary",
           "run_label", "sweep_ratios", "write_sweep_summary"]


def write_gvg_files(folder: Path, result: MapGVG, *, cells: np.ndarray | None = None, figures: bool = True) -> None:
    """Write gvg.json, route_graph.geojson, gvg.graphml, cells.png, free.png
    (and fig_gvg.png) of a :class:`gvgraster.pipeline.MapGVG` into
    ``folder``; cells.png holds ``cells`` if given, else one cell per GVG
    edge. See :mod:`gvgraster.gvg.route_graph` for the route graph (its chords
    kept in the map's C-space) and GraphML."""
    cells = result.cells if cells is None else cells
    if int(cells.max(initial=0)) > np.iinfo(np.uint16).max:
        raise MapError(f"{int(cells.max())} cells do not fit a 16-bit cells.png")
    # OpenCV encodes the PNGs without the GIL: on a second core, while the
    # JSON is written here
    with ThreadPoolExecutor(max_workers=2) as pool:
        pngs = [pool.submit(write_png, folder / "cells.png", cells.astype(np.uint16)),
                pool.submit(write_png, folder / "free.png", result.occupancy.free.view(np.uint8) * np.uint8(255))]
        write_json(folder / "gvg.json", gvg_to_dict(result.gvg, line=JSONPoints))
        cspace = result.cspace
        write_json(folder / "route_graph.geojson", route_graph(result.gvg, clear=cspace.mask, detour=cspace.detour,
                                                                line=JSONPoints))
        nx.write_graphml(graphml_graph(result.gvg), folder / "gvg.graphml")
        for done in pngs:
            done.result()
    if figures:
        from gvgraster.figures import fig_gvg, save

        save(fig_gvg(result), folder / "fig_gvg.png")


def gvg_summary(result: MapGVG, name: str) -> str:
    """One line: obstacles, nodes, edges, cells, seconds, and the free
    components left out."""
    gvg = result.gvg
    nodes = sum(1 for _ in gvg.junctions())
    line = (f"{name}: {gvg.n_obstacles} obstacles, {nodes} nodes, {gvg.n_edges} edges, "
            f"{gvg.n_edges} cells, {sum(result.seconds.values()):.2f} s")
    others = result.component_sizes[1:]
    if others.size:
        shown = ", ".join(str(int(s)) for s in others[:5]) + (", ..." if others.size > 5 else "")
        line += (f"; processed the largest of {others.size + 1} free components "
                 f"({int(result.component_sizes[0])} px), left out {others.size} ({shown} px)")
    return line


def _versions():
    import cv2
    import networkx
    import scipy
    import skimage

    from gvgraster import __version__

    return {"gvgraster": __version__, "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "scikit-image": skimage.__version__,
            "opencv": cv2.__version__, "networkx": networkx.__version__,
            # from its metadata: importing it for this alone took 0.2 s of a --no-figures run
            "matplotlib": importlib.metadata.version("matplotlib")}


def _cells_under(run, xy):
    """(M,) the merged cell under each world point (M, 2), 0 off the cells."""
    rows, cols, inside = run.gvg.frame.pixel_of(xy)
    out = np.zeros(len(xy), np.int64)
    out[inside] = run.cells[rows[inside], cols[inside]]
    return out


def _write_trajectory(folder, run, kind):
    """trajectory.csv (or, ``kind`` parquet, trajectory.parquet): (step, t,
    phase, robot, x, y, cell) for every row of the motion
    (:class:`gvgraster.coverage.motion.Motion`), in order of time, then robot;
    ``step`` the index of the row's time among all rows' times."""
    motion = run.motion
    columns = {"step": motion.step, "t": motion.t, "phase": motion.phase, "robot": motion.robot,
               "x": motion.xy[:, 0], "y": motion.xy[:, 1], "cell": _cells_under(run, motion.xy)}
    if kind == "csv":
        write_csv(folder / "trajectory.csv", ",".join(columns), list(columns.values()), "dfwdffd", motion.phases)
        return
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns["phase"] = pa.DictionaryArray.from_arrays(pa.array(motion.phase, pa.int32()), pa.array(motion.phases))
    pq.write_table(pa.table(columns), folder / "trajectory.parquet", compression="zstd")


def _allocation(run):
    """allocation.json's content: the cells (with their GVG edges), the
    balancing and the drives."""
    n_cells = int(run.group.max())
    allocation = allocation_to_dict(run.allocation, list(range(1, n_cells + 1)))
    for c in allocation["cells"]:
        c["edges"] = np.flatnonzero(run.group == c["id"]).tolist()
    allocation["drives"] = [{"round": r.round, "robot": r.robot, "from": r.src, "to": r.dst,
                             "length": round(float(np.hypot(*np.diff(r.points, axis=0).T).sum()), 9)}
                            for r in run.routes]
    allocation["drives_driven"] = run.settings["motion"] == "phases"  # else planned: the robots drive to goals
    return allocation


def _measured(run):
    """What the rows of ``run`` hold (:func:`gvgraster.coverage.motion.measure`)."""
    return measure(run.motion, frame=run.gvg.frame, free=run.map_gvg.occupancy.free,
                   clearance=run.scene.cspace.clearance, dt=run.settings["dt"])


def _motion_json(run, measured):
    """run.json's ``motion`` block: the setting, what the C-space is, and
    ``measured``, what the rows hold (:func:`_measured`)."""
    settings, scene = run.settings, run.scene
    return {"mode": settings["motion"], "robot_radius": settings["robot_radius"],
            "max_speed": settings["max_speed"], "dt": settings["dt"], **measured,
            "entries": [{"robot": k, "start": _xy(points[0]), "entry": _xy(points[-1])}
                        for k, points in scene.entry_legs],
            "cspace": {**scene.cspace.report(), "gvg_cells_without_room": _without_room(run)}}


def _without_room(run):
    """The GVG cells (edge ids) without a drivable pixel: each was merged
    into a neighbour (see :func:`gvgraster.merge.merge_cells`)."""
    return (np.flatnonzero(run.scene.cspace.room(run.map_gvg.cells, run.gvg.n_edges) == 0) + 1).tolist()


def _xy(point):
    return [round(float(v), 9) for v in point]


def run_json(run: CoverRun, allocation: dict, measured: dict | None = None) -> dict:
    """run.json's content: the map, every setting, what was built, and the
    costs, versions and seconds; ``measured`` is what the rows hold, if
    already measured (:func:`_measured`)."""
    gvg, cov, occupancy, map_gvg = run.gvg, run.coverage, run.map_gvg.occupancy, run.map_gvg
    return {
        "command": "cover",
        "map": {"source": occupancy.source, "width": run.cells.shape[1], "height": run.cells.shape[0],
                "resolution": occupancy.resolution, "origin": list(occupancy.origin), "yaw": occupancy.yaw},
        "settings": {k: list(v) if isinstance(v, tuple) else v for k, v in sorted(run.settings.items())},
        "seed": run.settings["seed"],
        "free_components": [int(s) for s in map_gvg.component_sizes],
        "uncovered_components": run.uncovered,
        "obstacles": gvg.n_obstacles, "nodes": sum(1 for _ in gvg.junctions()), "edges": gvg.n_edges,
        "cells": int(run.group.max()), "cells_before_merge": gvg.n_edges,
        "removed": {"obstacles": map_gvg.removed_obstacles, "free_specks": map_gvg.free_specks,
                    **gvg.graph.graph.get("removed", {})},
        "robots": int(run.balance_positions.shape[1]),
        "balance": {"rounds": allocation["rounds"], "passes": len(run.allocation.transfers),
                    "drives": len(run.routes), "S_final": allocation["S_final"],
                    "S_ideal": allocation["S_ideal"], "S2": allocation["S2"], "bound": allocation["bound"]},
        "J": run.J,
        "motion": _motion_json(run, _measured(run) if measured is None else measured),
        "polish": None if run.polish is None else {"steps": int(run.polish.steps),
                                                   "converged": bool(run.polish.converged),
                                                   "J_before": float(run.polish.cost[0])},
        "coverage": {"steps": int(cov.steps), "converged": bool(cov.converged),
                     "H_initial": float(cov.cost[0]), "H_final": float(cov.cost[-1]),
                     "H_rise": float(np.clip(np.diff(cov.cost), 0, None).sum())},
        "versions": _versions(),
        "seconds": {k: round(v, 4) for k, v in run.seconds.items()},
    }


def check_animate(animate: str) -> str:
    """``animate`` checked (off, gif or mp4) before any work: an mp4 needs
    the imageio-ffmpeg package, an OutputError if it is not installed."""
    animate = check("animate", animate)
    if animate == "mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise OutputError(Param("animate", "mp4"), " needs the imageio-ffmpeg package, which is not installed; install "
                          "it (the extra gvgraster[animation]) or use ", Param("animate", "gif"))
    return animate


def write_cover_files(folder: Path, run: CoverRun, *, figures: bool = True, animate: str = "off",
                      trajectory: str = "csv") -> None:
    """Write every file of a :class:`gvgraster.pipeline.CoverRun` into
    ``folder``; with ``animate`` gif or mp4 also coverage.gif or coverage.mp4;
    with ``trajectory`` parquet trajectory.parquet instead of trajectory.csv."""
    animate, trajectory = check_animate(animate), check("trajectory", trajectory)
    cells = run.cells
    merged = (run.group != np.arange(run.group.size)).any()
    # cells.png holds the (merged, renumbered) cells the robots cover;
    # gvg_cells.png, where they differ, one cell per GVG edge
    # what the rows hold is measured on a second core (numpy and the k-d
    # tree let go of the GIL) while the other files are written here
    with ThreadPoolExecutor(max_workers=1) as pool:
        measured = pool.submit(_measured, run)
        write_gvg_files(folder, run.map_gvg, cells=cells if merged else None, figures=False)
        if merged:
            write_png(folder / "gvg_cells.png", run.map_gvg.cells.astype(np.uint16))
        allocation = _allocation(run)
        write_json(folder / "allocation.json", allocation)
        _write_trajectory(folder, run, trajectory)
        write_json(folder / "paths.geojson", paths_geojson(run.motion, _cells_under(run, run.motion.last),
                                                           line=JSONPoints))
        with open(folder / "cost.csv", "w", newline="") as handle:
            out = csv.writer(handle, lineterminator="\n")
            out.writerow(["coverage_step", "H"])
            for t, h in enumerate(run.coverage.cost):
                out.writerow([t, repr(float(h))])
        write_json(folder / "run.json", run_json(run, allocation, measured.result()))
    if figures:
        from gvgraster.figures import fig_allocation, fig_balance, fig_cost, fig_coverage, fig_gvg, save

        for draw in (fig_gvg, fig_balance, fig_allocation, fig_coverage, fig_cost):
            save(draw(run), folder / f"{draw.__name__}.png")
    if animate != "off":
        from gvgraster.figures import animate_coverage

        animate_coverage(folder / f"coverage.{animate}", run)


def write_results(result: CoverRun, folder: str | os.PathLike, *, figures: bool = True, animate: str = "off",
                  trajectory: str = "csv", force: bool = False) -> Path:
    """Write a :func:`gvgraster.cover` result into ``folder``, which
    appears whole or not at all.

    Parameters
    ----------
    result : gvgraster.pipeline.CoverRun
    folder : str or os.PathLike
    figures : bool
        Also draw the figures.
    animate : {"off", "gif", "mp4"}
        Also write the run as coverage.gif, or coverage.mp4 (which needs the
        imageio-ffmpeg package).
    trajectory : {"csv", "parquet"}
        Write the rows as trajectory.csv, or as trajectory.parquet (exact
        values, a third the size).
    force : bool
        Replace a folder that already holds a result (never one that holds
        the map or another input of the run).

    Returns
    -------
    pathlib.Path
        The folder.
    """
    inputs = [result.map_gvg.occupancy.source] + [result.settings.get(k) for k in ("start", "density_image")]
    inputs = [p for p in inputs if isinstance(p, (str, Path))]
    animate, trajectory = check_animate(animate), check("trajectory", trajectory)
    with atomic_output_dir(folder, force=force, inputs=inputs) as tmp:
        write_cover_files(tmp, result, figures=figures, animate=animate, trajectory=trajectory)
    return Path(folder)


def cover_summary(run: CoverRun, name: str) -> str:
    """One line for stdout."""
    a, cov = run.allocation, run.coverage
    merged = int(run.group.max())
    edges = run.gvg.n_edges
    cells = f"{merged} cells" + (f" (merged from {edges})" if merged < edges else "")
    return (f"{name}: {cells}, {a.robots} robots ({a.method}: S_final "
            f"{a.S_final:.3f}, S_ideal {a.S_ideal:.3f}), {len(run.routes)} drives, J {run.J['start']:.6g} -> "
            f"{run.J['final']:.6g}, H {cov.cost[0]:.6g} -> "
            f"{cov.cost[-1]:.6g} in {cov.steps} steps{'' if cov.converged else ' (not converged)'}, "
            f"{sum(run.seconds.values()):.2f} s"
            + (f"; {len(run.uncovered)} free components without a robot ({sum(run.uncovered)} px)"
               if run.uncovered else ""))


def compare_to_dict(result: Comparison, map_name: str) -> dict:
    """compare.json's content."""
    return {
        "map": map_name,
        "robots": int(len(result.scene.xy0)),
        "seed": result.settings["seed"],
        "methods": [{"name": m.name, "J_start": m.J_start, "J_final": m.J_final, "steps": m.steps,
                     "seconds": round(m.seconds, 4), "through_walls": m.through_walls,
                     "distance_total": m.distance_total, "distance_max": m.distance_max, "makespan": m.makespan,
                     "unreached_pixels": m.unreached_pixels,
                     "final_positions": np.round(m.final_positions, 6).tolist()}
                    for m in result.methods],
    }


def write_compare_files(folder: Path, result: Comparison, map_name: str, *, figures: bool = True) -> None:
    """compare.json, compare.csv and fig_compare.png of a
    :class:`gvgraster.compare.Comparison` in ``folder``."""
    write_json(folder / "compare.json", compare_to_dict(result, map_name))
    with open(folder / "compare.csv", "w", newline="") as handle:
        out = csv.writer(handle, lineterminator="\n")
        out.writerow(["method", "J_start", "J_final", "J_final_over_start", "steps", "seconds",
                      "through_walls", "distance_total", "distance_max", "makespan"])
        for m in result.methods:
            out.writerow([m.name, repr(m.J_start), repr(m.J_final), f"{m.J_final / m.J_start:.6f}",
                          m.steps, f"{m.seconds:.4f}", m.through_walls, repr(m.distance_total),
                          repr(m.distance_max), repr(m.makespan)])
    if figures:
        from gvgraster.figures import fig_compare, save

        save(fig_compare(result), folder / "fig_compare.png")


def compare_summary(result: Comparison, map_name: str) -> str:
    """One line for stdout: J of every method, relative to the start."""
    parts = ", ".join(f"{m.name} {m.J_final:.4g} ({m.J_final / m.J_start:.3f})" for m in result.methods)
    return f"{map_name}: {len(result.scene.xy0)} robots, J start {result.methods[0].J_start:.4g} -> {parts}"


def run_label(row: dict) -> str:
    """What a sweep's row ran: ``"paper / centroid"`` (a cover run's method
    and law), or the baseline's name."""
    return row["baseline"] or f"{row['method']} / {row['law']}"


def sweep_ratios(rows: list[dict]) -> dict[str, list[float]]:
    """J_final of every ok row over the best J_final of its map and robot
    count in the sweep, by :func:`run_label`."""
    best: dict[tuple, float] = {}
    for r in rows:
        if r["status"] == "ok":
            key = (r["map"], r["robots"])
            best[key] = min(best.get(key, np.inf), r["J_final"])
    out: dict[str, list[float]] = {}
    for r in rows:
        if r["status"] == "ok":
            b = best[(r["map"], r["robots"])]
            out.setdefault(run_label(r), []).append(r["J_final"] / b if b > 0 else 1.0)
    return out


def write_sweep_summary(folder: Path, rows: list[dict], *, figures: bool = True) -> str:
    """summary.md (the medians per method and law) and fig_sweep.png; returns the summary line."""
    ratios = sweep_ratios(rows)
    failed = sum(r["status"] != "ok" for r in rows)
    lines = ["# Sweep", "", f"{len(rows)} runs, {failed} failed. J_final over the best J_final of the same map "
             "and robot count in the sweep (1 = the best):", "",
             "| method / law | runs | median | worst | median seconds |", "|---|---|---|---|---|"]
    for name, values in ratios.items():
        seconds = [r["seconds"] for r in rows if r["status"] == "ok" and run_label(r) == name]
        lines.append(f"| {name} | {len(values)} | {np.median(values):.3f} | {max(values):.3f} | "
                     f"{np.median(seconds):.2f} |")
    if failed:
        lines += ["", "Failed runs:", ""] + [
            f"* {r['map']} r{r['robots']} s{r['seed']} {run_label(r)}: {r['error']}"
            for r in rows if r["status"] != "ok"]
    (folder / "summary.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    if figures and ratios:
        from gvgraster.figures import fig_sweep, save

        save(fig_sweep(ratios), folder / "fig_sweep.png")
    best = min(ratios.items(), key=lambda kv: np.median(kv[1]))[0] if ratios else "none"
    return f"{len(rows)} runs, {failed} failed; lowest median J / best: {best}"
