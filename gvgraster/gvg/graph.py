"""Building the GVG's graph from its curves.

:func:`build_graph` traces the thinned curves (:mod:`gvgraster.gvg.skeleton`),
edits the traced graph (:mod:`gvgraster.gvg.prune`) and assembles the
:class:`networkx.MultiGraph` whose schema :func:`gvgraster.gvg.extract.extract_gvg`
documents: nodes renumbered in raster order, edges routed across the
junction clusters to their node pixels (:mod:`gvgraster.gvg.paths`), in world
coordinates, with the pair of obstacles each edge separates.

Shapes: (H, W) the image padded by a one-pixel frame; V nodes; E edges;
P pixels of one edge.
"""

from dataclasses import dataclass

import networkx as nx
import numpy as np

from gvgraster.frame import Frame
from gvgraster.gvg.paths import bridge
from gvgraster.gvg.prune import drop_narrow, largest_component, pixel_length, prune_and_merge, split_fours
from gvgraster.gvg.skeleton import trace

__all__ = ["PaddedFrame", "build_graph"]


@dataclass(frozen=True)
class PaddedFrame:
    """The map's frame, addressed by the pixels of the padded image."""

    frame: Frame

    @property
    def resolution(self):
        return self.frame.resolution

    def world(self, pixels_p):
        """World (x, y) of padded (row, col) pixel centres (N, 2), shape (N, 2)."""
        return self.frame.centres(pixels_p[:, 0] - 1, pixels_p[:, 1] - 1)


def build_graph(skeleton, near_p, sqdist, feature_flat, frame, edge_labels, min_leaf=None,
                components=None, connected=True):
    """Turn 1-px curves into the GVG's MultiGraph.

    Parameters
    ----------
    skeleton : (H, W) bool
        The curves, False on the image border.
    near_p : (H, W) int32
        Nearest obstacle of every free pixel, -1 on blocked pixels.
    sqdist : (H, W) int32
        Squared distance to the nearest blocked pixel, in pixels.
    feature_flat : (H, W) int32
        Flat index of the nearest blocked pixel.
    frame : PaddedFrame
    edge_labels : (H, W) int32
        Written: each edge's id on its path pixels.
    min_leaf : (float, float), optional
        The real-map criteria (``criterion="auto"``): the shortest leaf
        edge kept and the robot's radius, in pixels. None: thinning spurs
        and tiny loops are pruned only.
    components : (H, W) int32, optional
        Labels of several free components: with ``connected``, the largest
        connected piece is kept in each.
    connected : bool, optional
        Keep only the largest connected piece (per component).

    Returns
    -------
    networkx.MultiGraph
        See :func:`gvgraster.gvg.extract.extract_gvg`, with ``graph.graph["removed"]``;
        an empty graph without it if ``skeleton`` is all False.
    """
    width = skeleton.shape[1]
    pix = np.flatnonzero(skeleton.ravel())
    if pix.size == 0:
        return nx.MultiGraph()
    edges, nodes = trace(pix, width)

    narrow = []
    if min_leaf is not None and min_leaf[1] > 0:
        edges, narrow = drop_narrow(edges, nodes, sqdist, min_leaf[1])
    edges, pruned, trimmed = prune_and_merge(edges, nodes, None if min_leaf is None else sqdist,
                                             *(min_leaf or (0.0, 0.0)))
    kept = len(edges)
    if connected:
        edges = largest_component(edges, nodes, components)
    fragments = kept - len(edges)
    edges = split_fours(edges, nodes, _edge_pairs([e.path for e in edges], near_p), near_p, feature_flat)
    graph = _assemble(edges, nodes, near_p, sqdist, feature_flat, frame, edge_labels)
    spurs = [(line[0], pixel_length(line, width)) for line in pruned]
    graph.graph["removed"] = {"narrow": _places(narrow, frame, width), "spurs": _places(spurs, frame, width),
                              "trimmed_tips": trimmed, "fragments": fragments}
    return graph


def _places(places, frame, width):
    """(flat pixel, length in pixels) pairs as world ``{"x", "y", "length"}`` dicts."""
    xy = frame.world(np.stack(np.divmod(np.array([p for p, _ in places], int), width), axis=-1))
    return [{"x": round(float(x), 6), "y": round(float(y), 6), "length": round(n * frame.resolution, 6)}
            for (x, y), (_, n) in zip(xy.reshape(-1, 2), places)]


def _assemble(edges, nodes, near_p, sqdist, feature_flat, frame, edge_labels):
    """The MultiGraph of the edited nodes and edges, in world coordinates:
    nodes renumbered in raster order of their pixel (anchors last), edges by
    their first pixel; each edge's id written into ``edge_labels``."""
    width_p = edge_labels.shape[1]
    old = sorted(nodes, key=lambda k: (nodes[k][0] == "anchor", nodes[k][1]))
    new_id = {k: i for i, k in enumerate(old)}
    node_px = np.array([nodes[k][1] for k in old], np.int64)
    graph = _node_graph([nodes[k][0] for k in old], node_px, near_p, sqdist, feature_flat, frame)

    edges.sort(key=lambda e: int(e.path.min()))
    pairs = _edge_pairs([e.path for e in edges], near_p)
    labels_flat = edge_labels.ravel()
    free_flat = near_p.ravel() >= 0
    # Each edge's pixel route from node to node: the head bridge across u's
    # junction cluster, the path, the tail bridge; one frame conversion for all.
    routes, ends = [], []
    for edge in edges:
        u, v, path, loop = new_id[edge.u], new_id[edge.v], edge.path, edge.loop
        if u > v:
            u, v, path = v, u, path[::-1]
        ends.append((u, v, path, loop))
        rc = np.stack(np.divmod(path, width_p), axis=1)
        if loop and graph.nodes[u]["kind"] == "anchor":
            routes.append(np.r_[rc, rc[:1]])
        else:  # through free pixels across the junction clusters
            routes.append(np.r_[bridge(free_flat, width_p, node_px[u], path[0]), rc,
                                bridge(free_flat, width_p, path[-1], node_px[v])])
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


def _node_graph(kinds, node_px, near_p, sqdist, feature_flat, frame):
    """A MultiGraph of nodes 0..V-1 (kinds and flat padded pixels given) with
    their attributes and no edge."""
    width_p = near_p.shape[1]
    node_rc = np.stack(np.divmod(node_px, width_p), axis=1)
    node_xy = frame.world(node_rc.astype(float))
    closest = _closest_points(node_px, near_p, feature_flat, frame)
    graph = nx.MultiGraph()
    for i, kind in enumerate(kinds):
        graph.add_node(i, kind=kind, pixel=(int(node_rc[i, 0] - 1), int(node_rc[i, 1] - 1)),
                       xy=(float(node_xy[i, 0]), float(node_xy[i, 1])),
                       radius=float(np.sqrt(sqdist.flat[node_px[i]]) * frame.resolution),
                       closest=closest[i] if kind != "anchor" else [])
    return graph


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
