"""Lloyd's iteration on the covered pixels: the two baselines that every
coverage method is compared with, and, run inside the cells and over the
whole map, the engine of cover's default law (voronoi) and of its polish.

Both start from given robot positions, work on the covered pixels of a
:class:`gvgraster.coverage.geodesic.Grid` with a density phi on them, and stop when no
robot moves more than ``tol`` (default a tenth of a pixel) in a step, or after
``steps`` steps.

``lloyd``
    The textbook Euclidean Lloyd iteration (a centroidal Voronoi
    tessellation), which most users start from: every covered pixel goes to
    its Euclidean-nearest robot, and each robot jumps to the mass centre of
    its region, or, when that centre is not on a covered pixel of the region,
    to the region's covered pixel nearest the centre. The jump is a straight
    line and may cross a wall (:func:`gvgraster.coverage.motion.through_walls` counts
    such moves).
``geodesic_lloyd``
    Regions by geodesic distance, as in the cost J: every pixel goes to the
    robot nearest along the grid. The target of each robot is its region's
    mass centre, over-relaxed (``RELAX`` = 1.5 times the way from the robot
    to the centre, the classical acceleration of Lloyd's iteration) and
    projected to the region's pixel nearest it; the robot moves there along
    a shortest path (inside its region, so never through a wall). Robots
    stand on pixel centres, and a projected centre is not the exact
    minimiser of the region's geodesic cost, so a step can raise J and the
    iteration can cycle. It stops when no robot moves, or when J has not
    reached a new low for ``PATIENCE`` steps, and returns the configuration
    of lowest J it passed through (its steps up to there): it never ends
    above its start. The steps that raise J are kept: refusing them (per
    robot, as a descent method would) stops it at worse configurations on
    room-like maps. A step is one multi-source Dijkstra pass, O(N).

**Coarse start.** Given a :class:`CoarseGraph` (:func:`coarse_graph` makes
one for a grid of more than ``COARSE_ABOVE`` nodes), the iteration first
runs on it: blocks of :func:`coarse_factor` pixels a side, each cut into its
connected pieces, so that it joins what the pixels join and no wall is
crossed. Its steps are Dijkstra passes over some ``COARSE_NODES`` nodes
instead of millions; their J is the coarse graph's, an estimate, and
``LloydResult.coarse`` counts them. From the coarse graph's best
configuration the iteration goes on over the pixels with a patience of
``REFINE_PATIENCE`` steps, and the configurations it compares with the start
and returns are chosen by J on the pixels: it still never ends above its
start. Without a coarse graph every step runs on the pixels.

Run inside the cells of a GVG (the grid split by the cell labels), the
geodesic iteration is ``law="voronoi"``: each cell's robots split their own
cell into geodesic Voronoi regions and never leave it. When cover's polish
follows, that run stops at its coarse graph's best configuration
(``refine=False``): the polish starts on a coarse graph of its own, where
the in-cell steps on the pixels would be lost. docs/performance.md has the
measurements behind these choices (the over-relaxation, the coarse start,
``refine=False``).

Shapes: N covered pixels; K robots; T steps taken.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Executor, ThreadPoolExecutor
from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.sparse import csr_matrix
from scipy.spatial import cKDTree

from gvgraster.coverage import _lloyd
from gvgraster.coverage.geodesic import Grid, nearest_sources, reached_cost

__all__ = ["COARSE_ABOVE", "COARSE_NODES", "PATIENCE", "RELAX", "CoarseGraph", "LloydResult", "coarse_factor",
           "coarse_graph", "lloyd", "geodesic_lloyd"]

#: Steps without a new lowest J after which :func:`geodesic_lloyd` stops.
PATIENCE = 5

#: Over-relaxation of :func:`geodesic_lloyd`: the target lies this many
#: times the way from the robot to its region's mass centre.
RELAX = 1.5

#: :func:`geodesic_lloyd` on a grid of more nodes than this starts on a coarse graph.
COARSE_ABOVE = 2 ** 18

#: About how many nodes that coarse graph has (see :func:`coarse_factor`).
COARSE_NODES = 2 ** 16

#: Patience of the pixel steps after a coarse start (see the module notes).
REFINE_PATIENCE = 2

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
        (with ``cost[-1]``, J as :func:`gvgraster.coverage.geodesic.coverage_cost`
        gives it there); 0 for :func:`lloyd`.
    coarse : int
        For :func:`geodesic_lloyd`, how many steps after the start ran on its
        coarse graph without J on the pixels: their ``cost`` (``cost[1:1 +
        coarse]``) is J on that graph, an estimate. Every other cost is J.
    """

    positions: np.ndarray
    cost: np.ndarray
    steps: int
    converged: bool
    unreached: int = 0
    coarse: int = 0


def _centres_of(owner, weight, points, k):
    """Mass and mass centre (K, 2) of the region of each of K robots, from
    every node's robot ``owner`` (N,) (-1 for none), ``weight`` (N,) (None:
    1 each) and ``points`` (N, 2), where its mass lies."""
    weight = None if weight is None else np.ascontiguousarray(weight, float)
    return _mass_centres(_lloyd.region_sums(_index(owner), weight, np.asarray(points, float), k))


def _index(nodes):
    """``nodes`` (N,) as the compiled kernels read an index array: int32
    or int64, contiguous (as they are, if they are)."""
    nodes = np.ascontiguousarray(nodes)
    return nodes if nodes.dtype in (np.intc, np.int64) else nodes.astype(np.int64)


def _mass_centres(sums):
    """Mass and mass centre (K, 2) of regions from their (3, K) sums of mass
    and of its moments (``_lloyd.region_sums``)."""
    mass, *moment = sums
    safe = np.where(mass > 0, mass, 1.0)
    return mass, np.stack([m / safe for m in moment], axis=1)


def _nearest_member(locate, owner, centres, centre, allowed=None):
    """Of each robot's region, the node nearest the point ``centre[j]``
    (-1 for an empty region); ties to the lower node; with ``allowed`` (N,)
    uint8, of the region's nodes where it is not 0. ``locate(points)``
    gives the node whose pixel contains each point (-1 off the graph).

    The pixel that contains a point holds the pixel centre nearest it, so
    where that pixel is in the region (and allowed) it is the answer; only
    for the other regions is a pass over the nodes made.
    """
    k = len(centre)
    at = locate(centre)
    hit = (at >= 0) & (owner[np.maximum(at, 0)] == np.arange(k))
    if allowed is not None:
        hit &= allowed[np.maximum(at, 0)] > 0
    out = np.where(hit, at, -1)
    fail = np.flatnonzero(out < 0)
    if fail.size:  # one pass over the nodes, for those robots (ties to the lower node)
        out[fail] = _lloyd.nearest_members(_index(owner), centres, np.ascontiguousarray(centre, float), allowed,
                                           (out < 0).view(np.uint8))[fail]
    return out


@dataclass(frozen=True, eq=False)
class _Graph:
    """What Lloyd's iteration needs of the graph it runs on: the pixels of a
    :class:`~gvgraster.coverage.geodesic.Grid`, or the coarse graph of :func:`_coarsen`.

    ``graph`` (M, M) holds the step lengths (None on the pixels, whose
    passes go through the grid itself); a robot on node ``i`` stands at
    ``centres[i]``; the node holds density mass ``mass[i]`` centred at
    ``mass_centres[i]`` (on the pixels, the same array as ``centres``);
    ``locate(points)`` gives the node of each point (-1 off the graph); a
    robot stands only on the nodes where ``allowed`` (M,) uint8 is not 0
    (None: every node). J is ``r^2 sum mass d^2`` (r the pixels' resolution).
    """

    grid: Grid
    graph: csr_matrix | None
    centres: np.ndarray
    mass: np.ndarray
    mass_centres: np.ndarray
    locate: Callable[[np.ndarray], np.ndarray]
    allowed: np.ndarray | None = None

    @classmethod
    def of_pixels(cls, grid, phi, allowed=None):
        centres = grid.centres()
        return cls(grid, None, centres, phi, centres, grid.nodes_of, allowed)

    def arrays(self):
        """A context that lends what :meth:`nearest` writes into: on the
        pixels the (dist, owner) arrays, from the grid's workspace; on a
        coarse graph a dict where a pass leaves what the next one starts from
        (its passes make their own arrays)."""
        return self.grid.workspace.arrays(self.grid.n) if self.graph is None else nullcontext({})

    def nearest(self, nodes, out=None):
        """(J, unreached) of robots on ``nodes``, and every node's robot (in
        ``out``, from :meth:`arrays`, if given; on a coarse graph, the next
        pass with ``out`` redoes only what the robots that moved change)."""
        if self.graph is None:
            dist, owner = self.grid.nearest(nodes, out=out)
            return reached_cost(self.grid, self.mass, dist, overwrite=True), owner
        dist, owner = nearest_sources(self.graph, nodes, previous=None if out is None else out.get("last"))
        if out is not None:
            out["last"] = (np.array(nodes), dist, owner)
        return reached_cost(self.grid, self.mass, dist), owner

    def cost(self, nodes):
        """(J, unreached) of robots on ``nodes``."""
        with self.arrays() as out:
            return self.nearest(nodes, out)[0]


def coarse_factor(n: int, k: int) -> int:
    """The block side in pixels of the coarse graph on which
    :func:`geodesic_lloyd` starts, for N nodes and K robots: 1 (no coarse
    graph) up to ``COARSE_ABOVE`` nodes, else about ``COARSE_NODES`` blocks
    and never fewer than 256 per robot."""
    if n <= COARSE_ABOVE:
        return 1
    return max(1, int(np.sqrt(n / max(COARSE_NODES, 256 * k))))


@dataclass(frozen=True, eq=False)
class CoarseGraph:
    """The coarse graph on which :func:`geodesic_lloyd` starts, built by
    :func:`coarse_graph` for a grid, its density and a robot count, so that
    it can be built ahead (law voronoi's, while the robots are balanced) or
    once for the runs that share it (cover's polish and compare's baseline):
    pass it as ``coarse``."""

    pixels: _Graph  # the grid's pixels, with phi as their mass (and where robots may stand)
    factor: int
    graph: _Graph
    piece: np.ndarray  # (N,) the coarse node of every pixel node
    stand: np.ndarray  # (M,) the pixel node a robot on each coarse node stands on


def _coarsen(pixels, factor):
    """The :class:`CoarseGraph` of ``factor`` x ``factor`` blocks of
    ``pixels`` (the :class:`_Graph` of a grid's pixels).

    A coarse node is a connected piece of the covered pixels of one block
    (a block that a wall or a cell boundary cuts gives several), so the
    coarse graph joins what the pixels join and nothing else. A robot on a
    coarse node stands on its pixel nearest the piece's centroid, of those
    where a robot may stand if it has any (else none may stand on the node);
    two pieces with a step between their pixels are joined by the distance
    between those standing points.
    """
    grid, phi, centres = pixels.grid, pixels.mass, pixels.centres
    n = grid.n
    piece, pairs = _lloyd.block_pieces(grid.padded, grid.mask, grid.pixels, factor)
    m = int(piece.max()) + 1 if n else 0
    _, centroid = _centres_of(piece, None, centres, m)
    mass, mass_centres = _centres_of(piece, phi, centres, m)
    stand = _lloyd.nearest_members(piece, centres, centroid)  # (M,) pixel node of each piece
    allowed = None
    if pixels.allowed is not None:
        inside = _lloyd.nearest_members(piece, centres, centroid, pixels.allowed)
        allowed = (inside >= 0).view(np.uint8)
        stand = np.where(inside >= 0, inside, stand)
    keys = np.sort(pairs[:, 0] * m + pairs[:, 1])  # (np.unique hashes, 80x slower here)
    a, b = np.divmod(keys[np.diff(keys, prepend=-1) != 0], max(m, 1))
    length = np.hypot(*(centres[stand[a]] - centres[stand[b]]).T)
    joins = csr_matrix((np.r_[length, length], (np.r_[a, b], np.r_[b, a])), shape=(m, m))
    coarse = _Graph(grid, joins, centres[stand], mass, mass_centres,
                    lambda xy: np.where((at := grid.nodes_of(xy)) >= 0, piece[np.maximum(at, 0)], -1), allowed)
    return CoarseGraph(pixels, factor, coarse, piece, stand)


def coarse_graph(grid: Grid, phi: np.ndarray, robots: int, *, allowed: np.ndarray | None = None) -> CoarseGraph | None:
    """The coarse graph of :func:`geodesic_lloyd` for ``robots`` robots on
    ``grid`` with density ``phi`` (N,) and robots standing where ``allowed``
    (N,) uint8 is not 0 (see the module notes), or None on a grid it runs on
    the pixels of (``coarse_factor`` 1)."""
    factor = coarse_factor(grid.n, robots)
    if factor == 1:
        return None
    return _coarsen(_Graph.of_pixels(grid, phi, allowed), factor)


def _iterate(graph, nodes, *, steps, patience, relax, progress, first_step=0):
    """Lloyd's iteration on ``graph`` (a :class:`_Graph`) from robots on
    ``nodes`` (K,): the nodes (T + 1, K) and (J, unreached) (T + 1) of its
    steps up to the lowest J, and whether it converged."""
    with graph.arrays() as out:
        return _steps(graph, nodes, out, steps=steps, patience=patience, relax=relax, progress=progress,
                      first_step=first_step)


def _steps(graph, nodes, out, *, steps, patience, relax, progress, first_step):
    """:func:`_iterate`, its passes writing into ``out``."""
    k = len(nodes)
    cost, owner = graph.nearest(nodes, out)
    history, costs = [nodes], [cost]
    best = 0
    if progress is not None:
        progress(first_step, cost[0])
    converged = False
    for t in range(1, steps + 1):
        mass, centre = _centres_of(owner, graph.mass, graph.mass_centres, k)
        here = graph.centres[nodes]
        target = _nearest_member(graph.locate, owner, graph.centres, here + relax * (centre - here), graph.allowed)
        move = (target >= 0) & (mass > 0) & (target != nodes)
        if not move.any():
            converged = True
            break
        nodes = np.where(move, target, nodes)
        cost, owner = graph.nearest(nodes, out)
        history.append(nodes)
        costs.append(cost)
        if progress is not None:
            progress(first_step + t, cost[0])
        if cost[0] < costs[best][0]:
            best = t
        elif t - best >= patience:
            converged = True
            break
    return history[:best + 1], costs[:best + 1], converged


def geodesic_lloyd(grid: Grid, phi: np.ndarray, xy: ArrayLike, *, steps: int = 400, patience: int = PATIENCE,
                   relax: float = RELAX, coarse: CoarseGraph | None = None, refine: bool = True,
                   allowed: np.ndarray | None = None, progress: Callable[[int, float], None] | None = None,
                   executor: Executor | None = None) -> LloydResult:
    """Lloyd's iteration with geodesic regions (see the module notes).

    Parameters
    ----------
    grid : gvgraster.coverage.geodesic.Grid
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
    coarse : CoarseGraph, optional
        Start on this coarse graph of the same grid, phi, robot count and
        ``allowed`` (from :func:`coarse_graph`, which gives None on a grid
        too small for one; see the module notes); None runs every step on
        the pixels.
    refine : bool
        After a coarse start, go on over the pixels; False stops at the
        coarse graph's best configuration (J measured there on the pixels,
        and kept only if lower than at the start), for a run that another
        geodesic Lloyd goes on from (cover's in-cell coverage before its
        polish).
    allowed : (N,) uint8, optional
        Robots stand only on the nodes where it is not 0 (the drivable
        pixels of robots with a body, :mod:`gvgraster.coverage.cspace`), the start
        positions included; regions and J still span every node.
    progress : callable(step, J), optional
    executor : concurrent.futures.Executor, optional
        Where the pass for J at the start is made, beside the coarse steps
        (default a thread of its own): cover passes the one thread on which
        it makes its other passes, so that no more passes run at once than
        there are cores.

    Returns
    -------
    LloydResult
        The steps up to the configuration of lowest J, which is the final
        one. After the start, positions are pixel centres.

    Notes
    -----
    A step costs one multi-source Dijkstra pass, O(N) on the pixels.
    """
    xy = np.asarray(xy, float).reshape(-1, 2)
    nodes = grid.nodes_of(xy)
    off = (nodes < 0) if allowed is None else (nodes < 0) | (allowed[np.maximum(nodes, 0)] == 0)
    if off.any():
        raise ValueError(f"robot {int(np.flatnonzero(off)[0])} does not stand on a covered pixel"
                         + ("" if allowed is None else " where robots may stand"))
    if coarse is not None:
        if (coarse.pixels.grid is not grid or coarse.pixels.mass is not phi
                or coarse.factor != coarse_factor(grid.n, len(xy)) or coarse.pixels.allowed is not allowed):
            raise ValueError("coarse is the CoarseGraph of another grid, density, robot count or standing mask")
        pixels = coarse.pixels
    else:
        pixels = _Graph.of_pixels(grid, phi, allowed)
    options = {"patience": patience, "relax": relax, "progress": progress}
    if coarse is None:
        history, costs, converged = _iterate(pixels, nodes, steps=steps, **options)
        return _result(pixels, xy, history, costs, converged)
    # J at the start is a pass over the pixels that only the end compares
    # with: on a second core (the kernel lets go of the GIL) meanwhile
    with ThreadPoolExecutor(max_workers=1) if executor is None else nullcontext(executor) as pool:
        start_pass = pool.submit(pixels.cost, nodes)
        graph, piece, stand = coarse.graph, coarse.piece, coarse.stand
        rough, rough_costs, converged = _iterate(graph, piece[nodes], steps=steps, **options)
        fine, fine_costs, refined = _iterate(pixels, stand[rough[-1]],
                                             steps=steps - len(rough) + 1 if refine else 0,
                                             first_step=len(rough) - 1,
                                             **{**options, "patience": min(patience, REFINE_PATIENCE)})
        start = start_pass.result()
    converged = refined if refine else converged
    if fine_costs[-1][0] >= start[0]:  # the whole run ends no lower than it started: stay
        return _result(pixels, xy, [nodes], [start], True)
    return _result(pixels, xy, [nodes] + [stand[p] for p in rough[1:-1]] + fine,
                   [start] + rough_costs[1:-1] + fine_costs, converged, coarse=max(len(rough) - 2, 0))


def _result(pixels, xy, history, costs, converged, coarse=0):
    positions = np.array([xy] + [pixels.centres[nodes] for nodes in history[1:]])
    return LloydResult(positions, np.array([j for j, _ in costs]), len(history) - 1, converged, costs[-1][1],
                       coarse)


def _blocks(grid, tile):
    """The ``tile`` x ``tile`` block of every node (int32: a pass of the
    regions reads it at every node), and the world positions of every
    block's four corner pixel centres (n_blocks, 4, 2)."""
    rows, cols = np.divmod(grid.pixels, grid.shape[1])
    block = (rows // tile) * (-(-grid.shape[1] // tile)) + cols // tile  # numbered row by row
    _, first, which = np.unique(block, return_index=True, return_inverse=True)
    r0, c0 = rows[first] - rows[first] % tile, cols[first] - cols[first] % tile
    dr, dc = np.array([0, 0, tile - 1, tile - 1]), np.array([0, tile - 1, 0, tile - 1])
    corners = grid.frame.centres(r0[:, None] + dr, c0[:, None] + dc)
    return which.astype(np.intc), corners.reshape(-1, 4, 2)


#: Up to this many robots, :func:`_euclidean_regions` compares every robot's
#: distance in a compiled loop; above, it asks a k-d tree.
BRUTE_ROBOTS = 64


def _euclidean_regions(blocks, centres, robots, phi):
    """The Euclidean Lloyd's regions: (N,) index of the Euclidean-nearest
    robot of every node, and :func:`_centres_of` them (mass, mass centre).

    Voronoi regions are convex, so the pixels of a block (:func:`_blocks`)
    whose four corner pixel centres share their nearest robot all have it:
    only the other blocks (along the regions' boundaries) are asked pixel by
    pixel. With N pixels in blocks of side b, a step asks about ``4 N / b^2``
    corners and the boundary pixels, not N: every robot's distance in
    ``_lloyd.euclidean_regions`` (the first of equals), which sums the
    regions in the same pass, or above ``BRUTE_ROBOTS`` robots the k-d tree
    of the robots.
    """
    which, corners = blocks
    robots = np.ascontiguousarray(robots, float)
    if not 0 < len(robots) <= BRUTE_ROBOTS:
        tree = cKDTree(robots)
        near = tree.query(corners.reshape(-1, 2), workers=-1)[1].reshape(-1, 4)
        same = (near == near[:, :1]).all(axis=1)
        owner = near[which, 0]
        ask = ~same[which]
        owner[ask] = tree.query(centres[ask], workers=-1)[1]
        return (owner, *_centres_of(owner, phi, centres, len(robots)))
    owner, sums = _lloyd.euclidean_regions(which, corners, centres, robots, np.ascontiguousarray(phi, float))
    return (owner, *_mass_centres(sums))


def lloyd(grid: Grid, phi: np.ndarray, xy: ArrayLike, *, steps: int = 400, tol: float | None = None,
          progress: Callable[[int, float], None] | None = None) -> LloydResult:
    """The Euclidean Lloyd iteration (see the module notes).

    Parameters
    ----------
    grid : gvgraster.coverage.geodesic.Grid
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
        owner, mass, centre = _euclidean_regions(blocks, centres, xy, phi)
        at = grid.nodes_of(centre)
        on_own = (at >= 0) & (owner[np.maximum(at, 0)] == np.arange(k))
        nearest = _nearest_member(grid.nodes_of, owner, centres, centre)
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
