"""The ``smooth`` method: every multirotor's time-optimal flight averaged over a short window
(:mod:`solver.motion.smooth`), all drones delayed alike.

**Windows.** Drone ``i`` flies its plan at the planned acceleration ``a_i`` (``a_max`` less the
schedule's reserve) and must keep ``j_i = j_max (1 - jerk_reserve)``. A window of
``tau1 = 2 a_i / j_i`` keeps any flight within ``j_i`` (an acceleration step of at most
``2 a_i``); most steps are of ``a_i`` or less, so the search starts at ``tau1 = a_i / j_i`` and,
while the largest jerk ``J`` found exactly on the polynomials passes ``j_i``, widens ``tau1`` to
``tau1 J / j_i`` (at most ``2 a_i / j_i``, where the bound holds whatever the flight);
``tau2 = window_share tau1`` (each box at least ``SHORTEST``, 40 ms, so that the knots of one
step stay ``MIN_PIECE`` apart). Each drone's window depends on its own flight alone.

**Delay.** A drone's smooth flight is centred on its time-optimal flight, leaving ``h_i`` before
it and landing ``h_i`` after (``h_i = (tau1 + tau2) / 2``). Every trajectory (fixed-speed drones'
too) is delayed by one ``H = max_i h_i``, so that no drone leaves before its departure and
every pair keeps its relative timing: each smooth flight stays within ``a_i sigma_i^2 / 2`` of
its time-optimal flight delayed by ``H``. Where a drone would then miss its latest arrival (or a
fixed-speed drone its latest departure), the schedule is solved again with every deadline moved
earlier by the most the smoothing can add (:func:`with_room`); where that has no plan, the
method falls back to the time-optimal flights, with the reason in ``summary.json``.

**Allowance.** So that the smooth flights keep the distances without a repair, the plan they
average is made for distances larger by the most any smooth flight can deviate,
``e = max_i a_i sigma_i^2 / 2`` at the widest window (:func:`solver.motion.smooth.allowance`): the
paths keep the clearance plus ``e``, the schedule the separation plus ``2 e`` (the ``safety``
stage's :meth:`~solver.stages.safety.SafetyResult.timing`). The smooth flights are verified
against the distances without it.
"""

from __future__ import annotations

import math
from dataclasses import replace

from ...motion.smooth import Window, smooth, smoothing_limits, widest, window
from ...scenario import Scenario
from .checks import jerk_excursion
from .model import DroneTrajectory

WIDENINGS = 4
"""Rounds of the window search (see the module docstring)."""


def _window_for(tr: DroneTrajectory, a: float, j: float, share: float) -> tuple[Window, DroneTrajectory]:
    """The narrowest window of the search that keeps ``tr`` within the jerk ``j``, and the
    smooth flight it gives (centred on ``tr``, not delayed)."""
    tau1, top = a / j, 2.0 * a / j
    for k in range(WIDENINGS + 1):
        chosen = window(tau1 if k < WIDENINGS else top, share)
        breaks, coeffs = smooth(tr.breaks, tr.coeffs, chosen)
        flight = replace(tr, breaks=breaks, coeffs=coeffs, method="smooth")
        _, ratio = jerk_excursion(flight, j)
        if ratio <= 1.0 + 1e-6 or chosen.tau1 >= top or k == WIDENINGS:
            return chosen, flight
        tau1 = min(tau1 * ratio * 1.02, top)
    raise AssertionError("unreachable")


def smooth_flights(
    scenario: Scenario, trajs: list[DroneTrajectory], accel_reserve: float, jerk_reserve: float, share: float
) -> tuple[list[DroneTrajectory], float, tuple[tuple[str, float, float], ...]]:
    """The smooth flights of ``trajs`` (the multirotors'; fixed-speed drones delayed only), the
    common delay ``H`` [s] and each multirotor's window ``(drone, tau1, tau2)``."""
    windows: dict[int, Window] = {}
    flights: dict[int, DroneTrajectory] = {}
    for i, (d, tr) in enumerate(zip(scenario.drones, trajs)):
        if d.fixed_speed:
            continue
        a, j = smoothing_limits(d, accel_reserve, jerk_reserve)
        windows[i], flights[i] = _window_for(tr, a, j, share)
    delay = max((w.half for w in windows.values()), default=0.0)
    out = []
    for i, tr in enumerate(trajs):
        flight = flights.get(i, tr)  # a fixed-speed drone's flight is only delayed
        out.append(replace(flight, breaks=flight.breaks + delay))
    rows = tuple((scenario.drones[i].id, w.tau1, w.tau2) for i, w in sorted(windows.items()))
    return out, delay, rows


def missed_windows(scenario: Scenario, trajs: list[DroneTrajectory]) -> str:
    """Why the smooth flights miss a drone's time window (its latest arrival, or a
    departure after its latest), or ``""``."""
    for d, tr in zip(scenario.drones, trajs):
        if math.isfinite(d.latest_arrival) and tr.breaks[-1] > d.latest_arrival + 1e-9:
            return (f"drone {d.id} would land at {tr.breaks[-1]:.3f} s, after its latest_arrival "
                    f"{d.latest_arrival:g} s")
        if math.isfinite(d.latest_departure) and tr.breaks[0] > d.latest_departure + 1e-9:
            return (f"drone {d.id} would leave at {tr.breaks[0]:.3f} s, after its latest_departure "
                    f"{d.latest_departure:g} s")
    return ""


def with_room(scenario: Scenario, accel_reserve: float, jerk_reserve: float, share: float) -> Scenario:
    """``scenario`` with every finite deadline moved earlier by the most the smoothing can add:
    a multirotor leaves ``H - h_i`` and lands ``H + h_i`` after its time-optimal flight, a
    fixed-speed drone leaves and lands ``H`` after (each latest departure moves by ``H``), with
    ``h_i`` at most the half of the widest window of the search (``tau1 = 2 a_i / j_i``)
    and ``H`` the largest ``h_i``. A schedule that meets these deadlines gives smooth flights
    that meet the scenario's."""
    half = {
        i: widest(*smoothing_limits(d, accel_reserve, jerk_reserve), share).half
        for i, d in enumerate(scenario.drones) if not d.fixed_speed
    }
    H = max(half.values(), default=0.0)
    drones = []
    for i, d in enumerate(scenario.drones):
        late = H + half.get(i, 0.0)
        changes = {}
        if math.isfinite(d.latest_arrival):
            changes["latest_arrival"] = d.latest_arrival - late
        if math.isfinite(d.latest_departure):  # a drone leaves H - h_i later (a fixed-speed one H)
            changes["latest_departure"] = d.latest_departure - H
        drones.append(replace(d, **changes) if changes else d)
    return replace(scenario, drones=tuple(drones))


def deviation_bound(scenario: Scenario, windows, accel_reserve: float) -> float:
    """The largest distance [m] any smooth flight can keep from its time-optimal flight delayed
    by the common delay, ``a sigma^2 / 2`` over the windows ``(drone, tau1, tau2)`` (0: none)."""
    by_id = {d.id: d for d in scenario.drones}
    return max(
        (Window(t1, t2).deviation(by_id[i].a_max * (1 - accel_reserve)) for i, t1, t2 in windows), default=0.0
    )


__all__ = ["deviation_bound", "missed_windows", "smooth_flights", "with_room"]
