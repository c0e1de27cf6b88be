"""The package ships py.typed: its annotations must hold (mypy, configured
in pyproject.toml, comes with the test extra)."""

from pathlib import Path

from mypy import api

ROOT = Path(__file__).resolve().parents[1]


def test_mypy_finds_no_error(monkeypatch):
    monkeypatch.chdir(ROOT)
    out, err, code = api.run(["--cache-dir", str(ROOT / ".mypy_cache"), "--no-error-summary"])
    assert code == 0, out + err
