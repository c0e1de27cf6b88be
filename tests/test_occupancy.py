"""Tests of gvgraster.io.occupancy: map files in, free mask and frame out.

The rules are checked three ways: hand-made tiny images with values on both
sides of every threshold, a reference implementation of map_server's rules
written here independently of the module (it decodes with OpenCV where the
module uses Pillow, and computes the shade per pixel in floating point where the
module uses a lookup table), and the public maps in ../shared/maps-public.
"""

from __future__ import annotations

import hashlib
import io
import struct
import tempfile
import warnings
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from PIL import Image

from gvgraster.exceptions import GvgrasterError, GvgrasterWarning, MapError
from gvgraster.io.occupancy import (
    OccupancyMap,
    pixel_to_world,
    read_map,
    world_to_pixel,
)

HERE = Path(__file__).parent
BAD_INPUTS_DIR = HERE / "bad_inputs"
PUBLIC_MAPS = Path(__file__).parents[2] / "shared" / "maps-public"

# --------------------------------------------------------------------------
# Writers and the independent reference


def _chunk(kind: bytes, data: bytes) -> bytes:
    crc = zlib.crc32(kind + data) & 0xFFFFFFFF
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)


def png_bytes(array, *, bit_depth=8, extra=()):
    """A PNG written by hand, so that tests control every sample exactly.

    array: (H, W) grey, (H, W, 2) grey + alpha, (H, W, 3) RGB or (H, W, 4) RGBA.
    extra: (chunk type, data) pairs written before IDAT (e.g. tRNS).
    """
    a = np.asarray(array)
    channels = 1 if a.ndim == 2 else a.shape[2]
    colour_type = {1: 0, 2: 4, 3: 2, 4: 6}[channels]
    height, width = a.shape[:2]
    raw = a.astype(">u2" if bit_depth == 16 else np.uint8).reshape(height, -1)
    scanlines = b"".join(b"\x00" + raw[r].tobytes() for r in range(height))
    ihdr = struct.pack(">IIBBBBB", width, height, bit_depth, colour_type, 0, 0, 0)
    body = b"".join(_chunk(k, d) for k, d in extra)
    return (
        b"\x89PNG\r\n\x1a\n"
        + _chunk(b"IHDR", ihdr)
        + body
        + _chunk(b"IDAT", zlib.compress(scanlines))
        + _chunk(b"IEND", b"")
    )


def pnm_bytes(array, *, maxval=255):
    a = np.asarray(array)
    magic = b"P5" if a.ndim == 2 else b"P6"
    height, width = a.shape[:2]
    dtype = ">u2" if maxval > 255 else np.uint8
    header = b"%s\n# test\n%d %d\n%d\n" % (magic, width, height, maxval)
    return header + a.astype(dtype).tobytes()


def write(path: Path, data) -> Path:
    path.write_bytes(data if isinstance(data, bytes) else data.encode())
    return path


def write_yaml(folder: Path, image: str, name="map.yaml", **keys) -> Path:
    doc = {"image": image, "resolution": 0.05, "origin": [0.0, 0.0, 0.0]}
    doc.update(keys)
    doc = {k: v for k, v in doc.items() if v is not None}
    return write(folder / name, yaml.safe_dump(doc))


def reference(
    colour,
    alpha=None,
    *,
    maxval=255,
    mode="trinary",
    negate=False,
    occupied_thresh=0.65,
    free_thresh=0.196,
):
    """(free, unknown) per map_server's rules, pixel by pixel in floating point.

    colour: (H, W) grey or (H, W, 3) RGB samples; alpha: (H, W) or None.
    """
    colour = np.asarray(colour, dtype=np.float64)
    planes = [colour] * 3 if colour.ndim == 2 else [colour[..., i] for i in range(3)]
    if mode == "trinary" and alpha is not None:
        planes.append(np.asarray(alpha, dtype=np.float64))
    shade = (sum(planes) / len(planes)) / maxval
    if mode == "raw":
        value = np.floor((1.0 - shade if negate else shade) * 255.0 + 0.5)
        return value == 0, value > 100
    occ = shade if negate else 1.0 - shade
    occupied = occ > occupied_thresh
    free = ~occupied & (occ < free_thresh)
    unknown = ~occupied & ~free
    if mode == "scale":
        transparent = (
            np.zeros(shade.shape, bool)
            if alpha is None
            else np.asarray(alpha) != maxval
        )
        free &= ~transparent
        unknown = transparent
    return free, unknown


def decode_with_opencv(path: Path):
    """(colour, alpha, maxval) decoded by OpenCV, not by the module's Pillow."""
    array = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert array is not None, f"OpenCV cannot read {path}"
    maxval = 65535 if array.dtype == np.uint16 else 255
    if array.ndim == 2:
        return array, None, maxval
    if array.shape[2] == 3:
        return array[..., ::-1], None, maxval
    return array[..., 2::-1], array[..., 3], maxval


def first_difference(a, b):
    """'pixel (r, c): a=x b=y', or '' when the arrays are equal."""
    diff = np.argwhere(a != b)
    if diff.size == 0:
        return ""
    r, c = diff[0]
    return f"{len(diff)} pixels differ; first at (row {r}, col {c}): {a[r, c]} vs {b[r, c]}"


def assert_same(result: OccupancyMap, free, unknown):
    assert result.free.shape == free.shape
    assert not first_difference(result.free, free), first_difference(result.free, free)
    assert not first_difference(result.unknown, unknown), first_difference(
        result.unknown, unknown
    )


# A grey strip with values on both sides of both default thresholds:
# occ = 1 - v/255 > 0.65 <=> v <= 89; occ < 0.196 <=> v >= 206.
STRIP = np.array([[0, 89, 90, 128, 205, 206, 255]], dtype=np.uint8)
STRIP_FREE = np.array([[0, 0, 0, 0, 0, 1, 1]], dtype=bool)
STRIP_UNKNOWN = np.array([[0, 0, 1, 1, 1, 0, 0]], dtype=bool)


# --------------------------------------------------------------------------
# Plain images and the default rules


@pytest.mark.parametrize(
    "suffix, encode",
    [
        (".png", lambda a: png_bytes(a)),
        (".pgm", lambda a: pnm_bytes(a)),
        (".pgm-plain", None),
        (".bmp", None),
    ],
    ids=["png", "pgm", "plain-pgm", "bmp"],
)
def test_grey_thresholds(tmp_path, suffix, encode):
    if suffix == ".pgm-plain":
        text = "P2\n7 1\n255\n" + " ".join(str(v) for v in STRIP.ravel()) + "\n"
        path = write(tmp_path / "strip.pgm", text)
    elif suffix == ".bmp":
        path = tmp_path / "strip.bmp"
        Image.fromarray(STRIP).save(path)
    else:
        path = write(tmp_path / f"strip{suffix}", encode(STRIP))
    result = read_map(path)
    assert_same(result, STRIP_FREE, STRIP_UNKNOWN)
    assert result.resolution == 1.0 and result.origin == (0.0, 0.0)
    assert result.source == str(path)


def test_unknown_free_option(tmp_path):
    path = write(tmp_path / "strip.png", png_bytes(STRIP))
    result = read_map(path, unknown="free")
    assert_same(result, STRIP_FREE | STRIP_UNKNOWN, STRIP_UNKNOWN)


def test_image_format_found_by_content_not_extension(tmp_path):
    path = write(tmp_path / "strip.dat", png_bytes(STRIP))
    assert_same(read_map(path), STRIP_FREE, STRIP_UNKNOWN)


def test_keyword_frame_for_plain_image(tmp_path):
    path = write(tmp_path / "strip.png", png_bytes(STRIP))
    result = read_map(path, resolution=0.05, origin=(-1, 2.5))
    assert result.resolution == 0.05 and result.origin == (-1.0, 2.5)


def test_rgb_mean_of_channels(tmp_path):
    rgb = np.array(
        [[[255, 255, 108], [255, 255, 105], [255, 0, 0], [0, 0, 0], [90, 90, 90]]],
        dtype=np.uint8,
    )
    # means 206 (free), 205 (unknown), 85 (occupied), 0 (occupied), 90 (unknown)
    result = read_map(write(tmp_path / "rgb.png", png_bytes(rgb)))
    assert_same(
        result, np.array([[1, 0, 0, 0, 0]], bool), np.array([[0, 1, 0, 0, 1]], bool)
    )
    ppm = read_map(write(tmp_path / "rgb.ppm", pnm_bytes(rgb)))
    assert_same(ppm, result.free, result.unknown)


def test_rgba_trinary_averages_alpha(tmp_path):
    rgba = np.array(
        [
            [
                [255, 255, 255, 255],  # 255: free
                [255, 255, 255, 0],  # 191.25: unknown, though the colour is white
                [206, 206, 206, 206],  # 206: free
                [0, 0, 0, 255],  # 63.75: occupied
                [255, 255, 255, 159],  # 231: free
                [100, 100, 100, 255],  # 138.75: unknown
            ]
        ],
        dtype=np.uint8,
    )
    result = read_map(write(tmp_path / "rgba.png", png_bytes(rgba)))
    assert_same(
        result,
        np.array([[1, 0, 1, 0, 1, 0]], bool),
        np.array([[0, 1, 0, 0, 0, 1]], bool),
    )
    free, unknown = reference(rgba[..., :3], rgba[..., 3])
    assert_same(result, free, unknown)


def test_grey_alpha_follows_nav2(tmp_path):
    # nav2 (GraphicsMagick) reads grey as r = g = b: shade = (3 l + a) / 4.
    la = np.array([[[206, 206], [255, 0], [0, 255], [255, 254]]], dtype=np.uint8)
    result = read_map(write(tmp_path / "la.png", png_bytes(la)))
    assert_same(result, np.array([[1, 0, 0, 1]], bool), np.array([[0, 1, 0, 0]], bool))


def test_palette_png_with_and_without_transparency(tmp_path):
    index = np.array([[0, 1, 2]], dtype=np.uint8)
    palette = [0, 0, 0, 255, 255, 255, 255, 255, 255] + [0] * (256 * 3 - 9)
    im = Image.fromarray(index, "P")
    im.putpalette(palette)
    plain = tmp_path / "palette.png"
    im.save(plain)
    assert_same(read_map(plain), np.array([[0, 1, 1]], bool), np.zeros((1, 3), bool))
    keyed = tmp_path / "palette_trns.png"
    im.save(keyed, transparency=bytes([255, 255, 0]))  # entry 2 fully transparent
    # white with alpha 0 averages to 191.25 in trinary mode: unknown
    assert_same(
        read_map(keyed), np.array([[0, 1, 0]], bool), np.array([[0, 0, 1]], bool)
    )


def test_colour_key_transparency(tmp_path):
    grey = np.array([[255, 254, 0]], dtype=np.uint8)
    path = write(
        tmp_path / "key.png", png_bytes(grey, extra=[(b"tRNS", struct.pack(">H", 255))])
    )
    # 255 is the transparent key: (3 * 255 + 0) / 4 = 191.25 -> unknown
    assert_same(
        read_map(path), np.array([[0, 1, 0]], bool), np.array([[1, 0, 0]], bool)
    )
    rgb = np.array([[[255, 255, 255], [255, 255, 254]]], dtype=np.uint8)
    key = struct.pack(">HHH", 255, 255, 255)
    path = write(tmp_path / "rgbkey.png", png_bytes(rgb, extra=[(b"tRNS", key)]))
    assert_same(read_map(path), np.array([[0, 1]], bool), np.array([[1, 0]], bool))


def test_two_bit_grey_with_colour_key(tmp_path):
    # 2-bit grey 0, 1, 2, 3 reads as 0, 85, 170, 255; the key (raw 3) is white
    ihdr = struct.pack(">IIBBBBB", 4, 1, 2, 0, 0, 0, 0)
    scanline = b"\x00" + bytes([0b00011011])
    data = (
        b"\x89PNG\r\n\x1a\n"
        + _chunk(b"IHDR", ihdr)
        + _chunk(b"tRNS", struct.pack(">H", 3))
        + _chunk(b"IDAT", zlib.compress(scanline))
        + _chunk(b"IEND", b"")
    )
    result = read_map(write(tmp_path / "two_bit.png", data), unknown="free")
    free, unknown = reference(
        np.array([[0, 85, 170, 255]]), np.array([[255, 255, 255, 0]])
    )
    assert_same(result, free | unknown, unknown)
    # with the key applied the white pixel averages to 191.25 (unknown), as do
    # 85 and 170 with their opaque alpha; 0 stays occupied
    np.testing.assert_array_equal(result.unknown, [[False, True, True, True]])


def test_one_bit_png_and_pbm(tmp_path):
    bits = np.array([[0, 255, 255], [255, 0, 255]], dtype=np.uint8)
    expected = bits == 255
    for name in ("bits.png", "bits.pbm", "bits.bmp"):
        path = tmp_path / name
        Image.fromarray(bits).convert("1").save(path)
        with Image.open(path) as im:
            assert im.mode == "1"
        assert_same(read_map(path), expected, np.zeros_like(expected))


def test_jpeg_blocks(tmp_path):
    grey = np.zeros((16, 16), dtype=np.uint8)
    grey[:, 8:] = 255
    path = tmp_path / "blocks.jpg"
    Image.fromarray(grey).save(path, quality=95)
    assert_same(read_map(path), grey == 255, np.zeros_like(grey, dtype=bool))


# 16-bit: occ < 0.196 <=> v >= 52691 and occ > 0.65 <=> v <= 22937; the high
# bytes of 52690 / 52691 (205) and of 22937 / 22938 (89) cannot tell them apart.
GREY16 = np.array([[52691, 52690, 22937, 22938, 65535, 0]], dtype=np.uint16)
GREY16_FREE = np.array([[1, 0, 0, 0, 1, 0]], bool)
GREY16_UNKNOWN = np.array([[0, 1, 0, 1, 0, 0]], bool)


def test_sixteen_bit_grey_png_and_pgm(tmp_path):
    png = write(tmp_path / "g16.png", png_bytes(GREY16, bit_depth=16))
    assert_same(read_map(png), GREY16_FREE, GREY16_UNKNOWN)
    pgm = write(tmp_path / "g16.pgm", pnm_bytes(GREY16, maxval=65535))
    assert_same(read_map(pgm), GREY16_FREE, GREY16_UNKNOWN)


def test_sixteen_bit_colour_keeps_all_bits(tmp_path):
    rgb = np.stack([GREY16] * 3, axis=-1)
    rgb[0, 1] = (52688, 52691, 52691)  # mean 52690 < 0.804 * 65535 = 52690.14: unknown
    expected_free = GREY16_FREE.copy()
    for suffix, data in (
        (".png", png_bytes(rgb, bit_depth=16)),
        (".ppm", pnm_bytes(rgb, maxval=65535)),
    ):
        result = read_map(write(tmp_path / f"rgb16{suffix}", data))
        assert_same(result, expected_free, GREY16_UNKNOWN)
    rgba = np.concatenate(
        [rgb, np.full(rgb.shape[:2] + (1,), 65535, np.uint16)], axis=-1
    )
    rgba[0, 0, 3] = 0  # (3 * 52691 + 0) / 4 = 39518: occ 0.397, unknown
    result = read_map(write(tmp_path / "rgba16.png", png_bytes(rgba, bit_depth=16)))
    free, unknown = reference(rgba[..., :3], rgba[..., 3], maxval=65535)
    assert_same(result, free, unknown)
    assert result.unknown[0, 0]
    la = np.stack([GREY16[0], np.full(6, 65535, np.uint16)], axis=-1)[None]
    la[0, 2:4, 1] = (0, 1)  # l = 22937 or 22938 with alpha ~0: occ 0.91, occupied
    result = read_map(write(tmp_path / "la16.png", png_bytes(la, bit_depth=16)))
    # an opaque alpha is averaged in: (3 * 52690 + 65535) / 4 = 55899.75 is free
    assert_same(result, *reference(la[..., 0], la[..., 1], maxval=65535))
    assert_same(result, np.array([[1, 1, 0, 0, 1, 0]], bool), np.zeros((1, 6), bool))


@pytest.mark.parametrize(
    "maxval, values, free, unknown",
    [
        # occ = 1 - v / 100: 81 -> 0.19 free, 80 -> 0.2 unknown, 34 -> 0.66 occupied
        (100, [81, 80, 36, 34, 100], [1, 0, 0, 0, 1], [0, 1, 1, 0, 0]),
        (1000, [805, 803, 351, 349, 0], [1, 0, 0, 0, 0], [0, 1, 1, 0, 0]),
        (1, [0, 1], [0, 1], [0, 0]),
    ],
    ids=["maxval-100", "maxval-1000", "maxval-1"],
)
def test_pgm_maxval(tmp_path, maxval, values, free, unknown):
    path = write(tmp_path / "m.pgm", pnm_bytes(np.array([values]), maxval=maxval))
    assert_same(read_map(path), np.array([free], bool), np.array([unknown], bool))


def test_plain_pgm_sixteen_bit(tmp_path):
    # plain text P2 with maxval > 255: Pillow rescales to 16 bits (exact here)
    text = "P2\n6 1\n65535\n" + " ".join(str(v) for v in GREY16.ravel()) + "\n"
    assert_same(
        read_map(write(tmp_path / "g16.pgm", text)), GREY16_FREE, GREY16_UNKNOWN
    )


def test_path_forms(tmp_path):
    path = write(tmp_path / "strip.png", png_bytes(STRIP))
    for form in (path, str(path), bytes(path)):
        result = read_map(form)
        assert result.source == str(path)
        assert_same(result, STRIP_FREE, STRIP_UNKNOWN)


# --------------------------------------------------------------------------
# ROS map_server YAML: negate, modes, frame


def test_yaml_frame_and_defaults(tmp_path):
    write(tmp_path / "strip.png", png_bytes(STRIP))
    path = tmp_path / "map.yaml"
    write(path, "image: strip.png\nresolution: 0.05\n")  # only the required keys
    result = read_map(path)
    assert result.resolution == 0.05 and result.origin == (0.0, 0.0)
    assert_same(result, STRIP_FREE, STRIP_UNKNOWN)
    assert result.source == str(path)
    path = write_yaml(tmp_path, "strip.png", origin=[-1.5, 2, 0], resolution=0.1)
    result = read_map(path)
    assert result.resolution == 0.1 and result.origin == (-1.5, 2.0)
    path = write_yaml(tmp_path, "strip.png", origin=[3, 4])  # two elements: yaw 0
    assert read_map(path).origin == (3.0, 4.0)


def test_yaml_image_in_subfolder_and_absolute(tmp_path):
    (tmp_path / "images").mkdir()
    image = write(tmp_path / "images" / "strip.pgm", pnm_bytes(STRIP))
    assert_same(
        read_map(write_yaml(tmp_path, "images/strip.pgm")), STRIP_FREE, STRIP_UNKNOWN
    )
    other = tmp_path / "elsewhere"
    other.mkdir()
    assert_same(read_map(write_yaml(other, str(image))), STRIP_FREE, STRIP_UNKNOWN)


@pytest.mark.parametrize("negate", [1, True], ids=["int", "bool"])
def test_yaml_negate(tmp_path, negate):
    write(tmp_path / "strip.png", png_bytes(STRIP))
    result = read_map(write_yaml(tmp_path, "strip.png", negate=negate))
    # occ = shade: free when v / 255 < 0.196 (v <= 49), occupied when > 0.65 (v >= 166)
    free, unknown = reference(STRIP, negate=True)
    assert_same(result, free, unknown)
    assert_same(
        result,
        np.array([[1, 0, 0, 0, 0, 0, 0]], bool),
        np.array([[0, 1, 1, 1, 0, 0, 0]], bool),
    )


def test_yaml_thresholds(tmp_path):
    write(tmp_path / "strip.png", png_bytes(STRIP))
    result = read_map(
        write_yaml(tmp_path, "strip.png", occupied_thresh=0.9, free_thresh=0.5)
    )
    # occ < 0.5 <=> v > 127.5; occ > 0.9 <=> v < 25.5
    assert_same(
        result,
        np.array([[0, 0, 0, 1, 1, 1, 1]], bool),
        np.array([[0, 1, 1, 0, 0, 0, 0]], bool),
    )


def test_yaml_scale_mode(tmp_path):
    write(tmp_path / "strip.png", png_bytes(STRIP))
    result = read_map(write_yaml(tmp_path, "strip.png", mode="scale"))
    # values between the thresholds are partial occupancy: blocked, not unknown
    assert_same(result, STRIP_FREE, np.zeros_like(STRIP_FREE))
    rgba = np.array(
        [[[255, 255, 255, 255], [255, 255, 255, 254], [0, 0, 0, 0]]], np.uint8
    )
    write(tmp_path / "rgba.png", png_bytes(rgba))
    result = read_map(write_yaml(tmp_path, "rgba.png", mode="scale"))
    # alpha is not averaged in; any non-opaque pixel is unknown
    assert_same(result, np.array([[1, 0, 0]], bool), np.array([[0, 1, 1]], bool))
    trinary = read_map(write_yaml(tmp_path, "rgba.png"))
    assert_same(trinary, np.array([[1, 1, 0]], bool), np.array([[0, 0, 0]], bool))


def test_yaml_raw_mode(tmp_path):
    grey = np.array([[0, 1, 100, 101, 255]], np.uint8)
    write(tmp_path / "raw.pgm", pnm_bytes(grey))
    result = read_map(write_yaml(tmp_path, "raw.pgm", mode="raw"))
    assert_same(
        result, np.array([[1, 0, 0, 0, 0]], bool), np.array([[0, 0, 0, 1, 1]], bool)
    )
    negated = read_map(write_yaml(tmp_path, "raw.pgm", mode="raw", negate=1))
    # value = round(255 (1 - shade)): 255 -> 0 free, 0 -> 255 unknown
    assert_same(
        negated, np.array([[0, 0, 0, 0, 1]], bool), np.array([[1, 1, 1, 1, 0]], bool)
    )


def test_raw_mode_rounds_halves_up(tmp_path):
    # maxval 510: v = 1 gives 255 v / 510 = 0.5 -> 1 (blocked) and v = 201 gives
    # 100.5 -> 101 (unknown); round-half-even would give 0 (free) and 100.
    write(tmp_path / "half.pgm", pnm_bytes(np.array([[1, 201, 0]]), maxval=510))
    result = read_map(write_yaml(tmp_path, "half.pgm", mode="raw"))
    assert_same(result, np.array([[0, 0, 1]], bool), np.array([[0, 1, 0]], bool))


def test_yaml_refuses_keyword_frame(tmp_path):
    write(tmp_path / "strip.png", png_bytes(STRIP))
    path = write_yaml(tmp_path, "strip.png")
    with pytest.raises(ValueError, match="ROS map YAML, which gives its own"):
        read_map(path, resolution=0.1)
    with pytest.raises(ValueError, match="edit the YAML"):
        read_map(path, origin=(0, 0))


def test_yaml_found_by_content(tmp_path):
    write(tmp_path / "strip.png", png_bytes(STRIP))
    path = write(tmp_path / "map.cfg", "image: strip.png\nresolution: 0.5\n")
    assert read_map(path).resolution == 0.5


def test_tiny_yaw_is_accepted(tmp_path):
    write(tmp_path / "strip.png", png_bytes(STRIP))
    assert read_map(write_yaml(tmp_path, "strip.png", origin=[0, 0, 1e-12])).origin == (
        0,
        0,
    )


# --------------------------------------------------------------------------
# MovingAI


MOVINGAI = "type octile\nheight 3\nwidth 5\nmap\n.GS@O\nTW...\n@@@@.\n"


def test_movingai_tiny_map(tmp_path):
    path = write(tmp_path / "tiny.map", MOVINGAI)
    result = read_map(path)
    expected = np.array([[1, 1, 1, 0, 0], [0, 0, 1, 1, 1], [0, 0, 0, 0, 1]], dtype=bool)
    assert_same(result, expected, np.zeros_like(expected))
    assert result.resolution == 1.0 and result.origin == (0.0, 0.0)
    # row 0 of the file is the top of the image: the highest y
    x, y = pixel_to_world(0, 0, height=3, resolution=1.0, origin=(0, 0))
    assert (x, y) == (0.5, 2.5)
    scaled = read_map(path, resolution=2.0, origin=(10, 20))
    assert scaled.resolution == 2.0 and scaled.origin == (10.0, 20.0)


def test_movingai_windows_line_ends_and_trailing_blank_lines(tmp_path):
    path = write(tmp_path / "crlf.map", MOVINGAI.replace("\n", "\r\n") + "\r\n\r\n")
    assert read_map(path).free.sum() == 7


def test_movingai_found_by_content(tmp_path):
    path = write(tmp_path / "tiny.txt", MOVINGAI)
    assert read_map(path).free.shape == (3, 5)


# --------------------------------------------------------------------------
# Errors


# file in tests/bad_inputs -> fragment (a regular expression) of the MapError message
BAD_INPUTS = {
    "empty.png": r"empty\.png is empty \(0 bytes\)",
    "empty.yaml": r"empty\.yaml is empty",
    "truncated.png": r"truncated\.png is truncated or corrupt",
    "crc_error.png": r"crc_error\.png is truncated or corrupt",
    "truncated.pgm": r"truncated\.pgm is truncated or corrupt .*5 of 16 samples",
    "truncated.jpg": r"truncated\.jpg is truncated or corrupt",
    "bad_header.pgm": r"bad PGM/PPM header",
    "incomplete_header.pgm": r"incomplete PGM/PPM header",
    "no_raster.pgm": r"no_raster\.pgm is truncated or corrupt .*bad PGM/PPM header",
    "bad_maxval.pgm": r"bad PGM/PPM header: 2 x 1, maxval 70000",
    "above_maxval.pgm": r"2 samples above its maxval 100",
    "unsupported.webp": r"it looks like WebP, which is not supported",
    "not_an_image.png": r"not_an_image\.png is not a map file this tool reads",
    "unsupported.gif": r"it looks like GIF, which is not supported\); convert it to PNG",
    "cmyk.jpg": r"pixel mode CMYK is not supported",
    "huge_header.png": r"100000 x 100000 = 10000000000 pixels, more than max_pixels",
    "huge_header.pgm": r"100000 x 100000 = 10000000000 pixels, more than max_pixels",
    "all_black.pgm": r"no free pixel among 16 pixels .*check negate / thresholds",
    "all_unknown.pgm": r"no free pixel .*16 unknown.*pass unknown='free'",
    "all_black.yaml": r"all_black\.yaml \(image .*all_black\.pgm\): no free pixel",
    "malformed.yaml": r"malformed YAML at line 3",
    "not_mapping.yaml": r"must be a mapping .* holds a list",
    "comments_only.yaml": r"must be a mapping .* holds nothing",
    "no_image.yaml": r"has no image: key",
    "no_resolution.yaml": r"has no resolution: key",
    "missing_image.yaml": r"names 'nothere\.pgm', but .*nothere\.pgm does not exist",
    "empty_image_name.yaml": r"image: must be a file name",
    "image_is_yaml.yaml": r"its image .*no_image\.yaml is not a PNG",
    "zero_resolution.yaml": r"resolution must be a finite number > 0 .*got 0",
    "negative_resolution.yaml": r"resolution must be a finite number > 0 .*got -0\.05",
    "nan_resolution.yaml": r"resolution must be a finite number > 0 .*got nan",
    "string_resolution.yaml": r"resolution must be a number; got 'fine'",
    "thresholds_swapped.yaml": r"free_thresh \(0\.65\) must be < occupied_thresh \(0\.196\)",
    "thresholds_equal.yaml": r"free_thresh \(0\.5\) must be < occupied_thresh \(0\.5\)",
    "threshold_above_one.yaml": r"occupied_thresh must lie in \[0, 1\]; got 1\.5",
    "threshold_negative.yaml": r"free_thresh must lie in \[0, 1\]; got -0\.1",
    "bad_mode.yaml": r"unknown mode 'binary'; use one of trinary, scale or raw",
    "bad_origin.yaml": r"origin must be a list \[x, y, yaw\]",
    "infinite_origin.yaml": r"origin must be finite; got \[inf",
    "bad_negate.yaml": r"negate must be 0 or 1; got 2",
    "bad_char.map": r"line 6, column 3: unknown terrain character 'x'",
    "too_few_rows.map": r"line 7: the file ends after 2 map rows, but the header says height 3",
    "too_many_rows.map": r"line 8: more map rows than the header's height 3",
    "row_too_long.map": r"line 6: map row has 5 characters, but the header says width 4",
    "row_too_short.map": r"line 7: map row has 3 characters, but the header says width 4",
    "no_height.map": r"has no height line",
    "no_width.map": r"has no width line",
    "bad_height.map": r"line 2: height must be a positive integer; got 'three'",
    "zero_width.map": r"line 3: width must be a positive integer; got '0'",
    "no_map_line.map": r"no 'map' line ends the MovingAI header",
    "unexpected_header.map": r"line 2: unexpected header line 'size 4 1'",
    "duplicate_height.map": r"line 3: height is given twice",
    "all_blocked.map": r"no free pixel among 4 pixels .*mark the traversable cells",
    "huge.map": r"100000 x 100000 = 10000000000 pixels, more than max_pixels",
}
SUPPORT_FILES = {"README.md", "tiny.pgm"}


@pytest.mark.parametrize("name", sorted(BAD_INPUTS), ids=sorted(BAD_INPUTS))
def test_bad_input_corpus(name):
    path = BAD_INPUTS_DIR / name
    before = path.read_bytes()
    with pytest.raises(MapError, match=BAD_INPUTS[name]) as info:
        read_map(path)
    message = str(info.value)
    assert name in message, "every message names the file"
    assert "\n" not in message
    assert isinstance(info.value, GvgrasterError)
    assert path.read_bytes() == before


def test_bad_input_corpus_is_complete():
    files = {p.name for p in BAD_INPUTS_DIR.iterdir()}
    assert files - SUPPORT_FILES == set(
        BAD_INPUTS
    ), "every file has a row, every row a file"
    assert sum(p.stat().st_size for p in BAD_INPUTS_DIR.iterdir()) < 20_000


def test_support_image_is_valid():
    assert read_map(BAD_INPUTS_DIR / "tiny.pgm").free.shape == (2, 3)


def test_missing_file(tmp_path):
    with pytest.raises(MapError, match=r"nothere\.png: no such file; check the path"):
        read_map(tmp_path / "nothere.png")


def test_directory(tmp_path):
    with pytest.raises(MapError, match="is a directory, not a map file"):
        read_map(tmp_path)


def test_yaml_names_missing_image_suggests_close_name(tmp_path):
    write(tmp_path / "empty_room.pgm", pnm_bytes(STRIP))
    path = write_yaml(tmp_path, "empty.pgm")
    with pytest.raises(MapError, match=r"did you mean 'empty_room\.pgm'\?"):
        read_map(path)


def test_yaml_naming_a_missing_image_reads_its_own_name_with_a_warning(tmp_path):
    # nav2's empty_room.yaml names empty.pgm; empty_room.pgm lies next to it
    write(tmp_path / "empty_room.pgm", pnm_bytes(STRIP))
    wrong = write_yaml(tmp_path, "empty.pgm", name="empty_room.yaml")
    with pytest.warns(GvgrasterWarning, match=r"names 'empty\.pgm', which does not exist; reading empty_room\.pgm"):
        got = read_map(wrong)
    right = read_map(write_yaml(tmp_path, "empty_room.pgm", name="right.yaml"))
    assert np.array_equal(got.free, right.free) and got.resolution == right.resolution


def test_yaml_names_image_in_missing_folder(tmp_path):
    with pytest.raises(
        MapError, match=r"names 'map\.pgm', but .*sub.map\.pgm does not exist;"
    ):
        read_map(write_yaml(tmp_path, "sub/map.pgm"))


def test_path_through_a_file(tmp_path):
    path = write(tmp_path / "strip.png", png_bytes(STRIP))
    with pytest.raises(MapError, match=r"cannot be read \(Not a directory\)"):
        read_map(path / "map.png")


def test_unsupported_pixel_data_guards():
    # defensive branches that no supported file format reaches today
    from gvgraster.io import image

    wide = Image.fromarray(np.array([[70000]], dtype=np.int32))
    with pytest.raises(MapError, match="32-bit integer pixels are not supported"):
        image._pillow_pixels(Path("wide.tif"), wide, b"")
    odd_key = Image.new("RGB", (1, 1))
    odd_key.info["transparency"] = 7  # an RGB image with a grey key: ignored
    pixels = image._pillow_pixels(Path("odd.png"), odd_key, b"")
    assert pixels.alpha is None and pixels.maxval == 255


def test_sixteen_bit_colour_png_that_opencv_cannot_decode(tmp_path, monkeypatch):
    monkeypatch.setattr(cv2, "imdecode", lambda data, flags: None)
    path = write(
        tmp_path / "rgb16.png", png_bytes(np.stack([GREY16] * 3, -1), bit_depth=16)
    )
    with pytest.raises(
        MapError, match=r"rgb16\.png is truncated or corrupt .*16-bit colour"
    ):
        read_map(path)


def test_yaml_names_corrupt_image(tmp_path):
    write(tmp_path / "broken.png", png_bytes(STRIP)[:40])
    with pytest.raises(MapError, match=r"broken\.png is truncated or corrupt"):
        read_map(write_yaml(tmp_path, "broken.png"))


def test_yaml_names_directory(tmp_path):
    (tmp_path / "images").mkdir()
    with pytest.raises(MapError, match=r"its image .*images is a directory"):
        read_map(write_yaml(tmp_path, "images"))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"unknown": "maybe"}, r"unknown must be 'blocked' or 'free'; got 'maybe'"),
        ({"unknown": None}, r"unknown must be 'blocked' or 'free'"),
        ({"max_pixels": 0}, r"max_pixels must be a positive integer"),
        ({"max_pixels": 1.5}, r"max_pixels must be a positive integer"),
        ({"resolution": 0}, r"resolution must be finite and > 0"),
        ({"resolution": float("inf")}, r"resolution must be finite and > 0"),
        ({"resolution": "1"}, r"resolution must be a number"),
        ({"origin": (1,)}, r"origin must be a pair \(x0, y0\)"),
        ({"origin": (0, float("nan"))}, r"origin must be finite"),
    ],
    ids=lambda v: str(v) if isinstance(v, dict) else "",
)
def test_bad_arguments(tmp_path, kwargs, match):
    path = write(tmp_path / "strip.png", png_bytes(STRIP))
    with pytest.raises(ValueError, match=match):
        read_map(path, **kwargs)


def test_max_pixels_boundary(tmp_path):
    path = write(tmp_path / "strip.png", png_bytes(STRIP))
    assert read_map(path, max_pixels=7).free.size == 7
    with pytest.raises(MapError, match=r"7 x 1 = 7 pixels, more than max_pixels=6"):
        read_map(path, max_pixels=6)
    pgm = write(tmp_path / "strip.pgm", pnm_bytes(STRIP))
    with pytest.raises(MapError, match="more than max_pixels=6"):
        read_map(pgm, max_pixels=6)
    movingai = write(tmp_path / "tiny.map", MOVINGAI)
    with pytest.raises(MapError, match=r"5 x 3 = 15 pixels, more than max_pixels=14"):
        read_map(movingai, max_pixels=14)


def test_pillow_bomb_limit_does_not_apply(tmp_path, monkeypatch):
    # max_pixels is the only limit: neither Pillow's DecompressionBombWarning
    # (an error here: warnings are errors) nor its DecompressionBombError leaks.
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 2)
    for name, data in (
        ("strip.png", png_bytes(STRIP)),
        ("strip.pgm", pnm_bytes(STRIP)),
    ):
        assert_same(read_map(write(tmp_path / name, data)), STRIP_FREE, STRIP_UNKNOWN)
    path = tmp_path / "strip.jpg"
    Image.fromarray(np.full((8, 8), 255, np.uint8)).save(path)
    assert read_map(path).free.all()


def test_oversized_header_refused_before_decoding(tmp_path):
    # A PNG whose header claims 12000 x 8000 = 96 M pixels (above Pillow's
    # warning limit) and holds no pixel data: with a small max_pixels the
    # message is ours and nothing is decoded.
    ihdr = struct.pack(">IIBBBBB", 12000, 8000, 8, 0, 0, 0, 0)
    data = b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IEND", b"")
    path = write(tmp_path / "claims_96M.png", data)
    with pytest.raises(MapError, match="96000000 pixels, more than max_pixels=1000000"):
        read_map(path, max_pixels=1_000_000)


# --------------------------------------------------------------------------
# Frame


def test_frame_hand_computed():
    x, y = pixel_to_world(9, 0, height=10, resolution=0.05, origin=(-1, -2))
    assert x == pytest.approx(-0.975, abs=1e-12)
    assert y == pytest.approx(-1.975, abs=1e-12)
    rows, cols = world_to_pixel(
        -0.975, -1.975, height=10, resolution=0.05, origin=(-1, -2)
    )
    assert rows == pytest.approx(9.0, abs=1e-9) and cols == pytest.approx(0.0, abs=1e-9)
    # the image's corners
    x, y = pixel_to_world(-0.5, -0.5, height=10, resolution=0.05, origin=(-1, -2))
    assert (x, y) == pytest.approx((-1.0, -1.5))
    x, y = pixel_to_world(9.5, 9.5, height=10, resolution=0.05, origin=(-1, -2))
    assert (x, y) == pytest.approx((-0.5, -2.0))


def test_frame_scalars_and_arrays():
    x, y = pixel_to_world(0, 0, height=4, resolution=1, origin=(0, 0))
    assert np.ndim(x) == 0 and isinstance(x, np.floating) and (x, y) == (0.5, 3.5)
    rows = np.array([[0, 1], [2, 3]])
    x, y = pixel_to_world(rows, 0, height=4, resolution=2.0, origin=(1, 1))
    assert x.shape == y.shape == (2, 2) and x.dtype == np.float64
    np.testing.assert_array_equal(y, [[8.0, 6.0], [4.0, 2.0]])
    np.testing.assert_array_equal(x, np.full((2, 2), 2.0))
    before = rows.copy()
    world_to_pixel(rows, rows, height=4, resolution=2.0, origin=(1, 1))
    np.testing.assert_array_equal(rows, before)


def test_frame_containing_pixel():
    rows, cols = world_to_pixel(
        [0.01, 0.99], [0.99, 0.01], height=2, resolution=0.5, origin=(0, 0)
    )
    np.testing.assert_array_equal(np.floor(rows + 0.5), [0, 1])  # y 0.99 is in row 0
    np.testing.assert_array_equal(np.floor(cols + 0.5), [0, 1])


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"height": 0}, ValueError, "height must be >= 1"),
        ({"height": 2.5}, TypeError, "height must be an integer"),
        ({"resolution": -1}, ValueError, "resolution must be finite and > 0"),
        ({"origin": (0, 0, 0)}, ValueError, "origin must be a pair"),
    ],
    ids=["height-0", "height-float", "resolution", "origin"],
)
def test_frame_bad_arguments(kwargs, error, match):
    frame = {"height": 10, "resolution": 0.05, "origin": (0, 0)} | kwargs
    with pytest.raises(error, match=match):
        pixel_to_world(0, 0, **frame)
    with pytest.raises(error, match=match):
        world_to_pixel(0, 0, **frame)


def test_frame_refuses_non_numbers():
    with pytest.raises(TypeError, match="rows must be numbers"):
        pixel_to_world(["a"], [0], height=2, resolution=1, origin=(0, 0))
    with pytest.raises(TypeError, match="y must be numbers"):
        world_to_pixel([0], ["b"], height=2, resolution=1, origin=(0, 0))


finite = st.floats(-1e4, 1e4, allow_nan=False)


@given(
    rows=hnp.arrays(np.float64, st.integers(1, 20), elements=st.floats(-50, 1050)),
    height=st.integers(1, 1000),
    resolution=st.floats(1e-3, 10),
    origin=st.tuples(finite, finite),
)
def test_frame_round_trip(rows, height, resolution, origin):
    cols = rows[::-1].copy()
    x, y = pixel_to_world(
        rows, cols, height=height, resolution=resolution, origin=origin
    )
    r, c = world_to_pixel(x, y, height=height, resolution=resolution, origin=origin)
    scale = 1e-9 * (1 + max(abs(origin[0]), abs(origin[1])) / resolution + height)
    np.testing.assert_allclose(r, rows, atol=scale)
    np.testing.assert_allclose(c, cols, atol=scale)


# --------------------------------------------------------------------------
# The OccupancyMap record


def test_arrays_are_read_only(tmp_path):
    result = read_map(write(tmp_path / "strip.png", png_bytes(STRIP)))
    for array in (result.free, result.unknown):
        assert array.dtype == bool and not array.flags.writeable
        with pytest.raises(ValueError):
            array[0, 0] = True


def test_occupancy_map_from_arrays():
    free = np.ones((2, 3), bool)
    m = OccupancyMap(free=free, resolution=1, origin=[0, 1], source="<array>")
    assert m.unknown.shape == (2, 3) and not m.unknown.any()
    assert (
        m.resolution == 1.0
        and isinstance(m.resolution, float)
        and m.origin == (0.0, 1.0)
    )
    assert free.flags.writeable, "the caller's array is left as it was"
    with pytest.raises(TypeError, match="free must be a 2-D numpy array of bool"):
        OccupancyMap(free=free.astype(np.uint8), resolution=1, origin=(0, 0), source="")
    with pytest.raises(TypeError, match="got list"):
        OccupancyMap(free=[[True]], resolution=1, origin=(0, 0), source="")
    with pytest.raises(TypeError, match="unknown must be a numpy array of bool"):
        OccupancyMap(free=free, resolution=1, origin=(0, 0), source="", unknown=free[0])
    with pytest.raises(ValueError, match="resolution must be finite and > 0"):
        OccupancyMap(free=free, resolution=0, origin=(0, 0), source="")


# --------------------------------------------------------------------------
# Property: the module agrees with the reference on random images


@st.composite
def random_map(draw):
    channels = draw(st.sampled_from([1, 2, 3, 4]))
    bit_depth = draw(st.sampled_from([8, 16]))
    shape = (draw(st.integers(1, 5)), draw(st.integers(1, 5)))
    if channels > 1:
        shape += (channels,)
    maxval = 255 if bit_depth == 8 else 65535
    dtype = np.uint8 if bit_depth == 8 else np.uint16
    array = draw(hnp.arrays(dtype, shape, elements=st.integers(0, maxval)))
    a, b = sorted(draw(st.lists(st.floats(0, 1), min_size=2, max_size=2, unique=True)))
    options = {
        "mode": draw(st.sampled_from(["trinary", "scale", "raw"])),
        "negate": draw(st.booleans()),
        "free_thresh": a,
        "occupied_thresh": b,
    }
    return array, bit_depth, options, draw(st.sampled_from(["blocked", "free"]))


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_map())
def test_random_images_match_reference(case):
    array, bit_depth, options, unknown = case
    maxval = 255 if bit_depth == 8 else 65535
    if array.ndim == 2:
        colour, alpha = array, None
    elif array.shape[2] == 2:
        colour, alpha = array[..., 0], array[..., 1]
    else:
        colour = array[..., :3]
        alpha = array[..., 3] if array.shape[2] == 4 else None
    free, unknown_mask = reference(colour, alpha, maxval=maxval, **options)
    if unknown == "free":
        free = free | unknown_mask
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        write(folder / "random.png", png_bytes(array, bit_depth=bit_depth))
        path = write_yaml(
            folder, "random.png", negate=int(options.pop("negate")), **options
        )
        if not free.any():
            with pytest.raises(MapError, match="no free pixel"):
                read_map(path, unknown=unknown)
            return
        result = read_map(path, unknown=unknown)
    assert_same(result, free, unknown_mask)


# --------------------------------------------------------------------------
# Real public maps, compared pixel for pixel with the reference


def _public(pattern):
    if not PUBLIC_MAPS.is_dir():
        return [
            pytest.param(
                None, marks=pytest.mark.skip(reason=f"{PUBLIC_MAPS} is absent")
            )
        ]
    files = sorted(PUBLIC_MAPS.glob(pattern))
    return [pytest.param(p, id=str(p.relative_to(PUBLIC_MAPS))) for p in files]


PUBLIC_IMAGES = _public("**/*.p[gn][mg]")
PUBLIC_YAMLS = _public("**/*.yaml")
PUBLIC_MOVINGAI = _public("**/*.map")
needs_public = pytest.mark.skipif(
    not PUBLIC_MAPS.is_dir(), reason=f"{PUBLIC_MAPS} is absent"
)


@pytest.mark.parametrize("path", PUBLIC_IMAGES)
def test_public_image_matches_reference(path):
    colour, alpha, maxval = decode_with_opencv(path)
    free, unknown = reference(colour, alpha, maxval=maxval)
    result = read_map(path)
    assert_same(result, free, unknown)
    assert result.resolution == 1.0 and result.origin == (0.0, 0.0)


@pytest.mark.parametrize("path", PUBLIC_YAMLS)
def test_public_yaml_matches_reference(path):
    doc = yaml.safe_load(path.read_text())
    image = path.parent / doc["image"]
    if not image.exists():
        # the trap of empty_room.yaml, which names empty.pgm: its own name is read
        image = path.with_suffix(".pgm")
        with pytest.warns(GvgrasterWarning, match=rf"names '{doc['image']}', which does not exist"):
            result = read_map(path)
    else:
        result = read_map(path)
    colour, alpha, maxval = decode_with_opencv(image)
    free, unknown = reference(
        colour,
        alpha,
        maxval=maxval,
        mode=doc.get("mode", "trinary"),
        negate=bool(doc["negate"]),
        occupied_thresh=doc["occupied_thresh"],
        free_thresh=doc["free_thresh"],
    )
    assert_same(result, free, unknown)
    assert result.resolution == doc["resolution"]
    assert result.origin == (doc["origin"][0], doc["origin"][1])


@pytest.mark.parametrize("path", PUBLIC_MOVINGAI)
def test_public_movingai_matches_reference(path):
    lines = path.read_text().splitlines()
    height = int(lines[1].split()[1])
    width = int(lines[2].split()[1])
    grid = np.array([list(row) for row in lines[4 : 4 + height]])
    assert grid.shape == (height, width)
    assert set(np.unique(grid)) <= set(".GS@OTW")
    result = read_map(path)
    assert_same(result, np.isin(grid, list(".GS")), np.zeros(grid.shape, bool))


@needs_public
def test_public_traps():
    nav2 = PUBLIC_MAPS / "ros-navigation-navigation2"
    # negate: 1 makes white occupied: no pixel is free both ways
    negated = read_map(nav2 / "100by100_20.yaml")
    plain = read_map(nav2 / "100by100_20.pgm")
    assert not (negated.free & plain.free).any()
    assert negated.free.mean() == pytest.approx(0.794, abs=0.001)
    # empty_room.yaml names empty.pgm; empty_room.pgm is read, with a warning
    with pytest.warns(GvgrasterWarning, match=r"'empty\.pgm', which does not exist; reading empty_room\.pgm"):
        room = read_map(nav2 / "empty_room.yaml")
    assert room.free.mean() == pytest.approx(0.99, abs=0.005) and room.resolution == 0.1
    # willow has no YAML (0.05 m per launch file) and grey 206 for unknown,
    # which map_server's default thresholds read as free
    willow = PUBLIC_MAPS / "ros-planning-navigation_tutorials" / "willow-full-0.05.pgm"
    grey = cv2.imread(str(willow), cv2.IMREAD_UNCHANGED)
    m = read_map(willow, resolution=0.05)
    assert (grey == 206).any() and m.free[grey == 206].all()
    assert m.resolution == 0.05
    # the 1-bit and RGB Stage bitmaps
    for name, mode in (("autolab.png", "1"), ("mbicp.png", "RGB")):
        with Image.open(PUBLIC_MAPS / "rtv-Stage" / name) as im:
            assert im.mode == mode
    assert read_map(PUBLIC_MAPS / "rtv-Stage" / "mbicp.png").unknown.any()


def _snapshot(folder: Path):
    return {
        p: (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns)
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@needs_public
def test_public_maps_not_modified():
    before = _snapshot(PUBLIC_MAPS)
    for path in before:
        if path.suffix in (".md",):
            continue
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", GvgrasterWarning)
                read_map(path, unknown="free")
        except MapError:
            pass
    assert _snapshot(PUBLIC_MAPS) == before


def test_inputs_not_modified(tmp_path):
    files = [
        write(tmp_path / "strip.png", png_bytes(STRIP)),
        write(tmp_path / "strip.pgm", pnm_bytes(STRIP)),
        write(tmp_path / "tiny.map", MOVINGAI),
    ]
    files.append(write_yaml(tmp_path, "strip.png", negate=1))
    before = _snapshot(tmp_path)
    for path in files:
        read_map(path)
    assert _snapshot(tmp_path) == before


def test_no_stray_output(tmp_path, capfd):
    # the library neither prints nor lets OpenCV or libpng talk on a good file
    read_map(
        write(
            tmp_path / "rgb16.png", png_bytes(np.stack([GREY16] * 3, -1), bit_depth=16)
        )
    )
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_image_bytes_helper_roundtrip():
    # the hand-written PNG writer agrees with Pillow on an 8-bit RGB image
    rgb = np.arange(24, dtype=np.uint8).reshape(2, 4, 3)
    with Image.open(io.BytesIO(png_bytes(rgb))) as im:
        np.testing.assert_array_equal(np.asarray(im), rgb)
