"""Stage ``trajectory``: the flown trajectories, verified and repaired.

**Method** ``topp`` (the default). The schedule has decided how each multirotor flies its flight
path: its departure and holds, on the time-optimal profile (:mod:`solver.stages.holds`). This
stage writes that flight as polynomial pieces (:func:`solver.flight.fly`: exact on lines,
Hermite to about 1e-9 m on arcs) and verifies all drones together, the speed, acceleration and
world bounds exactly on the polynomials. The flight meets the timetable by construction, so
no time is stretched. Should two drones still come too close (the samples between the
schedule's checks), their boxes are rebuilt wider and the schedule solved again, as below.

**Method** ``minsnap`` (an ablation, the earlier default): a minimum-snap curve through the
timetable's key points at their times, as follows.

**Pieces.** Drone ``i``'s trajectory is a piecewise polynomial of degree ``D`` (7) per axis, one
piece between consecutive key points of the schedule, piece ``k`` lasting ``T_k = t_{k+1} -
t_k``. Each piece is written in scaled time ``tau = (t - t_k) / T_k in [0, 1]``:
``p_k(t) = sum_j c_{k,j} tau^j``, so ``d^r p / dt^r = T_k^{-r} d^r p / dtau^r`` and the problem
stays well conditioned whatever the durations.

**Cost.** ``J = sum_k int (d^r p_k / dt^r)^2 dt = sum_k T_k^{1 - 2r} c_k^T G_r c_k`` with
``r = 4`` (snap; 3 for jerk) and the Gram matrix
``G_r[j, l] = j!/(j-r)! l!/(l-r)! / (j + l - 2r + 1)`` of the ``r``-th derivatives on [0, 1].

**Equalities.** Position at every key point at its scheduled time (this carries the
deconfliction over), rest at departure and arrival (velocity, acceleration and jerk zero),
continuity of the first three derivatives at interior key points; a hover piece (two key points
at one place) stays put.

**Closed form.** Without inequalities the problem has a closed form: for degree 7 in endpoint
derivatives (Richter, Bry and Roy), compiled in :mod:`solver.kernels.minsnap`; for any degree
from the KKT system ``[[2H, A^T], [A, 0]] [c; lambda] = [0; b]`` in NumPy, which is also the
kernel's test oracle. It is the fast path whenever its solution already satisfies every
inequality below, and the test oracle of the QP.

**Inequalities** at ``samples_per_piece`` points of every piece (second-order cones where a
norm is bounded): ``|v| <= v_max``, ``|a| <= a_max``; the safe corridor of the piece's segment
``[x_k, x_{k+1}]``: a tube ``|(p - x_k) - ((p - x_k) . u) u| <= R``, ``-R <= (p - x_k) . u <= L_k
+ R``, and one half-space ``n . p >= n . q + c`` per obstacle within reach, where ``q`` is the
obstacle point nearest to the segment and ``n`` the outward normal there: the supporting plane
of a convex obstacle, shifted by the clearance ``c``, so every point of the corridor keeps the
clearance from every obstacle, and the segment itself lies inside. Solved with cvxpy and
Clarabel in the free variables of the endpoint form (:func:`free_map`: every equality holds by
construction) on a working set of the sampled rows (:class:`_QP`).

**Feasibility, verification, repair.** If the limits cannot be met at the scheduled times, all
times are stretched by one common factor (which keeps every pair's relative timing, so the
coordination survives): the least of the grid ``s_0 step^(j/H)`` that every drone meets, found
drone by drone in parallel processes (:class:`_Drones`). The sampled trajectories of all drones
are then verified together; where a piece violates clearance or a limit between its samples, it
gets twice the samples and half the tube; where two drones come too close, their conflict boxes
are rebuilt wider (and those of the pairs that came near) and the schedule is re-solved with
every other passing order kept; a line-of-sight violation raises the time buffer. After
``repair_rounds`` rounds without success the stage fails with the violation table (exit status
3): an unverified trajectory is never handed out.
"""

from __future__ import annotations

import functools
import math
import multiprocessing as mp
import time
import warnings
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.polynomial import polynomial as P
from numpy.typing import NDArray
from scipy import sparse

from .. import bend, dubins
from ..errors import ConfigError, InfeasibleError, RunFailure
from ..flight import evaluate as _evaluate_pieces
from ..flight import fly
from ..flight import sample as _sample_pieces
from ..geometry import convex_argmin_on_segments
from ..kernels.minsnap import endpoint_closed_form
from ..pool import start_pool, stop_pool, worker_died
from ..scenario import Scenario, objective_weights
from ..verify import Motion, Verification, verify
from .conflicts import ConflictSet, widen_pairs
from .paths import PathSet
from .schedule import ScheduleResult, flown_path, plan_schedule

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TrajectoryConfig:
    """Settings of the ``trajectory`` stage."""

    method: Literal["topp", "minsnap"] = "topp"
    """``topp``: fly the schedule's plan, the time-optimal profile along each flight path;
    ``minsnap``: a minimum-snap curve through the timetable's key points (an ablation; the
    settings below up to ``clearance_margin`` are its own)."""
    order: Literal["snap", "jerk"] = "snap"
    """Derivative whose squared integral is minimised."""
    degree: int = 7
    """Polynomial degree per piece (7..15)."""
    samples_per_piece: int = 12
    """Points per piece where limits and corridor are imposed (>= 10)."""
    max_deviation: float = 3.0
    """Tube radius R of the corridor around each segment [m] (> 0)."""
    sample_dt: float = 0.05
    """Spacing of ``samples.csv`` and of the verification samples [s]."""
    repair_rounds: int = 6
    """Verification-and-repair rounds before giving up."""
    stretch_step: float = 1.05
    """Factor by which all times are stretched when the limits cannot be met."""
    max_stretch: float = 4.0
    """Largest total stretch factor."""
    buffer_step: float = 1.0
    """Time buffer added to the schedule when a line-of-sight repair is needed [s]."""
    margin_step: float = 2.0
    """Extra distance, beyond its shortfall, that a pair of drones that came too close gets in
    the separation of its conflict boxes before the schedule is solved again [m]."""
    workers: int = 0
    """Processes for the per-drone problems (0: one per core; 1: here). The results do not
    depend on it."""
    max_piece_time: float = 1.5
    """Pieces longer than this are split by free C^3 joints (better conditioning) [s]."""
    time_weight: float = 0.0
    """Weight rho of a time term: minimise ``J + rho sum_i (arrival_i - departure_i)`` over the
    common stretch as well [m^2 s^-8 for snap]; 0 flies as fast as the limits allow."""
    limit_margin: float = 0.02
    """Speed and acceleration are held this fraction below their limits at the samples, so
    that the curve between samples keeps the limits."""
    clearance_margin: float = 0.0
    """The corridor's obstacle half-spaces keep this much more than the clearance at the
    samples, so that the curve between samples (and the solver's tolerance) keeps it [m]
    (0 leaves curves that touch the clearance to the repair rounds; 0.01 spares those rounds
    but leaves drone D15 of ``benchmarks/inputs/forest_20.yaml`` without a feasible stretch)."""

    bend_evaluations: int = 100
    """Tries of the search for bent routes of fixed-speed drones (:func:`_bent`: a route ridden
    further along its circle so that a holding drone holds less; 0: off)."""

    unhashed = ("workers",)
    """Settings that change how, not what, the stage computes: left out of the input hash."""

    def __post_init__(self) -> None:
        if self.method not in ("topp", "minsnap"):
            raise ConfigError(f"trajectory.method must be topp or minsnap, got {self.method!r}")
        # degree 7 carries position and three derivatives at both ends of a piece, which the
        # constrained problem's free variables are (see free_map)
        if not 7 <= self.degree <= 15:
            raise ConfigError(f"trajectory.degree must be in 7..15, got {self.degree}")
        if not 10 <= self.samples_per_piece <= 200:
            raise ConfigError(
                f"trajectory.samples_per_piece must be in 10..200, got {self.samples_per_piece}"
            )
        if not (self.time_weight >= 0 and math.isfinite(self.time_weight)):
            raise ConfigError(f"trajectory.time_weight must be >= 0, got {self.time_weight}")
        if not 0 <= self.limit_margin < 0.5:
            raise ConfigError(f"trajectory.limit_margin must be in [0, 0.5), got {self.limit_margin}")
        if not 0 <= self.workers <= 256:
            raise ConfigError(f"trajectory.workers must be in 0..256 (0: the cores), got {self.workers}")
        if not (0 <= self.clearance_margin <= 1):
            raise ConfigError(f"trajectory.clearance_margin must be in [0, 1] m, got {self.clearance_margin}")
        for name in ("max_deviation", "sample_dt", "buffer_step", "margin_step", "max_piece_time"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ConfigError(f"trajectory.{name} must be positive, got {value}")
        if not 0 <= self.bend_evaluations <= 10000:
            raise ConfigError(f"trajectory.bend_evaluations must be in 0..10000, got {self.bend_evaluations}")
        if not 0 <= self.repair_rounds <= 20:
            raise ConfigError(f"trajectory.repair_rounds must be in 0..20, got {self.repair_rounds}")
        if not (1 < self.stretch_step <= 2 and 1 <= self.max_stretch <= 100):
            raise ConfigError("trajectory.stretch_step must be in (1, 2] and max_stretch in [1, 100]")


@dataclass(frozen=True)
class DroneTrajectory:
    """Piecewise polynomial of one drone."""

    drone: str
    breaks: FloatArray
    """(n + 1,) [s] piece boundaries (absolute times); departure first, arrival last."""
    coeffs: FloatArray
    """(n, D + 1, 3) coefficients in scaled time: ``p(t) = sum_j c[k, j] tau^j``,
    ``tau = (t - breaks[k]) / (breaks[k + 1] - breaks[k])`` [m]."""
    cost: float
    """Integral of the squared snap (or jerk) [m^2 / s^7 (s^5)] of a minimum-snap curve; NaN
    for a flight whose acceleration jumps (``topp``: its snap is not finite)."""
    method: str
    """``topp`` (the time-optimal flight), ``corners`` (the baseline's, stopping at each
    corner), ``dubins...`` (a fixed-speed drone), or ``closed_form`` / ``qp`` (minimum snap)."""
    solve_time_s: float
    iteration_limits: int = 0
    """Stretches of this drone's search at which Clarabel stopped the full QP at its iteration
    limit, counted as infeasible there (the search went on to a longer stretch; minimum snap
    only, 0 elsewhere)."""

    def __post_init__(self) -> None:
        n = len(self.breaks) - 1
        if n < 1 or self.coeffs.ndim != 3 or self.coeffs.shape[0] != n or self.coeffs.shape[2] != 3:
            raise ValueError("DroneTrajectory: coeffs must be (pieces, degree + 1, 3)")

    def evaluate(self, t: FloatArray, r: int = 0) -> FloatArray:
        """``r``-th time derivative (k, 3) at times (k,) within ``[breaks[0], breaks[-1]]``."""
        return _evaluate_pieces(self.breaks, self.coeffs, t, r)


@dataclass(frozen=True)
class TrajectorySet:
    """Output of the ``trajectory`` stage."""

    drones: tuple[DroneTrajectory, ...]
    stretch: float
    """Common time stretch applied to the schedule (1: none)."""
    buffer: float
    """Schedule time buffer in the end [s]."""
    repair_rounds: int
    """Rounds of repair that were needed (0: verified at once)."""
    verification: Verification
    schedule: ScheduleResult
    """The timetable the trajectories pass through (re-solved if the buffer was raised)."""
    sample_dt: float
    """[s]"""
    widened: tuple[tuple[str, str, float], ...] = ()
    """Drone pairs whose conflict boxes the separation repair rebuilt wider, and by how much
    [m] (``schedule`` avoids the wider boxes)."""

    def samples(self, i: int) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Times (m,), positions, velocities and accelerations (m, 3) of drone i every
        ``sample_dt`` from departure to arrival (both included)."""
        tr = self.drones[i]
        return _sample(tr, self.sample_dt)


def _sample(tr: DroneTrajectory, dt: float):
    return _sample_pieces(tr.breaks, tr.coeffs, dt)


# ----------------------------------------------------------------------------------------------
# Polynomial algebra
# ----------------------------------------------------------------------------------------------


def _falling(j: NDArray[np.int64], r: int) -> FloatArray:
    """``j! / (j - r)!`` (0 where j < r)."""
    out = np.ones(len(j), dtype=float)
    for q in range(r):
        out *= j - q
    return np.where(j >= r, out, 0.0)


def _basis(tau: FloatArray, r: int, degree: int) -> FloatArray:
    """(m, D + 1) rows ``d^r/dtau^r tau^j`` at the given tau."""
    j = np.arange(degree + 1)
    f = _falling(j, r)
    powers = np.where(j >= r, j - r, 0)
    return f[None, :] * np.power(np.asarray(tau, dtype=float)[:, None], powers[None, :])


def gram(r: int, degree: int) -> FloatArray:
    """``G_r[j, l] = int_0^1 (d^r tau^j)(d^r tau^l) dtau`` (D + 1, D + 1)."""
    j = np.arange(degree + 1)
    f = _falling(j, r)
    g = np.zeros((degree + 1, degree + 1))
    for a in range(r, degree + 1):
        for b in range(r, degree + 1):
            g[a, b] = f[a] * f[b] / (a + b - 2 * r + 1)
    return g


@dataclass(frozen=True)
class _Layout:
    """Matrices of one drone's problem (per axis; the three axes share them)."""

    n: int
    N: int
    durations: FloatArray
    hess: FloatArray  # (nN, nN) cost c^T H c, scaled by `scale`
    scale: float
    a_eq: FloatArray  # (rows, nN)
    b_eq: FloatArray  # (rows, 3)
    hover: NDArray[np.bool_]
    points: FloatArray  # (n + 1, 3) knots (the free ones: a reference on the segment)
    fixed: NDArray[np.bool_]  # (n + 1,) knots whose position is prescribed


def _layout(
    points: FloatArray, times: FloatArray, r: int, degree: int, fixed: NDArray[np.bool_] | None = None
) -> _Layout:
    """Cost and equalities of one drone; ``fixed[k]`` false makes knot k a free joint (no
    position prescribed, position continuous) that splits a long piece."""
    n = len(points) - 1
    fixed = np.ones(n + 1, dtype=bool) if fixed is None else fixed
    N = degree + 1
    T = np.diff(times)
    g = gram(r, degree)
    weights = T ** (1 - 2 * r)
    scale = 1.0 / float(np.mean(weights))
    hess = np.zeros((n * N, n * N))
    for k in range(n):
        hess[k * N : (k + 1) * N, k * N : (k + 1) * N] = weights[k] * scale * g
    hover = (np.linalg.norm(np.diff(points, axis=0), axis=1) < 1e-9) & fixed[:-1] & fixed[1:]
    most = n * (N + 1) + 6 + 4 * n
    rows = np.zeros((most, n * N))
    rhs = np.zeros((most, 3))
    count = 0

    def add(coefs: dict[int, FloatArray], value: FloatArray) -> None:
        nonlocal count
        for k, c in coefs.items():
            rows[count, k * N : (k + 1) * N] += c
        rhs[count] = value
        count += 1

    zero = np.zeros(3)
    b0 = {q: _basis(np.array([0.0]), q, degree)[0] for q in range(4)}
    b1 = {q: _basis(np.array([1.0]), q, degree)[0] for q in range(4)}
    for k in range(n):
        if fixed[k]:
            add({k: b0[0]}, points[k])
        if hover[k]:
            for j in range(1, N):
                e = np.zeros(N)
                e[j] = 1.0
                add({k: e}, zero)
        elif fixed[k + 1]:
            add({k: b1[0]}, points[k + 1])
    for q in (1, 2, 3):
        add({0: b0[q]}, zero)
        add({n - 1: b1[q]}, zero)
    for k in range(1, n):
        for q in (0, 1, 2, 3) if not fixed[k] else (1, 2, 3):
            add({k - 1: b1[q] / T[k - 1] ** q, k: -b0[q] / T[k] ** q}, zero)
    points = np.asarray(points, dtype=float)
    return _Layout(n, N, T, hess, scale, rows[:count], rhs[:count], hover, points, fixed)


def closed_form(
    points: FloatArray, times: FloatArray, r: int = 4, degree: int = 7, fixed: NDArray[np.bool_] | None = None
) -> tuple[FloatArray, float]:
    """Unconstrained minimum-snap (``r = 4``) coefficients (n, D + 1, 3) and cost.

    Degree 7 (eight coefficients = position and three derivatives at each end of a piece) uses
    the endpoint-derivative form (:func:`_closed_form_endpoints`); other degrees the KKT system
    ``[[2H, A^T], [A, 0]] [c; lambda] = [0; b]`` (:func:`_closed_form`).
    """
    fixed = np.ones(len(points), dtype=bool) if fixed is None else fixed
    if degree == 7:
        return _closed_form_endpoints(points, times, fixed, r)
    return _closed_form(_layout(points, times, r, degree, fixed))


def _endpoint_maps(r: int) -> tuple[FloatArray, FloatArray]:
    """``M`` (8, 8) from endpoint derivatives in scaled time to the coefficients of a degree-7
    piece, and ``R = M^T G_r M``, the cost matrix in endpoint derivatives."""
    key = r
    if key not in _ENDPOINT_CACHE:
        a = np.vstack(
            [_basis(np.array([0.0]), q, 7) for q in range(4)]
            + [_basis(np.array([1.0]), q, 7) for q in range(4)]
        )
        m = np.linalg.inv(a)
        _ENDPOINT_CACHE[key] = (m, m.T @ gram(r, 7) @ m)
    return _ENDPOINT_CACHE[key]


_ENDPOINT_CACHE: dict[int, tuple[FloatArray, FloatArray]] = {}


def _closed_form_endpoints(
    points: FloatArray, times: FloatArray, fixed: NDArray[np.bool_], r: int = 4
) -> tuple[FloatArray, float]:
    """The degree-7 closed form in endpoint derivatives, compiled
    (:func:`solver.kernels.minsnap.endpoint_closed_form`)."""
    m_map, r_tau = _endpoint_maps(r)
    coeffs, cost = endpoint_closed_form(
        np.ascontiguousarray(points, dtype=float),
        np.ascontiguousarray(times, dtype=float),
        np.ascontiguousarray(fixed, dtype=np.bool_),
        m_map,
        r_tau,
        r,
    )
    return coeffs, float(cost)


def _closed_form(lay: _Layout) -> tuple[FloatArray, float]:
    m = lay.a_eq.shape[0]
    nv = lay.n * lay.N
    kkt = np.zeros((nv + m, nv + m))
    kkt[:nv, :nv] = 2 * lay.hess
    kkt[:nv, nv:] = lay.a_eq.T
    kkt[nv:, :nv] = lay.a_eq
    rhs = np.zeros((nv + m, 3))
    rhs[nv:] = lay.b_eq
    d = np.abs(kkt).max(axis=1)
    d = 1.0 / np.sqrt(np.where(d > 0, d, 1.0))
    scaled = kkt * d[:, None] * d[None, :]
    try:
        sol = d[:, None] * np.linalg.solve(scaled, rhs * d[:, None])
    except np.linalg.LinAlgError:
        sol = d[:, None] * np.linalg.lstsq(scaled, rhs * d[:, None], rcond=None)[0]
    c = sol[: lay.n * lay.N]
    cost = float(np.sum(c * (lay.hess @ c))) / lay.scale
    return c.reshape(lay.n, lay.N, 3), cost


def free_map(lay: _Layout) -> tuple[sparse.csr_matrix, FloatArray]:
    """``G`` (nN, nz) and ``g_0`` (nN, 3) with ``c = G z + g_0`` for every coefficient vector
    that meets the equalities of :func:`_layout`, ``z`` (nz, 3) the free quantities.

    Piece ``k``'s coefficients in scaled time are ``c_k = E^{-1} e_k`` with ``e_k = (p_k, T_k
    v_k, T_k^2 a_k, T_k^3 j_k, p_{k+1}, T_k v_{k+1}, T_k^2 a_{k+1}, T_k^3 j_{k+1}, c_{k,8},
    ..., c_{k,D})`` and ``E`` the rows of position and its first three derivatives at
    ``tau = 0`` and ``1`` plus the unit rows of coefficients 8..D (invertible: the Hermite
    system of degree 7). The free quantities are the positions of free joints, the velocity,
    acceleration and jerk of every knot (in real time, so shared by the pieces that meet there:
    continuity holds by construction) except at departure, arrival and both ends of a hover
    (there they are zero), and the coefficients above degree 7 of every piece but a hover
    (which is the constant). Prescribed positions go into ``g_0``. So every equality of the
    problem holds exactly, with no equality constraint left for the solver.
    """
    n, N = lay.n, lay.N
    D = N - 1
    if D < 7:
        raise ValueError("free_map: degree >= 7")
    e = np.vstack(
        [_basis(np.array([0.0]), q, D) for q in range(4)]
        + [_basis(np.array([1.0]), q, D) for q in range(4)]
        + [np.eye(N)[j : j + 1] for j in range(8, N)]
    )
    inv = np.linalg.inv(e)
    zero = np.zeros(n + 1, dtype=bool)
    zero[[0, n]] = True
    zero[:-1] |= lay.hover
    zero[1:] |= lay.hover
    index: dict[tuple[int, int], int] = {}
    for m in range(n + 1):
        if not lay.fixed[m]:
            index[(m, 0)] = len(index)
        if not zero[m]:
            for q in (1, 2, 3):
                index[(m, q)] = len(index)
    for k in range(n):
        if not lay.hover[k]:
            for j in range(8, N):
                index[(-1 - k, j)] = len(index)
    rows, cols, vals = [], [], []
    g0 = np.zeros((n * N, 3))
    span = np.arange(N)
    T = lay.durations
    # The unknown for derivative q at knot m is tau_m^q d^q p/dt^q, tau_m the shorter duration of
    # the pieces that meet there: its column then carries (T_k / tau_m)^q, near 1, where the raw
    # derivative's would carry T_k^q (1e-5 for a 0.03 s piece, 3 for a 1.5 s one).
    tau = np.minimum(np.r_[T[0], T], np.r_[T, T[-1]])
    for k in range(n):
        block = k * N + span
        for side, m in ((0, k), (1, k + 1)):
            for q in range(4):
                col = inv[:, 4 * side + q]
                if q == 0 and lay.fixed[m]:
                    g0[block] += np.outer(col, lay.points[m])
                elif (m, q) in index:
                    rows.append(block)
                    cols.append(np.full(N, index[(m, q)]))
                    vals.append(col * (T[k] / tau[m]) ** q)
        for j in range(8, N):
            if (-1 - k, j) in index:
                rows.append(block)
                cols.append(np.full(N, index[(-1 - k, j)]))
                vals.append(inv[:, j])
    if rows:
        r, c, v = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
        keep = v != 0
        g = sparse.csr_matrix((v[keep], (r[keep], c[keep])), shape=(n * N, len(index)))
    else:
        g = sparse.csr_matrix((n * N, 0))
    return g, g0


# ----------------------------------------------------------------------------------------------
# Constraints at samples
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Samples:
    piece: NDArray[np.int64]  # (M,)
    sp: sparse.csr_matrix  # (M, nN) position rows
    sv: sparse.csr_matrix  # (M, nN) velocity rows (real time)
    sa: sparse.csr_matrix  # (M, nN) acceleration rows (real time)
    start: FloatArray  # (M, 3) segment start of the row's piece
    axis: FloatArray  # (M, 3) unit direction (0 for hover)
    length: FloatArray  # (M,)
    radius: FloatArray  # (M,)
    half_rows: NDArray[np.int64]  # (K,) sample row of each half-space
    half_normal: FloatArray  # (K, 3)
    half_offset: FloatArray  # (K,) n . p >= offset


def corridor_halfspaces(
    scenario: Scenario, points: FloatArray, reach: float, margin: float = 0.0
) -> list[tuple[FloatArray, FloatArray]]:
    """Per segment ``[points[k], points[k + 1]]``: the half-spaces ``n . p >= b`` (normals (h, 3),
    offsets (h,)) of the obstacles within ``reach`` of it.

    For a convex obstacle and its point ``q`` nearest to the segment, the plane through ``q``
    normal to ``p_s - q`` (``p_s`` the segment's nearest point) supports the obstacle and has
    the whole segment on its far side; shifted by the clearance ``c`` (plus ``margin``) it
    bounds a region every point of which keeps ``c`` from that obstacle.
    """
    a, e = points[:-1], points[1:]
    out: list[tuple[list, list]] = [([], []) for _ in range(len(a))]
    c = scenario.obstacle_clearance + margin
    lo_seg, hi_seg = np.minimum(a, e), np.maximum(a, e)
    for obs in scenario.obstacles:
        lo, hi = obs.aabb()
        near = np.all((hi_seg >= lo - reach) & (lo_seg <= hi + reach), axis=1)
        if not near.any():
            continue
        idx = np.flatnonzero(near)
        dist, t = convex_argmin_on_segments(obs.signed_distance, a[idx], e[idx])
        ps = a[idx] + t[:, None] * (e[idx] - a[idx])
        q = obs.closest_point(ps)
        normal = ps - q
        length = np.linalg.norm(normal, axis=1)
        for row, k in enumerate(idx):
            if dist[row] > reach or length[row] <= 0:
                continue
            nrm = normal[row] / length[row]
            out[k][0].append(nrm)
            out[k][1].append(float(nrm @ q[row]) + c)
    return [(np.array(ns).reshape(-1, 3), np.array(bs)) for ns, bs in out]


def _samples(
    lay: _Layout,
    segments: FloatArray,
    halfspaces: list[tuple[FloatArray, FloatArray]],
    per_piece: NDArray[np.int64],
    radius: FloatArray,
) -> _Samples:
    """Sample rows of every piece; ``segments`` (n, 2, 3) is the timetable segment each piece
    lies on (a long segment may carry several pieces) and ``halfspaces`` its corridor planes."""
    n, N = lay.n, lay.N
    degree = N - 1
    pieces, starts, axes, lengths, rads = [], [], [], [], []
    blocks: dict[int, list[FloatArray]] = {0: [], 1: [], 2: []}
    h_rows, h_norm, h_off = [], [], []
    row0 = 0
    for k in range(n):
        m = int(per_piece[k])
        tau = np.linspace(0.0, 1.0, m)
        for q in (0, 1, 2):
            blocks[q].append(_basis(tau, q, degree) / lay.durations[k] ** q)
        a, e = segments[k, 0], segments[k, 1]
        seg = e - a
        L = float(np.linalg.norm(seg))
        u = seg / L if L > 0 else np.zeros(3)
        pieces.append(np.full(m, k))
        starts.append(np.tile(a, (m, 1)))
        axes.append(np.tile(u, (m, 1)))
        lengths.append(np.full(m, L))
        rads.append(np.full(m, radius[k]))
        normals, offsets = halfspaces[k]
        for normal, offset in zip(normals, offsets):
            h_rows.append(np.arange(row0, row0 + m))
            h_norm.append(np.tile(normal, (m, 1)))
            h_off.append(np.full(m, offset))
        row0 += m
    cat = np.concatenate
    piece = cat(pieces)
    # row r of piece k touches only that piece's N coefficients: columns k N .. k N + N - 1
    cols = (piece[:, None] * N + np.arange(N)[None, :]).ravel()
    rows = np.repeat(np.arange(row0), N)

    def matrix(q: int) -> sparse.csr_matrix:
        return sparse.csr_matrix((np.vstack(blocks[q]).ravel(), (rows, cols)), shape=(row0, n * N))

    return _Samples(
        piece=piece,
        sp=matrix(0),
        sv=matrix(1),
        sa=matrix(2),
        start=np.vstack(starts),
        axis=np.vstack(axes),
        length=cat(lengths),
        radius=cat(rads),
        half_rows=cat(h_rows) if h_rows else np.zeros(0, dtype=np.int64),
        half_normal=np.vstack(h_norm) if h_norm else np.zeros((0, 3)),
        half_offset=cat(h_off) if h_off else np.zeros(0),
    )


FAMILIES = ("v", "a", "tube", "along", "bounds", "half")
"""Kinds of sampled inequality: speed, acceleration, tube, the tube's end caps, world bounds
(one row per sample) and obstacle half-spaces (one row per half-space and sample)."""


def _excess(
    scenario: Scenario, smp: _Samples, c: FloatArray, v_lim: float, a_lim: float, alpha: float = 1.0
) -> dict[str, FloatArray]:
    """By how much coefficients (nN, 3) exceed each sampled inequality (positive: violated),
    per family of :data:`FAMILIES`, with every duration stretched by ``alpha``: ``|v| - v_lim``,
    ``|a| - a_lim``, ``|perp| - R``, ``max(-R - along, along - L - R)``, the largest excess over
    the world bounds, ``offset - n . p`` [m/s, m/s^2, m]."""
    P, V, A = smp.sp @ c, smp.sv @ c / alpha, smp.sa @ c / alpha**2
    D = P - smp.start
    along = np.einsum("ij,ij->i", D, smp.axis)
    perp = D - along[:, None] * smp.axis
    lo, hi = scenario.bounds_min, scenario.bounds_max
    return {
        "v": np.linalg.norm(V, axis=1) - v_lim,
        "a": np.linalg.norm(A, axis=1) - a_lim,
        "tube": np.linalg.norm(perp, axis=1) - smp.radius,
        "along": np.maximum(-smp.radius - along, along - smp.length - smp.radius),
        "bounds": np.maximum(lo - P, P - hi).max(axis=1),
        "half": smp.half_offset - np.einsum("ij,ij->i", P[smp.half_rows], smp.half_normal)
        if len(smp.half_rows)
        else np.zeros(0),
    }


def _satisfies(
    scenario: Scenario,
    drone,
    smp: _Samples,
    c: FloatArray,
    keep: float,
    alpha: float = 1.0,
    tol: float = 1e-7,
) -> bool:
    """Whether coefficients (nN, 3) meet every sampled inequality (limits scaled by ``keep``) when
    every duration is stretched by ``alpha``."""
    excess = _excess(scenario, smp, c, keep * drone.v_max, keep * drone.a_max, alpha)
    return all(not np.any(e > tol) for e in excess.values())


COST_SPREAD = 1e8
"""Largest ratio of two pieces' cost weights ``w_k = T_k^(1 - 2r)`` in the conic program."""


def _cost_factor(lay: _Layout, spread: float | None = None) -> FloatArray:
    """``F`` with ``F^T F = H``: per piece ``sqrt(w_k) chol(G_r[r:, r:])^T`` on coefficients r..D
    (the lower ones do not enter the cost).

    A weight below ``max_k w_k / spread`` is raised to it. With ``r = 4`` the weights go as
    ``T^-7``: a 0.02 s piece beside a 1.5 s one is 10^13 times heavier, and Clarabel then fails
    on problems that are feasible. Raising the lightest weights changes the objective only on
    the long pieces of such plans (a little more snap is charged there); the constraints and the
    verification are untouched, and without such a spread ``F^T F = H`` exactly.
    """
    spread = COST_SPREAD if spread is None else spread
    r = lay.N - int(np.count_nonzero(np.abs(np.diag(lay.hess[: lay.N, : lay.N])) > 0))
    lead = np.array([lay.hess[k * lay.N + r, k * lay.N + r] for k in range(lay.n)])
    floor = lead.max() / spread
    blocks = []
    for k in range(lay.n):
        sl = slice(k * lay.N + r, (k + 1) * lay.N)
        g = lay.hess[sl, sl] * (max(lead[k], floor) / lead[k] if lead[k] > 0 else 1.0)
        f = np.zeros((lay.N - r, lay.n * lay.N))
        f[:, sl] = np.linalg.cholesky(g).T
        blocks.append(f)
    return np.vstack(blocks)


class _NeedsStretch(Exception):
    """The limits cannot be met at these times: more time is needed."""


class _QP:
    """The constrained problem of one drone in cvxpy, solved by Clarabel on a working set.

    **Variables.** The free quantities ``z`` of :func:`free_map` (``c = G z + g_0``), so the
    equalities (key points, rest, continuity, hovers) hold by construction and the solver sees
    only the cost and the sampled inequalities: about a third of the unknowns of the
    coefficients, and no equality rows.

    **Working set.** Most sampled inequalities are slack at the optimum (a drone is at its
    speed limit on a few legs and near the tube's wall at a few corners), and Clarabel's time
    grows with every cone. So the problem is solved with a working set ``W`` of the sampled
    rows: those where the closed form ``c_0`` exceeds the inequality or comes within a band of
    it; then every row is checked at the solution, the violated ones (and those within the band)
    join ``W``, and it is solved again, until none is violated. The problem on ``W`` is a
    relaxation of the full one, so (i) a solution that meets every row is the full problem's
    optimum (the cost is strictly convex in ``z``, so the optimum is unique) and (ii) a working
    set found infeasible proves the full problem infeasible. Each solve starts from the same
    working set, so its result depends on its limits alone.
    """

    MAX_ROUNDS = 60
    """Working-set rounds before the full problem is solved instead (:meth:`_full`)."""
    OPTIONS: dict = {}
    """Clarabel settings."""

    def __init__(
        self, scenario: Scenario, lay: _Layout, smp: _Samples, reference: FloatArray | None = None
    ) -> None:
        import cvxpy as cp

        self.cp = cp
        self.scenario, self.lay, self.smp = scenario, lay, smp
        g, g0 = free_map(lay)
        self.g, self.g0 = g, g0
        factor = sparse.csr_matrix(_cost_factor(lay))
        self.cost_map, self.cost_offset = factor @ g, factor @ g0
        # sampled rows as affine maps of z: position, velocity, acceleration
        self.maps = {q: (m @ g, m @ g0) for q, m in ((0, smp.sp), (1, smp.sv), (2, smp.sa))}
        # The sampled derivative rows carry 1 / T_k and 1 / T_k^2: a 0.05 s piece beside a 30 s one
        # spans six orders of magnitude, which Clarabel cannot always handle (it called feasible
        # problems infeasible). Each row is scaled to unit size, and its limit with it.
        self.norms = {}
        for q in (1, 2):
            m = self.maps[q][0]
            nrm = abs(m).max(axis=1).toarray().ravel() if m.shape[1] else np.zeros(m.shape[0])
            self.norms[q] = np.where(nrm > 0, nrm, 1.0)
        self.v_lim = cp.Parameter(nonneg=True)
        self.a_lim = cp.Parameter(nonneg=True)
        M, K = smp.sp.shape[0], len(smp.half_rows)
        self.active = {f: np.zeros(K if f == "half" else M, dtype=bool) for f in FAMILIES}
        self.reference = reference
        self.problem = None
        self.Z = None
        self.rounds = 0
        """Working-set rounds of the last solve."""
        self.fallbacks = 0
        """Solves that took every row (Clarabel failed on a working set)."""
        self.iteration_limits = 0
        """Full solves that Clarabel stopped at its iteration limit (counted as infeasible)."""

    def _scale(self, v_lim: float, a_lim: float) -> dict[str, FloatArray | float]:
        smp = self.smp
        return {"v": v_lim, "a": a_lim, "tube": smp.radius, "along": smp.radius, "bounds": 1.0, "half": 1.0}

    def _grow(self, c: FloatArray, v_lim: float, a_lim: float, tol: float) -> bool:
        """Add to the working set, per family and polynomial piece, the row that ``c`` violates
        most (beyond ``tol``); whether any row was added.

        One row per piece and round: a closed form far outside its corridor violates hundreds
        of rows of which a handful bind at the optimum, and the next solution, pulled in by the
        worst ones, no longer violates most of the others."""
        excess = _excess(self.scenario, self.smp, c, v_lim, a_lim)
        scale = self._scale(v_lim, a_lim)
        added = False
        for f in FAMILIES:
            e = excess[f]
            bad = np.flatnonzero((e > tol * np.maximum(np.asarray(scale[f]), 1.0)) & ~self.active[f])
            if not len(bad):
                continue
            piece = self.smp.piece[self.smp.half_rows[bad]] if f == "half" else self.smp.piece[bad]
            order = np.lexsort((-e[bad], piece))  # by piece, worst first
            first = np.r_[True, piece[order][1:] != piece[order][:-1]]
            self.active[f][bad[order][first]] = True
            self.problem = None
            added = True
        return added

    def _build(self) -> None:
        cp, smp = self.cp, self.smp
        nz = self.g.shape[1]
        Z = cp.Variable((nz, 3))

        def rows(q: int, idx):
            m, off = self.maps[q]
            return m[idx] @ Z + off[idx]

        cons = []
        act = {f: np.flatnonzero(self.active[f]) for f in FAMILIES}
        for f, q, lim in (("v", 1, self.v_lim), ("a", 2, self.a_lim)):
            idx = act[f]
            if len(idx):
                w = 1.0 / self.norms[q][idx]
                m, off = self.maps[q]
                scaled = (sparse.diags(w) @ m[idx]) @ Z + off[idx] * w[:, None]
                cons.append(cp.norm(scaled, 2, axis=1) <= lim * w)
        for f in ("tube", "along"):
            idx = act[f]
            if not len(idx):
                continue
            D = rows(0, idx) - smp.start[idx]
            u = smp.axis[idx]
            along = cp.sum(cp.multiply(D, u), axis=1)
            if f == "tube":
                perp = D - cp.multiply(cp.reshape(along, (len(idx), 1), order="C"), u)
                cons.append(cp.norm(perp, 2, axis=1) <= smp.radius[idx])
            else:
                cons += [along >= -smp.radius[idx], along <= smp.length[idx] + smp.radius[idx]]
        if len(act["bounds"]):
            P = rows(0, act["bounds"])
            m = len(act["bounds"])
            cons += [
                P >= np.tile(self.scenario.bounds_min, (m, 1)),
                P <= np.tile(self.scenario.bounds_max, (m, 1)),
            ]
        if len(act["half"]):
            idx = act["half"]
            P = rows(0, smp.half_rows[idx])
            cons.append(cp.sum(cp.multiply(P, smp.half_normal[idx]), axis=1) >= smp.half_offset[idx])
        self.Z = Z
        # |F c|^2 with the factor (not F^T F, whose condition number is the square of F's)
        cost = cp.sum_squares(self.cost_map @ Z + self.cost_offset)
        self.problem = cp.Problem(cp.Minimize(cost), cons)

    def solve(self, drone_id: str, v_lim: float, a_lim: float, tol: float = 1e-7) -> FloatArray | None:
        """Coefficients (nN, 3), or None when the limits cannot be met."""
        cp = self.cp
        self.v_lim.value = v_lim
        self.a_lim.value = a_lim
        if self.g.shape[1] == 0:  # nothing free (one rest-to-rest piece of degree 7): c = g_0
            excess = _excess(self.scenario, self.smp, self.g0, v_lim, a_lim)
            return self.g0 if all(not np.any(e > tol) for e in excess.values()) else None
        # every solve starts from the same working set, so that its result is a function of the
        # limits alone (not of the stretches tried before)
        for f in FAMILIES:
            self.active[f][:] = False
        self.problem = None
        if self.reference is not None:
            self._grow(self.reference, v_lim, a_lim, tol)
        for rounds in range(1, self.MAX_ROUNDS + 1):
            self.rounds = rounds
            if self.problem is None:
                self._build()
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", UserWarning)  # "may be inaccurate": checked below
                    self.problem.solve(solver=cp.CLARABEL, **self.OPTIONS)
                status = self.problem.status
            except cp.error.SolverError:
                status = "solver_error"
            if status == "infeasible":
                return None  # a working set is a relaxation: its certificate covers the full problem
            if status not in ("optimal", "optimal_inaccurate") or self.Z.value is None:
                # Clarabel stops without a certificate (or runs out of iterations) now and then
                # on a working set: the full problem decides.
                return self._full(drone_id, v_lim, a_lim, status)
            c = self.g @ np.asarray(self.Z.value) + self.g0
            if self._inaccurate(c, v_lim, a_lim):
                return self._full(drone_id, v_lim, a_lim, status)
            if not self._grow(c, v_lim, a_lim, tol):
                return c
        return self._full(drone_id, v_lim, a_lim, "rounds")

    def _inaccurate(self, c: FloatArray, v_lim: float, a_lim: float, tol: float = 1e-6) -> bool:
        """Whether ``c`` breaks a row of the working set beyond ``tol`` (relative): an answer
        Clarabel called optimal that is not."""
        excess = _excess(self.scenario, self.smp, c, v_lim, a_lim)
        scale = self._scale(v_lim, a_lim)
        for f in FAMILIES:
            limit = tol * np.maximum(np.broadcast_to(np.asarray(scale[f], dtype=float), excess[f].shape), 1.0)
            if np.any((excess[f] > limit) & self.active[f]):
                return True
        return False

    def _full(self, drone_id: str, v_lim: float, a_lim: float, why: str) -> FloatArray | None:
        """Every sampled row, in the polynomial coefficients with the equalities as constraints
        (the formulation before the free variables, slower but the one Clarabel solves most
        reliably with every row); the solution is projected onto the equalities. None when
        Clarabel finds it infeasible or reaches its iteration limit (at the edge of feasibility,
        where a little more time is what helps).

        Raises
        ------
        RunFailure
            When Clarabel fails (an exception, or a status that is neither a solution, nor
            infeasibility, nor the iteration limit)."""
        cp, lay, smp = self.cp, self.lay, self.smp
        self.fallbacks += 1
        for f in FAMILIES:
            self.active[f][:] = True
        C = cp.Variable((lay.n * lay.N, 3))
        norms = np.abs(lay.a_eq).max(axis=1)
        a_eq, b_eq = lay.a_eq / norms[:, None], lay.b_eq / norms[:, None]
        P = smp.sp @ C
        M = P.shape[0]
        D = P - smp.start
        along = cp.sum(cp.multiply(D, smp.axis), axis=1)
        perp = D - cp.multiply(cp.reshape(along, (M, 1), order="C"), smp.axis)
        nv = abs(smp.sv).max(axis=1).toarray().ravel()
        na = abs(smp.sa).max(axis=1).toarray().ravel()
        nv, na = np.where(nv > 0, nv, 1.0), np.where(na > 0, na, 1.0)
        cons = [
            a_eq @ C == b_eq,
            cp.norm(sparse.diags(1.0 / nv) @ smp.sv @ C, 2, axis=1) <= v_lim / nv,
            cp.norm(sparse.diags(1.0 / na) @ smp.sa @ C, 2, axis=1) <= a_lim / na,
            cp.norm(perp, 2, axis=1) <= smp.radius,
            along >= -smp.radius,
            along <= smp.length + smp.radius,
            P >= np.tile(self.scenario.bounds_min, (M, 1)),
            P <= np.tile(self.scenario.bounds_max, (M, 1)),
        ]
        if len(smp.half_rows):
            cons.append(cp.sum(cp.multiply(P[smp.half_rows, :], smp.half_normal), axis=1) >= smp.half_offset)
        problem = cp.Problem(cp.Minimize(cp.sum_squares(_cost_factor(lay) @ C)), cons)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError as exc:
            raise RunFailure(f"drone {drone_id}: Clarabel failed on the trajectory QP ({exc})") from None
        # an iteration limit at the edge of feasibility counts as infeasible at this stretch:
        # the search moves on to a longer one (docs/stages/trajectory.md)
        if problem.status == "user_limit":
            self.iteration_limits += 1  # recorded with the trajectory (DroneTrajectory.iteration_limits)
            return None
        if problem.status in ("infeasible", "infeasible_inaccurate"):
            return None
        if problem.status not in ("optimal", "optimal_inaccurate") or C.value is None:
            raise RunFailure(
                f"drone {drone_id}: Clarabel ended the trajectory QP with status {problem.status} "
                f"(after {why} on its working set), neither a solution nor a proof that none exists"
            )
        c = np.asarray(C.value)
        return c - np.linalg.lstsq(a_eq, a_eq @ c - b_eq, rcond=None)[0]


def _solve_qp(scenario: Scenario, drone, lay: _Layout, smp: _Samples, keep: float) -> FloatArray:
    """The constrained problem at the base times (a one-off :class:`_QP`)."""
    c = _QP(scenario, lay, smp).solve(drone.id, keep * drone.v_max, keep * drone.a_max)
    if c is None:
        raise _NeedsStretch
    return c


def _split(points: FloatArray, times: FloatArray, max_time: float):
    """Knots of the polynomial: the key points, plus free joints that cut every piece longer than
    ``max_time`` into equal parts (better conditioning; the unconstrained optimum is unchanged,
    since a C^3 joint without a prescribed position only enlarges the spline space).

    Returns knots (m, 3) (free ones on the segment, for reference), their times (m,), the
    fixed mask (m,), the timetable segment of each piece (m - 1, 2, 3) and its index (m - 1,).
    """
    knots, ktimes, fixed, segments, parent = [points[0]], [times[0]], [True], [], []
    for k in range(len(points) - 1):
        T = times[k + 1] - times[k]
        parts = max(1, int(math.ceil(T / max_time - 1e-9)))
        for q in range(1, parts + 1):
            f = q / parts
            knots.append(points[k] + f * (points[k + 1] - points[k]))
            ktimes.append(times[k] + f * T)
            fixed.append(q == parts)
            segments.append((points[k], points[k + 1]))
            parent.append(k)
        ktimes[-1] = times[k + 1]
        knots[-1] = points[k + 1]
    return (
        np.array(knots),
        np.array(ktimes),
        np.array(fixed),
        np.array(segments, dtype=float).reshape(-1, 2, 3),
        np.array(parent, dtype=np.int64),
    )


class _DroneProblem:
    """One drone's problem at its base (unstretched) times, for any common stretch ``alpha``.

    With pieces in scaled time, stretching every duration by ``alpha`` leaves the equalities as
    they are (positions do not involve time; the derivative rows are zero on the right), scales
    the cost by the constant ``alpha^(1 - 2r)``, and divides the sampled velocities by ``alpha``
    and accelerations by ``alpha^2``. So the same coefficients serve, and the coefficients for
    stretch ``alpha`` solve the base problem with the limits ``alpha v_max`` and
    ``alpha^2 a_max``: the closed form is computed once (the QP is rebuilt at each solve,
    :meth:`_QP.solve`).
    """

    def __init__(
        self,
        scenario: Scenario,
        i: int,
        points: FloatArray,
        times: FloatArray,
        cfg: TrajectoryConfig,
        per_piece: NDArray[np.int64],
        radius: FloatArray,
        halfspaces: list[tuple[FloatArray, FloatArray]],
    ) -> None:
        self.scenario = scenario
        self.drone = scenario.drones[i]
        self.r = 4 if cfg.order == "snap" else 3
        self.keep = 1.0 - cfg.limit_margin
        t0 = time.perf_counter()
        knots, self.ktimes, fixed, segments, parent = _split(points, times, cfg.max_piece_time)
        self.lay = _layout(knots, self.ktimes, self.r, cfg.degree, fixed)
        coeffs, _ = (
            _closed_form_endpoints(knots, self.ktimes, fixed, self.r)
            if cfg.degree == 7
            else _closed_form(self.lay)
        )
        self.closed = coeffs.reshape(self.lay.n * self.lay.N, 3)
        # at least 10 samples on every polynomial piece, and each timetable piece keeps at least
        # its own sample count, shared by its parts
        parts = np.bincount(parent, minlength=len(per_piece))
        sub = np.maximum(10, np.ceil(per_piece[parent] / parts[parent]).astype(np.int64) + 1)
        self.smp = _samples(self.lay, segments, [halfspaces[k] for k in parent], sub, radius[parent])
        self.qp: _QP | None = None
        self.setup_s = time.perf_counter() - t0

    def estimate(self) -> float:
        """The stretch at which the closed form meets the speed and acceleration limits:
        ``max(|v| / v_lim, sqrt(|a| / a_lim))`` over the samples (at that stretch the velocities
        scale by ``1/alpha`` and the accelerations by ``1/alpha^2``). It ignores the corridor, so
        it only ranks the drones by the time they need."""
        d = self.drone
        v = np.linalg.norm(self.smp.sv @ self.closed, axis=1).max(initial=0.0)
        a = np.linalg.norm(self.smp.sa @ self.closed, axis=1).max(initial=0.0)
        return float(max(v / (self.keep * d.v_max), math.sqrt(a / (self.keep * d.a_max)), 1e-9))

    def solve(self, alpha: float) -> DroneTrajectory | None:
        """The trajectory with every time stretched by ``alpha``, or None if the limits cannot
        be met."""
        t0 = time.perf_counter()
        d = self.drone
        method = "closed_form"
        flat = self.closed
        if not _satisfies(self.scenario, d, self.smp, flat, self.keep, alpha):
            if self.qp is None:
                self.qp = _QP(self.scenario, self.lay, self.smp, self.closed)
            flat = self.qp.solve(d.id, self.keep * d.v_max * alpha, self.keep * d.a_max * alpha**2)
            if flat is None:
                return None
            method = "qp"
        lay = self.lay
        cost = float(np.sum(flat * (lay.hess @ flat))) / lay.scale * alpha ** (1 - 2 * self.r)
        return DroneTrajectory(
            drone=d.id,
            breaks=alpha * self.ktimes,
            coeffs=flat.reshape(lay.n, lay.N, 3),
            cost=cost,
            method=method,
            solve_time_s=self.setup_s + time.perf_counter() - t0,
            iteration_limits=self.qp.iteration_limits if self.qp is not None else 0,
        )


# ----------------------------------------------------------------------------------------------
# The stage
# ----------------------------------------------------------------------------------------------


def plan_trajectories(
    scenario: Scenario,
    paths: PathSet,
    conflicts: ConflictSet,
    schedule: ScheduleResult,
    cfg: TrajectoryConfig,
    progress=None,
) -> TrajectorySet:
    """Verified minimum-snap trajectories of all drones (see the module docstring).

    Raises
    ------
    InfeasibleError
        When the limits cannot be met even stretched by ``max_stretch``, or verification still
        fails after ``repair_rounds`` rounds; the message carries the remaining violations.
    RunFailure
        When Clarabel fails (neither a solution nor a certificate), or a worker process dies.
    """
    if cfg.method == "topp" and schedule.plans:
        return _plan_flights(scenario, paths, conflicts, schedule, cfg, progress)
    with _Drones(scenario, cfg, progress) as drones:
        return _plan(scenario, paths, conflicts, schedule, cfg, drones)


def flown(scenario: Scenario, paths: PathSet, sched: ScheduleResult, i: int) -> DroneTrajectory:
    """Multirotor ``i``'s trajectory: its plan flown along its path (:func:`solver.flight.fly`)."""
    d = scenario.drones[i]
    plan = sched.plans[i]
    t0 = time.perf_counter()
    path = flown_path(paths, i, int(sched.routes[i]), plan.corners)
    prof = plan.profile(path)
    breaks, coeffs = fly(path, prof, plan.departure)
    method = "corners" if plan.corners else "topp"
    return DroneTrajectory(d.id, breaks, coeffs, math.nan, method, time.perf_counter() - t0)


def _plan_flights(scenario, paths, conflicts, schedule, cfg, progress) -> TrajectorySet:
    """The ``topp`` method (see the module docstring): fly, verify, and where two drones still
    come too close, widen their boxes and solve the schedule again."""
    sched = schedule
    fixed = [i for i, d in enumerate(scenario.drones) if d.fixed_speed]
    option = dict.fromkeys(fixed, 0)
    widened: dict[tuple[int, int], float] = {}
    boxes = conflicts
    n = len(scenario.drones)
    last: Verification | None = None
    rounds = 0
    for rounds in range(cfg.repair_rounds + 1):
        trajs: list[DroneTrajectory | None] = []
        holds = {}
        for i in range(n):
            if i in option:
                tr, holds[i] = _fixed_speed(scenario, sched, i, option)
            else:
                tr = flown(scenario, paths, sched, i)
            trajs.append(tr)
            if progress is not None:
                progress(i + 1, n)
        check = _verify_all(scenario, trajs, cfg.sample_dt, near=cfg.margin_step)
        if check.ok:
            trajs, sched, check = _settled(scenario, sched, trajs, option, check, cfg)
            return _verified(scenario, trajs, 1.0, sched, rounds, check, widened, cfg)
        last = check
        index = {d.id: k for k, d in enumerate(scenario.drones)}
        moved = _next_holding_patterns(check, holds, option, index)
        if moved:
            continue
        kinds = {row[0] for row in check.violations}
        if not kinds & {"separation", "line_of_sight"}:
            break  # a limit or the clearance: nothing a new timetable changes
        sched, boxes = _resolve(scenario, paths, conflicts, boxes, sched, check, widened, cfg, index)
    assert last is not None
    raise _unverified(last, rounds)


def _next_holding_patterns(check: Verification, holds: dict, option: dict, index: dict) -> set:
    """A violation during a fixed-speed drone's hold: that drone flies its next holding pattern."""
    moved = set()
    for _kind, drone, other, t, *_ in check.violations:
        for name in (drone, other):
            i = index.get(name)
            start, end = holds.get(i, (0.0, 0.0))
            if i not in moved and start < end and start <= t <= end:
                option[i] += 1
                moved.add(i)
    return moved


def _resolve(scenario, paths, conflicts, boxes, sched, check, widened, cfg, index):
    """The schedule solved again after a pairwise violation: the pairs that came too close get
    boxes wider by their shortfall plus ``margin_step`` (and those that came within
    ``margin_step`` of the separation, by what they lack of it); a line-of-sight violation raises
    the time buffer by ``buffer_step``. Only the widened pairs' passing orders are decided again,
    so the drones away from the trouble keep their timetables. Returns the new schedule and its
    boxes; ``widened`` is updated."""
    new_cfg, new_boxes, orders = _widened(
        scenario, paths, conflicts, boxes, sched, check, widened, cfg, index
    )
    try:
        new = plan_schedule(scenario, paths, new_boxes, new_cfg, orders)
    except InfeasibleError:
        if orders is None:
            raise
        new = plan_schedule(scenario, paths, new_boxes, new_cfg)  # the kept orders block it
    return new, new_boxes


def _widened(scenario, paths, conflicts, boxes, sched, check, widened, cfg, index):
    """The settings, boxes and kept passing orders of a schedule solved again after a pairwise
    violation (see :func:`_resolve`); ``widened`` is updated."""
    kinds = {row[0] for row in check.violations}
    short: dict[tuple[int, int], float] = {}
    if "separation" in kinds:
        for drone, other, dist in check.close_pairs:
            key = tuple(sorted((index[drone], index[other])))
            short[key] = scenario.separation - dist
    for key, gap in short.items():
        widened[key] = widened.get(key, 0.0) + max(gap + cfg.margin_step, 0.0)
    buffer = sched.config.buffer + (cfg.buffer_step if "line_of_sight" in kinds else 0.0)
    new_cfg = replace(sched.config, buffer=buffer, compare=False)
    new_boxes = widen_pairs(scenario, paths, conflicts, widened) if widened else conflicts
    # only the widened pairs' passing orders are decided again: every other box keeps its order,
    # so the drones away from the trouble keep their timetables (and trajectories)
    orders = _kept_orders(boxes, sched.box_first, new_boxes, set(short)) if short else None
    return new_cfg, new_boxes, orders


def _verified(scenario, trajs, stretch: float, sched, rounds: int, check, widened, cfg) -> TrajectorySet:
    """The stage's result once ``check`` passed; ``widened`` maps index pairs to their extra [m]."""
    ids = scenario.drone_ids
    return TrajectorySet(
        tuple(trajs), stretch, sched.config.buffer, rounds, check, sched, cfg.sample_dt,
        widened=tuple((ids[i], ids[j], e) for (i, j), e in sorted(widened.items())),
    )


def _unverified(last: Verification, rounds: int) -> InfeasibleError:
    rows = "; ".join(
        f"{kind} {drone}{'/' + other if other else ''} at {t:.2f} s: {value:.3f} vs {limit:.3f}"
        for kind, drone, other, t, _x, _y, _z, value, limit in last.violations[:5]
    )
    return InfeasibleError(
        f"trajectories still fail verification after {rounds} repair rounds "
        f"({len(last.violations)} violations): {rows}",
        "unverified",
    )


ARC_SAGITTA = 0.01
"""Largest sagitta [m] of the chords between the key points that ``minsnap`` adds on arcs."""


def dense_on_arcs(paths: PathSet, sched: ScheduleResult) -> ScheduleResult:
    """``sched`` with key points added along the arcs of each multirotor's flight, at the times
    its plan passes them, so that each chord between key points stays within ``ARC_SAGITTA`` of
    the arc (the minimum-snap corridor is built around the chords)."""
    if not sched.plans:
        return sched
    tt = sched.timetable
    ss, ts, ps = list(tt.s), list(tt.t), list(tt.points)
    for i, plan in enumerate(sched.plans):
        if plan is None or plan.corners:
            continue
        path = flown_path(paths, i, int(sched.routes[i]), plan.corners)
        _, sigma, _ = path.chords(ARC_SAGITTA)
        extra = sigma[~np.isin(np.round(sigma, 9), np.round(tt.s[i], 9))]
        if not len(extra):
            continue
        prof = plan.profile(path)
        s_all = np.concatenate([tt.s[i], extra])
        t_all = np.concatenate([tt.t[i], plan.departure + prof.time(extra)])
        order = np.lexsort((s_all, t_all))
        ss[i], ts[i] = s_all[order], t_all[order]
        ps[i] = np.concatenate([tt.points[i], path.position(extra)])[order]
    return replace(sched, timetable=replace(tt, s=tuple(ss), t=tuple(ts), points=tuple(ps)))


def _plan(scenario, paths, conflicts, schedule, cfg, drones: _Drones) -> TrajectorySet:
    sched = dense_on_arcs(paths, schedule)
    stretch = 1.0
    per_piece = [np.full(len(t) - 1, cfg.samples_per_piece) for t in sched.timetable.t]
    radius = [np.full(len(t) - 1, cfg.max_deviation) for t in sched.timetable.t]
    last: Verification | None = None
    fixed = [i for i, d in enumerate(scenario.drones) if d.fixed_speed]
    option = dict.fromkeys(fixed, 0)  # which holding pattern each fixed-speed drone flies
    widened: dict[tuple[int, int], float] = {}  # extra separation of the pairs that came too close
    boxes = conflicts  # the boxes the current schedule keeps out of
    for rounds in range(cfg.repair_rounds + 1):
        trajs, stretch = drones.solve_all(sched, per_piece, radius, stretch)
        if cfg.time_weight > 0:
            better = _time_term_stretch(sched, stretch, cfg)
            if better > stretch * 1.001:
                trajs, stretch = drones.solve_all(sched, per_piece, radius, better)
        holds = {}
        for i in fixed:
            trajs[i], holds[i] = _fixed_speed(scenario, sched, i, option)
        check = _verify_all(scenario, trajs, cfg.sample_dt, near=cfg.margin_step)
        if check.ok:
            trajs, sched, check = _settled(scenario, sched, trajs, option, check, cfg)
            return _verified(scenario, trajs, stretch, sched, rounds, check, widened, cfg)
        last = check
        index = {d.id: k for k, d in enumerate(scenario.drones)}
        # a violation during a fixed-speed drone's hold: fly the next holding pattern
        moved = _next_holding_patterns(check, holds, option, index)
        if moved:
            continue
        kinds = {row[0] for row in check.violations}
        pairwise = bool(kinds & {"separation", "line_of_sight"})
        if not pairwise and all(index[row[1]] in option for row in check.violations):
            break  # only fixed-speed drones fail, outside their holds, alone: nothing left to repair
        if pairwise:
            before = sched
            sched, boxes = _resolve(scenario, paths, conflicts, boxes, sched, check, widened, cfg, index)
            sched = _same_where_unchanged(before, dense_on_arcs(paths, sched))
            old_per, old_rad = per_piece, radius
            per_piece = [np.full(len(t) - 1, cfg.samples_per_piece) for t in sched.timetable.t]
            radius = [np.full(len(t) - 1, cfg.max_deviation) for t in sched.timetable.t]
            for i in range(len(per_piece)):  # a drone whose timetable stayed keeps its repairs
                if sched.timetable.t[i] is before.timetable.t[i]:
                    per_piece[i], radius[i] = old_per[i], old_rad[i]
        for kind, drone, _other, t, *_ in check.violations:
            if kind in ("separation", "line_of_sight") or index[drone] in option:
                continue
            i = index[drone]
            k = int(
                np.clip(
                    np.searchsorted(stretch * sched.timetable.t[i], t, side="right") - 1,
                    0,
                    len(per_piece[i]) - 1,
                )
            )
            if k < len(per_piece[i]):
                per_piece[i][k] = min(200, 2 * per_piece[i][k])
                radius[i][k] = radius[i][k] / 2
    assert last is not None
    rows = "; ".join(
        f"{kind} {drone}{'/' + other if other else ''} at {t:.2f} s: {value:.3f} vs {limit:.3f}"
        for kind, drone, other, t, _x, _y, _z, value, limit in last.violations[:5]
    )
    raise InfeasibleError(
        f"trajectories still fail verification after {rounds} repair rounds "
        f"({len(last.violations)} violations): {rows}",
        "unverified",
    )


def _same_where_unchanged(before: ScheduleResult, after: ScheduleResult, tol: float = 1e-9) -> ScheduleResult:
    """``after`` with the key points and times of ``before`` for every drone whose timetable the
    re-solve left unchanged (to ``tol`` [s, m]: the LP's rounding), so that its trajectory is
    found in the memo instead of being solved again."""
    a, b = before.timetable, after.timetable
    s, t, p = list(b.s), list(b.t), list(b.points)
    for i in range(len(t)):
        if (
            a.t[i].shape == b.t[i].shape
            and np.abs(a.t[i] - b.t[i]).max() <= tol
            and np.abs(a.points[i] - b.points[i]).max() <= tol
        ):
            s[i], t[i], p[i] = a.s[i], a.t[i], a.points[i]
    return replace(after, timetable=replace(b, s=tuple(s), t=tuple(t), points=tuple(p)))


def _kept_orders(
    old: ConflictSet, first: NDArray[np.int8], new: ConflictSet, changed: set
) -> NDArray[np.int8]:
    """Passing orders (1, -1) for the boxes of ``new`` that ``old`` has too, outside the drone
    pairs in ``changed``; 0 (free) for the rest. Boxes are matched by pair, routes, reason and
    extent."""

    def key(cs: ConflictSet, b: int) -> tuple:
        return (
            *map(int, cs.pairs[b]), *map(int, cs.routes[b]), cs.reason[b],
            *np.round(cs.a[b], 9), *np.round(cs.b[b], 9),
        )

    known = {key(old, b): int(first[b]) for b in range(len(old)) if b < len(first)}
    out = np.zeros(len(new), dtype=np.int8)
    for b in range(len(new)):
        if (int(new.pairs[b, 0]), int(new.pairs[b, 1])) in changed:
            continue
        out[b] = known.get(key(new, b), 0)
    return out


def _fixed_speed(
    scenario: Scenario, sched: ScheduleResult, i: int, option: dict[int, int]
) -> tuple[DroneTrajectory, tuple[float, float]]:
    """Line-and-arc trajectory of fixed-speed drone ``i`` through its timetable, with the hold
    the schedule gave it at the start flown as holding pattern ``option[i]``
    (:mod:`solver.dubins`); also the time window of the hold.

    The timetable flies every leg at speed after the first key point, and holds for
    ``w = t_1 - t_0 - s_1 / v`` before it: that is ``v w`` metres of extra path at the start.
    """


    d = scenario.drones[i]
    tt = sched.timetable
    t, s, pts = tt.t[i], tt.s[i], tt.points[i]
    t0 = time.perf_counter()
    hold = max(0.0, float(t[1] - t[0] - (s[1] - s[0]) / d.v_max))
    extra = d.v_max * hold
    try:
        circles = tuple(o.center for o in scenario.obstacles if o.kind == "cylinder")
        segments = dubins.fillet(pts, d.min_turn_radius, circles)
        options = dubins.hold_options(extra, d.min_turn_radius)
        if option[i] >= len(options):
            raise dubins.CurveError(
                f"every holding pattern for its {hold:.1f} s hold at the start breaks a constraint"
            )
        held = dubins.with_hold(segments, extra, d.min_turn_radius, options[option[i]])
    except dubins.CurveError as exc:
        raise InfeasibleError(f"drone {d.id} (fixed speed): {exc}", "infeasible") from None
    breaks, coeffs = dubins.to_pieces(held, d.v_max, float(t[0]), _endpoint_maps(4)[0])
    kind = options[option[i]][0]
    method = "dubins" if kind == "none" else f"dubins+{kind}"
    # the holding pattern's own arcs (a loiter: its circles; a bump: its three arcs)
    span = sum(seg.length for seg in held[: {"none": 0, "loiter": 1, "bump": 3}[kind]]) / d.v_max
    tr = DroneTrajectory(d.id, breaks, coeffs, 0.0, method, time.perf_counter() - t0)
    return tr, (float(t[0]), float(t[0]) + span)


HOLD_TOLERANCE = 1e-3
"""[s] A fixed-speed drone's hold is shortened (:func:`_tightened`) to within this of the least
one its verified flight allows."""


def _hold_of(scenario: Scenario, sched: ScheduleResult, i: int) -> float:
    """The hold at the start of fixed-speed drone ``i`` in the timetable (see :func:`_fixed_speed`)."""
    t, s = sched.timetable.t[i], sched.timetable.s[i]
    return max(0.0, float(t[1] - t[0] - (s[1] - s[0]) / scenario.drones[i].v_max))


def _with_hold(scenario: Scenario, sched: ScheduleResult, i: int, hold: float) -> ScheduleResult:
    """``sched`` with fixed-speed drone ``i`` holding ``hold`` at its start (every later key point
    as much earlier or later)."""
    tt = sched.timetable
    t = tt.t[i].copy()
    t[1:] += hold - _hold_of(scenario, sched, i)
    times = list(tt.t)
    times[i] = t
    return replace(sched, timetable=replace(tt, t=tuple(times)))


def _settled(scenario, sched, trajs, option, check, cfg):
    """A verified plan's fixed-speed drones finished: their holds shortened (:func:`_tightened`),
    their routes bent where that serves the objective (:func:`_bent`), and the timetable of the
    flights (:func:`_flown_times`). Returns the trajectories, the schedule and the verification."""
    if not option:
        return trajs, sched, check
    trajs, sched, check = _tightened(scenario, sched, trajs, option, check, cfg)
    shortest = {i: _curve_time(scenario, sched, trajs, i) for i in option}
    trajs, sched, check = _bent(scenario, sched, trajs, option, check, cfg)
    return trajs, _flown_times(scenario, sched, trajs, option, shortest), check


def _tightened(scenario, sched, trajs, option, check, cfg, tol: float = HOLD_TOLERANCE):
    """Each fixed-speed drone that holds, the longest hold first, holds the least its flight
    allows: bisection on the hold (to :data:`HOLD_TOLERANCE`; 0 tried first) between 0 and the
    schedule's, each try flown with every holding pattern in turn and kept only when the whole
    plan verifies. The schedule's hold comes from its conservative cover of the line of sight;
    the verifier checks the flown curves against the exact geometry, so the kept hold is the
    least the exact condition allows (within the tolerance), where the feasible holds form an
    interval. Returns the trajectories, the schedule (holds at the start, as :func:`_fixed_speed`
    reads them) and the verification."""
    order = sorted((i for i in option if _hold_of(scenario, sched, i) > tol),
                   key=lambda i: (-_hold_of(scenario, sched, i), i))
    memo: dict = {}
    for i in order:
        best = _try_hold(scenario, sched, trajs, option, i, 0.0, cfg, memo)
        if best is None:
            # the cover's hold is a little long, as a rule: step down from it by 1, 2, 4 s ...
            # to a hold that fails, then bisect between the two
            lo, hi = 0.0, _hold_of(scenario, sched, i)
            step = 1.0
            while hi - step > lo + tol:
                found = _try_hold(scenario, sched, trajs, option, i, hi - step, cfg, memo)
                if found is None:
                    lo = hi - step
                    break
                hi, best = hi - step, found
                step *= 2.0
            while hi - lo > tol:
                mid = 0.5 * (lo + hi)
                found = _try_hold(scenario, sched, trajs, option, i, mid, cfg, memo)
                if found is None:
                    lo = mid
                else:
                    hi, best = mid, found
        if best is not None:
            sched, trajs, check, option[i] = best
    return trajs, sched, check


def _try_hold(scenario, sched, trajs, option, i: int, hold: float, cfg, memo: dict):
    """Fixed-speed drone ``i`` flown with ``hold`` at its start, each holding pattern in turn
    (the one it flies now first): ``(schedule, trajectories, verification, pattern)`` of the
    first that verifies, or None."""
    d = scenario.drones[i]
    trial_sched = _with_hold(scenario, sched, i, hold)
    count = len(dubins.hold_options(d.v_max * hold, d.min_turn_radius))
    first = option[i] if option[i] < count else 0
    for k in [first, *(k for k in range(count) if k != first)]:
        try:
            tr, (start, end) = _fixed_speed(scenario, trial_sched, i, {**option, i: k})
        except InfeasibleError:
            continue
        trial = list(trajs)
        trial[i] = tr
        got = _verify_all(scenario, trial, cfg.sample_dt, near=cfg.margin_step, memo=memo)
        if got.ok:
            return trial_sched, trial, got, k
        if not any(start <= row[3] <= end for row in got.violations):
            return None  # it fails after the holding pattern, which the others fly alike
    return None


BEND_TOLERANCE = 0.01
"""[s] The holds of the bent-route search's tries are shortened to within this (the plan it
keeps, to :data:`HOLD_TOLERANCE`)."""


def _bent(scenario, sched, trajs, option, check, cfg):
    """Fixed-speed drones' routes ridden further along their circles where that lowers the
    objective (:mod:`solver.bend`): when a fixed-speed drone's hold is part of the objective
    (its value with the holds taken out is lower), a search over how far each route's entry
    and exit move (:func:`solver.bend.search`, ``trajectory.bend_evaluations`` tries), each try
    flown, verified and its holds shortened; a try that does not verify at the holds it starts
    from gets up to 32 s more hold on the drone that holds most. The best try is kept when it
    verifies and lowers the objective by more than :data:`BEND_TOLERANCE`; otherwise the plan
    is the one given. Returns the trajectories, the schedule (holds at the start) and the
    verification."""
    weights = objective_weights(sched.objective, "schedule.objective")
    holds = {i: _hold_of(scenario, sched, i) for i in option}
    arrivals = _arrivals(trajs)
    departures = np.array([float(tr.breaks[0]) for tr in trajs])
    unheld = arrivals - np.array([holds.get(i, 0.0) for i in range(len(trajs))])
    start = _value(weights, arrivals, departures)
    if cfg.bend_evaluations == 0 or start <= _value(weights, unheld, departures) + BEND_TOLERANCE:
        return trajs, sched, check
    circles = tuple(o.center for o in scenario.obstacles if o.kind == "cylinder")
    radius = {i: scenario.drones[i].min_turn_radius for i in option}
    ends = {i: bend.ends(sched.timetable.points[i], radius[i], circles) for i in option}
    axes = [(i, side, limit) for i in sorted(option)
            for side, limit in ((0, ends[i].entry_limit), (1, ends[i].exit_limit)) if limit > 0]
    if not axes:
        return trajs, sched, check

    incumbent = dict(holds)  # the holds of the best try so far, where the next try starts

    def fly(e, tol):
        moved = {}
        for (i, side, _), x in zip(axes, e):
            moved.setdefault(i, [0.0, 0.0])[side] = float(x)
        trial, trial_trajs, patterns = sched, list(trajs), dict(option)
        try:
            for i in option:
                e_in, e_out = moved.get(i, (0.0, 0.0))
                if e_in or e_out:
                    poly = bend.bent(ends[i], radius[i], e_in, e_out)
                    trial = _with_route(scenario, trial, i, poly)
                if e_in or e_out or incumbent[i] != holds[i]:
                    trial = _with_hold(scenario, trial, i, incumbent[i])
                    trial_trajs[i], _ = _fixed_speed(scenario, trial, i, patterns)
        except (dubins.CurveError, InfeasibleError):
            return None
        got = _verify_all(scenario, trial_trajs, cfg.sample_dt, near=cfg.margin_step)
        most = max(option, key=lambda i: (incumbent[i], -i))
        for more in (2.0, 8.0, 32.0):
            if got.ok:
                break
            found = _try_hold(scenario, trial, trial_trajs, patterns, most, incumbent[most] + more, cfg, {})
            if found is not None:
                trial, trial_trajs, got, patterns[most] = found
        if not got.ok:
            return None
        return (*_tightened(scenario, trial, trial_trajs, patterns, got, cfg, tol), patterns)

    least = [start]

    def value(e) -> float:
        plan = fly(e, BEND_TOLERANCE)
        if plan is None:
            return math.inf
        got = _value(weights, _arrivals(plan[0]), departures)
        if got < least[0]:
            least[0] = got
            incumbent.update({i: _hold_of(scenario, plan[1], i) for i in option})
        return got

    e, best = bend.search([a[2] for a in axes], value, cfg.bend_evaluations)
    if not best < start - BEND_TOLERANCE:
        return trajs, sched, check
    plan = fly(e, HOLD_TOLERANCE)
    if plan is None or not _value(weights, _arrivals(plan[0]), departures) < start:
        return trajs, sched, check
    trajs, sched, check, patterns = plan
    option.update(patterns)
    return trajs, sched, check


def _arrivals(trajs) -> FloatArray:
    """(n,) [s] when each trajectory ends."""
    return np.array([float(tr.breaks[-1]) for tr in trajs])


def _value(weights: dict[str, float], arrivals: FloatArray, departures: FloatArray) -> float:
    """The objective (:mod:`solver.stages.schedule`) of these arrivals and departures [s]."""
    return float(
        weights.get("makespan", 0.0) * arrivals.max()
        + weights.get("total_time", 0.0) * (arrivals - departures).sum()
        + weights.get("sum_of_arrivals", 0.0) * arrivals.sum()
        + weights.get("first_arrival", 0.0) * arrivals.min()
    )


def _with_route(scenario: Scenario, sched: ScheduleResult, i: int, points: FloatArray) -> ScheduleResult:
    """``sched`` with fixed-speed drone ``i`` flying the polyline ``points`` (n, 3), with the
    hold it has at its start."""
    tt = sched.timetable
    d = scenario.drones[i]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    t = float(tt.t[i][0]) + np.concatenate([[0.0], _hold_of(scenario, sched, i) + s[1:] / d.v_max])
    rows = {name: list(getattr(tt, name)) for name in ("s", "t", "points")}
    rows["s"][i], rows["t"][i], rows["points"][i] = s, t, np.asarray(points, dtype=float)
    return replace(sched, timetable=replace(tt, **{k: tuple(v) for k, v in rows.items()}))


def _curve_time(scenario: Scenario, sched: ScheduleResult, trajs, i: int) -> float:
    """[s] Fixed-speed drone ``i``'s flight time less its hold: its flown curve over its speed."""
    return float(trajs[i].breaks[-1] - trajs[i].breaks[0]) - _hold_of(scenario, sched, i)


def _flown_times(scenario, sched, trajs, option, shortest: dict[int, float]) -> ScheduleResult:
    """The timetable the fixed-speed drones fly: their key points at their arc lengths along
    the flown curve (its arcs are shorter than the polyline's chords the schedule timed) and
    the times they pass them, so that arrivals, lengths and holds are those flown
    (``t_k = t_0 + w + s_k / v`` after a hold ``w``); their least flight time ``shortest``
    [s], the curve of the unbent route over the speed."""
    if not option:
        return sched
    tt = sched.timetable
    times, lengths, bounds = list(tt.t), list(tt.s), sched.lower_bounds.copy()
    for i in option:
        d = scenario.drones[i]
        t, s = tt.t[i], tt.s[i]
        hold = _hold_of(scenario, sched, i)
        curve = d.v_max * _curve_time(scenario, sched, trajs, i)
        flown = (s - s[0]) / (s[-1] - s[0]) * curve
        out = t.copy()
        out[1:] = t[0] + hold + flown[1:] / d.v_max
        out[-1] = trajs[i].breaks[-1]  # the flown arrival
        times[i], lengths[i] = out, s[0] + flown
        bounds[i] = shortest[i]
    return replace(sched, timetable=replace(tt, t=tuple(times), s=tuple(lengths)), lower_bounds=bounds)


def _time_term_stretch(sched: ScheduleResult, stretch: float, cfg: TrajectoryConfig) -> float:
    """The common stretch that minimises ``J(alpha) + rho sum_i T_i alpha``.

    With durations scaled by ``alpha`` the unconstrained cost is ``J(alpha) = J_1 alpha^(1 - 2r)``
    (``J_1``: the closed forms at the scheduled times), so the minimiser is
    ``alpha* = ((2r - 1) J_1 / (rho T_1))^(1 / 2r)``, taken no lower than the least feasible
    stretch and no higher than ``max_stretch``.
    """
    r = 4 if cfg.order == "snap" else 3
    tt = sched.timetable
    j1 = sum(closed_form(p, t, r, cfg.degree)[1] for p, t in zip(tt.points, tt.t))
    flight = float(np.sum(tt.arrivals - tt.departures))
    if j1 <= 0 or flight <= 0:
        return stretch
    best = ((2 * r - 1) * j1 / (cfg.time_weight * flight)) ** (1.0 / (2 * r))
    return float(min(max(best, stretch), cfg.max_stretch))


def _grid_halvings(step: float) -> int:
    """``H``: the stretch search brackets the least feasible stretch to ``step^(1/H) <= 1.01``
    (``H`` a power of two), so it tries the stretches ``s_0 step^(j/H)``, ``j = 0, 1, ...``."""
    h = 1
    while step ** (1.0 / h) > 1.01:
        h *= 2
    return h


def _grid_top(s0: float, cfg: TrajectoryConfig) -> int:
    """The largest ``j`` with ``s_0 step^(j/H) <= max_stretch`` (-1 when ``s_0`` is beyond it)."""
    if s0 > cfg.max_stretch + 1e-9:
        return -1
    h = _grid_halvings(cfg.stretch_step)
    j = int(math.floor(h * math.log(cfg.max_stretch / s0) / math.log(cfg.stretch_step) + 1e-9))
    while j > 0 and s0 * cfg.stretch_step ** (j / h) > cfg.max_stretch + 1e-9:
        j -= 1
    return max(j, 0)


@dataclass(frozen=True)
class _Job:
    """One drone's work on the stretch grid ``s_0 step^(j/H)``: with ``at`` set, its
    trajectory at ``j = at``; with ``start`` set, the least feasible ``j >= floor``, trying
    ``start`` first; with neither, an estimate of that ``j`` (:meth:`_DroneProblem.estimate`)."""

    scenario: Scenario
    i: int
    points: FloatArray
    times: FloatArray
    per_piece: NDArray[np.int64]
    radius: FloatArray
    cfg: TrajectoryConfig
    s0: float
    at: int | None = None
    start: int | None = None
    floor: int = 0


def _run_job(job: _Job) -> tuple[int, DroneTrajectory | None]:
    """``(j, trajectory at j)`` of a :class:`_Job` (an estimate: ``(j, None)``); a search raises
    :class:`InfeasibleError` when even ``max_stretch`` is not enough.

    The search tries ``start``; if it is feasible, it bisects ``j`` down to ``floor``; if not,
    it tries ``j + H, j + 2H, ...`` (the factor ``step`` each) until one is feasible and bisects
    between the last infeasible and the first feasible one. A larger stretch only loosens the
    limits, so this finds the least feasible ``j >= floor`` of one grid for every drone, and the
    fleet's stretch, the largest of them, does not depend on the order of the work.
    """
    cfg, scenario = job.cfg, job.scenario
    estimate = job.at is None and job.start is None
    if estimate:  # the closed form's speeds and accelerations do not need the corridor
        planes = [(np.zeros((0, 3)), np.zeros(0))] * (len(job.points) - 1)
    else:
        reach = scenario.obstacle_clearance + math.sqrt(2.0) * cfg.max_deviation + 1e-6
        planes = corridor_halfspaces(scenario, job.points, reach, cfg.clearance_margin)
    problem = _DroneProblem(scenario, job.i, job.points, job.times, cfg, job.per_piece, job.radius, planes)
    h = _grid_halvings(cfg.stretch_step)

    def stretch(j: int) -> float:
        return job.s0 * cfg.stretch_step ** (j / h) if j else job.s0

    if estimate:
        need = problem.estimate()
        if need <= job.s0:
            return 0, None
        return max(0, math.ceil(h * math.log(need / job.s0) / math.log(cfg.stretch_step) - 1e-9)), None
    if job.at is not None:
        return job.at, problem.solve(stretch(job.at))
    top = _grid_top(job.s0, cfg)  # the last grid point within max_stretch

    def beyond() -> InfeasibleError:
        return InfeasibleError(
            f"drone {scenario.drones[job.i].id}: its speed and acceleration limits cannot be "
            f"met even with every time stretched by trajectory.max_stretch {cfg.max_stretch:g}",
            "infeasible",
        )

    if job.floor > top:
        raise beyond()
    start = min(max(job.start, job.floor), top)
    best = problem.solve(stretch(start))
    if best is not None:
        lo, hi = job.floor - 1, start
    else:
        lo, hi, j = start, None, start
        while hi is None:
            if j >= top:
                raise beyond()
            j = min(j + h, top)
            tr = problem.solve(stretch(j))
            if tr is not None:
                hi, best = j, tr
            else:
                lo = j
    while hi - lo > 1:
        mid = (lo + hi) // 2
        tr = problem.solve(stretch(mid))
        if tr is not None:
            hi, best = mid, tr
        else:
            lo = mid
    if problem.qp is not None:  # the iteration limits met by the solves after the one kept
        best = replace(best, iteration_limits=problem.qp.iteration_limits)
    return hi, best


class _Drones:
    """The per-drone problems of the stage, run here or on a process pool, with a memo of the
    trajectories already solved (a repair round re-solves only the drones whose timetable,
    samples or tube changed)."""

    def __init__(self, scenario: Scenario, cfg: TrajectoryConfig, progress=None) -> None:
        self.scenario, self.cfg, self.progress = scenario, cfg, progress
        self.memo: dict[tuple, DroneTrajectory] = {}
        self.pool = None

    def __enter__(self) -> _Drones:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self.pool is not None:
            stop_pool(self.pool, failed=exc_type is not None)
            self.pool = None
        if exc_type is not None and issubclass(exc_type, BrokenProcessPool):
            raise worker_died("trajectory.workers") from None

    LEAD = 2
    """Drones (most in need first) whose least stretch is searched from their own estimate; the
    others start at the largest found so far. Fixed, so that serial and parallel runs try the
    same stretches for them."""
    PARALLEL_FROM = 8
    """With ``workers`` 0, a pool is used from this many multirotors on (a pool's start costs
    more than a few small problems)."""

    def _workers(self) -> int:
        import os

        if self.cfg.workers:
            return self.cfg.workers
        many = sum(not d.fixed_speed for d in self.scenario.drones) >= self.PARALLEL_FROM
        return (os.cpu_count() or 1) if many else 1

    def _map(self, jobs: list[_Job], tick) -> list[tuple[int, DroneTrajectory | None]]:
        workers = self._workers()
        if workers == 1 or len(jobs) <= 1:
            out = []
            for job in jobs:
                out.append(_run_job(job))
                tick()
            return out
        self._start_pool(workers)
        futures = [self.pool.submit(_run_job, job) for job in jobs]
        out = []
        for fut in futures:  # in order, so that the first error is the serial run's
            out.append(fut.result())
            tick()
        return out

    def _chain(self, order: list[int], make, tick) -> dict[int, tuple[int, DroneTrajectory | None]]:
        """Run ``make(i, top)`` for the drones in ``order``, ``top`` the largest ``j`` found so
        far when drone ``i``'s job starts; up to ``workers`` jobs at a time. Which ``top`` a
        job sees depends on timing, its final ``j`` does not (see :meth:`solve_all`)."""
        out: dict[int, tuple[int, DroneTrajectory | None]] = {}
        top = [0]

        def done(i: int, res) -> None:
            out[i] = res
            top[0] = max(top[0], res[0])
            tick()

        workers = self._workers()
        if workers == 1 or len(order) <= 1:
            for i in order:
                done(i, _run_job(make(i, top[0])))
            return out
        from concurrent.futures import FIRST_COMPLETED, wait

        self._start_pool(workers)
        pending, queue, errors = {}, list(order), {}
        while queue or pending:
            while queue and len(pending) < workers:
                i = queue.pop(0)
                pending[self.pool.submit(_run_job, make(i, top[0]))] = i
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in sorted(finished, key=lambda f: order.index(pending[f])):
                i = pending.pop(fut)
                try:
                    done(i, fut.result())
                except InfeasibleError as exc:
                    errors[i] = exc
            if errors:
                queue.clear()
        if errors:
            raise errors[min(errors, key=order.index)]
        return out

    def _start_pool(self, workers: int) -> None:
        if self.pool is None:
            import cvxpy  # noqa: F401  (imported once here, inherited by the forked workers)

            self.pool = start_pool(workers, "fork" if "fork" in mp.get_all_start_methods() else None)

    def solve_all(self, sched, per_piece, radius, stretch: float):
        """Trajectories of every drone at the least common stretch ``>= stretch`` (on the grid
        of :func:`_run_job`) that lets each meet its limits; fixed-speed drones are None here.

        The drones go in the order of the time their closed forms need (most first). The first
        one per worker searches its least feasible ``j``; each later one is tried at the largest
        ``j`` found so far and searches upward only if that is not enough; last, the drones
        solved below the final ``j`` are solved at it. A drone's search returns
        ``max(its least j, the j it started at)``, so the final ``j`` is the largest least
        ``j`` of the fleet whatever the order and timing, and each solve is a function of its
        drone and stretch alone: the result does not depend on the workers.
        """
        scenario, cfg = self.scenario, self.cfg
        tt = sched.timetable
        n = len(scenario.drones)
        todo = [i for i in range(n) if not scenario.drones[i].fixed_speed]
        keys = {
            i: (i, tt.points[i].tobytes(), tt.t[i].tobytes(), per_piece[i].tobytes(), radius[i].tobytes())
            for i in todo
        }
        h = _grid_halvings(cfg.stretch_step)

        def alpha(j: int) -> float:
            return stretch * cfg.stretch_step ** (j / h) if j else stretch

        def job(i: int, **kw) -> _Job:
            return _Job(scenario, i, tt.points[i], tt.t[i], per_piece[i], radius[i], cfg, stretch, **kw)

        done = [0]

        def tick() -> None:
            done[0] += 1
            if self.progress is not None:
                self.progress(min(done[0], len(todo)), len(todo))

        found: dict[int, int] = {}  # drone -> a feasible j (the least one >= the j it was tried at)
        for i in todo:
            if (*keys[i], alpha(0)) in self.memo:
                found[i] = 0
                tick()
        rest = [i for i in todo if i not in found]

        def run(jobs: list[_Job], count: bool = True) -> None:
            for jb, (j, tr) in zip(jobs, self._map(jobs, tick if count else lambda: None)):
                found[jb.i] = j
                if tr is not None:
                    self.memo[(*keys[jb.i], alpha(j))] = tr

        if rest:
            need = dict(zip(rest, (j for j, _ in self._map([job(i) for i in rest], lambda: None))))
            order = sorted(rest, key=lambda i: (-need[i], i))
            lead = set(order[: self.LEAD])

            def make(i: int, top: int) -> _Job:
                if i in lead:  # a stretch carried over from an earlier round was enough then
                    return job(i, start=0 if stretch > 1.0 else need[i])
                return job(i, start=top, floor=top)

            for i, (j, tr) in self._chain(order, make, tick).items():
                found[i] = j
                if tr is not None:
                    self.memo[(*keys[i], alpha(j))] = tr
        top = max(found.values(), default=0)
        again = [i for i in todo if (*keys[i], alpha(top)) not in self.memo]
        run([job(i, at=top) for i in again], count=False)
        trajs = [self.memo.get((*keys[i], alpha(top))) if i in keys else None for i in range(n)]
        bad = [scenario.drones[i].id for i in todo if trajs[i] is None]
        if bad:
            # A larger stretch only loosens the limits, so this is Clarabel failing numerically.
            raise RunFailure(
                f"drone {bad[0]}: Clarabel failed numerically on the trajectory QP at stretch "
                f"{alpha(top):.3f}; try another trajectory.max_piece_time or samples_per_piece"
            )
        return trajs, alpha(top)


def _verify_all(
    scenario: Scenario, trajs: list[DroneTrajectory], dt: float, near: float = 0.0, memo: dict | None = None
) -> Verification:
    """The verifier on every trajectory sampled every ``dt``, with the bounds and the limits
    checked exactly on the polynomials; ``memo`` keeps the samples of trajectories met before
    (keyed by the object), for a caller that re-verifies with one drone changed."""
    motions = []
    for tr in trajs:
        motion = memo.get(id(tr)) if memo is not None else None
        if motion is None or motion[0] is not tr:
            t, p, v, a = _sample(tr, dt)
            motion = (tr, Motion(tr.drone, t, p, v, a))
            if memo is not None:
                memo[id(tr)] = motion
        motions.append(motion[1])
    check = verify(scenario, motions, piecewise_linear=False, near=near)
    # Between the samples, a polynomial may pass a bound or a limit that the samples keep: the
    # world bounds (every drone) and the speed and acceleration limits (multirotors) are checked
    # exactly on the polynomials instead, and their sampled rows dropped.
    exact = {tr.drone for tr, d in zip(trajs, scenario.drones) if not d.fixed_speed}
    rows = [
        r for r in check.violations
        if r[0] != "bounds" and not (r[0] in ("speed", "acceleration") and r[1] in exact)
    ]
    v_ratio, a_ratio = check.max_speed_ratio, check.max_accel_ratio
    for tr, d in zip(trajs, scenario.drones):
        row = bounds_excursion(scenario, tr)
        if row is not None:
            rows.append(row)
        if d.fixed_speed:
            continue
        found, vr, ar = limit_excursions(tr, d.v_max, d.a_max)
        rows += found
        v_ratio = max(v_ratio, vr)
        a_ratio = ar if math.isnan(a_ratio) else max(a_ratio, ar)
    rows.sort(key=lambda r: (r[0], r[3], r[1], r[2]))
    return replace(check, violations=tuple(rows), max_speed_ratio=v_ratio, max_accel_ratio=a_ratio)


_NET = np.linspace(0.0, 1.0, 17)


def _critical_taus(c: FloatArray) -> FloatArray:
    """Where the polynomial ``sum_j c_j tau^j`` (ascending ``c``) can take its extremes on
    ``[0, 1]``: the ends, the real roots of its derivative inside, and a net of 17 points (in
    case round-off loses a root). Top coefficients of the derivative below ``1e-13`` of its
    largest are dropped first: they change it by less than that on ``[0, 1]`` but would put
    companion-matrix roots at infinity."""
    taus = [_NET]
    d = P.polyder(c)
    top = np.abs(d).max(initial=0.0)
    if top > 0:
        d = d[: np.nonzero(np.abs(d) > 1e-13 * top)[0][-1] + 1]
        if len(d) > 1:
            r = P.polyroots(d)
            taus.append(r.real[(np.abs(r.imag) <= 1e-9) & (r.real > 0.0) & (r.real < 1.0)])
    return np.concatenate(taus)


@functools.cache
def _bernstein(n: int) -> FloatArray:
    """(n + 1, n + 1) ``M`` with ``b = M a``: the Bernstein coefficients on ``[0, 1]`` of the
    polynomial with monomial coefficients ``a`` (ascending), ``b_i = sum_{j <= i} C(i, j) /
    C(n, j) a_j``. The polynomial lies between ``min b`` and ``max b`` on ``[0, 1]``."""
    m = np.zeros((n + 1, n + 1))
    for i in range(n + 1):
        for j in range(i + 1):
            m[i, j] = math.comb(i, j) / math.comb(n, j)
    return m


def _squared_norm(c: FloatArray) -> FloatArray:
    """(k, 2L - 1) ascending coefficients of ``|p(tau)|^2`` for pieces ``c`` (k, L, 3)."""
    k, L, _ = c.shape
    outer = np.einsum("kia,kja->kij", c, c).reshape(k, L * L)
    return outer @ _spread(L)


@functools.cache
def _spread(L: int) -> FloatArray:
    """(L^2, 2L - 1) 0/1: entry ``(i L + j, i + j)`` is 1 (the product ``tau^i tau^j``)."""
    spread = np.zeros((L * L, 2 * L - 1))
    spread[np.arange(L * L), (np.arange(L)[:, None] + np.arange(L)[None, :]).ravel()] = 1.0
    return spread


def bounds_excursion(scenario: Scenario, tr: DroneTrajectory, tol: float = 1e-6) -> tuple | None:
    """The violation row of the point of ``tr`` farthest outside ``world.bounds``, exact in
    continuous time, or None when it stays inside (to ``tol`` [m]).

    On each piece a coordinate is ``x(tau) = sum_j c_j tau^j``, ``tau`` in ``[0, 1]``; it lies
    within its Bernstein coefficients, so only the pieces whose coefficients leave the bounds
    are looked at closely: their extremes are among :func:`_critical_taus`.
    """
    lo, hi = scenario.bounds_min, scenario.bounds_max
    hull = np.einsum("ij,kjc->kic", _bernstein(tr.coeffs.shape[1] - 1), tr.coeffs)
    suspect = (hull.min(axis=1) < lo - tol) | (hull.max(axis=1) > hi + tol)  # (pieces, 3)
    worst, where = tol, None
    for k, axis in zip(*np.nonzero(suspect)):
        c = tr.coeffs[k, :, axis]
        taus = _critical_taus(c)
        x = P.polyval(taus, c)
        excess = np.maximum(lo[axis] - x, x - hi[axis])
        m = int(np.argmax(excess))
        if excess[m] > worst:
            worst = float(excess[m])
            where = float(tr.breaks[k] + taus[m] * (tr.breaks[k + 1] - tr.breaks[k]))
    if where is None:
        return None
    p = tr.evaluate(np.array([where]), 0)[0]
    return ("bounds", tr.drone, "", where, *p, worst, 0.0)


def limit_excursions(tr: DroneTrajectory, v_max: float, a_max: float, tol: float = 1e-6):
    """``(rows, max |v| / v_max, max |a| / a_max)`` of ``tr``, exact in continuous time: a row
    for the fastest point if it passes ``v_max + tol`` and for the point of largest
    acceleration if it passes ``a_max + tol``.

    On a piece of duration ``T``, ``v = x'(tau) / T`` and ``a = x''(tau) / T^2`` per axis, so
    ``|v|^2`` and ``|a|^2`` are polynomials in ``tau`` (degrees ``2(D - 1)`` and ``2(D - 2)``).
    The largest Bernstein coefficient of each bounds it from above on its piece and its values
    on a net of 17 points from below; only the pieces whose upper bound reaches the largest
    lower bound (or the limit) can hold the maximum, and for those it is found exactly among
    :func:`_critical_taus`.
    """
    c = tr.coeffs
    N = c.shape[1]
    dur = np.diff(tr.breaks)[:, None, None]
    vel = c[:, 1:, :] * np.arange(1, N)[None, :, None] / dur
    acc = vel[:, 1:, :] * np.arange(1, N - 1)[None, :, None] / dur
    rows, ratios = [], []
    for kind, parts, limit in (("speed", vel, v_max), ("acceleration", acc, a_max)):
        sq = _squared_norm(parts)
        upper = (sq @ _bernstein(sq.shape[1] - 1).T).max(axis=1)
        lower = (sq @ np.vander(_NET, sq.shape[1], increasing=True).T).max(axis=1)
        floor = min(float(lower.max()), (limit + tol) ** 2)
        value, t = math.sqrt(max(float(lower.max()), 0.0)), 0.0
        for k in np.nonzero(upper >= floor)[0]:
            taus = _critical_taus(sq[k])
            values = np.sqrt(np.maximum(P.polyval(taus, sq[k]), 0.0))
            m = int(np.argmax(values))
            if values[m] >= value:
                value, t = float(values[m]), float(tr.breaks[k] + taus[m] * (tr.breaks[k + 1] - tr.breaks[k]))
        if value > limit + tol:
            p = tr.evaluate(np.array([t]), 0)[0]
            rows.append((kind, tr.drone, "", t, *p, value, limit))
        ratios.append(value / limit)
    return rows, ratios[0], ratios[1]
