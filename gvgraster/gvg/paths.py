"""Shortest paths through passable pixels, and the bridges that carry a GVG
edge across a junction cluster to its node pixel.

Shapes: N pixels of a path.
"""

import numpy as np
from skimage.graph import route_through_array

__all__ = ["bridge", "free_path"]


def free_path(passable, a, b, shape):
    """Shortest 8-connected path of passable pixels from a to b.

    It is searched in a box around them that grows until the path is found,
    at last the whole image.

    Parameters
    ----------
    passable : callable
        ``passable(box)`` gives the bool mask of a box (a pair of slices).
    a, b : (2,) int
        (row, col) of the two ends.
    shape : (int, int)
        The image's shape.

    Returns
    -------
    (N, 2) int
        The path's (row, col) from ``a`` to ``b``, both included.

    Raises
    ------
    ValueError
        If no passable path joins them.
    """
    boxes = [_around(a, b, margin) for margin in (2, 8, 32)]
    for rows, cols in boxes + [_around(a, b, max(shape))]:
        cost = np.where(passable((rows, cols)), 1.0, np.inf)
        try:
            path, _ = route_through_array(cost, (a[0] - rows.start, a[1] - cols.start),
                                          (b[0] - rows.start, b[1] - cols.start),
                                          fully_connected=True, geometric=True)
        except ValueError:  # no path inside this box
            continue
        return np.asarray(path) + [rows.start, cols.start]
    raise ValueError(f"no passable path from pixel {tuple(a)} to {tuple(b)}")


def _around(a, b, margin):
    """The box of the pixels a and b, widened by ``margin`` (clipped at 0)."""
    return (slice(max(min(a[0], b[0]) - margin, 0), max(a[0], b[0]) + margin + 1),
            slice(max(min(a[1], b[1]) - margin, 0), max(a[1], b[1]) + margin + 1))


def bridge(free_flat, width, a, b):
    """Pixels strictly between pixels a and b (flat indices), through free
    pixels: from a node pixel across its junction cluster to an edge's end.

    Returns
    -------
    (N, 2) int
        (row, col), none if a and b are 8-adjacent.
    """
    ar, ac = divmod(int(a), width)
    br, bc = divmod(int(b), width)
    if max(abs(ar - br), abs(ac - bc)) <= 1:
        return np.zeros((0, 2), int)
    shape = (free_flat.size // width, width)
    path = free_path(lambda box: free_flat.reshape(shape)[box], np.array([ar, ac]), np.array([br, bc]), shape)
    return path[1:-1]
