"""gvgraster: Generalized-Voronoi-Graph coverage control on occupancy images.

The stages of a run, each a function of arrays and plain parameters::

    >>> import gvgraster
    >>> occupancy = gvgraster.read_map("maps/t_junction.png")      # doctest: +SKIP
    >>> gvg = gvgraster.extract_gvg(occupancy.free)                # doctest: +SKIP
    >>> cells = gvgraster.gvg_cells(gvg)                           # doctest: +SKIP

and the whole run, with its files::

    >>> run = gvgraster.cover("maps/t_junction.png", robots=6)     # doctest: +SKIP
    >>> gvgraster.write_results(run, "out")                        # doctest: +SKIP

The README's "Python API" section has a worked example. The names are
imported when first used, so that a command pays only for what it runs.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

__version__ = "0.1.0"

#: Every public name and the module it comes from.
_API = {
    "read_map": "io.occupancy", "OccupancyMap": "io.occupancy", "Frame": "frame",
    "extract_gvg": "gvg.extract", "GVG": "gvg.extract", "gvg_cells": "gvg.cells",
    "allocate": "balance", "Allocation": "balance",
    "cover": "pipeline", "CoverRun": "pipeline", "write_results": "results",
    "coverage_cost": "coverage.geodesic", "SETTINGS": "settings",
}

__all__ = ["read_map", "OccupancyMap", "Frame", "extract_gvg", "GVG", "gvg_cells", "allocate", "Allocation",
           "cover", "CoverRun", "write_results", "coverage_cost", "SETTINGS", "__version__"]

if TYPE_CHECKING:
    from gvgraster.balance import Allocation, allocate
    from gvgraster.coverage.geodesic import coverage_cost
    from gvgraster.frame import Frame
    from gvgraster.gvg.cells import gvg_cells
    from gvgraster.gvg.extract import GVG, extract_gvg
    from gvgraster.io.occupancy import OccupancyMap, read_map
    from gvgraster.pipeline import CoverRun, cover
    from gvgraster.results import write_results
    from gvgraster.settings import SETTINGS


def __getattr__(name: str):
    if name not in _API:
        raise AttributeError(f"module 'gvgraster' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"gvgraster.{_API[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
