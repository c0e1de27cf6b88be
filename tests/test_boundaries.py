"""The package's layers and what its modules may know.

Layers, lowest first: the core (frame, settings, exceptions, density,
balance, merge, the raster and thread helpers); ``gvgraster.io`` (reading) and
``gvgraster.gvg`` (the GVG and its cells), which know only the core and not
each other; ``gvgraster.coverage``; the application (pipeline, compare,
sweep, results, figures, cli). A module imports only from its own layer or
below, no import (at the top, in a function or for type checking alike)
closes a cycle, matplotlib is the figures' alone, and command-line flags are
the CLI's (the library names its parameters, and the CLI writes those
references as flags).
"""

import ast
import re
from pathlib import Path

import networkx as nx
import pytest

import gvgraster
from gvgraster.exceptions import BalanceError, GvgrasterWarning, Param, SettingError

PACKAGE = Path(gvgraster.__file__).parent
FLAG = re.compile(r"(?<![\w-])--[a-z][\w-]*")

#: The layer of every module, by its name or its subpackage.
CORE = ("exceptions", "frame", "settings", "density", "balance", "merge", "_raster", "_threads", "_validate")
APPLICATION = ("pipeline", "compare", "sweep", "results", "figures", "cli", "__main__")
LAYERS = {**dict.fromkeys(CORE, 0), "io": 1, "gvg": 1, "coverage": 2, **dict.fromkeys(APPLICATION, 3)}
#: Packages of one layer that must not know each other.
APART = {("io", "gvg"), ("gvg", "io")}


def modules(package):
    """Every module of ``package`` (a folder) by its dotted name, the
    compiled kernels (.pyx) included; the package's own __init__ (the public
    API's lazy facade) left out."""
    found = {}
    for path in sorted(package.rglob("*.py")) + sorted(package.rglob("*.pyx")):
        parts = path.relative_to(package).with_suffix("").parts
        if parts == ("__init__",):
            continue
        parts = parts[:-1] if parts[-1] == "__init__" else parts
        found[".".join((package.name,) + parts)] = path
    return found


def imports(path, name, known):
    """The modules of ``known`` that the module ``name`` at ``path`` imports,
    anywhere in it."""
    if path.suffix == ".pyx":  # Cython: its Python-level imports are the plain import lines
        source = "\n".join(line for line in path.read_text().splitlines()
                           if re.match(r"(from \S+ import|import) ", line) and " cimport " not in line)
    else:
        source = path.read_text(encoding="utf-8")
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the module's own package
                package = name.split(".")[:-node.level] if path.name != "__init__.py" else name.split(".")
                base = ".".join(package + ([base] if base else []))
            targets = [f"{base}.{alias.name}" for alias in node.names]
        else:
            continue
        for target in targets:
            while target and target not in known:  # a name inside a module: the module
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


def layer_of(name):
    parts = name.split(".")[1:]
    return LAYERS.get(parts[0]) if parts else None


def problems(package):
    """Every upward import, import between packages kept apart, unassigned
    module and import cycle of ``package``, one line each."""
    known = modules(package)
    graph = nx.DiGraph()
    out = []
    for name, path in known.items():
        graph.add_node(name)
        if layer_of(name) is None:
            out.append(f"{name} has no layer")
        for target in imports(path, name, set(known) | {package.name}):
            graph.add_edge(name, target)
            here, there = layer_of(name), layer_of(target)
            if here is not None and there is not None and there > here:
                out.append(f"{name} (layer {here}) imports {target} (layer {there})")
            if (name.split(".")[1], target.split(".")[1] if "." in target else "") in APART:
                out.append(f"{name} imports {target}")
    out += [" -> ".join(cycle + cycle[:1]) for cycle in nx.simple_cycles(graph)]
    return out


def test_the_layers_go_one_way_and_no_import_closes_a_cycle():
    assert problems(PACKAGE) == []


def _package(tmp_path, files):
    root = tmp_path / "gvgraster"
    for name, text in {"__init__.py": "", **files}.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)
    return root


def test_the_check_finds_an_upward_import_a_cycle_and_packages_that_must_stay_apart(tmp_path):
    clean = _package(tmp_path / "a", {"frame.py": "import numpy\n", "gvg/__init__.py": "",
                                      "gvg/extract.py": "from gvgraster.frame import Frame\n",
                                      "pipeline.py": "from gvgraster.gvg import extract\n"})
    assert problems(clean) == []
    upward = _package(tmp_path / "b", {"frame.py": "def f():\n    from gvgraster import pipeline\n",
                                       "pipeline.py": ""})
    assert problems(upward) == ["gvgraster.frame (layer 0) imports gvgraster.pipeline (layer 3)"]
    cycle = _package(tmp_path / "c", {"cli.py": "import gvgraster.sweep\n",
                                      "sweep.py": "from gvgraster.cli import x\n"})
    assert [p for p in problems(cycle) if "->" in p] in (["gvgraster.cli -> gvgraster.sweep -> gvgraster.cli"],
                                                         ["gvgraster.sweep -> gvgraster.cli -> gvgraster.sweep"])
    apart = _package(tmp_path / "d", {"io/__init__.py": "", "io/start.py": "from ..gvg import cells\n",
                                      "gvg/__init__.py": "", "gvg/cells.py": ""})
    assert problems(apart) == ["gvgraster.io.start imports gvgraster.gvg.cells"]


def test_only_the_figures_import_matplotlib():
    known = modules(PACKAGE)
    users = set()
    for name, path in known.items():
        if path.suffix != ".py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            if any(n == "matplotlib" or n.startswith("matplotlib.") for n in names):
                users.add(name)
    assert users == {"gvgraster.figures"}


@pytest.mark.parametrize("module", sorted(str(p.relative_to(PACKAGE)) for p in PACKAGE.rglob("*.py")
                                          if p.name not in ("cli.py", "settings.py")))  # the CLI, its flags' table
def test_no_library_module_speaks_of_flags(module):
    tree = ast.parse((PACKAGE / module).read_text(encoding="utf-8"))
    found = [f"{module}:{node.lineno}: {m.group(0)}" for node in ast.walk(tree)
             if isinstance(node, ast.Constant) and isinstance(node.value, str)
             for m in FLAG.finditer(node.value)]
    assert not found


@pytest.mark.parametrize("error, library, shown", [
    (BalanceError("use ", Param("robots", 9), " or more, or ", Param("merge", True)),
     "use robots=9 or more, or merge=True", "use --robots 9 or more, or --merge"),
    (BalanceError(Param("merge", False), " keeps every cell"), "merge=False keeps every cell",
     "--no-merge keeps every cell"),
    (SettingError(Param("start", "/a b/s.csv"), ": row 2"), "start=/a b/s.csv: row 2", "--start /a b/s.csv: row 2"),
    (SettingError("or use ", Param("criterion", "auto", setting="gvg")), "or use criterion=auto", "or use --gvg auto"),
    (SettingError("pass ", Param("force", True), ", or another ", Param("out", "FOLDER")),
     "pass force=True, or another out=FOLDER", "pass --force, or another --out FOLDER"),
    (SettingError(Param("robots"), " must be positive"), "robots must be positive", "--robots must be positive"),
    (SettingError("more than max_pixels=10"), "more than max_pixels=10", "more than max_pixels=10"),  # plain text
    (GvgrasterWarning(Param("nothing", 1), " is no parameter"), "nothing=1 is no parameter",
     "nothing=1 is no parameter"),
])
def test_parameters_are_named_plainly_and_the_cli_writes_them_as_flags(error, library, shown):
    from gvgraster.cli import _worded

    assert str(error) == library
    assert _worded(error) == shown
