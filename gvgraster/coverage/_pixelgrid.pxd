# The pixel grid that the passes of coverage/_geodesic.pyx and the coarse graph of
# coverage/_lloyd.pyx read as it is stored (see coverage/_geodesic.pyx's notes):
# its struct and the inline functions that walk it.

from libc.math cimport sqrt


cdef extern from *:
    """
    /* The 8 steps (row, col) of a pixel grid, orthogonal first. */
    static const int DR[8] = {0, 1, 0, -1, 1, 1, -1, -1};
    static const int DC[8] = {1, 0, -1, 0, 1, -1, 1, -1};
    """
    const int DR[8]
    const int DC[8]


cdef struct PixelGrid:
    const int* node
    const unsigned char* mask  # at a node's place, bit k set where its step k is allowed
    Py_ssize_t stride  # W + 2
    Py_ssize_t width  # W
    Py_ssize_t node_rows  # H + 2
    const long long* pixels
    Py_ssize_t[8] offset  # step k's offset in the padded image
    double[2] length  # orthogonal, diagonal



cdef inline PixelGrid _pixel_grid(const int[:, ::1] node, const unsigned char[:, ::1] mask,
                                   const long long[::1] pixels, double resolution):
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
