"""The jobs behind the command line: map in, files out.

Each job is a chain of the pure stage functions (occupancy -> gvg -> cells
-> ...) plus the writing of its files; the command line only parses flags
and reports errors.
"""

import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import cv2
import numpy as np

from gvgraster._output import write_json, write_png
from gvgraster.cells import gvg_cells
from gvgraster.exceptions import MapError
from gvgraster.gvg import extract_gvg
from gvgraster.labels import free_component_labels, free_components
from gvgraster.serialise import gvg_to_dict

__all__ = ["MapGVG", "build_map_gvg", "write_gvg_files", "gvg_summary"]


@dataclass
class MapGVG:
    """A map's GVG and cells, with what was chosen on the way.

    Attributes
    ----------
    occupancy : gvgraster.occupancy.OccupancyMap
    component_sizes : (n,) int64
        Pixel counts of the free components, largest first.
    gvg : gvgraster.gvg.GVG
        The GVG of the processed (largest) component.
    cells : (H, W) int32
    seconds : dict
        Seconds spent per stage.
    removed_obstacles : list of dict
        Obstacles below the minimum area that were freed: world ``x``, ``y``
        of the centroid and ``area`` (world units squared).
    components : (H, W) int32 or None
        With ``component="all"``, the labels of the free components.
    free_specks : int
        With ``component="all"``, the free components below the minimum
        obstacle area that were filled (blocked).
    """

    occupancy: object
    component_sizes: np.ndarray
    gvg: object
    cells: np.ndarray
    seconds: dict = field(default_factory=dict)
    removed_obstacles: list = field(default_factory=list)
    components: np.ndarray = None
    free_specks: int = 0


def remove_small_obstacles(free, min_area):
    """Free the blocked components (8-connected, not touching the border)
    of fewer than ``min_area`` pixels: SLAM speckle that would otherwise
    each own a ring of GVG cells.

    Returns
    -------
    free : (H, W) bool
        A new mask.
    removed : (k, 3) float
        Of each freed obstacle: its centroid (row, col) and its area in pixels.
    """
    none = np.zeros((0, 3))
    if min_area <= 1:
        return free, none
    blocked = np.ascontiguousarray(~free, dtype=np.uint8)
    n, lab, stats, centroids = cv2.connectedComponentsWithStats(blocked, connectivity=8,
                                                                ltype=cv2.CV_32S)
    x, y, w, h, area = stats[:, 0], stats[:, 1], stats[:, 2], stats[:, 3], stats[:, 4]
    border = (x == 0) | (y == 0) | (x + w == free.shape[1]) | (y + h == free.shape[0])
    small = (area < min_area) & ~border
    small[0] = False
    if not small.any():
        return free, none
    return free | small[lab], np.c_[centroids[small][:, ::-1], area[small]]


def build_map_gvg(occupancy, *, criterion="strict", component="largest", min_obstacle_area=0.0,
                  spur_length=0.0, robot_radius=0.0, connected=True, progress=None):
    """Pick the largest free component, extract its GVG and its cells.

    Parameters
    ----------
    occupancy : gvgraster.occupancy.OccupancyMap
    criterion : {"strict", "auto"}
        See :func:`gvgraster.gvg.extract_gvg`.
    component : {"largest", "all"}
        Process the largest free component, or every component (those that
        get no GVG edge are left out).
    min_obstacle_area : float
        Obstacles smaller than this (world units squared) are removed first.
    spur_length : float
        Shortest leaf edge kept under ``"auto"`` (world units).
    robot_radius : float
        Under ``"auto"``, where a robot this wide cannot drive, the GVG does
        not go (world units; see :func:`gvgraster.gvg.extract_gvg`).
    connected : bool
        Keep only the largest connected piece of the GVG (coverage) or every
        piece (``gvgraster gvg``).
    progress : callable(str), optional
        Called with a short message before each stage.

    Returns
    -------
    MapGVG

    Raises
    ------
    MapError
        If the map has no free pixel.
    gvgraster.exceptions.NoGVGError
        If the processed component has no GVG.
    """
    say = progress or (lambda message: None)
    seconds = {}
    t = time.perf_counter()
    min_px = min_obstacle_area / occupancy.resolution ** 2
    specks = 0
    if component == "all":
        labels, sizes = free_component_labels(occupancy.free)
        # free specks below the minimum area would each need a robot: filled
        # (never the largest component)
        speck = np.r_[False, False, sizes[1:] < min_px]
        specks = int(speck.sum())
        free = occupancy.free & ~speck[labels] if specks else occupancy.free
        sizes = sizes[~speck[1:]]
    else:
        free, sizes = free_components(occupancy.free)
    if sizes.size == 0:
        raise MapError(f"{occupancy.source}: no free pixel; check negate and the thresholds")
    free, freed = remove_small_obstacles(free, min_px)
    x, y = occupancy.frame.to_world(freed[:, 0], freed[:, 1])
    removed = [{"x": round(float(a), 6), "y": round(float(b), 6),
                "area": round(float(n) * occupancy.resolution ** 2, 6)}
               for a, b, n in zip(x, y, freed[:, 2])]
    labels = free_component_labels(free)[0] if component == "all" else None
    seconds["components"] = time.perf_counter() - t
    say(f"GVG ({criterion}) of {int(free.sum())} free pixels")
    t = time.perf_counter()
    gvg = extract_gvg(free, resolution=occupancy.resolution, origin=occupancy.origin,
                      criterion=criterion, spur_length=spur_length, robot_radius=robot_radius,
                      components=labels, connected=connected)
    seconds["gvg"] = time.perf_counter() - t
    say(f"cells of {gvg.n_edges} edges")
    t = time.perf_counter()
    cells = gvg_cells(gvg)
    if removed:
        cells[~occupancy.free] = 0  # the removed specks: no robot stands on them
    seconds["cells"] = time.perf_counter() - t
    return MapGVG(occupancy, sizes, gvg, cells, seconds, removed, labels, specks)


def write_gvg_files(folder, result, *, figures=True):
    """Write gvg.json, cells.png, free.png (and fig_gvg.png) into ``folder``."""
    if result.gvg.n_edges > np.iinfo(np.uint16).max:
        raise MapError(f"{result.gvg.n_edges} cells do not fit a 16-bit cells.png")
    # OpenCV encodes the PNGs without the GIL: on a second core, while the
    # JSON is written here
    with ThreadPoolExecutor(max_workers=2) as pool:
        pngs = [pool.submit(write_png, folder / "cells.png", result.cells.astype(np.uint16)),
                pool.submit(write_png, folder / "free.png",
                            result.occupancy.free.view(np.uint8) * np.uint8(255))]
        write_json(folder / "gvg.json", gvg_to_dict(result.gvg))
        for done in pngs:
            done.result()
    if figures:
        from gvgraster.figures import fig_gvg

        fig_gvg(folder / "fig_gvg.png", result.gvg, result.cells)


def gvg_summary(result, name):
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
