"""The planning distances: what a plan keeps beyond the problem's own clearance and separation.

A plan is made for distances larger than the problem's: the ``safety`` loop's buffers (sized
from closed-loop flights) and the smoothing allowance (the most a smooth flight departs from
the time-optimal one it averages, :func:`solver.motion.smooth.allowance`). The paths, the
conflicts and the schedule keep the buffers and the allowance (:meth:`Distances.timing`: on the
clearance once, as far as the stations leave room, and twice on the separation); the flown
trajectories are verified against the buffers alone (:meth:`Distances.planning`), which they
keep by construction. One :class:`Distances` serves every problem the toolkit plans, the base
one and the variants of ``sensitivity`` and ``study`` alike (:func:`.planning.plan`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from ..scenario import Scenario


def station_room(scenario: Scenario) -> float:
    """Largest clearance buffer the starts and goals allow [m]: their least obstacle distance
    beyond the clearance (inf without obstacles)."""
    room = math.inf
    for d in scenario.drones:
        for p in (d.start, d.goal):
            for o in scenario.obstacles:
                room = min(room, float(o.signed_distance(p[None, :])[0]) - scenario.obstacle_clearance)
    return max(room, 0.0)


@dataclass(frozen=True)
class Distances:
    """What a plan keeps beyond a problem's own distances [m]."""

    clearance_buffer: float = 0.0
    """On the obstacle clearance."""
    separation_buffer: float = 0.0
    """On the separation."""
    smoothing: float = 0.0
    """The smoothing allowance, kept by the paths, the conflicts and the schedule only."""

    def held(self, problem: Scenario) -> Distances:
        """These distances with the clearance buffer held at the room ``problem``'s stations
        leave (:func:`station_room`): a variant may leave less than the problem they were sized
        for."""
        room = station_room(problem)
        if self.clearance_buffer > room:
            return dataclasses.replace(self, clearance_buffer=room)
        return self

    def planning(self, problem: Scenario) -> Scenario:
        """``problem`` with the buffers added: what the trajectories are verified against."""
        return problem.buffered(self.clearance_buffer, self.separation_buffer)

    def timing(self, problem: Scenario) -> Scenario:
        """The scenario the paths, the conflicts and the schedule plan with: :meth:`planning`
        with the smoothing allowance on the clearance (at most the room the starts and goals
        leave beyond the buffered clearance) and twice on the separation."""
        planning = self.planning(problem)
        if self.smoothing == 0.0:
            return planning
        return planning.buffered(min(self.smoothing, station_room(planning)), 2.0 * self.smoothing)


__all__ = ["Distances", "station_room"]
