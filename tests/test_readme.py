"""The README's Python example runs as written, and its settings table is
the table of gvgraster.settings."""

import doctest
import re
from pathlib import Path

from gvgraster.settings import markdown

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def test_the_python_example_runs(tmp_path, monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    assert blocks, "the README has no Python example"
    (tmp_path / "maps").symlink_to(ROOT / "maps")  # the example runs from the repository's root
    monkeypatch.chdir(tmp_path)
    parser = doctest.DocTestParser()
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    for i, block in enumerate(blocks):
        runner.run(parser.get_doctest(block, {}, f"README block {i + 1}", "README.md", 0))
    result = runner.summarize(verbose=False)
    assert result.attempted > 5 and result.failed == 0
    assert (tmp_path / "t_junction-out" / "run.json").exists()


def test_the_settings_table_is_the_tables():
    start = "<!-- settings table: made by gvgraster.settings.markdown(); tests/test_readme.py keeps it equal -->\n"
    assert start in README
    shown = README.split(start, 1)[1].split("<!-- end of the settings table -->", 1)[0]
    assert shown == markdown()


def test_the_package_names_its_api():
    import gvgraster

    from gvgraster.__init__ import _API

    assert sorted(gvgraster.__all__) == sorted([*_API, "__version__"])
    for name in _API:
        value = getattr(gvgraster, name)
        assert name == "SETTINGS" or value.__name__ == name


def _layout():
    """The paths of the README's layout block, folders ending in '/'."""
    start = "<!-- layout: the package's files, one a line; tests/test_readme.py checks it against the tree -->\n"
    assert start in README
    block = README.split(start, 1)[1].split("```text\n", 1)[1].split("```", 1)[0]
    paths, folders = [], []
    for line in block.splitlines():
        depth = (len(line) - len(line.lstrip(" "))) // 2
        name = line.split()[0]
        folders[depth:] = [name] if name.endswith("/") else []
        paths.append("".join(folders[:depth]) + name)
    return paths


def test_the_layout_block_is_the_package_s_tree():
    import subprocess

    listed = _layout()
    tracked = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "gvgraster"], cwd=ROOT,
                             capture_output=True, text=True, check=True).stdout.split()
    files = sorted(p for p in tracked if (ROOT / p).is_file())
    assert sorted(p for p in listed if p.startswith("gvgraster/") and not p.endswith("/")) == files
    folders = {str(Path(p).parent) + "/" for p in files}
    assert {p for p in listed if p.startswith("gvgraster/") and p.endswith("/")} == folders
    for top in (p for p in listed if "/" not in p.rstrip("/")):
        assert (ROOT / top).exists(), top
