"""The plans as the verifier sees them: each multirotor's flight sampled along the path it flies,
each fixed-speed drone's timetable."""

from __future__ import annotations

from ...motion.flight import fly, sample
from ...motion.flightpath import polyline_path
from ...verify import Motion
from ..paths import PathSet
from .holds import FlightPlan
from .model import TrackPlan
from .problem import Problem

SAMPLE_DT = 0.05
"""Spacing of the samples on which a multirotor's flight is verified here [s] (the trajectory
stage checks its polynomials exactly)."""


def flown_path(paths: PathSet, i: int, route: int, plan: FlightPlan):
    """The path multirotor ``i`` flies under ``plan``: its flight path on ``route``, or the
    plan's own polyline stopping at every corner (the baseline)."""
    if plan.polyline is not None:
        return polyline_path(plan.polyline, stop_at_corners=True)
    return paths.flight(i, route)


def flight_motions(prob: Problem, chosen: dict[int, TrackPlan]) -> list[Motion]:
    """The motion of every drone for the verifier: a multirotor's flight sampled every
    ``SAMPLE_DT`` with its velocity and acceleration; a fixed-speed drone's timetable."""
    out = []
    for i, d in enumerate(prob.scenario.drones):
        plan = chosen[i]
        if plan.flight is None:
            out.append(Motion(d.id, plan.arrive, plan.points))
            continue
        path = flown_path(prob.paths, i, plan.route, plan.flight)
        breaks, coeffs = fly(path, plan.profile, plan.flight.departure)
        t, p, v, a = sample(breaks, coeffs, SAMPLE_DT)
        out.append(Motion(d.id, t, p, v, a))
    return out
