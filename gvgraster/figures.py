"""Figures after the paper's Figs. 2-6. The only module that imports matplotlib.

Every figure is a function of a run's result that returns a
:class:`matplotlib.figure.Figure` (a notebook shows it inline); :func:`save`
writes one as PNG, and the same inputs give the same bytes. Figures are made
with their own Agg canvas, never through pyplot, so that drawing them leaves
the process's backend and its open figures as they were.
:func:`animate_coverage` writes the run as a GIF (or an MP4). The robots'
motion is drawn as written (a :class:`gvgraster.coverage.motion.Motion`):
their rows joined by straight moves, at their times.

Shapes: T + 1 steps, K robots, F frames.
"""

from __future__ import annotations

from io import BytesIO
from typing import TYPE_CHECKING

import numpy as np
from matplotlib import colormaps, rc_context
from matplotlib.animation import FFMpegWriter, PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from matplotlib.transforms import Affine2D
from PIL import Image

from gvgraster._raster import bounding_box

if TYPE_CHECKING:
    from gvgraster.compare import Comparison
    from gvgraster.pipeline import CoverRun, MapGVG

__all__ = ["cell_colours", "fig_gvg", "fig_balance", "fig_allocation", "fig_coverage", "fig_cost", "fig_compare",
           "fig_sweep", "save", "animate_coverage", "ANIMATION_LAYOUT"]

_DPI = 110
_METADATA = {"Software": None}


def cell_colours(n_cells):
    """(n_cells + 1, 3) float RGB: index 0 (blocked) black, cells in light,
    distinct, repeatable colours."""
    base = colormaps["tab20"](np.arange(20))[:, :3]
    order = np.r_[np.arange(0, 20, 2), np.arange(1, 20, 2)]
    colours = base[order][np.arange(max(n_cells, 1)) % 20]
    colours = 0.45 * colours + 0.55  # lighten, so the GVG and robots stand out
    return np.vstack([[0.0, 0.0, 0.0], colours[:n_cells]])


def _view(cells, frame, margin=0.05):
    """The part of the map worth drawing: the cells' bounding box with a
    margin (a SLAM map's unknown border can be most of the image). Returns
    the (rows, cols) slices and the :class:`~gvgraster.frame.Frame` of that part."""
    box = bounding_box(cells, pad=2, relative=margin)
    if box is None:
        return (slice(None), slice(None)), frame
    return box, frame.crop(*box)


def _subplots(figsize, nrows=1, ncols=1, **kwargs):
    """A figure of its own on an Agg canvas, and its axes."""
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def _figure(shape):
    height, width = shape
    aspect = height / width
    w = 7.0
    return _subplots((w, max(2.0, min(w * aspect, 12.0)) + 0.6))


def draw_map(ax, cells, *, frame, free=None):
    """Cells in their colours, blocked pixels black (free pixels outside every
    cell light grey)."""
    rgb = cell_colours(int(cells.max()))[cells]
    if free is not None:
        rgb[free & (cells == 0)] = 0.85
    # a map with a yaw is drawn turned about its origin, in the world frame
    turn = Affine2D().rotate_around(*frame.origin, frame.yaw) + ax.transData
    ax.imshow(rgb, extent=frame.extent, interpolation="nearest", origin="upper",
              **({"transform": turn} if frame.yaw else {}))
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
        if circles and len(nodes) <= 60:  # beyond, the circles hide the map
            for _, d in nodes:
                ax.add_patch(Circle(d["xy"], d["radius"], fill=False, color="darkred",
                                    linewidth=0.6, linestyle="--", zorder=4))


def save(fig: Figure, path) -> None:
    """Write ``fig`` as a PNG at ``path``, laid out tightly (the same figure
    gives the same bytes)."""
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI, metadata=_METADATA)


def fig_gvg(result: MapGVG | CoverRun) -> Figure:
    """The paper's Fig. 2: obstacles black, each cell its own colour (free
    pixels in no cell light grey), the GVG red, nodes with their node
    circles. For a :class:`gvgraster.pipeline.CoverRun`, the cells its
    robots cover (merged); for a :class:`gvgraster.pipeline.MapGVG`, one
    cell a GVG edge."""
    gvg, cells = result.gvg, result.cells
    title = None
    if hasattr(result, "group"):  # a cover run
        n_cells = int(result.group.max())
        title = f"GVG: {gvg.n_edges} edges, {n_cells} cells" + (" (merged)" if n_cells < gvg.n_edges else "")
    box, frame = _view(cells, gvg.frame)
    cells = cells[box]
    fig, ax = _figure(cells.shape)
    draw_map(ax, cells, frame=frame, free=gvg.free[box])
    draw_gvg(ax, gvg)
    x0, x1, y0, y1 = frame.bounds
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_title(title or f"GVG: {gvg.n_edges} edges, {gvg.n_edges} cells")
    return fig


def fig_balance(run: CoverRun) -> Figure:
    """After the paper's Fig. 3: robots K_i of every cell per round of
    Algorithm 2 (and the ideal method's relays), ideal K*_i dotted."""
    history, ideal = np.asarray(run.allocation.history), run.allocation.ideal
    fig, ax = _subplots((7.0, 4.2))
    colours = cell_colours(history.shape[1])[1:] * 0.8  # darker than the map's
    rounds = np.arange(history.shape[0])
    for k in range(history.shape[1]):
        ax.step(rounds, history[:, k], where="post", color=colours[k], label=f"cell {k + 1}")
        ax.axhline(ideal[k], color=colours[k], linestyle=":", linewidth=0.8)
    ax.set_xlabel("round")
    ax.set_ylabel("robots $K_i$ (dotted: ideal $K_i^*$)")
    if history.shape[1] <= 20:
        ax.legend(fontsize=7, ncol=2, loc="upper right")
    ax.set_title("Load balancing: robots per cell")
    return fig


def fig_allocation(run: CoverRun) -> Figure:
    """After the paper's Fig. 4: actual and ideal numbers of robots per cell."""
    ideal, final = np.asarray(run.allocation.ideal), np.asarray(run.allocation.final)
    cells = np.arange(1, ideal.size + 1)
    fig, ax = _subplots((7.0, 4.0))
    ax.bar(cells - 0.2, final, width=0.4, label="actual $K_i$", color="tab:blue")
    ax.bar(cells + 0.2, ideal, width=0.4, label="ideal $K_i^*$", color="tab:orange")
    ax.set_xlabel("cell")
    ax.set_ylabel("robots")
    if ideal.size <= 40:
        ax.set_xticks(cells)
    ax.legend()
    ax.set_title("Actual and ideal robots per cell")
    return fig


def _robots(ax, xy, **style):
    if len(xy):
        ax.plot(xy[:, 0], xy[:, 1], linestyle="none", **style)


def _paths(motion):
    """Every robot's rows as one polyline, for a LineCollection."""
    return [motion.rows_of(k)[1] for k in range(motion.robots)]


def fig_coverage(run: CoverRun) -> Figure:
    """After the paper's Fig. 5: (a) the initial robots as green triangles,
    (b) after load balancing (with motion "plan": in the plan, not driven),
    (c) the paths the robots drive (as written), (d) the final configuration
    over contours of the density."""
    gvg, motion = run.gvg, run.motion
    initial, balanced, final = motion.first, run.balance_positions[-1], run.final
    planned = run.settings["motion"] == "plan"
    box, frame = _view(run.cells, gvg.frame)
    cells, phi = run.cells[box], run.phi[box]
    height, width = cells.shape
    aspect = height / width
    fig, axes = _subplots((10.0, max(3.0, 10.0 * aspect) + 0.8), 2, 2)
    extent = frame.bounds
    panels = [("(a) initial configuration", initial),
              ("(b) after load balancing" + (" (planned)" if planned else ""), balanced),
              ("(c) the paths driven", None), ("(d) final configuration and density", final)]
    for ax, (title, xy) in zip(axes.ravel(), panels):
        draw_map(ax, cells, frame=frame)
        draw_gvg(ax, gvg, circles=False)
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
        ax.set_title(title, fontsize=10)
        if xy is not None:
            _robots(ax, xy, marker="^", color="green", markersize=6, markeredgecolor="black")
    ax = axes[1, 0]
    ax.add_collection(LineCollection(_paths(motion), colors="blue", linewidths=0.8, zorder=5))
    _robots(ax, motion.last, marker="o", color="blue", markersize=3)
    ax = axes[1, 1]
    xs, ys = frame.to_world(*np.meshgrid(np.arange(height), np.arange(width), indexing="ij"))
    masked = np.ma.masked_where(cells == 0, phi)
    ax.contour(xs, ys, masked, levels=8, cmap="viridis", linewidths=0.8, zorder=4)
    return fig


def fig_cost(run: CoverRun, *, scale: float = 1.0) -> Figure:
    """After the paper's Fig. 6: the cost H over the coverage steps (the
    paper plots 1e-3 H; ``scale`` says what is plotted)."""
    cost = np.asarray(run.coverage.cost)
    fig, ax = _subplots((7.0, 4.0))
    ax.plot(np.arange(cost.size), cost * scale, color="tab:red")
    ax.set_xlabel("coverage step")
    ax.set_ylabel("H" if scale == 1.0 else f"{scale:g} H")
    ax.set_title("Coverage cost H")
    ax.grid(alpha=0.3)
    return fig


def fig_compare(result: Comparison) -> Figure:
    """The final configuration of every method of a
    :class:`gvgraster.compare.Comparison` on the cells (the start as grey
    crosses), J per method as bars (dashed: J at the start), and the distance
    the robots drive per method as bars, each with its makespan."""
    gvg, cells, start = result.scene.map_gvg.gvg, result.scene.map_gvg.cells, result.scene.xy0
    start_cost = result.methods[0].J_start
    methods = [(m.name, m.final_positions, m.J_final, m.distance_total, m.makespan) for m in result.methods]
    box, frame = _view(cells, gvg.frame)
    cells = cells[box]
    n = len(methods) + 2
    ncol = min(3, n)
    nrow = -(-n // ncol)
    aspect = cells.shape[0] / cells.shape[1]
    panel = 4.0
    fig, axes = _subplots((panel * ncol, max(2.5, panel * aspect) * nrow + 0.6), nrow, ncol, squeeze=False)
    extent = frame.bounds
    best = min(m[2] for m in methods)
    for ax, (name, xy, j, distance, makespan) in zip(axes.ravel(), methods):
        draw_map(ax, cells, frame=frame)
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
        _robots(ax, np.asarray(start), marker="x", color="0.4", markersize=4)
        _robots(ax, np.asarray(xy), marker="o", color="blue", markersize=4, markeredgecolor="black")
        ax.set_title(f"{name}: J = {j:.4g} ({j / best:.2f}x best)\ndriven {distance:.4g}, makespan {makespan:.4g}",
                     fontsize=9)
        ax.set_xlabel("")
        ax.set_ylabel("")
    names = [m[0] for m in methods]
    bars = [(2, "J (final; dashed: start)", "geodesic coverage cost J", "tab:blue"),
            (3, "total distance driven (labels: makespan)", "what the robots drive", "tab:orange")]
    for ax, (column, xlabel, title, colour) in zip(axes.ravel()[len(methods):], bars):
        values = [m[column] for m in methods]
        ax.barh(np.arange(len(names)), values, color=colour)
        ax.set_yticks(np.arange(len(names)), names, fontsize=8)
        if column == 2:
            ax.axvline(start_cost, color="0.4", linestyle="--", linewidth=1.0)
        else:
            for i, m in enumerate(methods):
                ax.text(m[3], i, f" {m[4]:.4g}", va="center", fontsize=7)
        ax.invert_yaxis()
        ax.set_xlabel(xlabel)
        ax.set_title(title, fontsize=9)
    for ax in axes.ravel()[len(methods) + 2:]:
        ax.set_axis_off()
    return fig


def fig_sweep(ratios: dict[str, list[float]]) -> Figure:
    """J_final over the best J of its map and robot count, as a box per
    method and law (``ratios``: name -> values, as
    :func:`gvgraster.results.sweep_ratios` makes them), over maps and seeds."""
    names = list(ratios)
    fig, ax = _subplots((max(5.0, 1.1 * len(names) + 2.0), 4.5))
    ax.boxplot([ratios[n] for n in names], showfliers=True)
    ax.set_xticks(np.arange(1, len(names) + 1), names, rotation=25, ha="right", fontsize=8)
    ax.axhline(1.0, color="0.4", linestyle="--", linewidth=0.8)
    ax.set_ylabel("J_final / best J_final of the same map and robots")
    ax.set_title("Sweep: coverage cost J by method and law")
    return fig


# --------------------------------------------------------------------------
# The animation

#: The animation's frame: ``width`` x (``band`` + map height) pixels, the
#: title in the top ``band`` rows; below it the axes fill the frame exactly,
#: without margins, and show the drawn view (:func:`_view`) of the cells, so
#: that world x0..x1 spans columns 0..W and y1..y0 rows band..band + map
#: height. The longer side of the map part is ``long_side`` pixels (both
#: sides even, as video codecs want). Robots are ``robot`` markers without
#: edge or antialiasing, trails ``trail`` lines; neither colour appears
#: anywhere else in a frame.
ANIMATION_LAYOUT: dict = {"long_side": 640, "band": 24, "dpi": 64, "robot": (255, 0, 255), "trail": (90, 0, 140)}


def _frame_times(times, most):
    """At most ``most`` frame times for rows at ``times``: every distinct
    time if there are no more, else evenly spread from the first to the
    last."""
    times = np.unique(times)
    if times.size <= most:
        return times
    return np.linspace(times[0], times[-1], max(most, 2))


def _frame_size(shape):
    """(width, map height) in pixels of a view of ``shape`` (rows, cols), both even."""
    long, (height, width) = ANIMATION_LAYOUT["long_side"], shape

    def even(n):
        return max(2, 2 * int(round(n / 2)))
    return (long, even(long * height / width)) if width >= height else (even(long * width / height), long)


def _background(cells, frame, gvg, free):
    """The figure of the animation and its axes, the map and the GVG drawn
    once and kept as one image of the axes' pixel size, which every frame
    shows as it is (no resampling)."""
    x0, x1, y0, y1 = frame.bounds  # the view in the world (a map with a yaw is drawn turned)
    width, height = _frame_size(cells.shape if frame.yaw == 0 else (y1 - y0, x1 - x0))
    band, dpi = ANIMATION_LAYOUT["band"], ANIMATION_LAYOUT["dpi"]
    fig = Figure(figsize=(width / dpi, (height + band) / dpi), dpi=dpi)  # dpi a power of two: exact sizes
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 1.0, height / (height + band)))

    def limits():
        ax.set_axis_off()
        ax.set_aspect("auto")
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
    draw_map(ax, cells, frame=frame, free=free)
    draw_gvg(ax, gvg, circles=False)
    limits()
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[band:].copy()
    ax.clear()
    limits()
    fig.figimage(image, xo=0, yo=0, origin="upper", zorder=-1)
    return fig, ax


class _GifWriter(PillowWriter):
    """matplotlib's PillowWriter with one palette for every frame, made from
    the first frame with the robots' and trails' colours kept exact: one byte
    a pixel in memory, the colours a test can find, and a GIF whose frames
    hold only what changed."""

    def setup(self, fig, outfile, dpi=None):
        super().setup(fig, outfile, dpi=dpi)
        self._palette = None

    def grab_frame(self, **savefig_kwargs):
        buf = BytesIO()
        self.fig.savefig(buf, **{**savefig_kwargs, "format": "rgba", "dpi": self.dpi})
        image = Image.frombuffer("RGBA", self.frame_size, buf.getbuffer(), "raw", "RGBA", 0, 1).convert("RGB")
        if self._palette is None:
            self._palette = _palette(image, [ANIMATION_LAYOUT["robot"], ANIMATION_LAYOUT["trail"]])
        self._frames.append(image.quantize(palette=self._palette, dither=Image.Dither.NONE))


def _palette(image, exact, *, colours=240):
    """A palette image: ``colours`` of ``image``'s (median cut) and the
    ``exact`` colours, those close to an exact colour left out."""
    quantized = image.quantize(colors=colours, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    used = [i for _, i in quantized.getcolors()]
    rgb = np.array(quantized.getpalette()[:3 * (max(used) + 1)]).reshape(-1, 3)[used]
    far = np.all(np.abs(rgb[:, None, :] - np.array(exact)[None]).sum(axis=2) > 60, axis=1)
    table = np.vstack([np.array(exact), rgb[far]]).astype(np.uint8)
    palette = Image.new("P", (1, 1))
    palette.putpalette(np.vstack([table, np.repeat(table[:1], 256 - len(table), axis=0)]).ravel().tolist())
    return palette


def _movie_writer(path, fps):
    """The writer for ``path``'s suffix and the rcParams it runs under:
    .gif by PillowWriter, .mp4 by ffmpeg as the imageio-ffmpeg package
    ships it."""
    if str(path).endswith(".mp4"):
        import imageio_ffmpeg

        return (FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"]),
                {"animation.ffmpeg_path": imageio_ffmpeg.get_ffmpeg_exe()})
    return _GifWriter(fps=fps), {}


def _title(motion, t):
    """The title at time ``t``: the phase of the latest row at or before it, and the time."""
    at = max(int(np.searchsorted(motion.t, t, side="right")) - 1, 0)
    return f"{motion.phases[motion.phase[at]]}: t = {t:.6g} of {motion.makespan:.6g}"


def _trail(motion, robot, start, end):
    """(P, 2) the robot's path between two times, as written: its rows
    between them and its positions at both."""
    t, xy = motion.rows_of(robot)
    inside = (t > start) & (t < end)
    ends = np.column_stack([np.interp([start, end], t, xy[:, 0]), np.interp([start, end], t, xy[:, 1])])
    return np.concatenate([ends[:1], xy[inside], ends[1:]])


def animate_coverage(path, run: CoverRun, *, fps: int = 10, max_seconds: float = 15.0, trail: int = 8) -> int:
    """The run as a movie: the map, its cells and the GVG, the robots as
    markers with short trails of the paths they drive, the phase and the
    time in the title.

    Parameters
    ----------
    path : str or os.PathLike
        The file; ``.mp4`` is written by ffmpeg (the imageio-ffmpeg
        package), any other name as a GIF by matplotlib's PillowWriter.
    run : gvgraster.pipeline.CoverRun
        Its cells, its GVG and what its robots drive.
    fps : int
        Frames a second.
    max_seconds : float
        The longest the movie runs: at most ``fps * max_seconds`` frames, at
        the rows' times if there are no more, else at times evenly spread
        from the start to the last arrival.
    trail : int
        The trails reach back this many frames.

    Returns
    -------
    int
        The number of frames written.

    Notes
    -----
    The frame's layout is :data:`ANIMATION_LAYOUT`. The map is drawn once;
    each frame redraws only the markers, trails and title.
    """
    gvg, motion = run.gvg, run.motion
    box, frame = _view(run.cells, gvg.frame)
    fig, ax = _background(run.cells[box], frame, gvg, gvg.free[box])
    trails = LineCollection([], colors=[np.divide(ANIMATION_LAYOUT["trail"], 255)], linewidths=1.2,
                            antialiaseds=False, zorder=5)
    ax.add_collection(trails)
    robots, = ax.plot([], [], linestyle="none", marker="o", markersize=7.5, markeredgewidth=0,
                      color=np.divide(ANIMATION_LAYOUT["robot"], 255), antialiased=False, zorder=6)
    band, height = ANIMATION_LAYOUT["band"], fig.bbox.height
    title = fig.text(0.5, 1.0 - 0.5 * band / height, "", ha="center", va="center", fontsize=11)
    times = _frame_times(motion.t, int(fps * max_seconds))
    positions = motion.at(times)
    writer, rc = _movie_writer(path, fps)
    with rc_context(rc), writer.saving(fig, str(path), dpi=ANIMATION_LAYOUT["dpi"]):
        for i, t in enumerate(times):
            since = times[max(0, i - trail)]
            trails.set_segments([_trail(motion, k, since, t) for k in range(motion.robots)] if i else [])
            robots.set_data(positions[i, :, 0], positions[i, :, 1])
            title.set_text(_title(motion, t))
            writer.grab_frame()
    return len(times)
