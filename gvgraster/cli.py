"""The ``gvgraster`` command: one subcommand per job.

Exit codes: 0 success, 2 bad input or usage (one line ``gvgraster: error:
...`` on stderr, no output files), 1 internal error. ``--debug`` shows the
traceback.
"""

import argparse
import sys
import time
import traceback
import warnings
from pathlib import Path

from gvgraster import __version__
from gvgraster.exceptions import GvgrasterError, GvgrasterWarning

__all__ = ["main"]


METHODS_DEFAULT = ("gvg-paper", "gvg-ideal", "gvg-voronoi", "gvg-polish", "lloyd", "geodesic-lloyd")


#: How maps are read unless a flag or the config says otherwise.
_READ_DEFAULTS = {"unknown": "blocked", "max_pixels": 100_000_000}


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


def _number(kind, rule, accept):
    """An argparse type: a whole number (kind int) or a number, for which
    ``accept(value)`` holds; ``rule`` says what is expected."""
    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            what = "a whole number" if kind is int else "a number"
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not accept(value) or value == float("inf"):
            raise argparse.ArgumentTypeError(f"must be {rule}, got {text}")
        return value
    return parse


_positive_int = _number(int, "positive", lambda v: v > 0)
_seed = _number(int, ">= 0", lambda v: v >= 0)
_positive_float = _number(float, "a positive finite number", lambda v: v > 0)
_nonnegative_float = _number(float, "a finite number >= 0", lambda v: v >= 0)


def _map_options(p):
    p.add_argument("map", help="PNG/PGM/JPEG image, ROS map_server YAML, or MovingAI .map")
    p.add_argument("--out", help="output folder (default gvgraster-out/<map stem>/; for compare "
                                 "gvgraster-out/<map stem>-compare/)")
    p.add_argument("--force", action="store_true", help="replace an output folder that holds a result")
    p.add_argument("--no-figures", action="store_true", help="write no figures")
    p.add_argument("--unknown", choices=("blocked", "free"),
                   help=f"what unknown pixels become (default {_READ_DEFAULTS['unknown']})")
    p.add_argument("--resolution", type=_positive_float, help="world units per pixel of a plain image (default 1)")
    p.add_argument("--origin", type=float, nargs=2, metavar=("X0", "Y0"),
                   help="world position of a plain image's lower-left corner (default 0 0)")
    p.add_argument("--max-pixels", type=_positive_int,
                   help="refuse larger images before decoding them (default 1e8)")


def _gvg_options(p, *, default):
    p.add_argument("--gvg", choices=("auto", "strict"), default=None,
                   help="GVG criterion: strict = the paper's (equidistant to two distinct "
                        "obstacles); auto = also the ridges between parts of one obstacle whose "
                        f"nearest points lie apart along its boundary (default {default})")
    p.add_argument("--min-obstacle-area", type=_nonnegative_float,
                   help="remove obstacles smaller than this, in world units squared "
                        "(default 0.05 for cover, 0 for gvg)")
    p.add_argument("--spur-length", type=_nonnegative_float,
                   help="under --gvg auto, prune leaf edges shorter than this, in world units "
                        "(default 1.0)")
    p.add_argument("--robot-radius", type=_nonnegative_float,
                   help="under --gvg auto, cut leaf edges back to where they are this wide and "
                        "prune those narrower, in world units "
                        "(default 0.15 for cover, 0 for gvg)")


def _cover_options(p):
    """The flags of a cover run (also those of compare)."""
    _map_options(p)
    _gvg_options(p, default="auto")
    p.add_argument("--component", choices=("largest", "all"),
                   help="free components covered: the largest (default) or all of them, the robots "
                        "split by mass and never passed between components")
    p.add_argument("--no-merge", action="store_true",
                   help="keep every GVG cell instead of merging those whose share of the robots is below "
                        "one (with fewer robots than cells, an error)")
    p.add_argument("--config", help="TOML file of settings (flags override it)")
    p.add_argument("--robots", type=_positive_int, help="number of robots (default 20)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--density", help="density phi in world x, y, e.g. '1e-8*((x-186)**2+(y-86)**2)' "
                                         "(default uniform)")
    group.add_argument("--density-image", help="grey image of the map's size: phi = value / max value")
    p.add_argument("--seed", type=_seed, help="seed of every random choice (default 0)")
    p.add_argument("--steps", type=_positive_int, help="most coverage steps (default 400)")
    p.add_argument("--gain", type=_positive_float, help="controller gain k_g (default 0.1, the paper's)")
    p.add_argument("--dt", type=_positive_float, help="time step of the controller (default 1)")
    p.add_argument("--rounds", type=_positive_int, help="rounds of Algorithm 2 (default 80)")
    p.add_argument("--start", help="CSV of initial robot positions x,y in world units (default: "
                                   "uniformly random free pixels)")


def _common(p):
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--debug", action="store_true", help="show tracebacks")


def _parser():
    parser = _Parser(prog="gvgraster", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"gvgraster {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    p = sub.add_parser("gvg", help="GVG and cells of a map")
    _map_options(p)
    _gvg_options(p, default="strict")
    _common(p)
    p.set_defaults(func=_cmd_gvg)

    p = sub.add_parser("balance", help="allocate robots over an abstract cell graph (JSON)")
    p.add_argument("graph", help='JSON {"cells": [{"id", "mass", "initial"}], "adjacency": [[id, id], ...]}')
    p.add_argument("--robots", type=_positive_int,
                   help="number of robots; must equal the sum of the initial counts (default: that sum)")
    p.add_argument("--method", choices=("paper", "ideal"), default="paper",
                   help="paper: Algorithms 1 and 2; ideal: then relay robots to the ideal configuration")
    p.add_argument("--seed", type=_seed, default=0, help="seed of every random tie-break (default 0)")
    p.add_argument("--rounds", type=_positive_int, default=80,
                   help="rounds of Algorithm 2 before it runs on until balanced (default 80, the paper's)")
    _common(p)
    p.set_defaults(func=_cmd_balance)

    p = sub.add_parser("cover", help="the whole method: GVG, cells, balancing, transfers, coverage")
    _cover_options(p)
    p.add_argument("--method", choices=("paper", "ideal"),
                   help="balancing: paper = Algorithms 1 and 2; ideal = then relay robots to the ideal "
                        "configuration (default)")
    p.add_argument("--law", choices=("voronoi", "centroid", "rewritten"),
                   help="controller in each cell: voronoi = geodesic Lloyd inside the cell (default); "
                        "centroid = Eq. (5), a pull to each region's mass centre along the edge; "
                        "rewritten = the paper's rewritten form, whose cost H can rise")
    p.add_argument("--polish", action=argparse.BooleanOptionalAction, default=None,
                   help="after the cells' coverage, geodesic Lloyd over all covered pixels, robots free "
                        "to change cells (default on; the paper's method is --no-polish)")
    _common(p)
    p.set_defaults(func=_cmd_cover)

    p = sub.add_parser("compare", help="every method and the Lloyd baselines from the same start, by J")
    _cover_options(p)
    p.add_argument("--methods", default=",".join(METHODS_DEFAULT),
                   help=f"comma-separated methods (default {','.join(METHODS_DEFAULT)})")
    _common(p)
    p.set_defaults(func=_cmd_compare)
    return parser


def _out_dir(args):
    return _out_path(args.out, args.map)


def _out_path(out, map_path):
    if out is None:
        return Path("gvgraster-out") / Path(map_path).stem
    if not str(out).strip():
        raise UsageError("--out is empty; name a folder, or leave --out out for gvgraster-out/<map>")
    return Path(out)


def _read(args):
    from gvgraster.occupancy import read_map

    kwargs = {}
    if args.resolution is not None:
        kwargs["resolution"] = args.resolution
    if args.origin is not None:
        kwargs["origin"] = tuple(args.origin)
    try:
        return read_map(args.map, unknown=args.unknown or _READ_DEFAULTS["unknown"],
                        max_pixels=args.max_pixels or _READ_DEFAULTS["max_pixels"], **kwargs)
    except ValueError as exc:  # flags that do not go with this map
        raise UsageError(str(exc)) from exc


def _cmd_gvg(args):
    from gvgraster._output import atomic_output_dir, check_output_dir
    from gvgraster.pipeline import build_map_gvg, gvg_summary, write_gvg_files

    progress = _Progress(args.quiet)
    inputs = [args.map]
    out = check_output_dir(_out_dir(args), force=args.force, inputs=inputs)
    occupancy = _read(args)
    result = build_map_gvg(occupancy, criterion=args.gvg or "strict",
                           min_obstacle_area=args.min_obstacle_area or 0.0,
                           spur_length=1.0 if args.spur_length is None else args.spur_length,
                           robot_radius=args.robot_radius or 0.0, connected=False, progress=progress)
    progress(f"writing {out}")
    with atomic_output_dir(out, force=args.force, inputs=inputs) as tmp:
        write_gvg_files(tmp, result, figures=not args.no_figures)
    print(gvg_summary(result, Path(args.map).name))
    return 0


def _cmd_balance(args):
    import json

    from gvgraster.balance import allocation_to_dict, balance, load_cell_graph

    ids, masses, initial, graph = load_cell_graph(args.graph)
    total = int(initial.sum())
    if args.robots is not None and args.robots != total:
        raise UsageError(f"--robots {args.robots} but the initial counts in {args.graph} sum to "
                         f"{total}; make them agree")
    alloc = balance(masses, graph, initial, method=args.method, rounds2=args.rounds, rng=args.seed)
    print(json.dumps(allocation_to_dict(alloc, ids), indent=1))
    return 0


_CONFIG_TYPES = {
    "robots": _positive_int, "steps": _positive_int, "rounds": _positive_int, "seed": _seed,
    "gain": _positive_float, "dt": _positive_float, "density": str, "density_image": str,
    "start": str, "method": str, "law": str, "component": str, "unknown": str, "resolution": _positive_float,
    "out": str, "figures": bool, "max_pixels": _positive_int, "gvg": str, "merge": bool,
    "polish": bool,
    "min_obstacle_area": _nonnegative_float, "spur_length": _nonnegative_float,
    "robot_radius": _nonnegative_float,
}
_PATH_KEYS = ("density_image", "start", "out")


def _read_config(path):
    """Settings from a TOML file; paths in it are relative to its folder."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise UsageError(f"cannot read --config {path}: {exc.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UsageError(f"--config {path} is not valid TOML: {exc}") from None
    settings = {}
    for key, value in data.items():
        name = key.replace("-", "_")
        if name == "origin":
            if not (isinstance(value, list) and len(value) == 2
                    and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
                raise UsageError(f"--config {path}: origin must be two numbers [x0, y0]")
            settings[name] = [float(v) for v in value]
            continue
        if name not in _CONFIG_TYPES:
            known = ", ".join(sorted(_CONFIG_TYPES) + ["origin"])
            raise UsageError(f"--config {path}: unknown setting {key!r}; known: {known}")
        kind = _CONFIG_TYPES[name]
        if kind is bool:
            if not isinstance(value, bool):
                raise UsageError(f"--config {path}: {key} must be true or false, got {value!r}")
        elif kind is str:
            if not isinstance(value, str):
                raise UsageError(f"--config {path}: {key} must be a string, got {value!r}")
            if name in _PATH_KEYS:
                value = str(path.parent / value)
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise UsageError(f"--config {path}: {key} must be a number, got {value!r}")
            try:
                value = kind(str(value))
            except argparse.ArgumentTypeError as exc:
                raise UsageError(f"--config {path}: {key} {exc}") from None
        settings[name] = value
    if "method" in settings and settings["method"] not in ("paper", "ideal"):
        raise UsageError(f"--config {path}: method must be 'paper' or 'ideal', got {settings['method']!r}")
    if "gvg" in settings and settings["gvg"] not in ("auto", "strict"):
        raise UsageError(f"--config {path}: gvg must be 'auto' or 'strict'")
    if "component" in settings and settings["component"] not in ("largest", "all"):
        raise UsageError(f"--config {path}: component must be 'largest' or 'all'")
    if "law" in settings and settings["law"] not in ("centroid", "rewritten", "voronoi"):
        raise UsageError(f"--config {path}: law must be 'centroid', 'rewritten' or 'voronoi'")
    if "unknown" in settings and settings["unknown"] not in ("blocked", "free"):
        raise UsageError(f"--config {path}: unknown must be 'blocked' or 'free'")
    if "density" in settings and "density_image" in settings:
        raise UsageError(f"--config {path}: give density or density_image, not both")
    return settings


def _cover_settings(args):
    """Defaults < config file < flags."""
    from gvgraster.simulate import DEFAULTS

    settings = dict(DEFAULTS, **_READ_DEFAULTS, resolution=None, origin=None, out=None, figures=True)
    if args.config:
        config = _read_config(args.config)
        if ("density" in config or "density_image" in config) and (args.density or args.density_image):
            config.pop("density", None)
            config.pop("density_image", None)
        settings.update(config)
    flags = {k: getattr(args, k) for k in settings if getattr(args, k, None) is not None}
    if args.no_figures:
        flags["figures"] = False
    if args.no_merge:
        flags["merge"] = False
    settings.update(flags)
    return settings


def _run_job(args, *, suffix, run, write, summary):
    """A cover-like job: settings (defaults < config < flags), the output
    folder checked before any work, the map read, ``run(occupancy,
    settings, progress)``, its files written into a folder that appears
    whole, and its summary line printed."""
    from gvgraster._output import atomic_output_dir, check_output_dir
    from gvgraster.simulate import DEFAULTS

    settings = _cover_settings(args)
    args.unknown, args.max_pixels = settings["unknown"], settings["max_pixels"]
    args.resolution, args.origin = settings["resolution"], settings["origin"]
    out = settings["out"]
    if out is None:
        out = Path("gvgraster-out") / f"{Path(args.map).stem}{suffix}"
    inputs = [args.map, args.config, settings["start"], settings["density_image"]]
    out = check_output_dir(_out_path(out, args.map), force=args.force, inputs=inputs)
    progress = _Progress(args.quiet)
    occupancy = _read(args)
    result = run(occupancy, {k: settings[k] for k in DEFAULTS}, progress)
    progress(f"writing {out}")
    with atomic_output_dir(out, force=args.force, inputs=inputs) as tmp:
        write(tmp, result, figures=settings["figures"])
    print(summary(result, Path(args.map).name))
    return 0


def _cmd_cover(args):
    from gvgraster.simulate import cover_summary, run_cover, write_cover_files

    return _run_job(args, suffix="", run=lambda occ, settings, progress: run_cover(occ, settings, progress=progress),
                    write=write_cover_files, summary=cover_summary)


def _cmd_compare(args):
    from gvgraster.compare import compare, compare_summary, parse_methods, write_compare_files

    try:
        methods = parse_methods(args.methods)
    except ValueError as exc:
        raise UsageError(f"--methods: {exc}") from None
    name = Path(args.map).name
    return _run_job(args, suffix="-compare",
                    run=lambda occ, settings, progress: compare(occ, settings, methods, progress=progress),
                    write=lambda folder, result, figures: write_compare_files(folder, result, name,
                                                                              figures=figures),
                    summary=compare_summary)


_SHOW_WARNING = warnings.showwarning


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """Warnings the user can act on are one line, like the errors."""
    if issubclass(category, GvgrasterWarning):
        print(f"gvgraster: warning: {message}", file=sys.stderr)
    else:
        _SHOW_WARNING(message, category, filename, lineno, file, line)


def main(argv=None) -> int:
    """Run the command line; returns the exit code."""
    parser = _parser()
    debug = "--debug" in (sys.argv[1:] if argv is None else argv)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always", GvgrasterWarning)  # shown, never raised
            warnings.showwarning = _show_warning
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
