"""Coverage in the cells, and what the robots drive.

The geodesic distance over a pixel grid and the coverage cost J
(:mod:`.geodesic`), geodesic Lloyd and its coarse graph (:mod:`.lloyd`),
the edges' Frenet frames (:mod:`.frenet`) and the paper's controller on
them (:mod:`.control`), the balancing's transfers along the GVG
(:mod:`.transfers`), the stages run cell by cell (:mod:`.simulate`), where a
robot with a body fits (:mod:`.cspace`) and what the robots drive
(:mod:`.motion`). Each compiled kernel is the ``_`` module beside its
wrapper.
"""
