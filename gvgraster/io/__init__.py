"""Reading the inputs and writing output folders.

The occupancy maps (:mod:`.occupancy`, one module per format: :mod:`.image`,
:mod:`.ros`, :mod:`.movingai`), a start file (:mod:`.start`), a density
image (:mod:`.density_image`), and the folders that appear whole
(:mod:`.output`). What a run writes into them is :mod:`gvgraster.results`.
"""
