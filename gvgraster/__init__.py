"""gvgraster: Generalized-Voronoi-Graph coverage control on occupancy images."""

__version__ = "0.1.0"
