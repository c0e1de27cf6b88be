# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""The compiled kernels of gvgraster: passes over graphs of millions of
nodes that numpy and scipy could only make through edge-sized temporaries.

A *pixel grid* (:class:`gvgraster.geodesic.Grid`) is passed as it is stored,
with no edge list: ``node`` (H + 2, W + 2) int32, the node of every pixel of
the image padded by one pixel (-1 where not covered); its *step mask*
``mask`` (H + 2, W + 2) uint8 (:func:`step_mask`); ``pixels`` (N,) the flat
index in the unpadded image of every node; and the resolution r. A node's
steps go to its 8 neighbours, right, down, left, up, then down-right,
down-left, up-right, up-left: an orthogonal step of length r, a diagonal of
r sqrt(2) only when both pixels beside it are covered too, and on a grid
split by ``labels`` (N,) only between nodes of equal label. The step mask
holds at every node's place one bit per step, set where the step is
allowed, so that a pass reads one byte for a node's steps instead of its
neighbours' labels and the pixels beside its diagonals (a pass over the
split grid of 100by100_20 took 1.6x as long as over the whole grid when it
compared labels).

:func:`nearest` (a CSR graph) and :func:`nearest_grid` (a pixel grid)
    Multi-source Dijkstra (:func:`gvgraster.geodesic.nearest_sources`).
:func:`step_mask` and :func:`grid_steps`
    The step mask of a pixel grid, and the CSR arrays of its steps.
:func:`block_pieces`
    The connected pieces of blocks of a pixel grid's nodes, and the pairs of
    pieces that a step joins (the coarse graph of
    :func:`gvgraster.baselines._coarsen`).
:func:`nearest_members` and :func:`region_sums`
    Per group of nodes (a Lloyd region, a coarse piece): the node nearest a
    point, and the sums of mass and of its moments about the origin.
:func:`label_moments`
    The pixel count and the sums of rows and columns of every label of an
    image, in one pass and no temporaries.
:func:`ridge_band`
    The GVG band of :func:`gvgraster.band.ridge_band`, in one pass over the
    4-neighbour pairs of an image instead of a dozen image-sized temporaries.
:func:`frenet_project`
    The Newton steps of the Frenet projection
    (:meth:`gvgraster.frenet.Curve.project`), point by point on the spline's
    polynomial pieces, instead of whole-array B-spline evaluations.

Every geodesic quantity (J, the regions of geodesic Lloyd) is one Dijkstra
pass. Its queue is a ring of buckets of width ``delta``, just below the
shortest step (Dinitz's refinement of Dial's algorithm): a node taken from
the current bucket can only put nodes into later buckets, so every node in
the current bucket is already settled, and nodes are queued and taken in
O(1) instead of through a heap. The pass waits on memory more than on
arithmetic, so its state is one record a node (on a pixel grid, a place of
the padded image, which the step mask gives with no look-up of the
neighbour's node): a neighbour's distance, owner and settled flag are one
cache line, not three. ``tools/bench.py --kernel`` compares it with scipy's
``dijkstra(min_only=True)``.

The distances are the same floats as scipy's: a node's distance is the least
of ``dist[u] + w`` over its in-neighbours u, whatever order they are taken
in. The owner is defined without ties: of the sources nearest a node, the one
of lowest index.
"""

from libc.float cimport DBL_MIN
from libc.math cimport INFINITY, fabsf, fmaxf, fminf, fmod, hypot, sqrt, sqrtf
from libc.stdlib cimport calloc, free, malloc, realloc

import numpy as np

# The bucket width is the shortest step times this, so that rounding never
# puts a node into the bucket of the node it was reached from.
cdef double SHRINK = 1.0 - 1e-6

# The 8 steps (row, col) of a pixel grid, orthogonal first.
cdef int DR[8]
cdef int DC[8]
DR[:] = [0, 1, 0, -1, 1, 1, -1, -1]
DC[:] = [1, 0, -1, 0, 1, -1, 1, -1]


cdef extern from *:
    """
    #if defined(__GNUC__) || defined(__clang__)
    #define GVG_PREFETCH(p) __builtin_prefetch(p)
    #else
    #define GVG_PREFETCH(p) ((void)0)
    #endif
    """
    void _prefetch "GVG_PREFETCH"(const void* p) nogil


cdef struct PixelGrid:
    const int* node
    const unsigned char* mask  # at a node's place, bit k set where its step k is allowed
    Py_ssize_t stride  # W + 2
    Py_ssize_t width  # W
    Py_ssize_t node_rows  # H + 2
    const long long* pixels
    Py_ssize_t[8] offset  # step k's offset in the padded image
    double[2] length  # orthogonal, diagonal


cdef PixelGrid _pixel_grid(const int[:, ::1] node, const unsigned char[:, ::1] mask, const long long[::1] pixels,
                           double resolution):
    cdef PixelGrid g
    cdef int k
    g.node = &node[0, 0]
    g.mask = &mask[0, 0] if mask is not None else NULL
    g.stride = node.shape[1]
    g.width = node.shape[1] - 2
    g.node_rows = node.shape[0]
    g.pixels = &pixels[0]
    for k in range(8):
        g.offset[k] = DR[k] * g.stride + DC[k]
    g.length[0] = resolution
    g.length[1] = resolution * sqrt(2.0)
    return g


cdef inline Py_ssize_t _place(const PixelGrid* g, Py_ssize_t u) noexcept nogil:
    """The flat index of node ``u`` in the padded image."""
    cdef long long p = g.pixels[u]
    return (p // g.width + 1) * g.stride + p % g.width + 1


cdef inline Py_ssize_t _next_place(const PixelGrid* g, Py_ssize_t u, Py_ssize_t* row) noexcept nogil:
    """:func:`_place` of node ``u`` for a loop over the nodes in order, with
    no division: ``row`` (0 before the first node) is moved on to the node's
    image row."""
    cdef long long p = g.pixels[u]
    while p >= (row[0] + 1) * g.width:
        row[0] += 1
    return p + 2 * row[0] + g.stride + 1  # (row + 1) (W + 2) + (p - row W) + 1


cdef inline int _steps(const PixelGrid* g, Py_ssize_t here, int* to, int* at, double* length) noexcept nogil:
    """The steps from the node at ``here`` in the padded image (as the grid's
    step mask allows them): their nodes, their places there and their
    lengths, and how many."""
    cdef int k, count = 0
    cdef unsigned int bits = g.mask[here]
    cdef Py_ssize_t there
    for k in range(8):
        if bits >> k & 1:
            there = here + g.offset[k]
            to[count] = g.node[there]
            at[count] = <int>there
            length[count] = g.length[k >= 4]
            count += 1
    return count


def step_mask(const int[:, ::1] node, const long long[::1] pixels, const long long[::1] labels, bint sides=False):
    """The step mask of a pixel grid (see the module notes), N > 0: (H + 2,
    W + 2) uint8, at every node's place bit k set where its step k is
    allowed (k in the order of the module notes), 0 elsewhere. With
    ``sides``, a diagonal step of a split grid also needs both pixels beside
    it of the node's label (else of any)."""
    cdef PixelGrid g = _pixel_grid(node, None, pixels, 1.0)
    mask_ = np.zeros((node.shape[0], node.shape[1]), np.uint8)
    cdef unsigned char[:, ::1] mask_view = mask_
    cdef unsigned char* mask = &mask_view[0, 0]
    cdef const long long* label = &labels[0] if labels is not None else NULL
    cdef Py_ssize_t u, here, row = 0
    cdef int k, v
    cdef unsigned int bits
    with nogil:
        for u in range(pixels.shape[0]):
            here = _next_place(&g, u, &row)
            bits = 0
            for k in range(8):
                v = g.node[here + g.offset[k]]
                if v < 0:
                    continue
                if k >= 4 and (g.node[here + DR[k] * g.stride] < 0 or g.node[here + DC[k]] < 0):
                    continue
                if label != NULL and label[v] != label[u]:
                    continue
                if sides and label != NULL and k >= 4 and (label[g.node[here + DR[k] * g.stride]] != label[u]
                                                           or label[g.node[here + DC[k]]] != label[u]):
                    continue
                bits |= 1u << k
            mask[here] = <unsigned char>bits
    return mask_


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


cdef struct Place:
    double dist
    int owner
    unsigned char settled


cdef struct Pass:
    Place* at  # a record per node (a CSR graph) or per place of the padded image (a pixel grid)
    bint owned  # whether the pass allocated ``at`` (else the caller's, reused from pass to pass)
    Bucket* buckets
    Py_ssize_t mask  # the ring has mask + 1 buckets, a power of 2
    double per_bucket  # 1 / the bucket width
    Py_ssize_t queued
    int failed


cdef Pass _open_pass(Py_ssize_t records, double shortest, double longest, Place* at, bint initialise) except *:
    """A pass of ``records`` records and its ring of buckets for steps of
    [shortest, longest]: the bucket width just below ``shortest``, and
    enough buckets that a step never wraps round to the bucket being read.
    The records are ``at`` (NULL: allocated here); with ``initialise`` they
    are set to none reached yet."""
    cdef Pass s
    cdef Py_ssize_t ring = 1, i
    s.per_bucket = 1.0 / (shortest * SHRINK)
    while ring < <Py_ssize_t>(longest * s.per_bucket) + 2:
        ring *= 2
    s.mask = ring - 1
    s.queued = s.failed = 0
    s.owned = at == NULL
    s.at = <Place*>malloc(max(records, 1) * sizeof(Place)) if s.owned else at
    s.buckets = <Bucket*>calloc(ring, sizeof(Bucket))  # empty buckets
    if s.at == NULL or s.buckets == NULL:
        if s.owned:
            free(s.at)
        free(s.buckets)
        raise MemoryError()
    if initialise:
        with nogil:
            for i in range(records):
                s.at[i].dist = INFINITY
                s.at[i].owner = -1
                s.at[i].settled = 0
    return s


cdef void _close_pass(Pass* s) noexcept nogil:
    cdef Py_ssize_t i
    for i in range(s.mask + 1):
        free(s.buckets[i].nodes)
    free(s.buckets)
    if s.owned:
        free(s.at)


cdef inline void _source(Pass* s, Py_ssize_t item, int index) noexcept nogil:
    """Start at record ``item``, the source ``index`` (a repeated source
    keeps its first index)."""
    if s.at[item].owner == -1:
        s.at[item].dist = 0.0
        s.at[item].owner = index
        s.failed |= _push(&s.buckets[0], <int>item)
        s.queued += 1


cdef inline void _reach(Pass* s, Py_ssize_t item, double d, int o) noexcept nogil:
    """Reach record ``item`` at distance ``d`` from source ``o``."""
    cdef Place* p = &s.at[item]
    if p.settled:
        return
    if d < p.dist:
        p.dist = d
        p.owner = o
        s.failed |= _push(&s.buckets[<Py_ssize_t>(d * s.per_bucket) & s.mask], <int>item)
        s.queued += 1
    elif d == p.dist and o < p.owner:
        p.owner = o


cdef _dijkstra(Py_ssize_t n, const int* indptr, const int* indices, const double* weights,
               const long long[::1] sources, double shortest, double longest):
    """The Dijkstra pass over a CSR graph, a record a node."""
    dist_ = np.empty(n)
    owner_ = np.empty(n, np.int64)
    cdef double[::1] dist_out = dist_
    cdef long long[::1] owner_out = owner_
    cdef Pass s = _open_pass(n, shortest, longest, NULL, True)
    cdef Py_ssize_t i, e, current = 0
    cdef int u, o
    cdef double du
    cdef Bucket* b
    try:
        with nogil:
            for i in range(sources.shape[0]):
                _source(&s, sources[i], <int>i)
            while s.queued > 0 and not s.failed:
                b = &s.buckets[current & s.mask]
                i = 0
                while i < b.size:  # no node goes into the bucket that is being read
                    u = b.nodes[i]
                    i += 1
                    if s.at[u].settled:
                        continue
                    s.at[u].settled = 1
                    du, o = s.at[u].dist, s.at[u].owner
                    for e in range(indptr[u], indptr[u + 1]):
                        _reach(&s, indices[e], du + weights[e], o)
                s.queued -= b.size
                b.size = 0
                current += 1
            if not s.failed:
                for i in range(n):
                    dist_out[i] = s.at[i].dist
                    owner_out[i] = s.at[i].owner
    finally:
        _close_pass(&s)
    if s.failed:
        raise MemoryError()
    return dist_, owner_


cdef _dijkstra_grid(const PixelGrid* grid, Py_ssize_t n, const long long[::1] sources, Place* records,
                    bint clean, dist_, owner_):
    """The Dijkstra pass over a pixel grid, its ``records`` by place in the
    padded image (16 bytes: distance, owner, settled), so that a step reads
    its neighbour's record at the place the step mask gives, in one cache
    line and with no look-up of the neighbour's node first; the distances
    and owners are then read out in node order (into ``dist_`` and
    ``owner_`` if given, else new arrays), and the records left clean (none
    reached) for the next pass, on this grid or any of the same image."""
    dist_ = np.empty(n) if dist_ is None else dist_
    owner_ = np.empty(n, np.int64) if owner_ is None else owner_
    cdef double[::1] dist_out = dist_
    cdef long long[::1] owner_out = owner_
    cdef Pass s = _open_pass(grid.node_rows * grid.stride, grid.length[0], grid.length[1], records, not clean)
    cdef Py_ssize_t i, j, current = 0, here, there, u, row = 0
    cdef int k, o
    cdef unsigned int bits
    cdef double du
    cdef Bucket* b
    cdef Place* p
    try:
        with nogil:
            for i in range(sources.shape[0]):
                _source(&s, _place(grid, sources[i]), <int>i)
            while s.queued > 0 and not s.failed:
                b = &s.buckets[current & s.mask]
                i = 0
                while i < b.size:  # no place goes into the bucket that is being read
                    here = b.nodes[i]
                    if i + 8 < b.size:  # the pass waits on memory: ask for the rows of the place 8 ahead
                        there = b.nodes[i + 8]
                        for j in range(-1, 2):
                            _prefetch(&s.at[there + j * grid.stride - 1])
                            _prefetch(&s.at[there + j * grid.stride + 1])
                        _prefetch(&grid.mask[there])
                    i += 1
                    p = &s.at[here]
                    if p.settled:
                        continue
                    p.settled = 1
                    bits, du, o = grid.mask[here], p.dist, p.owner
                    for k in range(8):
                        if bits >> k & 1:
                            _reach(&s, here + grid.offset[k], du + grid.length[k >= 4], o)
                s.queued -= b.size
                b.size = 0
                current += 1
            if not s.failed:
                for u in range(n):  # only nodes' places are reached: the records are clean again after
                    here = _next_place(grid, u, &row)
                    p = &s.at[here]
                    dist_out[u] = p.dist
                    owner_out[u] = p.owner
                    p.dist = INFINITY
                    p.owner = -1
                    p.settled = 0
    finally:
        _close_pass(&s)
    if s.failed:
        raise MemoryError()
    return dist_, owner_


def nearest(const int[::1] indptr, const int[::1] indices, const double[::1] weights,
            const long long[::1] sources, double shortest, double longest):
    """Distance of every node of a CSR graph to the nearest of the nodes
    ``sources`` (K,), and the index into ``sources`` of that one (the lowest
    of equals); ``inf`` and -1 where none is reached.

    ``shortest`` > 0 and ``longest`` bound the weights. The caller checks
    the sources and the bounds.
    """
    cdef Py_ssize_t n = indptr.shape[0] - 1
    if indices.shape[0] == 0:
        return _dijkstra(n, &indptr[0], NULL, NULL, sources, 1.0, 1.0)
    return _dijkstra(n, &indptr[0], &indices[0], &weights[0], sources, shortest, longest)


RECORD_BYTES = sizeof(Place)


def nearest_grid(const int[:, ::1] node, const unsigned char[:, ::1] mask, const long long[::1] pixels,
                 double resolution, const long long[::1] sources, unsigned char[::1] records, bint clean,
                 dist=None, owner=None):
    """:func:`nearest` on a pixel grid (see the module notes), N > 0, with
    ``records`` for its state: ``RECORD_BYTES`` bytes for every place of the
    padded image, as a previous pass on a grid of the same image left them
    if ``clean``, else any bytes. A pass that returns leaves them clean; one
    that raises, not. Reused from pass to pass, they are not faulted in
    again (64 MB on 100by100_20, in a third of a second on a cold page of
    this machine). The results go into ``dist`` (N,) float64 and ``owner``
    (N,) int64 if given."""
    cdef PixelGrid g = _pixel_grid(node, mask, pixels, resolution)
    cdef Py_ssize_t n = pixels.shape[0]
    if records.shape[0] != node.shape[0] * node.shape[1] * sizeof(Place):
        raise ValueError(f"records must be {node.shape[0] * node.shape[1] * sizeof(Place)} bytes")
    if (dist is None) != (owner is None) or dist is not None and not (dist.shape == (n,) and owner.shape == (n,)):
        raise ValueError(f"dist and owner must both be given, of {n} nodes")
    return _dijkstra_grid(&g, n, sources, <Place*>&records[0], clean, dist, owner)


cdef inline void _log_reach(Pass* s, Bucket* touched, Py_ssize_t item, double d) noexcept nogil:
    """:func:`_reach` for :func:`grid_route`, whose records carry flags in
    ``settled`` (bit 0 settled, bit 1 a target) and whose places first
    reached are logged in ``touched``, to be cleaned at the end."""
    cdef Place* p = &s.at[item]
    if p.settled & 1:
        return
    if d < p.dist:
        if p.dist == INFINITY:
            s.failed |= _push(touched, <int>item)
        p.dist = d
        p.owner = 0
        s.failed |= _push(&s.buckets[<Py_ssize_t>(d * s.per_bucket) & s.mask], <int>item)
        s.queued += 1


cdef Py_ssize_t _walk_back(const PixelGrid* g, const Place* at, Py_ssize_t here, Bucket* path) noexcept nogil:
    """The places of a shortest path from the source to the settled place
    ``here``, from ``here`` back (appended to ``path``): each step goes to a
    settled neighbour whose distance plus the step is the place's own, the
    same sum that set it, in the order of the steps. -1 when memory runs out."""
    cdef int k
    cdef Py_ssize_t there, count = 0
    cdef unsigned int bits
    cdef bint moved
    if _push(path, <int>here):
        return -1
    while at[here].dist > 0.0 and count < g.node_rows * g.stride:
        bits = g.mask[here]
        moved = False
        for k in range(8):
            if bits >> k & 1:
                there = here + g.offset[k]
                if at[there].settled & 1 and at[there].dist + g.length[k >= 4] == at[here].dist:
                    here = there
                    moved = True
                    break
        if not moved:  # cannot happen: a settled place's distance is such a sum
            return -1
        if _push(path, <int>here):
            return -1
        count += 1
    return count + 1


def grid_route(const int[:, ::1] node, const unsigned char[:, ::1] mask, const long long[::1] pixels,
               double resolution, long long source, const long long[::1] targets, long long until,
               unsigned char[::1] records, bint clean):
    """Shortest paths on a pixel grid (see the module notes) from the node
    ``source`` to the nodes ``targets`` (M,), by one Dijkstra pass that
    stops once the target ``until`` (an index into ``targets``; -1: every
    target) is settled, at the end of its bucket.

    ``records`` are as :func:`nearest_grid` takes them (``clean``, or set
    here); they are left clean, and only the places the pass reached are
    touched, so that a short route costs little on a large grid.

    Returns
    -------
    dist : (M,) float
        The distance of every target settled, ``inf`` for the others.
    bound : float
        No unsettled target is nearer than this (``inf``: none can be reached).
    paths : list of (P,) int64 or None
        The nodes of a shortest path from ``source`` to every settled
        target, both included (of equal paths, the one that takes the
        first step of the module notes' order at every node, walking back
        from the target).
    """
    cdef PixelGrid g = _pixel_grid(node, mask, pixels, resolution)
    cdef Py_ssize_t m = targets.shape[0], i, j, here, current = 0, distinct = 0, found = 0, size, count
    if records.shape[0] != node.shape[0] * node.shape[1] * sizeof(Place):
        raise ValueError(f"records must be {node.shape[0] * node.shape[1] * sizeof(Place)} bytes")
    if not (0 <= source < pixels.shape[0]) or (m and not (0 <= np.min(targets) and np.max(targets) < pixels.shape[0])):
        raise ValueError(f"source and targets must be nodes 0..{pixels.shape[0] - 1}")
    if not -1 <= until < m:
        raise ValueError(f"until must be -1 or an index into the {m} targets")
    cdef Pass s = _open_pass(g.node_rows * g.stride, g.length[0], g.length[1], <Place*>&records[0], not clean)
    cdef Bucket touched
    cdef Bucket walk
    touched.nodes = walk.nodes = NULL
    touched.size = touched.capacity = walk.size = walk.capacity = 0
    cdef Py_ssize_t until_place = _place(&g, targets[until]) if until >= 0 else -1
    cdef bint stop = False
    cdef unsigned int bits
    cdef int k
    cdef double du, bound = INFINITY
    cdef Bucket* b
    cdef Place* p
    dist_ = np.full(m, np.inf)
    cdef double[::1] dist = dist_
    ends_ = np.full(m, -1, np.int64)  # the place of each settled target
    cdef long long[::1] ends = ends_
    cdef long long[::1] path
    try:
        with nogil:
            for j in range(m):  # flag the targets (a place once)
                here = _place(&g, targets[j])
                if not s.at[here].settled & 2:
                    s.at[here].settled |= 2
                    distinct += 1
                    s.failed |= _push(&touched, <int>here)
            here = _place(&g, source)
            s.failed |= _push(&touched, <int>here)
            _source(&s, here, 0)
            while s.queued > 0 and not s.failed:
                b = &s.buckets[current & s.mask]
                i = 0
                while i < b.size:
                    here = b.nodes[i]
                    i += 1
                    p = &s.at[here]
                    if p.settled & 1:
                        continue
                    p.settled |= 1
                    if p.settled & 2:
                        found += 1
                        stop = stop or here == until_place or (until_place < 0 and found == distinct)
                    bits, du = g.mask[here], p.dist
                    for k in range(8):
                        if bits >> k & 1:
                            _log_reach(&s, &touched, here + g.offset[k], du + g.length[k >= 4])
                s.queued -= b.size
                b.size = 0
                current += 1
                if stop:
                    bound = current / s.per_bucket  # every place nearer is settled
                    break
            if not s.failed:
                for j in range(m):
                    here = _place(&g, targets[j])
                    if s.at[here].settled & 1:
                        dist[j] = s.at[here].dist
                        ends[j] = here
        paths = [None] * m
        for j in range(m):
            if ends[j] < 0 or s.failed:
                continue
            walk.size = 0
            with nogil:
                count = _walk_back(&g, s.at, ends[j], &walk)
            if count < 0:
                s.failed = 1
                break
            path_ = np.empty(count, np.int64)
            path = path_
            for i in range(count):
                path[count - 1 - i] = g.node[walk.nodes[i]]
            paths[j] = path_
    finally:
        with nogil:
            for i in range(touched.size):  # clean again: only what the pass reached
                p = &s.at[touched.nodes[i]]
                p.dist = INFINITY
                p.owner = -1
                p.settled = 0
        free(touched.nodes)
        free(walk.nodes)
        _close_pass(&s)
    if s.failed:
        raise MemoryError()
    return dist_, bound, paths


def grid_steps(const int[:, ::1] node, const unsigned char[:, ::1] mask, const long long[::1] pixels,
               double resolution):
    """The CSR arrays (weights, indices, indptr), in scipy's order, of the
    steps of a pixel grid (see the module notes), N > 0; a node's steps in
    the order of the module notes."""
    cdef PixelGrid g = _pixel_grid(node, mask, pixels, resolution)
    cdef Py_ssize_t n = pixels.shape[0], u, count = 0
    cdef int j, k
    cdef int[8] to
    cdef int[8] at
    cdef double[8] length
    indptr_ = np.empty(n + 1, np.intc)
    cdef int[::1] indptr = indptr_
    with nogil:
        indptr[0] = 0
        for u in range(n):
            count += _steps(&g, _place(&g, u), to, at, length)
            indptr[u + 1] = <int>count
    indices_ = np.empty(count, np.intc)
    weights_ = np.empty(count, np.float64)
    cdef int[::1] indices = indices_
    cdef double[::1] weights = weights_
    with nogil:
        for u in range(n):
            k = _steps(&g, _place(&g, u), to, at, length)
            for j in range(k):
                indices[indptr[u] + j] = to[j]
                weights[indptr[u] + j] = length[j]
    return weights_, indices_, indptr_


cdef inline Py_ssize_t _root(long long* parent, Py_ssize_t u) noexcept nogil:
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
    piece : (N,) int64
        Every node's piece.
    pairs : (P, 2) int64
        The pairs (a, b), a < b, of pieces that a step joins (each pair at
        least once, some more than once).
    """
    cdef PixelGrid g = _pixel_grid(node, mask, pixels, 1.0)
    cdef Py_ssize_t n = pixels.shape[0], u, a, b, m = 0, count = 0, row = 0, here
    cdef Py_ssize_t height = g.node_rows - 2, across = (g.width + side - 1) // side  # blocks in a row
    cdef int j, v
    piece_ = np.arange(n, dtype=np.int64)
    cdef long long[::1] piece = piece_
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


def nearest_members(const long long[::1] group, const double[:, ::1] points, const double[:, ::1] targets,
                    const unsigned char[::1] allowed=None):
    """For every group, its node nearest the group's target point (the
    lowest of equals): ``group`` (N,) the group of every node (-1 for none),
    ``points`` (N, 2) the nodes' points, ``targets`` (M, 2) the groups'; with
    ``allowed`` (N,), only the nodes where it is not 0 count. A group
    without such nodes gets -1."""
    cdef Py_ssize_t n = group.shape[0], m = targets.shape[0], u, g
    best_ = np.full(m, -1, np.int64)
    least_ = np.full(m, np.inf)
    cdef long long[::1] best = best_
    cdef double[::1] least = least_
    cdef double dx, dy, d2
    cdef const unsigned char* ok = &allowed[0] if allowed is not None and n else NULL
    with nogil:
        for u in range(n):  # in node order, so that an equal distance keeps the lower node
            g = group[u]
            if g < 0 or (ok != NULL and not ok[u]):
                continue
            dx = points[u, 0] - targets[g, 0]
            dy = points[u, 1] - targets[g, 1]
            d2 = dx * dx + dy * dy
            if d2 < least[g]:
                least[g] = d2
                best[g] = u
    return best_


def region_sums(const long long[::1] owner, const double[::1] weight, const double[:, :] points, Py_ssize_t k):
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


def ridge_band(const unsigned char[:, ::1] free, const int[:, ::1] feature, const int[:, ::1] sqdist,
               const int[::1] contour, const float[::1] arc, const float[::1] lengths, float ratio):
    """:func:`gvgraster.band.ridge_band` from its arrays: ``free`` (H, W) 0
    or 1, ``feature`` (H, W) the flat nearest blocked pixel, ``sqdist`` (H, W)
    the squared distance to it, and of every flat pixel its ``contour`` (-1
    for none) and ``arc``, and of every contour its length. In float32, as
    numpy computes it there: (H, W) uint8, 1 on the band."""
    cdef Py_ssize_t height = free.shape[0], width = free.shape[1], i, j, k
    band_ = np.zeros((height, width), np.uint8)
    cdef unsigned char[:, ::1] band = band_
    cdef Py_ssize_t[2] di
    cdef Py_ssize_t[2] dj
    di[:] = [0, 1]
    dj[:] = [1, 0]
    cdef int ca, cb, fa, fb
    cdef float gap, clear
    cdef bint wide
    with nogil:
        for i in range(height):
            for j in range(width):
                fa = feature[i, j]
                ca = contour[fa]
                for k in range(2):  # the pairs (i, j) with its right and its lower neighbour
                    if i + di[k] >= height or j + dj[k] >= width:
                        continue
                    fb = feature[i + di[k], j + dj[k]]
                    cb = contour[fb]
                    wide = ca != cb
                    if not wide:
                        gap = fabsf(arc[fa] - arc[fb])
                        gap = fminf(gap, lengths[ca if ca > 0 else 0] - gap)
                        clear = sqrtf(<float>(sqdist[i, j] if free[i, j] else sqdist[i + di[k], j + dj[k]]))
                        wide = gap > ratio * fmaxf(clear, 1.0)
                    if wide:
                        band[i, j] |= free[i, j]
                        band[i + di[k], j + dj[k]] |= free[i + di[k], j + dj[k]]
    return band_


def label_moments(const int[:, ::1] labels, Py_ssize_t k):
    """(k, 3) the pixel count and the sums of the rows and of the columns of
    each label 1..k of ``labels`` (H, W) (row 0 for label 1; 0 and labels
    above k left out), summed in raster order as ``np.bincount`` sums them."""
    out_ = np.zeros((k + 1, 3))
    cdef double[:, ::1] out = out_
    cdef Py_ssize_t i, j
    cdef int c
    with nogil:
        for i in range(labels.shape[0]):
            for j in range(labels.shape[1]):
                c = labels[i, j]
                if 0 < c <= k:
                    out[c, 0] += 1.0
                    out[c, 1] += i
                    out[c, 2] += j
    return out_[1:]


cdef inline Py_ssize_t _seek(const double* xs, Py_ssize_t m, double x, Py_ssize_t at) noexcept nogil:
    """The interval j of increasing ``xs`` (m > 1) with xs[j] <= x < xs[j + 1],
    clamped to 0..m - 2: walked to from ``at`` (the answer for a point near
    x), by halving when it is far."""
    cdef Py_ssize_t lo, hi, mid, steps = 0
    at = min(max(at, 0), m - 2)
    while steps < 16:
        if at > 0 and xs[at] > x:
            at -= 1
        elif at < m - 2 and xs[at + 1] <= x:
            at += 1
        else:
            return at
        steps += 1
    lo, hi = 0, m - 1  # xs[lo] <= x < xs[hi], or the ends
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xs[mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo


cdef inline double _mod(double x, double period) noexcept nogil:
    """``x % period`` as numpy takes it for period > 0 (the sign of the period)."""
    cdef double m = fmod(x, period)
    return m + period if m < 0.0 else m


cdef inline double _wrap(double s, double length, bint closed) noexcept nogil:
    """:meth:`gvgraster.frenet.Curve.wrap` of one arc length."""
    cdef double w
    if closed:
        w = _mod(s, length)
        return 0.0 if w >= length else w
    return min(max(s, 0.0), length)


cdef struct Spline:
    const double* breaks  # (L + 1,) the knot intervals' ends
    const double* coef  # (L, 4, 2) each interval's power basis: (u - breaks[j])^3, ^2, ^1, ^0
    Py_ssize_t pieces  # L
    bint curved  # degree >= 2
    const double* s_samples  # the arc-length table
    const double* u_samples
    Py_ssize_t samples


cdef inline void _frame_at(const Spline* c, double s, Py_ssize_t* hint, Py_ssize_t* piece, double* point,
                           double* tangent, double* kappa) noexcept nogil:
    """gamma(s), tau(s) and kappa(s) as :meth:`gvgraster.frenet.Curve.evaluate`
    gives them: s (in [0, L]) to the spline's u through the table (``np.interp``;
    on a loop too, u then lies in the spline's base period), then Horner on
    the piece of u. ``hint`` and ``piece`` hold the last table
    interval and piece of the point, where the search for the next starts."""
    cdef Py_ssize_t j = _seek(c.s_samples, c.samples, s, hint[0])
    cdef double u, du, speed
    cdef const double* a
    cdef double v[2]
    cdef double d1[2]
    cdef double d2[2]
    cdef int axis
    hint[0] = j
    if s <= c.s_samples[0]:
        u = c.u_samples[0]
    elif s >= c.s_samples[c.samples - 1]:
        u = c.u_samples[c.samples - 1]
    elif s == c.s_samples[j]:
        u = c.u_samples[j]
    else:
        u = (c.u_samples[j + 1] - c.u_samples[j]) / (c.s_samples[j + 1] - c.s_samples[j]) * (s - c.s_samples[j]) \
            + c.u_samples[j]
    j = _seek(c.breaks, c.pieces + 1, u, piece[0])
    piece[0] = j
    du = u - c.breaks[j]
    a = &c.coef[8 * j]
    for axis in range(2):
        v[axis] = ((a[axis] * du + a[2 + axis]) * du + a[4 + axis]) * du + a[6 + axis]
        d1[axis] = (3.0 * a[axis] * du + 2.0 * a[2 + axis]) * du + a[4 + axis]
        d2[axis] = 6.0 * a[axis] * du + 2.0 * a[2 + axis]
    speed = max(hypot(d1[0], d1[1]), DBL_MIN)
    point[0], point[1] = v[0], v[1]
    tangent[0], tangent[1] = d1[0] / speed, d1[1] / speed
    kappa[0] = (d1[1] * d2[0] - d1[0] * d2[1]) / (speed * speed * speed) if c.curved else 0.0


def frenet_project(const double[::1] breaks, const double[:, :, ::1] coef, bint closed, bint curved, double length,
                   const double[::1] s_samples, const double[::1] u_samples, const double[:, ::1] q,
                   const double[::1] start, const long long[::1] hint, const double[::1] off,
                   const double[::1] lo, const double[::1] hi, int steps):
    """The Newton steps of :meth:`gvgraster.frenet.Curve.project`, point by
    point: from arc length ``start + off`` (Q,) (``start`` that of the table
    sample ``hint``), ``steps`` steps on ``(q - gamma(s)) . tau(s) = 0``
    with the offset kept in ``[lo, hi]``, then (s, r) there. The curve is
    the spline of its power basis (``breaks``, ``coef`` (L, 4, 2); degree
    >= 2 when ``curved``) read through the arc-length table."""
    cdef Spline c
    c.breaks, c.coef, c.pieces, c.curved = &breaks[0], &coef[0, 0, 0], coef.shape[0], curved
    c.s_samples, c.u_samples, c.samples = &s_samples[0], &u_samples[0], s_samples.shape[0]
    cdef Py_ssize_t nq = q.shape[0], i, at, piece = 0
    cdef int step
    s_ = np.empty(nq)
    r_ = np.empty(nq)
    cdef double[::1] s_out = s_
    cdef double[::1] r_out = r_
    cdef double point[2]
    cdef double tangent[2]
    cdef double kappa, dx, dy, r, x
    with nogil:
        for i in range(nq):
            x = off[i]
            at = hint[i]
            for step in range(steps):
                _frame_at(&c, _wrap(start[i] + x, length, closed), &at, &piece, point, tangent, &kappa)
                dx, dy = q[i, 0] - point[0], q[i, 1] - point[1]
                r = dx * tangent[1] - dy * tangent[0]  # v = (tau_y, -tau_x)
                x = min(max(x + (dx * tangent[0] + dy * tangent[1]) / max(1.0 - r * kappa, 0.1), lo[i]), hi[i])
            s_out[i] = _wrap(start[i] + x, length, closed)
            _frame_at(&c, s_out[i], &at, &piece, point, tangent, &kappa)
            r_out[i] = (q[i, 0] - point[0]) * tangent[1] - (q[i, 1] - point[1]) * tangent[0]
    return s_, r_
