# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""The compiled parts of :mod:`gvgraster.coverage.lloyd`.

:func:`block_pieces`
    The connected pieces of blocks of a pixel grid's nodes, and the pairs of
    pieces that a step joins (the coarse graph of
    :func:`gvgraster.coverage.lloyd.coarse_graph`; the pixel grid as in
    :mod:`gvgraster.coverage._geodesic`).
:func:`nearest_members` and :func:`region_sums`
    Per group of nodes (a Lloyd region, a coarse piece): the node nearest a
    point, and the sums of mass and of its moments about the origin.
:func:`euclidean_regions`
    The Euclidean Lloyd's regions: the nearest robot of every node, by
    blocks, and their sums.
"""

import numpy as np

from gvgraster.coverage._pixelgrid cimport PixelGrid, _next_place, _pixel_grid

# a node's group or region: the passes' owners and the pieces are int32, other callers' int64
ctypedef fused index_t:
    int
    long long


cdef inline Py_ssize_t _root(int* parent, Py_ssize_t u) noexcept nogil:
    while parent[u] != u:
        parent[u] = parent[parent[u]]  # path halving
        u = parent[u]
    return u


cdef int[4] FORWARD
FORWARD[:] = [0, 1, 4, 5]  # the steps to higher nodes: right, down, down-right, down-left


cdef inline int _forward(const PixelGrid* g, Py_ssize_t here, int j) noexcept nogil:
    """The node that the j-th step to a higher node (``FORWARD``) from the
    place ``here`` reaches, or -1 where the step mask forbids it."""
    cdef int k = FORWARD[j]
    return g.node[here + g.offset[k]] if g.mask[here] >> k & 1 else -1


def block_pieces(const int[:, ::1] node, const unsigned char[:, ::1] mask, const long long[::1] pixels,
                 Py_ssize_t side):
    """The connected pieces of every block of a pixel grid's nodes (N > 0).

    The blocks are the ``side`` x ``side`` squares of the image. Two nodes
    are in one piece when a path of steps inside their block joins them.
    Pieces are numbered in the order of their lowest nodes.

    Returns
    -------
    piece : (N,) int32
        Every node's piece.
    pairs : (P, 2) int64
        The pairs (a, b), a < b, of pieces that a step joins (each pair at
        least once, some more than once).
    """
    cdef PixelGrid g = _pixel_grid(node, mask, pixels, 1.0)
    cdef Py_ssize_t n = pixels.shape[0], u, a, b, m = 0, count = 0, row = 0, here
    cdef Py_ssize_t height = g.node_rows - 2, across = (g.width + side - 1) // side  # blocks in a row
    cdef int j, v
    piece_ = np.arange(n, dtype=np.intc)
    cdef int[::1] piece = piece_
    block_ = np.empty(n, np.intc)
    cdef int[::1] block = block_
    # the block of every image row and column, so that no node needs a division
    row_block_ = np.arange(height, dtype=np.intc) // side * across
    col_block_ = np.arange(g.width, dtype=np.intc) // side
    cdef int[::1] row_block = row_block_
    cdef int[::1] col_block = col_block_
    cdef long long last_a, last_b
    with nogil:
        for u in range(n):
            here = _next_place(&g, u, &row)
            block[u] = row_block[row] + col_block[g.pixels[u] - row * g.width]
        row = 0
        for u in range(n):  # union-find; a root is the lowest node of its tree
            here = _next_place(&g, u, &row)
            for j in range(4):
                v = _forward(&g, here, j)
                if v < 0:
                    continue
                if block[v] == block[u]:
                    a, b = _root(&piece[0], u), _root(&piece[0], v)
                    if a < b:
                        piece[b] = a
                    elif b < a:
                        piece[a] = b
                else:
                    count += 1
        for u in range(n):  # a root comes before the rest of its piece
            if piece[u] == u:
                piece[u] = m
                m += 1
            else:
                piece[u] = piece[piece[u]]  # its parent, a lower node, holds its piece by now
    pairs_ = np.empty((count, 2), np.int64)
    cdef long long[:, ::1] pairs = pairs_
    count = row = 0
    last_a = last_b = -1
    with nogil:
        for u in range(n):
            here = _next_place(&g, u, &row)
            for j in range(4):
                v = _forward(&g, here, j)
                if v < 0:
                    continue
                if block[v] != block[u]:
                    a, b = min(piece[u], piece[v]), max(piece[u], piece[v])
                    if a != last_a or b != last_b:  # the same pair again, as along a block's side
                        pairs[count, 0] = last_a = a
                        pairs[count, 1] = last_b = b
                        count += 1
    return piece_, pairs_[:count]


def nearest_members(const index_t[::1] group, const double[:, ::1] points, const double[:, ::1] targets,
                    const unsigned char[::1] allowed=None, const unsigned char[::1] wanted=None):
    """For every group, its node nearest the group's target point (the
    lowest of equals): ``group`` (N,) the group of every node (-1 for none),
    ``points`` (N, 2) the nodes' points, ``targets`` (M, 2) the groups'; with
    ``allowed`` (N,), only the nodes where it is not 0 count. A group
    without such nodes gets -1, and with ``wanted`` (M,) so does every
    group where it is 0 (their nodes' points are not read)."""
    cdef Py_ssize_t n = group.shape[0], m = targets.shape[0], u, g
    if wanted is not None and wanted.shape[0] != m:
        raise ValueError("wanted must hold a flag for each target")
    best_ = np.full(m, -1, np.int64)
    least_ = np.full(m, np.inf)
    cdef long long[::1] best = best_
    cdef double[::1] least = least_
    cdef double dx, dy, d2
    cdef const unsigned char* ok = &allowed[0] if allowed is not None and n else NULL
    cdef const unsigned char* want = &wanted[0] if wanted is not None and m else NULL
    with nogil:
        for u in range(n):  # in node order, so that an equal distance keeps the lower node
            g = group[u]
            if g < 0 or (ok != NULL and not ok[u]) or (want != NULL and not want[g]):
                continue
            dx = points[u, 0] - targets[g, 0]
            dy = points[u, 1] - targets[g, 1]
            d2 = dx * dx + dy * dy
            if d2 < least[g]:
                least[g] = d2
                best[g] = u
    return best_


def region_sums(const index_t[::1] owner, const double[::1] weight, const double[:, :] points, Py_ssize_t k):
    """Over the nodes of each of ``k`` regions (``owner`` (N,), -1 for
    none), the sums of ``weight`` (N,) (None: 1 each) and of ``weight``
    times each coordinate of ``points`` (N, 2) (any strides), in node order,
    as ``np.bincount`` sums the products: (3, k), the masses and moments
    from which the regions' mass centres follow, with no (2, N) array of
    products."""
    sums_ = np.zeros((3, k))
    cdef double[:, ::1] sums = sums_
    cdef Py_ssize_t u, o
    cdef double w
    cdef bint unit = weight is None
    with nogil:
        for u in range(owner.shape[0]):
            o = owner[u]
            if o >= 0:
                w = 1.0 if unit else weight[u]
                sums[0, o] += w
                sums[1, o] += w * points[u, 0]
                sums[2, o] += w * points[u, 1]
    return sums_


cdef inline Py_ssize_t _nearest_robot(double x, double y, const double* robots, Py_ssize_t k) noexcept nogil:
    """Of the ``k`` robots (x, y) at ``robots``, the one nearest (x, y) by
    squared distance, the first of equals."""
    cdef Py_ssize_t j, best = 0
    cdef double dx = x - robots[0], dy = y - robots[1], d, least = dx * dx + dy * dy
    for j in range(1, k):
        dx, dy = x - robots[2 * j], y - robots[2 * j + 1]
        d = dx * dx + dy * dy
        if d < least:
            least, best = d, j
    return best


def euclidean_regions(const int[::1] which, const double[:, :, ::1] corners, const double[:, ::1] points,
                      const double[:, ::1] robots, const double[::1] weight):
    """The Euclidean Lloyd's regions of the robots ``robots`` (K, 2), K > 0:
    the robot nearest every point of ``points`` (N, 2) (the first of
    equals), and :func:`region_sums` of ``weight`` (N,) over them, in one
    pass. Every point lies in the block ``which`` (N,) int32
    whose four corners are ``corners`` (B, 4, 2) and which holds no point
    outside their hull: a block whose corners share their nearest robot
    gives it to all its points (Voronoi regions are convex); the points of
    the others are asked one by one.

    Returns
    -------
    owner : (N,) int64
    sums : (3, K) float
        The masses and moments of the regions, the same floats as
        :func:`region_sums` of ``owner``.
    """
    cdef Py_ssize_t b, i, j, n = points.shape[0], nb = corners.shape[0], k = robots.shape[0]
    cdef long long first, o, current = -1
    cdef double w, m = 0.0, mx = 0.0, my = 0.0
    cdef bint bad = False
    if k == 0:
        raise ValueError("there must be a robot")
    if which.shape[0] != n or weight.shape[0] != n or corners.shape[1] != 4 or corners.shape[2] != 2 \
            or points.shape[1] != 2:
        raise ValueError("which (N,), weight (N,), corners (B, 4, 2) and points (N, 2) must go together")
    block_ = np.empty(nb, np.int64)  # the corners' robot, or -1
    owner_ = np.empty(n, np.int64)
    sums_ = np.zeros((3, k))
    cdef long long[::1] block = block_
    cdef long long[::1] owner = owner_
    cdef double[:, ::1] sums = sums_
    cdef const double* at = &robots[0, 0]
    with nogil:
        for b in range(nb):
            first = _nearest_robot(corners[b, 0, 0], corners[b, 0, 1], at, k)
            for j in range(1, 4):
                if _nearest_robot(corners[b, j, 0], corners[b, j, 1], at, k) != first:
                    first = -1
                    break
            block[b] = first
        for i in range(n):
            if not 0 <= which[i] < nb:
                bad = True
                break
            o = block[which[i]]
            if o < 0:
                o = _nearest_robot(points[i, 0], points[i, 1], at, k)
            owner[i] = o
            if o != current:  # the running sums of the region: in registers while its points follow
                if current >= 0:
                    sums[0, current], sums[1, current], sums[2, current] = m, mx, my
                current, m, mx, my = o, sums[0, o], sums[1, o], sums[2, o]
            w = weight[i]
            m += w
            mx += w * points[i, 0]
            my += w * points[i, 1]
        if current >= 0:
            sums[0, current], sums[1, current], sums[2, current] = m, mx, my
    if bad:
        raise ValueError(f"which must be blocks 0..{nb - 1}")
    return owner_, sums_
