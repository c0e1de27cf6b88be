"""``gvgraster compare``: every method from the same start, judged by J.

The map's GVG, cells, density and the robots' initial positions are made
once (:func:`gvgraster.pipeline.prepare`); each method then runs from those
positions, and its final positions are scored with the geodesic coverage
cost J over the covered pixels (:mod:`gvgraster.geodesic`).

Methods
-------
``gvg-paper``
    ``method="paper", law="centroid", polish=False``: the paper's Algorithms 1 and 2
    and the controller of Theorem 3 along each cell's edge.
``gvg-ideal``
    ``method="ideal", law="centroid", polish=False``.
``gvg-voronoi``
    ``method="ideal", law="voronoi", polish=False``: geodesic Lloyd inside
    each cell; robots never leave their cell.
``gvg-polish``
    the defaults of a cover run, ``method="ideal", law="voronoi", polish=True``: then
    geodesic Lloyd over all covered pixels, from the in-cell result.
``lloyd``, ``geodesic-lloyd``
    The baselines of :mod:`gvgraster.baselines`.

Other settings (merging, cleaning, steps) are the run's, as for ``cover``.

``through_walls`` counts the moves whose straight segment crosses a pixel
that is blocked in the map as read (:func:`gvgraster.baselines.through_walls`),
for the moves that are straight: the Lloyd jumps, the GVG drives and the
Frenet controller's steps. A geodesic Lloyd step (``geodesic-lloyd``, the
in-cell steps of ``law="voronoi"`` and the polish) follows a shortest path through covered
pixels, which never crosses a wall, and counts 0.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from gvgraster.baselines import lloyd, through_walls
from gvgraster.geodesic import coverage_cost
from gvgraster.occupancy import OccupancyMap
from gvgraster.pipeline import Scene, prepare, run_cover, run_settings

__all__ = ["METHODS", "parse_methods", "compare", "Comparison", "MethodResult"]

#: Every method and the cover settings behind it (None: a baseline).
METHODS = {
    "gvg-paper": {"method": "paper", "law": "centroid", "polish": False},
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


@dataclass
class Comparison:
    """What :func:`compare` returns."""

    settings: dict
    scene: Scene
    methods: list  # of MethodResult


def compare(occupancy: OccupancyMap, settings: dict, methods: Sequence[str], *,
            progress: Callable[[str], None] | None = None) -> Comparison:
    """Run ``methods`` (names of :data:`METHODS`) from the same initial positions.

    Parameters
    ----------
    occupancy : gvgraster.occupancy.OccupancyMap
    settings : dict
        Settings of a cover run (:mod:`gvgraster.settings`); ``method``,
        ``law`` and ``polish`` are set by each GVG method.
    methods : sequence of str
    progress : callable(str), optional

    Returns
    -------
    Comparison
    """
    say = progress or (lambda message: None)
    settings = run_settings(settings)
    scene = prepare(occupancy, settings, progress=say)
    grid, phi = scene.grid, scene.phi_nodes
    start, _ = scene.J_start
    rows = []
    for name in methods:
        say(f"method {name}")
        t = time.perf_counter()
        spec = METHODS[name]
        if spec is not None:  # a whole cover run, as `cover` makes it with these settings
            run = run_cover(occupancy, {**settings, **spec}, scene=scene)
            final, (j, unreached) = run.final, (run.J["final"], run.J["unreached_pixels"])
            steps = run.steps
            straight = [run.balance_positions]
            if spec["law"] != "voronoi":
                straight.append(run.coverage.positions[:, np.argsort(run.robot_order)])
            crossed = sum(_through_walls(p, occupancy) for p in straight)
        elif name == "lloyd":
            res = lloyd(grid, phi, scene.xy0, steps=settings["steps"])
            final, steps, crossed = res.positions[-1], res.steps, _through_walls(res.positions, occupancy)
            j, unreached = coverage_cost(grid, phi, final)
        else:
            res = scene.geodesic_lloyd(scene.xy0, settings)
            final, steps, crossed = res.positions[-1], res.steps, 0
            j, unreached = res.cost[-1], res.unreached  # J where it ended, measured on the same grid
        seconds = time.perf_counter() - t
        rows.append(MethodResult(name, start, float(j), int(steps), seconds, int(crossed), final, int(unreached)))
    return Comparison(settings, scene, rows)


def _through_walls(positions, occupancy):
    return through_walls(positions, occupancy.free, resolution=occupancy.resolution, origin=occupancy.origin,
                         yaw=occupancy.yaw)
