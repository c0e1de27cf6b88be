"""Using the library leaves the user's process as it was: the matplotlib
backend and pyplot's figures, the environment, and how the interpreter ends;
only the console script tunes and ends its own process. And the package
works without docstrings (python -OO)."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAP = ROOT / "maps" / "corridor.png"


def _python(code, *flags, cwd):
    """Run ``code`` in a fresh interpreter (with ``flags``) from ``cwd``,
    importing this checkout's gvgraster; returns the finished process."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("NUMPY_MADVISE_HUGEPAGE", None)
    return subprocess.run([sys.executable, *flags, "-c", textwrap.dedent(code)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def test_the_library_leaves_the_backend_pyplot_the_environment_and_the_exit_alone(tmp_path):
    # OpenCV's own loader prepends its folder to LD_LIBRARY_PATH when first
    # imported: gvgraster's dependencies are imported before the snapshot
    proc = _python(f"""
        import atexit, os
        import cv2, matplotlib, networkx, numpy, scipy, skimage
        matplotlib.use("svg")
        import matplotlib.pyplot as plt
        figure = plt.figure()
        atexit.register(lambda: print("atexit ran"))
        before = dict(os.environ)
        import gvgraster
        from gvgraster.cli import main
        from gvgraster.figures import fig_cost
        run = gvgraster.cover({str(MAP)!r}, robots=4)
        gvgraster.write_results(run, "lib")
        code = main(["cover", {str(MAP)!r}, "--robots", "4", "--out", "cli", "--quiet"])
        print(matplotlib.get_backend(), plt.get_fignums(), plt.gcf() is figure, type(fig_cost(run)).__name__)
        print("main returned", code, dict(os.environ) == before)
        """, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[-3:] == ["svg [1] True Figure", "main returned 0 True", "atexit ran"]
    for folder in ("lib", "cli"):
        assert (tmp_path / folder / "fig_cost.png").stat().st_size > 0


def test_the_console_script_turns_huge_pages_off_and_ends_without_teardown(tmp_path):
    """``run`` (the ``gvgraster`` command and ``python -m gvgraster``) sets
    NUMPY_MADVISE_HUGEPAGE=0 unless the environment sets it, and ends at once
    with main's code: no atexit handler, nothing after it."""
    proc = _python("""
        import atexit, os, sys
        atexit.register(lambda: print("atexit ran"))
        from gvgraster import cli
        cli.main = lambda argv=None: print("main ran", os.environ.get("NUMPY_MADVISE_HUGEPAGE")) or 3
        cli.run()
        print("not reached")
        """, cwd=tmp_path)
    assert proc.returncode == 3, proc.stderr
    assert proc.stdout.splitlines() == ["main ran 0"]


def test_without_docstrings_the_command_and_help_work(tmp_path):
    """python -OO drops every docstring: help(gvgraster.cover) still lists
    the settings, and ``-m gvgraster cover`` writes every file."""
    proc = _python(f"""
        import runpy, sys
        import gvgraster
        assert gvgraster.cover.__doc__ is None
        help(gvgraster.cover)
        sys.argv = ["gvgraster", "cover", {str(MAP)!r}, "--robots", "4", "--out", "out", "--quiet"]
        runpy.run_module("gvgraster", run_name="__main__", alter_sys=True)
        """, "-OO", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "cover(map, /, *" in proc.stdout and "robot_radius=0.15" in proc.stdout
    assert {"run.json", "trajectory.csv", "fig_coverage.png"} <= {p.name for p in (tmp_path / "out").iterdir()}
    usage = subprocess.run([sys.executable, "-OO", "-m", "gvgraster", "cover", "--help"], capture_output=True,
                           text=True, env={**os.environ, "PYTHONPATH": str(ROOT)}, cwd=tmp_path, timeout=300)
    assert usage.returncode == 0 and "--robot-radius" in usage.stdout, usage.stderr
