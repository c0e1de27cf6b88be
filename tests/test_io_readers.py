"""The per-format readers of gvgraster.io, called directly (tests/test_occupancy.py
and tests/test_density.py reach most of them through read_map and the CLI's
settings): MovingAI .map, ROS map YAML, map_server's classification of
decoded pixels, the start file and the density image. Every expected state
is worked out here by hand from map_server's rules: occ = 1 - v / M (v / M
with negate), occupied above occupied_thresh, free below free_thresh."""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image

from gvgraster.exceptions import DensityError, MapError
from gvgraster.io.density_image import density_from_image
from gvgraster.io.image import FREE, OCCUPIED, PARTIAL, UNKNOWN, classify, decode_image, read_head
from gvgraster.io.movingai import read_movingai
from gvgraster.io.ros import read_ros_map
from gvgraster.io.start import read_start

F, O, U, P = FREE, OCCUPIED, UNKNOWN, PARTIAL
MAX = 10 ** 6


def pgm(path, values, maxval=255):
    """A binary PGM (P5) written byte by byte."""
    values = np.asarray(values)
    height, width = values.shape
    raster = values.astype(">u2" if maxval > 255 else np.uint8).tobytes()
    path.write_bytes(f"P5\n{width} {height}\n{maxval}\n".encode() + raster)
    return path


def decoded(path):
    return decode_image(path, read_head(path), max_pixels=MAX)


# --------------------------------------------------------------------------
# MovingAI


def write_map(tmp_path, text, name="m.map"):
    path = tmp_path / name
    path.write_bytes(text.encode())
    return path


def test_movingai_states_by_character(tmp_path):
    path = write_map(tmp_path, "type octile\nheight 2\nwidth 7\nmap\n.GS@OTW\n@.@.@..\n")
    state = read_movingai(path, max_pixels=MAX)
    assert state.dtype == np.uint8
    np.testing.assert_array_equal(state, [[F, F, F, O, O, O, O], [O, F, O, F, O, F, F]])


def test_movingai_header_order_optional_type_and_blank_lines(tmp_path):
    path = write_map(tmp_path, "\nwidth 3\n\nHEIGHT 1\nmap\r\n.@.\r\n\n\n")
    np.testing.assert_array_equal(read_movingai(path, max_pixels=MAX), [[F, O, F]])


@pytest.mark.parametrize("text, match", [
    ("type octile\nsize 4 1\nheight 1\nwidth 1\nmap\n.\n", r"line 2: unexpected header line 'size 4 1'"),
    ("height 1\nwidth 1\nheight 1\nmap\n.\n", r"line 3: height is given twice"),
    ("height 1\nwidth 1\n.\n", r"unexpected header line '\.'"),
    ("height 1\nwidth 1\n", r"no 'map' line ends the MovingAI header"),
    ("width 1\nmap\n.\n", r"has no height line; add 'height <n>'"),
    ("height 1\nmap\n.\n", r"has no width line"),
    ("height two\nwidth 1\nmap\n.\n", r"line 1: height must be a positive integer; got 'two'"),
    ("height 1\nwidth -3\nmap\n.\n", r"line 2: width must be a positive integer; got '-3'"),
    ("height 3\nwidth 2\nmap\n..\n..\n", r"line 6: the file ends after 2 map rows, but the header says height 3"),
    ("height 1\nwidth 2\nmap\n..\n..\n", r"line 5: more map rows than the header's height 1"),
    ("height 2\nwidth 2\nmap\n..\n...\n", r"line 5: map row has 3 characters, but the header says width 2"),
    ("height 2\nwidth 3\nmap\n...\n.x?\n", r"line 5, column 2: unknown terrain character 'x' \(2 unknown in all\)"),
], ids=["unexpected", "twice", "no-map-line-row", "no-map-line", "no-height", "no-width", "bad-height",
        "negative-width", "few-rows", "many-rows", "long-row", "bad-char"])
def test_movingai_errors_name_the_problem(tmp_path, text, match):
    path = write_map(tmp_path, text)
    with pytest.raises(MapError, match=match) as info:
        read_movingai(path, max_pixels=MAX)
    assert str(path) in str(info.value)


def test_movingai_too_many_pixels_is_refused_before_the_rows(tmp_path):
    path = write_map(tmp_path, "height 4\nwidth 5\nmap\n")  # no rows at all: the size is refused first
    with pytest.raises(MapError, match=r"5 x 4 = 20 pixels, more than max_pixels=19"):
        read_movingai(path, max_pixels=19)


# --------------------------------------------------------------------------
# classify


# v: occ = 1 - v / 255 against the defaults 0.65 and 0.196
GREYS = [0, 89, 90, 128, 205, 206, 254, 255]
# occ:   1, .651, .647, .498, .19608, .19216, .0039, 0
TRINARY = [O, O, U, U, U, F, F, F]
SCALE = [O, O, P, P, P, F, F, F]  # between the thresholds: partial occupancy
NEGATED = [F, U, U, U, O, O, O, O]  # occ = v / 255: 89 -> .349, 128 -> .502, 205 -> .804


def defaults(**kw):
    return {"mode": "trinary", "negate": False, "occupied_thresh": 0.65, "free_thresh": 0.196} | kw


@pytest.mark.parametrize("options, expected", [
    (defaults(), TRINARY),
    (defaults(mode="scale"), SCALE),
    (defaults(negate=True), NEGATED),
    (defaults(occupied_thresh=0.5, free_thresh=0.4), [O, O, O, U, F, F, F, F]),  # 128: .498 in [.4, .5]
], ids=["trinary", "scale", "negate", "thresholds"])
def test_classify_grey_values_by_hand(tmp_path, options, expected):
    pixels = decoded(pgm(tmp_path / "g.pgm", [GREYS]))
    state = classify(pixels, **options)
    assert state.dtype == np.uint8
    np.testing.assert_array_equal(state, [expected])


def test_classify_raw_mode():
    """raw: value = round(255 shade), 0 free, 1..100 occupied, above 100 unknown;
    negate first (value = round(255 (1 - shade))). classify reads only the
    decoded pixels' colour, alpha and maxval."""
    pixels = SimpleNamespace(colour=np.array([[0, 1, 100, 101, 160, 255]], np.uint8), alpha=None, maxval=255)
    np.testing.assert_array_equal(classify(pixels, **defaults(mode="raw")), [[F, O, O, U, U, U]])
    # negated values 255, 254, 155, 154, 95, 0
    np.testing.assert_array_equal(classify(pixels, **defaults(mode="raw", negate=True)), [[U, U, U, U, O, F]])


def test_classify_maxval_1000_and_16_bit(tmp_path):
    # maxval 1000: occ = 1 - v / 1000; 805 -> .195 free, 803 -> .197 and 351 -> .649 unknown, 349 -> .651
    pixels = decoded(pgm(tmp_path / "k.pgm", [[1000, 805, 803, 351, 349, 0]], maxval=1000))
    np.testing.assert_array_equal(classify(pixels, **defaults()), [[F, F, U, U, O, O]])
    # 16 bit: 32768 -> occ .49999 unknown; 52690 -> .196002 (.804 * 65535 = 52690.14): not free
    pixels = decoded(pgm(tmp_path / "w.pgm", [[65535, 52691, 52690, 32768, 0]], maxval=65535))
    np.testing.assert_array_equal(classify(pixels, **defaults()), [[F, F, U, U, O]])


def test_classify_alpha_trinary_and_scale(tmp_path):
    """Trinary averages alpha in: shade = (r + g + b + a) / (4 * 255); scale
    does not, but a pixel that is not opaque is unknown."""
    rgba = np.array([[[255, 255, 255, 255], [255, 255, 255, 0], [0, 0, 0, 255], [255, 255, 255, 254]]], np.uint8)
    path = tmp_path / "a.png"
    Image.fromarray(rgba, "RGBA").save(path)
    pixels = decoded(path)
    # shades 1, .75 (occ .25: unknown), .25 (occ .75: occupied), 1019 / 1020 (free)
    np.testing.assert_array_equal(classify(pixels, **defaults()), [[F, U, O, F]])
    np.testing.assert_array_equal(classify(pixels, **defaults(mode="scale")), [[F, U, O, U]])


# --------------------------------------------------------------------------
# ROS map YAML


def ros_map(tmp_path, values=(GREYS,), **keys):
    pgm(tmp_path / "m.pgm", values)
    text = {"image": "m.pgm", "resolution": 0.05} | keys
    path = tmp_path / "m.yaml"
    path.write_text("".join(f"{k}: {v}\n" for k, v in text.items()))
    return path


def test_ros_map_defaults(tmp_path):
    path = ros_map(tmp_path)
    state, meta, where = read_ros_map(path, max_pixels=MAX)
    np.testing.assert_array_equal(state, [TRINARY])
    assert meta == {"image": "m.pgm", "resolution": 0.05, "origin": (0.0, 0.0, 0.0), "negate": False,
                    "occupied_thresh": 0.65, "free_thresh": 0.196, "mode": "trinary"}
    assert str(path) in where and "m.pgm" in where


def test_ros_map_keys(tmp_path):
    path = ros_map(tmp_path, origin="[-10.5, 3, 0.25]", negate=1, mode="scale",
                   occupied_thresh=0.9, free_thresh=0.5, resolution=2)
    state, meta, _ = read_ros_map(path, max_pixels=MAX)
    assert meta["resolution"] == 2.0 and isinstance(meta["resolution"], float)
    assert meta["origin"] == (-10.5, 3.0, 0.25)
    assert meta["negate"] is True and meta["mode"] == "scale"
    assert (meta["occupied_thresh"], meta["free_thresh"]) == (0.9, 0.5)
    # occ = v / 255 (negate): below .5 free (v <= 127), above .9 occupied (v >= 230), else partial
    np.testing.assert_array_equal(state, [[F, F, F, P, P, P, O, O]])


def test_ros_map_negate_false_and_two_element_origin(tmp_path):
    path = ros_map(tmp_path, origin="[1, 2]", negate="false")
    state, meta, _ = read_ros_map(path, max_pixels=MAX)
    assert meta["origin"] == (1.0, 2.0, 0.0) and meta["negate"] is False
    np.testing.assert_array_equal(state, [TRINARY])


def test_ros_map_image_relative_to_the_yaml(tmp_path, monkeypatch):
    (tmp_path / "maps").mkdir()
    path = ros_map(tmp_path / "maps", values=[[255, 0]])
    monkeypatch.chdir(tmp_path)  # a relative image is taken from the YAML's folder, not the working one
    state, _, _ = read_ros_map(Path("maps/m.yaml"), max_pixels=MAX)
    np.testing.assert_array_equal(state, [[F, O]])
    assert path.exists()


@pytest.mark.parametrize("keys, match", [
    ({"resolution": 0}, r"resolution must be a finite number > 0"),
    ({"resolution": "'fine'"}, r"resolution must be a number; got 'fine'"),
    ({"mode": "binary"}, r"unknown mode 'binary'"),
    ({"negate": 2}, r"negate must be 0 or 1; got 2"),
    ({"origin": "[1, 2, 3, 4]"}, r"origin must be a list \[x, y, yaw\]"),
    ({"occupied_thresh": 0.1}, r"free_thresh \(0\.196\) must be < occupied_thresh \(0\.1\)"),
    ({"free_thresh": 1.5}, r"free_thresh must lie in \[0, 1\]; got 1\.5"),
    ({"image": "other.pgm"}, r"names 'other\.pgm', but .* does not exist"),
], ids=["resolution", "resolution-text", "mode", "negate", "origin", "thresholds", "threshold-range", "image"])
def test_ros_map_errors_name_the_key(tmp_path, keys, match):
    path = ros_map(tmp_path, **keys)
    if "image" in keys:  # else the image of the YAML's own name would be read, with a warning
        (tmp_path / "m.pgm").rename(tmp_path / "elsewhere.pgm")
    with pytest.raises(MapError, match=match):
        read_ros_map(path, max_pixels=MAX)


def test_ros_map_image_too_large(tmp_path):
    path = ros_map(tmp_path)  # 8 x 1
    with pytest.raises(MapError, match=r"8 x 1 = 8 pixels, more than max_pixels=7"):
        read_ros_map(path, max_pixels=7)


# --------------------------------------------------------------------------
# start file


def test_start_rows_header_and_comments(tmp_path):
    path = tmp_path / "s.csv"
    path.write_text("x,y\n# the first robot\n1,2\n  # indented comment\n\n3.5, -4e1\n")
    xy = read_start(path)
    assert xy.dtype == np.float64
    np.testing.assert_array_equal(xy, [[1.0, 2.0], [3.5, -40.0]])


def test_start_without_header_and_extra_columns(tmp_path):
    path = tmp_path / "s.csv"
    path.write_text("0.5,0.25,robot-a\n-1,7\n")
    np.testing.assert_array_equal(read_start(str(path)), [[0.5, 0.25], [-1.0, 7.0]])


@pytest.mark.parametrize("text, match", [
    ("x,y\n1,2\n3\n", "every row must be two numbers x,y"),
    ("1,2\nthree,4\n", "every row must be two numbers x,y"),
    ("x,y\n", "needs at least one row of finite x,y"),
    ("# nothing\n", "needs at least one row of finite x,y"),
    ("1,2\nnan,3\n", "needs at least one row of finite x,y"),
    ("1,inf\n", "needs at least one row of finite x,y"),
], ids=["short-row", "text", "header-only", "comments-only", "nan", "inf"])
def test_start_errors_name_the_setting(tmp_path, text, match):
    path = tmp_path / "s.csv"
    path.write_text(text)
    with pytest.raises(MapError, match=match) as info:
        read_start(path)
    assert f"start={path}" in str(info.value)


def test_start_missing_file(tmp_path):
    with pytest.raises(MapError, match="cannot read start=") as info:
        read_start(tmp_path / "none.csv")
    assert "none.csv" in str(info.value)


# --------------------------------------------------------------------------
# density image


def test_density_from_an_8_bit_pgm(tmp_path):
    values = np.array([[0, 1, 127], [128, 254, 255]])
    phi = density_from_image(pgm(tmp_path / "d.pgm", values), (2, 3))
    assert phi.dtype == np.float64 and phi.shape == (2, 3)
    np.testing.assert_array_equal(phi, [[0.0, 1 / 255, 127 / 255], [128 / 255, 254 / 255, 1.0]])


def test_density_from_a_pgm_of_another_maxval(tmp_path):
    """Pillow reads a 16-bit PGM of any maxval on the 0..65535 scale: full scale is 1."""
    phi = density_from_image(pgm(tmp_path / "d.pgm", [[0, 250, 1000]], maxval=1000), (1, 3))
    np.testing.assert_allclose(phi, [[0.0, 0.25, 1.0]], atol=1e-4)


def test_density_image_is_not_flipped(tmp_path):
    """Row 0 of the image is row 0 of the map (the top)."""
    phi = density_from_image(pgm(tmp_path / "d.pgm", [[255, 255], [0, 0], [0, 51]]), (3, 2))
    np.testing.assert_array_equal(phi, [[1.0, 1.0], [0.0, 0.0], [0.0, 0.2]])


@pytest.mark.parametrize("shape", [(0, 3), (3,), (2, -1)], ids=["zero", "one-axis", "negative"])
def test_density_image_bad_shape_argument(tmp_path, shape):
    path = pgm(tmp_path / "d.pgm", [[0, 1, 2]])
    with pytest.raises(ValueError, match=r"shape must be \(H, W\) with positive sizes"):
        density_from_image(path, shape)


def test_density_image_wrong_size_is_a_density_error(tmp_path):
    path = pgm(tmp_path / "d.pgm", [[0, 1, 2]])
    with pytest.raises(DensityError, match=r"is 3 x 1 pixels \(W x H\) but the map is 1 x 3"):
        density_from_image(path, (3, 1))


def test_written_pngs_read_back_by_pillow(tmp_path):
    """write_png's label and mask images (rows filtered by the row above,
    deflate told to look for runs) hold their pixels, read by another decoder."""
    from gvgraster.io.output import write_png

    rng = np.random.default_rng(4)
    labels = np.repeat(rng.integers(0, 65536, (40, 1)), 300, axis=1).astype(np.uint16)
    labels[:, ::7] = rng.integers(0, 65536, (40, 43))
    mask = np.where(rng.random((50, 33)) < 0.3, 255, 0).astype(np.uint8)
    for name, image in (("labels.png", labels), ("mask.png", mask)):
        write_png(tmp_path / name, image)
        with Image.open(tmp_path / name) as png:
            np.testing.assert_array_equal(np.array(png).astype(image.dtype), image)
