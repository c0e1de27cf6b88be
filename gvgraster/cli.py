"""The ``gvgraster`` command: one subcommand per job.

Exit codes: 0 success, 2 bad input or usage (one line ``gvgraster: error:
...`` on stderr, no output files), 1 internal error. ``--debug`` shows the
traceback.
"""

import argparse
import math
import os
import sys
import time
import traceback
import warnings
from pathlib import Path

from gvgraster import __version__
from gvgraster import settings as table
from gvgraster.exceptions import GvgrasterError, GvgrasterWarning, SettingError

__all__ = ["main", "run"]

#: The command's one-line description (its --help; not the docstring, which -OO drops).
DESCRIPTION = "The ``gvgraster`` command: one subcommand per job."


METHODS_DEFAULT = ("gvg-paper", "gvg-ideal", "gvg-voronoi", "gvg-polish", "lloyd", "geodesic-lloyd")

#: compare sets these per method; they are no flags of its own.
_PER_METHOD = ("method", "law", "polish")
#: sweep takes lists of these.
_SWEPT = ("robots", "seed", "method", "law")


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


# --------------------------------------------------------------------------
# Flags from the settings table


def _type(setting):
    """An argparse type: the setting's parser, its errors argparse's."""
    def parse(text):
        try:
            return setting.parse(text)
        except SettingError as exc:  # argparse names the flag itself
            message = exc.worded(lambda param: "" if param.name == setting.name else table.flag_word(param, _FLAGS))
            raise argparse.ArgumentTypeError(message.removeprefix(":").strip()) from None
    return parse


def _help(setting, command):
    """The flag's help: the table's words (argparse formats them, so a % is
    doubled) and the command's default."""
    default = setting.default_for(command)
    if default is None:
        return setting.help.replace("%", "%%")
    if setting.kind == "bool":
        shown = "on" if default else "off"
    elif isinstance(default, (int, float)):
        shown = f"{default:g}" if setting.kind == "float" else str(default)
        shown += f" {setting.unit}" if setting.unit else ""
    else:
        shown = default
    return f"{setting.help} (default {shown})".replace("%", "%%")


def _setting_flags(p, command, *, skip=()):
    """A flag for every setting of ``command`` in the table (but ``skip``);
    a flag left out is None, so that the config and the defaults apply."""
    shown = [s for s in table.SETTINGS if command in s.commands and s.name not in skip]
    names = {s.name for s in shown}
    exclusive = {}
    for group in table.EXCLUSIVE:  # a group only where the command has its flags (argparse fails on an empty one)
        if names.intersection(group):
            exclusive |= dict.fromkeys(group, p.add_mutually_exclusive_group())
    for s in shown:
        kwargs = {"default": None, "help": _help(s, command)}
        if s.kind == "bool":
            kwargs["action"] = argparse.BooleanOptionalAction
        elif s.kind == "choice":
            kwargs["choices"] = s.choices
            if s.const is not None:  # the flag alone means const
                kwargs.update(nargs="?", const=s.const)
        elif s.kind != "path":  # paths are checked with the config's, in _settings
            kwargs["type"] = _type(s)
        if s.kind == "pair":
            kwargs.update(nargs=2, metavar=("X0", "Y0"))
        exclusive.get(s.name, p).add_argument(s.flag, **kwargs)
    p.add_argument("--config", help="TOML file of settings, keys as the flags' names (flags override it)")
    p.add_argument("--force", action="store_true", help="replace an output folder that holds a result")


#: The command's arguments that are no settings, as messages may name them.
_FLAGS = {"config": "--config", "force": "--force", "scheduler": "--scheduler", "connect_timeout": "--connect-timeout"}


def _seconds(text):
    """An argparse type: a positive finite number of seconds."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text!r}")
    return value


def _worded(message) -> str:
    """A library error's or warning's message with its parameters written
    as this command's flags (:func:`gvgraster.settings.flag_word`)."""
    if isinstance(message, (GvgrasterError, GvgrasterWarning)):
        return message.worded(lambda param: table.flag_word(param, _FLAGS))
    return str(message)


def _settings(args, command, *, skip=()):
    """Defaults < config file < flags (but ``skip``), every value checked."""
    given = {name: getattr(args, name, None) for name in table.names(command) if name not in skip}
    try:  # a flag's value (paths are checked here, not by argparse)
        flags = table.check_all(given, command=command)
        config = table.read_config(args.config, command=command) if args.config else {}
    except SettingError as exc:
        raise UsageError(_worded(exc)) from None
    return table.merge(command, config, flags)


# --------------------------------------------------------------------------
# The parser


def _common(p):
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--debug", action="store_true", help="show tracebacks")


def _parser():
    parser = _Parser(prog="gvgraster", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"gvgraster {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    p = sub.add_parser("gvg", help="GVG and cells of a map")
    p.add_argument("map", help="PNG/PGM/JPEG image, ROS map_server YAML, or MovingAI .map")
    _setting_flags(p, "gvg")
    _common(p)
    p.set_defaults(func=_cmd_gvg)

    p = sub.add_parser("balance", help="allocate robots over an abstract cell graph (JSON)")
    p.add_argument("graph", help='JSON {"cells": [{"id", "mass", "initial"}], "adjacency": [[id, id], ...]}')
    p.add_argument("--robots", type=_type(table.BY_NAME["robots"]),
                   help="number of robots; must equal the sum of the initial counts (default: that sum)")
    p.add_argument("--method", choices=table.BY_NAME["method"].choices, default="paper",
                   help="paper: Algorithms 1 and 2; ideal: then relay robots to the ideal configuration "
                        "(default paper)")
    p.add_argument("--seed", type=_type(table.BY_NAME["seed"]), default=0,
                   help="seed of every random tie-break (default 0)")
    p.add_argument("--rounds", type=_type(table.BY_NAME["rounds"]), default=80,
                   help="rounds of Algorithm 2 before it runs on until balanced (default 80, the paper's)")
    _common(p)
    p.set_defaults(func=_cmd_balance)

    p = sub.add_parser("cover", help="the whole method: GVG, cells, balancing, transfers, coverage")
    p.add_argument("map", help="PNG/PGM/JPEG image, ROS map_server YAML, or MovingAI .map")
    _setting_flags(p, "cover")
    _common(p)
    p.set_defaults(func=_cmd_cover)

    p = sub.add_parser("compare", help="every method and the Lloyd baselines from the same start, by J")
    p.add_argument("map", help="PNG/PGM/JPEG image, ROS map_server YAML, or MovingAI .map")
    _setting_flags(p, "compare", skip=_PER_METHOD)
    p.add_argument("--methods", default=",".join(METHODS_DEFAULT),
                   help=f"comma-separated methods (default {','.join(METHODS_DEFAULT)})")
    _common(p)
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser("sweep", help="many maps x robots x seeds x methods x laws, one results table (Dask)")
    p.add_argument("maps", nargs="+", metavar="MAP", help="map files, folders of maps, or globs")
    p.add_argument("--robots", help="comma-separated robot counts (default 20)")
    p.add_argument("--seed", help="comma-separated seeds; a:b is range(a, b) (default 0)")
    p.add_argument("--method", help="comma-separated balancing methods, paper and ideal (default ideal)")
    p.add_argument("--law", help="comma-separated in-cell laws, voronoi, centroid and rewritten (default voronoi)")
    p.add_argument("--baselines", help="comma-separated baselines lloyd, geodesic-lloyd: extra rows, method = "
                                       "the baseline's name")
    _setting_flags(p, "cover", skip=_SWEPT + ("figures", "animate"))
    p.add_argument("--scheduler", default="local",
                   help="local (a LocalCluster of --workers processes), none (in this process, one run after "
                        "another) or a scheduler's address such as tcp://host:8786 (default local)")
    p.add_argument("--workers", type=_type(table.BY_NAME["robots"]),
                   help="processes of the local cluster (default: the number of cores)")
    p.add_argument("--connect-timeout", type=_seconds, default=10.0, metavar="SECONDS",
                   help="how long to wait for the scheduler at --scheduler ADDRESS (default 10)")
    p.add_argument("--keep-runs", action="store_true", help="write each run's files to DIR/runs/<run>/")
    p.add_argument("--figures", action="store_true", help="with --keep-runs, also each run's figures")
    p.add_argument("--verbose", action="store_true", help="a line per finished run")
    _common(p)
    p.set_defaults(func=_cmd_sweep)
    return parser


# --------------------------------------------------------------------------
# The jobs


def _out_path(out, map_path, suffix=""):
    return Path("gvgraster-out") / f"{Path(map_path).stem}{suffix}" if out is None else Path(out)


def _run_job(args, command, *, suffix, run, write, summary, check=None):
    """A job: settings (defaults < config < flags), ``check(settings)`` and
    the output folder checked before any work, the map read,
    ``run(occupancy, settings, progress)``, its files written by
    ``write(folder, result, **output settings but out)`` into a folder that
    appears whole, and its summary line printed."""
    from gvgraster.io.inputs import read_occupancy
    from gvgraster.io.output import atomic_output_dir, check_output_dir

    settings = _settings(args, command)
    if check is not None:
        check(settings)
    inputs = [args.map, args.config] + [settings.get(k) for k in ("start", "density_image")]
    out = check_output_dir(_out_path(settings["out"], args.map, suffix), force=args.force, inputs=inputs)
    progress = _Progress(args.quiet)
    try:
        occupancy = read_occupancy(args.map, settings)
    except ValueError as exc:  # flags that do not go with this map
        raise UsageError(_worded(exc)) from exc
    output = table.names(command, groups=("output",))
    result = run(occupancy, {k: v for k, v in settings.items() if k not in output}, progress)
    progress(f"writing {out}")
    with atomic_output_dir(out, force=args.force, inputs=inputs) as tmp:
        write(tmp, result, **{k: settings[k] for k in output if k != "out"})
    print(summary(result, Path(args.map).name))
    return 0


def _cmd_gvg(args):
    from gvgraster.pipeline import build_map_gvg
    from gvgraster.results import gvg_summary, write_gvg_files

    def run(occupancy, settings, progress):
        return build_map_gvg(occupancy, gvg=settings["gvg"], min_obstacle_area=settings["min_obstacle_area"],
                             spur_length=settings["spur_length"], robot_radius=settings["robot_radius"],
                             connected=False, progress=progress)

    return _run_job(args, "gvg", suffix="", run=run, write=write_gvg_files, summary=gvg_summary)


def _cmd_balance(args):
    import json

    from gvgraster.balance import allocate, allocation_to_dict, load_cell_graph

    ids, masses, initial, graph = load_cell_graph(args.graph)
    total = int(initial.sum())
    if args.robots is not None and args.robots != total:
        raise UsageError(f"--robots {args.robots} but the initial counts in {args.graph} sum to "
                         f"{total}; make them agree")
    alloc = allocate(masses, graph, initial, method=args.method, rounds2=args.rounds, rng=args.seed)
    print(json.dumps(allocation_to_dict(alloc, ids), indent=1))
    return 0


def _cmd_cover(args):
    from gvgraster.io.inputs import read_inputs
    from gvgraster.pipeline import run_cover
    from gvgraster.results import check_animate, cover_summary, write_cover_files

    return _run_job(args, "cover", suffix="",
                    run=lambda occ, settings, progress: run_cover(occ, settings, progress=progress,
                                                                  **read_inputs(settings, occ.free.shape)),
                    write=write_cover_files, summary=cover_summary,
                    check=lambda settings: check_animate(settings["animate"]))


def _cmd_compare(args):
    from gvgraster.compare import compare, parse_methods
    from gvgraster.io.inputs import read_inputs
    from gvgraster.results import compare_summary, write_compare_files

    try:
        methods = parse_methods(args.methods)
    except ValueError as exc:
        raise UsageError(f"--methods: {exc}") from None
    name = Path(args.map).name
    return _run_job(args, "compare", suffix="-compare",
                    run=lambda occ, settings, progress: compare(occ, settings, methods, progress=progress,
                                                                **read_inputs(settings, occ.free.shape)),
                    write=lambda folder, result, figures: write_compare_files(folder, result, name,
                                                                              figures=figures),
                    summary=compare_summary)


def _sweep_lists(args, settings):
    """The swept lists: from the flags, else the config's or the default value."""
    from gvgraster.sweep import BASELINES, parse_list, parse_seeds

    def listed(name, parse):
        text = getattr(args, name)
        return [settings[name]] if text is None else parse(text)

    try:
        lists = {"robots": listed("robots", lambda t: parse_list(t, table.BY_NAME["robots"].parse, name="robots")),
                 "seeds": listed("seed", parse_seeds),
                 "methods": listed("method", lambda t: parse_list(t, table.BY_NAME["method"].check, name="method")),
                 "laws": listed("law", lambda t: parse_list(t, table.BY_NAME["law"].check, name="law"))}
        baselines = parse_list(args.baselines, name="baselines") if args.baselines else []
    except ValueError as exc:
        raise UsageError(_worded(exc)) from None
    wrong = [b for b in baselines if b not in BASELINES]
    if wrong:
        raise UsageError(f"--baselines {args.baselines}: {wrong[0]!r} is no baseline; choose among "
                         f"{', '.join(BASELINES)}")
    return lists, baselines


def _cmd_sweep(args):
    from gvgraster.results import write_sweep_summary
    from gvgraster.sweep import Bar, expand_maps, plan, run_sweep

    settings = _settings(args, "cover", skip=_SWEPT)
    lists, baselines = _sweep_lists(args, settings)
    try:
        tasks = plan(expand_maps(args.maps), lists["robots"], lists["seeds"], lists["methods"], lists["laws"],
                     baselines)
    except ValueError as exc:
        raise UsageError(_worded(exc)) from None
    out = _out_path(settings["out"], "sweep")
    common = {k: v for k, v in settings.items() if k not in table.names("cover", groups=("output",))}
    bar = Bar(verbose=args.verbose) if not args.quiet else None
    rows = run_sweep(tasks, common, out, scheduler=args.scheduler, workers=args.workers, keep_runs=args.keep_runs,
                     figures=args.figures, connect_timeout=args.connect_timeout, progress=bar)
    print(f"{out}: " + write_sweep_summary(out, rows))
    return 1 if any(r["status"] != "ok" for r in rows) else 0


_SHOW_WARNING = warnings.showwarning


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """Warnings the user can act on are one line, like the errors."""
    if issubclass(category, GvgrasterWarning):
        print(f"gvgraster: warning: {_worded(message)}", file=sys.stderr)
    else:
        _SHOW_WARNING(message, category, filename, lineno, file, line)


def main(argv=None) -> int:
    """Run the command line on ``argv`` (default ``sys.argv[1:]``); returns
    the exit code. Leaves the process as it found it: no environment
    variable set, the warnings' filters and display restored, and the
    interpreter to end as usual."""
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
        print(f"gvgraster: error: {_worded(exc)}", file=sys.stderr)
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


def run() -> None:
    """The ``gvgraster`` console script (and ``python -m gvgraster``): the
    process is the command's own, so it is tuned for one run and ended
    without Python's teardown (docs/performance.md has the measurements).

    * Numpy is asked not to advise transparent huge pages for its large
      arrays (``NUMPY_MADVISE_HUGEPAGE=0``, which numpy reads when first
      imported), unless the user's environment sets it: the arrays of a
      run are mostly written once and read a few times, and a fault on a
      huge page zeroes 2 MB at once.
    * After :func:`main`, the output is flushed and the process ends at once
      (``os._exit``), without freeing what the run made. Atexit handlers do
      not run; :func:`main` called from Python runs them as usual.
    """
    if "numpy" not in sys.modules:
        os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")
    code = main()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except OSError:  # a closed pipe: nothing more can be said
        code = code or 1
    os._exit(code)
