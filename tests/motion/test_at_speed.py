"""The least time at top speed against its definition, distance over speed."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from solver.motion.at_speed import least_time


def test_it_is_the_distance_over_the_top_speed_and_nothing_before_the_start():
    drone = SimpleNamespace(v_max=12.5)
    s = np.array([-3.0, 0.0, 25.0, 1000.0])
    assert least_time(drone, s).tolist() == [0.0, 0.0, 2.0, 80.0]
    one = least_time(drone, 50.0)
    assert np.ndim(one) == 0 and float(one) == 4.0
