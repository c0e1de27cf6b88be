"""The cells stage: one GVG cell per GVG edge.

The cell of an edge is the set of free points that retract onto it (the
paper's Lemma 2; DESIGN.md): from a free point, ascend the clearance by moving
straight away from the nearest obstacle point until the GVG is met. Away from
the GVG that path is a straight ray from the nearest obstacle point, so a
cell's boundaries are the segments from each end node to its closest points.

On the raster every free pixel gets a *parent*: its 8-neighbour in the
direction away from its nearest blocked pixel (the feature of the EDT), or,
where that does not increase the clearance (on a ridge between two parts of
one obstacle), its neighbour of largest clearance. Clearance increases
strictly along parents, so the parent pointers form a forest whose roots are
the GVG band and the local maxima; pointer jumping finds every pixel's root
in O(log depth) whole-array passes. A band pixel takes the label of the
nearest GVG edge that separates the same two obstacles, which settles the
pixels near a node on the correct side of the node's cut segments.

Shapes: (H, W) the image; E edges (= cells).
"""

import networkx as nx
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from skimage.segmentation import watershed

from gvgraster._raster import CHUNK, RING, bounding_box, lookup
from gvgraster.gvg import _cells

__all__ = ["gvg_cells", "cell_adjacency", "cell_areas", "cell_moments"]

_TAN_22_5 = np.tan(np.pi / 8)
_NO_BAND, _FAN = -1, -2  # provisional labels (-2, -3, ...: the fans of split features)


def _pseudo_angles(idx, feat, width):
    """A cheap increasing function of the angle of the ray from each feature
    to its pixel, in [0, 4) (the "diamond angle")."""
    rows, cols = np.divmod(idx.astype(np.int32), np.int32(width))
    fr, fc = np.divmod(feat.astype(np.int32), np.int32(width))
    dy = (rows - fr).astype(np.float32)
    dx = (cols - fc).astype(np.float32)
    p = dy / (np.abs(dx) + np.abs(dy))
    p[dx < 0] = 2.0 - p[dx < 0]
    p[(dx >= 0) & (dy < 0)] += 4.0
    return p


def gvg_cells(gvg):
    """Label every free pixel with the id of the GVG edge it retracts onto.

    Parameters
    ----------
    gvg : gvgraster.gvg.extract.GVG

    Returns
    -------
    cells : (H, W) int32
        1..E on the free pixels of ``gvg.free``, 0 on blocked pixels. Every
        edge's own pixels carry its id. (A view into a padded array.)

    Notes
    -----
    O(H W log D) for a retraction depth of D pixels, whole-array work only.
    Pixels whose ascent ends at a local maximum of the clearance that is not
    on the GVG (a pocket of a single obstacle) are labelled by a watershed of
    the negated clearance from the labelled pixels around them.
    """
    near_p, band_p = gvg.field("near_p"), gvg.field("band_p")
    shape = band_p.shape
    width = shape[1]
    sq = gvg.sqdist_p.ravel()
    near = near_p.ravel()
    band = band_p.ravel()
    edge_labels = gvg.field("edge_labels_p").ravel()

    # Band pixels: the nearest edge that separates the same two obstacles.
    band_idx = np.flatnonzero(band)
    band_label = _band_labels(band_idx, near, edge_labels, width, gvg.edges())
    on_edge = np.flatnonzero(edge_labels)

    # The ray from a blocked pixel c through a pixel ends on the band at
    # pixels whose feature is c. So a pixel whose feature c is the feature of
    # band pixels of one label only takes that label (one gather for most
    # pixels). Where they disagree (the wide fan of a convex corner that
    # nodes' cut segments split), the band pixels of c sorted by their angle
    # from c show where the label changes, and a pixel takes the label of the
    # band pixel at the nearest angle: the label after the last change whose
    # midpoint angle it reaches. Features that no band pixel has (rays that
    # end on a ridge of one obstacle) are left to the ray ascent below.
    feature = gvg.field("feature_p").ravel()
    feat_b = feature[band_idx]
    angle_b = _pseudo_angles(band_idx, feat_b, width)
    order = np.lexsort((angle_b, feat_b))
    fb, lb, ab = feat_b[order], band_label[order], angle_b[order]
    new_group = np.r_[True, fb[1:] != fb[:-1]]
    after = np.flatnonzero(~new_group & np.r_[False, lb[1:] != lb[:-1]])  # first pixel after a change
    group = np.cumsum(new_group) - 1
    starts = np.flatnonzero(new_group)
    n_changes = np.bincount(group[after], minlength=starts.size)
    first_change = np.searchsorted(after, starts)  # index in `after` of each group's first change
    boundary = (ab[after - 1] + ab[after]) / 2
    fan_groups = np.flatnonzero(n_changes > 0)  # fan k is group fan_groups[k]
    code = lb[starts].astype(np.int32)
    code[fan_groups] = _FAN - np.arange(fan_groups.size)
    # the code of every feature, in 16 bits where they fit (a whole image of
    # them is the largest temporary of the labelling)
    small = np.iinfo(np.int16)
    kind = np.int16 if code.size == 0 or (small.min <= code.min() and code.max() <= small.max) else np.int32
    by_feature = np.full(sq.size, _NO_BAND, kind)
    by_feature[fb[starts]] = code
    # only the rows that hold free pixels: the others are blocked, 0 (pages never touched)
    box = bounding_box(gvg.free)
    span = (0, 0) if box is None else ((box[0].start + 1) * width, (box[0].stop + 1) * width)
    labels = np.zeros(sq.size, np.int32)
    for lo in range(*span, CHUNK):  # in chunks: small temporaries stay cached
        hi = min(lo + CHUNK, span[1])
        part = labels[lo:hi]
        part[:] = by_feature[feature[lo:hi]]
        part[near[lo:hi] < 0] = 0
    del by_feature
    labels[band_idx] = band_label
    labels[on_edge] = edge_labels[on_edge]  # every edge pixel is its own cell's, band or not
    fans = _chunked_flatnonzero(lambda lo, hi: labels[lo:hi] <= _FAN, span)
    for fan in np.split(fans, np.arange(CHUNK, fans.size, CHUNK)):  # small temporaries stay cached
        g = fan_groups[_FAN - labels[fan]]
        angle = _pseudo_angles(fan, feature[fan], width)
        base, n = first_change[g], n_changes[g]
        passed = np.zeros(fan.size, np.int32)
        for j in range(int(n.max(initial=0))):
            passed += (j < n) & (angle >= boundary[np.minimum(base + j, after.size - 1)])
        labels[fan] = np.where(passed == 0, lb[starts[g]], lb[after[np.maximum(base + passed - 1, 0)]])

    # The rest ascend along their rays to a labelled pixel: pointer jumping
    # on their own (compact) indices; a labelled parent is a root.
    idx = _chunked_flatnonzero(lambda lo, hi: labels[lo:hi] == _NO_BAND, span)
    if idx.size:
        parent = _ray_parents(idx, feature[idx], sq, near, width)
        up = lookup(idx, parent).astype(idx.dtype)  # -1: the parent is labelled (or none)
        root = np.where(up < 0, parent, idx)
        up = np.where(up < 0, np.arange(idx.size, dtype=idx.dtype), up)
        while True:
            jumped = up[up]
            if np.array_equal(jumped, up):
                break
            up = jumped
        labels[idx] = np.maximum(labels[root[up]], 0)

    cells = labels.reshape(shape)
    stuck = _chunked_flatnonzero(lambda lo, hi: (labels[lo:hi] == 0) & (near[lo:hi] >= 0), span)
    if stuck.size:
        _fill_pockets(cells, stuck, gvg.sqdist_p, near_p >= 0)
    return cells[1:-1, 1:-1]


def _chunked_flatnonzero(test, span):
    """``np.flatnonzero`` of the boolean ``test(lo, hi)`` of the flat pixels
    [start, stop) of ``span``, chunk by chunk, as int32 (half the memory of
    the index arrays derived from it) where the image allows."""
    start, stop = span
    kind = np.int32 if stop < np.iinfo(np.int32).max else np.int64
    return np.concatenate([np.empty(0, kind)] + [(np.flatnonzero(test(lo, min(lo + CHUNK, stop))) + lo).astype(kind)
                                                 for lo in range(start, stop, CHUNK)])


def _ray_parents(idx, feat, sq, near, width):
    """Parents along the retraction rays of the free pixels ``idx``.

    A pixel q with nearest blocked pixel c retracts along the ray from c
    through q. Its parent is the pixel nearest q + f (q - c), for the largest
    f in 1, 1/2, 1/4, ... that keeps c a nearest point (to within one pixel),
    keeps the nearest obstacle and increases the clearance: long jumps make
    the rounding to pixels negligible, where unit steps would follow the
    eight compass directions instead of the ray. Failing all, a unit step in
    the ray's compass direction, or else the steepest ascent of the
    clearance. The clearance increases strictly from a pixel to its parent,
    so the parents form a forest.

    Parameters
    ----------
    idx : (N,) int32
        Flat indices (padded image) of the pixels.
    feat : (N,) int32
        Flat indices of their nearest blocked pixels.
    sq, near : (H' W',) int32
        Squared clearance in pixels and nearest obstacle id of every pixel (flat).
    width : int

    Returns
    -------
    (N,) int32
        Flat index of each pixel's parent (itself where none exists).
    """
    parent = _cells.ray_parents(idx, feat, sq, near, width, _TAN_22_5)
    bad = np.flatnonzero(parent == idx)
    if bad.size:
        parent[bad] = _steepest_ascent(idx[bad], sq, near, width)
    return parent


def _steepest_ascent(idx, sq, near, width):
    """The 8-neighbour of largest clearance, or the pixel itself if none is higher."""
    offsets = RING[:, 0] * width + RING[:, 1]
    cand = idx[:, None] + offsets[None, :]
    value = np.where(near[cand] >= 0, sq[cand], -1)
    best = np.argmax(value, axis=1)
    higher = value[np.arange(idx.size), best] > sq[idx]
    return np.where(higher, cand[np.arange(idx.size), best], idx)


def _band_labels(band_idx, near, edge_labels, width, edges):
    """Label band pixels with the nearest edge separating the same obstacles.

    A band pixel lies between its own nearest obstacle and that of a
    4-neighbour. Among the edge pixels within one pixel, then within three
    (in order of distance), the first whose edge separates that pair wins,
    else the nearest edge pixel of any pair. The frame keeps every window
    inside the padded image for the first search; the second clips.
    """
    own = near[band_idx]
    other = np.full(band_idx.size, -1, np.int32)
    for off in (1, -1, width, -width):
        nb = near[band_idx + off]
        take = (other < 0) & (nb >= 0) & (nb != own)
        other[take] = nb[take]
    other = np.where(other < 0, own, other)  # on a ridge of one obstacle
    lo, hi = np.minimum(own, other), np.maximum(own, other)
    pair = np.full((len(edges) + 1, 2), -2, np.int64)
    for d in edges:
        pair[d["id"]] = d["obstacles"]

    out = np.zeros(band_idx.size, np.int32)
    todo = np.arange(band_idx.size)
    for radius in (1, 3):
        dr, dc = np.mgrid[-radius:radius + 1, -radius:radius + 1]
        order = np.argsort((dr ** 2 + dc ** 2).ravel(), kind="stable")
        offsets = (dr * width + dc).ravel()[order]
        cand = np.clip(band_idx[todo, None] + offsets[None, :], 0, edge_labels.size - 1)
        labels = edge_labels[cand]
        match = (pair[labels, 0] == lo[todo, None]) & (pair[labels, 1] == hi[todo, None])
        hit = match.any(axis=1)
        out[todo[hit]] = labels[hit, np.argmax(match[hit], axis=1)]
        if radius == 3:
            near_any = ~hit & (labels > 0).any(axis=1)
            out[todo[near_any]] = labels[near_any, np.argmax(labels[near_any] > 0, axis=1)]
        todo = todo[out[todo] == 0]
        if not todo.size:
            return out
    epix = np.flatnonzero(edge_labels)
    tree = cKDTree(np.stack(np.divmod(epix, width), axis=1))
    _, k = tree.query(np.stack(np.divmod(band_idx[todo], width), axis=1))
    out[todo] = edge_labels[epix[k]]
    return out


def _fill_pockets(cells, idx, sq, free):
    """Label the pixels of clearance pockets, in place: a watershed of the
    negated clearance from the labelled pixels, in each pocket's bounding box.
    The pockets are found among the stuck pixels (flat indices ``idx``,
    ascending) only, never over the image."""
    width = cells.shape[1]
    rows, cols = np.divmod(idx, width)
    src, dst = [], []
    for dr, dc in RING[:4]:  # each 8-adjacent pair once
        nb = idx + dr * width + dc
        pos = lookup(idx, nb)
        hit = pos >= 0
        src.append(np.flatnonzero(hit))
        dst.append(pos[hit])
    src, dst = np.concatenate(src), np.concatenate(dst)
    n, comp = connected_components(coo_matrix((np.ones(src.size), (src, dst)), shape=(idx.size,) * 2),
                                   directed=False)
    order = np.argsort(comp, kind="stable")
    for members in np.split(order, np.flatnonzero(np.diff(comp[order])) + 1):  # one crop per pocket
        r, c = rows[members], cols[members]
        box = (slice(max(r.min() - 1, 0), r.max() + 2), slice(max(c.min() - 1, 0), c.max() + 2))
        filled = watershed(-np.sqrt(sq[box]), markers=cells[box], mask=free[box])
        cells[r, c] = filled[r - box[0].start, c - box[1].start]


def cell_adjacency(graph):
    """The cell adjacency graph: cells whose edges share a node are adjacent.

    Parameters
    ----------
    graph : networkx.MultiGraph
        The GVG (edge attribute ``id``).

    Returns
    -------
    networkx.Graph
        Nodes are the edge ids 1..E; an edge joins two cells that share a node.
    """
    adj = nx.Graph()
    adj.add_nodes_from(sorted(d["id"] for _, _, d in graph.edges(data=True)))
    for node in graph.nodes:
        ids = sorted({d["id"] for _, _, d in graph.edges(node, data=True)})
        adj.add_edges_from((a, b) for i, a in enumerate(ids) for b in ids[i + 1:])
    return adj


def cell_areas(cells, n_cells, *, pixel_area=1.0):
    """Area of each cell, (E,) float, in world units (index 0 is cell 1)."""
    return np.bincount(cells.ravel(), minlength=n_cells + 1)[1:] * float(pixel_area)


def cell_moments(cells, n_cells):
    """Area moments of every cell in pixel units: (E, 3) float of the pixel
    count and the sums of row and col (index 0 is cell 1). One compiled
    pass over the image, O(H W), without image-sized temporaries."""
    return _cells.label_moments(np.ascontiguousarray(cells, np.intc), int(n_cells))
