"""Flight at the drone's top speed: the least time to cover an arc length.

A fixed-speed drone flies at ``v_max`` from its start (the schedule and the trajectory time its
lines and arcs so), and a polyline flown at top speed bounds the time of any flight along it
from below: ``t = max(s, 0) / v_max``, said once here.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def least_time(drone, s: ArrayLike):
    """``max(s, 0) / v_max`` [s] for arc lengths ``s`` [m] (a float for a float, an array for an
    array); ``drone``: anything with ``v_max`` [m/s]."""
    return np.maximum(np.asarray(s, dtype=float), 0.0) / drone.v_max


__all__ = ["least_time"]
