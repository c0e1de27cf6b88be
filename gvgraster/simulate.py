"""The whole run behind ``gvgraster cover``: map, GVG, cells, allocation,
transfers, coverage in the cells, the polish, and the files it writes.

Coverage in the cells follows ``law``: ``"voronoi"`` runs the geodesic Lloyd
of :mod:`gvgraster.baselines` on the grid cut along the cell boundaries (its
``CoverageResult`` has no Frenet state: ``s``, ``delta`` and ``cell_cost`` are
None, and its ``cost`` is the cells' own geodesic cost); ``"centroid"`` and
``"rewritten"`` run the Frenet controller of :mod:`gvgraster.control`. With
``polish``, geodesic Lloyd over all covered pixels follows. Every run
reports the geodesic coverage cost J (:mod:`gvgraster.geodesic`) at the
start, after the transfers and at the end.

Every random choice flows from one seed: ``numpy.random.SeedSequence(seed)``
spawns one generator for the initial positions and one for the balancing's
tie-breaks, so the same command gives the same files.

Shapes: K robots; E cells; T steps.
"""

import csv
import platform
import time
import warnings
from dataclasses import dataclass, field
from functools import cached_property

import networkx as nx
import numpy as np

from gvgraster._output import write_json, write_png
from gvgraster.balance import Allocation, allocation_to_dict, balance
from gvgraster.baselines import geodesic_lloyd
from gvgraster.cells import cell_adjacency, cell_moments, group_curve, merge_cells
from gvgraster.control import CoverageResult, run_coverage
from gvgraster.density import PAPER_DENSITY, cell_masses, density_from_image, evaluate_density
from gvgraster.exceptions import BalanceError, GvgrasterWarning, MapError
from gvgraster.frenet import build_cell_frame
from gvgraster.geodesic import Grid, coverage_cost
from gvgraster.pipeline import build_map_gvg, write_gvg_files
from gvgraster.transfers import net_transfers, plan_transfers

__all__ = ["DEFAULTS", "CoverRun", "run_cover", "write_cover_files", "cover_summary", "PAPER_DENSITY"]

#: The settings of a run and their defaults (the command line's flags).
DEFAULTS = {
    "robots": 20,
    "density": None,         # expression in world x, y; None = uniform
    "density_image": None,   # path of a grey image of the map's size
    "method": "ideal",
    "seed": 0,
    "steps": 400,
    "gain": 0.1,
    "dt": 1.0,
    "rounds": 80,            # rounds of Algorithm 2 before it runs on until balanced
    "start": None,           # CSV of initial world positions x,y
    "law": "voronoi",        # in-cell controller: "voronoi" (geodesic Lloyd inside each cell),
                             # "centroid" (Eq. 5 along the edge) or "rewritten" (the paper's form)
    "polish": True,          # then geodesic Lloyd over all covered pixels (robots may change cells)
    "gvg": "auto",           # GVG criterion: "auto" (also ridges of one obstacle) or "strict" (the paper's)
    "min_obstacle_area": 0.05,  # obstacles smaller than this (world units^2) are removed
    "spur_length": 1.0,      # shortest leaf edge kept under "auto" (world units)
    "robot_radius": 0.15,    # under "auto", prune leaf edges narrower than this (world units)
    "merge": True,           # merge cells when there are fewer robots than cells
    "component": "largest",  # free components covered: "largest" or "all" (robots split by mass)
}


@dataclass
class CoverRun:
    """Everything a cover run computed (see :func:`run_cover`)."""

    settings: dict
    map_gvg: object
    phi: np.ndarray
    masses: np.ndarray
    allocation: object
    routes: list
    balance_positions: np.ndarray  # (T_b + 1, K, 2)
    balance_cells: np.ndarray      # (T_b + 1, K)
    coverage: object
    robot_order: np.ndarray        # robot id of every coverage column
    seconds: dict = field(default_factory=dict)
    group: np.ndarray = None       # (E + 1,) merged cell of every GVG edge id
    cells: np.ndarray = None       # (H, W) merged cell labels
    uncovered: list = field(default_factory=list)  # px of the free components left without a robot
    J: dict = field(default_factory=dict)  # the geodesic cost at start, balanced and final; unreached_pixels
    polish: object = None          # the LloydResult of the polish (robots in id order), if any

    def trajectory(self):
        """(T + 1, K, 2) positions of every robot (by id) at every step of
        every phase: balancing drives, coverage, polish."""
        parts = [self.balance_positions, self.coverage.positions[:, np.argsort(self.robot_order)]]
        if self.polish is not None:
            parts.append(self.polish.positions[1:])
        return np.concatenate(parts)

    @property
    def final(self):
        """(K, 2) final positions, by robot id."""
        if self.polish is not None:
            return self.polish.positions[-1]
        return self.coverage.positions[-1][np.argsort(self.robot_order)]


def density_map(gvg, cells, settings):
    """phi on every pixel of the map (0 off the free space)."""
    phi = np.zeros(cells.shape)
    free = cells > 0
    if settings["density_image"] is not None:
        phi = density_from_image(settings["density_image"], cells.shape) * free
    else:
        rows, cols = np.nonzero(free)
        xy = gvg.frame.centres(rows, cols)
        expr = settings["density"] if settings["density"] is not None else "1"
        phi[rows, cols] = evaluate_density(expr, xy[:, 0], xy[:, 1])
    return phi


def initial_positions(gvg, cells, robots, rng, start=None, pixels=None):
    """(K, 2) world positions: distinct free pixel centres drawn uniformly
    (among the flat indices ``pixels``, if given), or the rows of a CSV file
    of x, y (each on a free pixel)."""
    if start is not None:
        xy = _read_start(start)
        rows, cols, _ = gvg.frame.pixel_of(xy)
        inside = (rows >= 0) & (rows < cells.shape[0]) & (cols >= 0) & (cols < cells.shape[1])
        ok = inside.copy()
        ok[inside] = cells[rows[inside], cols[inside]] > 0
        if not ok.all():
            k = int(np.flatnonzero(~ok)[0])
            raise MapError(f"--start {start}: row {k + 1} ({xy[k, 0]:g}, {xy[k, 1]:g}) is not on a "
                           "processed free pixel; move it into the free space")
        return xy
    free = np.flatnonzero(cells.ravel() > 0) if pixels is None else pixels
    if robots > free.size:
        raise BalanceError(f"{robots} robots do not fit on {free.size} free pixels")
    pick = np.sort(rng.choice(free.size, size=robots, replace=False))
    rows, cols = np.divmod(free[pick], cells.shape[1])
    return gvg.frame.centres(rows, cols)


def _read_start(path):
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            rows = [r for r in csv.reader(handle) if r and not r[0].lstrip().startswith("#")]
    except OSError as exc:
        raise MapError(f"cannot read --start {path}: {exc.strerror}") from None
    if rows and not _is_number(rows[0][0]):
        rows = rows[1:]  # a header
    try:
        xy = np.array([[float(r[0]), float(r[1])] for r in rows])
    except (ValueError, IndexError):
        raise MapError(f"--start {path}: every row must be two numbers x,y") from None
    if xy.size == 0 or not np.isfinite(xy).all():
        raise MapError(f"--start {path}: needs at least one row of finite x,y")
    return xy


def _is_number(text):
    try:
        float(text)
    except ValueError:
        return False
    return True


def _inside(gvg, cells, cell_id):
    def inside(x, y):
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        rows, cols, ok = gvg.frame.pixel_of(np.stack([x.ravel(), y.ravel()], axis=1))
        out = np.zeros(ok.shape, bool)
        out[ok] = cells[rows[ok], cols[ok]] == cell_id
        return out.reshape(x.shape)
    return inside


def _drive(routes, positions, cells_of):
    """Per balance step positions and cells. A route is a chain of
    8-adjacent pixel centres, driven one pixel per step (so a robot never
    cuts a corner across a blocked pixel); the routes of one round are driven
    at once, and rounds follow each other."""
    frames_xy = [positions.copy()]
    frames_cell = [cells_of.copy()]
    xy, cell = positions.copy(), cells_of.copy()
    by_round = {}
    for route in routes:
        by_round.setdefault(route.round, []).append(route)
    for rnd in sorted(by_round):
        moving = by_round[rnd]
        for i in range(1, max(len(r.points) for r in moving)):
            for route in moving:
                if i < len(route.points):
                    xy[route.robot] = route.points[i]
                    if i == len(route.points) - 1:
                        cell[route.robot] = route.dst
            frames_xy.append(xy.copy())
            frames_cell.append(cell.copy())
    return np.array(frames_xy), np.array(frames_cell)


def _split_robots(robots, region_mass):
    """Robots per free component, by mass (largest remainder): at least one
    each if there are enough robots, else the lightest may get none."""
    n = len(region_mass)
    spare = robots - n if robots >= n else robots
    share = (robots >= n) + spare * region_mass / region_mass.sum()
    counts = np.floor(share).astype(int)
    counts[np.argsort(-(share - counts), kind="stable")[:robots - counts.sum()]] += 1
    return counts


def _place(gvg, edge_cells, region_of, regions, counts, settings, rng):
    """Initial robot positions: --start, or uniform over the free pixels; with
    several free components, ``counts[i]`` robots drawn within ``regions[i]``."""
    if settings["start"] is not None or len(regions) == 1:
        return initial_positions(gvg, edge_cells, settings["robots"], rng, settings["start"])
    free = np.flatnonzero(edge_cells.ravel() > 0)
    region = region_of[edge_cells.ravel()[free]]  # one pass over the free pixels
    order = np.argsort(region, kind="stable")
    bounds = np.searchsorted(region[order], regions + [np.inf])
    return np.concatenate([initial_positions(gvg, edge_cells, int(k), rng,
                                             pixels=free[order[bounds[i]:bounds[i + 1]]])
                           for i, k in enumerate(counts) if k])


def _combine(allocations, n_cells):
    """One Allocation from those of several free components (cells by index)."""
    if len(allocations) == 1:
        return allocations[0][1]

    def gather(name):
        out = np.zeros(n_cells)
        for members, a in allocations:
            out[members] = getattr(a, name)
        return out

    def rows(name):
        longest = max(getattr(a, name).shape[0] for _, a in allocations)
        out = np.zeros((longest, n_cells))
        for members, a in allocations:
            h = getattr(a, name)
            out[:, members] = np.r_[h, np.repeat(h[-1:], longest - h.shape[0], axis=0)]
        return out

    first = allocations[0][1]
    return Allocation(
        robots=sum(a.robots for _, a in allocations), method=first.method,
        masses=gather("masses"), consensus=gather("consensus"),
        converged=all(a.converged for _, a in allocations), ideal=gather("ideal"),
        initial=gather("initial").astype(int), final=gather("final").astype(int),
        S_final=sum(a.S_final for _, a in allocations), S_ideal=sum(a.S_ideal for _, a in allocations),
        S2=sum(a.S2 for _, a in allocations), bound=sum(a.bound for _, a in allocations),
        rounds={k: max(a.rounds[k] for _, a in allocations) for k in first.rounds},
        messages={k: sum(a.messages[k] for _, a in allocations) for k in first.messages},
        history=rows("history"), consensus_history=rows("consensus_history"),
        transfers=tuple(sorted((r, members[i], members[j]) for members, a in allocations
                               for r, i, j in a.transfers)))


@dataclass
class Scene:
    """What every method run on a map starts from (see :func:`prepare`)."""

    map_gvg: object
    phi: np.ndarray          # (H, W) density, 0 off the covered pixels
    edge_masses: np.ndarray  # (E,) mass of every GVG edge's cell
    region_of: np.ndarray    # (E + 1,) free component of every edge (all 0 unless component="all")
    regions: list            # the components with an edge
    xy0: np.ndarray          # (K, 2) initial world positions
    seconds: dict = field(default_factory=dict)

    @cached_property
    def grid(self):
        """The covered pixels as a :class:`gvgraster.geodesic.Grid`, the
        domain of J: every processed free pixel (``gvg_cells.png > 0``),
        also those of free components left without a robot, which count as
        unreached."""
        gvg = self.map_gvg.gvg
        return Grid.from_mask(self.map_gvg.cells > 0, resolution=gvg.resolution, origin=gvg.origin)

    @cached_property
    def phi_nodes(self):
        """(N,) the density on the grid's nodes."""
        return self.phi.ravel()[self.grid.pixels]

    @cached_property
    def J_start(self):
        """(J, unreached pixels) of the initial positions."""
        return coverage_cost(self.grid, self.phi_nodes, self.xy0)


def prepare(occupancy, settings, *, progress=None):
    """The map's GVG and cells, the density, and the robots' initial
    positions: the part of a run that does not depend on the method.

    Parameters
    ----------
    occupancy : gvgraster.occupancy.OccupancyMap
    settings : dict
        Keys of :data:`DEFAULTS` (missing ones take their defaults).
    progress : callable(str), optional

    Returns
    -------
    Scene
    """
    say = progress or (lambda message: None)
    settings = {**DEFAULTS, **settings}
    place_rng = np.random.default_rng(np.random.SeedSequence(settings["seed"]).spawn(2)[0])
    map_gvg = build_map_gvg(occupancy, criterion=settings["gvg"], component=settings["component"],
                            min_obstacle_area=settings["min_obstacle_area"],
                            spur_length=settings["spur_length"],
                            robot_radius=settings["robot_radius"], progress=say)
    seconds = dict(map_gvg.seconds)
    gvg, edge_cells = map_gvg.gvg, map_gvg.cells
    t = time.perf_counter()
    say("density and cell masses")
    phi = density_map(gvg, edge_cells, settings)
    edge_masses = cell_masses(edge_cells, phi, gvg.resolution ** 2, gvg.n_edges)
    seconds["density"] = time.perf_counter() - t
    if settings["component"] == "all":
        region_of = np.array([0] + [int(map_gvg.components[tuple(d["pixels"][0])]) for d in gvg.edges()])
    else:
        region_of = np.zeros(gvg.n_edges + 1, int)
    regions = sorted(set(region_of[1:].tolist()))
    region_mass = np.array([edge_masses[region_of[1:] == r].sum() for r in regions])
    counts = _split_robots(settings["robots"], region_mass)
    xy0 = _place(gvg, edge_cells, region_of, regions, counts, settings, place_rng)
    return Scene(map_gvg, phi, edge_masses, region_of, regions, xy0, seconds)


def run_cover(occupancy, settings, *, progress=None, scene=None):
    """Run ``cover`` on a map: the paper's method, or our variants of it
    (see the module notes).

    Parameters
    ----------
    occupancy : gvgraster.occupancy.OccupancyMap
    settings : dict
        Keys of :data:`DEFAULTS`.
    progress : callable(str), optional
    scene : Scene, optional
        What :func:`prepare` made of the same map and settings (so that
        several methods share it); made here if not given.

    Returns
    -------
    CoverRun
    """
    say = progress or (lambda message: None)
    settings = {**DEFAULTS, **settings}
    if scene is None:
        scene = prepare(occupancy, settings, progress=say)
    seconds = dict(scene.seconds)
    balance_rng = np.random.default_rng(np.random.SeedSequence(settings["seed"]).spawn(2)[1])
    map_gvg, phi, edge_masses, xy0 = scene.map_gvg, scene.phi, scene.edge_masses, scene.xy0
    gvg, edge_cells = map_gvg.gvg, map_gvg.cells

    t = time.perf_counter()
    adjacency = cell_adjacency(gvg.graph)
    rows, cols, _ = gvg.frame.pixel_of(xy0)
    regions, region_robots, uncovered = _robot_components(scene, edge_cells[rows, cols])
    group, parts = _merge(scene, settings, regions, region_robots, adjacency, say)
    n_cells = int(group.max())
    cells = group[edge_cells]
    masses = np.bincount(group[1:], weights=edge_masses, minlength=n_cells + 1)[1:]
    cell0 = cells[rows, cols]
    say(f"balancing {len(xy0)} robots over {n_cells} cells ({settings['method']})")
    alloc = _balance_parts(group, parts, masses, cell0, adjacency, settings, balance_rng)
    seconds["balance"] = time.perf_counter() - t

    t = time.perf_counter()
    transfers = net_transfers([(r, a + 1, b + 1) for r, a, b in alloc.transfers])
    say(f"driving {len(transfers)} robots along the GVG (net of {len(alloc.transfers)} passes)")
    routes, xy1, cell1 = plan_transfers(gvg, cells, xy0, cell0, transfers, group=group)
    balance_xy, balance_cells = _drive(routes, xy0, cell0)
    seconds["transfers"] = time.perf_counter() - t

    steps = settings["steps"]

    def report(step, cost):
        if step % 50 == 0:
            say(f"coverage step {step}/{steps}, H = {cost:.6g}")

    grid, phi_nodes = scene.grid, scene.phi_nodes
    cover_cells = _voronoi_coverage if settings["law"] == "voronoi" else _frenet_coverage
    coverage, order = cover_cells(gvg, cells, group, phi, xy1, cell1, settings, report, say, seconds)

    final = coverage.positions[-1][np.argsort(order)]
    polish = None
    if settings["polish"]:
        t = time.perf_counter()
        say("polish: geodesic Lloyd over all covered pixels")

        def report_polish(step, j):
            if step % 50 == 0:
                say(f"polish step {step}, J = {j:.6g}")

        polish = geodesic_lloyd(grid, phi_nodes, final, steps=steps, progress=report_polish)
        final = polish.positions[-1]
        seconds["polish"] = time.perf_counter() - t

    t = time.perf_counter()
    J = {"start": scene.J_start, "balanced": coverage_cost(grid, phi_nodes, balance_xy[-1]),
         "final": coverage_cost(grid, phi_nodes, final)}
    seconds["J"] = time.perf_counter() - t
    return CoverRun(settings, map_gvg, phi, masses, alloc, routes, balance_xy, balance_cells,
                    coverage, order, seconds, group, cells, uncovered,
                    J={**{name: j for name, (j, _) in J.items()}, "unreached_pixels": J["final"][1]},
                    polish=polish)


def _robot_components(scene, cell_of_robot):
    """The free components that hold a robot, their robot counts, and the
    sizes of those left without one (with a warning)."""
    regions = list(scene.regions)
    region_robots = np.bincount(np.searchsorted(regions, scene.region_of[cell_of_robot]),
                                minlength=len(regions))
    uncovered = []
    if not region_robots.all():  # the lightest components, or those where no --start robot is
        left = [r for r, k in zip(regions, region_robots) if k == 0]
        sizes = np.bincount(scene.map_gvg.components.ravel())  # after the specks were removed
        uncovered = [int(sizes[r]) for r in left]
        warnings.warn(GvgrasterWarning(
            f"{len(cell_of_robot)} robots for {len(regions)} free components: {len(left)} get no robot "
            "and are not covered (listed in run.json); add robots to cover them"),
            stacklevel=3)
        regions = [r for r, k in zip(regions, region_robots) if k]
        region_robots = region_robots[region_robots > 0]
    return regions, region_robots, uncovered


def _merge(scene, settings, regions, region_robots, adjacency, say):
    """The merged cell of every GVG edge ((E + 1,) int32, 0 for edges of
    uncovered components) and the edge ids of every covered component;
    each component is merged on its own (:func:`gvgraster.cells.merge_cells`)."""
    n_edges = scene.map_gvg.gvg.n_edges
    group = np.zeros(n_edges + 1, np.int32)
    moments = cell_moments(scene.map_gvg.cells, n_edges) if settings["merge"] else None
    parts = []
    for k, r in enumerate(regions):
        ids = np.flatnonzero(scene.region_of == r)
        ids = ids[ids > 0]
        if settings["merge"]:
            sub = nx.relabel_nodes(adjacency.subgraph(ids.tolist()), {c: i + 1 for i, c in enumerate(ids)})
            local = merge_cells(sub, scene.edge_masses[ids - 1], region_robots[k], moments=moments[ids - 1])[1:]
            if local.max() < ids.size:
                say(f"merged {ids.size} cells into {local.max()} (every cell's share >= 1 robot)")
        elif region_robots[k] < ids.size:
            raise BalanceError(f"{region_robots[k]} robots for {ids.size} cells: every cell needs a "
                               f"robot; use --robots {n_edges} or more, or let cells merge "
                               "(drop --no-merge)")
        else:
            local = np.arange(1, ids.size + 1)
        group[ids] = group.max() + local
        parts.append(ids)
    return group, parts


def _balance_parts(group, parts, masses, cell0, adjacency, settings, rng):
    """Algorithms 1 and 2 on the merged cells of every component, combined
    into one Allocation (cells by index)."""
    n_cells = int(group.max())
    initial = np.bincount(cell0 - 1, minlength=n_cells)
    graph = nx.Graph()
    graph.add_nodes_from(range(n_cells))
    graph.add_edges_from((group[a] - 1, group[b] - 1) for a, b in adjacency.edges
                         if group[a] != group[b])
    allocations = []
    for ids in parts:
        members = sorted({int(group[i]) - 1 for i in ids})
        alloc = balance(masses[members], nx.convert_node_labels_to_integers(graph.subgraph(members),
                                                                            ordering="sorted"),
                        initial[members], method=settings["method"], rounds2=settings["rounds"], rng=rng)
        allocations.append((members, alloc))
    return _combine(allocations, n_cells)


def _voronoi_coverage(gvg, cells, group, phi, xy1, cell1, settings, report, say, seconds):
    """Geodesic Lloyd inside each cell (law voronoi). Returns the
    CoverageResult (no Frenet state) and the robot id of every column."""
    t = time.perf_counter()
    say("coverage: geodesic Lloyd inside each cell")
    in_cells = Grid.from_mask(cells > 0, resolution=gvg.resolution, origin=gvg.origin, labels=cells)
    inner = geodesic_lloyd(in_cells, phi.ravel()[in_cells.pixels], xy1, steps=settings["steps"],
                           progress=report)
    coverage = CoverageResult(positions=inner.positions, s=None, delta=None, cost=inner.cost, cell_cost=None,
                              cell=cell1 - 1, steps=inner.steps, converged=inner.converged)
    seconds["coverage"] = time.perf_counter() - t
    return coverage, np.arange(len(xy1))


def _frenet_coverage(gvg, cells, group, phi, xy1, cell1, settings, report, say, seconds):
    """Theorem 3's controller along each cell's curve (laws centroid and
    rewritten). Returns the CoverageResult and the robot id of every column."""
    t = time.perf_counter()
    say("Frenet frames of the cells")
    n_cells = int(group.max())
    frames, starts, insides, order = [], [], [], []
    flat_cells = cells.ravel()
    pixel_order = np.argsort(flat_cells, kind="stable")
    bounds = np.searchsorted(flat_cells[pixel_order], np.arange(n_cells + 2))
    for cid in range(1, n_cells + 1):
        members = pixel_order[bounds[cid]:bounds[cid + 1]]
        rr, cc = np.divmod(members, cells.shape[1])
        curve, closed = group_curve(gvg.graph, set(np.flatnonzero(group == cid).tolist()))
        frames.append(build_cell_frame(curve, gvg.frame.centres(rr, cc), phi[rr, cc],
                                       closed=closed, resolution=gvg.resolution,
                                       pixel_area=gvg.resolution ** 2))
        mine = np.flatnonzero(cell1 == cid)
        order.extend(mine.tolist())
        starts.append(xy1[mine])
        insides.append(_inside(gvg, cells, cid))
    seconds["frames"] = time.perf_counter() - t
    t = time.perf_counter()
    coverage = run_coverage(frames, starts, gain=settings["gain"], dt=settings["dt"], steps=settings["steps"],
                            inside=insides, progress=report, law=settings["law"])
    seconds["coverage"] = time.perf_counter() - t
    return coverage, np.array(order, int)


def _versions():
    import cv2
    import matplotlib
    import networkx
    import scipy
    import skimage

    from gvgraster import __version__

    return {"gvgraster": __version__, "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "scikit-image": skimage.__version__,
            "opencv": cv2.__version__, "networkx": networkx.__version__,
            "matplotlib": matplotlib.__version__}


def _write_trajectory(path, run):
    """trajectory.csv: (step, phase, robot, x, y, cell) for every robot at
    every step of every phase, steps increasing; whole arrays, no row loop."""
    cov = run.coverage
    n_bal, k = run.balance_positions.shape[:2]
    order = np.argsort(run.robot_order)  # coverage column of every robot
    phases = [("balance", 0, run.balance_positions, run.balance_cells),
              ("coverage", n_bal, cov.positions[:, order],
               np.broadcast_to(np.asarray(cov.cell, int)[order] + 1, cov.positions.shape[:2]))]
    if run.polish is not None:
        xy = run.polish.positions[1:]
        rows, cols, _ = run.map_gvg.gvg.frame.pixel_of(xy)
        phases.append(("polish", n_bal + cov.positions.shape[0], xy, run.cells[rows, cols].reshape(xy.shape[:2])))
    with open(path, "w") as handle:
        handle.write("step,phase,robot,x,y,cell\n")
        for phase, first, xy, cell in phases:
            steps = xy.shape[0]
            table = np.column_stack([np.repeat(np.arange(first, first + steps), k), np.tile(np.arange(k), steps),
                                     xy.reshape(-1, 2), np.asarray(cell).reshape(-1)])
            np.savetxt(handle, table, fmt=f"%d,{phase},%d,%.6f,%.6f,%d")


def write_cover_files(folder, run, *, figures=True):
    """Write every file of a cover run into ``folder``."""
    write_gvg_files(folder, run.map_gvg, figures=False)
    gvg, cells = run.map_gvg.gvg, run.cells
    n_cells = int(run.group.max())
    merged = n_cells < gvg.n_edges
    if (run.group != np.arange(run.group.size)).any():
        # cells.png holds the (merged, renumbered) cells the robots cover;
        # gvg_cells.png one cell per GVG edge
        write_png(folder / "gvg_cells.png", run.map_gvg.cells.astype(np.uint16))
        write_png(folder / "cells.png", cells.astype(np.uint16))
    allocation = allocation_to_dict(run.allocation, list(range(1, n_cells + 1)))
    for c in allocation["cells"]:
        c["edges"] = np.flatnonzero(run.group == c["id"]).tolist()
    allocation["drives"] = [{"round": r.round, "robot": r.robot, "from": r.src, "to": r.dst,
                             "length": round(float(np.hypot(*np.diff(r.points, axis=0).T).sum()), 9)}
                            for r in run.routes]
    write_json(folder / "allocation.json", allocation)

    _write_trajectory(folder / "trajectory.csv", run)
    n_bal = run.balance_positions.shape[0]
    with open(folder / "cost.csv", "w", newline="") as handle:
        out = csv.writer(handle, lineterminator="\n")
        out.writerow(["step", "coverage_step", "H"])
        for t, h in enumerate(run.coverage.cost):
            out.writerow([n_bal + t, t, repr(float(h))])

    cov = run.coverage
    occupancy = run.map_gvg.occupancy
    write_json(folder / "run.json", {
        "command": "cover",
        "map": {"source": occupancy.source, "width": cells.shape[1], "height": cells.shape[0],
                "resolution": occupancy.resolution, "origin": list(occupancy.origin)},
        "settings": {k: v for k, v in sorted(run.settings.items())},
        "seed": run.settings["seed"],
        "free_components": [int(s) for s in run.map_gvg.component_sizes],
        "uncovered_components": run.uncovered,
        "obstacles": gvg.n_obstacles, "nodes": sum(1 for _ in gvg.junctions()), "edges": gvg.n_edges,
        "cells": n_cells, "cells_before_merge": gvg.n_edges,
        "removed": {"obstacles": run.map_gvg.removed_obstacles, "free_specks": run.map_gvg.free_specks,
                    **gvg.graph.graph.get("removed", {})},
        "robots": int(run.balance_positions.shape[1]),
        "balance": {"rounds": allocation["rounds"], "passes": len(run.allocation.transfers),
                    "drives": len(run.routes), "S_final": allocation["S_final"],
                    "S_ideal": allocation["S_ideal"], "S2": allocation["S2"], "bound": allocation["bound"]},
        "J": run.J,
        "polish": None if run.polish is None else {"steps": int(run.polish.steps),
                                                   "converged": bool(run.polish.converged),
                                                   "J_before": float(run.polish.cost[0])},
        "coverage": {"steps": int(cov.steps), "converged": bool(cov.converged),
                     "H_initial": float(cov.cost[0]), "H_final": float(cov.cost[-1]),
                     "H_rise": float(np.clip(np.diff(cov.cost), 0, None).sum())},
        "versions": _versions(),
        "seconds": {k: round(v, 4) for k, v in run.seconds.items()},
    })
    if figures:
        from gvgraster.figures import fig_allocation, fig_balance, fig_cost, fig_coverage, fig_gvg

        fig_gvg(folder / "fig_gvg.png", gvg, cells, title=f"GVG: {gvg.n_edges} edges, {n_cells} cells"
                + (" (merged)" if merged else ""))
        alloc = run.allocation
        fig_balance(folder / "fig_balance.png", alloc.history, alloc.ideal)
        fig_allocation(folder / "fig_allocation.png", alloc.ideal, alloc.final)
        fig_coverage(folder / "fig_coverage.png", gvg, cells, phi=run.phi,
                     initial=run.balance_positions[0], balanced=run.balance_positions[-1],
                     trajectory=run.trajectory(), final=run.final)
        fig_cost(folder / "fig_cost.png", cov.cost)


def cover_summary(run, name):
    """One line for stdout."""
    a, cov = run.allocation, run.coverage
    merged = int(run.group.max())
    edges = run.map_gvg.gvg.n_edges
    cells = f"{merged} cells" + (f" (merged from {edges})" if merged < edges else "")
    return (f"{name}: {cells}, {a.robots} robots ({a.method}: S_final "
            f"{a.S_final:.3f}, S_ideal {a.S_ideal:.3f}), {len(run.routes)} drives, J {run.J['start']:.6g} -> "
            f"{run.J['final']:.6g}, H {cov.cost[0]:.6g} -> "
            f"{cov.cost[-1]:.6g} in {cov.steps} steps{'' if cov.converged else ' (not converged)'}, "
            f"{sum(run.seconds.values()):.2f} s"
            + (f"; {len(run.uncovered)} free components without a robot ({sum(run.uncovered)} px)"
               if run.uncovered else ""))
