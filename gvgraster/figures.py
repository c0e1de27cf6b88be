"""Figures after the paper's Figs. 2-6. The only module that imports matplotlib.

Every figure is drawn in world coordinates (x right, y up) on the
non-interactive Agg backend and saved as PNG; the same inputs give the same
bytes.
"""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

__all__ = ["cell_colours", "fig_gvg"]

_DPI = 110
_METADATA = {"Software": None}


def cell_colours(n_cells):
    """(n_cells + 1, 3) float RGB: index 0 (blocked) black, cells in light,
    distinct, repeatable colours."""
    base = plt.get_cmap("tab20")(np.arange(20))[:, :3]
    order = np.r_[np.arange(0, 20, 2), np.arange(1, 20, 2)]
    colours = base[order][np.arange(max(n_cells, 1)) % 20]
    colours = 0.45 * colours + 0.55  # lighten, so the GVG and robots stand out
    return np.vstack([[0.0, 0.0, 0.0], colours[:n_cells]])


def _extent(shape, resolution, origin):
    height, width = shape
    x0, y0 = origin
    return (x0, x0 + width * resolution, y0, y0 + height * resolution)


def _figure(shape):
    height, width = shape
    aspect = height / width
    w = 7.0
    fig, ax = plt.subplots(figsize=(w, max(2.0, min(w * aspect, 12.0)) + 0.6))
    return fig, ax


def draw_map(ax, cells, *, resolution, origin, free=None):
    """Cells in their colours, blocked pixels black (free pixels outside every
    cell light grey)."""
    rgb = cell_colours(int(cells.max()))[cells]
    if free is not None:
        rgb[free & (cells == 0)] = 0.85
    ax.imshow(rgb, extent=_extent(cells.shape, resolution, origin), interpolation="nearest",
              origin="upper")
    ax.set_xlabel("x")
    ax.set_ylabel("y")


def draw_gvg(ax, gvg, *, circles=True):
    """GVG edges in red, nodes as dots with their node circles."""
    lines = [d["points"] for d in gvg.edges()]
    ax.add_collection(LineCollection(lines, colors="red", linewidths=1.2, zorder=3))
    nodes = gvg.junctions()
    if nodes:
        xy = np.array([d["xy"] for _, d in nodes])
        ax.plot(xy[:, 0], xy[:, 1], "o", color="darkred", markersize=3, zorder=4)
        if circles:
            for _, d in nodes:
                ax.add_patch(Circle(d["xy"], d["radius"], fill=False, color="darkred",
                                    linewidth=0.6, linestyle="--", zorder=4))


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI, metadata=_METADATA)
    plt.close(fig)


def fig_gvg(path, gvg, cells, *, title=None):
    """The paper's Fig. 2: obstacles black, each cell its own colour, the GVG
    red, nodes with their node circles."""
    fig, ax = _figure(cells.shape)
    draw_map(ax, cells, resolution=gvg.resolution, origin=gvg.origin)
    draw_gvg(ax, gvg)
    x0, x1, y0, y1 = _extent(cells.shape, gvg.resolution, gvg.origin)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_title(title or f"GVG: {gvg.n_edges} edges, {gvg.n_edges} cells")
    _save(fig, path)
