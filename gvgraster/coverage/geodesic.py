"""Geodesic distances on the covered pixels, and the common coverage cost J.

The covered pixels (``cells > 0``) form an 8-connected grid graph: an
orthogonal step costs ``r`` (the resolution), a diagonal one ``r sqrt(2)``, and
a diagonal step is allowed only when both pixels beside it are covered too
(no corner cutting). A robot stands on the pixel whose square contains it.

The geodesic coverage cost of robot positions P (DESIGN item 9) is

    J(P) = r^2 sum_q phi(q) d(q)^2

over the covered pixels q that some robot can reach, with d(q) the length of
the shortest path from q to the nearest robot. One evaluation is one
multi-source Dijkstra pass, O(N) for N covered pixels: the compiled kernel
of :mod:`gvgraster.coverage._geodesic`, whose bucket queue makes use of the
two step lengths. A pass's memory (the kernel's state, 16 bytes a pixel, and
the arrays it writes) is lent by a :class:`Workspace`, so that repeated passes
do not fault in new memory each time.

A grid may also be *split* by a label image: steps then join only pixels of
the same label, so every label is a graph of its own (the cells, for the
``law="voronoi"`` of :func:`gvgraster.coverage.simulate.cover_voronoi`).

Shapes: (H, W) the image; N covered pixels; K robots.
"""

from __future__ import annotations

import threading
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike
from scipy.sparse import csr_matrix

from gvgraster.exceptions import MapError
from gvgraster.frame import Frame

try:
    from gvgraster.coverage import _geodesic
except ImportError as error:  # a checkout that pip did not build in place
    raise ImportError("gvgraster's compiled kernels are not built beside this source: in a checkout, install "
                      "it with `pip install -e .`") from error

__all__ = ["Grid", "Workspace", "coverage_cost", "nearest_sources", "reached_cost"]


class Workspace:
    """The memory that Dijkstra passes lend and give back: the kernel's
    state records of a padded image (left clean by every pass that returns)
    and the (dist, owner) arrays of a pass whose results are used up at once.

    A grid and its splits, which have the same nodes, share one
    (:attr:`Grid.workspace`). Lending is
    thread-safe: passes at the same time get different memory, and a
    workspace holds at most as many of each as were lent at once. What is
    lent is the borrower's until the ``with`` block ends.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._free: dict = {}  # (kind, size) -> what was given back

    @contextmanager
    def _lend(self, key, make):
        with self._lock:
            free = self._free.setdefault(key, [])
            item = free.pop() if free else None
        fresh = item is None
        if fresh:
            item = make()
        yield item, fresh
        with self._lock:  # not after an exception: records may not be clean then
            free.append(item)

    @contextmanager
    def records(self, size: int):
        """``(records, clean)``: the kernel's records of a padded image of
        ``size`` places, and whether they are clean (a new set is not: its
        first pass sets the records of the nodes' places, the only ones a
        pass touches, so that the pages of places off the grid are never
        faulted in)."""
        with self._lend(("records", size), lambda: np.empty(size * _geodesic.RECORD_BYTES, np.uint8)) as lent:
            records, fresh = lent
            yield records, not fresh

    @contextmanager
    def arrays(self, n: int):
        """``(dist, owner)``: (N,) float and int32 arrays for a pass over
        ``n`` nodes to write into."""
        with self._lend(("arrays", n), lambda: (np.empty(n), np.empty(n, np.intc))) as (out, _):
            yield out


@dataclass(frozen=True, eq=False)
class Grid:
    """The covered pixels of an image as a weighted graph.

    The steps are not stored: the compiled kernels (:mod:`gvgraster.coverage._geodesic`)
    find them in the padded image of nodes, so a grid of N pixels holds
    O(N) integers, not an edge list of 8 N.

    Attributes
    ----------
    shape : (int, int)
        (H, W) of the image.
    resolution : float
        World units per pixel.
    origin : (float, float)
        World (x0, y0) of the image's lower-left corner.
    pixels : (N,) int64
        Flat indices of the covered pixels, ascending: node ``i`` is pixel
        ``pixels[i]``.
    padded : (H + 2, W + 2) int32
        The node of every pixel of the image padded by one pixel, -1 where
        not covered (the kernels' view of the grid; :meth:`node_at` reads
        it by pixel).
    yaw : float
        The image's rotation about its origin (see :mod:`gvgraster.frame`).
    labels : (N,) int32 or None
        With labels, steps join only nodes of equal label.
    sides : bool
        With labels, a diagonal step also needs both pixels beside it of its
        nodes' label (else covered, of any label).
    workspace : Workspace
        What its passes borrow memory from (shared with its splits).
    shared : dict
        What a grid and its splits compute once, when first asked for (the
        pixel centres).
    """

    shape: tuple
    resolution: float
    origin: tuple
    pixels: np.ndarray
    padded: np.ndarray
    yaw: float = 0.0
    labels: np.ndarray | None = None
    sides: bool = False
    workspace: Workspace = field(default_factory=Workspace, repr=False)
    shared: dict = field(default_factory=dict, repr=False)

    @classmethod
    def from_mask(cls, covered: np.ndarray, *, resolution: float = 1.0, origin: tuple[float, float] = (0.0, 0.0),
                  labels: np.ndarray | None = None, yaw: float = 0.0) -> Grid:
        """The grid of ``covered`` (H, W) bool; with ``labels`` (H, W) int,
        steps join only pixels of equal label."""
        covered = np.asarray(covered, bool)
        height, width = covered.shape
        if (height + 2) * (width + 2) > np.iinfo(np.intc).max:
            raise MapError(f"an image of {height} x {width} pixels is too large for the geodesic passes, "
                           "whose kernels index it with 32-bit integers; crop or downsample the map")
        pixels = np.flatnonzero(covered)
        padded = np.full((height + 2, width + 2), -1, np.intc)
        padded[1:-1, 1:-1][covered] = np.arange(pixels.size, dtype=np.intc)
        grid = cls(covered.shape, float(resolution), tuple(map(float, origin)), pixels, padded, float(yaw))
        return grid if labels is None else grid.split(labels)

    def split(self, labels: np.ndarray, *, sides: bool = False) -> Grid:
        """The same grid with steps only between pixels of equal ``labels``
        (H, W) int (and of equal labels before, on a grid already split);
        with ``sides``, a diagonal step only where both pixels beside it
        have its label too (so that a label's grid cuts no corner of
        another's: the drivable pixels of :mod:`gvgraster.coverage.cspace`)."""
        own = np.asarray(labels).ravel()[self.pixels]
        small = np.iinfo(np.intc)
        if self.labels is not None or (own.size and (own.min() < small.min or own.max() > small.max)):
            pairs = own if self.labels is None else np.stack([self.labels, own])
            own = np.unique(pairs, axis=pairs.ndim - 1, return_inverse=True)[1].ravel()
        own = own.astype(np.intc, copy=False)
        return replace(self, labels=own, sides=sides or self.sides)  # the workspace and the shared, shared

    def node_at(self, rows, cols):
        """The node of pixels (``rows``, ``cols``) of the image (-1 where
        not covered)."""
        return self.padded[np.asarray(rows) + 1, np.asarray(cols) + 1]

    @cached_property
    def mask(self) -> np.ndarray:
        """(H + 2, W + 2) uint8: the step mask of the kernels (which of its
        8 steps every node may take, as :func:`gvgraster._geodesic.step_mask`
        defines it); a split grid has its own."""
        return _geodesic.step_mask(self.padded, self.pixels, self.labels, self.sides)

    @cached_property
    def graph(self) -> csr_matrix:
        """(N, N) the step lengths in world units (both directions), as a
        sparse matrix: built on first use (about 12 bytes a step), for
        scipy's graph routines; the grid's own passes do without it."""
        if self.n == 0:
            return csr_matrix((0, 0))
        steps = _geodesic.grid_steps(self.padded, self.mask, self.pixels, self.resolution)
        return csr_matrix(steps, shape=(self.n, self.n))

    @property
    def n(self):
        """N, the number of covered pixels."""
        return self.pixels.size

    @property
    def frame(self):
        """The image's :class:`~gvgraster.frame.Frame`."""
        return Frame(self.shape, self.resolution, self.origin, self.yaw)

    def centres(self):
        """(N, 2) world (x, y) of every node's pixel centre (read-only,
        computed once for a grid and all its splits)."""
        if "centres" not in self.shared:
            centres = self.frame.centres(*np.divmod(self.pixels, self.shape[1]))
            centres.flags.writeable = False
            self.shared["centres"] = centres
        return self.shared["centres"]

    def nodes_of(self, xy):
        """(K,) node of the pixel whose square contains each world point
        (K, 2); -1 for a point off the covered pixels."""
        rows, cols, inside = self.frame.pixel_of(xy)
        out = np.full(len(rows), -1, np.int64)
        out[inside] = self.node_at(rows[inside], cols[inside])
        return out

    def nearest(self, sources, *, out=None):
        """Shortest-path distance (world units) of every node to the nearest
        of the nodes ``sources`` (K,), and which source that is; into the
        arrays ``out`` (dist, owner) if given.

        Returns
        -------
        dist : (N,) float
            ``inf`` where no source can be reached.
        owner : (N,) int32
            Index into ``sources`` of the nearest one (of equals, the lowest),
            -1 where none is reached.
        """
        sources = _checked(sources, self.n)
        if self.n == 0:
            return np.empty(0), np.empty(0, np.intc)
        dist, owner = (None, None) if out is None else out
        with self.workspace.records(self.padded.size) as (records, clean):
            return _geodesic.nearest_grid(self.padded, self.mask, self.pixels, self.resolution, sources, records,
                                          clean, dist, owner)

    def routes(self, source: int, targets: ArrayLike, *, until: int = -1) -> tuple[np.ndarray, np.ndarray, list]:
        """Shortest paths from the node ``source`` to the nodes ``targets``
        (M,): by one Dijkstra pass (``until`` -1, every target), or by one A*
        pass that aims at the target of index ``until`` and stops once it is
        settled.

        Returns
        -------
        dist : (M,) float
            The distance (world units) of every settled target, ``inf`` for
            the others.
        low : (M,) float
            A lower bound of every target's distance: ``dist`` where
            settled, ``inf`` where none of the grid's routes reaches it.
        paths : list of (P,) int64 or None
            The nodes of a shortest path from ``source`` to every settled
            target, both ends included; None for the others.

        Notes
        -----
        The pass touches only the places it reaches, so that a short route
        costs little on a large grid. The A* pass settles the same distances
        and paths as Dijkstra's for the places it settles, which lie round the
        shortest routes to its aim rather than in the whole disc of their
        length (``_geodesic.grid_route``'s notes).
        """
        targets = _checked(targets, self.n)
        source = int(_checked([source], self.n)[0])
        with self.workspace.records(self.padded.size) as (records, clean):
            return _geodesic.grid_route(self.padded, self.mask, self.pixels, self.resolution, source, targets, until,
                                        records, clean)

    def bends(self, sources: ArrayLike, targets: ArrayLike) -> np.ndarray:
        """Which shortest path of one bend from every node of ``sources`` (M,)
        to the node of ``targets`` (M,) the grid's steps allow: (M,) int8, 1
        where the diagonal run first and then the straight one, else 2 where
        the straight run first, else 0. Either is as long as the grid without
        walls allows (octile): no route of the grid is shorter."""
        sources, targets = _checked(sources, self.n), _checked(targets, self.n)
        return _geodesic.octile_bends(self.padded, self.mask, self.pixels, sources, targets)

    def bend_path(self, source: int, target: int, which: int) -> np.ndarray:
        """The nodes (P,) of the path of one bend from ``source`` to ``target``
        that :meth:`bends` calls ``which`` (1 or 2), both ends included."""
        (r0, r1), (c0, c1) = np.divmod(self.pixels[[source, target]], self.shape[1])
        long, short = max(abs(r1 - r0), abs(c1 - c0)), min(abs(r1 - r0), abs(c1 - c0))
        diagonal = np.array([np.sign(r1 - r0), np.sign(c1 - c0)])
        straight = diagonal * ([1, 0] if abs(r1 - r0) > abs(c1 - c0) else [0, 1])
        runs = [(diagonal, short), (straight, long - short)][::1 if which == 1 else -1]
        steps = np.concatenate([np.zeros((1, 2), np.int64)] + [np.repeat(step[None], n, axis=0) for step, n in runs])
        rc = np.array([r0, c0]) + np.cumsum(steps, axis=0)
        return self.node_at(rc[:, 0], rc[:, 1]).astype(np.int64)


def _checked(sources, n):
    """``sources`` as int64 nodes of a graph of ``n``, or a ValueError."""
    sources = np.asarray(sources, np.int64).ravel()
    if sources.size and not (0 <= sources.min() and sources.max() < n):
        raise ValueError(f"sources must be nodes 0..{n - 1}")
    return sources


def nearest_sources(graph: csr_matrix, sources: ArrayLike, *,
                    previous: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`Grid.nearest` on any graph (M, M) of positive weights: the
    distance of every node to the nearest of the nodes ``sources`` (K,), and
    the index into ``sources`` of that one, the lowest of equals (-1 and
    ``inf`` where none is reached).

    ``previous`` (sources, dist, owner) is what an earlier call gave on the
    same graph (a symmetric one) for K sources too: then only what the
    sources that moved change is made again (:func:`gvgraster.coverage._geodesic.nearest_again`),
    when at most ``AGAIN_AT_MOST`` of them moved. The result is the same.
    """
    sources = _checked(sources, graph.shape[0])
    graph = csr_matrix(graph)
    # the kernel's buckets are made from the least and greatest weights
    shortest, longest = (graph.data.min(), graph.data.max()) if graph.nnz else (1.0, 1.0)
    if not shortest > 0:
        raise ValueError("the graph's weights must be positive")
    arrays = (graph.indptr.astype(np.intc, copy=False), graph.indices.astype(np.intc, copy=False),
              graph.data.astype(float, copy=False))
    if previous is not None and graph.nnz and len(previous[0]) == len(sources):
        if not previous[1].shape == previous[2].shape == (graph.shape[0],):
            raise ValueError("previous must be what nearest_sources gave on this graph")
        moved = np.asarray(previous[0]) != sources
        if np.count_nonzero(moved) <= AGAIN_AT_MOST * len(sources):
            dist, owner = previous[1].copy(), previous[2].copy()
            _geodesic.nearest_again(*arrays, sources, moved.view(np.uint8), dist, owner, float(shortest),
                                    float(longest))
            return dist, owner
    return _geodesic.nearest(*arrays, sources, float(shortest), float(longest))


#: The share of sources that may have moved for :func:`nearest_sources` to
#: redo only what they change (beyond it, a whole pass costs less).
AGAIN_AT_MOST = 0.75


def reached_cost(grid: Grid, phi: np.ndarray, dist: np.ndarray, *, overwrite: bool = False) -> tuple[float, int]:
    """``(r^2 sum phi d^2`` over the nodes of finite distance ``dist``, and how
    many nodes are unreached); ``overwrite`` lets it compute in ``dist``
    instead of two temporaries its size (for a caller done with it)."""
    reached = np.isfinite(dist)
    unreached = int(reached.size - np.count_nonzero(reached))
    if unreached:
        phi, dist, overwrite = phi[reached], dist[reached], True
    terms = np.square(dist, out=dist if overwrite else None)
    terms *= phi  # the same products as phi * dist ** 2
    # numpy's own (pairwise) sum, not BLAS's dot, whose result depends on its thread count
    return float(grid.resolution ** 2 * np.sum(terms)), unreached


def coverage_cost(grid: Grid, phi: np.ndarray, xy: ArrayLike) -> tuple[float, int]:
    """The geodesic coverage cost J of robots at world positions ``xy`` (K, 2).

    Parameters
    ----------
    grid : Grid
    phi : (N,) float
        Density at every node's pixel centre.
    xy : (K, 2) float
        Robot positions; each must lie on a covered pixel.

    Returns
    -------
    J : float
        ``r^2 sum phi d^2`` over the reached nodes.
    unreached : int
        Nodes that no robot can reach (left out of the sum).

    Examples
    --------
    One robot at the end of a 1 x 4 corridor of unit pixels: d = 0, 1, 2, 3.

    >>> grid = Grid.from_mask(np.ones((1, 4), bool))
    >>> coverage_cost(grid, np.ones(4), [[0.5, 0.5]])
    (14.0, 0)
    """
    nodes = grid.nodes_of(xy)
    if (nodes < 0).any():
        k = int(np.flatnonzero(nodes < 0)[0])
        raise ValueError(f"robot {k} at {tuple(np.asarray(xy, float).reshape(-1, 2)[k])} is not on a "
                         "covered pixel")
    with grid.workspace.arrays(grid.n) as out:
        return reached_cost(grid, phi, grid.nearest(nodes, out=out)[0], overwrite=True)
