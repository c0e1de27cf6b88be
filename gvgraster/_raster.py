"""Raster primitives shared by the GVG and cells stages.

Pixels are flat indices into a C-ordered image; N is a number of pixels.
"""

import numpy as np

__all__ = ["CHUNK", "RING", "lookup"]

#: The 8-neighbourhood in ring order: bit k of a neighbourhood code is the
#: neighbour at RING[k] (E, NE, N, NW, W, SW, S, SE).
RING = np.array([(0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0), (1, 1)])
#: Pixels per pass where whole-image temporaries would be large.
CHUNK = 1 << 18


def lookup(sorted_keys, queries):
    """Position of each query in ``sorted_keys``, or -1 where it is absent.

    Parameters
    ----------
    sorted_keys : (N,) int
        Distinct keys in increasing order; at least one.
    queries : int array of any shape

    Returns
    -------
    int array of the shape of ``queries``
    """
    pos = np.minimum(np.searchsorted(sorted_keys, queries), sorted_keys.size - 1)
    return np.where(sorted_keys[pos] == queries, pos, -1)
