"""The world frame: hand-computed cases of gvgraster.frame, and the rule
that no other module does the frame's arithmetic itself."""

import ast
from pathlib import Path

import numpy as np
import pytest

import gvgraster
from gvgraster.frame import Frame

PACKAGE = Path(gvgraster.__file__).parent


def test_centres_and_extent_by_hand():
    frame = Frame((4, 3), 0.5, (10.0, 20.0))
    # row 3 is the bottom row: its centre is half a pixel above y0
    np.testing.assert_allclose(frame.centres([3, 0], [0, 2]), [[10.25, 20.25], [11.25, 21.75]])
    assert frame.extent == (10.0, 11.5, 20.0, 22.0)
    assert frame.pixel_area == 0.25


def test_a_point_on_a_pixel_edge_goes_below_or_right():
    frame = Frame((2, 2), 1.0, (0.0, 0.0))
    # x = 1 is the edge between columns 0 and 1; y = 1 between rows 1 and 0
    rows, cols, inside = frame.pixel_of([[1.0, 1.0], [0.5, 1.5], [-0.01, 0.5], [1.99, 2.0], [0.5, 0.0]])
    assert rows.tolist() == [1, 0, 1, 0, 2] and cols.tolist() == [1, 0, -1, 1, 0]
    # the image's top edge y = 2 belongs to row 0 below it; its bottom edge
    # y = 0 to the row below the image
    assert inside.tolist() == [True, True, False, True, False]


def test_every_pixel_centre_lies_in_its_own_pixel():
    frame = Frame((7, 5), 0.3, (-1.2, 4.4))
    rows, cols = np.divmod(np.arange(35), 5)
    got_r, got_c, inside = frame.pixel_of(frame.centres(rows, cols))
    assert inside.all() and (got_r == rows).all() and (got_c == cols).all()


def test_crop_is_the_frame_of_the_window():
    frame = Frame((10, 8), 2.0, (1.0, -3.0))
    window = frame.crop(slice(2, 6), slice(3, 8))
    assert window.shape == (4, 5)
    # the window's lower-left corner: column 3, and the 4 rows below row 6
    assert window.origin == (1.0 + 3 * 2.0, -3.0 + 4 * 2.0)
    np.testing.assert_allclose(window.centres([0], [0]), frame.centres([2], [3]))


@pytest.mark.parametrize("shape, resolution, origin, match", [
    ((0, 3), 1.0, (0, 0), "height must be >= 1"),
    ((3, 2.5), 1.0, (0, 0), "width must be an integer"),
    ((3, 3), 0.0, (0, 0), "resolution must be finite and > 0"),
    ((3, 3), 1.0, (0, float("nan")), "origin must be finite"),
])
def test_bad_frames_name_the_value(shape, resolution, origin, match):
    with pytest.raises((TypeError, ValueError), match=match):
        Frame(shape, resolution, origin)


def _names(node):
    return {n.id for n in ast.walk(node) if isinstance(n, ast.Name)} | {
        n.attr for n in ast.walk(node) if isinstance(n, ast.Attribute)}


@pytest.mark.parametrize("module", sorted(p.name for p in PACKAGE.glob("*.py") if p.name != "frame.py"))
def test_no_module_but_frame_converts_world_and_pixels(module):
    """Arithmetic on a resolution and an origin, or a call of the frame's
    functions outside :class:`Frame`, would be a second copy of the frame."""
    tree = ast.parse((PACKAGE / module).read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.BinOp):
            names = _names(node)
            assert not ({"resolution", "res"} & names and {"origin", "x0", "y0"} & names), (
                f"{module}:{node.lineno}: {ast.unparse(node)}")
        if isinstance(node, ast.Call):
            name = ast.unparse(node.func)
            assert name.split(".")[-1] not in ("pixel_to_world", "world_to_pixel"), f"{module}:{node.lineno}: {name}"
