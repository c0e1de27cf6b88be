"""The world frame of a map: where its pixels are in the world.

World x points right and y up. Pixel (row, col) of an H-row image has its
centre at::

    x = x0 + (col + 0.5) * r
    y = y0 + (H - row - 0.5) * r

with r the resolution (world units per pixel) and (x0, y0) the origin, the
world position of the image's *lower-left corner*, as in ROS map_server.
A ROS map's origin also has a yaw: the image is turned by it about its
lower-left corner, so that a pixel's world position is (x0, y0) plus the
position above, less (x0, y0), rotated by the yaw (counter-clockwise).

A world point lies in the pixel whose square contains it: row
``floor(row + 0.5)`` and column ``floor(col + 0.5)`` of its fractional pixel
coordinates, so a point on the edge between two pixels belongs to the one
below or to the right. This is the one rounding rule of the package; every
stage, figure and output converts through :class:`Frame` or the two
functions below.
"""

import math
import operator
from dataclasses import dataclass

import numpy as np

__all__ = ["Frame", "pixel_to_world", "world_to_pixel"]


@dataclass(frozen=True)
class Frame:
    """Size, resolution and origin of an image in the world.

    Parameters
    ----------
    shape : (int, int)
        (H, W) of the image.
    resolution : float
        World units per pixel, finite and > 0.
    origin : (float, float)
        World (x0, y0) of the image's lower-left corner.
    yaw : float
        Rotation of the image about its lower-left corner, in radians
        counter-clockwise (a ROS map's origin yaw; 0 for other maps).

    Examples
    --------
    >>> frame = Frame((10, 20), 0.5, (-1.0, -2.0))
    >>> frame.centres([9], [0])
    array([[-0.75, -1.75]])
    >>> frame.pixel_of([[-0.75, -1.75], [99.0, 0.0]])
    (array([9, 0]), array([ 0, 19]), array([ True, False]))
    """

    shape: tuple[int, int]
    resolution: float
    origin: tuple[float, float]
    yaw: float = 0.0

    def __post_init__(self) -> None:
        height, width = (_check_size(n, name) for n, name in zip(self.shape, ("height", "width")))
        object.__setattr__(self, "shape", (height, width))
        object.__setattr__(self, "resolution", check_resolution(self.resolution))
        object.__setattr__(self, "origin", check_origin(self.origin))
        object.__setattr__(self, "yaw", check_yaw(self.yaw))

    @property
    def pixel_area(self) -> float:
        """World area of one pixel, r^2."""
        return self.resolution ** 2

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(left, right, bottom, top) bounds of the image before its yaw, as
        matplotlib's ``imshow(extent=...)`` takes them (turned about the
        origin by the yaw, they are the image in the world)."""
        (height, width), (x0, y0), r = self.shape, self.origin, self.resolution
        return (x0, x0 + width * r, y0, y0 + height * r)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the image's corners in the world."""
        left, right, bottom, top = self.extent
        x, y = _turn(np.array([left, right, right, left]), np.array([bottom, bottom, top, top]), self.origin,
                     self.yaw)
        return (float(x.min()), float(x.max()), float(y.min()), float(y.max()))

    def to_world(self, rows, cols):
        """World x, y of (fractional) pixel positions; see :func:`pixel_to_world`."""
        return pixel_to_world(rows, cols, height=self.shape[0], resolution=self.resolution, origin=self.origin,
                              yaw=self.yaw)

    def to_pixel(self, x, y):
        """Fractional pixel rows, cols of world points; see :func:`world_to_pixel`."""
        return world_to_pixel(x, y, height=self.shape[0], resolution=self.resolution, origin=self.origin,
                              yaw=self.yaw)

    def centres(self, rows, cols) -> np.ndarray:
        """(N, 2) world (x, y) of the pixel centres (rows, cols), flattened."""
        x, y = self.to_world(rows, cols)
        return np.stack([np.ravel(x), np.ravel(y)], axis=-1)

    def crop(self, rows: slice, cols: slice) -> "Frame":
        """The frame of the window ``image[rows, cols]`` (slices with
        non-negative bounds, step 1) of this image."""
        r0, r1, _ = rows.indices(self.shape[0])
        c0, c1, _ = cols.indices(self.shape[1])
        (x0, y0), r = self.origin, self.resolution
        x, y = _turn(x0 + c0 * r, y0 + (self.shape[0] - r1) * r, self.origin, self.yaw)
        return Frame((r1 - r0, c1 - c0), r, (float(x), float(y)), self.yaw)

    def pixel_of(self, xy):
        """The pixel that contains each world point.

        Parameters
        ----------
        xy : (K, 2) array_like
            World points.

        Returns
        -------
        rows, cols : (K,) int64
        inside : (K,) bool
            Whether the pixel lies in the image.
        """
        xy = np.asarray(xy, float).reshape(-1, 2)
        rows, cols = self.to_pixel(xy[:, 0], xy[:, 1])
        rows = np.floor(np.asarray(rows) + 0.5).astype(np.int64)
        cols = np.floor(np.asarray(cols) + 0.5).astype(np.int64)
        inside = (rows >= 0) & (rows < self.shape[0]) & (cols >= 0) & (cols < self.shape[1])
        return rows, cols, inside


def pixel_to_world(rows, cols, *, height, resolution, origin, yaw=0.0):
    """World coordinates of pixel centres.

    Parameters
    ----------
    rows, cols : array_like
        Pixel rows and columns; integers or floats (a float row or column is a
        position in pixel units, with pixel centres at integers). Broadcast
        against each other.
    height : int
        H, the number of rows of the image.
    resolution : float
        World units per pixel, > 0.
    origin : (float, float)
        World (x0, y0) of the image's lower-left corner.
    yaw : float
        The image's rotation about that corner (radians, counter-clockwise).

    Returns
    -------
    x, y : ndarray of float64 (or float64 scalars for scalar input)
        ``x = x0 + (col + 0.5) r`` and ``y = y0 + (H - row - 0.5) r``,
        then turned by the yaw about (x0, y0).

    See Also
    --------
    world_to_pixel : the inverse.

    Examples
    --------
    >>> pixel_to_world([9, 0], [0, 3], height=10, resolution=0.05, origin=(-1, -2))
    (array([-0.975, -0.825]), array([-1.975, -1.525]))
    """
    height, resolution, (x0, y0) = _check_frame(height, resolution, origin)
    rows, cols = np.broadcast_arrays(_numbers(rows, "rows"), _numbers(cols, "cols"))
    # x0 + (col + 0.5) r and y0 + (H - row - 0.5) r in float64, each in one
    # array (they run over every pixel of a map)
    x = np.add(cols, 0.5, dtype=np.float64)
    x *= resolution
    x += x0
    y = np.subtract(height, rows, dtype=np.float64)
    y -= 0.5
    y *= resolution
    y += y0
    x, y = _turn(x, y, (x0, y0), check_yaw(yaw))
    return _unwrap(x), _unwrap(y)


def world_to_pixel(x, y, *, height, resolution, origin, yaw=0.0):
    """Fractional pixel coordinates of world points; the inverse of
    :func:`pixel_to_world`.

    Parameters
    ----------
    x, y : array_like
        World coordinates. Broadcast against each other.
    height, resolution, origin, yaw
        As for :func:`pixel_to_world`.

    Returns
    -------
    rows, cols : ndarray of float64 (or float64 scalars for scalar input)
        ``col = (x - x0) / r - 0.5`` and ``row = H - 0.5 - (y - y0) / r``:
        pixel centres map to whole numbers.

    Notes
    -----
    The pixel that contains a point is ``np.floor(rows + 0.5)``,
    ``np.floor(cols + 0.5)`` (:meth:`Frame.pixel_of`); points outside
    ``[0, H) x [0, W)`` lie outside the image.

    Examples
    --------
    >>> world_to_pixel(-0.75, -1.75, height=10, resolution=0.5, origin=(-1, -2))
    (np.float64(9.0), np.float64(0.0))
    """
    height, resolution, (x0, y0) = _check_frame(height, resolution, origin)
    x, y = np.broadcast_arrays(_as_float(x, "x"), _as_float(y, "y"))
    x, y = _turn(x, y, (x0, y0), -check_yaw(yaw))
    cols = (x - x0) / resolution - 0.5
    rows = height - 0.5 - (y - y0) / resolution
    return _unwrap(rows), _unwrap(cols)


def check_resolution(resolution) -> float:
    """``resolution`` as a float, or a ValueError naming it."""
    if isinstance(resolution, bool) or not isinstance(resolution, (int, float, np.integer, np.floating)):
        raise ValueError(f"resolution must be a number; got {resolution!r}")
    resolution = float(resolution)
    if not math.isfinite(resolution) or resolution <= 0:
        raise ValueError(f"resolution must be finite and > 0 (world units per pixel); got {resolution!r}")
    return resolution


def check_origin(origin) -> tuple[float, float]:
    """``origin`` as a pair of floats, or a ValueError naming it."""
    try:
        x0, y0 = origin
        x0, y0 = float(x0), float(y0)
    except (TypeError, ValueError):
        raise ValueError(f"origin must be a pair (x0, y0) of numbers; got {origin!r}") from None
    if not (math.isfinite(x0) and math.isfinite(y0)):
        raise ValueError(f"origin must be finite; got {origin!r}")
    return (x0, y0)


def check_yaw(yaw) -> float:
    """``yaw`` as a finite float, or a ValueError naming it."""
    if isinstance(yaw, bool) or not isinstance(yaw, (int, float, np.integer, np.floating)) or not math.isfinite(yaw):
        raise ValueError(f"yaw must be a finite number of radians; got {yaw!r}")
    return float(yaw)


def _turn(x, y, origin, yaw):
    """Points (x, y) turned by ``yaw`` about ``origin``; unchanged, bit for
    bit, when the yaw is 0."""
    if yaw == 0.0:
        return x, y
    (x0, y0), c, s = origin, math.cos(yaw), math.sin(yaw)
    dx, dy = np.asarray(x) - x0, np.asarray(y) - y0
    return x0 + c * dx - s * dy, y0 + s * dx + c * dy


def _check_size(n, name):
    try:
        n = operator.index(n)
    except TypeError:
        raise TypeError(f"{name} must be an integer; got {n!r}") from None
    if n < 1:
        raise ValueError(f"{name} must be >= 1; got {n}")
    return n


def _check_frame(height, resolution, origin):
    return _check_size(height, "height"), check_resolution(resolution), check_origin(origin)


def _numbers(value, name):
    array = np.asarray(value)
    if array.dtype.kind not in "biuf":
        raise TypeError(f"{name} must be numbers; got an array of {array.dtype}")
    return array


def _as_float(value, name):
    return _numbers(value, name).astype(np.float64, copy=False)


def _unwrap(array):
    return array[()] if array.ndim == 0 else array
