"""Tracking controllers of the ``fidelity`` stage: a model-predictive controller and a
feed-forward + PD baseline.

**Prediction model** (per axis, exact zero-order-hold discretisation over the control step
``h``): state ``x = (p, v, a)``, input the commanded acceleration ``u``,

    p' = v,    v' = a + d,    a' = (u - a) / tau,

with ``tau`` the actuator lag and ``d`` a known disturbance (the quadratic drag at the reference
velocity relative to the estimated wind), held over the step: ``x_{k+1} = A x_k + B u_k + E d_k``
with ``[A B E] = expm([[Ac, Bc, Ec], [0, 0, 0]] h)[:3]``.

**Problem**, in deviations ``dx = x - x_ref``, ``du = u - u_ref`` from the reference and its
feed-forward, condensed to the inputs ``dU`` (``dX = Sx dx_0 + Su dU + Sc c``):

    min  sum_k w_p |dp_k|^2 + w_v |dv_k|^2 + w_u |du_k|^2   (step N: weights x w_terminal)
         + rho sum_k (s_v,k + s_o,k) + rho / 10 sum_k (s_v,k^2 + s_o,k^2)
    s.t. |u_k| <= a_max                          (second-order cone, hard)
         |v_k| <= v_max + s_v,k                  (second-order cone, soft)
         n . p_k + s_o,k >= n . c + clearance    (per obstacle slot: the tangent plane at the
                                                 obstacle point c nearest to the predicted
                                                 p_k, n the unit normal from it)
         n . (p_k - q_k) + s_o,k >= separation   (per neighbour slot: q_k that drone's
                                                 predicted position, n the unit vector from it)
         s >= 0

The slacks carry an exact (linear) penalty, so the problem is always feasible and a constraint
is only given up when it cannot be met. **Solving**: when the unconstrained optimum meets every
constraint it is the solution (most steps: a linear map, microseconds); otherwise Clarabel
solves the conic problem, set up once, with only ``q``, ``b`` and the avoidance rows of ``A``
updated each step.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.linalg
import scipy.sparse as sp
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
_INF = 1e30


def lag_discretisation(h: float, tau: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per-axis ``(A (3, 3), B (3,), E (3,))`` of ``p' = v, v' = a + d, a' = (u - a) / tau``."""
    m = np.zeros((5, 5))
    m[0, 1] = 1.0
    m[1, 2] = 1.0
    m[2, 2] = -1.0 / tau
    m[2, 3] = 1.0 / tau
    m[1, 4] = 1.0
    phi = scipy.linalg.expm(m * h)
    return phi[:3, :3], phi[:3, 3], phi[:3, 4]


@dataclass(frozen=True)
class MPCSettings:
    """What :class:`MPC` needs (taken from :class:`FidelityConfig` and the drone)."""

    dimension: int
    horizon: int
    """N steps."""
    block: int
    """Steps over which the input's deviation from the feed-forward is held (move blocking;
    1: a new deviation every step)."""
    step: float
    """h [s]."""
    lag: float
    """tau [s]."""
    v_max: float
    a_max: float
    w_position: float
    w_velocity: float
    w_input: float
    w_terminal: float
    slack_linear: float
    slack_quadratic: float
    obstacle_slots: int
    neighbour_slots: int


@dataclass
class MPCSolution:
    """One MPC step's outcome."""

    command: FloatArray
    """(d,) u_0 [m/s^2]."""
    positions: FloatArray
    """(N + 1, d) predicted p_0..p_N [m]."""
    slack: float
    """Largest slack of the solution [m or m/s]."""
    solve_ms: float
    """Wall time of update + solve [ms]."""
    ok: bool
    """Clarabel reported 'solved' or 'almost solved', or the fast path held (else the caller
    falls back)."""
    iterations: int = 0
    inputs: FloatArray | None = None
    """(N, d) the planned commands ``u_ref + du`` as solved (before the final clip to
    ``a_max`` of ``command``) [m/s^2]."""


@dataclass
class MPCBatch:
    """One MPC step of n drones (the fields of :class:`MPCSolution` with a leading axis n;
    ``commands`` and ``positions`` are zero where ``ok`` is false)."""

    commands: FloatArray
    """(n, d) [m/s^2]."""
    positions: FloatArray
    """(n, N + 1, d) [m]."""
    slack: FloatArray
    """(n,) [m or m/s]; inf where not solved."""
    solve_ms: FloatArray
    """(n,) wall time [ms]: the fast path's share of the batch, plus the conic solve if any."""
    ok: NDArray[np.bool_]
    iterations: NDArray[np.int64]
    """(n,) Clarabel's iterations (0: the fast path held)."""
    inputs: FloatArray
    """(n, N, d) planned commands before the final clip [m/s^2]."""


def _prediction(a: FloatArray, b: FloatArray, n_h: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The horizon's prediction ``dX = Sx dx0 + Su dU + Sc c`` of the model ``x+ = A x + B u + c``
    over ``n_h`` steps: ``Sx`` (N nx, nx), ``Su`` (N nx, N d) and ``Sc`` (N nx, N nx), block lower
    triangular."""
    nx, d = b.shape
    powers = [np.eye(nx)]
    for _ in range(n_h):
        powers.append(a @ powers[-1])
    sx = np.vstack(powers[1:])
    su = np.zeros((n_h * nx, n_h * d))
    sc = np.zeros((n_h * nx, n_h * nx))
    for k in range(1, n_h + 1):
        for j in range(k):
            blk = powers[k - 1 - j]
            su[(k - 1) * nx : k * nx, j * d : (j + 1) * d] = blk @ b
            sc[(k - 1) * nx : k * nx, j * nx : (j + 1) * nx] = blk
    return sx, su, sc


class MPC:
    """Linear MPC in condensed form for the drones that share its settings (their speed and
    acceleration limits may differ: :meth:`solve_many`), built once: the condensed matrices and
    the conic problem's structure; each step updates only ``q``, ``b`` and the avoidance rows
    of ``A`` (see the module docstring)."""

    def __init__(self, s: MPCSettings) -> None:
        self.s = s
        d, n_h = s.dimension, s.horizon
        a1, b1, e1 = lag_discretisation(s.step, s.lag)
        eye = np.eye(d)
        self.A = np.kron(a1, eye)
        self.B = np.kron(b1[:, None], eye)
        self.E = np.kron(e1[:, None], eye)
        nx = self.nx = 3 * d
        self.slots = s.obstacle_slots + s.neighbour_slots
        sx, su, sc = _prediction(self.A, self.B, n_h)
        # move blocking: the input is held over blocks of `block` steps
        nb = -(-n_h // s.block)
        blocks = np.arange(n_h) // s.block
        t_map = np.kron(np.eye(nb)[blocks], np.eye(d))  # (N d, nb d): dU_steps = T dU
        su = su @ t_map
        self._t_map = t_map
        wx = np.zeros(n_h * nx)
        for k in range(1, n_h + 1):
            scale = s.w_terminal if k == n_h else 1.0
            wx[(k - 1) * nx : (k - 1) * nx + d] = s.w_position * scale
            wx[(k - 1) * nx + d : (k - 1) * nx + 2 * d] = s.w_velocity * scale
        hess = su.T @ (wx[:, None] * su) + s.w_input * (t_map.T @ t_map)
        self._gain = np.linalg.solve(hess, su.T * wx[None, :])  # dU* = -gain (Sx dx0 + Sc c)
        self._sx, self._su, self._sc = sx, su, sc
        self._wx = wx
        pos_rows = np.array([(k - 1) * nx + j for k in range(1, n_h + 1) for j in range(d)])
        self._su_p = su[pos_rows].reshape(n_h, d, nb * d)  # dp_k = Su_p[k] dU + ...
        self._su_v = su[pos_rows + d].reshape(n_h, d, nb * d)
        self._width = (blocks + 1) * d  # columns of dU that step k + 1 depends on

        # state constraints at the end of each input block (and at step N): between two such
        # steps the motion is nearly straight, and a half-space or ball holding at both ends
        # holds along the chord
        cs = np.unique(np.append(np.arange(s.block - 1, n_h, s.block), n_h - 1))
        self._cs = cs
        n_c = len(cs)
        # conic problem in y = (dU, s_v (n_c), s_o (n_c)):  A y + r = b,  r in K
        nu = nb * d
        n = nu + 2 * n_c
        self.nu = nu
        rows, cols, vals, b, cones, first_avo = self._cone_rows(blocks)
        order = sp.coo_matrix(
            (np.arange(1, len(vals) + 1, dtype=float), (rows, cols)), shape=(self.m, n)
        ).tocsc()
        perm = order.data.astype(np.int64) - 1
        inverse = np.empty_like(perm)
        inverse[perm] = np.arange(len(perm))
        # CSC positions of the avoidance coefficients, grouped per (step, slot)
        self._avo_pos = [[None] * self.slots for _ in range(n_c)]
        q = first_avo
        for ci, k in enumerate(cs):
            for m_ in range(self.slots):
                width = int(self._width[k])
                self._avo_pos[ci][m_] = inverse[q : q + width]
                q += width + 1
        self._A = order
        self._A.data = np.array(vals)[perm]
        self._b = np.array(b)
        p_mat = np.zeros((n, n))
        p_mat[:nu, :nu] = 2.0 * hess
        p_mat[nu:, nu:] = 2.0 * s.slack_quadratic * np.eye(2 * n_c)
        self._q = np.zeros(n)
        self._q[nu:] = s.slack_linear
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.presolve_enable = False  # keeps the rows, so that data can be updated
        settings.input_sparse_dropzeros = False
        settings.max_iter = 100
        settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-6
        settings.tol_ktratio = 1e-5
        self.solver = clarabel.DefaultSolver(
            sp.triu(sp.csc_matrix(p_mat)).tocsc(), self._q.copy(), self._A, self._b.copy(), cones, settings
        )

    def _cone_rows(self, blocks: NDArray[np.int64]) -> tuple[list, list, list, list, list, int]:
        """The constraint pattern of the conic problem in ``y = (dU, s_v, s_o)``, ``A y + r = b``
        with ``r`` in the cones, row by row: per step the input cone ``|u_ref_k + du_k| <=
        a_max``, per constrained step the speed cone ``|v_k| <= v_max + s_v,k`` and an
        avoidance row per slot (its values set every step), then ``s >= 0``. Sets the first rows
        of each part (``r_spd``, ``r_avo``, ``r_slk``) and ``m``; returns the triplets, ``b``,
        the cones and the index of the first avoidance value."""
        s, d, n_h, cs = self.s, self.s.dimension, self.s.horizon, self._cs
        n_c, nu = len(cs), self.nu
        n = nu + 2 * n_c
        rows: list[int] = []
        cols: list[int] = []
        vals: list[float] = []
        b = []
        cones = []
        row = 0
        for k in range(n_h):  # |u_ref_k + du_k| <= a_max
            b.append(s.a_max)
            row += 1
            for j in range(d):
                rows.append(row)
                cols.append(blocks[k] * d + j)
                vals.append(-1.0)
                b.append(0.0)
                row += 1
            cones.append(clarabel.SecondOrderConeT(d + 1))
        self.r_spd = row
        for ci, k in enumerate(cs):  # |v_k| <= v_max + s_v,k
            rows.append(row)
            cols.append(nu + ci)
            vals.append(-1.0)
            b.append(s.v_max)
            row += 1
            for j in range(d):
                for c in range(self._width[k]):
                    rows.append(row)
                    cols.append(c)
                    vals.append(-self._su_v[k, j, c])
                b.append(0.0)
                row += 1
            cones.append(clarabel.SecondOrderConeT(d + 1))
        self.r_avo = row
        first_avo = len(vals)
        for ci, k in enumerate(cs):  # n . p_k + s_o,k >= lb  (values set every step)
            for _m in range(self.slots):
                for c in range(self._width[k]):
                    rows.append(row)
                    cols.append(c)
                    vals.append(0.0)
                rows.append(row)
                cols.append(nu + n_c + ci)
                vals.append(-1.0)
                b.append(0.0)
                row += 1
        self.r_slk = row
        for c in range(nu, n):  # s >= 0
            rows.append(row)
            cols.append(c)
            vals.append(-1.0)
            b.append(0.0)
            row += 1
        cones.append(clarabel.NonnegativeConeT(row - self.r_avo))
        self.m = row
        return rows, cols, vals, b, cones, first_avo

    def solve(
        self,
        x0: FloatArray,
        x_ref: FloatArray,
        u_ref: FloatArray,
        dist: FloatArray,
        normals: FloatArray,
        bounds: FloatArray,
    ) -> MPCSolution:
        """Solve one step of one drone at the settings' limits (:meth:`solve_many` for one row).

        Parameters
        ----------
        x0
            (3d,) current state ``(p, v, a)`` (the estimate and the actuator model).
        x_ref
            (N + 1, 3d) reference states ``(p, v, a)`` at steps 0..N [m, m/s, m/s^2].
        u_ref
            (N, d) feed-forward input over steps 0..N-1 [m/s^2].
        dist
            (N, d) known acceleration disturbance over steps 0..N-1 [m/s^2].
        normals
            (N, slots, d) avoidance normals for steps 1..N (zeros for an unused slot).
        bounds
            (N, slots) right-hand sides ``lb`` of ``n . p_k + s >= lb`` (-inf unused).
        """
        t0 = time.perf_counter()
        out = self.solve_many(
            x0[None], x_ref[None], u_ref[None], dist[None], normals[None], bounds[None],
            np.array([self.s.v_max]), np.array([self.s.a_max]),
        )
        solve_ms = (time.perf_counter() - t0) * 1e3
        return MPCSolution(
            out.commands[0], out.positions[0], float(out.slack[0]), solve_ms, bool(out.ok[0]),
            int(out.iterations[0]), out.inputs[0],
        )

    def solve_many(
        self,
        x0: FloatArray,
        x_ref: FloatArray,
        u_ref: FloatArray,
        dist: FloatArray,
        normals: FloatArray,
        bounds: FloatArray,
        v_max: FloatArray,
        a_max: FloatArray,
    ) -> MPCBatch:
        """Solve one step of ``n`` drones that share the settings but their limits ``v_max``,
        ``a_max`` (n,); the other arguments are those of :meth:`solve` with a leading axis n.

        With ``x = x_ref + dx``, ``u = u_ref + du``: ``dx_{k+1} = A dx_k + B du_k + c_k``,
        ``c_k = A x_ref,k + B u_ref,k + E d_k - x_ref,k+1``, so ``dX = Sx dx_0 + Su dU + Sc c``.
        **Fast path**, for all drones at once: the unconstrained optimum ``dU* = -H^-1 Su' Wx
        (Sx dx_0 + Sc c)`` is the solution whenever it meets every constraint with zero slack
        (convex problem, all multipliers zero). The drones for which it does not go one by one
        to Clarabel (the problem's data updated for each).
        """
        s = self.s
        d, n_h, nx = s.dimension, s.horizon, self.nx
        n = len(x0)
        t0 = time.perf_counter()
        dx0 = x0 - x_ref[:, 0]
        c = x_ref[:, :-1] @ self.A.T + u_ref @ self.B.T + dist @ self.E.T - x_ref[:, 1:]
        free = dx0 @ self._sx.T + c.reshape(n, -1) @ self._sc.T  # dX without inputs, (n, N nx)
        du = -free @ self._gain.T
        dxs = (free + du @ self._su.T).reshape(n, n_h, nx)
        p_ref, v_ref = x_ref[:, 1:, :d], x_ref[:, 1:, d : 2 * d]
        pos = p_ref + dxs[:, :, :d]
        vel = v_ref + dxs[:, :, d : 2 * d]
        u_all = u_ref + (du @ self._t_map.T).reshape(n, n_h, d)
        cs = self._cs
        normals, bounds = normals[:, cs], bounds[:, cs]
        active = bounds > -np.inf
        lhs = np.einsum("iksj,ikj->iks", normals, pos[:, cs])
        feasible = (
            np.all(np.einsum("ikj,ikj->ik", u_all, u_all) <= a_max[:, None] ** 2, axis=1)
            & np.all(np.einsum("ikj,ikj->ik", vel[:, cs], vel[:, cs]) <= v_max[:, None] ** 2, axis=1)
            & np.all(np.where(active, lhs >= bounds, True), axis=(1, 2))
        )
        fast_ms = (time.perf_counter() - t0) * 1e3 / n
        solve_ms = np.full(n, fast_ms)
        iterations = np.zeros(n, dtype=np.int64)
        slack = np.zeros(n)
        ok = np.ones(n, dtype=bool)
        for i in np.flatnonzero(~feasible):
            t1 = time.perf_counter()
            y, iterations[i], ok[i] = self._conic(
                free[i], u_ref[i], p_ref[i], v_ref[i], normals[i], bounds[i], active[i], v_max[i], a_max[i]
            )
            if ok[i]:
                du_i = y[: self.nu]
                dxs_i = (free[i] + self._su @ du_i).reshape(n_h, nx)
                pos[i] = p_ref[i] + dxs_i[:, :d]
                u_all[i] = u_ref[i] + (self._t_map @ du_i).reshape(n_h, d)
                slack[i] = float(max(0.0, y[self.nu :].max()))
            else:
                slack[i] = math.inf
            solve_ms[i] += (time.perf_counter() - t1) * 1e3
        u0 = u_all[:, 0].copy()
        norm = np.sqrt(np.einsum("ij,ij->i", u0, u0))
        over = norm > a_max  # the solver's tolerance
        u0[over] *= (a_max[over] / norm[over])[:, None]
        u0[~ok] = 0.0
        positions = np.concatenate([x0[:, None, :d], pos], axis=1)
        positions[~ok] = 0.0
        return MPCBatch(u0, positions, slack, solve_ms, ok, iterations, u_all)

    def _conic(
        self,
        free: FloatArray,
        u_ref: FloatArray,
        p_ref: FloatArray,
        v_ref: FloatArray,
        normals: FloatArray,
        bounds: FloatArray,
        active: NDArray[np.bool_],
        v_max: float,
        a_max: float,
    ) -> tuple[FloatArray, int, bool]:
        """Clarabel on one drone's conic problem (``normals``, ``bounds`` at the constrained
        steps already); its solution ``y``, iterations and whether it solved."""
        s = self.s
        d, n_h, nx = s.dimension, s.horizon, self.nx
        cs = self._cs
        free_r = free.reshape(n_h, nx)
        q = self._q.copy()
        q[: self.nu] = 2.0 * self._su.T @ (self._wx * free)
        b = self._b.copy()
        acc = b[: self.r_spd].reshape(n_h, d + 1)
        acc[:, 0] = a_max
        acc[:, 1:] = u_ref
        spd = b[self.r_spd : self.r_avo].reshape(len(cs), d + 1)
        spd[:, 0] = v_max
        spd[:, 1:] = v_ref[cs] + free_r[cs, d : 2 * d]
        base = np.einsum("ksj,kj->ks", normals, p_ref[cs] + free_r[cs, :d])
        lb = np.where(active, bounds, base - 1e3)
        b[self.r_avo : self.r_slk] = (base - lb).reshape(-1)
        data = self._A.data
        for ci, k in enumerate(cs):
            coef = -np.einsum("sj,jc->sc", normals[ci], self._su_p[k][:, : self._width[k]])
            for m_ in range(self.slots):
                data[self._avo_pos[ci][m_]] = coef[m_]
        self.solver.update(q=q, b=b, A=data)
        sol = self.solver.solve()
        ok = str(sol.status) in ("Solved", "AlmostSolved")
        return np.array(sol.x), int(sol.iterations), ok


def pd_command(
    p_hat: FloatArray,
    v_hat: FloatArray,
    ref_p: FloatArray,
    ref_v: FloatArray,
    u_ff: FloatArray,
    kp: float,
    kd: float,
) -> FloatArray:
    """Feed-forward + PD: ``u = u_ff + kp (r - p_hat) + kd (r' - v_hat)`` (the plant saturates)."""
    return u_ff + kp * (ref_p - p_hat) + kd * (ref_v - v_hat)
