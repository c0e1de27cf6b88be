"""What the robots drive: straight moves inside the C-space, at a bounded speed.

A run's stages compute *configurations*, where every robot is after each of
their steps; this module turns them into motion that robots with a body and
a top speed can drive (DESIGN item 10), and measures what it wrote.

Legs
    One robot's drive in one step is a *leg*: a polyline of world points,
    every piece a straight segment on drivable pixels
    (:mod:`gvgraster.coverage.cspace`). :func:`legs_between` makes the legs of moves
    between two drivable points: the straight segment where it stays on
    drivable pixels, else a shortest path on their grid (8-connected, no
    corner cut), written as its corners.
Time
    All legs of a step start together, when the last leg of the step before
    has ended; a robot drives its leg at ``max_speed`` and then waits. Every
    piece longer than ``max_speed * dt`` is cut into equal pieces, so that
    no two consecutive rows of a robot are more than ``dt`` apart while it
    moves, and no move is longer than ``max_speed * dt``.
Rows
    :class:`Motion` holds the rows: a robot's time, position and phase at its
    start (t = 0), at every corner and cut of its legs, and where it waits
    before a leg; between two of its rows it moves along the straight segment
    at constant speed, and after its last row it stands still. A robot that
    does not move in a step has no row in it.
Plan, then drive
    :func:`assign_goals` matches robots to goals by the least total path
    length: least-cost matchings (shortest augmenting paths, as
    ``scipy.optimize.linear_sum_assignment`` finds them) on geodesic
    distances, computed only where the matching needs them (see its notes).

Shapes: K robots; R rows; P points of a leg; G goals.
"""

from __future__ import annotations

from concurrent.futures import Executor
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.spatial import cKDTree

from gvgraster._raster import segments_clear
from gvgraster._threads import share
from gvgraster.coverage._assign import Matching
from gvgraster.coverage.cspace import CSpace
from gvgraster.frame import Frame

__all__ = ["Motion", "Drive", "legs_between", "drive_steps", "corners", "assign_goals",
           "drive_to_goals", "through_walls", "summary", "measure", "paths_geojson"]


@dataclass(frozen=True, eq=False)
class Motion:
    """The rows of what the robots drive (see the module notes).

    Attributes
    ----------
    t : (R,) float
        Time of every row; the rows are in order of time, then robot.
    robot : (R,) int64
    xy : (R, 2) float
        World position.
    phase : (R,) int64
        Index into ``phases`` of the phase whose leg the row belongs to.
    phases : tuple of str
        ``phases[0]`` is ``"start"``, the rows at t = 0.
    robots : int
        K.
    """

    t: np.ndarray
    robot: np.ndarray
    xy: np.ndarray
    phase: np.ndarray
    phases: tuple
    robots: int

    @cached_property
    def by_robot(self) -> np.ndarray:
        """(R,) the rows in order of robot, then time."""
        return np.lexsort((self.t, self.robot))

    @cached_property
    def bounds(self) -> np.ndarray:
        """(K + 1,) robot k's rows are ``by_robot[bounds[k]:bounds[k + 1]]``."""
        return np.searchsorted(self.robot[self.by_robot], np.arange(self.robots + 1))

    @cached_property
    def step(self) -> np.ndarray:
        """(R,) the index of every row's time among the distinct times of all
        rows (0 at t = 0): trajectory.csv's ``step``."""
        return np.unique(self.t, return_inverse=True)[1].ravel()

    def rows_of(self, robot: int) -> tuple[np.ndarray, np.ndarray]:
        """(t (n,), xy (n, 2)) of one robot's rows, in time order."""
        rows = self.by_robot[self.bounds[robot]:self.bounds[robot + 1]]
        return self.t[rows], self.xy[rows]

    def moves(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every move: (start (M, 2), end (M, 2), robot (M,)), from one row of a
        robot to its next."""
        rows = self.by_robot
        same = self.robot[rows[1:]] == self.robot[rows[:-1]]
        return self.xy[rows[:-1][same]], self.xy[rows[1:][same]], self.robot[rows[1:][same]]

    @property
    def makespan(self) -> float:
        """The time of the last arrival."""
        return float(self.t.max(initial=0.0))

    @cached_property
    def first(self) -> np.ndarray:
        """(K, 2) every robot's first position."""
        return self.xy[self.by_robot[self.bounds[:-1]]]

    @cached_property
    def last(self) -> np.ndarray:
        """(K, 2) every robot's last position."""
        return self.xy[self.by_robot[self.bounds[1:] - 1]]

    def at(self, times: np.ndarray, robots=None) -> np.ndarray:
        """(T, K', 2) the positions at each of ``times`` (T,) of every robot,
        or of the robots ``robots`` (K',)."""
        times = np.asarray(times, float)
        robots = range(self.robots) if robots is None else robots
        out = np.empty((times.size, len(robots), 2))
        for i, k in enumerate(robots):
            t, xy = self.rows_of(k)
            out[:, i, 0] = np.interp(times, t, xy[:, 0])
            out[:, i, 1] = np.interp(times, t, xy[:, 1])
        return out


class Drive:
    """Builds a :class:`Motion` step by step (see the module notes).

    Parameters
    ----------
    start : (K, 2) float
        World positions at t = 0.
    max_speed : float
        World units per unit time, > 0.
    dt : float
        The longest time between two rows of a moving robot, > 0.
    """

    def __init__(self, start, max_speed: float, dt: float):
        start = np.asarray(start, float).reshape(-1, 2)
        self.speed, self.dt = float(max_speed), float(dt)
        self.now = 0.0
        self.here = start.copy()
        self.last = np.zeros(len(start))  # the time of each robot's last row
        self.phases = ["start"]
        self.rows = [(np.zeros(len(start)), np.arange(len(start)), start.copy(), np.zeros(len(start), np.int64))]

    def step(self, legs: list, phase: str) -> None:
        """Drive one step: ``legs`` is a list of (robot, (P, 2) world
        polyline from where the robot is); every leg starts now, and the
        step ends with its last arrival. Pieces shorter than a billionth of
        ``max_speed * dt`` (rounding, not motion) are left out."""
        legs = [(r, _dedupe(np.asarray(p, float), 1e-9 * self.speed * self.dt)) for r, p in legs]
        legs = [(r, p) for r, p in legs if len(p) > 1]
        if not legs:
            return
        if phase not in self.phases:
            self.phases.append(phase)
        code = self.phases.index(phase)
        robots = np.array([r for r, _ in legs], np.int64)
        if len(np.unique(robots)) != len(robots):
            raise ValueError("a robot has two legs in one step")
        waiting = robots[self.last[robots] < self.now]
        if waiting.size:  # it stood still until now
            self._add(np.full(waiting.size, self.now), waiting, self.here[waiting], code)
        points = [p for _, p in legs]
        counts = np.array([len(p) for p in points])
        pts = np.concatenate(points)
        leg_of = np.repeat(np.arange(len(points)), counts)
        starts = np.cumsum(counts) - counts
        if np.abs(pts[starts] - self.here[robots]).max() > 1e-9 * max(1.0, np.abs(pts).max()):
            raise ValueError("a leg does not start where its robot is")
        pts[starts] = self.here[robots]
        seg = np.flatnonzero(leg_of[1:] == leg_of[:-1])  # the pieces (point seg to seg + 1)
        a, b = pts[seg], pts[seg + 1]
        length = np.hypot(*(b - a).T)
        arc = np.cumsum(length)
        before = arc - length  # arc at the piece's start, from the leg's start
        leg_first = np.searchsorted(seg, starts)  # the first piece of every leg
        before -= np.repeat((arc - length)[leg_first], np.diff(np.r_[leg_first, seg.size]))
        cuts = np.maximum(1, np.ceil(length / (self.speed * self.dt) - 1e-9)).astype(np.int64)  # (rounding)
        piece = np.repeat(np.arange(seg.size), cuts)
        k = np.arange(piece.size) - np.repeat(np.cumsum(cuts) - cuts, cuts) + 1
        f = k / cuts[piece]
        xy = a[piece] + f[:, None] * (b - a)[piece]
        end = k == cuts[piece]
        xy[end] = b[piece[end]]  # corners exactly
        t = self.now + (before[piece] + f * length[piece]) / self.speed
        robot = robots[leg_of[seg[piece]]]
        self._add(t, robot, xy, code)
        ends = np.r_[np.flatnonzero(np.diff(robot)), robot.size - 1]  # the last row of every leg
        self.here[robot[ends]] = xy[ends]
        self.last[robot[ends]] = t[ends]
        self.now = float(t[ends].max())

    def _add(self, t, robot, xy, code):
        self.rows.append((t, robot, xy, np.full(len(t), code, np.int64)))

    def motion(self) -> Motion:
        """The rows so far, in order of time, then robot."""
        t, robot, xy, phase = (np.concatenate(part) for part in zip(*self.rows))
        order = np.lexsort((robot, t))
        return Motion(t[order], robot[order], xy[order], phase[order], tuple(self.phases), len(self.here))


def corners(rc: np.ndarray) -> np.ndarray:
    """The corners of a pixel path (P, 2) of 8-adjacent (row, col): its ends
    and the pixels where its direction changes (the straight runs between
    them are the path)."""
    rc = np.asarray(rc)
    if len(rc) <= 2:
        return rc
    step = np.diff(rc, axis=0)
    turn = np.flatnonzero((step[1:] != step[:-1]).any(axis=1)) + 1
    return rc[np.r_[0, turn, len(rc) - 1]]


def _path_points(cspace: CSpace, nodes: np.ndarray) -> np.ndarray:
    """World points of the corners of a path of nodes of the drivable grid."""
    grid = cspace.grid
    return grid.frame.centres(*corners(np.column_stack(np.divmod(grid.pixels[nodes], grid.shape[1]))).T)


def legs_between(cspace: CSpace, a: np.ndarray, b: np.ndarray) -> list:
    """The legs (P, 2) of the moves ``a[i] -> b[i]`` between drivable world
    points ((M, 2) each): the straight segment where it stays on drivable
    pixels (one test of all of them), else from ``a[i]`` to its pixel's
    centre, the corners of a shortest path on the drivable grid, and on to
    ``b[i]`` (the first and last pieces inside the ends' own pixels)."""
    a, b = np.asarray(a, float).reshape(-1, 2), np.asarray(b, float).reshape(-1, 2)
    frame = cspace.grid.frame
    ra, ca = frame.to_pixel(a[:, 0], a[:, 1])
    rb, cb = frame.to_pixel(b[:, 0], b[:, 1])
    straight = segments_clear(cspace.drivable, np.column_stack([ra, ca]), np.column_stack([rb, cb]))
    legs = [np.array([p, q]) for p, q in zip(a, b)]
    bent = np.flatnonzero(~straight)
    if bent.size:
        grid = cspace.grid
        ends = grid.nodes_of(np.concatenate([a[bent], b[bent]]))
        if (ends < 0).any() or not cspace.allowed[ends].all():
            raise ValueError("a move starts or ends off the drivable pixels")
        for i, s, g in zip(bent, ends[:bent.size], ends[bent.size:]):
            path = _path_points(cspace, grid.routes(int(s), [int(g)], until=0)[2][0])
            legs[i] = _dedupe(np.concatenate([a[i:i + 1], path, b[i:i + 1]]))
    return legs


def drive_steps(drive: Drive, positions: np.ndarray, phase: str, cspace: CSpace | None = None) -> None:
    """Drive the steps of a run of configurations ``positions`` (T + 1, K, 2)
    (the first where the robots are): every robot that moves in a step by
    :func:`legs_between` on ``cspace``, or in a straight line without it
    (the Euclidean Lloyd's jumps, which are its own)."""
    positions = np.asarray(positions, float)
    moved = np.argwhere((positions[:-1] != positions[1:]).any(axis=2))  # (step, robot) of every move
    a, b = positions[moved[:, 0], moved[:, 1]], positions[moved[:, 0] + 1, moved[:, 1]]
    legs = [np.array([p, q]) for p, q in zip(a, b)] if cspace is None else legs_between(cspace, a, b)
    by_step = np.searchsorted(moved[:, 0], np.arange(len(positions)))
    for step in range(len(positions) - 1):
        drive.step([(int(moved[i, 1]), legs[i]) for i in range(by_step[step], by_step[step + 1])], phase)


def _dedupe(points, tol=0.0):
    """``points`` without consecutive repeats (nearer than ``tol`` to the
    point before)."""
    keep = np.r_[True, np.hypot(*np.diff(points, axis=0).T) > tol]
    return points[keep]


def assign_goals(grid, starts: np.ndarray, goals: np.ndarray, *, parts: tuple | None = None,
                 executor: Executor | None = None) -> tuple[np.ndarray, list]:
    """Robots matched to goals by the least total shortest-path length on
    ``grid`` (a :class:`gvgraster.coverage.geodesic.Grid`).

    Parameters
    ----------
    grid : gvgraster.coverage.geodesic.Grid
    starts, goals : (K,) int
        Nodes of the robots and of the goals.
    parts : ((K,) int, (K,) int), optional
        The connected part of the grid of every start and every goal, where
        the grid has several (a start reaches only the goals of its part);
        default one part.
    executor : concurrent.futures.Executor, optional
        Where a second thread makes passes too (the kernel lets go of the
        GIL): the passes of one matching, and the landmarks', are
        independent, and their results are taken in order, so the answer
        is the same.

    Returns
    -------
    goal : (K,) int64
        The index into ``goals`` of every robot's goal.
    paths : list of (P,) int64
        Every robot's shortest path to its goal, in nodes.

    Notes
    -----
    A least-cost matching (:class:`gvgraster.coverage._assign.Matching`,
    the method of ``scipy.optimize.linear_sum_assignment``) on a matrix that
    holds the geodesic distance where it is known and a lower bound elsewhere: at
    first the octile distance (the grid's without walls). Of every pair that
    the matching uses but does not know, the path of one bend
    (:meth:`Grid.bends`) gives the distance where the steps allow it (the
    octile one); else an A* pass that aims at that goal (:meth:`Grid.routes`)
    settles it and the goals it passes, and raises the others' bounds. When
    the matching uses known distances only, it is optimal for the exact
    matrix too: its cost is exact, and every other matching costs at least
    its lower bound. A known distance enters the matrix only where it
    exceeds the bound by more than a relative 1e-9 (the matching is optimal
    to that), so that rounding does not move the matching from one of equal
    cost to the next and ask for their passes. The entries only rise, so
    every matching after the first starts from the last one's dual prices
    and re-matches only the rows whose matched entry rose.

    Where walls part many pairs (``LANDMARK_AFTER`` of one matching without
    a bend), whole passes from ``LANDMARKS`` landmarks, the extreme covered
    pixels along the two diagonals, raise every bound to the triangle
    inequality's ``|d(L, goal) - d(L, start)|`` (ALT, Goldberg and Harrelson
    2005): walls that the octile distance ignores then price the pairs
    before a pass is made, and far fewer matchings and passes follow.
    """
    starts, goals = np.asarray(starts, np.int64), np.asarray(goals, np.int64)
    k = len(starts)
    width = grid.shape[1]
    rs, cs = np.divmod(grid.pixels[starts], width)
    rg, cg = np.divmod(grid.pixels[goals], width)
    dr, dc = np.abs(rs[:, None] - rg[None]), np.abs(cs[:, None] - cg[None])
    cost = grid.resolution * (np.maximum(dr, dc) + (np.sqrt(2.0) - 1.0) * np.minimum(dr, dc)) * (1 - 1e-12)
    known = np.zeros((k, k), bool)
    if parts is not None:
        apart = np.asarray(parts[0])[:, None] != np.asarray(parts[1])[None]
        cost[apart], known[apart] = np.inf, True
    paths: dict = {}
    landmarks = False
    matching, rows = Matching(k), np.arange(k)  # the bounds only rise: each matching starts from the last one's prices
    while True:
        cols = matching.solve(cost)
        missing = np.flatnonzero(~known[rows, cols])
        if not missing.size:
            return cols, [paths[i, j] for i, j in zip(rows, cols)]
        bent = grid.bends(starts[rows[missing]], goals[cols[missing]])
        if not landmarks and np.count_nonzero(bent == 0) >= LANDMARK_AFTER:
            landmarks = True
            raised = _landmark_bounds(grid, starts, goals, executor) * (1 - 1e-12)
            cost = np.where(~known & (raised > cost), raised, cost)
            continue
        walled = [(int(i), int(j)) for i, j, which in zip(rows[missing], cols[missing], bent) if not which]
        passes = share(lambda pair: grid.routes(int(starts[pair[0]]), goals, until=pair[1]), walled, executor)
        for i, j, which in zip(rows[missing], cols[missing], bent):
            if which:
                known[i, j] = True
                paths[i, j] = grid.bend_path(int(starts[i]), int(goals[j]), int(which))
                continue
            dist, low, found = passes[int(i), int(j)]  # one pass a row: no pass changes another's
            cost[i] = np.where(low > cost[i] * (1 + 1e-9), low, cost[i])
            for g in np.flatnonzero(np.isfinite(dist) & ~known[i]):
                known[i, g], paths[i, g] = True, found[g]


# assign_goals' landmarks: how many, and after how many pairs of one
# matching that walls part (each landmark is one pass over the whole grid,
# which costs about what ten passes of parted pairs cost on a 4096^2 floor plan).
LANDMARKS = 4
LANDMARK_AFTER = 16


def _landmark_bounds(grid, starts: np.ndarray, goals: np.ndarray, executor: Executor | None = None) -> np.ndarray:
    """(K, G) lower bounds of the distances from the nodes ``starts`` to the
    nodes ``goals``: the greatest ``|d(L, goal) - d(L, start)|`` over the
    landmarks L (0 where a landmark reaches only one of them)."""

    def distances(landmark):
        with grid.workspace.arrays(grid.n) as out:  # memory of an earlier pass's, not new pages
            dist = grid.nearest([landmark], out=out)[0]
            return dist[starts][:, None], dist[goals][None]

    bound = np.zeros((len(starts), len(goals)))
    for ds, dg in share(distances, _diagonal_extremes(grid)[:LANDMARKS], executor).values():
        gap = np.abs(ds - dg)
        gap[~(np.isfinite(ds) & np.isfinite(dg))] = 0.0
        np.maximum(bound, gap, out=bound)
    return bound


def _diagonal_extremes(grid) -> list:
    """The nodes of ``grid`` of greatest row + col, row - col, col - row and
    -row - col (of equal ones the first), without repeats: from every row's
    first and last covered pixel."""
    free = grid.padded[1:-1, 1:-1] >= 0
    rows = np.flatnonzero(free.any(axis=1))
    first = free[rows].argmax(axis=1)
    last = grid.shape[1] - 1 - free[rows, ::-1].argmax(axis=1)
    picks = [(rows + last, last), (rows - first, first), (last - rows, last), (-rows - first, first)]
    at = [int(np.argmax(value)) for value, _ in picks]
    return list(dict.fromkeys(int(grid.node_at(rows[i], col[i])) for i, (_, col) in zip(at, picks)))


def drive_to_goals(cspace: CSpace, starts: np.ndarray, goals: np.ndarray, *, executor: Executor | None = None
                   ) -> list:
    """The legs (robot, (P, 2) world points) of robots at the drivable points
    ``starts`` (K, 2) to the drivable points ``goals`` (K, 2), matched by
    :func:`assign_goals` (with its ``executor``): shortest paths on the
    drivable grid, as their corners, with the first and last pieces inside
    the ends' own pixels."""
    grid = cspace.grid
    a, b = grid.nodes_of(starts), grid.nodes_of(goals)
    if (a < 0).any() or (b < 0).any() or not (cspace.allowed[a].all() and cspace.allowed[b].all()):
        raise ValueError("a start or a goal is off the drivable pixels")
    goal, paths = assign_goals(grid, a, b, parts=None if cspace.parts is None
                               else (cspace.parts.ravel()[grid.pixels[a]], cspace.parts.ravel()[grid.pixels[b]]),
                               executor=executor)
    return [(k, _dedupe(np.concatenate([starts[k:k + 1], _path_points(cspace, path), goals[g:g + 1]])))
            for k, (g, path) in enumerate(zip(goal, paths))]


def _samples(frame: Frame, a: np.ndarray, b: np.ndarray, spacing: float):
    """Points every ``spacing`` pixels (and the ends) on each segment a -> b:
    (their pixels' rows, cols, inside the image, and the segment of each)."""
    length = np.hypot(*(b - a).T) / frame.resolution
    n = np.ceil(length / spacing).astype(np.int64) + 1
    move = np.repeat(np.arange(len(a)), n)
    f = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(np.maximum(n - 1, 1), n)
    rows, cols, inside = frame.pixel_of(a[move] + f[:, None] * (b - a)[move])
    return rows, cols, inside, move


def through_walls(frame: Frame, free: np.ndarray, a: np.ndarray, b: np.ndarray, *, spacing: float = 0.1) -> int:
    """How many straight moves a -> b ((M, 2) world points each) cross a pixel
    that is not ``free`` (H, W) or leave the image: a point sampled every
    ``spacing`` pixels on the move (and its ends) lies there."""
    a, b = np.asarray(a, float).reshape(-1, 2), np.asarray(b, float).reshape(-1, 2)
    return _blocked_moves(free, *_samples(frame, a, b, spacing))


def _blocked_moves(free, rows, cols, inside, move) -> int:
    """How many moves have a sample (of :func:`_samples`) off ``free`` or off the image."""
    blocked = ~inside
    blocked[inside] = ~free[rows[inside], cols[inside]]
    return int(np.unique(move[blocked]).size)


def _closest_approach(motion: Motion, dt: float) -> dict | None:
    """The least distance between two robots' centres over the whole motion.

    Positions are linear in time between a robot's rows, and still after its
    last row. The result is exact, not sampled. Time is cut into windows; in
    a window every robot stays inside the bounding box of its positions at
    the window's ends and at its rows in between, so only pairs whose boxes
    come within ``D``, the least distance found so far (at first, that of
    the nearest pair at t = 0), can come closer than ``D`` in it; a
    ``cKDTree`` finds them. For each of these pairs the relative position is
    linear between consecutive times among the window's ends and both
    robots' rows in it, and its least length on every such piece has a
    closed form. The windows start ``makespan / 64`` long (or ``dt``, if
    longer) and are halved, down to ``dt``, while they hold many more
    pairs' times than rows (robots driving close together). The boxes come
    from the rows themselves, not from a top speed.

    Returns
    -------
    dict or None
        ``distance``, ``robots`` [i, j] with i < j and ``t``; None for fewer
        than two robots. Of pairs equally close, the smallest (i, j) is
        given, at its earliest time of least distance.
    """
    k = motion.robots
    if k < 2:
        return None
    rows = motion.by_robot
    t, xy, bounds = motion.t[rows], motion.xy[rows], motion.bounds
    times = np.unique(motion.t)
    key = motion.robot[rows] * times.size + np.searchsorted(times, t)  # (robot, time) of the rows, sorted
    everyone = np.arange(k)

    def at(who, when):
        """The positions of robots ``who`` at times ``when`` (broadcast)."""
        i = np.searchsorted(key, who * times.size + np.searchsorted(times, when, "right")) - 1
        i = np.maximum(i, bounds[who])  # the last row at or before `when`, else the first
        j = np.minimum(i + 1, bounds[who + 1] - 1)
        span = t[j] - t[i]
        f = np.clip((when - t[i]) / np.where(span > 0, span, 1.0), 0.0, 1.0)
        return xy[i] + f[..., None] * (xy[j] - xy[i])

    slack = 1e-9 * (1.0 + np.abs(xy).max())  # for the rounding of the boxes and of the tree
    least = cKDTree(xy[bounds[:-1]]).query(xy[bounds[:-1]], 2)[0][:, 1].min()
    best = (np.inf, 0, 1, 0.0)  # (distance, i, j, t)
    edges = np.linspace(0.0, motion.makespan, int(np.clip(motion.makespan // dt, 1, 64)) + 1)
    windows = list(zip(edges[:-1], edges[1:]))[::-1]  # a stack, the earliest on top
    while windows:
        t0, t1 = windows.pop()
        # every robot's rows at times in [t0, t1], and its box there
        first = np.searchsorted(key, everyone * times.size + np.searchsorted(times, t0))
        count = np.searchsorted(key, everyone * times.size + np.searchsorted(times, t1, "right")) - first
        ends = at(everyone[:, None], np.array([t0, t1]))
        lo, hi = ends.min(axis=1), ends.max(axis=1)
        inside, has = _ranges(first, count), count > 0
        if inside.size:
            runs = (np.cumsum(count) - count)[has]
            lo[has] = np.minimum(lo[has], np.minimum.reduceat(xy[inside], runs))
            hi[has] = np.maximum(hi[has], np.maximum.reduceat(xy[inside], runs))
        c, h = (hi + lo) / 2, (hi - lo) / 2
        a, b = cKDTree(c).query_pairs(least + 2 * np.hypot(*h.T).max() + slack, output_type="ndarray").T
        near = np.hypot(*np.maximum(np.abs(c[a] - c[b]) - h[a] - h[b], 0.0).T) <= least + slack
        a, b = a[near], b[near]
        size = 2 * a.size + count[a].sum() + count[b].sum()  # the pairs' times
        if size > 16 * (k + inside.size) and t1 - t0 >= 2 * dt:
            windows += [((t0 + t1) / 2, t1), (t0, (t0 + t1) / 2)]
            continue
        if not a.size:
            continue
        # every pair's times: the window's ends and both robots' rows in it
        m = np.arange(a.size)
        pair = np.concatenate([m, m, np.repeat(m, count[a]), np.repeat(m, count[b])])
        when = np.concatenate([np.full(a.size, t0), np.full(a.size, t1),
                               t[_ranges(first[a], count[a])], t[_ranges(first[b], count[b])]])
        order = np.lexsort((when, pair))
        pair, when = pair[order], when[order]
        rel = at(a[pair], when) - at(b[pair], when)
        s = np.flatnonzero(pair[1:] == pair[:-1])  # the pieces, from s to s + 1
        d, f = _nearest_on_segments(rel[s], rel[s + 1])
        tt = when[s] + f * (when[s + 1] - when[s])
        i, j = a[pair[s]], b[pair[s]]
        p = np.lexsort((tt, j, i, d))[0]
        best = min(best, (float(d[p]), int(i[p]), int(j[p]), float(tt[p])))
        least = min(least, best[0])
    distance, i, j, when = best
    return {"distance": distance, "robots": [i, j], "t": when}


def _nearest_on_segments(p, q):
    """(d, f) (S,): for every row of ``p`` and ``q`` (S, 2), the least length
    ``d`` of ``p + f * (q - p)`` over f in [0, 1], and that f (0 if q = p)."""
    span = q - p
    length2 = (span * span).sum(axis=1)
    f = np.clip(-(p * span).sum(axis=1) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    return np.hypot(*(p + f[:, None] * span).T), f


def _ranges(start, count):
    """The ranges ``start[i] + arange(count[i])``, one after the other."""
    stop = np.cumsum(count)
    return np.repeat(start - stop + count, count) + np.arange(stop[-1] if stop.size else 0)


def _moves(motion: Motion):
    """Every move (start, end, robot: :meth:`Motion.moves`), its length, and
    every robot's distance."""
    a, b, robot = motion.moves()
    length = np.hypot(*(b - a).T)
    return a, b, length, np.bincount(robot, weights=length, minlength=motion.robots)


def summary(motion: Motion, *, frame: Frame, free: np.ndarray) -> dict:
    """``distance_total``, ``distance_max`` (of one robot), ``makespan`` and
    ``through_walls`` (:func:`through_walls` against ``free``) of the rows."""
    a, b, _, per_robot = _moves(motion)
    return {"distance_total": float(per_robot.sum()), "distance_max": float(per_robot.max(initial=0.0)),
            "makespan": motion.makespan, "through_walls": through_walls(frame, free, a, b)}


def measure(motion: Motion, *, frame: Frame, free: np.ndarray, clearance, dt: float) -> dict:
    """run.json's ``motion`` block, measured from the rows.

    Parameters
    ----------
    motion : Motion
    frame : gvgraster.frame.Frame
    free : (H, W) bool
        The map as read (its blocked pixels are the walls).
    clearance : callable
        ``clearance(rows, cols)``: the clearance (world units) of pixels of
        the image.
    dt : float
        The time step: the shortest window of the closest approach's search.

    Returns
    -------
    dict
        ``distance`` {``total``, ``max``, ``per_robot``}, ``makespan``,
        ``clearance_min`` (the least clearance of a pixel that a move passes,
        sampled every tenth of a pixel), ``through_walls`` (moves that cross
        a blocked pixel or leave the image), ``longest_move`` and
        ``closest_approach`` {``distance``, ``robots``, ``t``} (None for one
        robot).
    """
    a, b, length, per_robot = _moves(motion)
    if len(a):
        rows, cols, inside, move = _samples(frame, a, b, 0.1)
        blocked = _blocked_moves(free, rows, cols, inside, move)
    else:  # no move: the clearance where the robots stand
        (rows, cols, inside), blocked = frame.pixel_of(motion.first), 0
    low = float(clearance(rows, cols).min()) if inside.all() else 0.0
    return {"distance": {"total": float(length.sum()), "max": float(per_robot.max(initial=0.0)),
                         "per_robot": per_robot.tolist()},
            "makespan": motion.makespan, "clearance_min": low,
            "through_walls": blocked,
            "longest_move": float(length.max(initial=0.0)),
            "closest_approach": _closest_approach(motion, dt)}


def _r(value):
    return round(float(value), 9)


def paths_geojson(motion: Motion, goal_cells: np.ndarray, *, frame_id: str = "map", line=None) -> dict:
    """paths.geojson's content: one ``LineString`` per robot, the path it
    drives (its rows' positions without repeats; ``[p, p]`` for a robot that
    does not move), with ``properties`` ``robot``, ``frame``, ``length``,
    ``start``, ``goal`` and ``goal_cell`` (``goal_cells`` (K,), the cell
    under each robot's last position). A LineString's coordinates are
    ``line`` of its points (P, 2): by default ``np.round(points,
    9).tolist()``; :class:`gvgraster.io.output.JSONPoints` writes the same
    text, faster."""
    line = line or (lambda points: np.round(points, 9).tolist())
    xy, robot = motion.xy[motion.by_robot], motion.robot[motion.by_robot]
    keep = np.r_[True, (robot[1:] != robot[:-1]) | (xy[1:] != xy[:-1]).any(axis=1)]  # no consecutive repeats
    xy, robot = xy[keep], robot[keep]
    bounds = np.searchsorted(robot, np.arange(motion.robots + 1))
    steps = np.hypot(*np.diff(xy, axis=0).T)  # steps[i]: from point i to i + 1
    features = []
    for k, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
        features.append({"type": "Feature",
                         "properties": {"robot": k, "frame": frame_id, "length": _r(steps[a:b - 1].sum()),
                                        "start": [_r(v) for v in xy[a]], "goal": [_r(v) for v in xy[b - 1]],
                                        "goal_cell": int(goal_cells[k])},
                         "geometry": {"type": "LineString",
                                      "coordinates": line(xy[a:b] if b - a > 1 else xy[[a, a]])}})
    return {"type": "FeatureCollection", "name": "paths", "features": features}
