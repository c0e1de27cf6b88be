"""The robots' motion: drives along the GVG, and coverage inside the cells.

:func:`transfer_rounds` gives the configurations of the transfers, a step
per round of their routes. Coverage in the cells follows the run's ``law``: ``"voronoi"`` (:func:`cover_voronoi`) runs
the geodesic Lloyd of :mod:`gvgraster.coverage.lloyd` on the grid cut along the
cell boundaries, so robots never leave their cell (its ``CoverageResult``
has no Frenet state: ``s``, ``delta`` and ``cell_cost`` are None, and its
``cost`` is the cells' own geodesic cost); ``"centroid"`` and
``"rewritten"`` run the Frenet controller of :mod:`gvgraster.coverage.control` on the
frames of :func:`cell_frames`.

Robots have a body (:mod:`gvgraster.coverage.cspace`): both laws keep them on the
drivable pixels of their cells (``allowed``, ``drivable``).

Shapes: K robots; G cells; T steps; N covered pixels.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Executor

import numpy as np
from scipy import ndimage

from gvgraster._threads import share
from gvgraster.coverage.control import CoverageResult, InLabel
from gvgraster.coverage.frenet import CellFrame, build_cell_frame
from gvgraster.coverage.geodesic import Grid
from gvgraster.coverage.lloyd import CoarseGraph, coarse_graph, geodesic_lloyd
from gvgraster.coverage.transfers import Route
from gvgraster.gvg.extract import GVG
from gvgraster.merge import group_curve

__all__ = ["transfer_rounds", "cover_voronoi", "in_cell_graph", "cell_frames"]


def transfer_rounds(routes: list[Route], positions: np.ndarray,
                    cells_of: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[list]]:
    """The transfers as steps, one per round: the routes of a round are
    driven at once, and rounds follow each other.

    Returns
    -------
    positions : (R + 1, K, 2)
        At the start and after every round.
    cells : (R + 1, K)
        The robots' cells then.
    legs : list of R lists of (robot, (P, 2) route)
        What every round drives.
    """
    xy, cell = positions.copy(), cells_of.copy()
    frames_xy, frames_cell, legs = [xy.copy()], [cell.copy()], []
    by_round: dict[int, list[Route]] = {}
    for route in routes:
        by_round.setdefault(route.round, []).append(route)
    for rnd in sorted(by_round):
        legs.append([(route.robot, route.points) for route in by_round[rnd]])
        for route in by_round[rnd]:
            xy[route.robot], cell[route.robot] = route.points[-1], route.dst
        frames_xy.append(xy.copy())
        frames_cell.append(cell.copy())
    return np.array(frames_xy), np.array(frames_cell), legs


def in_cell_graph(grid: Grid, cells: np.ndarray, phi: np.ndarray, robots: int, *,
                  allowed: np.ndarray | None = None) -> CoarseGraph | None:
    """The coarse graph on which :func:`cover_voronoi` starts for ``robots``
    robots: that of ``grid`` split by ``cells`` (H, W), with density ``phi``
    (H, W) and robots standing where ``allowed`` (N,) is not 0 (see
    :func:`gvgraster.coverage.lloyd.coarse_graph`); None where it runs on the
    pixels. ``phi`` may also be (N,), on the nodes of ``grid``. The pipeline
    builds it while the robots are balanced."""
    in_cells, phi_in = _cut(grid, cells, phi)
    return coarse_graph(in_cells, phi_in, robots, allowed=allowed)


def _cut(grid: Grid, cells: np.ndarray, phi: np.ndarray) -> tuple[Grid, np.ndarray]:
    """``grid`` split by ``cells`` (H, W), and ``phi`` (H, W) on its nodes
    (a ``phi`` (N,) is on them already: the split has the grid's nodes)."""
    in_cells = grid.split(cells)
    return in_cells, phi if np.ndim(phi) == 1 else phi.ravel()[in_cells.pixels]


def cover_voronoi(grid: Grid, cells: np.ndarray, phi: np.ndarray, xy: np.ndarray, cell_of: np.ndarray, *,
                  steps: int, coarse: CoarseGraph | None = None, refine: bool = True,
                  allowed: np.ndarray | None = None, progress: Callable[[int, float], None] | None = None,
                  executor: Executor | None = None) -> tuple[CoverageResult, np.ndarray]:
    """Geodesic Lloyd inside each cell (law voronoi).

    Parameters
    ----------
    grid : gvgraster.coverage.geodesic.Grid
        The covered pixels, cut here along the cell boundaries.
    cells : (H, W) int
        Cell labels, 0 off the covered pixels.
    phi : (H, W) float
        Or (N,), on the nodes of ``grid``.
    xy : (K, 2)
        Start positions, each in its cell ``cell_of`` (K,) (1..G).
    steps : int
    coarse : CoarseGraph, optional
        Start on this coarse graph: :func:`in_cell_graph`'s for the same
        grid, cells, phi and robots (see
        :func:`gvgraster.coverage.lloyd.geodesic_lloyd`); None runs every
        step on the pixels.
    refine : bool
        After a coarse start, go on over the pixels (False when cover's
        polish goes on from here, on a coarse graph of its own).
    allowed : (N,) uint8, optional
        Robots stand only on the nodes of ``grid`` where it is not 0.
    progress : callable(step, cost), optional
    executor : concurrent.futures.Executor, optional
        For the pass of J at the start (see :func:`gvgraster.coverage.lloyd.geodesic_lloyd`).

    Returns
    -------
    coverage : gvgraster.coverage.control.CoverageResult
    order : (K,) int
        The robot id of every column (here the identity).
    """
    if coarse is not None:  # its pixels are the cut grid and phi on it
        in_cells, phi_in = coarse.pixels.grid, coarse.pixels.mass
        if in_cells.pixels is not grid.pixels or in_cells.labels is None:
            raise ValueError("coarse is not the in_cell_graph of this grid")
    else:
        in_cells, phi_in = _cut(grid, cells, phi)
    inner = geodesic_lloyd(in_cells, phi_in, xy, steps=steps, coarse=coarse, refine=refine, allowed=allowed,
                           progress=progress, executor=executor)
    coverage = CoverageResult(positions=inner.positions, s=None, delta=None, cost=inner.cost, cell_cost=None,
                              cell=cell_of - 1, steps=inner.steps, converged=inner.converged)
    return coverage, np.arange(len(xy))


def cell_frames(gvg: GVG, cells: np.ndarray, group: np.ndarray, phi: np.ndarray, xy: np.ndarray,
                cell_of: np.ndarray, *, drivable: np.ndarray | None = None, executor: Executor | None = None,
                keep: dict | None = None) -> tuple[list[CellFrame], list[np.ndarray], list[InLabel], np.ndarray]:
    """The Frenet frame of every merged cell and the robots in it, for
    :func:`gvgraster.coverage.control.run_coverage` (laws centroid and rewritten).

    Parameters
    ----------
    gvg : gvgraster.gvg.extract.GVG
    cells : (H, W) int
        Merged cell labels 1..G, 0 off the covered pixels.
    group : (E + 1,) int
        The merged cell of every GVG edge id.
    phi : (H, W) float
    xy : (K, 2)
        Positions, each in its cell ``cell_of`` (K,).
    drivable : (H, W) bool, optional
        Where robots may stand (default: the whole cell).
    executor : concurrent.futures.Executor, optional
        Where a second thread builds frames too (the kernels let go of the
        GIL): the two take the cells largest first. The frames are the same.
    keep : dict, optional
        Where the frames are kept (as ``"frames"``) for later calls with
        the same ``gvg``, ``cells``, ``group`` and ``phi``, and taken from
        as they are if an earlier call kept them there.

    Returns
    -------
    frames : list of gvgraster.coverage.frenet.CellFrame
    starts : list of (K_g, 2)
        The positions of every cell's robots.
    insides : list of gvgraster.coverage.control.InLabel
        Whether points are in the cell (and drivable).
    order : (K,) int
        The robot id of every column of the coverage, cell after cell.
    """
    frame = gvg.frame
    n_cells = int(group.max())
    starts, insides, order = [], [], []
    frames = None if keep is None else keep.get("frames")
    if frames is None:
        frames = _frames(gvg, cells, group, phi, executor)
    if keep is not None:
        keep["frames"] = frames
    for cid in range(1, n_cells + 1):
        mine = np.flatnonzero(cell_of == cid)
        order.extend(mine.tolist())
        starts.append(xy[mine])
        insides.append(InLabel(frame, cells, cid, drivable))
    return frames, starts, insides, np.array(order, int)


def _frames(gvg, cells, group, phi, executor):
    """:func:`cell_frames`' frames, cell by cell."""
    frame = gvg.frame
    n_cells = int(group.max())
    boxes = ndimage.find_objects(cells, max_label=n_cells)
    sizes = [0] + [0 if box is None else cells[box].size for box in boxes]  # to take the largest first

    def build(cid):
        box = boxes[cid - 1] or (slice(0, 0), slice(0, 0))  # the cell's pixels in raster order, in its box
        rr, cc = np.nonzero(cells[box] == cid)
        weights = phi[box][rr, cc]
        rr += box[0].start
        cc += box[1].start
        curve, closed = group_curve(gvg.graph, set(np.flatnonzero(group == cid).tolist()))
        return build_cell_frame(curve, frame.centres(rr, cc), weights, closed=closed,
                                resolution=frame.resolution, pixel_area=frame.pixel_area)

    built = share(build, sorted(range(1, n_cells + 1), key=lambda c: -sizes[c]), executor)
    return [built[cid] for cid in range(1, n_cells + 1)]
