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

map_server's rules
------------------
These are the rules of ROS 1 map_server and ROS 2 nav2's map_io, for one
pixel with colour channels c_1..c_n (grey counts once) and maximum value M
(1 for 1-bit, 255 for 8-bit, 65535 for 16-bit, ``maxval`` for PGM / PPM):

* ``shade = (c_1 + ... + c_n) / (n M)``, in [0, 1]; 16-bit images use their
  true 16-bit values.
* In **trinary** mode the alpha channel of an image that has one is averaged in
  with the colours, as both ROS 1 map_server and nav2 do: an RGBA pixel has
  ``shade = (r + g + b + a) / (4 M)``. Grey + alpha follows nav2, where
  GraphicsMagick reads grey as r = g = b: ``shade = (3 l + a) / (4 M)``.
  In **scale** and **raw** mode alpha is not averaged in.
* ``occ = shade`` if ``negate`` else ``1 - shade``.
* **trinary**: ``occ > occupied_thresh`` -> occupied; else
  ``occ < free_thresh`` -> free; else unknown.
* **scale**: a pixel whose alpha is not opaque (alpha != M) is unknown; the
  others follow the trinary rules, except that values between the thresholds
  are partial occupancy, which this module counts as *blocked* (not unknown).
  (nav2 stores them as ``rint(100 (occ - free_thresh) / (occupied_thresh -
  free_thresh))``, which is 0 within half a percent of ``free_thresh``.)
* **raw**: ``value = round(255 s)`` (halves rounded up) with ``s = 1 - shade``
  if ``negate`` else ``shade`` (ROS 1 applies negate before raw; nav2 does
  not); 0 is free, 1..100 blocked, above 100 unknown.

Comparisons are made in float64, with ``shade`` computed as one division of the
integer channel sum; nav2's ``(sum / n) / M`` can differ from it in the last
bit, which matters only for an ``occ`` within about 1e-16 of a threshold.
``unknown="blocked"`` (the default) or ``"free"`` says what the
unknown pixels become in :attr:`OccupancyMap.free`; they are recorded in
:attr:`OccupancyMap.unknown` either way.

Decoders
--------
Pillow decodes PNG, plain / bitmap PNM (P1-P4), JPEG and BMP: its failures are
Python exceptions with a message (OpenCV returns ``None``, writes to stderr and
silently grey-fills a truncated JPEG), and it reads the size from the header
without decoding, so oversized images are refused before any pixel is decoded.
Two cases where Pillow keeps fewer bits than the file holds are read otherwise:

* 16-bit colour PNGs (RGB, grey + alpha, RGBA): Pillow keeps only the high
  byte, so OpenCV (``cv2.imdecode`` with ``IMREAD_UNCHANGED``) decodes them.
* Binary PGM / PPM (P5 / P6): read directly with numpy, so that every
  ``maxval`` (Pillow rescales those other than 255 and 65535, and reduces
  16-bit PPM to 8 bits) and the true 16-bit values are kept. Plain-text P2 /
  P3 files whose maxval is not 255 are rescaled by Pillow (grey to 8 or 16
  bits, colour to 8 bits), rounding to the nearest level; save them as P5 /
  P6 or PNG for exact values.

Pillow's own decompression-bomb limit (``PIL.Image.MAX_IMAGE_PIXELS``) does not
apply: ``max_pixels`` is the only limit, checked against the header.

Examples
--------
>>> pixel_to_world(9, 0, height=10, resolution=0.05, origin=(-1.0, -2.0))
(np.float64(-0.975), np.float64(-1.975))
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import re
import struct
import warnings
import zlib
from pathlib import Path

import numpy as np
import yaml
from PIL import BmpImagePlugin, JpegImagePlugin, PngImagePlugin, PpmImagePlugin

from gvgraster.exceptions import GvgrasterWarning, MapError
from gvgraster.frame import Frame, check_origin, check_resolution, check_yaw, pixel_to_world, world_to_pixel
from gvgraster.settings import defaults

__all__ = ["OccupancyMap", "read_map", "pixel_to_world", "world_to_pixel"]

_DEFAULTS = defaults("gvg")  # how a map is read unless told otherwise

# map_server's defaults (ROS 1 map_server and ROS 2 nav2 agree on these).
_DEFAULT_NEGATE = False
_DEFAULT_OCCUPIED_THRESH = 0.65
_DEFAULT_FREE_THRESH = 0.196
_DEFAULT_MODE = "trinary"
_MAP_MODES = ("trinary", "scale", "raw")
_UNKNOWN_OPTIONS = ("blocked", "free")
_YAW_TOLERANCE = 1e-9

# Pixel states, as stored in the uint8 lookup tables below.
_FREE, _OCCUPIED, _UNKNOWN, _PARTIAL = 0, 1, 2, 3

_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
_HEAD_BYTES = 64 * 1024
_IMAGE_SUFFIXES = (".png", ".pgm", ".ppm", ".pbm", ".pnm", ".jpg", ".jpeg", ".bmp")

# MovingAI terrain: 0 free, 1 blocked, 255 not a terrain character.
_MOVINGAI_LUT = np.full(256, 255, dtype=np.uint8)
_MOVINGAI_LUT[np.frombuffer(b".GS", dtype=np.uint8)] = 0
_MOVINGAI_LUT[np.frombuffer(b"@OTW", dtype=np.uint8)] = 1
_MOVINGAI_LUT.flags.writeable = False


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
    head = _read_head(path)
    kind = _sniff(path, head)

    yaw = 0.0
    if kind == "yaml":
        _refuse_frame_arguments(source, resolution, origin)
        state, meta, where = _read_ros_map(path, max_pixels=max_pixels)
        resolution, (x0, y0, yaw) = meta["resolution"], meta["origin"]
        origin = (x0, y0)
        mode = meta["mode"]
    elif kind == "movingai":
        state = _read_movingai(path, max_pixels=max_pixels)
        where = source
        mode = None
    else:
        pixels = _decode_image(path, head, max_pixels=max_pixels)
        state = _classify(
            pixels,
            mode=_DEFAULT_MODE,
            negate=_DEFAULT_NEGATE,
            occupied_thresh=_DEFAULT_OCCUPIED_THRESH,
            free_thresh=_DEFAULT_FREE_THRESH,
        )
        where = source
        mode = _DEFAULT_MODE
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


def _read_ros_map(path, *, max_pixels):
    """(state, meta, where) of a ROS map YAML: its image's pixel states, its keys
    (see :func:`_read_yaml`) and the place named in messages."""
    meta = _read_yaml(path)
    image_path = _yaml_image_path(path, meta["image"])
    image_head = _read_head(image_path, named_by=path)
    if _image_format(image_head) is None:
        raise MapError(
            f"{path}: its image {image_path} is not a PNG, PGM/PPM/PBM, JPEG or "
            f"BMP image{_other_format(image_head)}; point image: at one"
        )
    pixels = _decode_image(image_path, image_head, max_pixels=max_pixels)
    state = _classify(
        pixels,
        mode=meta["mode"],
        negate=meta["negate"],
        occupied_thresh=meta["occupied_thresh"],
        free_thresh=meta["free_thresh"],
    )
    return state, meta, f"{path} (image {image_path})"


def _occupancy_map(state, *, unknown, resolution, origin, yaw, source, where, mode):
    """The :class:`OccupancyMap` of pixel states, with a MapError if none is free.

    `where` names the file in the message; `mode` (None for MovingAI) picks
    its hint.
    """
    free = state == _FREE
    unknown_mask = state == _UNKNOWN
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


# --------------------------------------------------------------------------
# Files and formats


def _read_head(path, *, named_by=None):
    """First bytes of a file, with a MapError for every way it cannot be read."""
    what = f"{named_by}: its image {path}" if named_by is not None else str(path)
    try:
        with open(path, "rb") as fp:
            head = fp.read(_HEAD_BYTES)
    except FileNotFoundError:
        if named_by is not None:
            raise MapError(_missing_image_message(named_by, path)) from None
        raise MapError(f"{path}: no such file; check the path") from None
    except IsADirectoryError:
        raise MapError(f"{what} is a directory, not a map file; name a file") from None
    except OSError as exc:
        raise MapError(
            f"{what} cannot be read ({exc.strerror or exc}); check the path and its "
            f"permissions"
        ) from None
    if not head:
        raise MapError(f"{what} is empty (0 bytes); re-export the map")
    return head


def _missing_image_message(yaml_path, image_path):
    hint = ""
    folder = image_path.parent
    try:
        names = sorted(
            p.name
            for p in folder.iterdir()
            if p.suffix.lower() in _IMAGE_SUFFIXES and p.is_file()
        )
    except OSError:
        names = []
    close = difflib.get_close_matches(image_path.name, names, n=1, cutoff=0.6)
    if close:
        hint = f" (did you mean {close[0]!r}?)"
    return (
        f"{yaml_path}: its image: key names {image_path.name!r}, but {image_path} does "
        f"not exist{hint}; fix the image: key or put the image there"
    )


def _image_format(head):
    """'PNG', 'PNM', 'JPEG' or 'BMP' from the magic bytes, else None."""
    if head.startswith(_PNG_MAGIC):
        return "PNG"
    if (
        len(head) >= 3
        and head[:1] == b"P"
        and head[1:2] in b"123456"
        and (head[2:3].isspace() or head[2:3] == b"#")
    ):
        return "PNM"
    if head.startswith(b"\xff\xd8\xff"):
        return "JPEG"
    if head.startswith(b"BM"):
        return "BMP"
    return None


def _other_format(head):
    """' (it looks like GIF)' for a known but unsupported image format."""
    known = {
        b"GIF87a": "GIF",
        b"GIF89a": "GIF",
        b"II*\x00": "TIFF",
        b"MM\x00*": "TIFF",
        b"\x00\x00\x01\x00": "ICO",
        b"8BPS": "PSD",
        b"%PDF": "PDF",
        b"P7": "PAM",
        b"Pf": "PFM",
        b"PF": "PFM",
    }
    for magic, name in known.items():
        if head.startswith(magic):
            return f" (it looks like {name}, which is not supported)"
    if head[:4] == b"RIFF" and head[8:12] == b"WEBP":
        return " (it looks like WebP, which is not supported)"
    return ""


def _sniff(path, head):
    """'image', 'yaml' or 'movingai'."""
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        return "yaml"
    if suffix == ".map":
        return "movingai"
    if _image_format(head) is not None:
        return "image"
    other = _other_format(head)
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
# ROS map_server YAML


def _read_yaml(path):
    """The map_server keys of a YAML file, checked, with defaults filled in."""
    doc = _load_yaml(path)
    image = doc["image"]
    if not isinstance(image, str) or not image.strip():
        raise MapError(
            f"{path}: image: must be a file name; got {image!r}; name the map image"
        )
    resolution = _yaml_number(doc, "resolution", path)
    if not math.isfinite(resolution) or resolution <= 0:
        raise MapError(
            f"{path}: resolution must be a finite number > 0 (world units per "
            f"pixel); got {doc['resolution']!r}; fix resolution:"
        )
    origin = _yaml_origin(doc, path)
    negate = _yaml_negate(doc, path)
    occupied_thresh, free_thresh = _yaml_thresholds(doc, path)
    mode = doc.get("mode", _DEFAULT_MODE)
    if mode not in _MAP_MODES:
        raise MapError(
            f"{path}: unknown mode {mode!r}; use one of trinary, scale or raw"
        )
    return {
        "image": image,
        "resolution": resolution,
        "origin": origin,
        "negate": negate,
        "occupied_thresh": occupied_thresh,
        "free_thresh": free_thresh,
        "mode": mode,
    }


def _load_yaml(path):
    """The YAML document of `path`: a mapping with image: and resolution: keys."""
    try:
        doc = yaml.safe_load(path.read_bytes())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise MapError(
            f"{path}: malformed YAML{at} ({problem}); fix the syntax"
        ) from None
    if not isinstance(doc, dict):
        got = "nothing" if doc is None else f"a {type(doc).__name__}"
        raise MapError(
            f"{path}: a ROS map YAML must be a mapping with image: and resolution: "
            f"keys, but it holds {got}; write it as key: value lines"
        )
    for key in ("image", "resolution"):
        if key not in doc:
            raise MapError(
                f"{path}: the map YAML has no {key}: key; add it (ROS map_server "
                f"requires image: and resolution:)"
            )
    return doc


def _yaml_origin(doc, path):
    """The origin: key as floats (x, y, yaw); a yaw of at most 1e-9 rad is 0."""
    origin = doc.get("origin", [0.0, 0.0, 0.0])
    if (
        not isinstance(origin, (list, tuple))
        or len(origin) not in (2, 3)
        or not all(_is_number(v) for v in origin)
    ):
        raise MapError(
            f"{path}: origin must be a list [x, y, yaw] of numbers; got "
            f"{origin!r}; fix origin:"
        )
    origin = [float(v) for v in origin]
    if not all(math.isfinite(v) for v in origin):
        raise MapError(
            f"{path}: origin must be finite; got {origin!r}; fix origin:"
        )
    yaw = origin[2] if len(origin) == 3 and abs(origin[2]) > _YAW_TOLERANCE else 0.0
    return (origin[0], origin[1], yaw)


def _yaml_negate(doc, path):
    """The negate: key as a bool (0, 1, true or false)."""
    negate = doc.get("negate", int(_DEFAULT_NEGATE))
    if isinstance(negate, bool):
        return negate
    if isinstance(negate, int) and negate in (0, 1):
        return bool(negate)
    raise MapError(f"{path}: negate must be 0 or 1; got {negate!r}; fix negate:")


def _yaml_thresholds(doc, path):
    """(occupied_thresh, free_thresh), each in [0, 1], free below occupied."""
    occupied_thresh = _yaml_number(
        doc, "occupied_thresh", path, default=_DEFAULT_OCCUPIED_THRESH
    )
    free_thresh = _yaml_number(doc, "free_thresh", path, default=_DEFAULT_FREE_THRESH)
    for key, value in (
        ("occupied_thresh", occupied_thresh),
        ("free_thresh", free_thresh),
    ):
        if not 0.0 <= value <= 1.0:
            raise MapError(
                f"{path}: {key} must lie in [0, 1]; got {value!r}; fix {key}:"
            )
    if not free_thresh < occupied_thresh:
        raise MapError(
            f"{path}: free_thresh ({free_thresh!r}) must be < occupied_thresh "
            f"({occupied_thresh!r}); swap or fix them"
        )
    return occupied_thresh, free_thresh


def _yaml_image_path(yaml_path, image):
    """The image a YAML names; relative to the YAML's folder, as map_server has it.

    When that image does not exist but one of the YAML's own name does, that
    one is read, with a warning.
    """
    image_path = Path(image)
    if not image_path.is_absolute():
        image_path = yaml_path.parent / image_path
    own = [yaml_path.with_suffix(ext) for ext in (".pgm", ".png")]
    own = [p for p in own if p.is_file()]
    if not image_path.exists() and own:
        # a YAML copied or renamed with its image (nav2's empty_room.yaml
        # names empty.pgm): its own name is the image meant
        warnings.warn(GvgrasterWarning(
            f"{yaml_path}: its image: key names {image_path.name!r}, which does not exist; "
            f"reading {own[0].name}, the image of the YAML's own name (fix the image: key "
            "to silence this)"), stacklevel=4)  # the caller of read_map
        image_path = own[0]
    return image_path


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _yaml_number(doc, key, path, *, default=None):
    value = doc.get(key, default)
    if not _is_number(value):
        raise MapError(f"{path}: {key} must be a number; got {value!r}; fix {key}:")
    return float(value)


# --------------------------------------------------------------------------
# MovingAI


def _read_movingai(path, *, max_pixels):
    """The pixel states of a MovingAI .map file, (H, W) uint8."""
    lines = path.read_bytes().split(b"\n")
    height, width, map_line = _movingai_header(path, lines)
    if height * width > max_pixels:
        raise MapError(
            f"{path} is {width} x {height} = {height * width} pixels, more than "
            f"max_pixels={max_pixels}; raise max_pixels or use a smaller map"
        )
    first = map_line + 2  # 1-based line number of the first map row
    rows = _movingai_rows(path, lines[map_line + 1:], first, height, width)
    return _movingai_states(path, rows, first, height, width)


def _movingai_header(path, lines):
    """(height, width, index of the 'map' line) of a MovingAI file's lines."""
    header = {}
    map_line = None
    for index, raw in enumerate(lines):
        line = raw.strip()
        if not line:
            continue
        text = line.decode("ascii", errors="replace")
        words = text.split()
        key = words[0].lower()
        if key == "map" and len(words) == 1:
            map_line = index
            break
        if key not in ("type", "height", "width") or len(words) != 2:
            raise MapError(
                f"{path}: line {index + 1}: unexpected header line {text[:40]!r}; a "
                f"MovingAI header is 'type <t>', 'height <H>', 'width <W>', 'map'"
            )
        if key in header:
            raise MapError(
                f"{path}: line {index + 1}: {key} is given twice; keep one {key} line"
            )
        if key != "type":
            header[key] = _movingai_size(path, index, key, words[1])
        else:
            header[key] = words[1]
    if map_line is None:
        raise MapError(
            f"{path}: no 'map' line ends the MovingAI header; add 'map' after the "
            f"height and width lines"
        )
    for key in ("height", "width"):
        if key not in header:
            raise MapError(
                f"{path}: the MovingAI header (before line {map_line + 1}) has no "
                f"{key} line; add '{key} <n>'"
            )
    return header["height"], header["width"], map_line


def _movingai_size(path, index, key, word):
    """The positive integer of a height or width header line (line `index` + 1)."""
    try:
        number = int(word)
    except ValueError:
        number = 0
    if number <= 0:
        raise MapError(
            f"{path}: line {index + 1}: {key} must be a positive integer; got "
            f"{word[:20]!r}; fix the header"
        )
    return number


def _movingai_rows(path, lines, first, height, width):
    """The `height` map rows of `width` characters that follow the 'map' line.

    `lines` are the file's lines after it, the first on line `first`; trailing
    blank lines are dropped.
    """
    rows = [row.rstrip(b"\r") for row in lines]
    while rows and not rows[-1].strip():
        rows.pop()
    if len(rows) < height:
        raise MapError(
            f"{path}: line {first + len(rows)}: the file ends after {len(rows)} map "
            f"rows, but the header says height {height}; fix the height line or the "
            f"rows"
        )
    if len(rows) > height:
        raise MapError(
            f"{path}: line {first + height}: more map rows than the header's height "
            f"{height} ({len(rows)} rows); fix the height line or remove the extra rows"
        )
    lengths = np.fromiter(map(len, rows), dtype=np.int64, count=height)
    bad = np.flatnonzero(lengths != width)
    if bad.size:
        row = int(bad[0])
        raise MapError(
            f"{path}: line {first + row}: map row has {lengths[row]} characters, but "
            f"the header says width {width}; fix the row or the width line"
        )
    return rows


def _movingai_states(path, rows, first, height, width):
    """The pixel states of the map rows, through the terrain character table."""
    chars = np.frombuffer(b"".join(rows), dtype=np.uint8).reshape(height, width)
    state = _MOVINGAI_LUT[chars]
    invalid = np.flatnonzero(state.ravel() == 255)
    if invalid.size:
        row, col = divmod(int(invalid[0]), width)
        char = bytes([chars[row, col]]).decode("latin-1")
        raise MapError(
            f"{path}: line {first + row}, column {col + 1}: unknown terrain character "
            f"{char!r} ({invalid.size} unknown in all); use . G S (free) or "
            f"@ O T W (blocked)"
        )
    return np.where(state == 0, _FREE, _OCCUPIED).astype(np.uint8)


# --------------------------------------------------------------------------
# Images


@dataclasses.dataclass(frozen=True)
class _Pixels:
    """Decoded pixels: colour (H, W) grey or (H, W, 3) RGB, optional alpha."""

    colour: np.ndarray
    alpha: np.ndarray | None
    maxval: int


def _too_big(path, width, height, max_pixels):
    if width * height > max_pixels:
        raise MapError(
            f"{path} is {width} x {height} = {width * height} pixels, more than "
            f"max_pixels={max_pixels}; downsample the image or raise max_pixels"
        )


def _corrupt(path, exc=None):
    detail = f" ({exc})" if exc is not None and str(exc) else ""
    return MapError(
        f"{path} is truncated or corrupt and cannot be decoded{detail}; re-export "
        f"the image"
    )


def _decode_image(path, head, *, max_pixels):
    fmt = _image_format(head)
    if fmt == "PNM" and head[1:2] in b"56":
        return _decode_binary_pnm(path, head, max_pixels=max_pixels)
    return _decode_with_pillow(path, fmt, head, max_pixels=max_pixels)


_PNM_SCANNER = re.compile(rb"(\s+)|(#[^\r\n]*)|([^\s#]+)")


def _pnm_header(path, head):
    """(magic, width, height, maxval, raster offset) of a binary PGM / PPM."""
    # Tokens are separated by whitespace; a comment runs from # to the end of
    # its line. Exactly one whitespace character follows maxval.
    tokens = []
    pos = 2
    while len(tokens) < 3:
        match = _PNM_SCANNER.match(head, pos)
        if match is None:
            raise _corrupt(path, "incomplete PGM/PPM header")
        if match.group(3):
            tokens.append(match.group(3))
        pos = match.end()
    if pos >= len(head) or not head[pos:pos + 1].isspace():
        raise _corrupt(path, "bad PGM/PPM header")
    try:
        width, height, maxval = (int(t) for t in tokens)
    except ValueError:
        raise _corrupt(path, "bad PGM/PPM header") from None
    if width <= 0 or height <= 0 or not 0 < maxval < 65536:
        raise _corrupt(path, f"bad PGM/PPM header: {width} x {height}, maxval {maxval}")
    return head[1:2], width, height, maxval, pos + 1


def _decode_binary_pnm(path, head, *, max_pixels):
    magic, width, height, maxval, offset = _pnm_header(path, head)
    _too_big(path, width, height, max_pixels)
    channels = 1 if magic == b"5" else 3
    dtype = np.dtype(np.uint8) if maxval < 256 else np.dtype(">u2")
    count = width * height * channels
    with open(path, "rb") as fp:
        fp.seek(offset)
        data = np.fromfile(fp, dtype=dtype, count=count)
    if data.size < count:
        raise _corrupt(path, f"{data.size} of {count} samples present after the header")
    data = data.astype(dtype.newbyteorder("="), copy=False)
    over = int(np.count_nonzero(data > maxval)) if maxval not in (255, 65535) else 0
    if over:
        raise _corrupt(path, f"{over} samples above its maxval {maxval}")
    shape = (height, width) if channels == 1 else (height, width, 3)
    return _Pixels(colour=data.reshape(shape), alpha=None, maxval=maxval)


def _open_with_pillow(fp, fmt):
    # The plugin classes are used directly rather than PIL.Image.open, so that
    # Pillow's global decompression-bomb limit (a warning above 89 M pixels and
    # an error above 179 M) never fires: max_pixels, checked against the size
    # read lazily from the header, is the only limit and its message wins.
    plugin = {
        "PNG": PngImagePlugin.PngImageFile,
        "PNM": PpmImagePlugin.PpmImageFile,
        "JPEG": JpegImagePlugin.JpegImageFile,
        "BMP": BmpImagePlugin.BmpImageFile,
    }[fmt]
    return plugin(fp)


# What Pillow raises on a damaged file.
_PILLOW_ERRORS = (
    OSError,
    SyntaxError,
    ValueError,
    EOFError,
    struct.error,
    IndexError,
    TypeError,
    KeyError,
    zlib.error,
)


def _decode_with_pillow(path, fmt, head, *, max_pixels):
    errors = _PILLOW_ERRORS
    with open(path, "rb") as fp:
        try:
            im = _open_with_pillow(fp, fmt)
        except errors as exc:
            raise _corrupt(path, exc) from None
        width, height = im.size
        _too_big(path, width, height, max_pixels)
        try:
            im.load()
            pixels = _pillow_pixels(path, im, head)
        except MapError:
            raise
        except errors as exc:
            raise _corrupt(path, exc) from None

    if fmt == "PNG" and len(head) >= 26 and head[24] == 16 and head[25] in (2, 4, 6):
        # 16-bit RGB, grey + alpha or RGBA: Pillow has kept only the high byte of
        # each sample (it has just checked that the file is intact). OpenCV keeps
        # all 16 bits; it returns B, G, R (A) and expands grey + alpha to B = G = R.
        # Imported here: only these files need it, and it is slow to import.
        import cv2

        data = np.fromfile(path, dtype=np.uint8)
        array = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
        if (
            array is None
            or array.dtype != np.uint16
            or array.ndim != 3
            or array.shape[:2] != (height, width)
            or array.shape[2] not in (3, 4)
        ):
            raise _corrupt(path, "16-bit colour PNG not decoded")
        alpha = array[..., 3] if array.shape[2] == 4 else None
        pixels = _Pixels(colour=array[..., 2::-1], alpha=alpha, maxval=65535)
    return pixels


def _pillow_pixels(path, im, head):
    mode = im.mode
    info = im.info
    if mode in ("P", "PA"):
        transparent = mode == "PA" or "transparency" in info
        im = im.convert("RGBA" if transparent else "RGB")
        mode = im.mode
    array = np.asarray(im)
    alpha = None
    if mode == "1":
        colour, maxval = array.astype(np.uint8), 1
    elif mode == "L":
        colour, maxval = array, 255
    elif mode == "LA":
        colour, alpha, maxval = array[..., 0], array[..., 1], 255
    elif mode in ("I;16", "I;16B", "I;16L", "I;16N"):
        colour, maxval = array.astype(np.uint16), 65535
    elif mode == "I":
        # 16-bit grey (plain PGM with maxval > 255, rescaled by Pillow to 65535).
        if array.size and (array.min() < 0 or array.max() > 65535):
            raise MapError(
                f"{path}: 32-bit integer pixels are not supported; save the map as "
                f"8- or 16-bit grey"
            )
        colour, maxval = array.astype(np.uint16), 65535
    elif mode == "RGB":
        colour, maxval = array, 255
    elif mode == "RGBA":
        colour, alpha, maxval = array[..., :3], array[..., 3], 255
    else:
        raise MapError(
            f"{path}: pixel mode {mode} is not supported; save the map as grey, RGB "
            f"or RGBA"
        )
    key = info.get("transparency") if alpha is None and mode != "RGBA" else None
    if key is not None:
        # A colour key (PNG tRNS chunk on a grey or RGB image): that colour is
        # transparent, every other pixel opaque.
        if colour.ndim == 3 and isinstance(key, tuple) and len(key) == 3:
            opaque = np.any(colour != np.asarray(key, dtype=colour.dtype), axis=-1)
        elif colour.ndim == 2 and isinstance(key, int):
            bit_depth = (
                head[24] if head.startswith(_PNG_MAGIC) and len(head) > 24 else 8
            )
            if mode == "L" and bit_depth < 8:
                key = key * (255 // (2**bit_depth - 1))
            opaque = colour != key
        else:
            opaque = None
        if opaque is not None:
            alpha = np.where(opaque, maxval, 0).astype(colour.dtype)
    return _Pixels(colour=colour, alpha=alpha, maxval=maxval)


def _classify(pixels, *, mode, negate, occupied_thresh, free_thresh):
    """Pixel states (H, W) uint8 under map_server's rules.

    The channel sum S is an integer in [0, n M], so every rule is evaluated
    once per possible S in a lookup table and then indexed by the image.
    """
    colour, alpha, maxval = pixels.colour, pixels.alpha, pixels.maxval
    sum_dtype = np.uint16 if maxval < 256 else np.uint32
    grey = colour.ndim == 2
    if grey:
        total, n = colour, 1
    else:
        total, n = colour.sum(axis=-1, dtype=sum_dtype), 3
    if mode == "trinary" and alpha is not None:
        if grey:
            total = colour.astype(sum_dtype) * 3
        total = total + alpha.astype(sum_dtype)
        n = 4

    levels = np.arange(n * maxval + 1, dtype=np.float64)
    shade = levels / float(n * maxval)
    if mode == "raw":
        s = 1.0 - shade if negate else shade
        value = np.floor(s * 255.0 + 0.5)
        lut = np.where(
            value == 0, _FREE, np.where(value <= 100, _OCCUPIED, _UNKNOWN)
        ).astype(np.uint8)
    else:
        occ = shade if negate else 1.0 - shade
        between = _UNKNOWN if mode == "trinary" else _PARTIAL
        lut = np.where(
            occ > occupied_thresh,
            _OCCUPIED,
            np.where(occ < free_thresh, _FREE, between),
        ).astype(np.uint8)
    state = lut[total]
    if mode == "scale" and alpha is not None:
        state[alpha != maxval] = _UNKNOWN
    return state


# --------------------------------------------------------------------------
# Argument checks


def _describe_array(value):
    if isinstance(value, np.ndarray):
        return f"{value.ndim}-D array of {value.dtype} with shape {value.shape}"
    return type(value).__name__
