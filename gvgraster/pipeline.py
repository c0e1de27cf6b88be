"""The pipeline: the stages of a run, in order, and what they return.

``read -> GVG and cells -> C-space, density and start -> merging ->
allocation -> transfers -> coverage in the cells -> polish -> motion -> J``.
Each stage is a function of arrays and plain parameters in the module that
owns its idea (:mod:`gvgraster.gvg.extract`, :mod:`gvgraster.gvg.cells`,
:mod:`gvgraster.coverage.cspace`, :mod:`gvgraster.balance`, :mod:`gvgraster.coverage.transfers`,
:mod:`gvgraster.coverage.simulate`, :mod:`gvgraster.coverage.motion`, ...); this module chains
them, and :mod:`gvgraster.results` writes what they return.

Motion (the setting ``motion``). The stages compute configurations; what the
robots drive is made by :mod:`gvgraster.coverage.motion`. ``"plan"`` (the default,
ours): the stages plan the final configuration, and every robot then drives
once, from its start to its goal along a shortest path of drivable pixels,
goals matched to robots by the least total path length; the balancing's
transfers are part of the plan (they place the robots from which the cells'
coverage starts) and are not driven. ``"phases"`` (the paper's): every stage
is driven as it computes it: the transfers along the GVG, round by round,
then every step of the coverage and of the polish.

Settings come from :mod:`gvgraster.settings`. Every random choice flows from
one seed: ``numpy.random.SeedSequence(seed)`` spawns one generator for the
initial positions and one for the balancing's tie-breaks, so the same
settings give the same result.

Shapes: (H, W) the image; K robots; E GVG edges (cells before merging); T steps.
"""

from __future__ import annotations

import inspect
import os
from collections.abc import Callable
import textwrap
import time
import warnings
from dataclasses import dataclass, field, replace
from functools import cached_property

import cv2
import numpy as np

from gvgraster import settings as _settings
from gvgraster._threads import second_thread
from gvgraster.balance import Allocation, allocate_parts, split_robots
from gvgraster.coverage.control import CoverageResult, run_coverage
from gvgraster.coverage.cspace import CSpace, configuration_space
from gvgraster.coverage.geodesic import Grid, coverage_cost
from gvgraster.coverage.lloyd import LloydResult, coarse_graph, geodesic_lloyd
from gvgraster.coverage.motion import Drive, Motion, corners, drive_steps, drive_to_goals
from gvgraster.coverage.simulate import cell_frames, cover_voronoi, in_cell_graph, transfer_rounds
from gvgraster.coverage.transfers import Route, net_transfers, plan_transfers
from gvgraster.density import cell_masses, evaluate_density
from gvgraster.exceptions import BalanceError, GvgrasterWarning, MapError, Param
from gvgraster.frame import Frame
from gvgraster.gvg.cells import cell_adjacency, cell_areas, cell_moments, gvg_cells
from gvgraster.gvg.extract import GVG, extract_gvg
from gvgraster.gvg.labels import free_component_labels, free_components
from gvgraster.io.inputs import read_inputs, read_occupancy
from gvgraster.io.occupancy import OccupancyMap
from gvgraster.merge import merge_components, merged_graph

__all__ = ["MapGVG", "build_map_gvg", "remove_small_obstacles", "Scene", "prepare", "CoverRun", "run_cover",
           "cover", "run_settings", "density_map", "initial_positions"]


@dataclass
class MapGVG:
    """A map's GVG and cells, with what was chosen on the way.

    Attributes
    ----------
    occupancy : gvgraster.io.occupancy.OccupancyMap
    component_sizes : (n,) int64
        Pixel counts of the free components, largest first.
    gvg : gvgraster.gvg.extract.GVG
        The GVG of the processed (largest) component (in a cover run, the GVG
        after its cells: :meth:`~gvgraster.gvg.extract.GVG.after_cells`).
    cells : (H, W) int32
    seconds : dict
        Seconds spent per stage.
    removed_obstacles : list of dict
        Obstacles below the minimum area that were freed: world ``x``, ``y``
        of the centroid and ``area`` (world units squared).
    components : (H, W) int32 or None
        With ``component="all"``, the labels of the free components.
    free_specks : int
        With ``component="all"``, the free components below the minimum
        obstacle area that were filled (blocked).
    robot_radius : float
        The robots' radius, of :attr:`cspace`.
    """

    occupancy: OccupancyMap
    component_sizes: np.ndarray
    gvg: GVG
    cells: np.ndarray
    seconds: dict = field(default_factory=dict)
    removed_obstacles: list = field(default_factory=list)
    components: np.ndarray | None = None
    free_specks: int = 0
    robot_radius: float = 0.0

    @cached_property
    def cspace(self) -> CSpace:
        """Where robots of :attr:`robot_radius` fit on the covered pixels
        (``cells > 0``; :func:`gvgraster.coverage.cspace.configuration_space`): the
        removed obstacles are blocked for them, and with several components
        each has its drivable piece. Its ``covered`` grid is the domain of J."""
        gvg = self.gvg
        grid = Grid.from_mask(self.cells > 0, resolution=gvg.resolution, origin=gvg.origin, yaw=gvg.yaw)
        specks = gvg.free & ~self.occupancy.free if self.removed_obstacles else None
        return configuration_space(grid, gvg.sqdist_p, specks, self.robot_radius, components=self.components)


def remove_small_obstacles(free: np.ndarray, min_area: float) -> tuple[np.ndarray, np.ndarray]:
    """Free the blocked components (8-connected, not touching the border)
    of fewer than ``min_area`` pixels: SLAM speckle that would otherwise
    each own a ring of GVG cells.

    Returns
    -------
    free : (H, W) bool
        A new mask.
    removed : (k, 3) float
        Of each freed obstacle: its centroid (row, col) and its area in pixels.
    """
    none = np.zeros((0, 3))
    if min_area <= 1:
        return free, none
    blocked = np.ascontiguousarray(~free, dtype=np.uint8)
    n, lab, stats, centroids = cv2.connectedComponentsWithStats(blocked, connectivity=8,
                                                                ltype=cv2.CV_32S)
    x, y, w, h, area = stats[:, 0], stats[:, 1], stats[:, 2], stats[:, 3], stats[:, 4]
    border = (x == 0) | (y == 0) | (x + w == free.shape[1]) | (y + h == free.shape[0])
    small = (area < min_area) & ~border
    small[0] = False
    if not small.any():
        return free, none
    return free | small[lab], np.c_[centroids[small][:, ::-1], area[small]]


def build_map_gvg(occupancy: OccupancyMap, *, gvg: str = "strict", component: str = "largest",
                  min_obstacle_area: float = 0.0, spur_length: float = 0.0, robot_radius: float = 0.0,
                  connected: bool = True, progress: Callable[[str], None] | None = None) -> MapGVG:
    """Pick the largest free component, extract its GVG and its cells.

    Parameters
    ----------
    occupancy : gvgraster.io.occupancy.OccupancyMap
    gvg : {"strict", "auto"}
        The GVG criterion (:func:`gvgraster.gvg.extract.extract_gvg`'s ``criterion``).
    component : {"largest", "all"}
        Process the largest free component, or every component (those that
        get no GVG edge are left out).
    min_obstacle_area : float
        Obstacles smaller than this (world units squared) are removed first.
    spur_length : float
        Shortest leaf edge kept under ``"auto"`` (world units).
    robot_radius : float
        Under ``"auto"``, where a robot this wide cannot drive, the GVG does
        not go (world units; see :func:`gvgraster.gvg.extract.extract_gvg`).
    connected : bool
        Keep only the largest connected piece of the GVG (coverage) or every
        piece (``gvgraster gvg``).
    progress : callable(str), optional
        Called with a short message before each stage.

    Returns
    -------
    MapGVG

    Raises
    ------
    MapError
        If the map has no free pixel.
    gvgraster.exceptions.NoGVGError
        If the processed component has no GVG.
    """
    say = progress or (lambda message: None)
    seconds = {}
    t = time.perf_counter()
    min_px = min_obstacle_area / occupancy.resolution ** 2
    specks = 0
    if component == "all":
        labels, sizes = free_component_labels(occupancy.free)
        # free specks below the minimum area would each need a robot: filled
        # (never the largest component)
        speck = np.r_[False, False, sizes[1:] < min_px]
        specks = int(speck.sum())
        free = occupancy.free & ~speck[labels] if specks else occupancy.free
        sizes = sizes[~speck[1:]]
    else:
        free, sizes = free_components(occupancy.free)
    if sizes.size == 0:
        raise MapError(f"{occupancy.source}: no free pixel; check negate and the thresholds")
    free, freed = remove_small_obstacles(free, min_px)
    x, y = occupancy.frame.to_world(freed[:, 0], freed[:, 1])
    removed = [{"x": round(float(a), 6), "y": round(float(b), 6),
                "area": round(float(n) * occupancy.resolution ** 2, 6)}
               for a, b, n in zip(x, y, freed[:, 2])]
    labels = free_component_labels(free)[0] if component == "all" else None
    seconds["components"] = time.perf_counter() - t
    say(f"GVG ({gvg}) of {int(free.sum())} free pixels")
    t = time.perf_counter()
    graph = extract_gvg(free, resolution=occupancy.resolution, origin=occupancy.origin, yaw=occupancy.yaw,
                        criterion=gvg, spur_length=spur_length, robot_radius=robot_radius,
                        components=labels, connected=connected)
    seconds["gvg"] = time.perf_counter() - t
    say(f"cells of {graph.n_edges} edges")
    t = time.perf_counter()
    cells = gvg_cells(graph)
    if removed:
        cells[~occupancy.free] = 0  # the removed specks: no robot stands on them
    seconds["cells"] = time.perf_counter() - t
    return MapGVG(occupancy, sizes, graph, cells, seconds, removed, labels, specks, robot_radius)


def density_map(frame: Frame, covered: np.ndarray, *, density: str | None = None,
                image: np.ndarray | None = None) -> np.ndarray:
    """(H, W) phi on every covered pixel, 0 elsewhere.

    Parameters
    ----------
    frame : gvgraster.frame.Frame
    covered : (H, W) bool
    density : str, optional
        An expression in world x, y (:func:`gvgraster.density.evaluate_density`).
    image : (H, W) float, optional
        A density image's values (:func:`gvgraster.io.density_image.density_from_image`).
        Without either, phi = 1.
    """
    if image is not None:
        return image * covered
    if density is None:  # uniform: nothing to evaluate
        return covered.astype(np.float64)
    phi = np.zeros(covered.shape)
    rows, cols = np.nonzero(covered)
    xy = frame.centres(rows, cols)
    phi[rows, cols] = evaluate_density(density, xy[:, 0], xy[:, 1])
    return phi


def initial_positions(frame: Frame, cells: np.ndarray, robots: int, rng: np.random.Generator, *,
                      pixels: np.ndarray | None = None) -> np.ndarray:
    """(K, 2) world positions: distinct pixel centres of ``cells > 0`` (or
    of the flat indices ``pixels``) drawn uniformly by ``rng``."""
    free = np.flatnonzero(cells.ravel() > 0) if pixels is None else pixels
    if robots > free.size:
        raise BalanceError(f"{robots} robots do not fit on {free.size} free pixels where a robot fits")
    pick = np.sort(rng.choice(free.size, size=robots, replace=False))
    return frame.centres(*np.divmod(free[pick], cells.shape[1]))


def _start(name):
    """The start file ``name`` as a message names it (the setting alone for positions given as an array)."""
    return Param("start") if name is None else Param("start", name)


def _check_start(frame, cells, xy, name):
    """``xy`` (K, 2), each on a processed free pixel, or a MapError."""
    rows, cols, inside = frame.pixel_of(xy)
    ok = inside.copy()
    ok[inside] = cells[rows[inside], cols[inside]] > 0
    if not ok.all():
        k = int(np.flatnonzero(~ok)[0])
        raise MapError(_start(name), f": row {k + 1} ({xy[k, 0]:g}, {xy[k, 1]:g}) is not on a processed "
                       "free pixel; move it into the free space")
    return xy


def _place(map_gvg, cspace, component_of, components, counts, rng):
    """Random initial robot positions, uniform over the drivable pixels;
    with several free components, ``counts[i]`` robots drawn within
    ``components[i]``."""
    frame, cells = map_gvg.gvg.frame, map_gvg.cells
    drivable = np.flatnonzero(cspace.drivable.ravel())
    robots = int(counts.sum())
    if len(components) == 1:
        return initial_positions(frame, cells, robots, rng, pixels=drivable)
    component = component_of[cells.ravel()[drivable]]  # one pass over the drivable pixels
    order = np.argsort(component, kind="stable")
    bounds = np.searchsorted(component[order], components + [np.inf])
    return np.concatenate([initial_positions(frame, cells, int(k), rng,
                                             pixels=drivable[order[bounds[i]:bounds[i + 1]]])
                           for i, k in enumerate(counts) if k])


def _entries(grid, cspace, xy, name):
    """Where each robot at ``xy`` (K, 2) joins the drivable pixels: (K, 2),
    and the legs (robot, (P, 2) world points) of those that start off them,
    with a warning each: the shortest way through the covered pixels (every
    step between pixels the grid's, so no blocked pixel is touched) to the
    nearest drivable pixel."""
    entry, legs = xy.copy(), []
    nodes = grid.nodes_of(xy)
    off = np.flatnonzero(cspace.allowed[nodes] == 0)
    for k in off:
        dist, _ = grid.nearest([nodes[k]])
        dist = np.where(cspace.allowed > 0, dist, np.inf)
        target = int(np.argmin(dist))
        if not np.isfinite(dist[target]):
            raise MapError(_start(name), f": row {k + 1} ({xy[k, 0]:g}, {xy[k, 1]:g}) is in a part of the "
                           f"free space where no robot of radius {cspace.radius:g} fits; move it")
        path = grid.routes(int(nodes[k]), [target], until=0)[2][0]
        points = grid.frame.centres(*corners(np.column_stack(np.divmod(grid.pixels[path], grid.shape[1]))).T)
        points[0] = xy[k]
        legs.append((int(k), points))
        entry[k] = points[-1]
        warnings.warn(GvgrasterWarning(
            _start(name), f": row {k + 1} ({xy[k, 0]:g}, {xy[k, 1]:g}) is closer to a wall than the robot's "
            f"radius {cspace.radius:g} (or cut off from the other robots by a passage narrower than it): its first "
            f"move takes it {dist[target]:.6g} to ({entry[k, 0]:g}, {entry[k, 1]:g}) (listed in run.json)"),
            stacklevel=3)
    return entry, legs


@dataclass
class Scene:
    """What every method run on a map starts from (see :func:`prepare`)."""

    map_gvg: MapGVG
    density: np.ndarray | None  # (H, W) the density, 0 off the covered pixels; None: 1 on them (see phi)
    edge_masses: np.ndarray   # (E,) mass of every GVG edge's cell
    component_of: np.ndarray  # (E + 1,) free component of every edge (all 0 unless component="all")
    components: list          # the components with an edge and room for a robot
    grid: Grid                # the covered pixels, the domain of J (see prepare)
    cspace: CSpace            # where the robots fit
    xy0: np.ndarray           # (K, 2) initial world positions
    entry: np.ndarray         # (K, 2) where they join the drivable pixels (xy0 for those on them)
    entry_legs: list          # the first moves of the robots that start off them: (robot, (P, 2))
    seconds: dict = field(default_factory=dict)
    shared: dict = field(default_factory=dict)  # what the scenes of one map's work make once (see once)

    def once(self, key, make):
        """``make()``, made once for this scene and every scene that shares
        its map's work (``prepare(like=)``): ``key`` must name all it
        depends on besides the map and its settings."""
        if key not in self.shared:
            self.shared[key] = make()
        return self.shared[key]

    @property
    def phi(self) -> np.ndarray:
        """(H, W) the density, 0 off the covered pixels: made when first
        read where it is uniform (law voronoi and the polish read only
        :attr:`phi_nodes`; 8 bytes a pixel)."""
        if self.density is not None:
            return self.density
        return self.once("phi", lambda: density_map(self.map_gvg.gvg.frame, self.map_gvg.cells > 0))

    @property
    def phi_nodes(self):
        """(N,) the density on the grid's nodes (the covered pixels)."""
        return self.once("phi_nodes", lambda: np.ones(self.grid.n) if self.density is None
                         else self.density.ravel()[self.grid.pixels])

    @property
    def adjacency(self):
        """The cells' adjacency graph (:func:`gvgraster.gvg.cells.cell_adjacency`)."""
        return self.once("adjacency", lambda: cell_adjacency(self.map_gvg.gvg.graph))

    @property
    def moments(self):
        """(E, 3) the cells' area moments (:func:`gvgraster.gvg.cells.cell_moments`)."""
        return self.once("moments", lambda: cell_moments(self.map_gvg.cells, self.map_gvg.gvg.n_edges))

    @property
    def coarse_graph(self):
        """The coarse graph of geodesic Lloyd over the covered pixels for
        the scene's robots (None on a small grid), built once for the runs
        of :meth:`geodesic_lloyd`."""
        return self.once(("coarse_graph", len(self.xy0)),
                         lambda: coarse_graph(self.grid, self.phi_nodes, len(self.xy0), allowed=self.cspace.allowed))

    def geodesic_lloyd(self, positions, settings, progress=None, executor=None) -> LloydResult:
        """Geodesic Lloyd over the covered pixels from ``positions`` (K, 2),
        robots on the drivable pixels, with a run's ``steps`` and ``coarse``
        settings: cover's polish, and compare's baseline."""
        coarse = self.coarse_graph if settings["coarse"] else None
        return geodesic_lloyd(self.grid, self.phi_nodes, positions, steps=settings["steps"], coarse=coarse,
                              allowed=self.cspace.allowed, progress=progress, executor=executor)

    @cached_property
    def J_start(self):
        """(J, unreached pixels) of the initial positions."""
        return coverage_cost(self.grid, self.phi_nodes, self.xy0)


def run_settings(settings: dict) -> dict:
    """The settings of a run: the defaults overlaid by ``settings``, checked
    (those of the output, which do not change the result, left out)."""
    merged = _settings.merge("cover", _settings.check_all(dict(settings)))
    output = _settings.names("cover", groups=("output",))
    return {name: value for name, value in merged.items() if name not in output}


def prepare(occupancy: OccupancyMap, settings: dict, *, xy0: np.ndarray | None = None,
            phi_image: np.ndarray | None = None, progress: Callable[[str], None] | None = None,
            like: Scene | None = None) -> Scene:
    """The map's GVG and cells, where the robots fit, the density, and the
    robots' initial positions: the part of a run that does not depend on the
    method.

    The covered pixels (the domain of J) are every processed free pixel
    (``gvg_cells.png > 0``), also those of free components left without a
    robot, which count as unreached. Random starts are drawn from the
    drivable pixels (:mod:`gvgraster.coverage.cspace`); a ``start`` file's robot off
    them first drives onto them (with a warning).

    Parameters
    ----------
    occupancy : gvgraster.io.occupancy.OccupancyMap
    settings : dict
        Settings of :mod:`gvgraster.settings` (missing ones take their defaults).
    xy0 : (K, 2) float, optional
        The robots' start positions (world x, y), needed when ``settings``
        name a start file (:func:`gvgraster.io.inputs.read_inputs` reads
        it); else drawn at random.
    phi_image : (H, W) float, optional
        The density on every pixel, needed when ``settings`` name a density
        image (read likewise); it overrides ``density``.
    progress : callable(str), optional
    like : Scene, optional
        A scene of the same ``occupancy`` made with the same map settings
        (those of reading, of the GVG and of the density), whose map's work
        this one shares: the GVG, the cells, the density, the C-space and
        what :meth:`Scene.once` made (a sweep's runs on one map). Only the
        robots are placed anew.

    Returns
    -------
    Scene
    """
    say = progress or (lambda message: None)
    settings = run_settings(settings)
    for name, value in (("start", xy0), ("density_image", phi_image)):
        if settings[name] is not None and value is None:
            raise ValueError(f"the {name} file is read by gvgraster.io.inputs.read_inputs, not here: pass what it "
                             "returns")
    place_rng = np.random.default_rng(np.random.SeedSequence(settings["seed"]).spawn(2)[0])
    if like is None:
        scene = _map_work(occupancy, settings, phi_image, say)
    elif like.map_gvg.occupancy is not occupancy:
        raise ValueError("like is a scene of another map")
    else:
        scene = replace(like, seconds={})
    map_gvg, cspace, edge_masses = scene.map_gvg, scene.cspace, scene.edge_masses
    component_of, components = scene.component_of, scene.components
    if xy0 is not None:
        xy0 = _check_start(map_gvg.gvg.frame, map_gvg.cells, np.asarray(xy0, float), settings["start"])
    else:
        counts = split_robots(settings["robots"], [edge_masses[component_of[1:] == c].sum() for c in components])
        xy0 = _place(map_gvg, cspace, component_of, components, counts, place_rng)
    entry, legs = _entries(scene.grid, cspace, xy0, settings["start"])
    return replace(scene, xy0=xy0, entry=entry, entry_legs=legs)


def _map_work(occupancy, settings, phi_image, say):
    """:func:`prepare`'s work on the map alone: a Scene without robots."""
    map_gvg = build_map_gvg(occupancy, gvg=settings["gvg"], component=settings["component"],
                            min_obstacle_area=settings["min_obstacle_area"], spur_length=settings["spur_length"],
                            robot_radius=settings["robot_radius"], progress=say)
    map_gvg = replace(map_gvg, gvg=map_gvg.gvg.after_cells())  # the rest reads only its clearance
    seconds = dict(map_gvg.seconds)
    gvg, edge_cells = map_gvg.gvg, map_gvg.cells
    t = time.perf_counter()
    say("density and cell masses")
    if settings["density"] is None and phi_image is None:  # uniform: the masses are the areas (see Scene.phi)
        phi = None
        edge_masses = cell_areas(edge_cells, gvg.n_edges, pixel_area=gvg.resolution ** 2)
    else:
        phi = density_map(gvg.frame, edge_cells > 0, density=settings["density"], image=phi_image)
        edge_masses = cell_masses(edge_cells, phi, gvg.resolution ** 2, gvg.n_edges)
    seconds["density"] = time.perf_counter() - t
    labels = map_gvg.components  # with component="all"
    if labels is not None:
        component_of = np.array([0] + [int(labels[tuple(d["pixels"][0])]) for d in gvg.edges()], dtype=int)
    else:
        component_of = np.zeros(gvg.n_edges + 1, int)
    t = time.perf_counter()
    say("where the robots fit")
    cspace = map_gvg.cspace
    grid = cspace.covered
    components = [c for c in sorted(set(component_of[1:].tolist())) if c in cspace.rooms]
    if not components:
        raise MapError(f"{occupancy.source}: no covered pixel has a clearance of at least the robot's radius "
                       f"{settings['robot_radius']:g}: no robot fits anywhere; give a smaller radius than ",
                       Param("robot_radius", f"{settings['robot_radius']:g}"))
    if cspace.left_out["components"]:
        warnings.warn(GvgrasterWarning(
            f"{len(cspace.left_out['components'])} free components are narrower everywhere than a robot of radius "
            f"{settings['robot_radius']:g}: no robot goes there (listed in run.json)"), stacklevel=3)
    seconds["cspace"] = time.perf_counter() - t
    none = np.zeros((0, 2))
    return Scene(map_gvg, phi, edge_masses, component_of, components, grid, cspace, none, none, [], seconds)


@dataclass
class CoverRun:
    """Everything a cover run computed (see :func:`run_cover`).

    The cost H of the cells' coverage is ``coverage.cost`` (per step), J
    the geodesic cost at the start, after balancing and at the end. The
    stages' configurations are :meth:`trajectory`; what the robots drive is
    ``motion`` (:class:`gvgraster.coverage.motion.Motion`).
    """

    settings: dict
    map_gvg: MapGVG
    masses: np.ndarray             # (G,) of the merged cells
    allocation: Allocation
    routes: list[Route]
    balance_positions: np.ndarray  # (R + 1, K, 2) at the start and after every round of transfers
    balance_cells: np.ndarray      # (R + 1, K)
    coverage: CoverageResult
    robot_order: np.ndarray        # robot id of every coverage column
    group: np.ndarray              # (E + 1,) merged cell of every GVG edge id
    cells: np.ndarray              # (H, W) merged cell labels
    motion: Motion                 # what the robots drive
    scene: Scene                   # what the run started from
    seconds: dict = field(default_factory=dict)
    uncovered: list = field(default_factory=list)  # px of the free components left without a robot
    J: dict = field(default_factory=dict)  # the geodesic cost at start, balanced (or None) and final; unreached_pixels
    polish: LloydResult | None = None  # the polish (robots in id order), if any

    @property
    def gvg(self):
        """The :class:`gvgraster.gvg.extract.GVG`."""
        return self.map_gvg.gvg

    @property
    def phi(self):
        """(H, W) the density (:attr:`Scene.phi`)."""
        return self.scene.phi

    @property
    def H(self):
        """(T + 1,) the cost H of the cells' coverage at every step."""
        return self.coverage.cost

    def trajectory(self):
        """(T + 1, K, 2) the configurations of every step of every stage (the
        robots by id): the start on the drivable pixels and every round of
        transfers, the coverage, the polish. With motion "phases" the robots
        drive from each to the next; with "plan", only to the last (their
        goals matched anew, see :attr:`final`)."""
        parts = [self.balance_positions, self.coverage.positions[:, np.argsort(self.robot_order)]]
        if self.polish is not None:
            parts.append(self.polish.positions[1:])
        return np.concatenate(parts)

    @property
    def steps(self):
        """T, the steps of :meth:`trajectory`, without building it."""
        polish = 0 if self.polish is None else self.polish.steps
        return len(self.balance_positions) + len(self.coverage.positions) + polish - 1

    @property
    def final(self):
        """(K, 2) where every robot (by id) ends, as it drives."""
        return self.motion.last


def run_cover(occupancy: OccupancyMap, settings: dict, *, xy0: np.ndarray | None = None,
              phi_image: np.ndarray | None = None, progress: Callable[[str], None] | None = None,
              scene: Scene | None = None, threads: int = 2, keep: dict | None = None,
              balanced_J: bool = True) -> CoverRun:
    """Run ``cover`` on a map: the paper's method, or our variants of it.

    Parameters
    ----------
    occupancy : gvgraster.io.occupancy.OccupancyMap
    settings : dict
        Settings of :mod:`gvgraster.settings`; missing ones take their
        defaults, an unknown name is a TypeError.
    xy0, phi_image : ndarray, optional
        What the start file and the density image hold (see :func:`prepare`).
    progress : callable(str), optional
    scene : Scene, optional
        What :func:`prepare` made of the same map and settings (so that
        several methods share it); made here if not given.
    threads : int
        2: what no stage waits for at once runs on a second thread (the
        kernels let go of the GIL); 1: everything in this thread, for a run
        that owns one core (a sweep's worker). The result is the same.
    keep : dict, optional
        Where runs of one ``scene`` keep for each other what they would
        make again for the same merged cells (compare's methods): under
        the cells' group (``group.tobytes()``), a dict of their Frenet
        frames (``"frames"``) and their split grid (``"in_cells"``). The
        caller owns it, and drops what no later run needs, so that a single
        run holds nothing past its need.
    balanced_J : bool
        Measure J after the balancing (``J["balanced"]``, which run.json
        reports); False leaves it None and saves a pass over the pixels, for
        a caller that reads only J at the start and at the end (compare's
        rows, and a sweep's without run files).

    Returns
    -------
    CoverRun
    """
    say = progress or (lambda message: None)
    settings = run_settings(settings)
    if scene is None:
        scene = prepare(occupancy, settings, xy0=xy0, phi_image=phi_image, progress=say)
    seconds = dict(scene.seconds)
    balance_rng = np.random.default_rng(np.random.SeedSequence(settings["seed"]).spawn(2)[1])
    gvg, edge_cells, xy0, cspace = scene.map_gvg.gvg, scene.map_gvg.cells, scene.entry, scene.cspace

    t = time.perf_counter()
    adjacency = scene.adjacency  # shared by the runs of one scene (compare's methods)
    rows, cols, _ = gvg.frame.pixel_of(xy0)
    robots, uncovered = _robot_components(scene, edge_cells[rows, cols])
    moments = scene.moments if settings["merge"] else None
    standable = cspace.room(edge_cells, gvg.n_edges) > 0
    group, parts = merge_components(adjacency, scene.edge_masses, scene.component_of, robots, moments=moments,
                                    merge=settings["merge"], standable=standable, radius=cspace.radius)
    n_cells = int(group.max())
    if n_cells < sum(ids.size for ids in parts):
        say(f"merged {sum(ids.size for ids in parts)} cells into {n_cells} (every cell's share >= 1 robot)")
    cells = group[edge_cells]
    masses = np.bincount(group[1:], weights=scene.edge_masses, minlength=n_cells + 1)[1:]
    cell0 = cells[rows, cols]
    kept = None if keep is None else keep.setdefault(group.tobytes(), {})  # what runs with these cells share
    grid, phi_nodes = scene.grid, scene.phi_nodes
    # on a second core (the kernels let go of the GIL), one thing at a time:
    # law voronoi's coarse graph while the robots are balanced and the
    # polish's is built, the Frenet laws' frames beside this thread's, the
    # geodesic Lloyds' passes for J at their start, and J at the start and
    # after the balancing, which nothing waits for but the end (seconds["J"]
    # is that wait): beside the Frenet laws' coverage, and after law
    # voronoi's, whose start's pass comes first
    with second_thread(threads) as pool:
        in_cells = None
        if settings["law"] == "voronoi" and settings["coarse"]:
            in_cells = pool.submit(scene.once, ("in_cell_graph", len(xy0), group.tobytes()),
                                   lambda: in_cell_graph(grid, cells, phi_nodes, len(xy0), allowed=cspace.allowed))

        def passes_for_J():
            balanced = pool.submit(coverage_cost, grid, phi_nodes, balance_xy[-1]) if balanced_J else None
            return pool.submit(lambda: scene.J_start), balanced

        say(f"balancing {len(xy0)} robots over {n_cells} cells ({settings['method']})")
        alloc = allocate_parts(masses, merged_graph(adjacency, group), np.bincount(cell0 - 1, minlength=n_cells),
                               [np.unique(group[ids]) - 1 for ids in parts], method=settings["method"],
                               rounds2=settings["rounds"], rng=balance_rng)
        seconds["balance"] = time.perf_counter() - t

        t = time.perf_counter()
        transfers = net_transfers([(r, a + 1, b + 1) for r, a, b in alloc.transfers])
        say(f"driving {len(transfers)} robots along the GVG (net of {len(alloc.transfers)} passes)")
        routes, xy1, cell1 = plan_transfers(gvg, cspace, cells, xy0, cell0, transfers, group=group, keep=kept)
        balance_xy, balance_cells, balance_legs = transfer_rounds(routes, xy0, cell0)
        seconds["transfers"] = time.perf_counter() - t

        def report(step, cost):
            if step % 50 == 0:
                say(f"coverage step {step}/{settings['steps']}, H = {cost:.6g}")

        if settings["polish"] and settings["coarse"]:
            scene.coarse_graph  # noqa: B018 - built here, while law voronoi's is built on the other core
        t = time.perf_counter()
        if settings["law"] == "voronoi":
            say("coverage: geodesic Lloyd inside each cell")
            # before a polish, which starts on a coarse graph of its own, the
            # in-cell pixel steps would be lost (baselines' module notes)
            coarse = None if in_cells is None else in_cells.result()
            coverage, order = cover_voronoi(grid, cells, phi_nodes, xy1, cell1, steps=settings["steps"],
                                            coarse=coarse, refine=not settings["polish"], allowed=cspace.allowed,
                                            progress=report, executor=pool)
            J_at_start, J_balanced = passes_for_J()
        else:
            say("Frenet frames of the cells")
            frames, starts, insides, order = cell_frames(gvg, cells, group, scene.phi, xy1, cell1,
                                                         drivable=cspace.drivable, executor=pool, keep=kept)
            seconds["frames"] = time.perf_counter() - t
            J_at_start, J_balanced = passes_for_J()
            t = time.perf_counter()
            coverage = run_coverage(frames, starts, gain=settings["gain"], dt=settings["dt"],
                                    steps=settings["steps"], inside=insides, progress=report, law=settings["law"])
        seconds["coverage"] = time.perf_counter() - t

        polish, final = _polish(scene, coverage.positions[-1][np.argsort(order)], settings, say, seconds, pool)
        t = time.perf_counter()
        say(f"motion ({settings['motion']}): robots of radius {cspace.radius:g} at {settings['max_speed']:g} a unit "
            "of time")
        motion = _motion(scene, settings, balance_legs, coverage.positions[:, np.argsort(order)], polish, final, pool)
        seconds["motion"] = time.perf_counter() - t
        t = time.perf_counter()
    J = {"start": J_at_start.result(), "balanced": (None, 0) if J_balanced is None else J_balanced.result(),
         # the polish ends where it measured J (on the same grid): no pass more
         "final": (float(polish.cost[-1]), polish.unreached) if polish is not None
         else coverage_cost(grid, phi_nodes, final)}
    seconds["J"] = time.perf_counter() - t
    return CoverRun(settings, scene.map_gvg, masses, alloc, routes, balance_xy, balance_cells,
                    coverage, order, group, cells, motion, scene, seconds, uncovered,
                    J={**{name: j for name, (j, _) in J.items()}, "unreached_pixels": J["final"][1]},
                    polish=polish)


def _motion(scene, settings, balance_legs, coverage, polish, final, executor):
    """What the robots drive (see the module notes): from their starts onto
    the drivable pixels, then to the goals ``final`` (K, 2) by the assignment
    (motion "plan"), or ("phases") the transfers' routes round by round
    (``balance_legs``), every step of the ``coverage`` (T + 1, K, 2) (robots
    by id; its first configuration is where the robots are placed in their
    cells) and of the ``polish`` (a LloydResult, or None); the plan's
    passes also on the ``executor``'s thread."""
    drive = Drive(scene.xy0, settings["max_speed"], settings["dt"])
    drive.step(scene.entry_legs, "enter")
    if settings["motion"] == "plan":
        drive.step(drive_to_goals(scene.cspace, scene.entry, final, executor=executor), "drive")
        return drive.motion()
    for legs in balance_legs:  # the routes along the GVG, round by round
        drive.step(legs, "balance")
    drive_steps(drive, np.concatenate([drive.here[None], coverage]), "coverage", scene.cspace)
    if polish is not None:
        drive_steps(drive, polish.positions, "polish", scene.cspace)
    return drive.motion()


def _polish(scene, positions, settings, say, seconds, executor):
    """With ``polish``, geodesic Lloyd over all covered pixels from
    ``positions``: (its LloydResult, the final positions); else (None, positions)."""
    if not settings["polish"]:
        return None, positions
    t = time.perf_counter()
    say("polish: geodesic Lloyd over all covered pixels")

    def report(step, j):
        if step % 50 == 0:
            say(f"polish step {step}, J = {j:.6g}")

    polish = scene.geodesic_lloyd(positions, settings, progress=report, executor=executor)
    seconds["polish"] = time.perf_counter() - t
    return polish, polish.positions[-1]


def _robot_components(scene, cell_of_robot):
    """The robots of every free component that holds one ({component:
    count}, in order), and the sizes of those left without one (with a
    warning)."""
    counts = np.bincount(np.searchsorted(scene.components, scene.component_of[cell_of_robot]),
                         minlength=len(scene.components))
    uncovered = []
    if not counts.all():  # the lightest components, or those where no start robot is
        sizes = np.bincount(scene.map_gvg.components.ravel())  # after the specks were removed
        uncovered = [int(sizes[c]) for c, k in zip(scene.components, counts) if k == 0]
        warnings.warn(GvgrasterWarning(
            f"{len(cell_of_robot)} robots for {len(scene.components)} free components: {len(uncovered)} get no "
            "robot and are not covered (listed in run.json); add robots to cover them"), stacklevel=3)
    return {c: int(k) for c, k in zip(scene.components, counts) if k}, uncovered


def cover(map: str | os.PathLike | OccupancyMap, /, *, progress: Callable[[str], None] | None = None,
          **settings) -> CoverRun:
    """The whole run on a map (the settings are listed below).

    Parameters
    ----------
    map : str, os.PathLike or gvgraster.io.occupancy.OccupancyMap
        A map file (read with the settings unknown, max_pixels, resolution
        and origin), or a map already read.
    progress : callable(str), optional
        Called with a short message before each stage.
    **settings
        Keyword-only; see the list below. An unknown name is a TypeError
        that names it, a bad value a ValueError.

    Returns
    -------
    CoverRun
        The GVG (``.gvg``), the cells (``.cells``), the allocation, the
        trajectories (``.trajectory()``), H (``.H``) and J (``.J``).
    """
    written = [name for name in settings if name in _settings.names("cover", groups=("output",))]
    if written:
        raise TypeError(f"cover() takes no {written[0]!r}: it writes nothing; pass the result to write_results")
    values = run_settings(settings)
    if isinstance(map, OccupancyMap):
        defaults = _settings.defaults()
        reader = [name for name in _settings.names("cover", groups=("read",)) if values[name] != defaults[name]]
        if reader:
            raise ValueError(f"{reader[0]} applies when map is a file, not an OccupancyMap")
        occupancy = map
    else:
        occupancy = read_occupancy(map, values)
    return run_cover(occupancy, values, progress=progress, **read_inputs(values, occupancy.free.shape))


def _signature_from_table(function):
    """Give ``function`` (map, /, *, progress, **settings) the signature and
    the parameter list of the cover settings, from the table, for help()."""
    table = [s for s in _settings.SETTINGS if "cover" in s.commands and s.group != "output"]
    keyword = inspect.Parameter.KEYWORD_ONLY
    function.__signature__ = inspect.Signature(
        [inspect.Parameter("map", inspect.Parameter.POSITIONAL_ONLY)]
        + [inspect.Parameter(s.name, keyword, default=s.default) for s in table]
        + [inspect.Parameter("progress", keyword, default=None)])
    kinds = {"int": "int", "float": "float", "bool": "bool", "text": "str", "path": "str or os.PathLike",
             "pair": "(float, float)"}
    lines = []
    for s in table:
        kind = "{" + ", ".join(map(repr, s.choices)) + "}" if s.kind == "choice" else kinds[s.kind]
        lines.append(f"{s.name} : {kind}, default {s.default!r}")
        lines += textwrap.wrap(s.help[0].upper() + s.help[1:] + (f" ({s.unit})." if s.unit else "."), 72,
                               initial_indent="    ", subsequent_indent="    ")
    if function.__doc__ is not None:  # None under python -OO
        function.__doc__ += "\n    Settings\n    --------\n" + textwrap.indent("\n".join(lines), "    ") + "\n"
    return function


_signature_from_table(cover)
