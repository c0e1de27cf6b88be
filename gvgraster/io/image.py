"""Images: the header read, the pixels decoded, and each pixel classified
by map_server's rules (free, occupied, unknown).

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
"""

from __future__ import annotations

import dataclasses
import difflib
import re
import struct
import zlib

import numpy as np
from PIL import BmpImagePlugin, JpegImagePlugin, PngImagePlugin, PpmImagePlugin

from gvgraster.exceptions import MapError

__all__ = ["read_head", "image_format", "other_format", "decode_image", "classify",
           "FREE", "OCCUPIED", "UNKNOWN", "PARTIAL", "DEFAULT_NEGATE", "DEFAULT_OCCUPIED_THRESH",
           "DEFAULT_FREE_THRESH", "DEFAULT_MODE", "MAP_MODES"]

# map_server's defaults (ROS 1 map_server and ROS 2 nav2 agree on these).
DEFAULT_NEGATE = False
DEFAULT_OCCUPIED_THRESH = 0.65
DEFAULT_FREE_THRESH = 0.196
DEFAULT_MODE = "trinary"
MAP_MODES = ("trinary", "scale", "raw")


# Pixel states, as stored in the uint8 lookup tables below.
FREE, OCCUPIED, UNKNOWN, PARTIAL = 0, 1, 2, 3

_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
_HEAD_BYTES = 64 * 1024
_IMAGE_SUFFIXES = (".png", ".pgm", ".ppm", ".pbm", ".pnm", ".jpg", ".jpeg", ".bmp")


def read_head(path, *, named_by=None):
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


def image_format(head):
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


def other_format(head):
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


def decode_image(path, head, *, max_pixels):
    fmt = image_format(head)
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


def classify(pixels, *, mode, negate, occupied_thresh, free_thresh):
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
            value == 0, FREE, np.where(value <= 100, OCCUPIED, UNKNOWN)
        ).astype(np.uint8)
    else:
        occ = shade if negate else 1.0 - shade
        between = UNKNOWN if mode == "trinary" else PARTIAL
        lut = np.where(
            occ > occupied_thresh,
            OCCUPIED,
            np.where(occ < free_thresh, FREE, between),
        ).astype(np.uint8)
    state = lut[total]
    if mode == "scale" and alpha is not None:
        state[alpha != maxval] = UNKNOWN
    return state
