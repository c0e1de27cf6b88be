"""MovingAI ``.map`` files: the header and the rows of terrain characters."""

from __future__ import annotations

import numpy as np

from gvgraster.exceptions import MapError
from gvgraster.io.image import FREE, OCCUPIED

__all__ = ["read_movingai"]

# MovingAI terrain: 0 free, 1 blocked, 255 not a terrain character.
_MOVINGAI_LUT = np.full(256, 255, dtype=np.uint8)
_MOVINGAI_LUT[np.frombuffer(b".GS", dtype=np.uint8)] = 0
_MOVINGAI_LUT[np.frombuffer(b"@OTW", dtype=np.uint8)] = 1
_MOVINGAI_LUT.flags.writeable = False


# --------------------------------------------------------------------------
# MovingAI


def read_movingai(path, *, max_pixels):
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
    return np.where(state == 0, FREE, OCCUPIED).astype(np.uint8)
