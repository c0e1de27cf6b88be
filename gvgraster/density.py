"""Density functions phi(x, y) and the masses of the GVG cells.

A density is given either as an arithmetic expression in the world
coordinates ``x`` and ``y`` (x to the right, y up; see the frame in
DESIGN.md), or as a grey image of the map's size
(:mod:`gvgraster.io.density_image`).  Expressions are parsed
with :func:`ast.parse` and turned into a tree of numpy operations by walking
the syntax tree against a whitelist; nothing is ever passed to ``eval``,
``exec`` or ``compile``, so an expression cannot reach Python objects,
attributes or builtins.

Shapes: (H, W) map image, N points (any shape; the arrays broadcast),
E cells.

The paper's density is ``"1e-8*((x-186)**2+(y-86)**2)"``.
"""

from __future__ import annotations

import ast
from functools import reduce

import numpy as np
from numpy.typing import ArrayLike

from gvgraster.exceptions import DensityError

__all__ = [
    "PAPER_DENSITY",
    "CompiledDensity",
    "compile_density",
    "evaluate_density",
    "cell_masses",
]

#: The density of the paper's experiment (Section V), in the world frame.
PAPER_DENSITY = "1e-8*((x-186)**2+(y-86)**2)"

_CONSTANTS = {"pi": np.float64(np.pi), "e": np.float64(np.e)}
_VARIABLES = ("x", "y")
_UNARY_FUNCTIONS = {
    "exp": np.exp,
    "log": np.log,
    "sqrt": np.sqrt,
    "abs": np.abs,
    "sin": np.sin,
    "cos": np.cos,
}
_VARIADIC_FUNCTIONS = {"min": np.minimum, "max": np.maximum}
_BINARY_OPERATORS = {
    ast.Add: np.add,
    ast.Sub: np.subtract,
    ast.Mult: np.multiply,
    ast.Div: np.true_divide,
    ast.Pow: np.power,
}
_UNARY_OPERATORS = {ast.USub: np.negative, ast.UAdd: np.positive}
_OPERATOR_SYMBOLS = {
    ast.FloorDiv: "//",
    ast.Mod: "%",
    ast.MatMult: "@",
    ast.LShift: "<<",
    ast.RShift: ">>",
    ast.BitOr: "|",
    ast.BitAnd: "&",
    ast.BitXor: "^",
    ast.Invert: "~",
    ast.Not: "not",
}
_ALLOWED = (
    "allowed are numbers, the names x, y, pi, e, the operators + - * / ** "
    "(and unary - +), parentheses, and the functions exp, log, sqrt, abs, "
    "sin, cos (one argument) and min, max (two or more arguments)"
)
_MAX_LENGTH = 10_000


class CompiledDensity:
    """A density expression compiled into numpy operations.

    Call it as ``f(x, y)`` with arrays of world coordinates (any shapes that
    broadcast); it returns a new float64 array of the broadcast shape.
    Numerical problems (``log(0)``, ``0/0``, overflow) give inf or NaN
    without a warning; :func:`evaluate_density` checks the values.

    Attributes
    ----------
    expression : str
        The source expression.
    """

    __slots__ = ("expression", "_root")

    def __init__(self, expression, root):
        self.expression = expression
        self._root = root

    def __call__(self, x, y):
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        shape = np.broadcast_shapes(x.shape, y.shape)
        with np.errstate(all="ignore"):
            value = np.asarray(self._root(x, y), dtype=np.float64)
        return np.array(np.broadcast_to(value, shape), dtype=np.float64)

    def __repr__(self):
        return f"CompiledDensity({self.expression!r})"


def _describe(node, expr):
    """A short description of a syntax-tree node, quoting its source."""
    segment = _segment(expr, node)
    kinds = {
        ast.Attribute: "attribute access",
        ast.Subscript: "subscript",
        ast.Lambda: "lambda",
        ast.Compare: "comparison",
        ast.BoolOp: "boolean operator",
        ast.IfExp: "conditional expression",
        ast.NamedExpr: "assignment expression",
        ast.Starred: "starred argument",
        ast.JoinedStr: "f-string",
        ast.List: "list",
        ast.Tuple: "tuple",
        ast.Dict: "dict",
        ast.Set: "set",
        ast.ListComp: "comprehension",
        ast.SetComp: "comprehension",
        ast.DictComp: "comprehension",
        ast.GeneratorExp: "generator expression",
        ast.Await: "await",
        ast.Yield: "yield",
        ast.YieldFrom: "yield",
        ast.Slice: "slice",
    }
    kind = kinds.get(type(node), type(node).__name__)
    return f"{kind} {segment!r}" if segment is not None else kind


class _Source:
    """The parsed text, the user's expression, and the offset between them."""

    __slots__ = ("text", "original", "lead")

    def __init__(self, original):
        self.original = original
        self.text = original.lstrip()
        self.lead = len(original) - len(self.text)


def _segment(expr, node):
    return ast.get_source_segment(expr.text, node)


def _where(expr, node):
    """' at column C' (1-based, in the original expression) for a node."""
    column = getattr(node, "col_offset", None)
    if column is None:
        return ""
    line = getattr(node, "lineno", 1)
    if line == 1:
        return f" at column {column + 1 + expr.lead}"
    return f" at line {line}, column {column + 1}"


def _reject(expr, node, what):
    raise DensityError(
        f"invalid density {_quote(expr.original)}: {what}{_where(expr, node)} is not allowed; {_ALLOWED}"
    )


def _quote(expr, limit=60):
    """repr() of an expression, shortened for messages."""
    return repr(expr) if len(expr) <= limit else repr(expr[:limit]) + "..."


def _constant(value):
    return lambda x, y: value


def _operator(table, node, expr):
    """The numpy function of a whitelisted operator, or a DensityError."""
    op = table.get(type(node.op))
    if op is None:
        symbol = _OPERATOR_SYMBOLS.get(type(node.op), type(node.op).__name__)
        _reject(expr, node, f"operator {symbol!r} in {_segment(expr, node)!r}")
    return op


def _build(node, expr):
    """Turn a syntax-tree node into a function of (x, y), or raise."""
    if isinstance(node, ast.Constant):
        value = node.value
        # bool is a subclass of int: True/False are names, not numbers, here.
        if type(value) not in (int, float):
            _reject(expr, node, f"constant {_segment(expr, node)!r}")
        try:
            number = np.float64(float(value))
        except OverflowError:
            _reject(expr, node, f"number {_segment(expr, node)[:20]!r}... (too large)")
        return _constant(number)
    if isinstance(node, ast.Name):
        if node.id == "x":
            return lambda x, y: x
        if node.id == "y":
            return lambda x, y: y
        if node.id in _CONSTANTS:
            return _constant(_CONSTANTS[node.id])
        _reject(expr, node, f"name {node.id!r}")
    if isinstance(node, ast.BinOp):
        op = _operator(_BINARY_OPERATORS, node, expr)
        left = _build(node.left, expr)
        right = _build(node.right, expr)
        return lambda x, y: op(left(x, y), right(x, y))
    if isinstance(node, ast.UnaryOp):
        op = _operator(_UNARY_OPERATORS, node, expr)
        operand = _build(node.operand, expr)
        return lambda x, y: op(operand(x, y))
    if isinstance(node, ast.Call):
        return _build_call(node, expr)
    _reject(expr, node, _describe(node, expr))


def _build_call(node, expr):
    func = node.func
    if not isinstance(func, ast.Name):
        _reject(expr, node, f"call of {_segment(expr, func)!r}")
    name = func.id
    if node.keywords:
        keyword = node.keywords[0]
        label = f"keyword argument {keyword.arg!r}" if keyword.arg else "'**' argument"
        _reject(expr, keyword, f"{label} in {_segment(expr, node)!r}")
    for arg in node.args:
        if isinstance(arg, ast.Starred):
            _reject(expr, arg, _describe(arg, expr))
    n_args = len(node.args)
    if name in _UNARY_FUNCTIONS:
        if n_args != 1:
            raise DensityError(
                f"invalid density {_quote(expr.original)}: {name} takes exactly 1 argument, got "
                f"{n_args} in {_segment(expr, node)!r}{_where(expr, node)}"
            )
        function = _UNARY_FUNCTIONS[name]
        argument = _build(node.args[0], expr)
        return lambda x, y: function(argument(x, y))
    if name in _VARIADIC_FUNCTIONS:
        if n_args < 2:
            raise DensityError(
                f"invalid density {_quote(expr.original)}: {name} takes 2 or more arguments, got "
                f"{n_args} in {_segment(expr, node)!r}{_where(expr, node)}"
            )
        function = _VARIADIC_FUNCTIONS[name]
        arguments = [_build(arg, expr) for arg in node.args]
        return lambda x, y: reduce(function, [a(x, y) for a in arguments])
    _reject(expr, func, f"function {name!r}")


def compile_density(expr: str) -> CompiledDensity:
    """Compile a density expression into a function of world coordinates.

    Parameters
    ----------
    expr : str
        An arithmetic expression in ``x`` and ``y`` (world coordinates, y
        up), for example ``"1e-8*((x-186)**2+(y-86)**2)"``.  Allowed:
        numbers; the names ``x``, ``y``, ``pi``, ``e``; ``+ - * / **`` and
        unary ``-``/``+``; parentheses; ``exp log sqrt abs sin cos`` with
        one argument; ``min max`` (elementwise) with two or more.

    Returns
    -------
    density : CompiledDensity
        ``density(x, y)`` returns a new float64 array of the broadcast
        shape of ``x`` and ``y``.

    Raises
    ------
    TypeError
        If `expr` is not a string.
    DensityError
        On a syntax error (with its column) or any construct outside the
        whitelist (naming it and its column).  The expression is only
        parsed, never executed by Python.

    Notes
    -----
    Parsing is linear in the length of the expression; evaluation costs a
    few numpy passes per operator over the N points.

    Examples
    --------
    >>> f = compile_density("max(x, y) - 1")
    >>> f([1.0, 4.0], 2.0)
    array([1., 3.])
    """
    if not isinstance(expr, str):
        raise TypeError(f"density expression must be a str, got {type(expr).__name__}")
    if len(expr) > _MAX_LENGTH:
        raise DensityError(
            f"invalid density {_quote(expr)}: expression has {len(expr)} characters, "
            f"more than the limit of {_MAX_LENGTH}"
        )
    # ast.parse refuses leading blanks ("unexpected indent"): parse without
    # them and shift the columns in messages back.
    source = _Source(expr)
    try:
        tree = ast.parse(source.text, mode="eval")
    except SyntaxError as exc:
        line = exc.lineno or 1
        if not exc.offset or exc.offset < 1:
            where = "the end of the expression"
        elif line == 1:
            where = f"column {exc.offset + source.lead}"
        else:
            where = f"line {line}, column {exc.offset}"
        raise DensityError(
            f"invalid density {_quote(expr)}: syntax error at {where}: {exc.msg}"
        ) from None
    except (RecursionError, MemoryError):
        raise DensityError(f"invalid density {_quote(expr)}: expression is nested too deeply") from None
    except ValueError as exc:
        raise DensityError(f"invalid density {_quote(expr)}: cannot parse it ({exc})") from None
    try:
        root = _build(tree.body, source)
    except RecursionError:
        raise DensityError(f"invalid density {_quote(expr)}: expression is nested too deeply") from None
    return CompiledDensity(expr, root)


def _example(mask, x, y, values=None):
    index = np.unravel_index(np.flatnonzero(mask)[0], mask.shape)
    text = f"x={x[index]:.6g}, y={y[index]:.6g}"
    if values is not None:
        text += f", value {values[index]:.6g}"
    return text


def evaluate_density(expr: str, x: ArrayLike, y: ArrayLike) -> np.ndarray:
    """Evaluate a density at points and check it.

    Parameters
    ----------
    expr : str or CompiledDensity
        The density expression (see :func:`compile_density`).
    x, y : array_like of float
        World coordinates, arrays of shapes that broadcast (N points).

    Returns
    -------
    phi : ndarray of float64
        The density at every point, of the broadcast shape of `x` and `y`
        (a constant expression is broadcast too).  The inputs are not
        modified.

    Raises
    ------
    DensityError
        If the expression is invalid, or the density is NaN, infinite or
        negative at any point; the message gives how many points of each
        kind and one example point.
    """
    density = expr if isinstance(expr, CompiledDensity) else compile_density(expr)
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    phi = density(x, y)
    if phi.size and not (np.isfinite(phi).all() and (phi >= 0).all()):
        xb, yb = np.broadcast_arrays(x, y)
        problems = []
        for label, mask, show_value in (
            ("NaN", np.isnan(phi), False),
            ("+inf", np.isposinf(phi), False),
            ("-inf", np.isneginf(phi), False),
            ("negative values", np.isfinite(phi) & (phi < 0), True),
        ):
            count = int(np.count_nonzero(mask))
            if count:
                example = _example(mask, xb, yb, phi if show_value else None)
                problems.append(f"{label} at {count} pixels (e.g. {example})")
        raise DensityError(
            f"density {density.expression!r} must be finite and non-negative; "
            f"got {', '.join(problems)}"
        )
    return phi


def cell_masses(cells: np.ndarray, phi: np.ndarray, pixel_area: float, n_cells: int) -> np.ndarray:
    """Masses e_i of the cells: the integral of the density over each cell.

    Parameters
    ----------
    cells : (H, W) ndarray of int
        Label image: 0 = no cell (blocked or unassigned), 1..E = cell ids.
    phi : (H, W) ndarray of float
        The density at every pixel centre.  It is checked only on labelled
        pixels.
    pixel_area : float
        Area of one pixel in world units (resolution squared).
    n_cells : int
        E, the number of cells; labels must lie in 0..E.

    Returns
    -------
    masses : (E,) ndarray of float64
        ``masses[i - 1]`` is the sum of phi over the pixels of label i times
        `pixel_area` (a midpoint rule).  A cell may have mass 0.

    Raises
    ------
    ValueError
        On mismatched shapes, labels outside 0..E, or a bad `pixel_area`.
    DensityError
        If phi is not finite and non-negative on the labelled pixels, or the
        total mass is zero.

    Notes
    -----
    One :func:`numpy.bincount` pass over the (H, W) pixels.
    """
    cells = np.asarray(cells)
    phi = np.asarray(phi, dtype=np.float64)
    n_cells = int(n_cells)
    if cells.ndim != 2 or not np.issubdtype(cells.dtype, np.integer):
        raise ValueError(f"cells must be a 2-D integer label image, got {cells.dtype} of shape {cells.shape}")
    if phi.shape != cells.shape:
        raise ValueError(f"phi has shape {phi.shape} but cells has shape {cells.shape}")
    if n_cells < 1:
        raise ValueError(f"n_cells must be at least 1, got {n_cells}")
    pixel_area = float(pixel_area)
    if not (np.isfinite(pixel_area) and pixel_area > 0):
        raise ValueError(f"pixel_area must be positive and finite, got {pixel_area}")
    if cells.size and (cells.min() < 0 or cells.max() > n_cells):
        raise ValueError(
            f"cells must hold labels 0..{n_cells}, got {cells.min()}..{cells.max()}"
        )
    labelled = cells > 0
    values = phi[labelled]
    bad = ~np.isfinite(values) | (values < 0)
    if bad.any():
        rows, cols = np.nonzero(labelled)
        first = np.flatnonzero(bad)[0]
        raise DensityError(
            f"density must be finite and non-negative; got {values[first]} at "
            f"{int(bad.sum())} pixels of the cells (e.g. row {rows[first]}, col {cols[first]})"
        )
    sums = np.bincount(cells[labelled].astype(np.intp), weights=values, minlength=n_cells + 1)[1:]
    masses = sums * pixel_area
    if not masses.sum() > 0:
        raise DensityError("the density is zero on every free pixel; no cell has any mass")
    return masses
