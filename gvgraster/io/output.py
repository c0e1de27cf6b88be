"""Writing results: an output folder that appears whole or not at all.

Files are written into a temporary folder beside the destination, which is
renamed into place only when every file is complete, so a killed run leaves
no half-written result; a folder that already holds files is never touched
unless the caller asks for it to be replaced.
"""

import json
import os
import shutil
import tempfile
from pathlib import Path

import cv2
import numpy as np

from gvgraster.exceptions import OutputError, Param
from gvgraster.io._rows import csv_rows, json_points

__all__ = ["check_output_dir", "atomic_output_dir", "write_json", "JSONPoints", "write_png", "write_csv"]


def check_output_dir(path, *, force=False, inputs=()):
    """Refuse an output folder that cannot or may not be written.

    Parameters
    ----------
    path : str or os.PathLike
    force : bool
        Allow replacing a folder that already holds files.
    inputs : sequence of paths
        Files the run reads; a folder holding one of them is never replaced,
        even with ``force``.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    OutputError
        If ``path`` is a file, or a non-empty folder without ``force``.
    """
    path = Path(path)
    here = path.resolve()
    for item in inputs:
        if item is not None and here in Path(item).resolve().parents:
            raise OutputError(Param("out", path), f" holds the input {item}; choose another folder")
    if path.exists() and not path.is_dir():
        raise OutputError(Param("out", path), " is a file, not a folder; name a folder")
    if path.is_dir() and any(path.iterdir()) and not force:
        raise OutputError(f"{path} already holds a result; pass ", Param("force", True), " to replace it, or another ",
                          Param("out", "FOLDER"))
    parent = path.resolve().parent
    if parent.exists() and not os.access(parent, os.W_OK):
        raise OutputError(f"cannot write in {parent}; choose another ", Param("out", "FOLDER"))
    return path


class atomic_output_dir:
    """Context manager yielding a temporary folder that becomes ``path``.

    On success the temporary folder replaces ``path`` (an existing folder is
    removed only then, so ``force`` replaces it whole); on an exception it is
    deleted and ``path`` is left as it was. Without ``force`` the move is
    one rename that fails if a result has appeared at ``path`` since the
    check (a concurrent run): of two runs with the same folder, one wins
    and the other gets an :class:`OutputError`, and nothing is left behind.
    """

    def __init__(self, path, *, force=False, inputs=()):
        self.path = check_output_dir(path, force=force, inputs=inputs)
        self.force = force
        self.tmp = None

    def __enter__(self):
        parent = self.path.resolve().parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
            self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.partial-", dir=parent))
        except OSError as exc:
            raise OutputError(f"cannot create the output folder {self.path}: {exc.strerror}") from exc
        return self.tmp

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            return False
        if not self.force:
            # One atomic rename, which fails if another run has put a result
            # there since the check (it replaces only an empty folder).
            try:
                os.rename(self.tmp, self.path)
            except OSError:
                shutil.rmtree(self.tmp, ignore_errors=True)
                raise OutputError(f"{self.path} already holds a result (another run wrote it meanwhile); pass ",
                                  Param("force", True), " to replace it, or another ", Param("out", "FOLDER")) from None
            return False
        old = None
        if self.path.exists():
            old = self.path.with_name(f".{self.path.name}.old-{os.getpid()}")
            os.replace(self.path, old)
        os.replace(self.tmp, self.path)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return False


def _plain(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


class JSONPoints:
    """(P, 2) float points that :func:`write_json` writes as it would write
    ``np.round(points, 9).tolist()``, the same text, by a compiled loop
    (:func:`gvgraster.io._rows.json_points`): for point lists of millions."""

    __slots__ = ("points",)

    def __init__(self, points):
        self.points = np.ascontiguousarray(points, float).reshape(-1, 2)


_MARK = "\x00points\x00"  # where write_json puts a JSONPoints' text; json.dumps writes it as below
_MARKED = json.dumps(_MARK).encode()


def write_json(path, data):
    """Write ``data`` as compact JSON with a final newline (compact, so that
    the C encoder writes large point lists fast; :class:`JSONPoints` faster
    still)."""
    points = []

    def plain(value):
        if isinstance(value, JSONPoints):
            points.append(json_points(value.points))
            return _MARK
        return _plain(value)

    text = json.dumps(data, separators=(",", ":"), default=plain, allow_nan=False).encode()
    pieces = text.split(_MARKED)
    if len(pieces) != len(points) + 1:
        raise OutputError(f"could not write {path}: a string of the data is write_json's mark")
    Path(path).write_bytes(b"".join(piece for pair in zip(pieces, points + [b"\n"]) for piece in pair))


# How the PNGs are encoded, chosen by measurement on label and mask images
# (cells.png, free.png): every row filtered by the one above (labels and
# walls repeat from row to row), and deflate told to look for runs. At
# 4096^2 a 16-bit cells.png takes 162 ms and 71 KB this way, 329 ms and
# 177 KB with libpng's adaptive filters; an 8192^2 mask 259 ms and 85 KB
# against 793 ms and 333 KB. The pixels are the same. OpenCV before 4.11
# has no filter setting, and keeps its adaptive one.
_PNG = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_RLE]
if hasattr(cv2, "IMWRITE_PNG_FILTER"):
    _PNG += [cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP]


def write_png(path, image):
    """Write an 8- or 16-bit single-channel PNG, or an RGB uint8 image."""
    image = np.ascontiguousarray(image)
    if image.ndim == 3:
        image = image[..., ::-1]  # cv2 writes BGR
    if not cv2.imwrite(str(path), image, _PNG):
        raise OutputError(f"could not write {path}")


def write_csv(path, header, columns, kinds, words=()):
    """Write a CSV file: the line ``header``, then a row for each index of
    the equal-length ``columns``, one per character of ``kinds``: ``d``
    integers, ``f`` floats as ``%.6f``, ``w`` indices into ``words``
    written as those words. The text is that of Python's ``f"{x:.6f}"``
    and ``str``, written by a compiled loop (:mod:`gvgraster.io._rows`)."""
    with open(path, "wb") as handle:
        handle.write(header.encode() + b"\n")
        handle.write(csv_rows(list(columns), kinds, list(words)))
