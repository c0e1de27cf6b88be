# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""The compiled kernels of gvgraster: passes over a CSR graph of millions
of nodes that numpy and scipy can only make with whole-graph temporaries.

:func:`nearest`
    Multi-source Dijkstra (:func:`gvgraster.geodesic.nearest_sources`).
:func:`block_pieces`
    The connected pieces of blocks of nodes, and the pairs of pieces that
    an edge joins (the coarse graph of :func:`gvgraster.baselines._coarsen`).

Every geodesic quantity (J, the regions of geodesic Lloyd) is one pass of
:func:`nearest` over the pixel grid, whose steps have two lengths (r and
r sqrt(2)). So the queue is a ring of buckets of width ``delta``, just below
the shortest step (Dinitz's refinement of Dial's algorithm): a node taken
from the current bucket can only put nodes into later buckets, so every node
in the current bucket is already settled, and nodes are queued and taken in
O(1) instead of through a heap. On the 3.2 million pixels of nav2's
100by100_20 it is several times faster than scipy's ``dijkstra`` with
``min_only=True`` (``tools/bench.py --kernel`` prints the ratio).

The distances are the same floats as scipy's: a node's distance is the least
of ``dist[u] + w`` over its in-neighbours u, whatever order they are taken
in. The owner is defined without ties: of the sources nearest a node, the one
of lowest index.
"""

from libc.math cimport floor, sqrt
from libc.stdlib cimport free, malloc, realloc

import numpy as np

ctypedef fused index_t:
    int
    long long

#: The bucket width is the shortest step times this, so that rounding never
#: puts a node into the bucket of the node it was reached from.
DEF SHRINK = 1.0 - 1e-6


cdef struct Bucket:
    int* nodes
    Py_ssize_t size
    Py_ssize_t capacity


cdef int _push(Bucket* b, int node) noexcept nogil:
    """Append ``node``; -1 when memory runs out."""
    cdef int* grown
    if b.size == b.capacity:
        b.capacity = 2 * b.capacity + 1024
        grown = <int*>realloc(b.nodes, b.capacity * sizeof(int))
        if grown == NULL:
            return -1
        b.nodes = grown
    b.nodes[b.size] = node
    b.size += 1
    return 0


def nearest(const index_t[::1] indptr, const index_t[::1] indices, const double[::1] weights,
            const long long[::1] sources, double shortest, double longest):
    """Distance of every node of a graph (CSR arrays) to the nearest of the
    nodes ``sources`` (K,), and the index into ``sources`` of that one (the
    lowest of equals); ``inf`` and -1 where none is reached.

    ``shortest`` > 0 and ``longest`` bound the weights. The caller checks
    the sources and the bounds.
    """
    cdef Py_ssize_t n = indptr.shape[0] - 1, s, e, i
    cdef double delta = shortest * SHRINK
    cdef Py_ssize_t ring = <Py_ssize_t>(longest / delta) + 2
    dist_ = np.full(n, np.inf)
    owner_ = np.full(n, -1, np.int64)
    settled_ = np.zeros(n, np.uint8)
    cdef double[::1] dist = dist_
    cdef long long[::1] owner = owner_
    cdef unsigned char[::1] settled = settled_
    cdef Bucket* buckets = <Bucket*>malloc(ring * sizeof(Bucket))
    if buckets == NULL:
        raise MemoryError()
    for i in range(ring):
        buckets[i].nodes = NULL
        buckets[i].size = buckets[i].capacity = 0
    cdef Py_ssize_t queued = 0, current = 0
    cdef int u, v, failed = 0
    cdef double d
    cdef long long o
    cdef Bucket* b
    try:
        with nogil:
            for s in range(sources.shape[0]):
                u = <int>sources[s]
                if owner[u] == -1:  # a repeated source keeps its first index
                    dist[u] = 0.0
                    owner[u] = s
                    failed |= _push(&buckets[0], u)
                    queued += 1
            while queued > 0 and not failed:
                b = &buckets[current % ring]
                i = 0
                while i < b.size:  # the bucket does not grow while it is read
                    u = b.nodes[i]
                    i += 1
                    if settled[u]:
                        continue
                    settled[u] = 1
                    o = owner[u]
                    for e in range(indptr[u], indptr[u + 1]):
                        v = <int>indices[e]
                        if settled[v]:
                            continue
                        d = dist[u] + weights[e]
                        if d < dist[v]:
                            dist[v] = d
                            owner[v] = o
                            failed |= _push(&buckets[<Py_ssize_t>floor(d / delta) % ring], v)
                            queued += 1
                        elif d == dist[v] and o < owner[v]:
                            owner[v] = o
                queued -= b.size
                b.size = 0
                current += 1
    finally:
        for i in range(ring):
            free(buckets[i].nodes)
        free(buckets)
    if failed:
        raise MemoryError()
    return dist_, owner_


cdef inline Py_ssize_t _root(long long* parent, Py_ssize_t u) noexcept nogil:
    while parent[u] != u:
        parent[u] = parent[parent[u]]  # path halving
        u = parent[u]
    return u


def block_pieces(const index_t[::1] indptr, const index_t[::1] indices, const int[::1] block):
    """The connected pieces of every block of a symmetric graph's nodes.

    Two nodes are in one piece when a path of edges inside their block joins
    them. Pieces are numbered in the order of their lowest nodes.

    Returns
    -------
    piece : (N,) int64
        Every node's piece.
    pairs : (P, 2) int64
        The pairs (a, b), a < b, of pieces that an edge joins (each pair at
        least once, some more than once).
    """
    cdef Py_ssize_t n = indptr.shape[0] - 1, u, v, e, a, b, m = 0, count = 0
    piece_ = np.arange(n, dtype=np.int64)
    cdef long long[::1] piece = piece_
    cdef long long last_a, last_b
    with nogil:
        for u in range(n):  # union-find; a root is the lowest node of its tree
            for e in range(indptr[u], indptr[u + 1]):
                v = indices[e]
                if v > u and block[v] == block[u]:
                    a, b = _root(&piece[0], u), _root(&piece[0], v)
                    if a < b:
                        piece[b] = a
                    elif b < a:
                        piece[a] = b
        for u in range(n):  # a root comes before the rest of its piece
            if piece[u] == u:
                piece[u] = m
                m += 1
            else:
                piece[u] = piece[piece[u]]  # its parent, a lower node, holds its piece by now
        for u in range(n):
            for e in range(indptr[u], indptr[u + 1]):
                if indices[e] > u and block[indices[e]] != block[u]:
                    count += 1
    pairs_ = np.empty((count, 2), np.int64)
    cdef long long[:, ::1] pairs = pairs_
    count = 0
    last_a = last_b = -1
    with nogil:
        for u in range(n):
            for e in range(indptr[u], indptr[u + 1]):
                v = indices[e]
                if v > u and block[v] != block[u]:
                    a, b = min(piece[u], piece[v]), max(piece[u], piece[v])
                    if a != last_a or b != last_b:  # the same pair again, as along a block's side
                        pairs[count, 0] = last_a = a
                        pairs[count, 1] = last_b = b
                        count += 1
    return piece_, pairs_[:count]


def grid_steps(const int[:, ::1] node, const long long[::1] pixels, double resolution):
    """The CSR arrays (weights, indices, indptr), in scipy's order, of the steps of a pixel grid
    (see :class:`gvgraster.geodesic.Grid`).

    ``node`` (H + 2, W + 2) is the node of every pixel of the image padded
    by one pixel, -1 where not covered; ``pixels`` (N,) the flat index in the
    unpadded image of every node. A node's steps are listed in the order
    right, down, left, up, then the diagonals down-right, down-left,
    up-right, up-left; a diagonal only when both pixels beside it are covered.
    """
    cdef Py_ssize_t n = pixels.shape[0], width = node.shape[1] - 2, i, k, count = 0, r, c
    cdef int[8] dr = [0, 1, 0, -1, 1, 1, -1, -1]
    cdef int[8] dc = [1, 0, -1, 0, 1, -1, 1, -1]
    cdef double[2] length = [resolution, resolution * sqrt(2.0)]
    indptr_ = np.empty(n + 1, np.intc)
    cdef int[::1] indptr = indptr_
    with nogil:
        indptr[0] = 0
        for i in range(n):
            r, c = pixels[i] // width + 1, pixels[i] % width + 1
            for k in range(8):
                if node[r + dr[k], c + dc[k]] >= 0 and (k < 4 or (node[r + dr[k], c] >= 0 and node[r, c + dc[k]] >= 0)):
                    count += 1
            indptr[i + 1] = <int>count
    indices_ = np.empty(count, np.intc)
    weights_ = np.empty(count, np.float64)
    cdef int[::1] indices = indices_
    cdef double[::1] weights = weights_
    count = 0
    with nogil:
        for i in range(n):
            r, c = pixels[i] // width + 1, pixels[i] % width + 1
            for k in range(8):
                if node[r + dr[k], c + dc[k]] >= 0 and (k < 4 or (node[r + dr[k], c] >= 0 and node[r, c + dc[k]] >= 0)):
                    indices[count] = node[r + dr[k], c + dc[k]]
                    weights[count] = length[k >= 4]
                    count += 1
    return weights_, indices_, indptr_


def keep_equal(const int[::1] indptr, const int[::1] indices, const double[::1] weights, const long long[::1] own):
    """The CSR arrays (weights, indices, indptr) of the edges (u, v) of a
    graph with ``own[u] == own[v]``, in their order."""
    cdef Py_ssize_t n = indptr.shape[0] - 1, u, e, count = 0
    new_indptr_ = np.empty(n + 1, np.intc)
    cdef int[::1] new_indptr = new_indptr_
    with nogil:
        new_indptr[0] = 0
        for u in range(n):
            for e in range(indptr[u], indptr[u + 1]):
                count += own[indices[e]] == own[u]
            new_indptr[u + 1] = <int>count
    new_indices_ = np.empty(count, np.intc)
    new_weights_ = np.empty(count, np.float64)
    cdef int[::1] new_indices = new_indices_
    cdef double[::1] new_weights = new_weights_
    count = 0
    with nogil:
        for u in range(n):
            for e in range(indptr[u], indptr[u + 1]):
                if own[indices[e]] == own[u]:
                    new_indices[count] = indices[e]
                    new_weights[count] = weights[e]
                    count += 1
    return new_weights_, new_indices_, new_indptr_
