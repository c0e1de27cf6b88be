"""Raster primitives shared by the stages.

Pixels are flat indices into a C-ordered image; N is a number of pixels.
"""

import numpy as np

__all__ = ["CHUNK", "RING", "bounding_box", "lookup", "segments_clear"]

#: The 8-neighbourhood in ring order: bit k of a neighbourhood code is the
#: neighbour at RING[k] (E, NE, N, NW, W, SW, S, SE).
RING = np.array([(0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0), (1, 1)])
#: Pixels per pass where whole-image temporaries would be large.
CHUNK = 1 << 18

# A segment "touches" a pixel whose square, widened by this (pixels), it meets:
# grazing a corner or a side counts, also through the rounding of world
# coordinates (pixel centres computed from world points are whole numbers
# only to about 1e-12).
_TOUCH = 1e-9

# The 3 x 3 neighbourhood of a pixel.
_NEAR = np.stack(np.meshgrid([-1, 0, 1], [-1, 0, 1], indexing="ij"), axis=-1).reshape(-1, 2)


def bounding_box(mask, pad=0, relative=0.0):
    """The (rows, cols) slices of the bounding box of the True pixels of
    ``mask`` (H, W), widened on every side by ``pad`` pixels or ``relative``
    times its longer extent (the larger; as far as the image goes); None
    where no pixel is True."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if not rows.size:
        return None
    pad = max(pad, int(relative * max(rows[-1] - rows[0], cols[-1] - cols[0])))
    return (slice(max(rows[0] - pad, 0), min(rows[-1] + pad + 1, mask.shape[0])),
            slice(max(cols[0] - pad, 0), min(cols[-1] + pad + 1, mask.shape[1])))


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


def segments_clear(mask: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether each straight segment ``a[i] -> b[i]`` stays on the pixels of
    ``mask`` (H, W): every pixel whose square the segment touches (a side or
    a corner grazed counts) is True in it.

    Parameters
    ----------
    mask : (H, W) bool
    a, b : (M, 2) float
        Fractional pixel (row, col) of the ends (pixel centres are whole
        numbers; pixel (r, c) is the square [r - 0.5, r + 0.5] x
        [c - 0.5, c + 0.5]).

    Returns
    -------
    (M,) bool

    Notes
    -----
    A segment is sampled every half pixel; every pixel its squares meet
    lies in the 3 x 3 neighbourhood of a sample's pixel, and each of those
    is tested exactly against the segment (the slab test). O(total length).

    Examples
    --------
    >>> mask = np.ones((3, 3), bool); mask[1, 1] = False
    >>> segments_clear(mask, np.array([[0.0, 0], [0, 0]]), np.array([[0.0, 2], [2, 2]])).tolist()
    [True, False]
    """
    a = np.asarray(a, float).reshape(-1, 2)
    b = np.asarray(b, float).reshape(-1, 2)
    m = len(a)
    if m == 0:
        return np.zeros(0, bool)
    n = np.ceil(np.hypot(*(b - a).T) / 0.5).astype(np.int64) + 1
    seg = np.repeat(np.arange(m), n)
    first = np.repeat(np.cumsum(n) - n, n)
    f = (np.arange(seg.size) - first) / np.repeat(np.maximum(n - 1, 1), n)
    samples = a[seg] + f[:, None] * (b - a)[seg]
    pixel = (np.floor(samples + 0.5).astype(np.int64)[:, None, :] + _NEAR).reshape(-1, 2)
    seg = np.repeat(seg, len(_NEAR))
    touch = _touches(a[seg], b[seg], pixel)
    height, width = mask.shape
    inside = (pixel[:, 0] >= 0) & (pixel[:, 0] < height) & (pixel[:, 1] >= 0) & (pixel[:, 1] < width)
    good = inside & mask[np.clip(pixel[:, 0], 0, height - 1), np.clip(pixel[:, 1], 0, width - 1)]
    clear = np.ones(m, bool)
    clear[seg[touch & ~good]] = False
    return clear


def _touches(a, b, pixel):
    """Whether the segment a -> b meets the square of ``pixel`` widened by
    ``_TOUCH`` (the slab test, (Q,) segments against (Q,) pixels)."""
    enter = np.zeros(len(a))
    leave = np.ones(len(a))
    for k in range(2):
        d = b[:, k] - a[:, k]
        lo = pixel[:, k] - 0.5 - _TOUCH - a[:, k]
        hi = pixel[:, k] + 0.5 + _TOUCH - a[:, k]
        flat = d == 0
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = lo / d, hi / d
        near, far = np.minimum(t1, t2), np.maximum(t1, t2)
        within = (lo <= 0) & (hi >= 0)
        near = np.where(flat, np.where(within, -np.inf, np.inf), near)
        far = np.where(flat, np.where(within, np.inf, -np.inf), far)
        enter = np.maximum(enter, near)
        leave = np.minimum(leave, far)
    return enter <= leave
