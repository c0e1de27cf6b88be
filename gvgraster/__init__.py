"""gvgraster: Generalized-Voronoi-Graph coverage control on occupancy images.

The stages of a run, each a function of arrays and plain parameters::

    >>> import gvgraster
    >>> occupancy = gvgraster.read_map("maps/t_junction.png")      # doctest: +SKIP
    >>> gvg = gvgraster.extract_gvg(occupancy.free)                # doctest: +SKIP
    >>> cells = gvgraster.gvg_cells(gvg)                           # doctest: +SKIP

and the whole run, with its files::

    >>> run = gvgraster.cover("maps/t_junction.png", robots=6)     # doctest: +SKIP
    >>> gvgraster.write_results(run, "out")                        # doctest: +SKIP

The README's "Python API" section has a worked example.
"""

__version__ = "0.1.0"

from gvgraster.balance import Allocation, allocate
from gvgraster.cells import gvg_cells
from gvgraster.files import write_results
from gvgraster.frame import Frame
from gvgraster.geodesic import coverage_cost
from gvgraster.gvg import GVG, extract_gvg
from gvgraster.occupancy import OccupancyMap, read_map
from gvgraster.pipeline import CoverRun, cover
from gvgraster.settings import SETTINGS

__all__ = ["read_map", "extract_gvg", "gvg_cells", "allocate", "cover", "write_results", "coverage_cost",
           "OccupancyMap", "GVG", "Allocation", "CoverRun", "Frame", "SETTINGS", "__version__"]
