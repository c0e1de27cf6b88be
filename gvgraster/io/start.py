"""The start file: robots' initial positions, one row ``x,y`` a robot."""

import csv
import os

import numpy as np

from gvgraster.exceptions import MapError, Param

__all__ = ["read_start"]


def read_start(path: str | os.PathLike) -> np.ndarray:
    """(K, 2) world positions x, y from a CSV file (a header row and
    ``#`` comments allowed)."""
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            rows = [r for r in csv.reader(handle) if r and not r[0].lstrip().startswith("#")]
    except OSError as exc:
        raise MapError("cannot read ", Param("start", path), f": {exc.strerror}") from None
    if rows and not _is_number(rows[0][0]):
        rows = rows[1:]  # a header
    try:
        xy = np.array([[float(r[0]), float(r[1])] for r in rows])
    except (ValueError, IndexError):
        raise MapError(Param("start", path), ": every row must be two numbers x,y") from None
    if xy.size == 0 or not np.isfinite(xy).all():
        raise MapError(Param("start", path), ": needs at least one row of finite x,y")
    return xy


def _is_number(text):
    try:
        float(text)
    except ValueError:
        return False
    return True
