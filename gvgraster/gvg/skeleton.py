"""Thinning the GVG band to curves and tracing the curves into edges.

The band is thinned to 8-connected curves one pixel wide (:func:`thin`);
the curves are traced into the nodes and :class:`Edge` records of a graph
under construction (:func:`trace`), which the pruning steps
(:mod:`gvgraster.gvg.prune`) edit and :func:`gvgraster.gvg.graph.build_graph` turns
into the GVG's :class:`networkx.MultiGraph`.

Shapes: (H, W) the image; N curve pixels; P pixels of one edge.
Pixels are flat indices into the image padded by a one-pixel frame.

The nodes under construction are a dict ``{node id: (kind, flat pixel)}``,
``kind`` one of ``"junction"``, ``"end"`` and ``"anchor"`` (see
:func:`gvgraster.gvg.extract.extract_gvg`).
"""

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, depth_first_order

from gvgraster._raster import RING, lookup

__all__ = ["Edge", "fill_pinholes", "thin", "trace"]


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


def fill_pinholes(band, free_p):
    """Fill the free pixels whose four 4-neighbours are all band pixels.

    EDT ties make such one-pixel holes; filled, thinning makes no tiny loop
    around them. Larger holes are caught as short loops by the graph.

    Parameters
    ----------
    band, free_p : (H, W) bool

    Returns
    -------
    (H, W) bool
        ``band`` itself if there is no pinhole, else a filled copy.
    """
    inner = (slice(1, -1), slice(1, -1))
    hole = free_p[inner] & ~band[inner]
    hole &= band[:-2, 1:-1] & band[2:, 1:-1] & band[1:-1, :-2] & band[1:-1, 2:]
    if hole.any():
        band = band.copy()
        band[inner] |= hole
    return band


@dataclass(slots=True, eq=False)
class Edge:
    """One edge of the graph under construction.

    Compared by identity (``eq=False``): the steps that edit the graph
    keep, drop and merge particular records.

    Attributes
    ----------
    u, v : int
        Node ids at the first and the last pixel of ``path``.
    path : (P,) int64
        Flat padded pixels from ``u`` to ``v``, without the nodes' own pixels.
    loop : bool
        True for a closed loop without a node (``u == v`` is its anchor).
    median_clearance : float or None
        The median clearance of ``path`` in pixels, cached by the pruning;
        None until computed, and reset to None whenever ``path`` changes.
    """

    u: int
    v: int
    path: np.ndarray
    loop: bool
    median_clearance: float | None = None

    def end(self, k):
        """The node at the start (``k == 0``) or the end (``k == 1``) of the path."""
        return self.v if k else self.u

    def set_end(self, k, node):
        """Move the start (``k == 0``) or the end (``k == 1``) of the edge to ``node``."""
        if k:
            self.v = node
        else:
            self.u = node


def trace(pix, width):
    """Trace curves one pixel wide into nodes and edges.

    The pixels with three or more 8-neighbours are junction pixels; each
    8-connected cluster of them is one junction node. The other pixels form
    paths, each an edge between the junctions it touches; a path end that
    touches no junction is an end node, and a closed path touching none is a
    loop carried by an anchor node.

    Parameters
    ----------
    pix : (N,) int64
        The curve pixels, increasing flat indices into an image of ``width``
        columns whose border holds no curve pixel; at least one.
    width : int

    Returns
    -------
    edges : list of Edge
    nodes : dict
        ``{node id: (kind, flat pixel)}``: the junctions (ids 0..C-1, the
        node pixel of each cluster the one nearest its mean), then the ends
        and anchors in the order their paths are met.

    Notes
    -----
    Whole-array work over the N pixels (connected components and one
    depth-first order of sparse adjacency matrices); Python loops only
    over the paths.
    """
    offsets = RING[:, 0] * width + RING[:, 1]
    nbr = lookup(pix, pix[:, None] + offsets[None, :])  # (N, 8) neighbour indices or -1
    is_junction = (nbr >= 0).sum(axis=1) >= 3
    rows, cols = np.nonzero(nbr >= 0)
    nb = nbr[rows, cols]  # the 8-adjacent pairs (rows, nb) of pixel indices
    cluster, n_clusters = _junction_clusters(is_junction, rows, nb)
    runs, sub_degree = _path_runs(is_junction, rows, nb)
    node_pixel = _node_pixels(pix, width, is_junction, cluster, n_clusters)
    return _edges_of_runs(runs, pix, nbr, sub_degree, cluster, node_pixel)


def _junction_clusters(is_junction, rows, nb):
    """The 8-connected groups of junction pixels: the cluster id (0..C-1)
    of every junction pixel, -1 on the others; and C."""
    n = is_junction.size
    jj = is_junction[rows] & is_junction[nb]
    n_clusters, cluster = connected_components(
        coo_matrix((np.ones(jj.sum()), (rows[jj], nb[jj])), shape=(n, n)), directed=False)
    cluster = np.where(is_junction, cluster, -1)
    # Renumber clusters 0..C-1 over junction pixels only.
    used = np.unique(cluster[is_junction])
    remap = np.full(n_clusters, -1)
    remap[used] = np.arange(used.size)
    cluster[is_junction] = remap[cluster[is_junction]]
    return cluster, used.size


def _path_runs(is_junction, rows, nb):
    """The paths: components of the non-junction pixels, each ordered from
    one end (its lowest end pixel, or its lowest pixel if it is closed) by
    one DFS from a super root linked to those starts. Returns the runs of
    pixel indices and every pixel's number of non-junction neighbours."""
    n = is_junction.size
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
    return np.split(order, cuts), sub_degree


def _node_pixels(pix, width, is_junction, cluster, n_clusters):
    """The node pixel of each junction cluster: the one nearest the
    cluster's mean (ties to the lowest flat index)."""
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
    return node_pixel


def _edges_of_runs(runs, pix, nbr, sub_degree, cluster, node_pixel):
    """The edges of the paths and the nodes: the junction clusters, then an
    end node for each path end attached to no cluster and an anchor for each
    closed loop without a node."""
    edges = []
    nodes = {c: ("junction", node_pixel[c]) for c in range(node_pixel.size)}

    def attached(i):
        c = cluster[nbr[i][nbr[i] >= 0]]
        return sorted(set(c[c >= 0].tolist()))

    for run in runs:
        a, b = run[0], run[-1]
        if sub_degree[a] == 2 and not attached(a):  # closed loop without a node
            anchor = len(nodes)
            nodes[anchor] = ("anchor", pix[a])
            edges.append(Edge(anchor, anchor, pix[run], True))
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
        edges.append(Edge(u, v, pix[run], False))
    return edges, nodes
