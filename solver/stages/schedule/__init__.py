"""Stage ``schedule``: when each drone passes each point of its fixed path.

**Flight.** A multirotor flies its flight path (the polyline with rounded corners,
:mod:`solver.motion.flightpath`) with the time-optimal profile under ``v_max`` and ``a_max``
(:mod:`solver.motion.topp`): it reaches arc length ``s`` at ``t_0 + tau*(s)``. It gives way by leaving
later or by a *hold* ``W_h >= 0`` at a few points before its conflicts, flown as a dip in speed
or a stop with a hover (:mod:`solver.stages.schedule.holds`). Its time at a key point is then an affine
expression in ``t_0`` and the ``W_h``: exact outside the holds' zones, and bounded inside them
(the latest time where an exit counts, the earliest where an entry does). A fixed-speed drone
has two time variables, its take-off ``t_0`` and its time ``t_1`` at the first key point after
it, ``t_1 - t_0 >= s_1 / v`` (its hold at the start), and flies at speed after that: key ``q``
at ``t_1 + (s_q - s_1) / v``.

**The grid of the data.** Every time the model takes from the flights is a multiple of
``QUANTUM`` (2^-20 s, about 0.95 us; :mod:`.problem`), an exit rounded a quantum later and an
entry a quantum earlier: the flights' last bits differ between processors, and HiGHS, given
numbers that differ at all, may find another of several equally good timetables. A model the
grid makes infeasible is solved again on the exact data.

**Key points** of drone ``i``: the joints of its flight path and every boundary of its conflict
boxes (``a1``, ``a2`` as the box's first drone, ``b1``, ``b2`` as its second), sorted by arc
length.

**Constraints** of the MILP:

* windows: ``earliest_departure <= t_0 <= latest_departure``, arrival ``<= latest_arrival``;
* every box ``b`` of pair ``(i, j)``, with binary ``y_b`` (1: i passes first) and buffer
  ``tau_b >= 0``::

      t_i^exit(a2) + tau_b - t_j^entry(b1) <= M1_b (1 - y_b)
      t_j^exit(b2) + tau_b - t_i^entry(a1) <= M2_b y_b

  with ``M1_b = ub(t_i^exit(a2)) + tau_b - lb(t_j^entry(b1))`` and ``M2_b`` alike. The bounds come
  from the horizon ``H = max(latest departure, deadline or earliest departure) + sum_i (T_i +
  tau_b)``, within which the drones can always fly one after another (``T_i`` the time-optimal
  flight): ``ub(t^exit(s)) = H - (T_i - tau*(s))``, ``lb(t^entry(s)) = e_i + tau*(s)``.
  Boxes of a group (a staircase, a line-of-sight region) share one binary.

**Objectives**: ``makespan`` ``max_i t_{i,n}``, ``total_time`` ``sum_i (t_{i,n} - t_{i,0})``,
``sum_of_arrivals`` ``sum_i t_{i,n}``, ``first_arrival`` ``min_i t_{i,n}`` (one more binary per
drone picks the one that lands first: ``F >= t_{i,n} - ub(t_{i,n}) (1 - z_i)``, ``sum_i z_i = 1``),
or a weighted sum. Ties are broken lexicographically: with the passing orders fixed and the
objective held at its optimum, an LP lands every drone as early as it can and holds as little
as it can, so the timetable is unique and waits are taken on the ground. Among passing orders
and routes of equal objective, the plan is the one HiGHS (one thread, seed 0) finds on the
gridded model, the same on every machine; a route round or a start replaces another plan only
when it is better by more than ``TIE_TOLERANCE`` (1e-6 s).

**Strategies**: ``milp`` (the model above), ``prioritized`` (drones in priority order, each
solved with the earlier ones fixed), ``baseline`` (what anyone could do by hand: fly each
polyline stopping at every corner, give way only by leaving later, longest flight first), and
``none`` (everyone leaves at its earliest departure at full speed; shows what goes wrong).
Whatever the strategy, the plan is flown and verified before it is handed on.
"""

from .config import ScheduleConfig
from .highs import HiGHS, solve_status
from .model import SOLVED, STOPPED, STRATEGIES, ScheduleResult, SolverStats, StrategyRow, Timetable, TrackPlan
from .motions import flight_motions, flown_path
from .plan import plan_schedule
from .problem import Problem, make_problem
from .strategies import components

__all__ = [
    "SOLVED",
    "STOPPED",
    "STRATEGIES",
    "HiGHS",
    "Problem",
    "ScheduleConfig",
    "ScheduleResult",
    "SolverStats",
    "StrategyRow",
    "Timetable",
    "TrackPlan",
    "components",
    "flight_motions",
    "flown_path",
    "make_problem",
    "plan_schedule",
    "solve_status",
]
