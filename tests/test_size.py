"""No function of the package runs over MAX_LINES lines of code.

A line of code is a line of the function's body that is neither blank nor a
comment only; the docstring does not count, and a nested function's lines
count in the function that holds it as well as in its own. A function may be
longer when its docstring says why, with "Length:" followed by the reason.
"""

import ast
import re
from pathlib import Path

import gvgraster

MAX_LINES = 80
PACKAGE = Path(gvgraster.__file__).parent
_EXEMPT = re.compile(r"\bLength:\s*\S")


def code_lines(source_lines, node):
    """The lines of code in the body of function `node` of `source_lines`."""
    body = node.body
    if ast.get_docstring(node, clean=False) is not None:
        body = body[1:]
    if not body:
        return 0
    lines = source_lines[body[0].lineno - 1:node.end_lineno]
    return sum(1 for line in lines if line.strip() and not line.lstrip().startswith("#"))


def functions(tree, prefix=""):
    """(qualified name, node) of every function, method and nested function."""
    for node in ast.iter_child_nodes(tree):
        name = prefix
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            name = prefix + node.name
            if not isinstance(node, ast.ClassDef):
                yield name, node
            name += "."
        yield from functions(node, name)


def test_no_function_is_too_long():
    too_long = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        source = path.read_text(encoding="utf-8")
        for name, node in functions(ast.parse(source, filename=str(path))):
            n = code_lines(source.splitlines(), node)
            if n > MAX_LINES and not _EXEMPT.search(ast.get_docstring(node) or ""):
                too_long.append(f"{module}:{name} ({n} lines)")
    assert not too_long, (
        f"functions over {MAX_LINES} lines of code (split them, or say why in the "
        f"docstring with 'Length: <reason>'): " + ", ".join(too_long)
    )


def test_code_lines_skips_docstring_blanks_and_comments():
    source = '''
class Box:
    def method(self, x):
        """A docstring

        over several lines.
        """
        # a comment

        y = x + 1  # a trailing comment leaves a line of code

            # an indented comment
        return (y
                + 1)
'''
    (name, node), = functions(ast.parse(source))
    assert name == "Box.method"
    assert code_lines(source.splitlines(), node) == 3
