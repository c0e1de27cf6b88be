"""The ``gvgraster`` command: one subcommand per job.

Exit codes: 0 success, 2 bad input or usage (one line ``gvgraster: error:
...`` on stderr, no output files), 1 internal error. ``--debug`` shows the
traceback.
"""

import argparse
import os
import re
import sys
import time
import traceback
import warnings
from pathlib import Path

from gvgraster import __version__
from gvgraster import settings as table
from gvgraster.exceptions import GvgrasterError, GvgrasterWarning

__all__ = ["main", "run"]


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
        except ValueError as exc:
            message = str(exc)
            for prefix in (f"{setting.name}: ", f"{setting.name} "):
                message = message.removeprefix(prefix)
            raise argparse.ArgumentTypeError(message) from None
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


def _as_flags(message):
    """A library message with its parameter references (```name=value```)
    written as flags: ``--name value``, ``--name`` for True, ``--no-name``
    for False."""
    flags = {s.name: s.flag for s in table.SETTINGS} | {"criterion": "--gvg", "config": "--config",
                                                        "force": "--force"}

    def flag(match):
        name, value = match.group(1), match.group(2).strip("'")
        if name not in flags:
            return match.group(0)
        if value in ("True", "False"):
            return flags[name] if value == "True" else "--no-" + flags[name][2:]
        return f"{flags[name]} {value}"
    return re.sub(r"`(\w+)=([^`]*)`", flag, message)


def _settings(args, command, *, skip=()):
    """Defaults < config file < flags (but ``skip``), every value checked."""
    given = {name: getattr(args, name, None) for name in table.names(command) if name not in skip}
    try:
        flags = table.check_all(given, command=command)
    except ValueError as exc:  # a flag's value (paths are checked here, not by argparse): named as the flag
        name = str(exc).split(" ", 1)[0].rstrip(":")
        raise UsageError(str(exc).replace(name, table.BY_NAME[name].flag, 1) if name in table.BY_NAME
                         else str(exc)) from None
    try:
        config = table.read_config(args.config, command=command) if args.config else {}
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    return table.merge(command, config, flags)


# --------------------------------------------------------------------------
# The parser


def _common(p):
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--debug", action="store_true", help="show tracebacks")


def _parser():
    parser = _Parser(prog="gvgraster", description=__doc__.splitlines()[0])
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
    from gvgraster._output import atomic_output_dir, check_output_dir
    from gvgraster.pipeline import read_occupancy

    settings = _settings(args, command)
    if check is not None:
        check(settings)
    inputs = [args.map, args.config] + [settings.get(k) for k in ("start", "density_image")]
    out = check_output_dir(_out_path(settings["out"], args.map, suffix), force=args.force, inputs=inputs)
    progress = _Progress(args.quiet)
    try:
        occupancy = read_occupancy(args.map, settings)
    except ValueError as exc:  # flags that do not go with this map
        raise UsageError(str(exc)) from exc
    output = table.names(command, groups=("output",))
    result = run(occupancy, {k: v for k, v in settings.items() if k not in output}, progress)
    progress(f"writing {out}")
    with atomic_output_dir(out, force=args.force, inputs=inputs) as tmp:
        write(tmp, result, **{k: settings[k] for k in output if k != "out"})
    print(summary(result, Path(args.map).name))
    return 0


def _cmd_gvg(args):
    from gvgraster.files import gvg_summary, write_gvg_files
    from gvgraster.pipeline import build_map_gvg

    def run(occupancy, settings, progress):
        return build_map_gvg(occupancy, criterion=settings["gvg"], min_obstacle_area=settings["min_obstacle_area"],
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
    from gvgraster.files import check_animate, cover_summary, write_cover_files
    from gvgraster.pipeline import run_cover

    return _run_job(args, "cover", suffix="",
                    run=lambda occ, settings, progress: run_cover(occ, settings, progress=progress),
                    write=write_cover_files, summary=cover_summary,
                    check=lambda settings: check_animate(settings["animate"]))


def _cmd_compare(args):
    from gvgraster.compare import compare, parse_methods
    from gvgraster.files import compare_summary, write_compare_files

    try:
        methods = parse_methods(args.methods)
    except ValueError as exc:
        raise UsageError(f"--methods: {exc}") from None
    name = Path(args.map).name
    return _run_job(args, "compare", suffix="-compare",
                    run=lambda occ, settings, progress: compare(occ, settings, methods, progress=progress),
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
        raise UsageError(str(exc)) from None
    wrong = [b for b in baselines if b not in BASELINES]
    if wrong:
        raise UsageError(f"--baselines {args.baselines}: {wrong[0]!r} is no baseline; choose among "
                         f"{', '.join(BASELINES)}")
    return lists, baselines


def _cmd_sweep(args):
    from gvgraster.files import write_sweep_summary
    from gvgraster.sweep import Bar, expand_maps, plan, run_sweep

    settings = _settings(args, "cover", skip=_SWEPT)
    lists, baselines = _sweep_lists(args, settings)
    try:
        tasks = plan(expand_maps(args.maps), lists["robots"], lists["seeds"], lists["methods"], lists["laws"],
                     baselines)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    out = _out_path(settings["out"], "sweep")
    common = {k: v for k, v in settings.items() if k not in table.names("cover", groups=("output",))}
    bar = Bar(verbose=args.verbose) if not args.quiet else None
    rows = run_sweep(tasks, common, out, scheduler=args.scheduler, workers=args.workers, keep_runs=args.keep_runs,
                     figures=args.figures, flags=True, progress=bar)
    print(f"{out}: " + write_sweep_summary(out, rows))
    return 1 if any(r["status"] != "ok" for r in rows) else 0


_SHOW_WARNING = warnings.showwarning


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """Warnings the user can act on are one line, like the errors."""
    if issubclass(category, GvgrasterWarning):
        print(f"gvgraster: warning: {_as_flags(str(message))}", file=sys.stderr)
    else:
        _SHOW_WARNING(message, category, filename, lineno, file, line)


def _no_huge_pages():
    """Ask numpy not to advise transparent huge pages for its large arrays,
    unless the user's NUMPY_MADVISE_HUGEPAGE says otherwise (numpy reads it
    when first imported, so a process that has imported it is left alone).

    The arrays of a run are mostly written once and read a few times, so
    huge pages spare little; but a fault on one zeroes 2 MB at once, and on
    a virtual machine that hands freed memory back to its host (this
    project's, at least) every such fault costs the host's too. Measured
    here: ``cover`` on nav2's 100by100_20 took 5.04-6.52 s with huge pages
    and 3.30-3.61 s without (medians of 5 interleaved in two runs; the
    system time 4-6 s against 0.6-0.8 s, the user time the same);
    ``tools/bench.py --hugepages`` times both.
    """
    if "numpy" not in sys.modules:
        os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")


def main(argv=None) -> int:
    """Run the command line; returns the exit code."""
    _no_huge_pages()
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
        print(f"gvgraster: error: {_as_flags(str(exc))}", file=sys.stderr)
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
    """The ``gvgraster`` command itself: :func:`main`, then the process ends
    at once, with its files closed and its output flushed but without
    Python's teardown of what the run made (0.2-0.25 s after a cover of
    nav2's 100by100_20, 850 MB of arrays and a networkx graph; the issue of
    speed names the teardown of large arrays as a cost)."""
    code = main()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except OSError:  # a closed pipe: nothing more can be said
        code = code or 1
    os._exit(code)
