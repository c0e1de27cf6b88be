# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""The compiled passes of :mod:`gvgraster.coverage.geodesic`: Dijkstra over
graphs of millions of nodes, which scipy could only make through edge-sized
temporaries.


A *pixel grid* (:class:`gvgraster.coverage.geodesic.Grid`) is passed as it is stored,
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
neighbours' labels and the pixels beside its diagonals.

:func:`nearest` (a CSR graph) and :func:`nearest_grid` (a pixel grid)
    Multi-source Dijkstra (:func:`gvgraster.coverage.geodesic.nearest_sources`).
:func:`nearest_again`
    The pass of :func:`nearest` made again after some sources moved, from
    the last one's distances and owners: it redoes only what they change
    (the coarse steps of geodesic Lloyd, where a step moves some robots).
:func:`grid_route`
    A single-source pass that stops at the goals asked for, and the paths
    to them.
:func:`step_mask` and :func:`grid_steps`
    The step mask of a pixel grid, and the CSR arrays of its steps.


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

from libc.math cimport INFINITY
from libc.stdlib cimport calloc, free, malloc, qsort, realloc
from libc.string cimport memset

import numpy as np

from gvgraster.coverage._pixelgrid cimport DC, DR, PixelGrid, _next_place, _pixel_grid, _place, _steps

# The bucket width is the shortest step times this, so that rounding never
# puts a node into the bucket of the node it was reached from.
cdef double SHRINK = 1.0 - 1e-6


cdef extern from *:
    """
    #if defined(__GNUC__) || defined(__clang__)
    #define GVG_PREFETCH(p) __builtin_prefetch(p)
    #else
    #define GVG_PREFETCH(p) ((void)0)
    #endif
    """
    void _prefetch "GVG_PREFETCH"(const void* p) nogil



def step_mask(const int[:, ::1] node, const long long[::1] pixels, const int[::1] labels, bint sides=False):
    """The step mask of a pixel grid (see the module notes), N > 0: (H + 2,
    W + 2) uint8, at every node's place bit k set where its step k is
    allowed (k in the order of the module notes), 0 elsewhere. With
    ``sides``, a diagonal step of a split grid also needs both pixels beside
    it of the node's label (else of any)."""
    cdef PixelGrid g = _pixel_grid(node, None, pixels, 1.0)
    mask_ = np.zeros((node.shape[0], node.shape[1]), np.uint8)
    cdef unsigned char[:, ::1] mask_view = mask_
    cdef unsigned char* mask = &mask_view[0, 0]
    cdef const int* label = &labels[0] if labels is not None else NULL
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


cdef struct Place:  # zero bytes: none reached yet
    double dist  # where reached
    int owner  # the source's index + 1 where reached, else 0
    unsigned char settled


cdef struct Pass:
    Place* at  # a record per node (a CSR graph) or per place of the padded image (a pixel grid)
    bint owned  # whether the pass allocated ``at`` (else the caller's, reused from pass to pass)
    Bucket* buckets
    Py_ssize_t mask  # the ring has mask + 1 buckets, a power of 2
    double per_bucket  # 1 / the bucket width
    Py_ssize_t queued
    int failed


cdef Pass _open_pass(Py_ssize_t records, double shortest, double longest, Place* at) except *:
    """A pass of ``records`` records and its ring of buckets for steps of
    [shortest, longest]: the bucket width just below ``shortest``, and
    enough buckets that a step never wraps round to the bucket being read.
    The records are ``at``, or (NULL) allocated here, none reached."""
    cdef Pass s
    cdef Py_ssize_t ring = 1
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
    if s.owned:  # set here, in order: fresh pages faulted in by the pass itself cost more
        with nogil:
            memset(s.at, 0, max(records, 1) * sizeof(Place))
    return s


cdef void _clear_nodes(const PixelGrid* grid, Py_ssize_t n, Place* at) noexcept nogil:
    """Set the records of the ``n`` nodes' places to none reached, in
    order: the only places a pass on the grid reads (its steps join nodes),
    so that the others' pages are never touched."""
    cdef Py_ssize_t u, row = 0
    for u in range(n):
        memset(&at[_next_place(grid, u, &row)], 0, sizeof(Place))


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
    if s.at[item].owner == 0:
        s.at[item].dist = 0.0
        s.at[item].owner = index + 1
        s.failed |= _push(&s.buckets[0], <int>item)
        s.queued += 1


cdef inline void _reach(Pass* s, Py_ssize_t item, double d, int o) noexcept nogil:
    """Reach record ``item`` at distance ``d`` from source ``o`` (its
    index + 1)."""
    cdef Place* p = &s.at[item]
    if p.settled:
        return
    if p.owner == 0 or d < p.dist:
        p.dist = d
        p.owner = o
        s.failed |= _push(&s.buckets[<Py_ssize_t>(d * s.per_bucket) & s.mask], <int>item)
        s.queued += 1
    elif d == p.dist and o < p.owner:
        p.owner = o


cdef inline void _reach_again(Pass* s, Py_ssize_t item, double d, int o) noexcept nogil:
    """:func:`_reach` for :func:`nearest_again`, whose unsettled records may
    hold a value from the last pass: queued again on every gain, owner ties
    included (that record's neighbours learn of it only from its turn)."""
    cdef Place* p = &s.at[item]
    if p.settled:
        return
    if p.owner == 0 or d < p.dist or (d == p.dist and o < p.owner):
        p.dist = d
        p.owner = o
        s.failed |= _push(&s.buckets[<Py_ssize_t>(d * s.per_bucket) & s.mask], <int>item)
        s.queued += 1


cdef inline void _settle_bucket(Pass* s, Bucket* b, const int* indptr, const int* indices, const double* weights,
                                bint again) noexcept nogil:
    """Settle the nodes of bucket ``b`` of a pass over a CSR graph in turn
    (no node goes into the bucket that is being read), each reaching its
    neighbours (by :func:`_reach_again` in :func:`nearest_again`'s pass),
    and empty it."""
    cdef Py_ssize_t i = 0, e
    cdef int u, o
    cdef double du
    while i < b.size:
        u = b.nodes[i]
        i += 1
        if s.at[u].settled:
            continue
        s.at[u].settled = 1
        du, o = s.at[u].dist, s.at[u].owner
        for e in range(indptr[u], indptr[u + 1]):
            if again:
                _reach_again(s, indices[e], du + weights[e], o)
            else:
                _reach(s, indices[e], du + weights[e], o)
    s.queued -= b.size
    b.size = 0


cdef inline void _read_out(const Pass* s, Py_ssize_t n, double* dist, int* owner) noexcept nogil:
    """Every node's distance and owner (index) from its record: ``inf`` and -1 where unreached."""
    cdef Py_ssize_t i
    for i in range(n):
        dist[i] = s.at[i].dist if s.at[i].owner else INFINITY
        owner[i] = s.at[i].owner - 1


cdef _dijkstra(Py_ssize_t n, const int* indptr, const int* indices, const double* weights,
               const long long[::1] sources, double shortest, double longest):
    """The Dijkstra pass over a CSR graph, a record a node."""
    dist_ = np.empty(n)
    owner_ = np.empty(n, np.intc)
    cdef double[::1] dist_out = dist_
    cdef int[::1] owner_out = owner_
    cdef Pass s = _open_pass(n, shortest, longest, NULL)
    cdef Py_ssize_t i, current = 0
    try:
        with nogil:
            for i in range(sources.shape[0]):
                _source(&s, sources[i], <int>i)
            while s.queued > 0 and not s.failed:
                _settle_bucket(&s, &s.buckets[current & s.mask], indptr, indices, weights, False)
                current += 1
            if not s.failed:
                _read_out(&s, n, &dist_out[0], &owner_out[0])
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
    owner_ = np.empty(n, np.intc) if owner_ is None else owner_
    cdef double[::1] dist_out = dist_
    cdef int[::1] owner_out = owner_
    cdef Pass s = _open_pass(grid.node_rows * grid.stride, grid.length[0], grid.length[1], records)
    cdef Py_ssize_t i, j, current = 0, here, there, u, row = 0
    cdef int k, o
    cdef unsigned int bits
    cdef double du
    cdef Bucket* b
    cdef Place* p
    try:
        with nogil:
            if not clean:
                _clear_nodes(grid, n, s.at)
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
                    dist_out[u] = p.dist if p.owner else INFINITY
                    owner_out[u] = p.owner - 1
                    p.dist = 0.0
                    p.owner = 0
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


cdef struct Seed:
    Py_ssize_t bucket
    int node


cdef int _by_bucket(const void* a, const void* b) noexcept nogil:
    cdef Py_ssize_t x = (<const Seed*>a).bucket, y = (<const Seed*>b).bucket
    return (x > y) - (x < y)


def nearest_again(const int[::1] indptr, const int[::1] indices, const double[::1] weights,
                  const long long[::1] sources, const unsigned char[::1] moved, double[::1] dist, int[::1] owner,
                  double shortest, double longest):
    """:func:`nearest` for the sources ``sources`` (K,), made from ``dist``
    and ``owner`` (N,), what it gave for sources that differ from these
    only where ``moved`` (K,) is not 0; both updated in place to what it
    gives for ``sources``: the same floats and owners. N > 0 and an edge.

    A node whose source stayed keeps its distance and owner unless a source
    that moved now reaches it first (a node's distance and owner depend only
    on those of its neighbours); the nodes of the sources that moved start
    unreached. The pass starts from the sources and from every kept node
    beside an unreached one, each taken in its bucket's turn, and reaches
    only what changes: far less than the whole graph when few sources move.
    """
    cdef Py_ssize_t n = indptr.shape[0] - 1, k = sources.shape[0]
    cdef Pass s = _open_pass(n, shortest, longest, NULL)
    cdef unsigned char* state = <unsigned char*>calloc(max(n, 1), 1)  # 1 unreached here, 2 a seed
    cdef Seed* seeds = <Seed*>malloc(max(n + k, 1) * sizeof(Seed))
    cdef Py_ssize_t i, e, u, count = 0, next_seed = 0, current = 0
    try:
        if state == NULL or seeds == NULL:
            raise MemoryError()
        with nogil:
            for i in range(n):  # the nodes of the sources that stayed keep what they had
                if owner[i] >= 0 and not moved[owner[i]]:
                    s.at[i].dist, s.at[i].owner = dist[i], owner[i] + 1
                else:
                    state[i] = 1
            for i in range(k):
                u = sources[i]
                if s.at[u].owner == 0 or s.at[u].dist > 0.0 or i + 1 < s.at[u].owner:
                    s.at[u].dist, s.at[u].owner = 0.0, <int>i + 1
                if not state[u] & 2:
                    state[u] |= 2
                    seeds[count].bucket, seeds[count].node = 0, <int>u
                    count += 1
            for i in range(n):  # kept nodes beside an unreached one: they reach it in their turn
                if state[i] & 1:
                    for e in range(indptr[i], indptr[i + 1]):
                        u = indices[e]
                        if not state[u] and s.at[u].owner:
                            state[u] = 2
                            seeds[count].bucket, seeds[count].node = <Py_ssize_t>(s.at[u].dist * s.per_bucket), <int>u
                            count += 1
            qsort(seeds, count, sizeof(Seed), _by_bucket)
            while not s.failed:
                if s.queued == 0:
                    if next_seed == count:
                        break
                    current = max(current, seeds[next_seed].bucket)
                while next_seed < count and seeds[next_seed].bucket == current:
                    s.failed |= _push(&s.buckets[current & s.mask], seeds[next_seed].node)
                    s.queued += 1
                    next_seed += 1
                _settle_bucket(&s, &s.buckets[current & s.mask], &indptr[0], &indices[0], &weights[0], True)
                current += 1
            if not s.failed:
                _read_out(&s, n, &dist[0], &owner[0])
    finally:
        _close_pass(&s)
        free(state)
        free(seeds)
    if s.failed:
        raise MemoryError()


RECORD_BYTES = sizeof(Place)


def nearest_grid(const int[:, ::1] node, const unsigned char[:, ::1] mask, const long long[::1] pixels,
                 double resolution, const long long[::1] sources, unsigned char[::1] records, bint clean,
                 dist=None, owner=None):
    """:func:`nearest` on a pixel grid (see the module notes), N > 0, with
    ``records`` for its state: ``RECORD_BYTES`` bytes for every place of the
    padded image, clean (the nodes' records zero bytes, as a previous pass
    on a grid of the same nodes leaves them) if ``clean``, else any bytes:
    then the nodes' records are set first, and no other place is ever read
    or written, so that the pages of places off the grid are never faulted
    in. A pass that returns leaves them clean; one that raises, not. Reused
    from pass to pass, they are not faulted in again
    (:class:`gvgraster.coverage.geodesic.Workspace`). The results go into
    ``dist`` (N,) float64 and ``owner`` (N,) int32 if given."""
    cdef PixelGrid g = _pixel_grid(node, mask, pixels, resolution)
    cdef Py_ssize_t n = pixels.shape[0]
    if records.shape[0] != node.shape[0] * node.shape[1] * sizeof(Place):
        raise ValueError(f"records must be {node.shape[0] * node.shape[1] * sizeof(Place)} bytes")
    if (dist is None) != (owner is None) or dist is not None and not (dist.shape == (n,) and owner.shape == (n,)):
        raise ValueError(f"dist and owner must both be given, of {n} nodes")
    return _dijkstra_grid(&g, n, sources, <Place*>&records[0], clean, dist, owner)


cdef inline void _log_reach(Pass* s, Bucket* touched, Py_ssize_t item, double d, double key) noexcept nogil:
    """:func:`_reach` for :func:`grid_route`, whose records carry flags in
    ``settled`` (bit 0 settled, bit 1 a target), whose places first reached
    are logged in ``touched``, to be cleaned at the end, and whose queue is
    ordered by ``key`` (the distance plus the aim's estimate)."""
    cdef Place* p = &s.at[item]
    if p.settled & 1:
        return
    if p.owner == 0 or d < p.dist:
        if p.owner == 0:
            s.failed |= _push(touched, <int>item)
        p.dist = d
        p.owner = 1
        s.failed |= _push(&s.buckets[<Py_ssize_t>(key * s.per_bucket) & s.mask], <int>item)
        s.queued += 1


# grid_route's aim at its goal keeps this share of the grid's own distance
# (below) as its estimate: every step then raises the key by at least
# AIM_SLACK times its length, more than a bucket.
cdef double AIM_SLACK = 1.0 / 256.0


cdef inline double _octile(const PixelGrid* g, Py_ssize_t row, Py_ssize_t col, Py_ssize_t goal_row,
                           Py_ssize_t goal_col) noexcept nogil:
    """The grid's distance from (row, col) to the goal's place with no pixel
    left out: a lower bound of every route's, which a step changes by no
    more than its own length."""
    cdef Py_ssize_t dr = row - goal_row if row > goal_row else goal_row - row
    cdef Py_ssize_t dc = col - goal_col if col > goal_col else goal_col - col
    if dr < dc:
        dr, dc = dc, dr
    return (dr - dc) * g.length[0] + dc * g.length[1]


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
    ``source`` to the nodes ``targets`` (M,): with ``until`` -1, by one
    Dijkstra pass that stops once every target is settled; else by one A*
    pass that aims at the target ``until`` (an index into ``targets``) and
    stops once it is settled, at the end of its bucket.

    ``records`` are as :func:`nearest_grid` takes them (``clean``, or set
    here); they are left clean, and only the places the pass reached are
    touched, so that a short route costs little on a large grid.

    Returns
    -------
    dist : (M,) float
        The distance of every target settled, ``inf`` for the others.
    low : (M,) float
        A lower bound of every target's distance: ``dist`` where settled,
        ``inf`` where no route reaches it.
    paths : list of (P,) int64 or None
        The nodes of a shortest path from ``source`` to every settled
        target, both included (of equal paths, the one that takes the
        first step of the module notes' order at every node, walking back
        from the target).

    Notes
    -----
    The A* pass orders its queue by ``d + (1 - AIM_SLACK) h``, with ``h``
    the distance to the aim on the grid without walls (octile). That
    estimate never exceeds the rest of a route and a step changes it by at
    most its own length, so a step raises the key by at least ``AIM_SLACK``
    times its length: with buckets just narrower than that, a place is
    taken after every neighbour that is nearer the source by the step
    between them, as in Dijkstra's pass. Every settled place then holds the
    same float as Dijkstra's, and the walk back from a settled target, which
    visits only such neighbours, the same path: the aim changes only which
    places are settled, the places whose key is below the goal's bucket's
    end ``L`` (a place's key is its distance at the aim). An unsettled target
    ``t`` is no nearer than ``L - (1 - AIM_SLACK) h(t)``.
    """
    cdef PixelGrid g = _pixel_grid(node, mask, pixels, resolution)
    cdef Py_ssize_t m = targets.shape[0], i, j, here, current, distinct = 0, found = 0, count
    if records.shape[0] != node.shape[0] * node.shape[1] * sizeof(Place):
        raise ValueError(f"records must be {node.shape[0] * node.shape[1] * sizeof(Place)} bytes")
    if not (0 <= source < pixels.shape[0]) or (m and not (0 <= np.min(targets) and np.max(targets) < pixels.shape[0])):
        raise ValueError(f"source and targets must be nodes 0..{pixels.shape[0] - 1}")
    if not -1 <= until < m:
        raise ValueError(f"until must be -1 or an index into the {m} targets")
    cdef Py_ssize_t until_place = _place(&g, targets[until]) if until >= 0 else -1
    # the aim's share of the estimate, and the bucket width's share of the shortest step
    cdef double aim = 1.0 - AIM_SLACK if until >= 0 else 0.0
    cdef double share = AIM_SLACK if until >= 0 else 1.0
    cdef Py_ssize_t goal_row = until_place // g.stride, goal_col = until_place % g.stride
    cdef Py_ssize_t row, col
    cdef Pass s = _open_pass(g.node_rows * g.stride, share * g.length[0], (1.0 + aim) * g.length[1],
                             <Place*>&records[0])
    cdef Bucket touched
    cdef Bucket walk
    touched.nodes = walk.nodes = NULL
    touched.size = touched.capacity = walk.size = walk.capacity = 0
    cdef bint stop = False
    cdef unsigned int bits
    cdef int k
    cdef double du, key, level = INFINITY
    cdef Bucket* b
    cdef Place* p
    dist_ = np.full(m, np.inf)
    cdef double[::1] dist = dist_
    low_ = np.full(m, np.inf)
    cdef double[::1] low = low_
    ends_ = np.full(m, -1, np.int64)  # the place of each settled target
    cdef long long[::1] ends = ends_
    cdef long long[::1] path
    try:
        with nogil:
            if not clean:
                _clear_nodes(&g, pixels.shape[0], s.at)
            for j in range(m):  # flag the targets (a place once)
                here = _place(&g, targets[j])
                if not s.at[here].settled & 2:
                    s.at[here].settled |= 2
                    distinct += 1
                    s.failed |= _push(&touched, <int>here)
            here = _place(&g, source)
            s.failed |= _push(&touched, <int>here)
            key = aim * _octile(&g, here // g.stride, here % g.stride, goal_row, goal_col) if until >= 0 else 0.0
            current = <Py_ssize_t>(key * s.per_bucket)
            s.at[here].dist = 0.0
            s.at[here].owner = 1
            s.failed |= _push(&s.buckets[current & s.mask], <int>here)
            s.queued += 1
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
                    if until < 0:
                        for k in range(8):
                            if bits >> k & 1:
                                key = du + g.length[k >= 4]
                                _log_reach(&s, &touched, here + g.offset[k], key, key)
                    else:
                        row, col = here // g.stride, here % g.stride
                        for k in range(8):
                            if bits >> k & 1:
                                key = du + g.length[k >= 4]
                                _log_reach(&s, &touched, here + g.offset[k], key,
                                           key + aim * _octile(&g, row + DR[k], col + DC[k], goal_row, goal_col))
                s.queued -= b.size
                b.size = 0
                current += 1
                if stop:
                    # every place of a key below this is settled (less a margin for its rounding)
                    level = current / s.per_bucket * (1.0 - 1e-12)
                    break
            if not s.failed:
                for j in range(m):
                    here = _place(&g, targets[j])
                    if s.at[here].settled & 1:
                        dist[j] = low[j] = s.at[here].dist
                        ends[j] = here
                    elif level < INFINITY:
                        low[j] = max(0.0, level - aim * _octile(&g, here // g.stride, here % g.stride,
                                                                 goal_row, goal_col))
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
                p.dist = 0.0
                p.owner = 0
                p.settled = 0
        free(touched.nodes)
        free(walk.nodes)
        _close_pass(&s)
    if s.failed:
        raise MemoryError()
    return dist_, low_, paths


cdef inline int _step_of(int dr, int dc) noexcept nogil:
    """The step (module notes' order) of the unit move (dr, dc) != (0, 0)."""
    cdef int k
    for k in range(8):
        if DR[k] == dr and DC[k] == dc:
            return k
    return -1


cdef inline bint _run_clear(const PixelGrid* g, Py_ssize_t* here, int k, Py_ssize_t count) noexcept nogil:
    """Whether ``count`` steps ``k`` from ``here`` are all allowed (``here``
    moved on to where they end)."""
    cdef Py_ssize_t i
    for i in range(count):
        if not g.mask[here[0]] >> k & 1:
            return False
        here[0] += g.offset[k]
    return True


def octile_bends(const int[:, ::1] node, const unsigned char[:, ::1] mask, const long long[::1] pixels,
                 const long long[::1] sources, const long long[::1] targets):
    """Which of the two shortest paths of one bend from every node of
    ``sources`` (M,) to the node of ``targets`` (M,) the grid's steps allow,
    where the grid without walls has them (no other is shorter): (M,) int8,
    1 where the diagonal run first and then the straight one, else 2 where
    the straight run first, else 0."""
    cdef PixelGrid g = _pixel_grid(node, mask, pixels, 1.0)
    cdef Py_ssize_t m = sources.shape[0], j, here, a, b, dr, dc
    cdef int diagonal, straight
    if targets.shape[0] != m:
        raise ValueError("sources and targets must be of one length")
    if m and not (0 <= min(np.min(sources), np.min(targets))
                  and max(np.max(sources), np.max(targets)) < pixels.shape[0]):
        raise ValueError(f"sources and targets must be nodes 0..{pixels.shape[0] - 1}")
    which_ = np.zeros(m, np.int8)
    cdef signed char[::1] which = which_
    with nogil:
        for j in range(m):
            dr = pixels[targets[j]] // g.width - pixels[sources[j]] // g.width
            dc = pixels[targets[j]] % g.width - pixels[sources[j]] % g.width
            a, b = (dr if dr > 0 else -dr), (dc if dc > 0 else -dc)
            diagonal = _step_of((dr > 0) - (dr < 0), (dc > 0) - (dc < 0)) if a and b else 0
            straight = _step_of((dr > 0) - (dr < 0), 0) if a > b else _step_of(0, (dc > 0) - (dc < 0))
            if a < b:
                a, b = b, a
            here = _place(&g, sources[j])
            if _run_clear(&g, &here, diagonal, b) and _run_clear(&g, &here, straight, a - b):
                which[j] = 1
                continue
            here = _place(&g, sources[j])
            if _run_clear(&g, &here, straight, a - b) and _run_clear(&g, &here, diagonal, b):
                which[j] = 2
    return which_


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
