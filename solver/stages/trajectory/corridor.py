"""The minimum-snap problem of one drone: limits and the safe corridor at samples, the QP on a
working set of them (cvxpy and Clarabel), and the stretch search's per-drone problem."""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from ...errors import RunFailure
from ...geometry import convex_argmin_on_segments
from ...scenario import Scenario
from .config import TrajectoryConfig
from .knots import knots_of
from .model import DroneTrajectory
from .polynomials import Layout, basis, closed_form_endpoints, free_map, layout, solve_layout

FloatArray = NDArray[np.float64]


# ----------------------------------------------------------------------------------------------
# Constraints at samples
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Samples:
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


def corridor_samples(
    lay: Layout,
    segments: FloatArray,
    halfspaces: list[tuple[FloatArray, FloatArray]],
    per_piece: NDArray[np.int64],
    radius: FloatArray,
) -> Samples:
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
            blocks[q].append(basis(tau, q, degree) / lay.durations[k] ** q)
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

    return Samples(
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


def corridor_excess(
    scenario: Scenario, smp: Samples, c: FloatArray, v_lim: float, a_lim: float, alpha: float = 1.0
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
    smp: Samples,
    c: FloatArray,
    keep: float,
    alpha: float = 1.0,
    tol: float = 1e-7,
) -> bool:
    """Whether coefficients (nN, 3) meet every sampled inequality (limits scaled by ``keep``) when
    every duration is stretched by ``alpha``."""
    excess = corridor_excess(scenario, smp, c, keep * drone.v_max, keep * drone.a_max, alpha)
    return all(not np.any(e > tol) for e in excess.values())


COST_SPREAD = 1e8
"""Largest ratio of two pieces' cost weights ``w_k = T_k^(1 - 2r)`` in the conic program."""


def cost_factor(lay: Layout, spread: float | None = None) -> FloatArray:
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
        self, scenario: Scenario, lay: Layout, smp: Samples, reference: FloatArray | None = None
    ) -> None:
        import cvxpy as cp

        self.cp = cp
        self.scenario, self.lay, self.smp = scenario, lay, smp
        g, g0 = free_map(lay)
        self.g, self.g0 = g, g0
        factor = sparse.csr_matrix(cost_factor(lay))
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
        excess = corridor_excess(self.scenario, self.smp, c, v_lim, a_lim)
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
            excess = corridor_excess(self.scenario, self.smp, self.g0, v_lim, a_lim)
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
        excess = corridor_excess(self.scenario, self.smp, c, v_lim, a_lim)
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
        problem = cp.Problem(cp.Minimize(cp.sum_squares(cost_factor(lay) @ C)), cons)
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


def solve_qp(scenario: Scenario, drone, lay: Layout, smp: Samples, keep: float) -> FloatArray:
    """The constrained problem at the base times (a one-off :class:`_QP`)."""
    c = _QP(scenario, lay, smp).solve(drone.id, keep * drone.v_max, keep * drone.a_max)
    if c is None:
        raise _NeedsStretch
    return c


class DroneProblem:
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
        knots, self.ktimes, fixed, segments, parent = knots_of(points, times, cfg.max_piece_time)
        self.lay = layout(knots, self.ktimes, self.r, cfg.degree, fixed)
        coeffs, _ = (
            closed_form_endpoints(knots, self.ktimes, fixed, self.r)
            if cfg.degree == 7
            else solve_layout(self.lay)
        )
        self.closed = coeffs.reshape(self.lay.n * self.lay.N, 3)
        # at least 10 samples on every polynomial piece, and each timetable piece keeps at least
        # its own sample count, shared by its parts
        parts = np.bincount(parent, minlength=len(per_piece))
        sub = np.maximum(10, np.ceil(per_piece[parent] / parts[parent]).astype(np.int64) + 1)
        self.smp = corridor_samples(self.lay, segments, [halfspaces[k] for k in parent], sub, radius[parent])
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


