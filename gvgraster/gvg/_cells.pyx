# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""The compiled part of :mod:`gvgraster.gvg.cells`.

:func:`label_moments`
    The pixel count and the sums of rows and columns of every label of an
    image, in one pass and no temporaries.
:func:`ray_parents`
    Every pixel's parent along its retraction ray, pixel by pixel.
"""

from libc.math cimport fabs, rint, sqrt

import numpy as np

ctypedef fused index_t:
    int
    long long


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


def ray_parents(const index_t[::1] idx, const index_t[::1] feat, const int[::1] sq, const int[::1] near,
                Py_ssize_t width, double tan_22_5):
    """The parents of :func:`gvgraster.gvg.cells._ray_parents`, pixel by
    pixel and with its arithmetic: for f = 1, 1/2, 1/4, ... while ``f d >=
    1.5``, the pixel ``q + rint(f (q - c))`` if it keeps q's nearest
    obstacle, has a larger clearance and keeps c within one pixel of its
    nearest points; else the unit step in the ray's compass direction if
    that pixel is free and higher; else the pixel itself (for the steepest
    ascent)."""
    cdef Py_ssize_t n = idx.shape[0], i
    parent_ = np.empty(n, np.asarray(idx).dtype)
    cdef index_t[::1] parent = parent_
    cdef long long q, p, vr, vc, tr, tc
    cdef int sq_q
    cdef double f, d, ar, ac, reach
    with nogil:
        for i in range(n):
            q = idx[i]
            vr, vc = q // width - feat[i] // width, q % width - feat[i] % width
            sq_q = sq[q]
            d = sqrt(<double>sq_q)
            parent[i] = <index_t>q
            f = 1.0
            while f * d >= 1.5:
                if f == 1.0:
                    tr, tc = vr, vc
                else:
                    tr, tc = <long long>rint(vr * f), <long long>rint(vc * f)
                p = q + tr * width + tc
                reach = sqrt(<double>sq[p]) + 1.0
                if near[p] == near[q] and sq[p] > sq_q and (vr + tr) ** 2 + (vc + tc) ** 2 <= reach * reach:
                    parent[i] = <index_t>p
                    break
                f /= 2
            if parent[i] == q:
                ar, ac = fabs(<double>vr), fabs(<double>vc)
                p = (q + ((vr > 0) - (vr < 0)) * (ar > tan_22_5 * ac) * width
                     + ((vc > 0) - (vc < 0)) * (ac > tan_22_5 * ar))
                if near[p] >= 0 and sq[p] > sq_q:
                    parent[i] = <index_t>p
    return parent_
