# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""The compiled part of :mod:`gvgraster.gvg.band`.

:func:`ridge_band`
    The GVG band of :func:`gvgraster.gvg.band.ridge_band`, in one pass over the
    4-neighbour pairs of an image instead of a dozen image-sized temporaries.
"""

from libc.math cimport fabsf, fmaxf, fminf, sqrtf

import numpy as np


def ridge_band(const unsigned char[:, ::1] free, const int[:, ::1] feature, const int[:, ::1] sqdist,
               const int[::1] contour, const float[::1] arc, const float[::1] lengths, float ratio):
    """:func:`gvgraster.gvg.band.ridge_band` from its arrays: ``free`` (H, W) 0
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
                    if not free[i, j] and not free[i + di[k], j + dj[k]]:
                        continue  # two blocked pixels: no band pixel (and no look-up of their arcs)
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
