"""Independent references and test maps, written apart from the code under test.

* :func:`voronoi_gvg` - the GVG from scipy.spatial.Voronoi of obstacle
  boundary samples, keeping the ridges between distinct obstacles.
* :func:`retraction_labels` - the exact retraction of DESIGN.md: gradient
  ascent of the clearance, stepping away from the current nearest obstacle
  point (recomputed every step) until the point is equidistant to two
  obstacles (the GVG is met).
* :func:`random_hole_map` - rectangles with separated discs and convex
  polygons, in general position.
* :func:`geodesic_cost` - the coverage cost J from its definition: a
  pixel-by-pixel multi-source Dijkstra with heapq over the covered pixels.
* :func:`plain_geodesic_lloyd` - a geodesic Lloyd iteration on top of it:
  regions by geodesic distance, each robot jumps to the region's pixel
  nearest the region's mass centre, until nothing moves.
"""

import heapq

from pathlib import Path

import cv2
import numpy as np
from scipy import ndimage as ndi
from scipy.spatial import Voronoi, cKDTree

ROOT = Path(__file__).resolve().parents[1]
MAPS = ROOT / "maps"
PUBLIC = ROOT.parent / "shared" / "maps-public"


def read_free(name):
    """A bundled map as a bool free mask (255 = free), read with OpenCV."""
    img = cv2.imread(str(MAPS / f"{name}.png"), cv2.IMREAD_GRAYSCALE)
    return img > 127


def _obstacle_ids(free):
    """8-connected blocked components with the frame; 0 = the outer boundary."""
    blocked = np.pad(~free, 1, constant_values=True)
    lab, n = ndi.label(blocked, structure=np.ones((3, 3)))
    outer = lab[0, 0]
    ids = np.where(lab == outer, 0, lab)
    uniq = np.unique(ids[ids > 0])
    remap = np.zeros(lab.max() + 1, int)
    remap[uniq] = np.arange(1, uniq.size + 1)
    ids = np.where(ids > 0, remap[ids], np.where(blocked, 0, -1))
    return ids  # padded, -1 on free pixels


def voronoi_gvg(free, *, step=0.25):
    """Sample points (row, col) of the GVG of ``free`` from a polygon Voronoi.

    The sites are the centres of the blocked pixels that touch a free pixel
    (the frame included); a Voronoi ridge between two sites of distinct
    obstacles is part of the GVG. Ridges are sampled every ``step`` pixels
    and kept where they pass through free pixels.
    """
    ids = _obstacle_ids(free)
    blocked = ids >= 0
    touching = blocked & ndi.binary_dilation(~blocked, structure=np.ones((3, 3)))
    rows, cols = np.nonzero(touching)
    sites = np.c_[rows - 1.0, cols - 1.0]
    site_id = ids[rows, cols]
    vor = Voronoi(sites)
    pairs = vor.ridge_points
    verts = np.asarray(vor.ridge_vertices)
    keep = (site_id[pairs[:, 0]] != site_id[pairs[:, 1]]) & (verts.min(axis=1) >= 0)
    a = vor.vertices[verts[keep, 0]]
    b = vor.vertices[verts[keep, 1]]
    samples = []
    for p, q in zip(a, b):
        n = max(int(np.ceil(np.linalg.norm(q - p) / step)), 1)
        t = np.linspace(0.0, 1.0, n + 1)[:, None]
        samples.append(p + t * (q - p))
    pts = np.concatenate(samples)
    r = np.rint(pts[:, 0]).astype(int)
    c = np.rint(pts[:, 1]).astype(int)
    inside = (r >= 0) & (r < free.shape[0]) & (c >= 0) & (c < free.shape[1])
    pts, r, c = pts[inside], r[inside], c[inside]
    return pts[free[r, c]]


def symmetric_distances(a, b):
    """Distances from each point of a to b, and of b to a."""
    return cKDTree(b).query(a)[0], cKDTree(a).query(b)[0]


def retraction_labels(free, edge_labels, points, *, max_steps=4000):
    """Exact-retraction cell labels of ``points`` ((N, 2) row, col).

    Each point climbs the clearance directly away from its current nearest
    blocked pixel centre (recomputed every step) until it is equidistant,
    to 0.1 px, to its own obstacle A and another obstacle B: it has met the
    GVG, on an edge that separates A and B, and takes the id of the nearest
    edge pixel among the edges that separate that pair (an edge's pair: the
    two nearest obstacles of most of its pixels). Steps are a quarter of the
    gap between the two distances, so no point overshoots.

    A point on a node's cut segment (the segment from the node to A's
    closest point) retracts onto the node itself, which ends both edges that
    A separates there; where the third obstacle C is also within 0.5 px of
    equidistance when the GVG is met (a point within about a quarter pixel
    of a cut segment), the edge of A and C is accepted too.

    Returns
    -------
    labels, alternative : (N,) int
        The edge id, 0 for points that never arrive (a clearance maximum off
        the GVG); the other accepted id at a node, else 0.
    """
    ids = _obstacle_ids(free)
    rows, cols = np.nonzero(ids >= 0)
    owner = ids[rows, cols]
    sites = np.c_[rows - 1.0, cols - 1.0]
    trees = [cKDTree(sites[owner == o]) for o in range(owner.max() + 1)]
    tree_all = cKDTree(sites)

    def nearest(q, k):
        d = np.stack([t.query(q)[0] for t in trees], axis=1)  # (N, M)
        order = np.argsort(d, axis=1, kind="stable")[:, :k]
        return order, np.take_along_axis(d, order, axis=1)

    er, ec = np.nonzero(edge_labels)
    lab = edge_labels[er, ec]
    pair_of_pixel = np.sort(nearest(np.c_[er, ec].astype(float), 2)[0], axis=1)
    by_pair = {}
    for e in np.unique(lab):
        pairs, counts = np.unique(pair_of_pixel[lab == e], axis=0, return_counts=True)
        by_pair.setdefault(tuple(pairs[np.argmax(counts)]), []).append(e)
    edge_trees = {pair: (cKDTree(np.c_[er, ec][np.isin(lab, es)].astype(float)), lab[np.isin(lab, es)])
                  for pair, es in by_pair.items()}

    def label(q, a, b):
        pair = (min(a, b), max(a, b))
        if pair not in edge_trees:
            return 0
        tree, labels = edge_trees[pair]
        return labels[tree.query(q)[1]]

    q = np.asarray(points, float).copy()
    out = np.zeros(len(q), int)
    alternative = np.zeros(len(q), int)
    active = np.arange(len(q))
    k = min(3, len(trees))
    for _ in range(max_steps):
        order, d = nearest(q[active], k)
        gap = d[:, 1] - d[:, 0]
        met = gap <= 0.1
        for i in np.flatnonzero(met):
            out[active[i]] = label(q[active[i]], order[i, 0], order[i, 1])
            if k == 3 and d[i, 2] - d[i, 0] <= 0.5:
                alternative[active[i]] = label(q[active[i]], order[i, 0], order[i, 2])
        active, gap = active[~met], gap[~met]
        if active.size == 0:
            break
        _, kb = tree_all.query(q[active])
        away = q[active] - sites[kb]
        q[active] += (np.maximum(gap, 0.1) / 4)[:, None] * away / np.linalg.norm(away, axis=1, keepdims=True)
    return out, alternative


def random_hole_map(rng, *, shape=(160, 220), holes=4, gap=10, tries=400):
    """A free rectangle with ``holes`` separated holes (discs and convex
    polygons) at least ``gap`` pixels from each other and from the border."""
    rng = np.random.default_rng(rng)
    height, width = shape
    img = np.full(shape, 255, np.uint8)
    placed = []  # (row, col, radius)
    for _ in range(tries):
        if len(placed) == holes:
            break
        radius = rng.uniform(6, min(shape) / 6)
        r = rng.uniform(radius + gap, height - radius - gap)
        c = rng.uniform(radius + gap, width - radius - gap)
        if any(np.hypot(r - r2, c - c2) < radius + r2_ + gap for r2, c2, r2_ in placed):
            continue
        placed.append((r, c, radius))
        if rng.random() < 0.5:
            cv2.circle(img, (int(round(c)), int(round(r))), int(radius), 0, -1)
        else:
            k = int(rng.integers(3, 7))
            ang = np.sort(rng.uniform(0, 2 * np.pi, k))
            poly = np.c_[c + radius * np.cos(ang), r + radius * np.sin(ang)]
            cv2.fillPoly(img, [np.rint(poly).astype(np.int32)], 0)
    return img > 127, len(placed)


def steps_of(covered, r, c):
    """The grid steps from pixel (r, c) and their lengths in pixels: the
    8 neighbours that are covered, a diagonal only if both pixels beside it
    are covered too."""
    height, width = covered.shape
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if (dr or dc) and 0 <= r + dr < height and 0 <= c + dc < width and covered[r + dr, c + dc]:
                if dr and dc and not (covered[r + dr, c] and covered[r, c + dc]):
                    continue
                yield r + dr, c + dc, (2 ** 0.5 if dr and dc else 1.0)


def geodesic_distances(covered, sources, resolution=1.0):
    """(H, W) shortest-path length to the nearest source pixel (row, col), and
    (H, W) the index of that source (-1 unreached); inf off the covered
    pixels and where no source reaches."""
    dist = np.full(covered.shape, np.inf)
    owner = np.full(covered.shape, -1)
    heap = []
    for k, (r, c) in enumerate(sources):
        if dist[r, c] > 0:
            dist[r, c] = 0.0
            owner[r, c] = k
            heap.append((0.0, k, r, c))
    heapq.heapify(heap)
    while heap:
        d, k, r, c = heapq.heappop(heap)
        if d > dist[r, c]:
            continue
        for rr, cc, step in steps_of(covered, r, c):
            nd = d + step * resolution
            if nd < dist[rr, cc]:
                dist[rr, cc] = nd
                owner[rr, cc] = k
                heapq.heappush(heap, (nd, k, rr, cc))
    return dist, owner


def pixel_of(xy, shape, resolution=1.0, origin=(0.0, 0.0)):
    """(row, col) of the pixel whose square contains the world point (x, y)
    (DESIGN.md's frame, y up)."""
    # DESIGN.md: the centre of (row, col) is x0 + (col + 0.5) r, y0 + (H - row - 0.5) r, and a
    # point belongs to the pixel whose centre is nearest on each axis, halves rounding up
    col = int(np.floor((xy[0] - origin[0]) / resolution - 0.5 + 0.5))
    row = int(np.floor(shape[0] - 0.5 - (xy[1] - origin[1]) / resolution + 0.5))
    return row, col


def geodesic_cost(covered, phi, positions, resolution=1.0, origin=(0.0, 0.0)):
    """J = r^2 sum phi d^2 over the reached covered pixels, and the number of
    covered pixels no robot reaches. ``phi`` is (H, W)."""
    sources = [pixel_of(p, covered.shape, resolution, origin) for p in positions]
    dist, _ = geodesic_distances(covered, sources, resolution)
    reached = covered & np.isfinite(dist)
    return resolution ** 2 * float((phi[reached] * dist[reached] ** 2).sum()), int((covered & ~reached).sum())


def plain_geodesic_lloyd(covered, phi, positions, *, steps=200):
    """Geodesic Lloyd on a unit-pixel map: returns the final (row, col) of
    every robot. No descent test: each robot jumps to its region's pixel
    nearest the region's mass centre (ties: the first in row-major order)."""
    sources = [pixel_of(p, covered.shape) for p in positions]
    rows, cols = np.mgrid[0:covered.shape[0], 0:covered.shape[1]]
    for _ in range(steps):
        _, owner = geodesic_distances(covered, sources)
        new = []
        for k, src in enumerate(sources):
            mine = covered & (owner == k)
            m = phi[mine].sum()
            if m <= 0:
                new.append(src)
                continue
            cr, cc = (phi[mine] * rows[mine]).sum() / m, (phi[mine] * cols[mine]).sum() / m
            d2 = np.where(mine, (rows - cr) ** 2 + (cols - cc) ** 2, np.inf)
            new.append(tuple(int(v) for v in np.unravel_index(np.argmin(d2), d2.shape)))
        if new == sources:
            break
        sources = new
    return sources


def public_maps():
    """Every public map: the ROS YAMLs, the MovingAI maps and the images no YAML names."""
    if not PUBLIC.is_dir():
        return []
    yamls = sorted(PUBLIC.rglob("*.yaml"))
    named = set()
    for y in yamls:
        for line in y.read_text().splitlines():
            if line.strip().startswith("image:"):
                named.add((y.parent / line.split(":", 1)[1].strip()).resolve())
    images = [p for p in sorted(PUBLIC.rglob("*")) if p.suffix in (".png", ".pgm") and p.resolve() not in named]
    return yamls + sorted(PUBLIC.rglob("*.map")) + images


def read_trajectory(path):
    """trajectory.csv as arrays, in the file's order: step (R,), t (R,),
    phase (R,) str, robot (R,), xy (R, 2), cell (R,)."""
    import csv

    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    step = np.array([int(r["step"]) for r in rows])
    t = np.array([float(r["t"]) for r in rows])
    phase = np.array([r["phase"] for r in rows])
    robot = np.array([int(r["robot"]) for r in rows])
    xy = np.array([[float(r["x"]), float(r["y"])] for r in rows])
    cell = np.array([int(r["cell"]) for r in rows])
    return step, t, phase, robot, xy, cell


def first_and_last(path):
    """(K, 2) every robot's first and (K, 2) last position in trajectory.csv
    (a robot stands still after its last row), and the cell of the last."""
    step, t, _, robot, xy, cell = read_trajectory(path)
    order = np.lexsort((t, robot))
    robot, xy, cell = robot[order], xy[order], cell[order]
    first = np.r_[0, np.flatnonzero(np.diff(robot)) + 1]
    last = np.r_[first[1:] - 1, len(robot) - 1]
    return xy[first], xy[last], cell[last]


def ray_parents_by_arrays(idx, feat, sq, near, width):
    """The retraction rays' parents of gvgraster.gvg.cells, stated in whole
    arrays, round by round of f = 1, 1/2, ... (the reference for the
    compiled kernel, which takes each pixel on its own); pixels without a
    parent stay themselves (the steepest ascent comes after)."""
    parent = idx.copy()
    rows, cols = np.divmod(idx, width)
    fr, fc = np.divmod(feat, width)
    todo = np.arange(idx.size, dtype=idx.dtype)
    vr, vc = rows - fr, cols - fc
    sq_q = sq[idx]
    d = np.sqrt(sq_q)
    f = 1.0
    while todo.size:
        todo = todo[f * d[todo] >= 1.5]
        if not todo.size:
            break
        t_r, t_c = vr[todo], vc[todo]
        if f != 1.0:
            t_r = np.rint(t_r * f).astype(np.int32)
            t_c = np.rint(t_c * f).astype(np.int32)
        p = idx[todo] + t_r * width + t_c
        sq_p = sq[p]
        ok = (near[p] == near[idx[todo]]) & (sq_p > sq_q[todo])
        ok &= (vr[todo] + t_r) ** 2 + (vc[todo] + t_c) ** 2 <= (np.sqrt(sq_p) + 1.0) ** 2
        parent[todo[ok]] = p[ok]
        todo = todo[~ok]
        f /= 2
    rest = np.flatnonzero(parent == idx)
    if rest.size:
        ar, ac = np.abs(vr[rest]), np.abs(vc[rest])
        tan = np.tan(np.pi / 8)
        step = (np.sign(vr[rest]) * (ar > tan * ac)) * width + np.sign(vc[rest]) * (ac > tan * ar)
        q = idx[rest]
        p = q + step.astype(np.int32)
        ok = (near[p] >= 0) & (sq[p] > sq[q])
        parent[rest[ok]] = p[ok]
    return parent
