"""What a run reads, as its settings name it: the map, the start file and
the density image. The pipeline's stages take what these return."""

from __future__ import annotations

import os

from gvgraster.io.density_image import density_from_image
from gvgraster.io.occupancy import OccupancyMap, read_map
from gvgraster.io.start import read_start

__all__ = ["read_occupancy", "read_inputs"]


def read_occupancy(path: str | os.PathLike, settings: dict) -> OccupancyMap:
    """The map at ``path``, read with the ``read`` settings (unknown,
    max_pixels, resolution, origin) of ``settings``."""
    frame = {k: settings[k] for k in ("resolution", "origin") if settings.get(k) is not None}
    return read_map(path, unknown=settings["unknown"], max_pixels=settings["max_pixels"], **frame)


def read_inputs(settings: dict, shape: tuple[int, int]) -> dict:
    """The files that ``settings`` name besides the map, for a map of
    ``shape`` (H, W): ``{"xy0": (K, 2) start positions or None, "phi_image":
    (H, W) density or None}``, the keywords of
    :func:`gvgraster.pipeline.prepare`."""
    start, image = settings.get("start"), settings.get("density_image")
    return {"xy0": None if start is None else read_start(start),
            "phi_image": None if image is None else density_from_image(image, shape)}
