"""``gvgraster compare``: every method from the same start, judged by J.

The map's GVG, cells, density and the robots' initial positions are made
once (:func:`gvgraster.pipeline.prepare`); each method then runs from those
positions, and its final positions are scored with the geodesic coverage
cost J over the covered pixels (:mod:`gvgraster.coverage.geodesic`).

Methods
-------
``gvg-paper``
    ``method="paper", law="centroid", polish=False, motion="phases"``: the
    paper's Algorithms 1 and 2 and the controller of Theorem 3 along each
    cell's edge, driven as computed.
``gvg-ideal``
    ``method="ideal", law="centroid", polish=False``.
``gvg-voronoi``
    ``method="ideal", law="voronoi", polish=False``: geodesic Lloyd inside
    each cell; robots never leave their cell.
``gvg-polish``
    the defaults of a cover run, ``method="ideal", law="voronoi", polish=True``: then
    geodesic Lloyd over all covered pixels, from the in-cell result.
``lloyd``, ``geodesic-lloyd``
    The baselines of :mod:`gvgraster.coverage.lloyd`.

Other settings (merging, cleaning, steps, the motion of the other GVG
methods) are the run's, as for ``cover``.

What every method drives is measured from its rows (:mod:`gvgraster.coverage.motion`):
``through_walls`` counts the moves whose straight segment crosses a pixel
that is blocked in the map as read, and ``distance_total``, ``distance_max``
and ``makespan`` are those of :func:`gvgraster.coverage.motion.summary`. The GVG
methods drive as ``cover`` writes it; ``geodesic-lloyd`` drives each of its
steps along shortest drivable paths; ``lloyd`` jumps in straight lines, as
the textbook iteration does, and its moves through walls are counted.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from gvgraster._threads import second_thread
from gvgraster.coverage.geodesic import coverage_cost
from gvgraster.coverage.lloyd import lloyd
from gvgraster.coverage.motion import Drive, drive_steps, summary
from gvgraster.io.occupancy import OccupancyMap
from gvgraster.pipeline import Scene, prepare, run_cover, run_settings

__all__ = ["METHODS", "parse_methods", "compare", "Comparison", "MethodResult"]

#: Every method and the cover settings behind it (None: a baseline).
METHODS = {
    "gvg-paper": {"method": "paper", "law": "centroid", "polish": False, "motion": "phases"},
    "gvg-ideal": {"method": "ideal", "law": "centroid", "polish": False},
    "gvg-voronoi": {"method": "ideal", "law": "voronoi", "polish": False},
    "gvg-polish": {"method": "ideal", "law": "voronoi", "polish": True},
    "lloyd": None,
    "geodesic-lloyd": None,
}


def parse_methods(text: str) -> list[str]:
    """A comma-separated list of method names, checked; in the order given,
    without repeats."""
    names = [n.strip() for n in str(text).split(",") if n.strip()]
    if not names:
        raise ValueError(f"no method named; choose among {', '.join(METHODS)}")
    unknown = [n for n in names if n not in METHODS]
    if unknown:
        raise ValueError(f"unknown method {unknown[0]!r}; choose among {', '.join(METHODS)}")
    return list(dict.fromkeys(names))


@dataclass
class MethodResult:
    """One row of compare.json."""

    name: str
    J_start: float
    J_final: float
    steps: int
    seconds: float
    through_walls: int
    final_positions: np.ndarray  # (K, 2)
    unreached_pixels: int
    distance_total: float
    distance_max: float
    makespan: float


@dataclass
class Comparison:
    """What :func:`compare` returns."""

    settings: dict
    scene: Scene
    methods: list  # of MethodResult


def compare(occupancy: OccupancyMap, settings: dict, methods: Sequence[str], *, xy0: np.ndarray | None = None,
            phi_image: np.ndarray | None = None, progress: Callable[[str], None] | None = None,
            scene: Scene | None = None, threads: int = 2) -> Comparison:
    """Run ``methods`` (names of :data:`METHODS`) from the same initial positions.

    Parameters
    ----------
    occupancy : gvgraster.io.occupancy.OccupancyMap
    settings : dict
        Settings of a cover run (:mod:`gvgraster.settings`); ``method``,
        ``law`` and ``polish`` are set by each GVG method (and ``motion`` by
        gvg-paper).
    methods : sequence of str
    xy0, phi_image : ndarray, optional
        What the start file and the density image hold
        (:func:`gvgraster.pipeline.prepare`).
    progress : callable(str), optional
    scene : Scene, optional
        What :func:`gvgraster.pipeline.prepare` made of the same map and
        settings; made here if not given.
    threads : int
        With 2 (or more), the Euclidean ``lloyd``, which needs nothing that
        the other methods make, runs on a second thread beside them (its
        kernels let go of the GIL), and each cover run may use a second
        thread (:func:`gvgraster.pipeline.run_cover`); with 1, all in this
        one. The rows are the same, ``seconds`` apart.

    Returns
    -------
    Comparison
    """
    say = progress or (lambda message: None)
    settings = run_settings(settings)
    if scene is None:
        scene = prepare(occupancy, settings, xy0=xy0, phi_image=phi_image, progress=say)
    grid, phi = scene.grid, scene.phi_nodes
    start, _ = scene.J_start
    grid.centres()  # made here, once, before two threads read them
    kept: dict = {}  # what the cover runs make alike for their cells (run_cover's keep)
    frenet = [name for name in methods if (METHODS[name] or {}).get("law", "voronoi") != "voronoi"]

    def one(name):
        say(f"method {name}")
        t = time.perf_counter()
        spec = METHODS[name]
        if spec is not None:  # a whole cover run, as `cover` makes it with these settings
            cover = run_cover(occupancy, {**settings, **spec}, scene=scene, threads=threads, keep=kept,
                              balanced_J=False)
            if name in frenet[-1:]:  # no later method reads the frames: not held through them
                for made in kept.values():
                    made.pop("frames", None)
            motion, steps, (j, unreached) = cover.motion, cover.steps, (cover.J["final"], cover.J["unreached_pixels"])
        else:
            drive = Drive(scene.xy0, settings["max_speed"], settings["dt"])
            if name == "lloyd":  # from the starts as they are, in straight jumps
                res = lloyd(grid, phi, scene.xy0, steps=settings["steps"])
                drive_steps(drive, res.positions, "lloyd")
                j, unreached = coverage_cost(grid, phi, res.positions[-1])
            else:  # from the drivable pixels, along shortest drivable paths
                drive.step(scene.entry_legs, "enter")
                res = scene.geodesic_lloyd(scene.entry, settings)
                drive_steps(drive, res.positions, "geodesic-lloyd", scene.cspace)
                j, unreached = res.cost[-1], res.unreached  # J where it ended, measured on the same grid
            motion, steps = drive.motion(), res.steps
        seconds = time.perf_counter() - t
        moved = summary(motion, frame=occupancy.frame, free=occupancy.free)
        return MethodResult(name, start, float(j), int(steps), seconds, moved["through_walls"], motion.last,
                            int(unreached), moved["distance_total"], moved["distance_max"], moved["makespan"])

    with second_thread(threads) as pool:
        beside = {name: pool.submit(one, name) for name in methods if name == "lloyd"}
        rows = [beside[name].result() if name in beside else one(name) for name in methods]
    return Comparison(settings, scene, rows)
