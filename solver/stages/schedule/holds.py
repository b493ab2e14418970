"""The timing model of a multirotor on its flight path, for the schedule: time-optimal flight
with departure delays and holds.

A drone flies its :class:`~solver.motion.flightpath.FlightPath` with the time-optimal profile
``x*(s)`` (:mod:`solver.motion.topp`): it reaches arc length ``s`` at ``t_0 + tau*(s)``. To give way it
may leave later (``t_0``) or *hold* at a few points ``h`` chosen before its conflicts:

* a **hold** at ``h`` costs ``W_h >= 0`` seconds. ``W_h < W_stop(h)`` is a *dip*: the drone
  brakes to a speed cap at ``h`` and speeds up again, the cap chosen so that the flight is
  ``W_h`` longer (bisection: the loss grows as the cap falls); ``W_h >= W_stop(h)`` is a *stop*
  at ``h`` with a hover of ``W_h - W_stop(h)``. ``W_stop`` is the loss of stopping without
  hovering: the time-optimal flight with rest at ``h`` less the free one;
* a hold changes the profile only on its *zone* ``(z_s, z_e)``, where the stopped profile is
  below ``x*`` (braking into ``h``, speeding up after it). Holds are placed so that their zones
  do not overlap, which makes their losses add up exactly; and so that the zone ends at a box
  entry ``e`` at the latest: the drone is back at full speed when it reaches the conflict. The
  hold of entry ``e`` is where the curve of full acceleration that reaches ``x*(e)`` at ``e``
  starts from rest.

At a key point ``s`` the time is then, for every zone, exact outside it and bounded inside:

====================  ==================================  ==================
where ``s`` is        earliest (an entry: ``t >= ...``)    latest (an exit)
====================  ==================================  ==================
``s <= z_s``          ``+ 0``                              ``+ 0``
``z_s < s < z_e``     ``+ 0``                              ``+ W_h``
``s >= z_e``          ``+ W_h``                            ``+ W_h``
====================  ==================================  ==================

(a hold only delays, by at most its loss). Both bounds are exact where the hold is not used
(``W_h = 0``), and the entry the hold is placed for lies at ``z_e``, where they are exact
whatever ``W_h``. The schedule keeps an exit's latest time before the other drone's entry's
earliest time, so the flown plan keeps every passing order whatever the dip's exact shape.
All of this is linear in ``t_0`` and the ``W_h``: no binary beyond the passing orders.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ...motion.flightpath import FlightPath
from ...motion.topp import Envelope, Profile, Track, envelope, profile

FloatArray = NDArray[np.float64]
_TOL = 1e-7


@dataclass(frozen=True)
class Hold:
    """A point where a drone may dip or stop."""

    s: float
    """Arc length of the hold [m]."""
    stop_loss: float
    """``W_stop``: time lost by stopping there without hovering [s]."""
    zone: tuple[float, float]
    """``(z_s, z_e)`` [m]: where a stop there changes the profile."""


@dataclass(frozen=True)
class TrackTiming:
    """The timing model of one drone on one route, at its key points."""

    path: FlightPath
    track: Track
    base: Profile
    """The time-optimal profile (rest at the start, the goal and the path's sharp corners)."""
    keys: FloatArray
    """(n,) [m] key arc lengths, increasing, 0 first, the length last."""
    tau: FloatArray
    """(n,) [s] ``tau*(s)`` at the keys."""
    holds: tuple[Hold, ...]
    lo_coef: FloatArray
    """(n, n_holds) 1 where ``W_h`` counts in a key's earliest time."""
    up_coef: FloatArray
    """(n, n_holds) 1 where ``W_h`` counts in a key's latest time."""
    envelope: Envelope = field(compare=False, repr=False)
    """``base`` with its forward and backward curves, for what a cap at a hold changes."""
    dips: dict = field(default_factory=dict, compare=False, repr=False)
    """``(hold's arc length, loss)`` -> the cap found for it, so that a placement made again
    bisects no more (reinsertion places drones again and again: on the 200-drone forest a third
    of the plans it realizes repeat an earlier one)."""

    @property
    def duration(self) -> float:
        return self.base.duration

    def hold_counts(self) -> tuple[NDArray[np.int64], NDArray[np.int64]] | None:
        """``(U, L)`` (n_keys,): how many holds count in each key's latest and earliest time,
        where they are the first ones in order (a key's time then depends on the delay after
        its ``U``-th or ``L``-th hold alone: the model of :mod:`.place` and :mod:`.flips`);
        None where the zones are out of order."""
        U = self.up_coef.sum(axis=1).astype(np.int64)
        L = self.lo_coef.sum(axis=1).astype(np.int64)
        prefix = np.arange(len(self.holds))[None, :]
        if not (np.array_equal(self.up_coef, (prefix < U[:, None]).astype(float))
                and np.array_equal(self.lo_coef, (prefix < L[:, None]).astype(float))):
            return None
        return U, L

    def plan(self, departure: float, losses: FloatArray) -> FlightPlan:
        """The flight with each hold's loss ``W_h`` (dips and stops, see the module docstring)."""
        used = []
        for hold, w in zip(self.holds, np.asarray(losses, dtype=float)):
            if w <= 1e-9:
                continue
            if w >= hold.stop_loss - 1e-12:
                used.append(HeldAt(hold.s, float(w), 0.0, max(float(w) - hold.stop_loss, 0.0)))
            else:
                used.append(HeldAt(hold.s, float(w), self._dip_cap(hold, float(w)), 0.0))
        return FlightPlan(float(departure), self.track.v_max, self.track.a_max, tuple(used))

    def _dip_cap(self, hold: Hold, loss: float) -> float:
        """The speed cap ``x`` at the hold whose profile is ``loss`` longer than the free one
        (found once for each hold and loss)."""
        if (hold.s, loss) not in self.dips:
            self.dips[(hold.s, loss)] = self._bisected_cap(hold, loss)
        return self.dips[(hold.s, loss)]

    def _bisected_cap(self, hold: Hold, loss: float) -> float:
        top = float(self.base.x(np.array([hold.s]))[0])
        lo, hi = 0.0, math.sqrt(top)  # speeds: the loss falls as the cap rises
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            extra = self.envelope.cap_change(hold.s, mid * mid)[0]
            if extra > loss:
                lo = mid
            else:
                hi = mid
        return lo * lo  # the deeper side: a hair more loss than asked, never less


@dataclass(frozen=True)
class HeldAt:
    """A hold as flown."""

    s: float
    """Arc length [m]."""
    loss: float
    """Time it costs against the free flight [s]."""
    cap: float
    """Speed cap ``sdot^2`` there [m^2/s^2]: 0 for a stop."""
    hover: float
    """Time at rest there [s] (a stop only)."""


@dataclass(frozen=True)
class FlightPlan:
    """How one multirotor flies its path: when it leaves, where it holds, at which limits."""

    departure: float
    """[s]"""
    v_max: float
    """Speed the plan may reach [m/s] (the drone's, less the reserve kept for feedback)."""
    a_max: float
    """Acceleration the plan may use [m/s^2] (the drone's, less the reserve kept for
    feedback)."""
    holds: tuple[HeldAt, ...] = ()
    polyline: NDArray[np.float64] | None = field(default=None, compare=False)
    """(k, 3) [m] the polyline it flies instead of its flight path, stopping at every corner
    (the ``baseline`` strategy); None: its flight path."""

    @property
    def corners(self) -> bool:
        """It flies :attr:`polyline` and stops at every corner."""
        return self.polyline is not None

    def profile(self, path: FlightPath) -> Profile:
        """The flown profile along ``path``."""
        caps = [(s, 0.0) for s in path.stops] + [(h.s, h.cap) for h in self.holds]
        hovers = [(h.s, h.hover) for h in self.holds if h.hover > 0]
        return profile(path.track(self.v_max, self.a_max), caps, hovers)


def planned_limits(v_max: float, a_max: float, cfg) -> tuple[float, float]:
    """The limits a plan uses: ``v_max (1 - r_v)`` and ``a_max (1 - r_a)``, with the reserves
    ``r_v``, ``r_a`` of the schedule's settings ``cfg``, left to the controller. (With no reserve
    the polynomial pieces of an arc may pass the limits by up to about 1e-7 of them, inside the
    verifier's tolerance of 1e-6.)"""
    return v_max * (1 - cfg.speed_reserve), a_max * (1 - cfg.accel_reserve)


def timing(
    path: FlightPath, v_max: float, a_max: float, keys: FloatArray, entries: FloatArray, holds: bool = True
) -> TrackTiming:
    """The timing model of a drone flying ``path`` at the limits ``v_max``, ``a_max`` (those of
    :func:`planned_limits`) with keys ``keys`` (increasing) and box entries ``entries`` (arc
    lengths where it may have to give way)."""
    track = path.track(v_max, a_max)
    env = envelope(track, path.stops)
    base = env.profile
    keys = np.asarray(keys, dtype=float)
    tau = base.time(keys)
    chosen: list[Hold] = []
    if holds:
        last_end = 0.0
        for e in np.unique(np.asarray(entries, dtype=float)):
            h = _hold_for(track, base, float(e))
            if h is None or h <= max(1e-3, last_end) or h >= track.total - 1e-3:
                continue  # no room, or inside the last hold's zone (that hold serves e)
            if any(abs(h - s) <= 1e-6 for s in path.stops):
                continue
            loss, zs, ze = env.cap_change(h, 0.0)
            if loss <= 1e-9 or zs < last_end - 1e-9 or ze > e + 1e-6:
                continue  # nothing to lose, its zone would reach into the last hold's, or past e
            chosen.append(Hold(h, float(loss), (zs, ze)))
            last_end = ze
    n, m = len(keys), len(chosen)
    lo_coef, up_coef = np.zeros((n, m)), np.zeros((n, m))
    for j, hold in enumerate(chosen):
        zs, ze = hold.zone
        up_coef[keys > zs + _TOL, j] = 1.0
        lo_coef[keys >= ze - _TOL, j] = 1.0
    return TrackTiming(path, track, base, keys, tau, tuple(chosen), lo_coef, up_coef, env)


def _hold_for(track: Track, base: Profile, e: float) -> float | None:
    """The latest point from which a drone at rest, at full acceleration, meets the profile at
    ``e``: the curve of full acceleration through ``(e, x*(e))`` followed back to rest, element
    by element (None when it would pass above an arc's ceiling or reach back past the start)."""
    x = base.x_at(e)
    s = e
    a = track.a_max
    # the element that holds the stretch just before e
    k = int(np.searchsorted(track.starts, e, side="left") - 1)
    k = min(max(k, 0), len(track.length) - 1)
    while x > 0:
        if k < 0:
            return None
        start = float(track.starts[k])
        if x > track.ceiling(k) * (1 + 1e-9):
            return None  # the curve would have to pass above the ceiling of an arc
        kappa = float(track.curvature[k])
        if kappa <= 0:
            back = x / (2.0 * a)
            if s - back >= start:
                return s - back
            x -= 2.0 * a * (s - start)
        else:
            amp = a / kappa
            theta = math.asin(min(x / amp, 1.0))
            back = theta / (2.0 * kappa)
            if s - back >= start:
                return s - back
            x = amp * math.sin(theta - 2.0 * kappa * (s - start))
        s = start
        k -= 1
    return s


__all__ = ["FlightPlan", "HeldAt", "Hold", "TrackTiming", "planned_limits", "timing"]
