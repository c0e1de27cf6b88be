# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
"""The compiled part of :mod:`gvgraster.io.output`.

:func:`csv_rows`
    Rows of integers, ``%.6f`` floats and strings as CSV text: the same
    text as Python's ``f"{x:.6f}"``, which rounds the exact binary value
    correctly, several times faster than a Python loop over the rows.
:func:`json_points`
    (P, 2) points as the JSON text of ``np.round(points, 9).tolist()``.
"""


cdef inline int _integer(char* out, long long value) noexcept nogil:
    """``value`` in decimal at ``out``; its width."""
    cdef char digits[24]
    cdef int n = 0, width = 0
    cdef unsigned long long v = <unsigned long long>(-value) if value < 0 else <unsigned long long>value
    if value < 0:
        out[0] = b"-"
        width = 1
    while True:
        digits[n] = <char>(48 + v % 10)
        n += 1
        v //= 10
        if v == 0:
            break
    while n:
        n -= 1
        out[width] = digits[n]
        width += 1
    return width


cdef inline int _fixed6(char* out, double x) noexcept nogil:
    """``x`` as ``%.6f`` at ``out``; its width. Where ``x * 1e6``, rounded,
    is surely the nearest integer to the exact ``x`` times a million (its
    error, at most about 1e-4 below a million, is well inside its distance
    to a half), the digits are those of that integer; else, and beyond a
    million, they are ``snprintf``'s (correctly rounded, like Python's)."""
    cdef double a = fabs(x), scaled, below
    cdef long long n
    cdef int width = 0, k
    if x != x:
        return snprintf(out, 400, "nan")  # Python's, whatever the sign
    if not isfinite(x) or a >= 1e6:
        return snprintf(out, 400, "%.6f", x)  # at most 318 characters
    scaled = a * 1e6
    below = floor(scaled)
    if fabs(scaled - below - 0.5) < 1e-3:
        return snprintf(out, 400, "%.6f", x)  # at most 318 characters
    n = <long long>below + (1 if scaled - below > 0.5 else 0)
    if signbit(x):
        out[0] = b"-"
        width = 1
    width += _integer(out + width, n // 1000000)
    out[width] = b"."
    n %= 1000000
    for k in range(6, 0, -1):
        out[width + k] = <char>(48 + n % 10)
        n //= 10
    return width + 7


from libc.math cimport fabs, floor, isfinite, rint, signbit
from libc.stdio cimport snprintf
from libc.stdlib cimport free, malloc, realloc
from libc.string cimport memcpy

import numpy as np


def csv_rows(list columns, str kinds, list words):
    """CSV text (bytes, ``\\n`` after every row) of ``columns``, equal-length
    1-D arrays, one per character of ``kinds``: ``d`` an int64 column written
    as an integer, ``f`` a float64 column written ``%.6f``, ``w`` an int64
    column of indices into ``words`` (str), written as that word."""
    cdef Py_ssize_t n_cols = len(kinds), rows = len(columns[0]) if columns else 0, i, j, used = 0, room
    cdef int width
    cdef char scratch[512]
    cdef char* out
    cdef char* grown
    encoded = [w.encode() for w in words]
    cdef list texts = encoded
    cdef bytes word
    cdef char kind
    cdef bytes code = kinds.encode()
    if any(len(column) != rows for column in columns) or len(columns) != n_cols:
        raise ValueError("csv_rows: one column for each kind, all of one length")
    int_array, float_array = np.zeros((n_cols, rows), np.int64), np.zeros((n_cols, rows), np.float64)
    for j in range(n_cols):
        if kinds[j] == "f":
            float_array[j] = columns[j]
        else:
            int_array[j] = columns[j]
            if kinds[j] == "w" and rows and (int_array[j].min() < 0 or int_array[j].max() >= len(words)):
                raise ValueError("csv_rows: a word index is out of range")
    cdef long long[:, ::1] ints = int_array
    cdef double[:, ::1] floats = float_array
    room = 16 * rows * n_cols + 1024  # grown as needed
    out = <char*>malloc(room)
    if out == NULL:
        raise MemoryError()
    try:
        for i in range(rows):
            for j in range(n_cols):
                kind = code[j]
                if kind == ord("f"):
                    width = _fixed6(scratch, floats[j, i])
                elif kind == ord("d"):
                    width = _integer(scratch, ints[j, i])
                else:
                    word = texts[ints[j, i]]
                    width = len(word)
                if width < 0 or width >= <int>sizeof(scratch) - 1:
                    raise ValueError("csv_rows: a value does not fit a field")
                if used + width + 1 > room:
                    room = 2 * room + width + 1
                    grown = <char*>realloc(out, room)
                    if grown == NULL:
                        raise MemoryError()
                    out = grown
                if kind == ord("w"):
                    memcpy(out + used, <char*>word, width)
                else:
                    memcpy(out + used, scratch, width)
                used += width
                out[used] = b"," if j < n_cols - 1 else b"\n"
                used += 1
        return out[:used]
    finally:
        free(out)


cdef int _rounded9(char* out, double x) except -1:
    """``repr(float(np.round(x, 9)))`` at ``out``; its width. numpy rounds
    as ``rint(x * 1e9) / 1e9``, the double nearest the decimal ``n`` times
    1e-9 (``n = rint(x * 1e9)``; a division is correctly rounded); of 15
    significant digits or fewer, that decimal is the shortest that reads
    back as it, so its digits, less trailing zeros, are the repr's. Values
    whose repr has an exponent (below 1e-4 or of more digits) are written
    by Python."""
    cdef double n = rint(x * 1e9), a = fabs(n)
    cdef long long whole, part
    cdef int width = 0, k, last
    if not isfinite(n):  # as json refuses numpy's inf and nan (x beyond about 1.8e299 too)
        raise ValueError("Out of range float values are not JSON compliant")
    if a == 0.0:
        return snprintf(out, 8, "-0.0" if signbit(n) else "0.0")
    if not 1e5 <= a < 1e15:
        text = repr(n / 1e9).encode()
        if len(text) >= 64:
            raise ValueError("a coordinate does not fit a field")
        memcpy(out, <char*>text, len(text))
        return len(text)
    if n < 0:
        out[0] = b"-"
        width = 1
    whole, part = <long long>a // 1000000000, <long long>a % 1000000000
    width += _integer(out + width, whole)
    out[width] = b"."
    for k in range(9, 0, -1):
        out[width + k] = <char>(48 + part % 10)
        part //= 10
    last = width + 9
    while last > width + 1 and out[last] == b"0":
        last -= 1
    return last + 1


def json_points(const double[:, ::1] points):
    """The JSON text (bytes) of ``np.round(points, 9).tolist()`` for
    ``points`` (P, 2), as ``json.dumps`` with separators ``","`` and ``":"``
    writes it: ``[[x,y],...]``, every float as its ``repr``."""
    cdef Py_ssize_t n = points.shape[0], i, used = 0
    cdef char* out
    if points.shape[1] != 2:
        raise ValueError("json_points: points must be (P, 2)")
    out = <char*>malloc(2 + n * (2 * 64 + 4))
    if out == NULL:
        raise MemoryError()
    try:
        out[used] = b"["
        used += 1
        for i in range(n):
            if i:
                out[used] = b","
                used += 1
            out[used] = b"["
            used += 1
            used += _rounded9(out + used, points[i, 0])
            out[used] = b","
            used += 1
            used += _rounded9(out + used, points[i, 1])
            out[used] = b"]"
            used += 1
        out[used] = b"]"
        used += 1
        return out[:used]
    finally:
        free(out)
