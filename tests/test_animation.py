"""`gvgraster cover --animate`: coverage.gif shows the motion as written, its
first frame the start and its last the final positions; at most 15 s at 10
fps; mp4 only with imageio-ffmpeg.

The frame's layout is figures.ANIMATION_LAYOUT: a title band on top, below
it the axes filling the frame, showing the cells' bounding box with a 5 %
margin (at least 2 pixels), clipped to the image. The tests map world
positions to GIF pixels from that geometry alone.
"""

import importlib.util
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image
from scipy import ndimage as ndi
from scipy.optimize import linear_sum_assignment

import gvgraster
from gvgraster.cli import main
from gvgraster.figures import ANIMATION_LAYOUT, _frame_times
from references import MAPS, PUBLIC, first_and_last, read_trajectory

PAPER = ["cover", MAPS / "paper_four_holes.png", "--config", MAPS / "paper_four_holes.toml"]
MAX_BYTES = 10_000_000
#: The largest frame: a square map, the title band above it.
LARGEST_FRAME = ANIMATION_LAYOUT["long_side"] * (ANIMATION_LAYOUT["long_side"] + ANIMATION_LAYOUT["band"])


def _cover(out, argv):
    assert main([str(a) for a in argv] + ["--out", str(out), "--quiet", "--no-figures"]) == 0
    return out


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    return _cover(tmp_path_factory.mktemp("paper") / "out", PAPER + ["--animate"])


def view_extent(cells):
    """World x0, x1, y0, y1 of the drawn view: the cells' bounding box with a
    margin of 5 % of its longer side (at least 2 pixels), clipped to the
    image; resolution 1, origin 0 0."""
    rows, cols = np.flatnonzero(cells.any(axis=1)), np.flatnonzero(cells.any(axis=0))
    pad = max(2, int(0.05 * max(rows[-1] - rows[0], cols[-1] - cols[0])))
    r0, r1 = max(rows[0] - pad, 0), min(rows[-1] + pad + 1, cells.shape[0])
    c0, c1 = max(cols[0] - pad, 0), min(cols[-1] + pad + 1, cells.shape[1])
    return c0, c1, cells.shape[0] - r1, cells.shape[0] - r0


def to_pixels(xy, extent, size):
    """(K, 2) (row, col) pixel centres, in a frame of ``size`` (width,
    height), of world positions: the map part of the frame spans the extent."""
    x0, x1, y0, y1 = extent
    band = ANIMATION_LAYOUT["band"]
    width, height = size[0], size[1] - band
    cols = (xy[:, 0] - x0) / (x1 - x0) * width - 0.5
    rows = band + (y1 - xy[:, 1]) / (y1 - y0) * height - 0.5
    return np.column_stack([rows, cols])


def frame_rgb(gif, index):
    gif.seek(index)
    return np.asarray(gif.convert("RGB"))


def marker_blobs(rgb):
    """The robot-coloured pixels and the centroids (row, col) of their blobs."""
    mask = (rgb == ANIMATION_LAYOUT["robot"]).all(axis=2)
    labels, n = ndi.label(mask)
    return mask, np.array(ndi.center_of_mass(mask, labels, np.arange(1, n + 1))).reshape(-1, 2)


def assert_markers_at(rgb, want):
    """Every robot of ``want`` (K, 2 pixels) on a marker: blob for blob
    within 2 pixels if none overlap, else every robot on a marker pixel and
    every blob near a robot."""
    mask, blobs = marker_blobs(rgb)
    if len(blobs) == len(want):
        distance = np.hypot(*(want[:, None, :] - blobs[None]).transpose(2, 0, 1))
        rows, cols = linear_sum_assignment(distance)
        assert distance[rows, cols].max() <= 2.0, distance[rows, cols]
    else:  # overlapping markers merge
        assert len(blobs) < len(want)
        r, c = np.round(want).astype(int).T
        assert mask[r, c].all()
        nearest = np.hypot(*(blobs[:, None, :] - want[None]).transpose(2, 0, 1)).min(axis=1)
        assert nearest.max() <= 8.0


def test_the_papers_gif_ends_at_the_final_positions(paper):
    cells = cv2.imread(str(paper / "cells.png"), cv2.IMREAD_UNCHANGED)
    start, final, _ = first_and_last(paper / "trajectory.csv")
    assert read_trajectory(paper / "trajectory.csv")[0].max() > 150  # so that the frames are a subsample
    with Image.open(paper / "coverage.gif") as gif:
        assert gif.format == "GIF" and 20 <= gif.n_frames <= 150
        extent = view_extent(cells)
        assert_markers_at(frame_rgb(gif, 0), to_pixels(start, extent, gif.size))
        assert_markers_at(frame_rgb(gif, gif.n_frames - 1), to_pixels(final, extent, gif.size))


def test_at_most_15_seconds_at_10_fps(paper):
    with Image.open(paper / "coverage.gif") as gif:
        durations = []
        for i in range(gif.n_frames):
            gif.seek(i)
            durations.append(gif.info["duration"])
        assert gif.n_frames == 150
    assert set(durations) == {100} and sum(durations) == 15_000  # every frame differs: its title names the time


def test_the_gif_stays_small(paper):
    """Under 10 MB on a 1000 x 1000 map (test_large_map_gif_stays_under_10_mb):
    here under its share of that by the frame's pixels."""
    with Image.open(paper / "coverage.gif") as gif:
        pixels = gif.size[0] * gif.size[1]
    assert (paper / "coverage.gif").stat().st_size < MAX_BYTES * pixels / LARGEST_FRAME / 4


def test_no_gif_without_animate(tmp_path):
    out = _cover(tmp_path / "out", ["cover", MAPS / "t_junction.png", "--robots", "6", "--steps", "3"])
    assert not list(out.glob("coverage.*"))


@pytest.mark.parametrize("times, most, want", [([0.0], 150, [0]), ([0, 1, 1, 2.5, 2], 150, [0, 1, 2, 2.5]),
                                               (np.arange(150.0), 150, None), (np.arange(151.0), 150, None),
                                               (np.arange(10_000.0), 150, None), ([0, 3, 7], 2, [0, 7])])
def test_frame_times_keep_the_first_and_last(times, most, want):
    frames = _frame_times(times, most)
    assert frames[0] == min(times) and frames[-1] == max(times) and len(frames) == min(len(set(times)), most)
    assert (np.diff(frames) > 0).all()
    if want is not None:
        assert frames.tolist() == want


def test_a_short_run_by_the_api_shows_every_row_time(tmp_path):
    run = gvgraster.cover(str(MAPS / "t_junction.png"), robots=6, steps=4, polish=False, method="paper",
                          max_speed=10.0)
    folder = gvgraster.write_results(run, tmp_path / "out", figures=False, animate="gif")
    step, t, _, _, _, _ = read_trajectory(folder / "trajectory.csv")
    assert step.max() + 1 <= 150
    cells = cv2.imread(str(folder / "cells.png"), cv2.IMREAD_UNCHANGED)
    start, final, _ = first_and_last(folder / "trajectory.csv")
    with Image.open(folder / "coverage.gif") as gif:
        assert gif.n_frames == step.max() + 1
        assert_markers_at(frame_rgb(gif, 0), to_pixels(start, view_extent(cells), gif.size))
        assert_markers_at(frame_rgb(gif, gif.n_frames - 1), to_pixels(final, view_extent(cells), gif.size))
    with pytest.raises(ValueError, match="animate must be one of 'off', 'gif', 'mp4', got 'avi'"):
        gvgraster.write_results(run, tmp_path / "bad", animate="avi")
    assert not (tmp_path / "bad").exists()


@pytest.mark.skipif(importlib.util.find_spec("imageio_ffmpeg") is not None, reason="imageio-ffmpeg is installed")
def test_mp4_without_imageio_ffmpeg_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = ["cover", str(MAPS / "t_junction.png"), "--robots", "6", "--steps", "3", "--out", "o"]
    assert main(argv + ["--animate", "mp4"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("gvgraster: error: --animate mp4 needs the imageio-ffmpeg"), err
    assert "--animate gif" in err[0]
    assert not list(tmp_path.iterdir())
    run = gvgraster.cover(str(MAPS / "t_junction.png"), robots=6, steps=3)
    with pytest.raises(gvgraster.exceptions.OutputError, match="imageio-ffmpeg"):
        gvgraster.write_results(run, tmp_path / "api", animate="mp4")
    assert not list(tmp_path.iterdir())


@pytest.mark.slow
def test_large_map_gif_stays_under_10_mb(tmp_path):
    """A 1000 x 1000 map with 100 obstacles (tools/bench.py's), and the
    2000 x 2000 public 100by100_20 map when it is there."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
    from bench import bench_map

    cv2.imwrite(str(tmp_path / "bench.png"), bench_map(1000, 100))
    maps = [tmp_path / "bench.png"] + [p for p in [PUBLIC / "ros-navigation-navigation2" / "100by100_20.yaml"]
                                       if p.exists()]
    for i, path in enumerate(maps):
        out = _cover(tmp_path / f"out{i}", ["cover", path, "--animate"])
        size = (out / "coverage.gif").stat().st_size
        assert size < MAX_BYTES, (path.name, size)
        with Image.open(out / "coverage.gif") as gif:
            assert gif.n_frames <= 150
