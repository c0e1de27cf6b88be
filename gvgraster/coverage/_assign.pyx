# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""The compiled part of :func:`gvgraster.coverage.motion.assign_goals`.

:class:`Matching`
    A least-total-cost perfect matching of a square cost matrix that keeps
    its dual prices, so that it is solved again quickly after entries rise.
"""

from libc.math cimport INFINITY, fabs

import numpy as np


cdef class Matching:
    """A least-total-cost perfect matching of the rows and columns of a
    square (K, K) cost matrix, solved again after some of its entries rise.

    Shortest augmenting paths (Jonker and Volgenant 1987, in Crouse's 2016
    statement, the method of ``scipy.optimize.linear_sum_assignment``) keep
    a price u of every row and v of every column with ``cost - u - v >= 0``
    everywhere and ``= 0`` on the matched pairs, which makes the matching
    one of least total. An entry that rises keeps the first; so a solve
    frees only the rows whose matched entry rose since the last one, and
    augments from them alone: a matrix that changed in a few rows costs a
    few augmenting paths, not a whole solve. If an entry fell below its
    prices, the solve starts afresh. Of matchings of equal total it may
    return another than scipy's.
    """

    cdef readonly Py_ssize_t n
    cdef double[::1] u, v, held, dist
    cdef long long[::1] col_of, row_of, came, todo
    cdef unsigned char[::1] seen_row, seen_col

    def __init__(self, Py_ssize_t n):
        self.n = n
        self.u, self.v, self.held, self.dist = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        self.col_of, self.row_of = np.full(n, -1, np.int64), np.full(n, -1, np.int64)
        self.came, self.todo = np.zeros(n, np.int64), np.zeros(n, np.int64)
        self.seen_row, self.seen_col = np.zeros(n, np.uint8), np.zeros(n, np.uint8)

    def solve(self, const double[:, ::1] cost):
        """(K,) int64 the column matched to every row of ``cost`` (K, K),
        whose entries may be ``inf``; ValueError if no matching of finite
        total exists."""
        cdef Py_ssize_t n = self.n, i, j
        cdef double scale = 0.0
        cdef bint fell = False, ok = True
        if cost.shape[0] != n or cost.shape[1] != n:
            raise ValueError(f"the cost matrix must be ({n}, {n}); got ({cost.shape[0]}, {cost.shape[1]})")
        with nogil:
            for i in range(n):
                j = self.col_of[i]
                if j >= 0 and cost[i, j] != self.held[i]:  # it rose: free the row
                    self.row_of[j], self.col_of[i] = -1, -1
            for i in range(n):
                scale = max(scale, fabs(self.u[i]), fabs(self.v[i]))
            for i in range(n):  # an entry below its prices (it fell, or rounding): afresh
                for j in range(n):
                    if cost[i, j] - self.u[i] - self.v[j] < -1e-9 * (1.0 + scale):
                        fell = True
            if fell:
                for i in range(n):
                    self.u[i], self.v[i], self.col_of[i], self.row_of[i] = 0.0, 0.0, -1, -1
            for i in range(n):
                if self.col_of[i] < 0 and not self._augment(cost, i):
                    ok = False
                    break
        if not ok:
            for i in range(n):  # no prices or matches of a failed solve are kept
                self.u[i], self.v[i], self.col_of[i], self.row_of[i] = 0.0, 0.0, -1, -1
            raise ValueError("the cost matrix has no matching of finite total")
        for i in range(n):
            self.held[i] = cost[i, self.col_of[i]]
        return np.asarray(self.col_of).copy()

    cdef bint _augment(self, const double[:, ::1] cost, Py_ssize_t start) noexcept nogil:
        """Match the free row ``start`` by a shortest augmenting path in the
        reduced costs, and move the prices; False if none is finite."""
        cdef Py_ssize_t n = self.n, m = n, i = start, j, k, at, sink = -1
        cdef double low = 0.0, lowest, r
        for j in range(n):
            self.dist[j], self.todo[j], self.seen_row[j], self.seen_col[j] = INFINITY, j, 0, 0
        while sink < 0:
            self.seen_row[i] = 1
            lowest, at = INFINITY, -1
            for k in range(m):
                j = self.todo[k]
                r = low + cost[i, j] - self.u[i] - self.v[j]
                if r < self.dist[j]:
                    self.came[j], self.dist[j] = i, r
                if self.dist[j] < lowest or (self.dist[j] == lowest and self.row_of[j] < 0):
                    lowest, at = self.dist[j], k
            if at < 0 or lowest == INFINITY:
                return False
            low = lowest
            j = self.todo[at]
            self.seen_col[j] = 1
            m -= 1
            self.todo[at] = self.todo[m]
            if self.row_of[j] < 0:
                sink = j
            else:
                i = self.row_of[j]
        self.u[start] += low
        for i in range(n):
            if self.seen_row[i] and i != start:
                self.u[i] += low - self.dist[self.col_of[i]]
        for j in range(n):
            if self.seen_col[j]:
                self.v[j] -= low - self.dist[j]
        j = sink
        while True:  # flip the path's pairs
            i = self.came[j]
            self.row_of[j] = i
            j, self.col_of[i] = self.col_of[i], j
            if i == start:
                return True
