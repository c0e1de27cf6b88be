"""Label images of a free space: its free components and its obstacles.

Shapes: (H, W) the image; n free components; M holes.

Label images are int32 with 0 = blocked or unassigned and 1..n the ids,
except the obstacle labels, where 0 is the obstacle C0 (the outside of the
image and every blocked component touching the image border), 1..M the
holes and -1 the free pixels.
"""

import cv2
import numpy as np

__all__ = ["free_component_labels", "free_components", "obstacle_labels", "padded_obstacles"]


def free_component_labels(free):
    """Label the 4-connected components of the free space, largest first.

    Returns
    -------
    labels : (H, W) int32
        0 on blocked pixels, 1..n the components from the largest down
        (ties in raster order of their first pixel).
    sizes : (n,) int64
    """
    n, lab, areas = _components(free)
    order = np.argsort(-areas, kind="stable")
    remap = np.zeros(n, np.int32)
    remap[order + 1] = np.arange(1, n, dtype=np.int32)
    return remap[lab], areas[order]


def free_components(free):
    """The 4-connected components of the free space, largest first.

    Parameters
    ----------
    free : (H, W) bool

    Returns
    -------
    largest : (H, W) bool
        The largest component (ties go to the one met first in raster order);
        all False if there is no free pixel.
    sizes : (n,) int64
        Pixel counts of the components, largest first.
    """
    _, lab, areas = _components(free)
    if not areas.size:
        return np.zeros(free.shape, bool), areas
    return lab == 1 + int(np.argmax(areas)), -np.sort(-areas)


def _components(free):
    """OpenCV's 4-connected components of the free space: their number plus
    one, the label image (0 blocked, 1..n in raster order of their first
    pixel) and the pixel count of each, (n,) int64."""
    n, lab, stats, _ = cv2.connectedComponentsWithStats(
        np.ascontiguousarray(free, dtype=np.uint8), connectivity=4, ltype=cv2.CV_32S)
    return n, lab, stats[1:, cv2.CC_STAT_AREA].astype(np.int64)


def obstacle_labels(free):
    """Label the obstacles: 8-connected components of blocked pixels.

    Parameters
    ----------
    free : (H, W) bool

    Returns
    -------
    obstacles : (H, W) int32
        0 for C0 (the outside and every component touching the border),
        1..M for the holes in raster order of their first pixel, -1 on free pixels.
    n_obstacles : int
        M + 1.

    Examples
    --------
    >>> free = np.ones((5, 5), bool); free[2, 2] = False
    >>> obstacle_labels(free)[0][2]
    array([-1, -1,  1, -1, -1], dtype=int32)
    """
    padded = padded_obstacles(free)
    return np.ascontiguousarray(padded[1:-1, 1:-1]), int(padded.max()) + 1


def padded_obstacles(free):
    """Obstacle ids on the image padded by a one-pixel blocked frame.

    OpenCV numbers components in raster order of their first pixel, so the
    frame (pixel (0, 0)) is component 1: subtracting one gives C0 = 0, the
    holes 1..M and -1 on free pixels.

    Parameters
    ----------
    free : (H, W) bool

    Returns
    -------
    (H + 2, W + 2) int32
    """
    blocked = np.pad(~free, 1, constant_values=True).view(np.uint8)
    _, lab = cv2.connectedComponents(blocked, connectivity=8, ltype=cv2.CV_32S)
    lab -= 1
    return lab
