"""The GVG as plain data: the contents of ``gvg.json``."""

import numpy as np

__all__ = ["gvg_to_dict", "point_list"]


def point_list(points):
    """World points (P, 2) as JSON's lists, to 9 decimals (the GVG's files'
    default; :class:`gvgraster.io.output.JSONPoints` writes the same text
    faster)."""
    return np.round(points, 9).tolist()


def gvg_to_dict(gvg, *, line=point_list):
    """The GVG as the plain data of ``gvg.json`` (world coordinates).

    ``{"map": {"width", "height", "resolution", "origin": [x0, y0], "yaw"},
    "nodes": [{"id", "x", "y", "radius", "kind", "closest": [[obstacle, x, y], ...]}],
    "edges": [{"id", "u", "v", "obstacles": [i, j], "length", "points": [[x, y], ...]}]}``;
    ``u`` and ``v`` are null for a loop without a node. An edge's
    ``points`` are ``line`` of them (P, 2) (:func:`point_list`).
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
                      "points": line(d["points"])})
    return {"map": {"width": width, "height": height, "resolution": gvg.resolution,
                    "origin": list(gvg.origin), "yaw": gvg.yaw},
            "nodes": nodes, "edges": edges}
