"""Tests of gvgraster.density: the safe expression parser, images, masses."""

import re

import numpy as np
import pytest
from PIL import Image

from gvgraster import density as den
from gvgraster.exceptions import DensityError
from gvgraster.io.density_image import density_from_image
from references import MAPS

X, Y = np.meshgrid(np.linspace(-7.5, 9.0, 13), np.linspace(-3.0, 4.0, 7))

# Every whitelisted construct, against numpy written out directly.
CASES = [
    ("x", lambda x, y: x),
    ("y", lambda x, y: y),
    ("pi", lambda x, y: np.full_like(x, np.pi)),
    ("e", lambda x, y: np.full_like(x, np.e)),
    ("2.5", lambda x, y: np.full_like(x, 2.5)),
    ("1e-3", lambda x, y: np.full_like(x, 1e-3)),
    ("7", lambda x, y: np.full_like(x, 7.0)),
    ("x + y", lambda x, y: x + y),
    ("x - y", lambda x, y: x - y),
    ("x * y", lambda x, y: x * y),
    ("x / (y + 10)", lambda x, y: x / (y + 10)),
    ("x ** 2", lambda x, y: x**2),
    ("2 ** y", lambda x, y: 2.0**y),
    ("-x", lambda x, y: -x),
    ("+y", lambda x, y: y),
    ("--x", lambda x, y: x),
    ("(x + 1) * (y - 2)", lambda x, y: (x + 1) * (y - 2)),
    ("2 * x ** 2 / 3 - y", lambda x, y: 2 * x**2 / 3 - y),
    ("-x ** 2", lambda x, y: -(x**2)),
    ("exp(x / 10)", lambda x, y: np.exp(x / 10)),
    ("log(x + 11)", lambda x, y: np.log(x + 11)),
    ("sqrt(abs(y))", lambda x, y: np.sqrt(np.abs(y))),
    ("abs(x - y)", lambda x, y: np.abs(x - y)),
    ("sin(x)", lambda x, y: np.sin(x)),
    ("cos(pi * y)", lambda x, y: np.cos(np.pi * y)),
    ("min(x, y)", lambda x, y: np.minimum(x, y)),
    ("max(x, y)", lambda x, y: np.maximum(x, y)),
    ("max(x, y, 3)", lambda x, y: np.maximum(np.maximum(x, y), 3)),
    ("min(x, y, 0, -x)", lambda x, y: np.minimum(np.minimum(np.minimum(x, y), 0), -x)),
    ("  x*y  ", lambda x, y: x * y),
    ("(x\n + y)", lambda x, y: x + y),
    (den.PAPER_DENSITY, lambda x, y: 1e-8 * ((x - 186) ** 2 + (y - 86) ** 2)),
]


@pytest.mark.parametrize("expr, reference", CASES, ids=[c[0].strip() for c in CASES])
def test_whitelisted_constructs_match_numpy(expr, reference):
    f = den.compile_density(expr)
    value = f(X, Y)
    assert value.dtype == np.float64 and value.shape == X.shape
    np.testing.assert_allclose(value, reference(X, Y), rtol=1e-14, atol=0)


def test_paper_density_values():
    f = den.compile_density(den.PAPER_DENSITY)
    np.testing.assert_allclose(f(np.array([186.0, 0.0, 372.0]), np.array([86.0, 0.0, 247.0])),
                               [0.0, 1e-8 * (186**2 + 86**2), 1e-8 * (186**2 + 161**2)])


def test_compiled_density_does_not_modify_inputs_and_returns_new_arrays():
    x, y = X.copy(), Y.copy()
    f = den.compile_density("x")
    out = f(x, y)
    out[:] = -1
    np.testing.assert_array_equal(x, X)
    np.testing.assert_array_equal(y, Y)


REJECTED = [
    ("__import__('os').system('touch SENTINEL')", re.escape("call of \"__import__('os').system\"")),
    ("(1).__class__", re.escape("attribute access '(1).__class__'")),
    ("__import__('os')", "function '__import__'"),
    ("open('SENTINEL', 'w')", "function 'open'"),
    ("eval('1')", "function 'eval'"),
    ("x.real", "attribute access 'x.real'"),
    ("x[0]", "subscript 'x\\[0\\]'"),
    ("a + x", "name 'a' at column 1"),
    ("x + z", "name 'z' at column 5"),
    ("lambda: 1", "lambda"),
    ("'abc'", "constant \"'abc'\""),
    ("b'x'", "constant"),
    ("True", "constant 'True'"),
    ("None", "constant 'None'"),
    ("1j", "constant '1j'"),
    ("x < y", "comparison 'x < y'"),
    ("x and y", "boolean operator"),
    ("not x", "operator 'not'"),
    ("x if y else 1", "conditional expression"),
    ("x // 2", "operator '//'"),
    ("x % 2", "operator '%'"),
    ("~x", "operator '~'"),
    ("[x]", "list"),
    ("(x, y)", "tuple"),
    ("{x: y}", "dict"),
    ("[i for i in x]", "comprehension"),
    ("(q := 1)", "assignment expression"),
    ("f'{x}'", "f-string"),
    ("min(*x)", "starred argument"),
    ("max(x, y, key=abs)", "keyword argument 'key'"),
    ("exp(x, y)", "exp takes exactly 1 argument, got 2"),
    ("min(x)", "min takes 2 or more arguments, got 1"),
    ("sqrt()", "sqrt takes exactly 1 argument, got 0"),
    ("exp(x)(y)", "call of 'exp\\(x\\)'"),
]


@pytest.mark.parametrize("expr, match", REJECTED, ids=[r[0] for r in REJECTED])
def test_rejections_name_the_offending_piece(expr, match):
    with pytest.raises(DensityError, match=match) as info:
        den.compile_density(expr)
    assert repr(expr) in str(info.value) or expr[:20] in str(info.value)


@pytest.mark.parametrize(
    "template",
    ["__import__('os').system('touch {path}')", "(1).__class__.__base__.__subclasses__()",
     "open('{path}', 'w')"],
)
def test_injection_does_not_run(tmp_path, template):
    sentinel = tmp_path / "sentinel"
    expr = template.format(path=sentinel)
    with pytest.raises(DensityError):
        den.compile_density(expr)
    with pytest.raises(DensityError):
        den.evaluate_density(expr, X, Y)
    assert not sentinel.exists()


@pytest.mark.parametrize(
    "expr, column",
    [("x +* 2", 4), ("x y", 3), ("  x y", 5), ("exp(x", 4)],
)
def test_syntax_errors_give_the_column(expr, column):
    with pytest.raises(DensityError, match=f"syntax error at column {column}"):
        den.compile_density(expr)


@pytest.mark.parametrize("expr", ["", "x +", "   "])
def test_incomplete_expressions(expr):
    with pytest.raises(DensityError, match="syntax error"):
        den.compile_density(expr)


def test_pathological_expressions_are_refused():
    with pytest.raises(DensityError, match="nested too deeply|syntax error"):
        den.compile_density("-" * 9000 + "x")
    with pytest.raises(DensityError, match="more than the limit"):
        den.compile_density("x+" * 6000 + "x")
    with pytest.raises(DensityError, match="syntax error"):
        den.compile_density("9" * 5000)
    with pytest.raises(TypeError, match="must be a str"):
        den.compile_density(3)


def test_evaluate_reports_nan_inf_and_negative_values():
    x = np.array([0.0, -1.0, -2.0, 1.0, 4.0])
    y = np.zeros(5)
    with pytest.raises(DensityError) as info:
        den.evaluate_density("log(x)", x, y)
    message = str(info.value)
    assert "must be finite and non-negative" in message
    assert "NaN at 2 pixels (e.g. x=-1, y=0)" in message
    assert "-inf at 1 pixels (e.g. x=0, y=0)" in message
    with pytest.raises(DensityError, match=r"\+inf at 5 pixels"):
        den.evaluate_density("1 / (x - x)", x, y)
    with pytest.raises(DensityError, match=r"negative values at 3 pixels \(e.g. x=0, y=0, value -1\)"):
        den.evaluate_density("x - 1", x, y)
    with pytest.raises(DensityError, match=r"\+inf"):
        den.evaluate_density("10 ** 400", x, y)


def test_evaluate_broadcasts_constants_and_accepts_compiled():
    phi = den.evaluate_density("2", X, Y)
    assert phi.shape == X.shape and (phi == 2.0).all()
    phi = den.evaluate_density(den.compile_density("x * 0 + 1"), X, Y)
    assert phi.shape == X.shape and (phi == 1.0).all()
    ok = den.evaluate_density(den.PAPER_DENSITY, X, Y)
    np.testing.assert_allclose(ok, 1e-8 * ((X - 186) ** 2 + (Y - 86) ** 2), rtol=1e-14)


# --------------------------------------------------------------------------
# Images


def test_image_8_bit(tmp_path):
    values = np.array([[0, 51, 255], [128, 1, 254]], dtype=np.uint8)
    Image.fromarray(values).save(tmp_path / "d.png")
    phi = density_from_image(tmp_path / "d.png", (2, 3))
    assert phi.dtype == np.float64
    np.testing.assert_allclose(phi, values / 255.0, rtol=1e-15)
    assert phi[0, 2] == 1.0 and phi[0, 0] == 0.0


@pytest.mark.parametrize("suffix", ["png", "pgm"])
def test_image_16_bit(tmp_path, suffix):
    values = np.array([[0, 1000, 65535], [32768, 7, 1]], dtype=np.uint16)
    Image.fromarray(values).save(tmp_path / f"d.{suffix}")
    phi = density_from_image(str(tmp_path / f"d.{suffix}"), (2, 3))
    np.testing.assert_allclose(phi, values / 65535.0, rtol=1e-15)


def test_image_bilevel(tmp_path):
    values = np.array([[True, False], [False, True]])
    Image.fromarray(values).save(tmp_path / "d.png")
    np.testing.assert_array_equal(density_from_image(tmp_path / "d.png", (2, 2)), values * 1.0)


def test_image_wrong_size_names_both_sizes(tmp_path):
    Image.fromarray(np.zeros((3, 4), dtype=np.uint8)).save(tmp_path / "d.png")
    with pytest.raises(DensityError, match=r"is 4 x 3 pixels \(W x H\) but the map is 5 x 3"):
        density_from_image(tmp_path / "d.png", (3, 5))


def test_image_unreadable(tmp_path):
    (tmp_path / "d.png").write_text("not an image")
    with pytest.raises(DensityError, match="cannot read density image"):
        density_from_image(tmp_path / "d.png", (3, 5))
    with pytest.raises(DensityError, match="cannot read density image"):
        density_from_image(tmp_path / "missing.png", (3, 5))


def test_image_colour_refused(tmp_path):
    Image.fromarray(np.zeros((2, 2, 3), dtype=np.uint8)).save(tmp_path / "d.png")
    with pytest.raises(DensityError, match="must be a grey image .* 'RGB'"):
        density_from_image(tmp_path / "d.png", (2, 2))


# --------------------------------------------------------------------------
# Cell masses


def test_cell_masses_match_a_direct_sum():
    rng = np.random.default_rng(3)
    cells = rng.integers(0, 6, size=(40, 30)).astype(np.int32)
    phi = rng.random((40, 30))
    masses = den.cell_masses(cells, phi, 0.25, 7)  # label 6 and 7 may be empty
    expected = [0.25 * sum(phi[r, c] for r in range(40) for c in range(30) if cells[r, c] == i)
                for i in range(1, 8)]
    np.testing.assert_allclose(masses, expected, rtol=1e-12)
    assert masses.shape == (7,) and masses[6] == 0.0


def test_cell_masses_ignore_unlabelled_pixels_and_check_labelled_ones():
    cells = np.array([[0, 1], [2, 0]], dtype=np.int32)
    phi = np.array([[np.nan, 1.0], [2.0, -5.0]])
    np.testing.assert_allclose(den.cell_masses(cells, phi, 1.0, 2), [1.0, 2.0])
    bad = np.array([[1.0, np.inf], [2.0, 0.0]])
    with pytest.raises(DensityError, match="finite and non-negative"):
        den.cell_masses(cells, bad, 1.0, 2)


def test_cell_masses_zero_total():
    cells = np.ones((3, 3), dtype=np.int32)
    with pytest.raises(DensityError, match="the density is zero on every free pixel"):
        den.cell_masses(cells, np.zeros((3, 3)), 1.0, 1)


@pytest.mark.parametrize(
    "cells, phi, area, n, match",
    [
        (np.ones((2, 2), np.int32), np.ones((2, 3)), 1.0, 1, "shape"),
        (np.full((2, 2), 3, np.int32), np.ones((2, 2)), 1.0, 2, "labels 0..2"),
        (np.ones((2, 2), np.int32), np.ones((2, 2)), 0.0, 1, "pixel_area"),
        (np.ones((2, 2), float), np.ones((2, 2)), 1.0, 1, "integer label image"),
    ],
    ids=["shape", "labels", "area", "dtype"],
)
def test_cell_masses_bad_arguments(cells, phi, area, n, match):
    with pytest.raises(ValueError, match=match):
        den.cell_masses(cells, phi, area, n)


@pytest.mark.parametrize("density", [None, "1 + x"])
def test_a_run_gets_the_cells_masses_as_the_sum_of_phi(density):
    # the uniform density's masses are the cells' areas, without a pass over phi: the same floats
    from gvgraster.io.occupancy import read_map
    from gvgraster.pipeline import prepare

    scene = prepare(read_map(MAPS / "rooms_doors.png", resolution=0.25), {"density": density, "robots": 4})
    cells = scene.map_gvg.cells
    assert (scene.density is None) == (density is None)  # a uniform density's image is made only when read
    assert np.isin(scene.phi[cells > 0], 1.0).all() == (density is None)
    assert (scene.phi[cells == 0] == 0).all()
    np.testing.assert_array_equal(scene.edge_masses, den.cell_masses(cells, scene.phi, 0.0625, int(cells.max())))
    np.testing.assert_array_equal(scene.phi_nodes, scene.phi.ravel()[scene.grid.pixels])
