"""Per-drone statistics of the flown trajectories, sampled: the time of flight, the largest speed
and acceleration over their limits (and a smooth flight's jerk over its limit, exact), and the
least clearance and separation (``stats.csv``, and the tables' trajectory table)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ...geometry import segment_clearance
from ...scenario import Scenario
from ...verify import Motion, pair_min_distance
from . import TrajectorySet
from .checks import largest_norm


def trajectory_stats(
    result: TrajectorySet, scenario: Scenario, samples: list | None = None, distances: bool = True
) -> pd.DataFrame:
    """Per drone: times, pieces, largest speed and acceleration ratios, snap cost, method, and
    (with ``distances``) least clearance and separation, exact per sampled chord, and repair
    rounds. The separation is O(n^2) in the drones: leave it out where it is not shown."""
    if samples is None:
        samples = [result.samples(i) for i in range(len(result.drones))]
    rows = []
    for tr, d, (_, _, v, a) in zip(result.drones, scenario.drones, samples):
        rows.append(
            {
                "drone": tr.drone,
                "departure_s": tr.breaks[0],
                "arrival_s": tr.breaks[-1],
                "pieces": len(tr.breaks) - 1,
                "max_speed_ratio": float(np.linalg.norm(v, axis=1).max() / d.v_max),
                "max_accel_ratio": float(np.linalg.norm(a, axis=1).max() / d.a_max),
                # exact on the polynomials; a flight whose acceleration steps has no finite jerk
                "max_jerk_ratio": largest_norm(tr, 3)[0] / d.j_max if tr.method == "smooth" else float("nan"),
                "snap_cost": tr.cost,
                "method": tr.method,
                "qp_iteration_limits": tr.iteration_limits,
            }
        )
    stats = pd.DataFrame(rows)
    if distances:
        stats["least_clearance_m"] = _per_drone_clearance(scenario, samples)
        stats["least_separation_m"] = _per_drone_separation(result, samples)
    stats["repair_rounds"] = result.repair_rounds
    return stats


def _per_drone_clearance(scenario: Scenario, samples: list) -> list[float]:
    """Least obstacle clearance of each drone's sampled trajectory (exact per chord) [m]."""
    if not scenario.obstacles:
        return [float("inf")] * len(samples)
    out = []
    for _, p, _, _ in samples:
        c, _ = segment_clearance(scenario.obstacles, p[:-1], p[1:])
        out.append(float(c.min()))
    return out


def _per_drone_separation(result: TrajectorySet, samples: list) -> list[float]:
    """Least distance of each drone to any other while both are airborne [m]."""
    motions = [Motion(tr.drone, t, p) for tr, (t, p, _, _) in zip(result.drones, samples)]
    out = [float("inf")] * len(motions)
    for i in range(len(motions)):
        for j in range(i + 1, len(motions)):
            d, _, _ = pair_min_distance(motions[i], motions[j])
            out[i] = min(out[i], d)
            out[j] = min(out[j], d)
    return out
