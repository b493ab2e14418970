"""The drawing the ``animations`` and ``figures`` stages share: :mod:`.style` (palette, sizes,
fonts, Chinese labels) and :mod:`.plots` (the plan figures and the helpers the animation and the
fidelity figures draw with)."""
