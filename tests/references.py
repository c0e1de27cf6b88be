"""Independent references and test maps, written apart from the code under test.

* :func:`voronoi_gvg` - the GVG from scipy.spatial.Voronoi of obstacle
  boundary samples, keeping the ridges between distinct obstacles.
* :func:`retraction_labels` - the exact retraction of DESIGN.md: gradient
  ascent of the clearance, stepping away from the current nearest obstacle
  point (recomputed every step) until the GVG is met.
* :func:`random_hole_map` - rectangles with separated discs and convex
  polygons, in general position.
"""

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


def retraction_labels(free, edge_labels, points, *, h=0.5, max_steps=4000):
    """Exact-retraction cell labels of ``points`` ((N, 2) row, col).

    Each point climbs the clearance in steps of ``h`` pixels, directly away
    from its current nearest blocked pixel centre, until it is within one
    pixel of a GVG edge pixel; it takes that pixel's edge id. Points that
    never arrive (a clearance maximum off the GVG) get 0.
    """
    blocked = np.argwhere(np.pad(~free, 1, constant_values=True)) - 1.0
    tree_b = cKDTree(blocked)
    er, ec = np.nonzero(edge_labels)
    tree_e = cKDTree(np.c_[er, ec].astype(float))
    lab = edge_labels[er, ec]
    q = np.asarray(points, float).copy()
    out = np.zeros(len(q), int)
    active = np.arange(len(q))
    for _ in range(max_steps):
        d, k = tree_e.query(q[active])
        hit = d <= 1.0
        out[active[hit]] = lab[k[hit]]
        active = active[~hit]
        if active.size == 0:
            break
        _, kb = tree_b.query(q[active])
        away = q[active] - blocked[kb]
        q[active] += h * away / np.linalg.norm(away, axis=1, keepdims=True)
    return out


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
