"""The GVG band: the free pixels the GVG curves are thinned from.

Three criteria mark them, on the image padded by a one-pixel blocked frame:

* :func:`strict_band`, the paper's: the nearest obstacle of a free pixel
  differs from a 4-neighbour's;
* :func:`ridge_band`, added under ``criterion="auto"``: the ridges of one
  obstacle, where the nearest boundary points of two 4-neighbours lie far
  apart along the boundary;
* :func:`principal_axis`, the fallback for a free space without any ridge
  (a disc): its longest axis of inertia.

Shapes: (H, W) the padded image. The arrays, named as everywhere in the
GVG stage:

``free_p`` : (H, W) bool
    The free pixels.
``near_p`` : (H, W) int32
    Nearest obstacle of every free pixel, -1 on blocked pixels.
``obstacles_p`` : (H, W) int32
    Obstacle id of every blocked pixel, -1 on free pixels.
``feature_flat`` : (H, W) int32
    Flat index of the nearest blocked pixel of every pixel.
``sqdist`` : (H, W) int32
    Squared distance to it, in pixels.

Each criterion returns an (H, W) bool band.
"""

import cv2
import numpy as np

from gvgraster._raster import CHUNK
from gvgraster.gvg import _band

__all__ = ["principal_axis", "ridge_band", "strict_band"]

# the horizontal and the vertical 4-neighbour pairs of an image, as slices
_PAIRS = (((slice(None), slice(None, -1)), (slice(None), slice(1, None))),
          ((slice(None, -1), slice(None)), (slice(1, None), slice(None))))


def strict_band(free_p, near_p, obstacles_p):
    """Free pixels whose nearest obstacle differs from a 4-neighbour's.

    The neighbour's obstacle is a free neighbour's nearest obstacle, or a
    blocked neighbour's own (so that a one-pixel gap between two obstacles,
    equidistant to both, is band).
    """
    band = np.zeros_like(free_p)
    step = max(1, CHUNK // free_p.shape[1])
    for top in range(0, free_p.shape[0], step):  # a few rows at a time: small temporaries
        rows = slice(top, top + step + 1)  # one row of overlap for the vertical pairs
        free, out = free_p[rows], band[rows]
        key = np.maximum(near_p[rows], obstacles_p[rows])  # each is -1 where the other is set
        for a, b in _PAIRS:
            change = key[a] != key[b]
            out[a] |= change & free[a]
            out[b] |= change & free[b]
    return band


def _boundary_arcs(obstacles_p):
    """Where every boundary pixel lies along the obstacle boundaries.

    Returns ``contour`` (int32, -1 off the boundaries), ``arc`` (float32,
    arc length from the contour's start, in pixels) and ``lengths`` (float64,
    one per contour). The boundaries are OpenCV's 8-connected contours of the
    blocked pixels; the contour that runs round the outside of the padded
    frame (it faces no free pixel) is written first, so that the contours
    facing the free space win where a pixel lies on two.
    """
    blocked = (obstacles_p >= 0).view(np.uint8)
    contours, _ = cv2.findContours(blocked, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    height, width = blocked.shape
    contour = np.full(blocked.size, -1, np.int32)
    arc = np.zeros(blocked.size, np.float32)
    lengths = np.zeros(len(contours))

    def outside(c):
        xy = c.reshape(-1, 2)
        return xy[:, 0].min() == 0 and xy[:, 1].min() == 0 and xy[:, 0].max() == width - 1 \
            and xy[:, 1].max() == height - 1

    order = sorted(range(len(contours)), key=lambda k: not outside(contours[k]))
    for k in order:  # a loop over contours
        xy = contours[k].reshape(-1, 2)
        step = np.hypot(*np.diff(np.r_[xy, xy[:1]], axis=0).T)
        lengths[k] = step.sum()
        flat = xy[:, 1] * width + xy[:, 0]
        contour[flat] = k
        arc[flat] = np.r_[0.0, np.cumsum(step[:-1])]
    return contour, arc, lengths


def ridge_band(free_p, obstacles_p, feature_flat, sqdist, ratio):
    """Free pixels on a ridge of the clearance between two parts of one
    obstacle boundary.

    The nearest boundary pixels of the pixel and of a 4-neighbour (a blocked
    neighbour is its own nearest pixel: one-pixel doors) lie farther apart
    along the boundary than ``ratio`` times the clearance (a right-angle
    corner's spur has 2; the two sides of a door, a room or a corridor have
    far more). Nearest pixels on two different contours always count (two
    walls of one obstacle around a hole).
    """
    contour, arc, lengths = _boundary_arcs(obstacles_p)
    # the gaps and the clearances in float32, in one pass over the pairs
    band = _band.ridge_band(free_p.view(np.uint8), feature_flat, sqdist, contour, arc,
                            lengths.astype(np.float32), ratio)
    return band.view(bool)


def principal_axis(free_p):
    """The free pixels on the longest axis of inertia through the centroid of
    the free space (within the free pixels' 8-connected run through the
    centroid): the roadmap of a free space without any ridge, such as a disc.
    All False with fewer than three free pixels or a blocked centroid.
    """
    rows, cols = np.nonzero(free_p)
    if rows.size < 3:
        return np.zeros_like(free_p)
    centre = np.array([rows.mean(), cols.mean()])
    cov = np.cov(np.stack([rows, cols]))
    axis = np.linalg.eigh(cov)[1][:, -1]
    reach = np.hypot(*free_p.shape)
    t = np.arange(-reach, reach + 0.5, 0.5)
    pts = np.rint(centre[None, :] + t[:, None] * axis[None, :]).astype(int)
    inside = (pts[:, 0] >= 0) & (pts[:, 0] < free_p.shape[0]) & (pts[:, 1] >= 0) & (pts[:, 1] < free_p.shape[1])
    ok = inside.copy()
    ok[inside] = free_p[pts[inside, 0], pts[inside, 1]]
    mid = int(np.argmin(np.abs(t)))
    band = np.zeros_like(free_p)
    if not ok[mid]:
        return band
    lo = mid - int(np.argmin(ok[mid::-1])) + 1 if not ok[:mid + 1].all() else 0
    hi = mid + int(np.argmin(ok[mid:])) if not ok[mid:].all() else ok.size
    run = pts[lo:hi]
    band[run[:, 0], run[:, 1]] = True
    return band
