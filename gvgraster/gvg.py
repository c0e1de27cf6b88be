"""The GVG stage: obstacles, clearance, the GVG curves and their graph.

The generalized Voronoi graph (GVG) of the paper is the set of free points
equidistant to two distinct obstacles. On a raster it is found with one exact
Euclidean distance transform that also returns, for every free pixel, its
nearest blocked pixel (its *feature*), hence its nearest obstacle. The pixels
whose nearest obstacle differs from a 4-neighbour's form a band about two
pixels wide along the GVG; the band is thinned to 8-connected curves one pixel
wide, and the curves become a :class:`networkx.MultiGraph`.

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
"""

from dataclasses import dataclass

import cv2
import networkx as nx
import numpy as np
from scipy import ndimage as ndi
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, depth_first_order
from skimage.graph import route_through_array

from gvgraster.exceptions import NoGVGError
from gvgraster.frame import Frame

__all__ = ["CRITERIA", "GVG", "free_component_labels", "free_components", "free_path",
           "obstacle_labels", "extract_gvg", "gvg_to_dict", "thin"]

# The 8-neighbourhood in ring order: bit k of a neighbourhood code is the
# neighbour at RING[k] (E, NE, N, NW, W, SW, S, SE).
RING = np.array([(0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0), (1, 1)])

#: Leaf edges shorter than this many pixels are thinning artefacts and pruned.
SPUR_PIXELS = 3
#: Loops at a node shorter than this enclose no obstacle (EDT ties): pruned.
TINY_LOOP_PIXELS = 8
#: The GVG criteria: "strict" is the paper's (the nearest obstacles of two
#: 4-neighbours differ); "auto" also keeps the ridges of one obstacle whose
#: two nearest boundary points lie farther apart along the boundary than
#: DEFAULT_RATIO times the clearance (a right-angle corner's spur: 2), so
#: that rooms and corridors inside one connected wall structure get a roadmap.
CRITERIA = ("strict", "auto")
DEFAULT_RATIO = 3.0
_CHUNK = 1 << 18  # pixels per pass where whole-image temporaries would be large
# the horizontal and the vertical 4-neighbour pairs of an image, as slices
_PAIRS = (((slice(None), slice(None, -1)), (slice(None), slice(1, None))),
          ((slice(None, -1), slice(None)), (slice(1, None), slice(None))))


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
    """

    free: np.ndarray
    n_obstacles: int
    graph: nx.MultiGraph
    resolution: float
    origin: tuple
    obstacles_p: np.ndarray
    sqdist_p: np.ndarray
    feature_p: np.ndarray
    near_p: np.ndarray
    band_p: np.ndarray
    edge_labels_p: np.ndarray

    @property
    def obstacles(self):
        """(H, W) int32 obstacle ids, -1 on free pixels."""
        return self.obstacles_p[1:-1, 1:-1]

    @property
    def frame(self):
        """The map's :class:`~gvgraster.frame.Frame`."""
        return Frame(self.free.shape, self.resolution, self.origin)

    @property
    def clearance(self):
        """(H, W) float64 distance to the nearest obstacle in world units (0 on obstacles)."""
        return np.sqrt(self.sqdist_p[1:-1, 1:-1]) * self.resolution

    @property
    def nearest_obstacle(self):
        """(H, W) int32 id of the nearest obstacle of every free pixel, -1 on obstacles."""
        return self.near_p[1:-1, 1:-1]

    @property
    def feature(self):
        """(2, H, W) int32 (row, col) of the nearest blocked pixel; -1, H or W on the frame."""
        rows, cols = np.divmod(self.feature_p[1:-1, 1:-1], self.feature_p.shape[1])
        return np.stack([rows - 1, cols - 1]).astype(np.int32)

    @property
    def band(self):
        """(H, W) bool GVG band."""
        return self.band_p[1:-1, 1:-1]

    @property
    def edge_labels(self):
        """(H, W) int32 edge id of every GVG pixel, 0 elsewhere."""
        return self.edge_labels_p[1:-1, 1:-1]

    @property
    def n_edges(self):
        return self.graph.number_of_edges()

    def edges(self):
        """Edge attribute dicts sorted by id (1..E)."""
        return sorted((d for _, _, d in self.graph.edges(data=True)), key=lambda d: d["id"])

    def junctions(self):
        """(node, attributes) of the nodes that are exported (junctions and ends)."""
        return [(n, d) for n, d in sorted(self.graph.nodes(data=True)) if d["kind"] != "anchor"]


def free_component_labels(free):
    """Label the 4-connected components of the free space, largest first.

    Returns
    -------
    labels : (H, W) int32
        0 on blocked pixels, 1..n the components from the largest down
        (ties in raster order of their first pixel).
    sizes : (n,) int64
    """
    n, lab, stats, _ = cv2.connectedComponentsWithStats(
        np.ascontiguousarray(free, dtype=np.uint8), connectivity=4, ltype=cv2.CV_32S)
    areas = stats[1:, cv2.CC_STAT_AREA].astype(np.int64)
    order = np.argsort(-areas, kind="stable")
    remap = np.zeros(n, np.int32)
    remap[order + 1] = np.arange(1, n, dtype=np.int32)
    return remap[lab], areas[order]


def free_components(free):
    """The 4-connected components of the free space, largest first.

    Parameters
    ----------
    free : (H, W) bool

    Returns
    -------
    largest : (H, W) bool
        The largest component (ties go to the one met first in raster order);
        all False if there is no free pixel.
    sizes : (n,) int64
        Pixel counts of the components, largest first.
    """
    n, lab, stats, _ = cv2.connectedComponentsWithStats(
        np.ascontiguousarray(free, dtype=np.uint8), connectivity=4, ltype=cv2.CV_32S)
    areas = stats[1:, cv2.CC_STAT_AREA].astype(np.int64)
    if not areas.size:
        return np.zeros(free.shape, bool), areas
    return lab == 1 + int(np.argmax(areas)), -np.sort(-areas)


def obstacle_labels(free):
    """Label the obstacles: 8-connected components of blocked pixels.

    Parameters
    ----------
    free : (H, W) bool

    Returns
    -------
    obstacles : (H, W) int32
        0 for C0 (the outside and every component touching the border),
        1..M for the holes in raster order of their first pixel, -1 on free pixels.
    n_obstacles : int
        M + 1.

    Examples
    --------
    >>> free = np.ones((5, 5), bool); free[2, 2] = False
    >>> obstacle_labels(free)[0][2]
    array([-1, -1,  1, -1, -1], dtype=int32)
    """
    padded = _padded_obstacles(free)
    return np.ascontiguousarray(padded[1:-1, 1:-1]), int(padded.max()) + 1


def _padded_obstacles(free):
    """Obstacle ids on the padded image. OpenCV numbers components in raster
    order of their first pixel, so the frame (pixel (0, 0)) is component 1:
    subtracting one gives C0 = 0, the holes 1..M and -1 on free pixels."""
    blocked = np.pad(~free, 1, constant_values=True).view(np.uint8)
    _, lab = cv2.connectedComponents(blocked, connectivity=8, ltype=cv2.CV_32S)
    lab -= 1
    return lab


def _removable_lut():
    """Codes of 8-neighbourhoods whose centre may be deleted by thinning.

    A pixel may go when it is simple (Yokoi's 8-connectivity number is 1: its
    removal changes neither the 8-connected foreground nor the 4-connected
    background) and it is not an end point (it has two neighbours or more).
    """
    codes = np.arange(256)
    x = (codes[:, None] >> np.arange(8)) & 1
    nx_ = 1 - x
    yokoi = sum(nx_[:, k] - nx_[:, k] * nx_[:, k + 1] * nx_[:, (k + 2) % 8] for k in (0, 2, 4, 6))
    return (yokoi == 1) & (x.sum(axis=1) >= 2)


_REMOVABLE = _removable_lut()


def thin(mask):
    """Thin a binary image to 8-connected curves one pixel wide.

    Parallel thinning over four sub-fields (pixels of equal row and column
    parity): no two pixels of one sub-field are 8-adjacent, so deleting all
    their simple points at once preserves topology. End points are kept.
    Only foreground pixels are visited, so the cost is proportional to the
    number of foreground pixels times the number of passes, not to H * W.

    Parameters
    ----------
    mask : (H, W) bool
        Must be False on the image border.

    Returns
    -------
    (H, W) bool
    """
    img = np.array(mask, dtype=bool, order="C").view(np.uint8)  # a copy: thinned in place
    if img[0].any() or img[-1].any() or img[:, 0].any() or img[:, -1].any():
        raise ValueError("thin: mask must be False on the image border")
    width = img.shape[1]
    flat = img.ravel()
    offsets = RING[:, 0] * width + RING[:, 1]
    idx = np.flatnonzero(flat)
    while idx.size:
        parity = (idx // width % 2) * 2 + idx % 2
        changed = False
        for sub in range(4):
            cand = idx[parity == sub]
            code = np.zeros(cand.size, np.uint8)
            for k, off in enumerate(offsets):
                code |= flat[cand + off] << k
            gone = cand[_REMOVABLE[code]]
            if gone.size:
                flat[gone] = 0
                changed = True
        if not changed:
            break
        idx = idx[flat[idx] == 1]
    return img.view(bool)


def _band(free_p, near_p, obstacles_p):
    """Free pixels whose nearest obstacle differs from a 4-neighbour's: a
    free neighbour's nearest obstacle, or a blocked neighbour's own (so that
    a one-pixel gap between two obstacles, equidistant to both, is band)."""
    band = np.zeros_like(free_p)
    step = max(1, _CHUNK // free_p.shape[1])
    for top in range(0, free_p.shape[0], step):  # a few rows at a time: small temporaries
        rows = slice(top, top + step + 1)  # one row of overlap for the vertical pairs
        free, out = free_p[rows], band[rows]
        key = np.maximum(near_p[rows], obstacles_p[rows])  # each is -1 where the other is set
        for a, b in _PAIRS:
            change = key[a] != key[b]
            out[a] |= change & free[a]
            out[b] |= change & free[b]
    return band


def _boundary_arcs(obstacles_p):
    """Where every boundary pixel lies along the obstacle boundaries.

    Returns ``contour`` (int32, -1 off the boundaries), ``arc`` (float32,
    arc length from the contour's start, in pixels) and ``lengths`` (float64,
    one per contour). The boundaries are OpenCV's 8-connected contours of the
    blocked pixels; the contour that runs round the outside of the padded
    frame (it faces no free pixel) is written first, so that the contours
    facing the free space win where a pixel lies on two.
    """
    blocked = (obstacles_p >= 0).view(np.uint8)
    contours, _ = cv2.findContours(blocked, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    height, width = blocked.shape
    contour = np.full(blocked.size, -1, np.int32)
    arc = np.zeros(blocked.size, np.float32)
    lengths = np.zeros(len(contours))

    def outside(c):
        xy = c.reshape(-1, 2)
        return xy[:, 0].min() == 0 and xy[:, 1].min() == 0 and xy[:, 0].max() == width - 1 \
            and xy[:, 1].max() == height - 1

    order = sorted(range(len(contours)), key=lambda k: not outside(contours[k]))
    for k in order:  # a loop over contours
        xy = contours[k].reshape(-1, 2)
        step = np.hypot(*np.diff(np.r_[xy, xy[:1]], axis=0).T)
        lengths[k] = step.sum()
        flat = xy[:, 1] * width + xy[:, 0]
        contour[flat] = k
        arc[flat] = np.r_[0.0, np.cumsum(step[:-1])]
    return contour, arc, lengths


def _ridge_band(free_p, obstacles_p, feature_flat, sqdist, ratio):
    """Free pixels on a ridge of the clearance between two parts of one
    obstacle boundary: the nearest boundary pixels of the pixel and of a
    4-neighbour (a blocked neighbour is its own nearest pixel: one-pixel
    doors) lie farther apart along the boundary than ``ratio`` times the
    clearance (a right-angle corner's spur has 2; the two sides of a door, a
    room or a corridor have far more). Nearest pixels on two different
    contours always count (two walls of one obstacle around a hole)."""
    contour, arc, lengths = _boundary_arcs(obstacles_p)
    cid = contour[feature_flat]
    pos = arc[feature_flat]
    clearance = np.sqrt(sqdist, dtype=np.float32)
    length = lengths.astype(np.float32)
    band = np.zeros_like(free_p)
    for a, b in _PAIRS:
        same = cid[a] == cid[b]
        gap = np.abs(pos[a] - pos[b])
        gap = np.minimum(gap, length[np.maximum(cid[a], 0)] - gap)
        width = np.where(free_p[a], clearance[a], clearance[b])
        wide = ~same | (gap > ratio * np.maximum(width, 1.0))
        band[a] |= wide & free_p[a]
        band[b] |= wide & free_p[b]
    return band


def _principal_axis(free_p):
    """The free pixels on the longest axis of inertia through the centroid of
    the free space (within the free pixels' 8-connected run through the
    centroid): the roadmap of a free space without any ridge, such as a disc."""
    rows, cols = np.nonzero(free_p)
    if rows.size < 3:
        return np.zeros_like(free_p)
    centre = np.array([rows.mean(), cols.mean()])
    cov = np.cov(np.stack([rows, cols]))
    axis = np.linalg.eigh(cov)[1][:, -1]
    reach = np.hypot(*free_p.shape)
    t = np.arange(-reach, reach + 0.5, 0.5)
    pts = np.rint(centre[None, :] + t[:, None] * axis[None, :]).astype(int)
    inside = (pts[:, 0] >= 0) & (pts[:, 0] < free_p.shape[0]) & (pts[:, 1] >= 0) & (pts[:, 1] < free_p.shape[1])
    ok = inside.copy()
    ok[inside] = free_p[pts[inside, 0], pts[inside, 1]]
    mid = int(np.argmin(np.abs(t)))
    band = np.zeros_like(free_p)
    if not ok[mid]:
        return band
    lo = mid - int(np.argmin(ok[mid::-1])) + 1 if not ok[:mid + 1].all() else 0
    hi = mid + int(np.argmin(ok[mid:])) if not ok[mid:].all() else ok.size
    run = pts[lo:hi]
    band[run[:, 0], run[:, 1]] = True
    return band


def _fill_pinholes(band, free_p):
    """Fill the free pixels whose four 4-neighbours are all band pixels (EDT
    ties make such one-pixel holes), so that thinning makes no tiny loop
    around them. Larger holes are caught as short loops by the graph."""
    inner = (slice(1, -1), slice(1, -1))
    hole = free_p[inner] & ~band[inner]
    hole &= band[:-2, 1:-1] & band[2:, 1:-1] & band[1:-1, :-2] & band[1:-1, 2:]
    if hole.any():
        band = band.copy()
        band[inner] |= hole
    return band


def extract_gvg(free, *, resolution=1.0, origin=(0.0, 0.0), criterion="strict",
                ratio=DEFAULT_RATIO, spur_length=0.0, robot_radius=0.0, components=None,
                connected=True):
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
    NoGVGError
        If the free space touches fewer than two obstacles, or no curve survives.

    Notes
    -----
    One exact EDT with feature indices, O(H W); the rest is O(H W) array
    work and O(G) on the G band pixels, with Python loops only over edges.
    """
    free = np.asarray(free, dtype=bool)
    free_p = np.pad(free, 1)
    height_p, width_p = free_p.shape
    obstacles_p = _padded_obstacles(free)
    n_obstacles = int(obstacles_p.max()) + 1

    # The feature transform alone; the flat feature index and the exact
    # squared distance replace its row and column images in place, a few rows
    # at a time (small temporaries: fresh memory is slow), in a fraction of
    # the time and memory of scipy's float64 distances.
    feature = ndi.distance_transform_edt(free_p, return_distances=False, return_indices=True)
    feature_flat, sqdist = feature
    cols = np.arange(width_p, dtype=np.int32)
    step = max(1, _CHUNK // width_p)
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
    for lo in range(0, near.size, _CHUNK):
        part = near[lo:lo + _CHUNK]
        np.take(obst, feat[lo:lo + _CHUNK], out=part, mode="clip")  # "clip": no buffer
        part[obst[lo:lo + _CHUNK] >= 0] = -1  # blocked

    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {CRITERIA}, got {criterion!r}")
    band_p = _band(free_p, near_p, obstacles_p)
    if criterion == "auto":
        band_p |= _ridge_band(free_p, obstacles_p, feature_flat, sqdist, ratio)
    elif not band_p.any():
        raise NoGVGError(
            f"the free space touches only {n_obstacles} obstacle, so its GVG (points "
            "equidistant to two distinct obstacles) is empty; the map needs at least "
            "one obstacle that does not touch the outer wall, or use --gvg auto"
        )
    skeleton = thin(_fill_pinholes(band_p, free_p))

    frame = _Padded(Frame(free.shape, resolution, origin))
    edge_labels_p = np.zeros_like(sqdist)  # lazily zeroed: only edge pixels are ever written
    min_leaf = (spur_length / resolution, robot_radius / resolution) if criterion == "auto" else None
    components_p = None if components is None else np.pad(components, 1)
    graph = _build_graph(skeleton, near_p, sqdist, feature_flat, frame, edge_labels_p, min_leaf,
                         components_p, connected)
    longest = max((d["length"] for _, _, d in graph.edges(data=True)), default=0.0)
    if components is None and criterion == "auto" and longest < np.sqrt(sqdist.max()) * resolution:
        # a round free space (or no ridge at all): its principal axis
        band_p = _principal_axis(free_p)
        edge_labels_p.fill(0)
        graph = _build_graph(thin(band_p), near_p, sqdist, feature_flat, frame, edge_labels_p, min_leaf,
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
    )


@dataclass(frozen=True)
class _Padded:
    """The map's frame, addressed by the pixels of the padded image."""

    frame: Frame

    @property
    def resolution(self):
        return self.frame.resolution

    def world(self, pixels_p):
        """World (x, y) of padded (row, col) pixel centres (N, 2), shape (N, 2)."""
        return self.frame.centres(pixels_p[:, 0] - 1, pixels_p[:, 1] - 1)


def _lookup(sorted_keys, queries):
    """Position of each query in ``sorted_keys``, or -1 where it is absent."""
    pos = np.minimum(np.searchsorted(sorted_keys, queries), sorted_keys.size - 1)
    return np.where(sorted_keys[pos] == queries, pos, -1)


def _build_graph(skeleton, near_p, sqdist, feature_flat, frame, edge_labels, min_leaf=None,
                 components=None, connected=True):
    """Turn 1-px curves into a MultiGraph, writing each edge's id into ``edge_labels``."""
    width = skeleton.shape[1]
    offsets = RING[:, 0] * width + RING[:, 1]
    pix = np.flatnonzero(skeleton.ravel())
    n = pix.size
    if n == 0:
        return nx.MultiGraph()
    nbr = _lookup(pix, pix[:, None] + offsets[None, :])  # (n, 8) neighbour indices or -1
    degree = (nbr >= 0).sum(axis=1)
    is_junction = degree >= 3

    # Junction clusters: 8-connected groups of junction pixels, one node each.
    rows, cols = np.nonzero(nbr >= 0)
    nb = nbr[rows, cols]
    jj = is_junction[rows] & is_junction[nb]
    n_clusters, cluster = connected_components(
        coo_matrix((np.ones(jj.sum()), (rows[jj], nb[jj])), shape=(n, n)), directed=False)
    cluster = np.where(is_junction, cluster, -1)
    # Renumber clusters 0..C-1 over junction pixels only.
    used = np.unique(cluster[is_junction])
    remap = np.full(n_clusters, -1)
    remap[used] = np.arange(used.size)
    cluster[is_junction] = remap[cluster[is_junction]]
    n_clusters = used.size

    # Paths: components of the non-junction pixels, ordered by one DFS from a
    # super root linked to one end of every component.
    pp = ~is_junction[rows] & ~is_junction[nb]
    sub = coo_matrix((np.ones(pp.sum()), (rows[pp], nb[pp])), shape=(n, n)).tocsr()
    sub_degree = np.diff(sub.indptr)
    n_comp, comp = connected_components(sub, directed=False)
    path_px = np.flatnonzero(~is_junction)
    start = np.full(n_comp, -1)
    ends = path_px[sub_degree[path_px] <= 1]
    start[comp[ends[::-1]]] = ends[::-1]  # lowest end pixel wins
    no_end = start < 0
    first_px = np.full(n_comp, n)
    np.minimum.at(first_px, comp[path_px], path_px)
    start[no_end] = first_px[no_end]
    comps = np.unique(comp[path_px])
    root = n
    links = start[comps]
    full = coo_matrix(
        (np.ones(pp.sum() + 2 * links.size),
         (np.r_[rows[pp], np.full(links.size, root), links],
          np.r_[nb[pp], links, np.full(links.size, root)])),
        shape=(n + 1, n + 1)).tocsr()
    order = depth_first_order(full, root, directed=False, return_predecessors=False)[1:]
    order_comp = comp[order]
    cuts = np.flatnonzero(np.diff(order_comp)) + 1
    runs = np.split(order, cuts)

    # Node pixel of each cluster: the one nearest the cluster's mean.
    jpx = np.flatnonzero(is_junction)
    node_pixel = np.empty(n_clusters, np.int64)
    if n_clusters:
        rc = np.stack(np.divmod(pix[jpx], width), axis=1).astype(float)
        cnt = np.bincount(cluster[jpx], minlength=n_clusters)
        mean = np.stack([np.bincount(cluster[jpx], rc[:, k], n_clusters) for k in (0, 1)], 1)
        mean /= cnt[:, None]
        d2 = ((rc - mean[cluster[jpx]]) ** 2).sum(axis=1)
        key = np.lexsort((pix[jpx], d2, cluster[jpx]))
        firsts = np.r_[0, np.flatnonzero(np.diff(cluster[jpx][key])) + 1]
        node_pixel[:] = pix[jpx][key][firsts]

    # Raw edges: (u, v, path of flat padded pixels); node ids: clusters, then ends.
    raw = []
    nodes = {c: ("junction", node_pixel[c]) for c in range(n_clusters)}

    def attached(i):
        c = cluster[nbr[i][nbr[i] >= 0]]
        return sorted(set(c[c >= 0].tolist()))

    for run in runs:
        a, b = run[0], run[-1]
        if sub_degree[a] == 2 and not attached(a):  # closed loop without a node
            anchor = len(nodes)
            nodes[anchor] = ("anchor", pix[a])
            raw.append([anchor, anchor, pix[run], True])
            continue
        ca, cb = attached(a), attached(b)
        if run.size == 1:  # one pixel between two clusters, or a one-pixel spur
            ca, cb = ca[:1], ca[1:2]
        u = ca[0] if ca else None
        v = cb[0] if cb else None
        if u is None:
            u = len(nodes)
            nodes[u] = ("end", pix[a])
        if v is None:
            v = len(nodes)
            nodes[v] = ("end", pix[b])
        raw.append([u, v, pix[run], False])

    narrow = []
    if min_leaf is not None and min_leaf[1] > 0:
        raw, narrow = _drop_narrow(raw, nodes, sqdist, min_leaf[1])
    raw, pruned, trimmed = _prune_and_merge(raw, nodes, None if min_leaf is None else sqdist,
                                            *(min_leaf or (0.0, 0.0)))
    kept = len(raw)
    if connected:
        raw = _largest_component(raw, nodes, components)
    fragments = kept - len(raw)
    raw = _split_fours(raw, nodes, near_p, feature_flat)
    graph = _assemble(raw, nodes, near_p, sqdist, feature_flat, frame, edge_labels)

    def listed(places):  # (flat pixel, length in pixels) -> world
        xy = frame.world(np.stack(np.divmod(np.array([p for p, _ in places], int), width), axis=-1))
        return [{"x": round(float(x), 6), "y": round(float(y), 6), "length": round(n * frame.resolution, 6)}
                for (x, y), (_, n) in zip(xy.reshape(-1, 2), places)]

    spurs = [(line[0], _length(line, width)) for line in pruned]
    graph.graph["removed"] = {"narrow": listed(narrow), "spurs": listed(spurs),
                              "trimmed_tips": trimmed, "fragments": fragments}
    return graph


def _prune_and_merge(raw, nodes, sqdist=None, min_leaf=0.0, min_width=0.0):
    """Drop short leaf edges (thinning spurs; with ``sqdist``, also leaves
    shorter than ``min_leaf`` pixels or than the radius of the node circle
    they hang from, or of median clearance below ``min_width`` pixels), then
    merge edges through nodes left with degree 2. Leaf edges are first cut
    back to where their clearance reaches ``min_width``. Returns the edges,
    the pruned edges' pixel lines (from the free end to the hub) and how
    many tips were cut back. Python loops over edges and nodes only."""

    def hub(e):
        return e[0] if nodes[e[1]][0] == "end" else e[1]

    def prunable_leaf(e):
        if e[0] == e[1] or "end" not in (nodes[e[0]][0], nodes[e[1]][0]):
            return False
        limit = SPUR_PIXELS
        if sqdist is not None:
            limit = max(limit, min_leaf, np.sqrt(sqdist.flat[nodes[hub(e)][1]]))
            if min_width > 0:
                if len(e) == 4:  # cache the edge's median clearance
                    e.append(float(np.median(np.sqrt(sqdist.flat[e[2]]))))
                if e[4] < min_width:
                    return True
        return e[2].size < limit

    pruned, trimmed = [], 0
    while True:
        if sqdist is not None and min_width > 0:
            trimmed += sum(_trim_narrow_tips(e, nodes, sqdist, min_width) for e in raw)
        spurs = [e for e in raw if not e[3] and (
            prunable_leaf(e) or (e[0] == e[1] and e[2].size < TINY_LOOP_PIXELS))]
        if len(spurs) >= len(raw):
            spurs = spurs[:len(raw) - 1]  # never prune the last edge
        if not spurs:
            break
        # the shortest spur at each node per round, so that a node's other
        # edges are merged (and judged again) before more of it is pruned
        best = {}
        for e in sorted(spurs, key=lambda e: (e[2].size, int(e[2].min()))):
            best.setdefault(hub(e) if e[0] != e[1] else e[0], e)
        gone = {id(e) for e in best.values()}
        raw = [e for e in raw if id(e) not in gone]
        for e in best.values():  # the pixel line from the free end to the hub
            line = np.r_[nodes[e[0]][1], e[2], nodes[e[1]][1]]
            pruned.append(line[::-1] if nodes[e[1]][0] == "end" else line)
        raw = _merge_twos(raw, nodes)
    return _merge_twos(raw, nodes), pruned, trimmed


def _length(line, width):
    """Length in pixels of a path of flat pixel indices."""
    rows, cols = np.divmod(np.asarray(line), width)
    return float(np.hypot(np.diff(rows), np.diff(cols)).sum())


def _drop_narrow(raw, nodes, sqdist, min_width):
    """Drop the edges that pass somewhere closer than ``min_width`` to an
    obstacle (a crack no robot fits through); junctions left with one edge
    become ends. Returns the edges and the narrowest pixel and the length
    (pixels) of each dropped edge."""
    narrow = [e for e in raw if e[2].size and sqdist.flat[e[2]].min() < min_width ** 2]
    if len(narrow) == len(raw):
        return raw, []
    gone = {id(e) for e in narrow}
    kept = _merge_twos([e for e in raw if id(e) not in gone], nodes)
    return kept, [(e[2][np.argmin(sqdist.flat[e[2]])], _length(e[2], sqdist.shape[1])) for e in narrow]


def _trim_narrow_tips(e, nodes, sqdist, min_width):
    """Cut a leaf edge back from its free end to its first pixel of clearance
    at least ``min_width`` (where a robot fits), in place: the end node moves
    there. An edge narrow all along is left whole (the median rule prunes it).
    Returns how many of its ends were cut back."""
    if e[3] or e[0] == e[1]:
        return 0
    cut = 0
    for k in (0, 1):
        w = e[k]
        if nodes[w][0] != "end":
            continue
        tip_first = e[2] if k == 0 else e[2][::-1]  # the path from the tip inwards
        line = np.r_[nodes[w][1], tip_first]
        wide = np.flatnonzero(sqdist.flat[line] >= min_width ** 2)
        if not wide.size or wide[0] == 0 or wide[0] == line.size - 1:
            continue
        nodes[w] = ("end", line[wide[0]])
        rest = line[wide[0] + 1:]
        e[2] = rest if k == 0 else rest[::-1]
        del e[4:]  # the cached median clearance
        cut += 1
    return cut


def _delaunay_diagonal(opposite, feature_flat, near, node_px, width, radius):
    """Of two pairs of opposite obstacles around a node, the pair whose
    closest points (the nearest feature pixel of each) form the Delaunay
    diagonal of the four: the Voronoi edge between the two vertices
    separates exactly that pair."""
    r0, c0 = divmod(int(node_px), width)
    idx = np.array([(r0 + dr) * width + c0 + dc for dr in range(-radius, radius + 1)
                    for dc in range(-radius, radius + 1)])
    idx = idx[(idx >= 0) & (idx < near.size)]
    ids, feats = near[idx], feature_flat.ravel()[idx]
    point = {}
    for o in {o for p in opposite for o in p}:
        f = feats[ids == o]
        if not f.size:
            return None
        fr, fc = np.divmod(f, width)
        k = np.argmin((fr - r0) ** 2 + (fc - c0) ** 2)
        point[o] = np.array([fr[k], fc[k]], float)
    (a, c), (b, d) = opposite
    pa, pb, pc, pd = point[a], point[b], point[c], point[d]
    # order a, b, c, d around the node, then the in-circle test of d against a, b, c
    centre = (pa + pb + pc + pd) / 4
    order = sorted([a, b, c, d], key=lambda o: np.arctan2(*(point[o] - centre)))
    if {order[0], order[2]} != {a, c}:
        return None  # the pairs do not alternate around the node
    m = np.array([[*(point[o] - point[order[3]]), ((point[o] - point[order[3]]) ** 2).sum()]
                  for o in order[:3]])
    incircle = np.linalg.det(m)  # > 0: order[3] inside the circle of the first three (ccw)
    if abs(incircle) < 1e-9:
        return None
    u, v = point[order[1]] - point[order[0]], point[order[2]] - point[order[0]]
    ccw = u[0] * v[1] - u[1] * v[0] > 0
    inside = (incircle > 0) == ccw
    # inside: the diagonal order[1]-order[3] is Delaunay, else order[0]-order[2]
    pair = tuple(sorted((order[1], order[3]) if inside else (order[0], order[2])))
    return pair if pair in opposite else None


def _split_fours(raw, nodes, near_p, feature_flat, radius=3):
    """Split each node where four obstacles meet into the two nodes of
    degree 3 that the raster could not separate (two Voronoi vertices closer
    than about two pixels), joined by a short edge.

    Around such a node the incident edges separate A|B, B|C, C|D and D|A.
    The short edge separates either A|C (the node splits into {A|B, B|C} and
    {C|D, D|A}) or B|D; the pair whose regions touch more often around the
    node (4-adjacent pixels with those two nearest obstacles) wins.
    """
    width = near_p.shape[1]
    near = near_p.ravel()
    pairs = _edge_pairs([e[2] for e in raw], near_p)
    pair_of = {id(e): p for e, p in zip(raw, pairs)}
    ends_at = {w: ([], []) for w in nodes}  # a split only moves ends to the new node
    for e in raw:
        ends_at[e[0]][0].append((e, 0))
        ends_at[e[1]][1].append((e, 1))
    for w in [w for w, (kind, _) in list(nodes.items()) if kind == "junction"]:
        ends = ends_at[w][0] + ends_at[w][1]
        if len(ends) != 4 or any(e[0] == e[1] for e, _ in ends):
            continue
        ps = [pair_of[id(e)] for e, _ in ends]
        obstacles = sorted({o for p in ps for o in p})
        if len(obstacles) != 4 or len(set(ps)) != 4 or any(a == b for a, b in ps):
            continue
        count = {o: sum(o in p for p in ps) for o in obstacles}
        if any(c != 2 for c in count.values()):
            continue
        r0, c0 = divmod(int(nodes[w][1]), width)
        win = near_p[r0 - radius:r0 + radius + 1, c0 - radius:c0 + radius + 1]
        touch = {}
        for a, b in ((win[:, :-1], win[:, 1:]), (win[:-1, :], win[1:, :])):
            ok = (a >= 0) & (b >= 0) & (a != b)
            for lo, hi in zip(np.minimum(a, b)[ok].tolist(), np.maximum(a, b)[ok].tolist()):
                touch[(lo, hi)] = touch.get((lo, hi), 0) + 1
        # the obstacles that do not share an incident edge with each other
        opposite = [(a, b) for i, a in enumerate(obstacles) for b in obstacles[i + 1:] if (a, b) not in ps]
        if len(opposite) != 2:
            continue
        scores = [touch.get(p, 0) for p in opposite]
        if scores[0] != scores[1]:
            inner = opposite[int(np.argmax(scores))]
        else:  # touching nowhere: the Delaunay diagonal of the four closest points
            inner = _delaunay_diagonal(opposite, feature_flat, near, nodes[w][1], width, radius)
            if inner is None:
                continue
        side = [o for o in obstacles if o not in inner][0]  # edges touching it go to the new node
        moved = [(e, k) for (e, k), p in zip(ends, ps) if side in p]
        # the new node stands on the first pixel of one moved edge, next to the cluster
        e0, k0 = moved[0]
        anchor_px = int(e0[2][0] if k0 == 0 else e0[2][-1])
        w2 = max(nodes) + 1
        nodes[w2] = ("junction", anchor_px)
        for e, k in moved:
            e[k] = w2
        raw.append([w, w2, np.array([nodes[w][1]]), False])
    return raw


def _largest_component(raw, nodes, components=None):
    """Keep the connected part of the graph with the most pixels (in each
    free component, with ``components``: padded labels): the roadmap that
    robots can drive. Detached parts are digitisation noise (a few pixels at
    an image corner or a jagged wall), ridges that break under "auto", or
    strict GVG pieces that no curve joins."""
    graph = nx.MultiGraph()
    graph.add_nodes_from({w for e in raw for w in e[:2]})
    for k, e in enumerate(raw):
        graph.add_edge(e[0], e[1], key=k, size=e[2].size, region=0 if components is None
                       else int(components.flat[e[2][0]]))
    parts = list(nx.connected_components(graph))
    if len(parts) <= 1:
        return raw
    best = {}
    for p in parts:
        edges = list(graph.subgraph(p).edges(data=True))
        size = sum(d["size"] for _, _, d in edges)
        region = edges[0][2]["region"] if edges else 0
        if region not in best or size > best[region][0]:
            best[region] = (size, p)
    keep = set().union(*(p for _, p in best.values()))
    for w in [w for w in nodes if w not in keep]:
        del nodes[w]
    return [e for e in raw if e[0] in keep]


def _merge_twos(raw, nodes):
    """Tidy the nodes after edges were removed: drop the nodes left without
    an edge, make junctions left with one edge ends, and merge the two edges
    at every junction left with degree 2."""
    while True:
        degree = {}
        for e in raw:
            degree[e[0]] = degree.get(e[0], 0) + 1
            degree[e[1]] = degree.get(e[1], 0) + 1
        for w in [w for w in nodes if w not in degree]:
            del nodes[w]
        for w in [w for w, d in degree.items() if d == 1 and nodes[w][0] == "junction"]:
            nodes[w] = ("end", nodes[w][1])
        twos = [w for w, d in degree.items() if d == 2 and nodes[w][0] == "junction"]
        if not twos:
            return raw
        w = twos[0]
        incident = [e for e in raw if e[0] == w or e[1] == w]
        node_px = np.array([nodes[w][1]])
        if len(incident) == 1:  # a loop through w only: it becomes a loop without a node
            e = incident[0]
            nodes[w] = ("anchor", nodes[w][1])
            e[2] = np.r_[node_px, e[2]]
            e[3] = True
            continue
        e1, e2 = incident
        p1 = e1[2] if e1[1] == w else e1[2][::-1]
        o1 = e1[0] if e1[1] == w else e1[1]
        p2 = e2[2] if e2[0] == w else e2[2][::-1]
        o2 = e2[1] if e2[0] == w else e2[0]
        raw = [e for e in raw if e is not e1 and e is not e2]
        raw.append([o1, o2, np.r_[p1, node_px, p2], False])
        del nodes[w]


def _assemble(raw, nodes, near_p, sqdist, feature_flat, frame, edge_labels):
    width_p = edge_labels.shape[1]
    res = frame.resolution
    # Renumber nodes in raster order of their pixel, edges by their first pixel.
    old = sorted(nodes, key=lambda k: (nodes[k][0] == "anchor", nodes[k][1]))
    new_id = {k: i for i, k in enumerate(old)}
    node_px = np.array([nodes[k][1] for k in old], np.int64)
    node_rc = np.stack(np.divmod(node_px, width_p), axis=1)
    node_xy = frame.world(node_rc.astype(float))
    closest = _closest_points(node_px, near_p, feature_flat, frame)
    graph = nx.MultiGraph()
    for i, k in enumerate(old):
        kind = nodes[k][0]
        graph.add_node(i, kind=kind, pixel=(int(node_rc[i, 0] - 1), int(node_rc[i, 1] - 1)),
                       xy=(float(node_xy[i, 0]), float(node_xy[i, 1])),
                       radius=float(np.sqrt(sqdist.flat[node_px[i]]) * res),
                       closest=closest[i] if kind != "anchor" else [])

    raw.sort(key=lambda e: int(e[2].min()))
    pairs = _edge_pairs([e[2] for e in raw], near_p)
    labels_flat = edge_labels.ravel()
    free_flat = near_p.ravel() >= 0
    # Each edge's pixel route from node to node: the head bridge across u's
    # junction cluster, the path, the tail bridge; one frame conversion for all.
    routes, ends = [], []
    for edge in raw:
        u, v, path, loop = edge[:4]
        u, v = new_id[u], new_id[v]
        if u > v:
            u, v, path = v, u, path[::-1]
        ends.append((u, v, path, loop))
        rc = np.stack(np.divmod(path, width_p), axis=1)
        if loop and graph.nodes[u]["kind"] == "anchor":
            routes.append(np.r_[rc, rc[:1]])
        else:  # through free pixels across the junction clusters
            routes.append(np.r_[_bridge(free_flat, width_p, node_px[u], path[0]), rc,
                                _bridge(free_flat, width_p, path[-1], node_px[v])])
    world = np.split(frame.world(np.concatenate(routes).astype(float)),
                     np.cumsum([len(r) for r in routes])[:-1])
    for eid, ((u, v, path, loop), points) in enumerate(zip(ends, world), start=1):
        if not (loop and graph.nodes[u]["kind"] == "anchor"):
            points = np.r_[[graph.nodes[u]["xy"]], points, [graph.nodes[v]["xy"]]]
        labels_flat[path] = eid
        graph.add_edge(u, v, key=eid, id=eid, pixels=np.stack(np.divmod(path, width_p), axis=1) - 1,
                       points=points, length=float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum()),
                       obstacles=pairs[eid - 1], loop=bool(loop))
    return graph


def free_path(passable, a, b, shape):
    """Shortest 8-connected path of passable pixels from a to b, searched in
    a box around them that grows until the path is found. ``passable(box)``
    gives the bool mask of a box (a pair of slices)."""
    for margin in (2, 8, 32, max(shape)):
        rows = slice(max(min(a[0], b[0]) - margin, 0), max(a[0], b[0]) + margin + 1)
        cols = slice(max(min(a[1], b[1]) - margin, 0), max(a[1], b[1]) + margin + 1)
        cost = np.where(passable((rows, cols)), 1.0, np.inf)
        try:
            path, _ = route_through_array(cost, (a[0] - rows.start, a[1] - cols.start),
                                          (b[0] - rows.start, b[1] - cols.start),
                                          fully_connected=True, geometric=True)
        except ValueError:  # no path inside this box
            continue
        return np.asarray(path) + [rows.start, cols.start]
    raise ValueError(f"no passable path from pixel {tuple(a)} to {tuple(b)}")


def _bridge(free_flat, width, a, b):
    """Pixels strictly between pixels a and b (flat indices), through free
    pixels: from a node pixel across its junction cluster to an edge's end."""
    ar, ac = divmod(int(a), width)
    br, bc = divmod(int(b), width)
    if max(abs(ar - br), abs(ac - bc)) <= 1:
        return np.zeros((0, 2), int)
    shape = (free_flat.size // width, width)
    path = free_path(lambda box: free_flat.reshape(shape)[box], np.array([ar, ac]), np.array([br, bc]), shape)
    return path[1:-1]


def _edge_pairs(paths, near_p):
    """For each edge, the pair of obstacles most often seen in the 3 x 3
    windows of its pixels (the lowest and highest nearest-obstacle id)."""
    width = near_p.shape[1]
    near = near_p.ravel()
    pix = np.concatenate(paths)
    edge = np.repeat(np.arange(len(paths)), [p.size for p in paths])
    offs = np.array([dr * width + dc for dr in (-1, 0, 1) for dc in (-1, 0, 1)])
    ids = near[pix[:, None] + offs[None, :]].astype(np.int64)
    lo = np.where(ids >= 0, ids, np.iinfo(np.int32).max).min(axis=1)
    hi = ids.max(axis=1)
    # windows that see two obstacles vote for their pair; an edge whose
    # windows all see one obstacle (a ridge of that obstacle, under "auto")
    # separates that obstacle from itself
    code = lo * (1 << 32) + hi
    keys = np.where(lo != hi, code, -1 - code)
    order = np.lexsort((keys, edge))
    e, k = edge[order], keys[order]
    start = np.r_[True, (e[1:] != e[:-1]) | (k[1:] != k[:-1])]
    runs = np.flatnonzero(start)
    counts = np.diff(np.r_[runs, e.size])
    run_edge, run_key = e[runs], k[runs]
    best = np.lexsort((-counts, run_key < 0, run_edge))  # two-obstacle pairs first
    first = best[np.r_[True, run_edge[best][1:] != run_edge[best][:-1]]]
    out = []
    for key in run_key[first]:
        key = int(key if key >= 0 else -1 - key)
        out.append((key >> 32, key & 0xFFFFFFFF))
    return out


def _closest_points(node_px, near_p, feature_flat, frame, radius=2):
    """One closest point per obstacle touching each node circle: among the
    features of the free pixels within ``radius`` of the node, the nearest
    to the node, for each obstacle. Returns a list of [(obstacle, x, y)]."""
    width = near_p.shape[1]
    dr, dc = np.mgrid[-radius:radius + 1, -radius:radius + 1]
    window = node_px[:, None] + (dr * width + dc).ravel()[None, :]
    window = np.clip(window, 0, near_p.size - 1)
    ids = near_p.ravel()[window]
    fr, fc = np.divmod(feature_flat.ravel()[window], width)
    nr, nc = np.divmod(node_px, width)
    d2 = (fr - nr[:, None]) ** 2 + (fc - nc[:, None]) ** 2
    node = np.repeat(np.arange(node_px.size), window.shape[1])
    ids, fr, fc, d2 = ids.ravel(), fr.ravel(), fc.ravel(), d2.ravel()
    keep = ids >= 0
    node, ids, fr, fc, d2 = node[keep], ids[keep], fr[keep], fc[keep], d2[keep]
    order = np.lexsort((fc, fr, d2, ids, node))
    node, ids, fr, fc = node[order], ids[order], fr[order], fc[order]
    first = np.r_[True, (node[1:] != node[:-1]) | (ids[1:] != ids[:-1])]
    xy = frame.world(np.stack([fr[first], fc[first]], axis=1).astype(float))
    out = [[] for _ in range(node_px.size)]
    for n, o, (x, y) in zip(node[first], ids[first], xy):
        out[n].append((int(o), float(x), float(y)))
    return out


def gvg_to_dict(gvg):
    """The GVG as the plain data of ``gvg.json`` (world coordinates).

    ``{"map": {"width", "height", "resolution", "origin": [x0, y0]},
    "nodes": [{"id", "x", "y", "radius", "kind", "closest": [[obstacle, x, y], ...]}],
    "edges": [{"id", "u", "v", "obstacles": [i, j], "length", "points": [[x, y], ...]}]}``;
    ``u`` and ``v`` are null for a loop without a node.
    """
    height, width = gvg.free.shape

    def r(v):
        return round(float(v), 9)

    nodes = [{"id": int(n), "x": r(d["xy"][0]), "y": r(d["xy"][1]), "radius": r(d["radius"]),
              "kind": d["kind"], "closest": [[o, r(x), r(y)] for o, x, y in d["closest"]]}
             for n, d in gvg.junctions()]
    edges = []
    for u, v, d in sorted(gvg.graph.edges(data=True), key=lambda e: e[2]["id"]):
        anchor = gvg.graph.nodes[u]["kind"] == "anchor"
        edges.append({"id": d["id"], "u": None if anchor else int(u), "v": None if anchor else int(v),
                      "obstacles": list(d["obstacles"]), "length": r(d["length"]),
                      "points": np.round(d["points"], 9).tolist()})
    return {"map": {"width": width, "height": height, "resolution": gvg.resolution,
                    "origin": list(gvg.origin)},
            "nodes": nodes, "edges": edges}
