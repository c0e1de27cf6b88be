"""Map files in, free mask and frame out.

This is the first stage of the pipeline: it turns a map file into a boolean
``free`` mask and the frame (resolution and origin) that places the mask in the
world. Every later stage works on :class:`OccupancyMap` and never reads files.

Shapes: (H, W) is the image, H rows by W columns; row 0 is the top row of the
image as stored in the file.

Frame
-----
World x points right and y up; the origin is the world position of the
image's *lower-left corner*, as in ROS map_server. :mod:`gvgraster.frame`
holds the frame (:class:`~gvgraster.frame.Frame`, :func:`pixel_to_world`,
:func:`world_to_pixel`); ``OccupancyMap.frame`` is a map's.

Formats
-------
The format is chosen by extension (``.yaml`` / ``.yml``, ``.map``), else by
content:

1. **Images** (recognised by their magic bytes, whatever the extension):
   PNG, PGM / PPM / PBM, JPEG and BMP; grey, grey + alpha, palette (with or
   without transparency), RGB, RGBA, 1-bit and 16-bit. A plain image is read
   with map_server's defaults (mode trinary, negate 0, occupied_thresh 0.65,
   free_thresh 0.196), resolution 1 and origin (0, 0) unless the keyword
   arguments of :func:`read_map` give them. GIF, TIFF, WebP and other formats
   are refused: convert them to PNG.
2. **ROS map_server YAML** (``.yaml`` / ``.yml``, or a text file whose YAML is a
   mapping with an ``image`` key): keys ``image`` (a path; relative paths are
   taken from the YAML's folder, as map_server does), ``resolution``,
   ``origin`` [x, y, yaw], ``negate``, ``occupied_thresh``, ``free_thresh`` and
   ``mode`` (trinary, scale or raw). Unknown keys are ignored.
3. **MovingAI** ``.map`` (or a text file whose first line starts with
   ``type``): header lines ``type <t>``, ``height H``, ``width W``, ``map``,
   then H rows of W characters. ``.`` ``G`` ``S`` are free, ``@`` ``O`` ``T``
   ``W`` blocked. Row 0 of the file is the top row of the image. Resolution 1
   and origin (0, 0) unless the keyword arguments give them.

Leniency, documented
--------------------
* ROS 2 nav2 requires every YAML key except ``mode``. Here only ``image`` and
  ``resolution`` are required; the others default to map_server's defaults:
  ``origin`` [0, 0, 0], ``negate`` 0, ``occupied_thresh`` 0.65,
  ``free_thresh`` 0.196, ``mode`` trinary. ``origin`` may have two elements
  (yaw 0). A yaw turns the map about its origin (``OccupancyMap.yaw``); one
  of at most 1e-9 rad is taken as 0. ``negate`` may be 0, 1, true or false.
* In a MovingAI header the ``type`` line is optional, and blank lines and
  trailing blank lines after the rows are skipped.

Refused, documented
-------------------
* ``resolution`` or ``origin`` keyword arguments together with a YAML: the YAML
  owns its frame, and a silent override would misplace the map. This is a bad
  argument (``ValueError``); edit the YAML instead.

The pixels of an image are classified by map_server's rules, and decoded,
in :mod:`gvgraster.io.image`; the YAML is read by :mod:`gvgraster.io.ros`,
the MovingAI format by :mod:`gvgraster.io.movingai`.

Examples
--------
>>> pixel_to_world(9, 0, height=10, resolution=0.05, origin=(-1.0, -2.0))
(np.float64(-0.975), np.float64(-1.975))
"""

from __future__ import annotations

import dataclasses
import os
import re
from pathlib import Path

import numpy as np

from gvgraster.exceptions import MapError
from gvgraster.frame import Frame, check_origin, check_resolution, check_yaw, pixel_to_world, world_to_pixel
from gvgraster.io.image import (DEFAULT_FREE_THRESH, DEFAULT_MODE, DEFAULT_NEGATE, DEFAULT_OCCUPIED_THRESH, FREE,
                                UNKNOWN, classify, decode_image, image_format, other_format, read_head)
from gvgraster.io.movingai import read_movingai
from gvgraster.io.ros import read_ros_map
from gvgraster.settings import defaults

__all__ = ["OccupancyMap", "read_map", "pixel_to_world", "world_to_pixel"]

_DEFAULTS = defaults("gvg")  # how a map is read unless told otherwise
_UNKNOWN_OPTIONS = ("blocked", "free")


@dataclasses.dataclass(frozen=True, eq=False)
class OccupancyMap:
    """A free mask and the frame that places it in the world.

    Parameters
    ----------
    free : (H, W) ndarray of bool
        True where the map is traversable, as read (every free component is
        kept; no component is dropped here).
    resolution : float
        World units per pixel, finite and > 0.
    origin : tuple of float
        World (x0, y0) of the image's lower-left corner, as in ROS map_server.
    source : str
        The path that was read (the YAML for a ROS map).
    unknown : (H, W) ndarray of bool, optional
        Pixels read as unknown; they are already counted in `free` as blocked
        or free, as :func:`read_map`'s ``unknown`` option said. All False when
        not given.
    yaw : float, optional
        The map's rotation about its origin, radians counter-clockwise (a ROS
        map YAML's origin yaw; 0 for other maps).

    Notes
    -----
    The arrays of a map made by :func:`read_map` are read-only; copy them to
    change them. Maps compare by identity (arrays have no single truth value).
    """

    free: np.ndarray
    resolution: float
    origin: tuple[float, float]
    source: str
    unknown: np.ndarray | None = None
    yaw: float = 0.0

    def __post_init__(self) -> None:
        free = self.free
        if not isinstance(free, np.ndarray) or free.dtype != bool or free.ndim != 2:
            raise TypeError(
                "free must be a 2-D numpy array of bool; got " + _describe_array(free)
            )
        unknown = self.unknown
        if unknown is None:
            unknown = np.zeros(free.shape, dtype=bool)
            unknown.flags.writeable = False
            object.__setattr__(self, "unknown", unknown)
        elif (
            not isinstance(unknown, np.ndarray)
            or unknown.dtype != bool
            or unknown.shape != free.shape
        ):
            raise TypeError(
                f"unknown must be a numpy array of bool with the shape of free "
                f"{free.shape}; got {_describe_array(unknown)}"
            )
        object.__setattr__(self, "resolution", check_resolution(self.resolution))
        object.__setattr__(self, "origin", check_origin(self.origin))
        object.__setattr__(self, "source", str(self.source))
        object.__setattr__(self, "yaw", check_yaw(self.yaw))

    @property
    def frame(self) -> Frame:
        """The map's :class:`~gvgraster.frame.Frame`."""
        return Frame(self.free.shape, self.resolution, self.origin, self.yaw)


# --------------------------------------------------------------------------
# Reading


def read_map(
    path: str | os.PathLike,
    *,
    unknown: str = _DEFAULTS["unknown"],
    resolution: float | None = None,
    origin: tuple[float, float] | None = None,
    max_pixels: int = _DEFAULTS["max_pixels"],
) -> OccupancyMap:
    """Read a map file into a free mask and its frame.

    Parameters
    ----------
    path : str or os.PathLike
        An image (PNG, PGM / PPM / PBM, JPEG, BMP), a ROS map_server YAML or a
        MovingAI ``.map`` file. See the module docstring for the formats and
        map_server's rules, which are followed exactly.
    unknown : {"blocked", "free"}, keyword-only
        What pixels read as unknown become in ``free``.
    resolution : float, optional, keyword-only
        World units per pixel for a plain image or a MovingAI map (default 1).
        Refused with a YAML, which gives its own.
    origin : (float, float), optional, keyword-only
        World (x0, y0) of the lower-left corner for a plain image or a MovingAI
        map (default (0, 0)). Refused with a YAML, which gives its own.
    max_pixels : int, keyword-only
        Largest accepted H * W. Checked against the file's header, before any
        pixel is decoded.

    Returns
    -------
    OccupancyMap
        With read-only arrays.

    Raises
    ------
    MapError
        For every problem with the file: missing, empty, truncated or corrupt,
        not a supported format, a bad YAML or MovingAI header, a YAML naming a
        missing image, bad thresholds, a rotated map, more than `max_pixels`
        pixels, or no free pixel at all.
    ValueError
        For a bad argument: `unknown` not "blocked" or "free", a bad
        `resolution`, `origin` or `max_pixels`, or `resolution` / `origin`
        given with a YAML.

    Notes
    -----
    The file is only read, never written. Time and memory are O(H W); the
    classification is one lookup table indexed by the channel sum, so a pixel
    costs a few array operations whatever the mode.

    Examples
    --------
    >>> m = read_map("lse_arena.yaml")  # doctest: +SKIP
    >>> m.free.shape, m.resolution, m.origin  # doctest: +SKIP
    ((60, 80), 0.05, (0.0, 0.0))
    """
    resolution, origin = _check_read_arguments(unknown, resolution, origin, max_pixels)
    source = os.fspath(path)
    if isinstance(source, bytes):
        source = os.fsdecode(source)
    path = Path(source)
    head = read_head(path)
    kind = _sniff(path, head)

    yaw = 0.0
    if kind == "yaml":
        _refuse_frame_arguments(source, resolution, origin)
        state, meta, where = read_ros_map(path, max_pixels=max_pixels)
        resolution, (x0, y0, yaw) = meta["resolution"], meta["origin"]
        origin = (x0, y0)
        mode = meta["mode"]
    elif kind == "movingai":
        state = read_movingai(path, max_pixels=max_pixels)
        where = source
        mode = None
    else:
        pixels = decode_image(path, head, max_pixels=max_pixels)
        state = classify(
            pixels,
            mode=DEFAULT_MODE,
            negate=DEFAULT_NEGATE,
            occupied_thresh=DEFAULT_OCCUPIED_THRESH,
            free_thresh=DEFAULT_FREE_THRESH,
        )
        where = source
        mode = DEFAULT_MODE
    if resolution is None:
        resolution = 1.0
    if origin is None:
        origin = (0.0, 0.0)
    return _occupancy_map(state, unknown=unknown, resolution=resolution, origin=origin, yaw=yaw,
                          source=source, where=where, mode=mode)


def _check_read_arguments(unknown, resolution, origin, max_pixels):
    """:func:`read_map`'s keyword arguments checked; (resolution, origin), coerced."""
    if not isinstance(unknown, str) or unknown not in _UNKNOWN_OPTIONS:
        raise ValueError(f"unknown must be 'blocked' or 'free'; got {unknown!r}")
    if (
        isinstance(max_pixels, bool)
        or not isinstance(max_pixels, (int, np.integer))
        or max_pixels < 1
    ):
        raise ValueError(f"max_pixels must be a positive integer; got {max_pixels!r}")
    if resolution is not None:
        resolution = check_resolution(resolution)
    if origin is not None:
        origin = check_origin(origin)
    return resolution, origin


def _refuse_frame_arguments(source, resolution, origin):
    """A ValueError for a frame given as arguments to a YAML, which owns its own."""
    if resolution is not None or origin is not None:
        raise ValueError(
            f"resolution and origin apply to plain images and MovingAI maps, "
            f"but {source} is a ROS map YAML, which gives its own; edit the YAML "
            f"instead of passing them"
        )


def _occupancy_map(state, *, unknown, resolution, origin, yaw, source, where, mode):
    """The :class:`OccupancyMap` of pixel states, with a MapError if none is free.

    `where` names the file in the message; `mode` (None for MovingAI) picks
    its hint.
    """
    free = state == FREE
    unknown_mask = state == UNKNOWN
    if unknown == "free":
        free |= unknown_mask
    if not free.any():
        n_unknown = int(np.count_nonzero(unknown_mask))
        if mode is None:
            hint = "mark the traversable cells with . G or S"
        elif mode == "raw":
            hint = "check negate / mode (in raw mode only value 0, black, is free)"
        else:
            hint = "check negate / thresholds (white is free unless negate is 1)"
            if n_unknown and unknown == "blocked":
                hint += ", or pass unknown='free'"
        raise MapError(
            f"{where}: no free pixel among {state.size} pixels "
            f"({state.size - n_unknown} blocked, {n_unknown} unknown); {hint}"
        )
    free.flags.writeable = False
    unknown_mask.flags.writeable = False
    return OccupancyMap(
        free=free,
        resolution=resolution,
        origin=origin,
        source=source,
        unknown=unknown_mask,
        yaw=yaw,
    )


def _sniff(path, head):
    """'image', 'yaml' or 'movingai'."""
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        return "yaml"
    if suffix == ".map":
        return "movingai"
    if image_format(head) is not None:
        return "image"
    other = other_format(head)
    if other:
        raise MapError(
            f"{path} is not a PNG, PGM/PPM/PBM, JPEG or BMP image{other}; convert it "
            f"to PNG"
        )
    first = head.lstrip().split(b"\n", 1)[0].strip().lower()
    if re.fullmatch(rb"type(\s.*)?", first):
        return "movingai"
    if b"\x00" not in head and re.search(rb"(?m)^image\s*:", head):
        return "yaml"
    raise MapError(
        f"{path} is not a map file this tool reads (an image: PNG, PGM/PPM/PBM, JPEG "
        f"or BMP; a ROS map .yaml; or a MovingAI .map); convert it to one of these"
    )


# --------------------------------------------------------------------------
# Argument checks


def _describe_array(value):
    if isinstance(value, np.ndarray):
        return f"{value.ndim}-D array of {value.dtype} with shape {value.shape}"
    return type(value).__name__
