"""The Lloyd baselines that every coverage method is compared with.

Both start from given robot positions, work on the covered pixels of a
:class:`gvgraster.geodesic.Grid` with a density phi on them, and stop when no
robot moves more than ``tol`` (default a tenth of a pixel) in a step, or after
``steps`` steps.

``lloyd``
    The textbook Euclidean Lloyd iteration (a centroidal Voronoi
    tessellation), which most users start from: every covered pixel goes to
    its Euclidean-nearest robot, and each robot jumps to the mass centre of
    its region, or, when that centre is not on a covered pixel of the region,
    to the region's covered pixel nearest the centre. The jump is a straight
    line and may cross a wall: :func:`through_walls` counts such moves.
``geodesic_lloyd``
    Regions by geodesic distance, as in the cost J: every pixel goes to the
    robot nearest along the grid. The target of each robot is its region's
    mass centre, over-relaxed (``RELAX`` = 1.5 times the way from the robot
    to the centre, the classical acceleration of Lloyd's iteration) and
    projected to the region's pixel nearest it; the robot moves there along
    a shortest path (inside its region, so never through a wall). Measured
    on five maps, the over-relaxation reaches the same J (within 0.2 %, and
    11 % lower on MovingAI room-64-64-8) in 40 % fewer steps. Robots stand
    on pixel centres, and a projected centre is not the exact minimiser of
    the region's geodesic cost, so a step can raise J and the iteration can
    cycle. It stops when no robot moves, or when J has not
    reached a new low for ``PATIENCE`` steps, and returns the configuration
    of lowest J it passed through (its steps up to there): it never ends
    above its start. Keeping the steps that raise J matters: refusing them
    (per robot, as a descent method would) stopped it at configurations up
    to 1.4x worse on room-like maps (MovingAI room-64-64-8).

Run inside the cells of a GVG (the grid split by the cell labels), the
geodesic iteration is ``law="voronoi"``: each cell's robots split their own
cell into geodesic Voronoi regions and never leave it.

Shapes: N covered pixels; K robots; T steps taken.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from gvgraster.frame import Frame
from gvgraster.geodesic import Grid, reached_cost

__all__ = ["PATIENCE", "RELAX", "LloydResult", "lloyd", "geodesic_lloyd", "through_walls"]

#: Steps without a new lowest J after which :func:`geodesic_lloyd` stops.
PATIENCE = 5

#: Over-relaxation of :func:`geodesic_lloyd`: the target lies this many
#: times the way from the robot to its region's mass centre.
RELAX = 1.5

#: Side in pixels of the blocks in which :func:`lloyd` assigns pixels at once.
TILE = 8


@dataclass(frozen=True, eq=False)
class LloydResult:
    """The run of a Lloyd iteration.

    Attributes
    ----------
    positions : (T + 1, K, 2) float
        World positions at the start and after every step.
    cost : (T + 1,) float
        The cost at every step: J for :func:`geodesic_lloyd` (the cost it
        lowers), NaN for :func:`lloyd`, whose cost is computed by the caller.
    steps : int
        T.
    converged : bool
        Whether it stopped before running out of steps: no robot moved more
        than ``tol`` (for :func:`geodesic_lloyd`, no robot moved, or J reached
        no new low for ``patience`` steps).
    unreached : int
        For :func:`geodesic_lloyd`, the nodes no robot reaches at the end
        (with ``cost[-1]``, J as :func:`gvgraster.geodesic.coverage_cost`
        gives it there); 0 for :func:`lloyd`.
    """

    positions: np.ndarray
    cost: np.ndarray
    steps: int
    converged: bool
    unreached: int = 0


def _centres_of(owner, weight, centres, k):
    """Mass and mass centre (K, 2) of each robot's region."""
    mine = owner >= 0
    o, w = owner[mine], weight[mine]
    mass = np.bincount(o, weights=w, minlength=k)
    safe = np.where(mass > 0, mass, 1.0)
    centre = np.stack([np.bincount(o, weights=w * centres[mine, i], minlength=k) / safe
                       for i in (0, 1)], axis=1)
    return mass, centre


def _nearest_member(grid, owner, centres, centre):
    """Of each robot's region, the node nearest the point ``centre[j]``
    (-1 for an empty region); ties to the lower node.

    The pixel that contains a point holds the pixel centre nearest it, so
    where that pixel is in the region it is the answer; only the other
    regions are searched (together, in one pass and a sort of their nodes).
    """
    k = len(centre)
    at = grid.nodes_of(centre)
    out = np.where((at >= 0) & (owner[np.maximum(at, 0)] == np.arange(k)), at, -1)
    fail = np.flatnonzero(out < 0)
    if fail.size:  # one pass over the nodes, then only the regions of these robots
        mine = np.flatnonzero(np.isin(owner, fail))
        o = owner[mine]
        d2 = ((centres[mine] - centre[o]) ** 2).sum(axis=1)
        order = np.lexsort((mine, d2, o))  # by robot, then distance, then node
        first = order[np.r_[0, np.flatnonzero(np.diff(o[order])) + 1]] if order.size else order
        out[o[first]] = mine[first]
    return out


def geodesic_lloyd(grid: Grid, phi: np.ndarray, xy: ArrayLike, *, steps: int = 400, patience: int = PATIENCE,
                   relax: float = RELAX, progress: Callable[[int, float], None] | None = None) -> LloydResult:
    """Lloyd's iteration with geodesic regions (see the module notes).

    Parameters
    ----------
    grid : gvgraster.geodesic.Grid
        The covered pixels; a grid split by labels keeps every robot inside
        the label it starts in.
    phi : (N,) float
        Density on the nodes.
    xy : (K, 2) float
        Start positions, each on a covered pixel.
    steps : int
        The most steps.
    patience : int
        Stop when J has not fallen below its lowest value for this many steps.
    relax : float
        Over-relaxation: the target point is ``p + relax (C - p)`` for a
        robot at ``p`` whose region has mass centre ``C``, projected onto the
        region (1 is plain Lloyd).
    progress : callable(step, J), optional

    Returns
    -------
    LloydResult
        The steps up to the configuration of lowest J, which is the final
        one. After the start, positions are pixel centres.

    Notes
    -----
    A step costs one multi-source Dijkstra pass, O(N log N).
    """
    xy = np.asarray(xy, float).reshape(-1, 2)
    k = len(xy)
    nodes = grid.nodes_of(xy)
    if (nodes < 0).any():
        raise ValueError(f"robot {int(np.flatnonzero(nodes < 0)[0])} does not stand on a covered pixel")
    centres = grid.centres()
    dist, owner = grid.nearest(nodes)
    history, costs = [xy], [reached_cost(grid, phi, dist)]
    best = 0
    if progress is not None:
        progress(0, costs[0][0])
    converged = False
    for t in range(1, steps + 1):
        mass, centre = _centres_of(owner, phi, centres, k)
        here = centres[nodes]
        target = _nearest_member(grid, owner, centres, here + relax * (centre - here))
        move = (target >= 0) & (mass > 0) & (target != nodes)
        if not move.any():
            converged = True
            break
        nodes = np.where(move, target, nodes)
        dist, owner = grid.nearest(nodes)
        history.append(centres[nodes])
        costs.append(reached_cost(grid, phi, dist))
        if progress is not None:
            progress(t, costs[-1][0])
        if costs[-1][0] < costs[best][0]:
            best = t
        elif t - best >= patience:
            converged = True
            break
    return LloydResult(np.array(history[:best + 1]), np.array([j for j, _ in costs[:best + 1]]), best, converged,
                       costs[best][1])


def _blocks(grid, tile):
    """The ``tile`` x ``tile`` block of every node, and the world positions
    of every block's four corner pixel centres (n_blocks, 4, 2)."""
    rows, cols = np.divmod(grid.pixels, grid.shape[1])
    block = (rows // tile) * (-(-grid.shape[1] // tile)) + cols // tile
    _, first, which = np.unique(block, return_index=True, return_inverse=True)
    r0, c0 = rows[first] - rows[first] % tile, cols[first] - cols[first] % tile
    dr, dc = np.array([0, 0, tile - 1, tile - 1]), np.array([0, tile - 1, 0, tile - 1])
    corners = grid.frame.centres(r0[:, None] + dr, c0[:, None] + dc)
    return which, corners.reshape(-1, 4, 2)


def _euclidean_owner(blocks, centres, robots):
    """(N,) index of the Euclidean-nearest robot of every node.

    Voronoi regions are convex, so the pixels of a block (:func:`_blocks`)
    whose four corner pixel centres share their nearest robot all have it:
    only the other blocks (along the regions' boundaries) are asked pixel by
    pixel. With N pixels in blocks of side b, a step asks the k-d tree of
    the robots about ``4 N / b^2`` corners and the boundary pixels, not N.
    """
    which, corners = blocks
    tree = cKDTree(robots)
    near = tree.query(corners.reshape(-1, 2), workers=-1)[1].reshape(-1, 4)
    same = (near == near[:, :1]).all(axis=1)
    owner = near[which, 0]
    ask = ~same[which]
    owner[ask] = tree.query(centres[ask], workers=-1)[1]
    return owner


def lloyd(grid: Grid, phi: np.ndarray, xy: ArrayLike, *, steps: int = 400, tol: float | None = None,
          progress: Callable[[int, float], None] | None = None) -> LloydResult:
    """The Euclidean Lloyd iteration (see the module notes).

    Parameters
    ----------
    grid : gvgraster.geodesic.Grid
    phi : (N,) float
    xy : (K, 2) float
        Start positions.
    steps : int
    tol : float, optional
        Stop when no robot moves more than this (world units); default a
        tenth of a pixel.
    progress : callable(step, move), optional
        Called after every step with the largest move.

    Returns
    -------
    LloydResult
        ``cost`` is NaN: J is computed by the caller.

    Notes
    -----
    A step costs k-d tree queries of the block corners and of the pixels
    of the blocks that regions cut, plus O(N) sums.
    """
    xy = np.asarray(xy, float).reshape(-1, 2)
    k = len(xy)
    tol = 0.1 * grid.resolution if tol is None else float(tol)
    centres = grid.centres()
    blocks = _blocks(grid, TILE)
    history = [xy]
    converged = False
    for t in range(1, steps + 1):
        owner = _euclidean_owner(blocks, centres, xy)
        mass, centre = _centres_of(owner, phi, centres, k)
        at = grid.nodes_of(centre)
        on_own = (at >= 0) & (owner[np.maximum(at, 0)] == np.arange(k))
        nearest = _nearest_member(grid, owner, centres, centre)
        target = np.where(on_own[:, None], centre, centres[np.maximum(nearest, 0)])
        target = np.where(((mass > 0) & (nearest >= 0))[:, None], target, xy)
        moved = np.hypot(*(target - xy).T).max() if k else 0.0
        xy = target
        history.append(xy)
        if progress is not None:
            progress(t, moved)
        if moved <= tol:
            converged = True
            break
    return LloydResult(np.array(history), np.full(len(history), np.nan), len(history) - 1, converged)


def through_walls(positions: ArrayLike, free: np.ndarray, *, resolution: float, origin: tuple[float, float],
                  spacing: float = 0.1, yaw: float = 0.0) -> int:
    """How many moves of a trajectory cross a blocked pixel.

    A move is the straight segment between one step's position of a robot
    and the next; it crosses a wall if a point sampled on it every
    ``spacing`` pixels (and its ends) lies on a pixel that is not free.

    Parameters
    ----------
    positions : (T + 1, K, 2) float
        World positions.
    free : (H, W) bool
    resolution : float
    origin : (float, float)
    spacing : float
        In pixels.

    Returns
    -------
    int
    """
    p = np.asarray(positions, float)
    a, b = p[:-1].reshape(-1, 2), p[1:].reshape(-1, 2)
    moving = np.flatnonzero((a != b).any(axis=1))
    a, b = a[moving], b[moving]
    length = np.hypot(*(b - a).T) / resolution
    n = np.ceil(length / spacing).astype(np.int64) + 1
    move = np.repeat(np.arange(len(a)), n)
    f = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(np.maximum(n - 1, 1), n)
    pts = a[move] + f[:, None] * (b - a)[move]
    rows, cols, inside = Frame(free.shape, resolution, origin, yaw).pixel_of(pts)
    blocked = ~inside
    blocked[inside] = ~free[rows[inside], cols[inside]]
    return int(np.unique(move[blocked]).size)
