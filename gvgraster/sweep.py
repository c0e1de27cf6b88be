"""``gvgraster sweep``: many maps x settings x seeds, one results table.

A sweep is the cross product of its maps and of its lists of robot counts,
seeds, balancing methods and in-cell laws (and, with ``baselines``, one row
per map, robot count, seed and baseline). Every combination is one
:func:`run_one` task with its own seed, so the results depend neither on
the engine nor on the order in which runs finish:

``"none"``
    In this process, one run after another (debugging, and the tests'
    reference).
``"local"``
    A ``dask.distributed.LocalCluster`` of ``workers`` processes with one
    thread each.
an address (``tcp://host:8786``)
    An existing Dask scheduler, whose workers have the same gvgraster
    installed and see the maps at the same paths.

Rows go to ``sweep.csv`` as runs finish (one line each, flushed), so a crash
or Ctrl-C keeps every finished row; ``sweep.parquet`` is rewritten from them
every few seconds, and both are written whole and sorted when the sweep ends
(or is interrupted). A sweep run again
into the same folder skips the rows it holds. ``sweep.json`` records the
sweep's settings; another sweep is refused in that folder.
"""

from __future__ import annotations

import csv
import glob
import json
import math
import os
import socket
import sys
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from gvgraster.exceptions import GvgrasterError, OutputError, Param, SchedulerError, SettingError
from gvgraster.settings import flag_word

__all__ = ["COLUMNS", "Task", "expand_maps", "parse_list", "parse_seeds", "plan", "run_one", "run_sweep"]

#: The columns of sweep.csv and sweep.parquet, in order.
#: ``method`` and ``law`` are a cover run's balancing and in-cell law ("" in
#: a baseline's row), ``baseline`` a baseline's name ("" in a cover run's);
#: ``gvg_edges`` counts the map's GVG edges, ``cells`` the cells a cover
#: run's robots cover (after merging; none in a baseline's row).
COLUMNS = ("map", "robots", "seed", "method", "law", "baseline", "status", "error", "J_start", "J_final", "H_start",
           "H_final", "S_final", "S_ideal", "gvg_edges", "cells", "steps", "seconds")
_KEY = ("map", "robots", "seed", "method", "law", "baseline")
_NUMBERS = {"robots": int, "seed": int, "gvg_edges": int, "cells": int, "steps": int}
_TEXT = ("map", "method", "law", "baseline", "status", "error")
_MAP_SUFFIXES = {".png", ".pgm", ".ppm", ".pbm", ".jpg", ".jpeg", ".bmp", ".yaml", ".yml", ".map"}
BASELINES = ("lloyd", "geodesic-lloyd")


@dataclass(frozen=True)
class Task:
    """One run of a sweep: a map, a robot count, a seed, and a cover run's
    balancing method and law, or a baseline (method and law "")."""

    map: str
    robots: int
    seed: int
    method: str
    law: str
    baseline: str = ""

    @property
    def key(self) -> tuple:
        return (self.map, self.robots, self.seed, self.method, self.law, self.baseline)

    @property
    def name(self) -> str:
        """The folder of its run under ``runs/``."""
        what = self.baseline or f"{self.method}-{self.law}"
        return f"{Path(self.map).stem}-r{self.robots}-s{self.seed}-{what}"


# --------------------------------------------------------------------------
# What to run


def parse_list(text: str, kind: Callable = str, *, name: str = "list") -> list:
    """A comma-separated list (``"10,20"``), each item converted by ``kind``."""
    items = [item.strip() for item in str(text).split(",") if item.strip()]
    if not items:
        raise SettingError(Param(name, text), " names nothing; give a comma-separated list")
    try:
        return list(dict.fromkeys(kind(item) for item in items))
    except ValueError as exc:
        raise SettingError(Param(name, text), f": {exc}") from None


def parse_seeds(text: str) -> list[int]:
    """Seeds: a comma-separated list, where ``a:b`` stands for range(a, b)."""
    seeds: list[int] = []
    for item in parse_list(text, name="seed"):
        try:
            if ":" in item:
                a, b = (int(part) for part in item.split(":"))
                if b <= a:
                    raise ValueError(f"{item} is an empty range")
                seeds.extend(range(a, b))
            else:
                seeds.append(int(item))
        except ValueError as exc:
            raise SettingError(Param("seed", text), f": {exc}") from None
    if min(seeds) < 0:
        raise SettingError(Param("seed", text), ": seeds must be >= 0")
    return list(dict.fromkeys(seeds))


def expand_maps(items: Iterable[str]) -> list[str]:
    """Map files from files, folders and globs, in sorted order. A folder
    gives its map files, less the images that a ROS YAML beside them names."""
    out: list[str] = []
    for item in items:
        path = Path(item)
        if path.is_dir():
            out.extend(_maps_in(path))
        elif path.exists():
            out.append(str(path))
        else:
            found = sorted(glob.glob(item, recursive=True))
            if not found:
                raise ValueError(f"no map matches {item!r}; name a file, a folder or a glob")
            out.extend(found)
    return list(dict.fromkeys(out))


def _maps_in(folder):
    import yaml

    files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in _MAP_SUFFIXES)
    named = set()
    for p in files:
        if p.suffix.lower() in (".yaml", ".yml"):
            try:
                doc = yaml.safe_load(p.read_text(encoding="utf-8"))
                named.add((folder / str(doc["image"])).resolve())
            except Exception:  # noqa: BLE001 - an unreadable YAML is a map that fails in its run
                pass
    return [str(p) for p in files if p.resolve() not in named]


def plan(maps: Sequence[str], robots: Sequence[int], seeds: Sequence[int], methods: Sequence[str],
         laws: Sequence[str], baselines: Sequence[str] = ()) -> list[Task]:
    """Every task of the sweep, in the order of the table."""
    tasks = [Task(m, r, s, method, law) for m in maps for r in robots for s in seeds
             for method in methods for law in laws]
    tasks += [Task(m, r, s, "", "", b) for m in maps for r in robots for s in seeds for b in baselines]
    names: dict[str, str] = {}
    for task in tasks:
        other = names.setdefault(task.name, task.map)
        if other != task.map:
            raise ValueError(f"{other} and {task.map} share the name {Path(task.map).stem!r}; "
                             "sweep maps of distinct file names")
    return tasks


# --------------------------------------------------------------------------
# One run


def run_one(task: Task, settings: dict, run_dir: str | None = None, figures: bool = False) -> dict:
    """Run one task and return its row; an error becomes an error row with
    its one-line message (naming the command's flags, as the rest of the
    sweep's table is the command's). With
    ``run_dir``, the run's files are written there (replacing what a lost
    earlier attempt left)."""
    t = time.perf_counter()
    row: dict = dict(zip(_KEY, task.key), status="ok", error="")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a run's warnings are its own; the row has the result
            row.update(_baseline(task, settings) if task.baseline else
                       _cover(task, settings, run_dir, figures))
    except (GvgrasterError, ValueError, OSError) as exc:
        row.update(status="error", error=_one_line(exc))
    except Exception as exc:  # noqa: BLE001 - one bad run must not end the sweep
        row.update(status="error", error=_one_line(exc, internal=True))
    row["seconds"] = round(time.perf_counter() - t, 4)
    return row


def _one_line(exc, internal=False):
    text = exc.worded(flag_word) if isinstance(exc, GvgrasterError) else str(exc)
    text = " ".join(text.split())
    return f"internal error: {type(exc).__name__}: {text}" if internal else text


def _settings_of(task, settings):
    return {**settings, "robots": task.robots, "seed": task.seed}


class _Scenes:
    """The scene of the map a worker process ran last, whose map's work
    (the GVG, the cells, the density, the C-space, the coarse graphs: see
    :func:`gvgraster.pipeline.prepare`'s ``like``) the next runs on the same
    map and map settings share; one map's at a time, so that a worker's
    memory stays that of one run. A sweep plans a map's tasks together, and
    Dask runs a worker's tasks one after another (one thread each).
    ``keep`` is what the runs on the scene keep for each other for their
    merged cells (:func:`gvgraster.pipeline.run_cover`'s ``keep``), those of
    the last run's cells only."""

    def __init__(self):
        self.key, self.scene, self.built, self.keep = None, None, 0, {}

    def prepare(self, task, values):
        """The occupancy of ``task``'s map and a scene of it for ``values``,
        made from the kept scene's map work where it is the same map's."""
        from gvgraster.io.inputs import read_inputs, read_occupancy
        from gvgraster.pipeline import prepare, run_settings

        values = run_settings(values)
        key = (task.map,) + tuple(repr(values[name]) for name in _MAP_SETTINGS)
        if key != self.key:
            self.key, self.scene, self.keep = None, None, {}  # another map's work let go before this one's is done
        like = self.scene
        occupancy = read_occupancy(task.map, values) if like is None else like.map_gvg.occupancy
        scene = prepare(occupancy, values, like=like, **read_inputs(values, occupancy.free.shape))
        self.built += like is None
        self.key, self.scene = key, scene
        return occupancy, scene


def _threads():
    """The threads a run may use: those of the Dask worker it runs on (one
    each, as the sweep's LocalCluster and the README's workers have them),
    else the two of a cover run."""
    try:
        from distributed import get_worker

        return max(1, min(2, get_worker().state.nthreads))
    except (ImportError, ValueError):  # not on a worker
        return 2


#: What a run's map work depends on besides the map: reading it, its GVG, the density.
_MAP_SETTINGS = ("unknown", "max_pixels", "resolution", "origin", "gvg", "min_obstacle_area", "spur_length",
                 "robot_radius", "component", "density", "density_image")
#: This process's (a worker's) kept scene.
_SCENES = _Scenes()


def _cover(task, settings, run_dir, figures):
    from gvgraster.pipeline import run_cover
    from gvgraster.results import write_cover_files

    values = {**_settings_of(task, settings), "method": task.method, "law": task.law}
    occupancy, scene = _SCENES.prepare(task, values)
    run = run_cover(occupancy, values, scene=scene, threads=_threads(), keep=_SCENES.keep,
                    balanced_J=run_dir is not None)
    cells = run.group.tobytes()  # what run_cover keeps them under
    _SCENES.keep = {cells: _SCENES.keep[cells]}  # the last run's cells' only
    if run_dir is not None:
        from gvgraster.io.output import atomic_output_dir

        with atomic_output_dir(run_dir, force=True, inputs=[task.map]) as tmp:
            write_cover_files(tmp, run, figures=figures)
    a, cost = run.allocation, run.coverage.cost
    return {"J_start": run.J["start"], "J_final": run.J["final"], "H_start": float(cost[0]),
            "H_final": float(cost[-1]), "S_final": float(a.S_final), "S_ideal": float(a.S_ideal),
            "gvg_edges": run.gvg.n_edges, "cells": int(run.group.max()), "steps": run.steps}


def _baseline(task, settings):
    from gvgraster.compare import compare

    values = _settings_of(task, settings)
    occupancy, scene = _SCENES.prepare(task, values)
    result = compare(occupancy, values, [task.baseline], scene=scene, threads=_threads())
    m = result.methods[0]
    return {"J_start": m.J_start, "J_final": m.J_final, "gvg_edges": int(result.scene.map_gvg.gvg.n_edges),
            "steps": m.steps}


# --------------------------------------------------------------------------
# The table


class _Table:
    """sweep.csv (a journal, one flushed line per finished row) and
    sweep.parquet (rewritten from the rows at most every ``PARQUET_SECONDS``
    while the sweep runs, so that a long sweep does not rewrite a growing
    file after every row, and when it ends)."""

    PARQUET_SECONDS = 5.0

    def __init__(self, folder):
        self.csv, self.parquet = folder / "sweep.csv", folder / "sweep.parquet"
        self.rows = _read_rows(self.csv) if self.csv.exists() else []
        self.done = {tuple(r[k] for k in _KEY) for r in self.rows}
        self.written = -math.inf  # when sweep.parquet was last written

    def add(self, row):
        # in memory first: an interrupt from here on still finds the row when
        # finish() rewrites the files
        self.rows.append(_typed(row))
        self.done.add(tuple(row[k] for k in _KEY))
        new = not self.csv.exists()
        with open(self.csv, "a", newline="", encoding="utf-8") as handle:
            out = csv.DictWriter(handle, COLUMNS, lineterminator="\n")
            if new:
                out.writeheader()
            out.writerow({k: _cell(row.get(k)) for k in COLUMNS})
            handle.flush()
            os.fsync(handle.fileno())
        if time.monotonic() - self.written >= self.PARQUET_SECONDS:
            self.write_parquet()

    def finish(self):
        """Both files sorted by the key."""
        self.rows.sort(key=lambda r: tuple(r[k] for k in _KEY))
        tmp = self.csv.with_name(".sweep.csv.tmp")
        with open(tmp, "w", newline="", encoding="utf-8") as handle:
            out = csv.DictWriter(handle, COLUMNS, lineterminator="\n")
            out.writeheader()
            out.writerows({k: _cell(r.get(k)) for k in COLUMNS} for r in self.rows)
        os.replace(tmp, self.csv)
        self.write_parquet()

    def frame(self):
        import pandas as pd

        df = pd.DataFrame(self.rows, columns=list(COLUMNS))
        for name in _NUMBERS:
            df[name] = df[name].astype("Int64")
        for name in ("J_start", "J_final", "H_start", "H_final", "S_final", "S_ideal", "seconds"):
            df[name] = df[name].astype("float64")
        for name in _TEXT:
            df[name] = df[name].astype("string")
        return df

    def write_parquet(self):
        tmp = self.parquet.with_name(".sweep.parquet.tmp")
        self.frame().to_parquet(tmp, index=False)
        os.replace(tmp, self.parquet)
        self.written = time.monotonic()


def _cell(value):
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    return repr(value) if isinstance(value, float) else value


def _typed(row):
    """A row with its numbers as numbers and its blanks as None."""
    out = {}
    for k in COLUMNS:
        value = row.get(k)
        if value == "" and k not in ("method", "law", "baseline", "error"):
            value = None
        elif isinstance(value, str) and k in _NUMBERS:
            value = int(value)
        elif isinstance(value, str) and k not in _TEXT:
            value = float(value)
        out[k] = value
    return out


def _read_rows(path):
    """The rows of a journal; a last line cut short (a killed sweep) is dropped, and its run done again."""
    with open(path, newline="", encoding="utf-8") as handle:
        return [_typed(r) for r in csv.DictReader(handle) if r.get(COLUMNS[-1]) not in (None, "")]


# --------------------------------------------------------------------------
# The sweep


def run_sweep(tasks: Sequence[Task], settings: dict, out: str | os.PathLike, *, scheduler: str = "local",
              workers: int | None = None, keep_runs: bool = False, figures: bool = False,
              connect_timeout: float = 10.0,
              progress: Callable[[int, int, int, dict | None], None] | None = None) -> list[dict]:
    """Run ``tasks`` (those not already in ``out``'s table) and return
    every row of the table, sorted.

    Parameters
    ----------
    tasks : sequence of Task
    settings : dict
        Cover settings common to every run (:mod:`gvgraster.settings`).
    out : path
        The sweep's folder; made if missing.
    scheduler : {"local", "none"} or str
        The engine (see the module notes).
    workers : int, optional
        Processes of the local cluster (default: the cores).
    keep_runs : bool
        Write every run's files to ``out/runs/<task.name>/``.
    figures : bool
        With ``keep_runs``, also the runs' figures.
    connect_timeout : float
        Seconds to wait for the scheduler at an address; a malformed address,
        or one that does not answer in that time, is a SchedulerError before
        anything is written.
    progress : callable(done, total, failed, row), optional
        Called once before the first run (row None) and after every row.
    """
    folder = Path(out)
    client = None if scheduler in ("local", "none") else _connect(scheduler, connect_timeout)
    try:
        todo, result = _open(folder, tasks, settings)
    except BaseException:
        if client is not None:
            client.close()
        raise
    keys = {t.key for t in tasks}
    done, total = len(tasks) - len(todo), len(tasks)
    report = progress or (lambda done, total, failed, row: None)
    failed = sum(r["status"] != "ok" for r in result.rows if tuple(r[k] for k in _KEY) in keys)
    report(done, total, failed, None)
    rows = _engine(scheduler, workers, client)(todo, settings, folder / "runs" if keep_runs else None, figures)
    try:
        for row in rows:
            result.add(row)
            done, failed = done + 1, failed + (row["status"] != "ok")
            report(done, total, failed, row)
    finally:
        rows.close()  # the cluster is shut down, also on Ctrl-C
        result.finish()
    return result.rows


def _open(folder, tasks, settings):
    """The table in ``folder`` and the tasks still to run; a folder holding
    another sweep is refused."""
    common = {k: v for k, v in sorted(settings.items()) if k not in _KEY}  # the key's are per task
    record = {"settings": {k: list(v) if isinstance(v, tuple) else v for k, v in common.items()}}
    marker = folder / "sweep.json"
    if marker.exists():
        if json.loads(marker.read_text(encoding="utf-8")) != record:
            raise OutputError(f"{folder} holds a sweep with other settings; choose another ", Param("out", "FOLDER"))
    elif folder.exists() and any(folder.iterdir()):
        raise OutputError(f"{folder} already holds files that are not a sweep's; choose another ",
                          Param("out", "FOLDER"))
    else:
        folder.mkdir(parents=True, exist_ok=True)
        marker.write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
    result = _Table(folder)
    return [t for t in tasks if t.key not in result.done], result


def _connect(address, timeout):
    """A Dask client of the scheduler at ``address``, or a SchedulerError
    that names it: a malformed address at once, one where nothing answers
    after ``timeout`` seconds (tried with a plain socket first, again every
    0.1 s, so that no client is left to time out again as it is collected)."""
    from distributed import Client
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        protocol, location = parse_address(address)
        host, port = parse_host_port(location) if protocol in ("tcp", "tls") else (None, None)
    except ValueError as exc:
        raise SchedulerError(Param("scheduler", address), f" is no scheduler address ({exc}); give one such as "
                             "tcp://HOST:8786, or ", Param("scheduler", "local")) from None
    hint = (f"; start one with 'dask scheduler' and its workers with 'dask worker {address}', or use ",
            Param("scheduler", "local"))
    deadline = time.monotonic() + timeout
    while host is not None:  # until it answers, as one that is starting up does after a while
        try:
            socket.create_connection((host, port), timeout=max(deadline - time.monotonic(), 0.01)).close()
            break
        except OSError as exc:
            if time.monotonic() + 0.1 >= deadline:
                raise SchedulerError(f"no Dask scheduler answers at {address} within {timeout:g} s "
                                     f"({exc.strerror or exc})", *hint) from None
            time.sleep(0.1)
    try:
        return Client(address, timeout=timeout)
    except Exception as exc:  # noqa: BLE001 - whatever listens there is no scheduler (a proxy, another server)
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise SchedulerError(f"what answers at {address} is no Dask scheduler, or not within {timeout:g} s "
                             f"({type(exc).__name__}: {reason})", *hint) from None


def _engine(scheduler, workers, client):
    if scheduler == "none":
        return _in_process
    return lambda *args: _on_dask(*args, workers=workers, client=client)


def _in_process(todo, settings, runs, figures):
    for task in todo:
        yield run_one(task, settings, _run_dir(runs, task), figures)


def _run_dir(runs, task):
    return None if runs is None else str(runs / task.name)


def _on_dask(todo, settings, runs, figures, *, workers, client):
    """The rows of ``todo`` as ``client``'s workers finish them, or, without
    a client, a LocalCluster's of ``workers`` processes; the client (and the
    cluster) closed at the end."""
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    try:
        if not todo:
            return
        if client is None:
            cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster, timeout="30s")
        futures = {client.submit(run_one, task, settings, _run_dir(runs, task), figures,
                                 key=f"gvgraster-{i}-{task.name}", pure=False): task for i, task in enumerate(todo)}
        for future in as_completed(futures):
            task = futures[future]
            try:
                yield future.result()
            except Exception as exc:  # noqa: BLE001 - the task's worker died (KilledWorker), or the like
                yield dict(zip(_KEY, task.key), status="error", error=_one_line(exc, internal=True))
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


class Bar:
    """Progress on stderr: done / total, failures, elapsed time and ETA (a
    redrawn bar on a terminal), and a line per finished run if ``verbose``."""

    def __init__(self, *, verbose=False, stream=None):
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.verbose = verbose
        self.start = time.perf_counter()
        self.first = None

    def __call__(self, done, total, failed, row):
        elapsed = time.perf_counter() - self.start
        if row is None:
            self.first = done
        if row is not None and self.verbose:
            what = f"J {row['J_final']:.6g}" if row["status"] == "ok" else row["error"]
            from gvgraster.results import run_label

            self._line(f"{row['map']} r{row['robots']} s{row['seed']} {run_label(row)}: {row['status']}, {what}")
        if self.tty:
            ran = done - (self.first or 0)
            eta = elapsed / ran * (total - done) if ran else float("nan")
            width = 30
            fill = int(width * done / total) if total else width
            self.stream.write(f"\r[{'#' * fill}{'.' * (width - fill)}] {done}/{total}, {failed} failed, "
                              f"{elapsed:.0f} s elapsed, ETA {'?' if math.isnan(eta) else f'{eta:.0f} s'} ")
            if done == total:
                self.stream.write("\n")
            self.stream.flush()

    def _line(self, text):
        self.stream.write(("\r\x1b[K" if self.tty else "") + text + "\n")
