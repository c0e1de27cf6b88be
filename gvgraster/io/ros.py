"""ROS map_server YAML: its keys read and checked, and its image read and
classified (:mod:`gvgraster.io.image`)."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import yaml

from gvgraster.exceptions import GvgrasterWarning, MapError
from gvgraster.io.image import (DEFAULT_FREE_THRESH, DEFAULT_MODE, DEFAULT_NEGATE, DEFAULT_OCCUPIED_THRESH,
                                MAP_MODES, classify, decode_image, image_format, other_format,
                                read_head)

__all__ = ["read_ros_map"]

_YAW_TOLERANCE = 1e-9


def read_ros_map(path, *, max_pixels):
    """(state, meta, where) of a ROS map YAML: its image's pixel states, its keys
    (see :func:`_read_yaml`) and the place named in messages."""
    meta = _read_yaml(path)
    image_path = _yaml_image_path(path, meta["image"])
    image_head = read_head(image_path, named_by=path)
    if image_format(image_head) is None:
        raise MapError(
            f"{path}: its image {image_path} is not a PNG, PGM/PPM/PBM, JPEG or "
            f"BMP image{other_format(image_head)}; point image: at one"
        )
    pixels = decode_image(image_path, image_head, max_pixels=max_pixels)
    state = classify(
        pixels,
        mode=meta["mode"],
        negate=meta["negate"],
        occupied_thresh=meta["occupied_thresh"],
        free_thresh=meta["free_thresh"],
    )
    return state, meta, f"{path} (image {image_path})"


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
    mode = doc.get("mode", DEFAULT_MODE)
    if mode not in MAP_MODES:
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
    negate = doc.get("negate", int(DEFAULT_NEGATE))
    if isinstance(negate, bool):
        return negate
    if isinstance(negate, int) and negate in (0, 1):
        return bool(negate)
    raise MapError(f"{path}: negate must be 0 or 1; got {negate!r}; fix negate:")


def _yaml_thresholds(doc, path):
    """(occupied_thresh, free_thresh), each in [0, 1], free below occupied."""
    occupied_thresh = _yaml_number(
        doc, "occupied_thresh", path, default=DEFAULT_OCCUPIED_THRESH
    )
    free_thresh = _yaml_number(doc, "free_thresh", path, default=DEFAULT_FREE_THRESH)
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
