"""Fewer pieces: runs of a flight's pieces refitted into one each, within a tolerance, and the
whole plan verified again (``solver export --format crazyswarm --refit TOL``).

**One piece for a run.** A run of consecutive pieces ``i .. j - 1`` is replaced by the degree-7
polynomial with the flight's position, velocity, acceleration and jerk at the run's two ends
(Hermite, :func:`solver.motion.flight.hermite7`; at each end the value of the piece inside the run), so
the refitted flight joins its neighbours as the flight did (C3 where it was C3) and keeps its
departure, arrival and every kept break at its time.

**Its distance from the flight, bounded.** On each piece ``k`` of the run the refitted polynomial
is re-expressed in that piece's scaled time (``sigma = alpha_k + beta_k tau``, a binomial
expansion), subtracted from the piece, and the difference's Bernstein coefficients bound it on
the piece (per axis; the norm of the three bounds bounds the distance). A run is kept only when
that bound is at most ``tolerance`` on every piece: the refitted flight is never farther than
``tolerance`` [m] from the verified one, at any time. Runs are grown greedily from the first
piece (doubling, then bisecting on the longest run that passes).

**Verified again.** The refitted flights are checked with every other drone's by the verifier
the trajectory stage uses (:func:`solver.stages.trajectory.checks.verify_all`: separation and
clearance on the planning distances, the world bounds, the speed, acceleration and jerk limits
and the continuity exactly on the polynomials). A drone named in a violation goes back to its
exact pieces, and the check is repeated until it passes (with every drone exact it is the
verified plan).
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ..motion.flight import hermite7
from ..scenario import Scenario
from ..stages.trajectory.checks import bernstein, verify_all
from ..stages.trajectory.model import DroneTrajectory
from ..verify import Verification

FloatArray = NDArray[np.float64]
DEGREE = 7


@functools.cache
def _hermite() -> FloatArray:
    return hermite7()


@functools.cache
def _falling(r: int) -> FloatArray:
    return np.array([math.perm(j, r) for j in range(DEGREE + 1)], dtype=float)


def _ends(c: FloatArray, breaks: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``(start, end)`` (n, 4, 3): the 0th-3rd time derivatives of each piece ``c`` (n, 8, 3) at
    its start and at its end."""
    dur = np.diff(breaks)[:, None]
    start = np.stack([c[:, r, :] * math.factorial(r) / dur**r for r in range(4)], axis=1)
    end = np.stack([np.einsum("j,kjc->kc", _falling(r), c) / dur**r for r in range(4)], axis=1)
    return start, end


@functools.cache
def _binomials() -> tuple[FloatArray, FloatArray]:
    """``(C, e)`` (8, 8): ``C[i, j] = comb(j, i)`` and ``e[i, j] = j - i`` where ``j >= i``, else 0."""
    j, i = np.meshgrid(np.arange(DEGREE + 1), np.arange(DEGREE + 1))
    comb = np.vectorize(math.comb)(j, i) * (j >= i)
    return comb.astype(float), np.where(j >= i, j - i, 0)


def _compose(q: FloatArray, alpha: FloatArray, beta: FloatArray) -> FloatArray:
    """(m, 8, 3): ``q(alpha_k + beta_k tau)`` (``q`` (8, 3), ascending) as polynomials in tau:
    the coefficient of ``tau^i`` is ``sum_j comb(j, i) alpha^(j - i) beta^i q_j``."""
    comb, exponent = _binomials()
    rows = np.arange(DEGREE + 1)[None, :, None]
    powers = alpha[:, None, None] ** exponent[None] * beta[:, None, None] ** rows
    return np.einsum("mij,jc->mic", comb[None] * powers, q)


class _Runs:
    """The refit of one flight's runs: the Hermite piece of a run and its distance bound."""

    def __init__(self, tr: DroneTrajectory) -> None:
        self.tr = tr
        c = np.zeros((len(tr.breaks) - 1, DEGREE + 1, 3))
        c[:, : tr.coeffs.shape[1], :] = tr.coeffs
        self.coeffs = c
        self.start, self.end = _ends(c, tr.breaks)

    def piece(self, i: int, j: int) -> FloatArray:
        """(8, 3) the run ``i .. j - 1`` as one polynomial in its scaled time."""
        T = self.tr.breaks[j] - self.tr.breaks[i]
        scale = T ** np.arange(4)[:, None]
        ends = np.concatenate([self.start[i] * scale, self.end[j - 1] * scale])
        return _hermite() @ ends

    def distance(self, i: int, j: int) -> float:
        """An upper bound [m] of the distance between the run's piece and the flight, at any time."""
        b = self.tr.breaks
        T = b[j] - b[i]
        q = self.piece(i, j)
        diff = _compose(q, (b[i:j] - b[i]) / T, np.diff(b[i : j + 1]) / T) - self.coeffs[i:j]
        hull = np.abs(np.einsum("ij,kjc->kic", bernstein(DEGREE), diff)).max(axis=1)  # (m, 3)
        return float(np.sqrt((hull**2).sum(axis=1)).max())


def refit(tr: DroneTrajectory, tolerance: float) -> DroneTrajectory:
    """``tr`` with runs of its pieces refitted into one each, never farther than ``tolerance``
    [m] from it (see the module docstring); a run of one piece is the piece itself."""
    runs = _Runs(tr)
    n = len(tr.breaks) - 1
    cuts, pieces, i = [0], [], 0
    while i < n:
        good, step = i + 1, 1
        while good < n:  # double while the run passes, then bisect between the last pass and fail
            trial = min(n, i + 2 * step)
            if runs.distance(i, trial) > tolerance:
                break
            good, step = trial, 2 * step
        bad = min(n, i + 2 * step) if good < n else n
        while bad - good > 1:
            mid = (good + bad) // 2
            if runs.distance(i, mid) <= tolerance:
                good = mid
            else:
                bad = mid
        pieces.append(runs.coeffs[i] if good == i + 1 else runs.piece(i, good))
        cuts.append(good)
        i = good
    return replace(tr, breaks=tr.breaks[cuts].copy(), coeffs=np.array(pieces))


def refit_plan(
    scenario: Scenario,
    drones: tuple[DroneTrajectory, ...],
    tolerance: float,
    which: set[str],
    sample_dt: float,
) -> tuple[tuple[DroneTrajectory, ...], tuple[str, ...], Verification]:
    """``(flights, kept exact, verification)``: the drones of ``which`` (multirotors only)
    refitted, verified with all the others on ``scenario`` (the planning distances); a drone the
    verifier names goes back to its exact flight, until the check passes."""
    fixed = {d.id for d in scenario.drones if d.fixed_speed}
    trial = {tr.drone: refit(tr, tolerance) for tr in drones if tr.drone in which and tr.drone not in fixed}
    reverted: list[str] = []
    while True:
        flights = tuple(trial.get(tr.drone, tr) for tr in drones)
        check = verify_all(scenario, list(flights), sample_dt)
        named = {str(name) for row in check.violations for name in row[1:3] if name in trial}
        if check.ok:
            return flights, tuple(sorted(reverted)), check
        if not named:  # rows of exact flights alone: the plan as the trajectory stage verified it
            return drones, tuple(sorted([*reverted, *trial])), check
        for name in sorted(named):
            del trial[name]
            reverted.append(name)
