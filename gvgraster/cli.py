"""The ``gvgraster`` command: one subcommand per job.

Exit codes: 0 success, 2 bad input or usage (one line ``gvgraster: error:
...`` on stderr, no output files), 1 internal error. ``--debug`` shows the
traceback.
"""

import argparse
import sys
import time
import traceback
from pathlib import Path

from gvgraster import __version__
from gvgraster.exceptions import GvgrasterError

__all__ = ["main"]


class UsageError(Exception):
    """A flag or argument is wrong."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(message)


class _Progress:
    """Progress messages on stderr, only when it is a terminal and not --quiet."""

    def __init__(self, quiet):
        self.on = not quiet and sys.stderr.isatty()
        self.start = time.perf_counter()

    def __call__(self, message):
        if self.on:
            print(f"[{time.perf_counter() - self.start:6.1f} s] {message}", file=sys.stderr, flush=True)


def _positive_int(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {value}")
    return value


def _positive_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text}")
    return value


def _map_options(p):
    p.add_argument("map", help="PNG/PGM/JPEG image, ROS map_server YAML, or MovingAI .map")
    p.add_argument("--out", help="output folder (default gvgraster-out/<map stem>/)")
    p.add_argument("--force", action="store_true", help="replace an output folder that holds a result")
    p.add_argument("--no-figures", action="store_true", help="write no figures")
    p.add_argument("--unknown", choices=("blocked", "free"), default="blocked",
                   help="what unknown pixels become (default blocked)")
    p.add_argument("--resolution", type=_positive_float, help="world units per pixel of a plain image (default 1)")
    p.add_argument("--origin", type=float, nargs=2, metavar=("X0", "Y0"),
                   help="world position of a plain image's lower-left corner (default 0 0)")
    p.add_argument("--max-pixels", type=_positive_int, default=100_000_000,
                   help="refuse larger images before decoding them (default 1e8)")


def _common(p):
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--debug", action="store_true", help="show tracebacks")


def _parser():
    parser = _Parser(prog="gvgraster", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"gvgraster {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    p = sub.add_parser("gvg", help="GVG and cells of a map")
    _map_options(p)
    _common(p)
    p.set_defaults(func=_cmd_gvg)
    return parser


def _out_dir(args):
    return Path(args.out) if args.out else Path("gvgraster-out") / Path(args.map).stem


def _read(args):
    from gvgraster.occupancy import read_map

    kwargs = {}
    if args.resolution is not None:
        kwargs["resolution"] = args.resolution
    if args.origin is not None:
        kwargs["origin"] = tuple(args.origin)
    try:
        return read_map(args.map, unknown=args.unknown, max_pixels=args.max_pixels, **kwargs)
    except ValueError as exc:  # flags that do not go with this map
        raise UsageError(str(exc)) from exc


def _cmd_gvg(args):
    from gvgraster._output import atomic_output_dir, check_output_dir
    from gvgraster.pipeline import build_map_gvg, gvg_summary, write_gvg_files

    progress = _Progress(args.quiet)
    out = check_output_dir(_out_dir(args), force=args.force)
    occupancy = _read(args)
    result = build_map_gvg(occupancy, progress=progress)
    progress(f"writing {out}")
    with atomic_output_dir(out, force=args.force) as tmp:
        write_gvg_files(tmp, result, figures=not args.no_figures)
    print(gvg_summary(result, Path(args.map).name))
    return 0


def main(argv=None) -> int:
    """Run the command line; returns the exit code."""
    parser = _parser()
    debug = "--debug" in (sys.argv[1:] if argv is None else argv)
    try:
        args = parser.parse_args(argv)
        return args.func(args)
    except (UsageError, GvgrasterError) as exc:
        if debug:
            traceback.print_exc()
        print(f"gvgraster: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("gvgraster: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the last line of defence
        if debug:
            traceback.print_exc()
        print(f"gvgraster: internal error: {type(exc).__name__}: {exc} (rerun with --debug "
              "for the traceback, and please report it)", file=sys.stderr)
        return 1
