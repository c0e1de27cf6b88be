"""The generalized Voronoi graph of a free mask, and its cells.

:func:`gvgraster.gvg.extract.extract_gvg` runs the stages, each a module of
its own: the labels of the obstacles and of the free components
(:mod:`.labels`), the band of pixels equidistant from two obstacles
(:mod:`.band`), its skeleton (:mod:`.skeleton`), pruned (:mod:`.prune`) and
traced into a networkx graph (:mod:`.graph`, :mod:`.paths`), and its JSON
form (:mod:`.serialise`). :func:`gvgraster.gvg.cells.gvg_cells` labels every
free pixel with the edge it retracts onto; :mod:`.route_graph` is the graph
robots drive on, for Nav2. Each compiled kernel is the ``_`` module beside
its wrapper.
"""
