"""A ROS map YAML's origin yaw: the map is turned about its origin, and every
world coordinate in and out is in that true map frame."""

import json
import math

import numpy as np
import pytest

from gvgraster import read_map
from gvgraster.cli import main
from gvgraster.frame import Frame
from references import MAPS, first_and_last

YAW = math.radians(30)
ORIGIN = (-3.5, 12.25)


def turn(xy, yaw=YAW, origin=ORIGIN):
    """Points turned by ``yaw`` about ``origin``, written out by hand."""
    xy = np.asarray(xy, float) - origin
    c, s = math.cos(yaw), math.sin(yaw)
    return np.c_[c * xy[:, 0] - s * xy[:, 1], s * xy[:, 0] + c * xy[:, 1]] + origin


def yaml_of(tmp_path, name, yaw):
    path = tmp_path / f"{name}-{yaw:g}.yaml"
    path.write_text(f"image: {MAPS / name}.png\nresolution: 0.1\norigin: [{ORIGIN[0]}, {ORIGIN[1]}, {yaw!r}]\n"
                    "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    return path


def test_the_frame_turns_pixel_centres_about_the_origin():
    flat, turned = Frame((6, 9), 0.5, ORIGIN), Frame((6, 9), 0.5, ORIGIN, YAW)
    rows, cols = np.divmod(np.arange(54), 9)
    np.testing.assert_allclose(turned.centres(rows, cols), turn(flat.centres(rows, cols)), atol=1e-12)
    back_r, back_c, inside = turned.pixel_of(turned.centres(rows, cols))
    assert inside.all() and (back_r == rows).all() and (back_c == cols).all()
    # the lower-left corner stays where it is; the lower-right one turns by 30 degrees
    x0, x1, y0, y1 = turned.bounds
    assert (x0, y0) == pytest.approx((ORIGIN[0] - 3.0 * math.sin(YAW), ORIGIN[1]))
    assert x1 == pytest.approx(ORIGIN[0] + 4.5 * math.cos(YAW))
    window = turned.crop(slice(2, 4), slice(3, 9))
    np.testing.assert_allclose(window.centres([0, 1], [0, 5]), turned.centres([2, 3], [3, 8]), atol=1e-12)


def test_gvg_json_of_a_turned_map_is_the_flat_one_turned(tmp_path):
    flat, turned = (tmp_path / "flat", tmp_path / "turned")
    assert main(["gvg", str(yaml_of(tmp_path, "rooms_doors", 0.0)), "--out", str(flat), "--no-figures",
                 "--quiet"]) == 0
    assert main(["gvg", str(yaml_of(tmp_path, "rooms_doors", YAW)), "--out", str(turned), "--quiet"]) == 0
    assert (turned / "fig_gvg.png").stat().st_size > 0  # the map drawn turned, in the world frame
    a, b = (json.loads((f / "gvg.json").read_text()) for f in (flat, turned))
    assert b["map"]["yaw"] == YAW and a["map"]["yaw"] == 0.0
    assert [n["id"] for n in a["nodes"]] == [n["id"] for n in b["nodes"]] and a["nodes"]
    np.testing.assert_allclose([[n["x"], n["y"]] for n in b["nodes"]],
                               turn([[n["x"], n["y"]] for n in a["nodes"]]), rtol=0, atol=1e-9)
    for ea, eb in zip(a["edges"], b["edges"]):
        np.testing.assert_allclose(eb["points"], turn(ea["points"]), rtol=0, atol=1e-9)
        assert eb["length"] == pytest.approx(ea["length"], abs=1e-9)


def test_a_cover_run_on_a_turned_map_is_the_flat_run_turned(tmp_path):
    runs = {}
    for yaw in (0.0, YAW):
        out = tmp_path / f"cover-{yaw:g}"
        assert main(["cover", str(yaml_of(tmp_path, "paper_four_holes", yaw)), "--robots", "12", "--steps", "60",
                     "--out", str(out), "--quiet", "--no-figures"]) == 0
        runs[yaw] = out
    # robot, t, x, y, cell by robot and time: equal times may differ in their
    # last bits between the two runs, and so the order of rows and their steps
    rows = {}
    for yaw, out in runs.items():
        table = np.genfromtxt(out / "trajectory.csv", delimiter=",", skip_header=1, usecols=(3, 1, 4, 5, 6))
        rows[yaw] = table[np.lexsort((table[:, 1], table[:, 0]))]
    flat, turned = rows[0.0], rows[YAW]
    assert flat.shape == turned.shape
    np.testing.assert_array_equal(flat[:, [0, 4]], turned[:, [0, 4]])  # robots, cells
    np.testing.assert_allclose(turned[:, 1], flat[:, 1], rtol=0, atol=2e-6)
    np.testing.assert_allclose(turned[:, 2:4], turn(flat[:, 2:4]), rtol=0, atol=2e-6)  # 6 decimals in the CSV
    J = [json.loads((runs[y] / "run.json").read_text())["J"] for y in (0.0, YAW)]
    assert J[1]["final"] == pytest.approx(J[0]["final"], rel=1e-9)


def test_start_positions_are_read_in_the_turned_frame(tmp_path):
    free = read_map(yaml_of(tmp_path, "corridor", YAW)).free
    rows, cols = np.nonzero(free)
    pick = [0, len(rows) // 2, -1]
    xy = Frame(free.shape, 0.1, ORIGIN, YAW).centres(rows[pick], cols[pick])
    start = tmp_path / "start.csv"
    start.write_text("x,y\n" + "".join(f"{float(x)!r},{float(y)!r}\n" for x, y in xy))
    out = tmp_path / "o"
    assert main(["cover", str(yaml_of(tmp_path, "corridor", YAW)), "--start", str(start), "--steps", "2",
                 "--out", str(out), "--quiet", "--no-figures"]) == 0
    first, _, _ = first_and_last(out / "trajectory.csv")
    np.testing.assert_allclose(first, xy, atol=1e-6)


def test_the_animation_of_a_turned_map_shows_the_robots_where_they_are(tmp_path):
    import cv2
    from PIL import Image
    from scipy import ndimage as ndi

    from gvgraster.figures import ANIMATION_LAYOUT
    from test_animation import marker_blobs, to_pixels, view_extent

    out = tmp_path / "anim"
    assert main(["cover", str(yaml_of(tmp_path, "rooms_doors", YAW)), "--robots", "10", "--steps", "30",
                 "--out", str(out), "--quiet", "--no-figures", "--animate", "gif"]) == 0
    cells = cv2.imread(str(out / "cells.png"), cv2.IMREAD_UNCHANGED)
    c0, c1, y0, y1 = view_extent(cells)  # in pixels of the flat map: its corners, turned, bound the view
    corners = turn(np.array([[c0, y0], [c1, y0], [c1, y1], [c0, y1]]) * 0.1 + ORIGIN)
    bounds = (corners[:, 0].min(), corners[:, 0].max(), corners[:, 1].min(), corners[:, 1].max())
    _, final, _ = first_and_last(out / "trajectory.csv")
    with Image.open(out / "coverage.gif") as gif:
        size = gif.size
        gif.seek(gif.n_frames - 1)
        rgb = np.asarray(gif.convert("RGB"))
    mask, _ = marker_blobs(rgb)
    near = ndi.binary_dilation(mask, iterations=2)
    at = np.rint(to_pixels(final, bounds, size)).astype(int)
    assert near[at[:, 0], at[:, 1]].all()  # every robot on a marker (within 2 px)
    band = ANIMATION_LAYOUT["band"]
    assert abs(size[0] / (size[1] - band) - (bounds[1] - bounds[0]) / (bounds[3] - bounds[2])) < 0.01
