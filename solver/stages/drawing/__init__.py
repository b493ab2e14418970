"""The drawing the ``animations`` and ``figures`` stages share, of no stage's results:
:mod:`.style` (palette, sizes, fonts, Chinese labels) and :mod:`.axes` (a figure, the world's
axes, the obstacles, the legend). The figures themselves are the figures stage's
(:mod:`solver.stages.figures.plots`)."""
