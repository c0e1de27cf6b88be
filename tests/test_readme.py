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
