"""The GVG stage: obstacles, clearance, the GVG curves and their graph.

The generalized Voronoi graph (GVG) of the paper is the set of free points
equidistant to two distinct obstacles. On a raster it is found with one exact
Euclidean distance transform that also returns, for every free pixel, its
nearest blocked pixel (its *feature*), hence its nearest obstacle. The pixels
whose nearest obstacle differs from a 4-neighbour's form a band about two
pixels wide along the GVG; the band is thinned to 8-connected curves one pixel
wide, and the curves become a :class:`networkx.MultiGraph`.

This module holds the stage's entry point, :func:`extract_gvg`, and its
result, :class:`GVG`. The steps live in modules of their own:

* :mod:`gvgraster.gvg.labels`: free components and obstacle labels;
* :mod:`gvgraster.gvg.band`: the band criteria;
* :mod:`gvgraster.gvg.skeleton`: thinning, and tracing the curves into edges;
* :mod:`gvgraster.gvg.prune`: pruning, the real-map criteria, four-way nodes;
* :mod:`gvgraster.gvg.graph`: the graph built from the curves;
* :mod:`gvgraster.gvg.paths`: shortest paths through free pixels;
* :mod:`gvgraster.gvg.serialise`: the GVG as the plain data of ``gvg.json``.

The public names of those modules that callers used from here
(:func:`thin`, :func:`obstacle_labels`, :func:`free_components`,
:func:`free_component_labels`, :func:`free_path`, :func:`gvg_to_dict`)
are still importable from this module.

Shapes: (H, W) the image; V nodes; E edges; P pixels of one edge.

Conventions
-----------
* Pixels are addressed by (row, col), row 0 at the top. World coordinates
  (x right, y up) appear only in node and edge attributes, through
  the map's :class:`gvgraster.frame.Frame`.
* Everything outside the image is blocked. It forms obstacle 0, ``C0``,
  together with every blocked component touching the image border; the other
  8-connected blocked components are the holes ``1..M``.
* Distances are measured between pixel centres: the clearance of a free pixel
  is the distance from its centre to the centre of the nearest blocked pixel.
* Internally the arrays are held on the image padded by a one-pixel blocked
  frame (names ending in ``_p``), shape (H + 2, W + 2), and pixels are often
  flat indices into that padded image.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import networkx as nx
import numpy as np
from scipy import ndimage as ndi

from gvgraster._raster import CHUNK, bounding_box
from gvgraster._validate import nonnegative_number, positive_number
from gvgraster.exceptions import NoGVGError, Param
from gvgraster.frame import Frame
from gvgraster.gvg.band import principal_axis, ridge_band, strict_band
from gvgraster.gvg.graph import PaddedFrame, build_graph
from gvgraster.gvg.labels import free_component_labels, free_components, obstacle_labels, padded_obstacles
from gvgraster.gvg.paths import free_path
from gvgraster.gvg.serialise import gvg_to_dict
from gvgraster.gvg.skeleton import fill_pinholes, thin

__all__ = ["CRITERIA", "GVG", "free_component_labels", "free_components", "free_path",
           "obstacle_labels", "extract_gvg", "gvg_to_dict", "thin"]

#: The GVG criteria: "strict" is the paper's (the nearest obstacles of two
#: 4-neighbours differ); "auto" also keeps the ridges of one obstacle whose
#: two nearest boundary points lie farther apart along the boundary than
#: DEFAULT_RATIO times the clearance (a right-angle corner's spur: 2), so
#: that rooms and corridors inside one connected wall structure get a roadmap.
CRITERIA = ("strict", "auto")
DEFAULT_RATIO = 3.0


@dataclass(frozen=True)
class GVG:
    """The GVG of one free component and the fields it was built from.

    The fields hold the arrays on the image padded by a one-pixel blocked
    frame (the outside of the image, part of C0), shape (H + 2, W + 2); the
    properties give them on the image itself.

    Attributes
    ----------
    free : (H, W) bool
        The processed free space (one 4-connected component).
    n_obstacles : int
        M + 1, the number of obstacles including C0.
    graph : networkx.MultiGraph
        See :func:`extract_gvg` for the schema.
    resolution : float
    origin : tuple of float
    yaw : float
        The map's rotation about its origin (radians; see :mod:`gvgraster.frame`).
    obstacles_p : (H + 2, W + 2) int32
        Obstacle id of every blocked pixel (0 = C0, 1..M holes), -1 on free pixels.
    sqdist_p : (H + 2, W + 2) int32
        Squared distance to the nearest blocked pixel, in pixels (exact).
    feature_p : (H + 2, W + 2) int32
        Flat index (row * (W + 2) + col) of the nearest blocked pixel.
    near_p : (H + 2, W + 2) int32
        Obstacle id of the nearest blocked pixel of every free pixel; -1 on blocked pixels.
    band_p : (H + 2, W + 2) bool
        Free pixels whose nearest obstacle differs from a free 4-neighbour's.
    edge_labels_p : (H + 2, W + 2) int32
        Id (1..E) of the edge owning each GVG pixel, 0 elsewhere. Junction
        pixels that no edge path passes through are 0.

    Of the fields, only ``sqdist_p`` is read once the cells are labelled:
    :meth:`after_cells` gives the GVG without the others (None), for a run
    to keep.
    """

    free: np.ndarray
    n_obstacles: int
    graph: nx.MultiGraph
    resolution: float
    origin: tuple
    obstacles_p: np.ndarray | None
    sqdist_p: np.ndarray
    feature_p: np.ndarray | None
    near_p: np.ndarray | None
    band_p: np.ndarray | None
    edge_labels_p: np.ndarray | None
    yaw: float = 0.0

    def after_cells(self) -> GVG:
        """This GVG without the fields that only :func:`gvg_cells` reads
        (obstacles_p, feature_p, near_p, band_p and edge_labels_p are None)
        and ``sqdist_p`` a copy out of the feature transform's array, so
        that a run that keeps its GVG after the cells holds 17 bytes a pixel
        less (1.1 GB at 8192^2)."""
        return replace(self, sqdist_p=self.sqdist_p.copy(), obstacles_p=None, feature_p=None, near_p=None,
                       band_p=None, edge_labels_p=None)

    def field(self, name: str) -> np.ndarray:
        """The field ``name`` (e.g. "near_p"); ValueError if
        :meth:`after_cells` let it go."""
        value = getattr(self, name)
        if value is None:
            raise ValueError(f"this GVG's {name} was let go once its cells were labelled (GVG.after_cells); "
                             "read it from the GVG that extract_gvg returns")
        return value

    @property
    def obstacles(self):
        """(H, W) int32 obstacle ids, -1 on free pixels."""
        return self.field("obstacles_p")[1:-1, 1:-1]

    @property
    def frame(self):
        """The map's :class:`~gvgraster.frame.Frame`."""
        return Frame(self.free.shape, self.resolution, self.origin, self.yaw)

    @property
    def clearance(self):
        """(H, W) float64 distance to the nearest obstacle in world units (0 on obstacles)."""
        return np.sqrt(self.sqdist_p[1:-1, 1:-1]) * self.resolution

    @property
    def nearest_obstacle(self):
        """(H, W) int32 id of the nearest obstacle of every free pixel, -1 on obstacles."""
        return self.field("near_p")[1:-1, 1:-1]

    @property
    def feature(self):
        """(2, H, W) int32 (row, col) of the nearest blocked pixel; -1, H or W on the frame."""
        feature_p = self.field("feature_p")
        rows, cols = np.divmod(feature_p[1:-1, 1:-1], feature_p.shape[1])
        return np.stack([rows - 1, cols - 1]).astype(np.int32)

    @property
    def band(self):
        """(H, W) bool GVG band."""
        return self.field("band_p")[1:-1, 1:-1]

    @property
    def edge_labels(self):
        """(H, W) int32 edge id of every GVG pixel, 0 elsewhere."""
        return self.field("edge_labels_p")[1:-1, 1:-1]

    @property
    def n_edges(self):
        return self.graph.number_of_edges()

    def edges(self):
        """Edge attribute dicts sorted by id (1..E)."""
        return sorted((d for _, _, d in self.graph.edges(data=True)), key=lambda d: d["id"])

    def junctions(self):
        """(node, attributes) of the nodes that are exported (junctions and ends)."""
        return [(n, d) for n, d in sorted(self.graph.nodes(data=True)) if d["kind"] != "anchor"]


def extract_gvg(free: np.ndarray, *, resolution: float = 1.0, origin: tuple[float, float] = (0.0, 0.0),
                criterion: str = "strict", ratio: float = DEFAULT_RATIO, spur_length: float = 0.0,
                robot_radius: float = 0.0, components: np.ndarray | None = None, connected: bool = True,
                yaw: float = 0.0) -> GVG:
    """Extract the GVG of a free space.

    Parameters
    ----------
    free : (H, W) bool
        The free space. Usually one 4-connected component; blocked pixels
        and everything outside the image are obstacles.
    resolution : float, optional
        World units per pixel.
    origin : (float, float), optional
        World coordinates of the image's lower-left corner.
    yaw : float, optional
        The image's rotation about that corner, radians counter-clockwise
        (a ROS map's origin yaw): world coordinates are turned by it.
    criterion : {"strict", "auto"}, optional
        ``"strict"``: the paper's GVG, points equidistant to two distinct
        obstacles. ``"auto"``: also the ridges of one obstacle (its medial
        axis) whose two nearest boundary points lie farther apart along the
        boundary than ``ratio`` times the clearance; leaf edges shorter than
        ``spur_length`` (world units) or than the node circle they hang from
        are pruned. Every strict edge is part of the auto GVG.
    ratio : float, optional
        The auto criterion's ratio (default 3; the spur of a right-angle
        corner has 2, the middle of a room or corridor far more).
    spur_length : float, optional
        Shortest leaf edge kept under ``"auto"``, in world units.
    robot_radius : float, optional
        Under ``"auto"``, where a robot of this radius (world units) cannot
        drive: edges that pass closer to an obstacle somewhere are dropped
        (cracks), leaf edges are cut back to where the clearance reaches it
        (scan streaks), and leaf edges of median clearance below it are pruned.
    components : (H, W) int32, optional
        Labels of several free components processed together: with
        ``connected``, the largest connected piece of the GVG is kept in each
        (by default, the largest piece overall).
    connected : bool, optional
        Keep only the largest connected piece of the GVG (per component),
        as coverage needs a connected roadmap (default). The strict GVG can
        be disconnected: the outer wall is one obstacle, so between holes
        that lie far apart across a narrow map no point is equidistant to
        two obstacles. ``False`` keeps every piece.

    Returns
    -------
    GVG
        Its ``graph`` is a :class:`networkx.MultiGraph`; ``graph.graph["removed"]``
        lists the edges dropped as too narrow for the robot ("narrow": world
        ``x``, ``y`` of the narrowest pixel, and ``length``) and the pruned
        leaf edges ("spurs": ``x``, ``y`` of the free end, which for a pruned
        tiny loop is a point of it, and ``length``), and counts the leaf edges
        cut back to the robot's width ("trimmed_tips") and the dropped
        detached edges ("fragments"). Its nodes are integers:
        0..V-1 the junctions and ends in raster order of their pixel, then
        the anchors of loops without a node. Node attributes:

        ``kind``
            ``"junction"`` (three or more obstacles are nearest), ``"end"``
            (a GVG curve ends there) or ``"anchor"`` (a placeholder that
            carries a closed loop without a node; not a GVG node).
        ``pixel``
            (row, col).
        ``xy``
            World (x, y) of the pixel centre.
        ``radius``
            The node circle's radius: the clearance, in world units.
        ``closest``
            List of (obstacle id, x, y): the nearest blocked pixel of each
            obstacle that touches the node circle.

        Edge attributes (key = id):

        ``id``
            1..E, in raster order of the edge's first pixel.
        ``pixels``
            (P, 2) int, the ordered (row, col) path from node ``u`` to ``v``,
            without the nodes' own pixels.
        ``points``
            (P + 2, 2) float world polyline: ``u``'s position, the path,
            ``v``'s position (for a loop without a node, the path closed on
            its first point).
        ``length``
            Length of ``points`` in world units.
        ``obstacles``
            (i, j), i <= j: the two obstacles the edge separates (i == j for a
            ridge of one obstacle under the "auto" criterion).
        ``loop``
            True for a closed loop without a node.

    Raises
    ------
    ValueError
        If ``free`` is not 2-D, ``criterion`` is not one of :data:`CRITERIA`,
        ``resolution`` is not finite and positive, ``ratio``, ``spur_length``
        or ``robot_radius`` is not finite and non-negative, or ``components``
        has another shape than ``free``. These are checked first, before any
        heavy work.
    TypeError
        If one of those numbers is not a number.
    NoGVGError
        If the free space touches fewer than two obstacles, or no curve survives.

    Notes
    -----
    One exact EDT with feature indices, O(H W); the rest is O(H W) array
    work and O(G) on the G band pixels, with Python loops only over edges.
    """
    free = np.asarray(free, dtype=bool)
    _check_arguments(free, criterion, resolution, ratio, spur_length, robot_radius, components)
    free_p = np.pad(free, 1)
    obstacles_p = padded_obstacles(free)
    n_obstacles = int(obstacles_p.max()) + 1
    feature_flat, sqdist, near_p = _nearest(free_p, obstacles_p)

    band_p = strict_band(free_p, near_p, obstacles_p)
    if criterion == "auto":
        band_p |= ridge_band(free_p, obstacles_p, feature_flat, sqdist, ratio)
    elif not band_p.any():
        raise NoGVGError(
            f"the free space touches only {n_obstacles} obstacle, so its GVG (points "
            "equidistant to two distinct obstacles) is empty; the map needs at least "
            "one obstacle that does not touch the outer wall, or use ", Param("criterion", "auto", setting="gvg")
        )
    skeleton = thin(fill_pinholes(band_p, free_p))

    frame = PaddedFrame(Frame(free.shape, resolution, origin, yaw))
    edge_labels_p = np.zeros_like(sqdist)  # lazily zeroed: only edge pixels are ever written
    min_leaf = (spur_length / resolution, robot_radius / resolution) if criterion == "auto" else None
    components_p = None if components is None else np.pad(components, 1)
    graph = build_graph(skeleton, near_p, sqdist, feature_flat, frame, edge_labels_p, min_leaf,
                        components_p, connected)
    longest = max((d["length"] for _, _, d in graph.edges(data=True)), default=0.0)
    if components is None and criterion == "auto" and longest < np.sqrt(sqdist.max()) * resolution:
        # a round free space (or no ridge at all): its principal axis
        band_p = principal_axis(free_p)
        edge_labels_p.fill(0)
        graph = build_graph(thin(band_p), near_p, sqdist, feature_flat, frame, edge_labels_p, min_leaf,
                            connected=connected)
    if graph.number_of_edges() == 0:
        raise NoGVGError(f"the free space ({int(free.sum())} px) is too small for a roadmap: no "
                         "GVG curve survived thinning and pruning")

    return GVG(
        free=free,
        n_obstacles=n_obstacles,
        graph=graph,
        resolution=float(resolution),
        origin=(float(origin[0]), float(origin[1])),
        obstacles_p=obstacles_p,
        sqdist_p=sqdist,
        feature_p=feature_flat,
        near_p=near_p,
        band_p=band_p,
        edge_labels_p=edge_labels_p,
        yaw=float(yaw),
    )


def _check_arguments(free, criterion, resolution, ratio, spur_length, robot_radius, components):
    """Check the arguments of :func:`extract_gvg` before any heavy work.

    The numbers are only checked, not converted: the computation uses them
    as they were given.
    """
    if free.ndim != 2:
        raise ValueError(f"free must be a 2-D array; got shape {free.shape}")
    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {CRITERIA}, got {criterion!r}")
    positive_number(resolution, "resolution")
    nonnegative_number(ratio, "ratio")
    nonnegative_number(spur_length, "spur_length")
    nonnegative_number(robot_radius, "robot_radius")
    if components is not None and np.shape(components) != free.shape:
        raise ValueError(f"components must have the shape of free, {free.shape}; "
                         f"got {np.shape(components)}")


def _nearest(free_p, obstacles_p):
    """The nearest blocked pixel of every pixel of the padded image.

    Returns
    -------
    feature_flat : (H + 2, W + 2) int32
        Flat index of the nearest blocked pixel.
    sqdist : (H + 2, W + 2) int32
        Squared distance to it, in pixels (exact).
    near_p : (H + 2, W + 2) int32
        Its obstacle id on free pixels, -1 on blocked pixels.

    Notes
    -----
    The feature transform alone; the flat feature index and the exact
    squared distance replace its row and column images in place, a few rows
    at a time (small temporaries: fresh memory is slow), in a fraction of
    the time and memory of scipy's float64 distances. O(H W).

    The transform runs on the free pixels' bounding box and the blocked
    pixels round it: every pixel outside is blocked, its
    own nearest, and every pixel past that ring is farther from a pixel of
    the box than the ring's pixel on its row or column, so the box's result
    is the whole image's (a test holds it to scipy's on the whole image).
    """
    height_p, width_p = free_p.shape
    box = bounding_box(free_p, pad=1) or np.s_[:, :]
    inner = ndi.distance_transform_edt(free_p[box], return_distances=False, return_indices=True)
    if inner.shape[1:] == free_p.shape:
        feature = inner
    else:  # the row and column images of the whole image: each pixel's own outside the box
        feature = np.empty((2,) + free_p.shape, inner.dtype)
        feature[0] = np.arange(height_p, dtype=inner.dtype)[:, None]
        feature[1] = np.arange(width_p, dtype=inner.dtype)
        for k, start in enumerate((box[0].start, box[1].start)):
            np.add(inner[k], start, out=feature[k][box])
        del inner
    feature_flat, sqdist = feature
    cols = np.arange(width_p, dtype=np.int32)
    step = max(1, CHUNK // width_p)
    for top in range(0, height_p, step):
        fr, fc = feature_flat[top:top + step], sqdist[top:top + step]
        dr = fr - np.arange(top, top + fr.shape[0], dtype=np.int32)[:, None]
        dc = fc - cols
        fr *= width_p
        fr += fc
        np.multiply(dr, dr, out=fc)
        fc += dc * dc
    near_p = np.empty_like(sqdist)
    near, feat, obst = near_p.ravel(), feature_flat.ravel(), obstacles_p.ravel()
    for lo in range(0, near.size, CHUNK):
        part = near[lo:lo + CHUNK]
        np.take(obst, feat[lo:lo + CHUNK], out=part, mode="clip")  # "clip": no buffer
        part[obst[lo:lo + CHUNK] >= 0] = -1  # blocked
    return feature_flat, sqdist, near_p
