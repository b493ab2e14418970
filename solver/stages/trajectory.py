"""Stage ``trajectory``: minimum-snap trajectories through the timetable, verified and repaired.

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
Clarabel.

**Feasibility, verification, repair.** If the limits cannot be met at the scheduled times, all
times are stretched by one common factor (which keeps every pair's relative timing, so the
coordination survives). The sampled trajectories of all drones are then verified together;
where a piece violates clearance or a limit between its samples, it gets twice the samples and
half the tube; where two drones come too close, the schedule is re-solved with a larger time
buffer. After ``repair_rounds`` rounds without success the stage fails with the violation table
(exit status 3): an unverified trajectory is never handed out.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..errors import ConfigError, InfeasibleError
from ..geometry import convex_argmin_on_segments
from ..kernels.minsnap import endpoint_closed_form
from ..scenario import Scenario
from ..verify import Motion, Verification, verify
from .conflicts import ConflictSet
from .paths import PathSet
from .schedule import ScheduleResult, plan_schedule

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TrajectoryConfig:
    """Settings of the ``trajectory`` stage."""

    order: Literal["snap", "jerk"] = "snap"
    """Derivative whose squared integral is minimised."""
    degree: int = 7
    """Polynomial degree per piece (>= 7 for snap, >= 5 for jerk)."""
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
    """Time buffer added to the schedule when a separation repair is needed [s]."""
    max_piece_time: float = 1.5
    """Pieces longer than this are split by free C^3 joints (better conditioning) [s]."""
    time_weight: float = 0.0
    """Weight rho of a time term: minimise ``J + rho sum_i (arrival_i - departure_i)`` over the
    common stretch as well [m^2 s^-8 for snap]; 0 flies as fast as the limits allow."""
    limit_margin: float = 0.02
    """Speed and acceleration are held this fraction below their limits at the samples, so
    that the curve between samples keeps the limits."""

    def __post_init__(self) -> None:
        low = 7 if self.order == "snap" else 5
        if not low <= self.degree <= 15:
            raise ConfigError(f"trajectory.degree must be in {low}..15 for {self.order}, got {self.degree}")
        if not 10 <= self.samples_per_piece <= 200:
            raise ConfigError(
                f"trajectory.samples_per_piece must be in 10..200, got {self.samples_per_piece}"
            )
        if not (self.time_weight >= 0 and math.isfinite(self.time_weight)):
            raise ConfigError(f"trajectory.time_weight must be >= 0, got {self.time_weight}")
        if not 0 <= self.limit_margin < 0.5:
            raise ConfigError(f"trajectory.limit_margin must be in [0, 0.5), got {self.limit_margin}")
        for name in ("max_deviation", "sample_dt", "buffer_step", "max_piece_time"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ConfigError(f"trajectory.{name} must be positive, got {value}")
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
    """Integral of the squared snap (or jerk) [m^2 / s^7 (s^5)]."""
    method: str
    """``closed_form`` or ``qp``."""
    solve_time_s: float

    def __post_init__(self) -> None:
        n = len(self.breaks) - 1
        if n < 1 or self.coeffs.ndim != 3 or self.coeffs.shape[0] != n or self.coeffs.shape[2] != 3:
            raise ValueError("DroneTrajectory: coeffs must be (pieces, degree + 1, 3)")

    def evaluate(self, t: FloatArray, r: int = 0) -> FloatArray:
        """``r``-th time derivative (k, 3) at times (k,) within ``[breaks[0], breaks[-1]]``."""
        t = np.clip(np.asarray(t, dtype=float), self.breaks[0], self.breaks[-1])
        k = np.clip(np.searchsorted(self.breaks, t, side="right") - 1, 0, len(self.breaks) - 2)
        dur = self.breaks[k + 1] - self.breaks[k]
        tau = (t - self.breaks[k]) / dur
        basis = _basis(tau, r, self.coeffs.shape[1] - 1)
        return np.einsum("mj,mjc->mc", basis, self.coeffs[k]) / (dur**r)[:, None]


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

    def samples(self, i: int) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Times (m,), positions, velocities and accelerations (m, 3) of drone i every
        ``sample_dt`` from departure to arrival (both included)."""
        tr = self.drones[i]
        return _sample(tr, self.sample_dt)


def _sample(tr: DroneTrajectory, dt: float):
    t0, t1 = tr.breaks[0], tr.breaks[-1]
    n = int(math.floor((t1 - t0) / dt + 1e-9))
    t = t0 + dt * np.arange(n + 1)
    if t1 - t[-1] > 1e-9:
        t = np.append(t, t1)
    else:
        t[-1] = t1
    return t, tr.evaluate(t, 0), tr.evaluate(t, 1), tr.evaluate(t, 2)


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
    return _Layout(n, N, T, hess, scale, rows[:count], rhs[:count], hover)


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


# ----------------------------------------------------------------------------------------------
# Constraints at samples
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Samples:
    piece: NDArray[np.int64]  # (M,)
    sp: FloatArray  # (M, nN) position rows
    sv: FloatArray  # (M, nN) velocity rows (real time)
    sa: FloatArray  # (M, nN) acceleration rows (real time)
    start: FloatArray  # (M, 3) segment start of the row's piece
    axis: FloatArray  # (M, 3) unit direction (0 for hover)
    length: FloatArray  # (M,)
    radius: FloatArray  # (M,)
    half_rows: NDArray[np.int64]  # (K,) sample row of each half-space
    half_normal: FloatArray  # (K, 3)
    half_offset: FloatArray  # (K,) n . p >= offset


def corridor_halfspaces(
    scenario: Scenario, points: FloatArray, reach: float
) -> list[tuple[FloatArray, FloatArray]]:
    """Per segment ``[points[k], points[k + 1]]``: the half-spaces ``n . p >= b`` (normals (h, 3),
    offsets (h,)) of the obstacles within ``reach`` of it.

    For a convex obstacle and its point ``q`` nearest to the segment, the plane through ``q``
    normal to ``p_s - q`` (``p_s`` the segment's nearest point) supports the obstacle and has
    the whole segment on its far side; shifted by the clearance ``c`` it bounds a region every
    point of which keeps ``c`` from that obstacle.
    """
    a, e = points[:-1], points[1:]
    out: list[tuple[list, list]] = [([], []) for _ in range(len(a))]
    c = scenario.obstacle_clearance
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
    pieces, sp, sv, sa, starts, axes, lengths, rads = [], [], [], [], [], [], [], []
    h_rows, h_norm, h_off = [], [], []
    row0 = 0
    for k in range(n):
        m = int(per_piece[k])
        tau = np.linspace(0.0, 1.0, m)
        block = np.zeros((m, n * N))
        for q, target in ((0, sp), (1, sv), (2, sa)):
            b = block.copy()
            b[:, k * N : (k + 1) * N] = _basis(tau, q, degree) / lay.durations[k] ** q
            target.append(b)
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
    return _Samples(
        piece=cat(pieces),
        sp=np.vstack(sp),
        sv=np.vstack(sv),
        sa=np.vstack(sa),
        start=np.vstack(starts),
        axis=np.vstack(axes),
        length=cat(lengths),
        radius=cat(rads),
        half_rows=cat(h_rows) if h_rows else np.zeros(0, dtype=np.int64),
        half_normal=np.vstack(h_norm) if h_norm else np.zeros((0, 3)),
        half_offset=cat(h_off) if h_off else np.zeros(0),
    )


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
    P, V, A = smp.sp @ c, smp.sv @ c / alpha, smp.sa @ c / alpha**2
    if np.any(np.linalg.norm(V, axis=1) > keep * drone.v_max + tol):
        return False
    if np.any(np.linalg.norm(A, axis=1) > keep * drone.a_max + tol):
        return False
    D = P - smp.start
    along = np.einsum("ij,ij->i", D, smp.axis)
    perp = D - along[:, None] * smp.axis
    if np.any(np.linalg.norm(perp, axis=1) > smp.radius + tol):
        return False
    if np.any(along < -smp.radius - tol) or np.any(along > smp.length + smp.radius + tol):
        return False
    if len(smp.half_rows) and np.any(
        np.einsum("ij,ij->i", P[smp.half_rows], smp.half_normal) < smp.half_offset - tol
    ):
        return False
    lo, hi = scenario.bounds_min, scenario.bounds_max
    return not (np.any(P < lo - tol) or np.any(P > hi + tol))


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
    """The constrained problem of one drone in cvxpy, built once; solved by Clarabel.

    The limits are cvxpy Parameters, so that the problem is compiled once and re-solved for
    every time stretch the bisection tries (see :class:`_DroneProblem`).
    """

    def __init__(self, scenario: Scenario, lay: _Layout, smp: _Samples) -> None:
        import cvxpy as cp

        self.cp = cp
        C = cp.Variable((lay.n * lay.N, 3))
        factor = _cost_factor(lay)
        # Rows of the equalities carry 1 / T^q factors; scale each to unit size for the solver.
        norms = np.abs(lay.a_eq).max(axis=1)
        self.a_eq, self.b_eq = lay.a_eq / norms[:, None], lay.b_eq / norms[:, None]
        self.v_lim = cp.Parameter(nonneg=True)
        self.a_lim = cp.Parameter(nonneg=True)
        P = smp.sp @ C
        M = P.shape[0]
        D = P - smp.start
        along = cp.sum(cp.multiply(D, smp.axis), axis=1)
        perp = D - cp.multiply(cp.reshape(along, (M, 1), order="C"), smp.axis)
        # The sampled derivative rows carry 1 / T_k and 1 / T_k^2: a 0.05 s piece beside a 30 s one
        # spans six orders of magnitude, which Clarabel cannot always handle (it called feasible
        # problems infeasible). Each row is scaled to unit size, and its limit with it.
        nv = np.abs(smp.sv).max(axis=1)
        na = np.abs(smp.sa).max(axis=1)
        nv, na = np.where(nv > 0, nv, 1.0), np.where(na > 0, na, 1.0)
        cons = [
            self.a_eq @ C == self.b_eq,
            cp.norm((smp.sv / nv[:, None]) @ C, 2, axis=1) <= self.v_lim * (1.0 / nv),
            cp.norm((smp.sa / na[:, None]) @ C, 2, axis=1) <= self.a_lim * (1.0 / na),
            cp.norm(perp, 2, axis=1) <= smp.radius,
            along >= -smp.radius,
            along <= smp.length + smp.radius,
            P >= np.tile(scenario.bounds_min, (M, 1)),
            P <= np.tile(scenario.bounds_max, (M, 1)),
        ]
        if len(smp.half_rows):
            cons.append(cp.sum(cp.multiply(P[smp.half_rows, :], smp.half_normal), axis=1) >= smp.half_offset)
        self.C = C
        self.problem = cp.Problem(cp.Minimize(cp.sum_squares(factor @ C)), cons)

    def solve(self, drone_id: str, v_lim: float, a_lim: float) -> FloatArray | None:
        """Coefficients (nN, 3), or None when the limits cannot be met."""
        cp = self.cp
        self.v_lim.value = v_lim
        self.a_lim.value = a_lim
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "may be inaccurate": checked below
                self.problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            # Clarabel stops without a certificate on problems at the edge of feasibility, which
            # is where too-tight times put it; a little more time is what helps.
            return None
        status = self.problem.status
        # user_limit: Clarabel ran out of iterations, which happens on the same edge-of-
        # feasibility problems; a looser (stretched) one is what helps there too
        if status in ("infeasible", "infeasible_inaccurate", "user_limit"):
            return None
        if status not in ("optimal", "optimal_inaccurate") or self.C.value is None:
            raise InfeasibleError(
                f"drone {drone_id}: Clarabel ended the trajectory QP with status {status}", status
            )
        # Interior-point solutions meet equalities to ~1e-9; project onto them exactly
        # (least-norm correction c - A^+ (A c - b)), so key points, rest and continuity hold.
        c = np.asarray(self.C.value)
        return c - np.linalg.lstsq(self.a_eq, self.a_eq @ c - self.b_eq, rcond=None)[0]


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
    ``alpha^2 a_max``: the closed form is computed once and the QP compiled once.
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

    def solve(self, alpha: float) -> DroneTrajectory | None:
        """The trajectory with every time stretched by ``alpha``, or None if the limits cannot
        be met."""
        t0 = time.perf_counter()
        d = self.drone
        method = "closed_form"
        flat = self.closed
        if not _satisfies(self.scenario, d, self.smp, flat, self.keep, alpha):
            if self.qp is None:
                self.qp = _QP(self.scenario, self.lay, self.smp)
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
    """
    sched = schedule
    stretch = 1.0
    per_piece = [np.full(len(t) - 1, cfg.samples_per_piece) for t in sched.timetable.t]
    radius = [np.full(len(t) - 1, cfg.max_deviation) for t in sched.timetable.t]
    last: Verification | None = None
    fixed = [i for i, d in enumerate(scenario.drones) if d.fixed_speed]
    option = dict.fromkeys(fixed, 0)  # which holding pattern each fixed-speed drone flies
    for rounds in range(cfg.repair_rounds + 1):
        trajs, stretch = _solve_all(scenario, sched, cfg, per_piece, radius, stretch, progress)
        if cfg.time_weight > 0:
            better = _time_term_stretch(sched, stretch, cfg)
            if better > stretch * 1.001:
                trajs, stretch = _solve_all(scenario, sched, cfg, per_piece, radius, better, progress)
        holds = {}
        for i in fixed:
            trajs[i], holds[i] = _fixed_speed(scenario, sched, i, option)
        check = _verify_all(scenario, trajs, cfg.sample_dt)
        if check.ok:
            return TrajectorySet(
                tuple(trajs), stretch, sched.config.buffer, rounds, check, sched, cfg.sample_dt
            )
        last = check
        index = {d.id: k for k, d in enumerate(scenario.drones)}
        # a violation during a fixed-speed drone's hold: fly the next holding pattern
        moved = set()
        for _kind, drone, other, t, *_ in check.violations:
            for name in (drone, other):
                i = index.get(name)
                start, end = holds.get(i, (0.0, 0.0))
                if i not in moved and start < end and start <= t <= end:
                    option[i] += 1
                    moved.add(i)
        if moved:
            continue
        kinds = {row[0] for row in check.violations}
        pairwise = bool(kinds & {"separation", "line_of_sight"})
        if not pairwise and all(index[row[1]] in option for row in check.violations):
            break  # only fixed-speed drones fail, outside their holds, alone: nothing left to repair
        if pairwise:
            new_cfg = replace(sched.config, buffer=sched.config.buffer + cfg.buffer_step, compare=False)
            sched = plan_schedule(scenario, paths, conflicts, new_cfg)
            per_piece = [np.full(len(t) - 1, cfg.samples_per_piece) for t in sched.timetable.t]
            radius = [np.full(len(t) - 1, cfg.max_deviation) for t in sched.timetable.t]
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


def _fixed_speed(
    scenario: Scenario, sched: ScheduleResult, i: int, option: dict[int, int]
) -> tuple[DroneTrajectory, tuple[float, float]]:
    """Line-and-arc trajectory of fixed-speed drone ``i`` through its timetable, with the hold
    the schedule gave it at the start flown as holding pattern ``option[i]``
    (:mod:`solver.dubins`); also the time window of the hold.

    The timetable flies every leg at speed after the first key point, and holds for
    ``w = t_1 - t_0 - s_1 / v`` before it: that is ``v w`` metres of extra path at the start.
    """
    from .. import dubins

    d = scenario.drones[i]
    tt = sched.timetable
    t, s, pts = tt.t[i], tt.s[i], tt.points[i]
    t0 = time.perf_counter()
    hold = max(0.0, float(t[1] - t[0] - (s[1] - s[0]) / d.v_max))
    extra = d.v_max * hold
    try:
        segments = dubins.fillet(pts, d.min_turn_radius)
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


def _solve_all(scenario, sched, cfg, per_piece, radius, stretch, progress=None):
    """Trajectories of every drone at the least common stretch >= ``stretch`` that lets each
    meet its limits (bisection to 1 % on the drones that need more time)."""

    reach = scenario.obstacle_clearance + math.sqrt(2.0) * cfg.max_deviation + 1e-6
    planes = [
        None if d.fixed_speed else corridor_halfspaces(scenario, pts, reach)
        for d, pts in zip(scenario.drones, sched.timetable.points)
    ]

    problems: dict[int, _DroneProblem] = {}

    def attempt(i: int, alpha: float) -> DroneTrajectory | None:
        if i not in problems:
            tt = sched.timetable
            problems[i] = _DroneProblem(
                scenario, i, tt.points[i], tt.t[i], cfg, per_piece[i], radius[i], planes[i]
            )
        return problems[i].solve(alpha)

    n = len(scenario.drones)
    for i in range(n):
        if progress is not None:
            progress(i, n)
        if scenario.drones[i].fixed_speed:
            continue  # flown as lines and arcs (_fixed_speed), at its own speed
        if attempt(i, stretch) is not None:
            continue
        lo, hi = stretch, None
        alpha = stretch
        while hi is None:
            alpha *= cfg.stretch_step
            if alpha > cfg.max_stretch + 1e-9:
                raise InfeasibleError(
                    f"drone {scenario.drones[i].id}: its speed and acceleration limits cannot be met "
                    f"even with every time stretched by trajectory.max_stretch {cfg.max_stretch:g}",
                    "infeasible",
                )
            if attempt(i, alpha) is not None:
                hi = alpha
            else:
                lo = alpha
        while hi / lo > 1.01:
            mid = math.sqrt(lo * hi)
            if attempt(i, mid) is not None:
                hi = mid
            else:
                lo = mid
        stretch = hi
    trajs = [None if scenario.drones[i].fixed_speed else attempt(i, stretch) for i in range(n)]
    if any(t is None and not scenario.drones[i].fixed_speed for i, t in enumerate(trajs)):
        # A larger stretch only loosens the limits, so this is Clarabel failing numerically.
        bad = next(
            d.id for d, t in zip(scenario.drones, trajs) if t is None and not d.fixed_speed
        )
        raise InfeasibleError(
            f"drone {bad}: Clarabel failed numerically on the trajectory QP at stretch {stretch:.3f}; "
            f"try another trajectory.max_piece_time or samples_per_piece",
            "solver_error",
        )
    return trajs, stretch


def _verify_all(scenario: Scenario, trajs: list[DroneTrajectory], dt: float) -> Verification:
    motions = []
    for tr in trajs:
        t, p, v, a = _sample(tr, dt)
        motions.append(Motion(tr.drone, t, p, v, a))
    return verify(scenario, motions, piecewise_linear=False)
