# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""The compiled part of :mod:`gvgraster.gvg.cells`.

:func:`label_moments`
    The pixel count and the sums of rows and columns of every label of an
    image, in one pass and no temporaries.
"""

import numpy as np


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
