"""The configuration space: where the centre of a robot with a body may be.

DESIGN item 10. A robot is a disc of radius R (the setting ``robot_radius``).
Its centre stands and moves only where the *clearance* is at least R: the
distance from a pixel's centre to the centre of the nearest blocked pixel of
the map as read (the outside of the image, and the small obstacles that the
GVG's cleaning removed, count as blocked), in world units. The covered
pixels of at least that clearance are the *C-space*.

A covered free component's C-space can fall apart where a passage is
narrower than the robot: a robot in one piece cannot reach another. Of
every covered component the robots therefore use one piece, its largest:
the *drivable* pixels. Two drivable pixels of one component are joined by a
path of 8-connected steps between drivable pixels, none cutting a corner
(which joins what 4-connected steps join), so every robot there can drive to
every goal there. Pixels of the C-space outside it, and components without
C-space, are still covered (J counts them) but no robot stands on them;
:meth:`CSpace.report` says how many there are.

A straight move is drivable when every pixel its segment touches is
drivable (:func:`gvgraster._raster.segments_clear`).

Shapes: (H, W) the image; N drivable pixels; M segments.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np
from scipy import ndimage

from gvgraster.coverage.geodesic import Grid

__all__ = ["CSpace", "configuration_space", "min_sqdist"]


def min_sqdist(radius: float, resolution: float) -> int:
    """The least squared distance in pixels (a whole number, as the exact
    EDT gives them) whose clearance ``sqrt(s) * resolution`` is at least
    ``radius``: a pixel is in the C-space when its squared distance to the
    nearest blocked pixel is at least this."""
    if radius <= 0:
        return 0
    s = max(int((radius / resolution) ** 2) - 2, 0)
    while np.sqrt(s) * resolution < radius:
        s += 1
    return s


@dataclass(frozen=True, eq=False)
class CSpace:
    """The C-space of a covered map for robots of one radius.

    Attributes
    ----------
    radius : float
        R, world units.
    mask : (H, W) bool
        The C-space: covered pixels of clearance >= R.
    drivable : (H, W) bool
        The pixels robots stand on: the largest 4-connected piece of the
        C-space in every covered component that has one.
    covered : gvgraster.coverage.geodesic.Grid
        The covered pixels (the domain of J), through which a robot that
        starts off the drivable pixels finds its way onto them.
    rooms : tuple of int
        The covered components (their labels, 0 for the one component when
        there are no labels) that have drivable pixels.
    parts : (H, W) int or None
        With several covered components, their labels (the drivable pixels
        of two of them are not joined).
    left_out : dict
        ``pixels`` of the C-space outside the drivable pieces, and
        ``components`` the sizes of the covered components without C-space.
    sqdist_p, specks
        What the clearance was read from (see :func:`configuration_space`).
    """

    radius: float
    mask: np.ndarray
    drivable: np.ndarray
    covered: Grid
    rooms: tuple
    left_out: dict
    sqdist_p: np.ndarray
    parts: np.ndarray | None = None
    specks: np.ndarray | None = None

    @cached_property
    def grid(self) -> Grid:
        """The covered grid split into its drivable pixels and the others
        (:meth:`gvgraster.coverage.geodesic.Grid.split` with ``sides``): from a
        drivable node, its steps and routes keep to drivable pixels and cut
        no corner of another. Its nodes are the covered grid's."""
        return self.covered.split(self.drivable, sides=True)

    @cached_property
    def mask_grid(self) -> Grid:
        """The covered grid split into the C-space and the rest (with
        ``sides``): routes in the C-space, across all its pieces."""
        return self.covered.split(self.mask, sides=True)

    def split(self, cells: np.ndarray) -> Grid:
        """:attr:`grid` split by ``cells`` (H, W) int too: routes in one
        cell's drivable pixels."""
        return self.covered.split(cells.astype(np.int64) * 2 + self.drivable, sides=True)

    @cached_property
    def allowed(self) -> np.ndarray:
        """(N_covered,) uint8: 1 where a node of the covered grid is drivable,
        the ``allowed`` of the geodesic Lloyd iterations."""
        return self.drivable.ravel()[self.covered.pixels].view(np.uint8)

    def path(self, a, b, *, grid: Grid | None = None, ends: np.ndarray | None = None) -> np.ndarray | None:
        """A shortest path (P, 2) of (row, col) from pixel ``a`` to pixel
        ``b``, both included and both drivable (or True in ``ends`` (H, W)),
        on the drivable grid (8-connected steps, no corner cut) or on
        ``grid`` (:meth:`split`, :attr:`mask_grid`); None where they are not
        joined. The search stops at ``b``."""
        grid = self.grid if grid is None else grid
        ends = self.drivable if ends is None else ends
        for p in (a, b):
            if not ends[int(p[0]), int(p[1])]:
                raise ValueError(f"pixel {tuple(int(v) for v in p)} is not one a route may start or end on")
        width = grid.shape[1]
        source, target = (int(grid.node_at(int(p[0]), int(p[1]))) for p in (a, b))
        nodes = grid.routes(source, [target], until=0)[2][0]
        return None if nodes is None else np.column_stack(np.divmod(grid.pixels[nodes], width))

    def detour(self, a, b) -> np.ndarray | None:
        """:meth:`path` in the C-space, across all its pieces: the route
        graph's way round where the GVG leaves it (None where none joins).

        The same path as on :attr:`mask_grid`, found on the grid of a box
        about ``a`` that doubles until every route leaving it is longer
        than the one found in it (each crosses the box's border, at least
        the straight run from ``a`` away). Every pixel the path's walk back
        reads is then nearer ``a`` than any route out, so it holds the same
        distance as on the whole image, and the walk takes the same steps;
        the whole image's step masks are not made for a short way round."""
        height, width = self.mask.shape
        (ra, ca), (rb, cb) = ((int(p[0]), int(p[1])) for p in (a, b))
        reach = 2 * max(abs(ra - rb), abs(ca - cb)) + 8
        while True:
            top, left = max(ra - reach, 0), max(ca - reach, 0)
            bottom, right = min(ra + reach + 1, height), min(ca + reach + 1, width)
            if 4 * (bottom - top) * (right - left) > height * width:  # about the whole image's cost
                return self.path(a, b, grid=self.mask_grid, ends=self.mask)
            box = (slice(top, bottom), slice(left, right))
            grid = Grid.from_mask(self.covered.padded[1:-1, 1:-1][box] >= 0,
                                  resolution=self.covered.resolution).split(self.mask[box], sides=True)
            path = self.path((ra - top, ca - left), (rb - top, cb - left), grid=grid, ends=self.mask[box])
            # the shortest run out of the box: to the first row or column past a side that is not the image's
            out = min(gap for gap, open_ in ((ra - top + 1, top > 0), (ca - left + 1, left > 0),
                                             (bottom - ra, bottom < height), (right - ca, right < width)) if open_)
            if path is not None and np.hypot(*np.diff(path, axis=0).T).sum() < out * (1 - 1e-9):
                return path + (top, left)
            if path is None and not _leave(self.mask[box], [(ra - top, ca - left), (rb - top, cb - left)],
                                           (top > 0, left > 0, bottom < height, right < width)):
                return None  # a's piece of the C-space, or b's, lies in the box without the other
            reach *= 2

    def room(self, labels: np.ndarray, n: int) -> np.ndarray:
        """(n,) the drivable pixels of each label 1..n of ``labels`` (H, W)
        (the cells: those with none can hold no robot)."""
        return np.bincount(labels[self.drivable], minlength=n + 1)[1:n + 1]

    def clearance(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """The clearance (world units) of pixels (rows, cols) of the image, as
        the C-space reads it: the specks blocked."""
        rows, cols = np.asarray(rows), np.asarray(cols)
        out = np.sqrt(self.sqdist_p[rows + 1, cols + 1].astype(float))
        if self._specks is not None:
            out = np.minimum(out, self._specks.query(np.column_stack([rows, cols]))[0])
        return out * self.covered.resolution

    @cached_property
    def _specks(self):
        """A k-d tree of the specks' pixels, or None."""
        if self.specks is None or not self.specks.any():
            return None
        from scipy.spatial import cKDTree

        return cKDTree(np.argwhere(self.specks))

    def report(self) -> dict:
        """What run.json says of the C-space."""
        return {"robot_radius": self.radius, "cspace_pixels": int(np.count_nonzero(self.mask)),
                "drivable_pixels": int(np.count_nonzero(self.allowed)), "left_out": self.left_out}


def _leave(mask, pixels, open_sides):
    """Whether the 4-connected pieces of ``mask`` (a box of the C-space)
    that hold the ``pixels`` all touch one of the box's open sides (top,
    left, bottom, right), where they may go on: the routes of the C-space's
    grid join what its 4-connected pieces join (a diagonal step needs both
    pixels beside it)."""
    labels, _ = ndimage.label(mask)
    edges = [edge for side, edge in zip(open_sides, (labels[0], labels[:, 0], labels[-1], labels[:, -1])) if side]
    on_edge = np.unique(np.concatenate(edges))
    return bool(np.isin([labels[p] for p in pixels], on_edge).all())


def configuration_space(covered: Grid, sqdist_p: np.ndarray, specks: np.ndarray | None, radius: float, *,
                        components: np.ndarray | None = None) -> CSpace:
    """The C-space of robots of radius ``radius`` on the covered pixels.

    Parameters
    ----------
    covered : gvgraster.coverage.geodesic.Grid
        The covered pixels.
    sqdist_p : (H + 2, W + 2) int32
        The squared distance in pixels of every pixel to the nearest blocked
        pixel, on the image padded by a blocked frame (the GVG's
        :attr:`~gvgraster.gvg.extract.GVG.sqdist_p`).
    specks : (H, W) bool or None
        Pixels blocked in the map that ``sqdist_p`` counts as free (the
        obstacles that cleaning removed): no centre comes nearer than R.
    radius : float
        R, world units.
    components : (H, W) int, optional
        The free components (0 off them) when several are covered; the
        drivable piece is chosen in each.

    Returns
    -------
    CSpace

    Notes
    -----
    Whole-array work: a comparison, a dilation of the specks by a disc of
    radius R, and one labelling of the C-space's 4-connected pieces.
    """
    shape, resolution = covered.shape, covered.resolution
    threshold = min_sqdist(radius, resolution)
    inside = np.zeros(shape, bool)
    inside.ravel()[covered.pixels] = True
    mask = inside & (sqdist_p[1:-1, 1:-1] >= threshold)
    if specks is not None and specks.any():
        reach = int(np.ceil(np.sqrt(threshold)))
        dr, dc = np.mgrid[-reach:reach + 1, -reach:reach + 1]
        disc = (dr ** 2 + dc ** 2 < max(threshold, 1)).astype(np.uint8)  # the offsets nearer than R (and 0)
        mask &= cv2.dilate(specks.view(np.uint8), disc) == 0
    n, labelled, stats, _ = cv2.connectedComponentsWithStats(mask.view(np.uint8), connectivity=4, ltype=cv2.CV_32S)
    pieces = np.asarray(labelled, np.int64)
    areas = np.asarray(stats)[1:, cv2.CC_STAT_AREA]
    if components is None:
        component = np.zeros(n - 1, np.int64)
        sizes = {0: covered.n}
    else:  # the component of every piece, read at one of its pixels
        first = np.zeros(n, np.int64)
        flat = pieces.ravel()
        at = np.flatnonzero(flat)
        first[flat[at[::-1]]] = at[::-1]
        component = components.ravel()[first[1:]].astype(np.int64)
        labels, counts = np.unique(components.ravel()[covered.pixels], return_counts=True)
        sizes = dict(zip(labels.tolist(), counts.tolist()))
    keep = np.zeros(n, bool)
    rooms = tuple(np.unique(component).tolist())
    for c in rooms:
        mine = np.flatnonzero(component == c)
        keep[1 + mine[np.argmax(areas[mine])]] = True
    drivable = keep[pieces]
    left_out = {"pixels": int(np.count_nonzero(mask)) - int(np.count_nonzero(drivable)),
                "components": sorted((size for c, size in sizes.items() if c not in rooms), reverse=True)}
    return CSpace(float(radius), mask, drivable, covered, rooms, left_out, sqdist_p, components, specks)
