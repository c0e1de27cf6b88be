"""What the library's modules may not know: command-line flags belong to
the CLI alone (the library names its parameters, and the CLI writes those
references as flags)."""

import ast
import re
from pathlib import Path

import pytest

import gvgraster
from gvgraster.cli import _as_flags

PACKAGE = Path(gvgraster.__file__).parent
FLAG = re.compile(r"(?<![\w-])--[a-z][\w-]*")


@pytest.mark.parametrize("module", sorted(p.name for p in PACKAGE.glob("*.py") if p.name != "cli.py"))
def test_no_library_module_speaks_of_flags(module):
    tree = ast.parse((PACKAGE / module).read_text(encoding="utf-8"))
    found = [f"{module}:{node.lineno}: {m.group(0)}" for node in ast.walk(tree)
             if isinstance(node, ast.Constant) and isinstance(node.value, str)
             for m in FLAG.finditer(node.value)]
    assert not found


@pytest.mark.parametrize("message, shown", [
    ("use `robots=9` or more, or `merge=True`", "use --robots 9 or more, or --merge"),
    ("`merge=False` keeps every cell", "--no-merge keeps every cell"),
    ("`start=/a b/s.csv`: row 2", "--start /a b/s.csv: row 2"),
    ("or use `criterion='auto'`", "or use --gvg auto"),
    ("pass `force=True`, or another `out=FOLDER`", "pass --force, or another --out FOLDER"),
    ("more than max_pixels=10", "more than max_pixels=10"),  # a statement, no reference: kept
    ("`nothing=1` is no parameter", "`nothing=1` is no parameter"),
])
def test_parameter_references_become_flags(message, shown):
    assert _as_flags(message) == shown
