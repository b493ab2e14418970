"""The MPC: its discretisation against an ODE solver, its solution against the same problem
stated directly in cvxpy (states as variables, no condensing), and its bounds."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from solver.stages.fidelity.controller import MPC, MPCSettings, lag_discretisation

N = 10


def _settings(**kw) -> MPCSettings:
    base = dict(
        dimension=3, horizon=N, block=2, step=0.1, lag=0.1, v_max=12.0, a_max=4.0, w_position=1.0,
        w_velocity=0.3, w_input=0.05, w_terminal=5.0, slack_linear=1000.0, slack_quadratic=100.0,
        obstacle_slots=1, neighbour_slots=1,
    )
    base.update(kw)
    return MPCSettings(**base)


def test_lag_discretisation_matches_an_ode_solver():
    h, tau, u, dist = 0.1, 0.13, 2.5, -0.4
    A, B, E = lag_discretisation(h, tau)
    x0 = np.array([1.0, -2.0, 0.7])

    def f(t, x):
        return [x[1], x[2] + dist, (u - x[2]) / tau]

    sol = solve_ivp(f, (0, h), x0, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(A @ x0 + B * u + E * dist, sol.y[:, -1], rtol=1e-9, atol=1e-11)


def _reference(speed: float) -> np.ndarray:
    x_ref = np.zeros((N + 1, 9))
    x_ref[:, 0] = speed * 0.1 * np.arange(N + 1)
    x_ref[:, 2] = 20.0
    x_ref[:, 3] = speed
    return x_ref


def _oracle(s: MPCSettings, x0, x_ref, u_ref, dist, normals, bounds):
    """The same problem in cvxpy: absolute states, dynamics as constraints, the deviation from
    the feed-forward held over each block."""
    A, B, E = (np.kron(m if m.ndim == 2 else m[:, None], np.eye(3)) for m in lag_discretisation(s.step, s.lag))
    nb = -(-N // s.block)
    U = cp.Variable((nb, 3))
    X = cp.Variable((N + 1, 9))
    cs = sorted(set(range(s.block - 1, N, s.block)) | {N - 1})
    sv = cp.Variable(len(cs), nonneg=True)
    so = cp.Variable(len(cs), nonneg=True)
    cons = [X[0] == x0]
    cost = 0
    for k in range(N):
        u = U[k // s.block] + u_ref[k]
        cons.append(X[k + 1] == A @ X[k] + B @ u + E @ dist[k])
        cons.append(cp.norm(u, 2) <= s.a_max)
        scale = s.w_terminal if k == N - 1 else 1.0
        dx = X[k + 1] - x_ref[k + 1]
        cost += scale * (s.w_position * cp.sum_squares(dx[:3]) + s.w_velocity * cp.sum_squares(dx[3:6]))
        cost += s.w_input * cp.sum_squares(u - u_ref[k])
    for ci, k in enumerate(cs):
        cons.append(cp.norm(X[k + 1, 3:6], 2) <= s.v_max + sv[ci])
        for m in range(normals.shape[1]):
            if np.isfinite(bounds[k, m]):
                cons.append(normals[k, m] @ X[k + 1, :3] + so[ci] >= bounds[k, m])
    cost += s.slack_linear * cp.sum(sv + so) + s.slack_quadratic * (cp.sum_squares(sv) + cp.sum_squares(so))
    cp.Problem(cp.Minimize(cost), cons).solve(solver=cp.CLARABEL)
    return U.value[0] + u_ref[0], X.value[:, :3], max(sv.value.max(), so.value.max())


@pytest.mark.parametrize(
    "case", ["free", "input_limit", "speed_limit", "wall", "wall_out_of_reach"]
)
def test_mpc_equals_the_direct_formulation(case):
    s = _settings()
    mpc = MPC(s)
    x_ref = _reference(10.0)
    dist = np.full((N, 3), [-0.3, 0.0, 0.0])
    # a feed-forward that cancels the drag and varies within the blocks (a gentle weave the
    # reference does not follow: the MPC trades the two)
    u_ref = -dist + np.column_stack([np.zeros(N), 0.4 * np.sin(np.arange(N)), np.zeros(N)])
    x0 = x_ref[0].copy()
    normals = np.zeros((N, 2, 3))
    bounds = np.full((N, 2), -np.inf)
    if case == "free":
        x0[:3] += [0.3, -0.2, 0.1]
    elif case == "input_limit":
        x0[3:6] += [-6.0, 3.0, 0.0]  # far behind: wants more than a_max
    elif case == "speed_limit":
        x_ref = _reference(11.9)
        x0 = x_ref[0].copy()
        x0[3] += 1.5
    elif case == "wall":
        x0[1] += 1.0
        normals[:, 0] = [0.0, 1.0, 0.0]  # y >= 0.5: the reference (y = 0) is behind the wall
        bounds[:, 0] = 0.5
    else:
        normals[:, 0] = [0.0, -1.0, 0.0]  # y <= 50: a wall in the distance is inactive
        bounds[:, 0] = -50.0
    sol = mpc.solve(x0, x_ref, u_ref, dist, normals, bounds)
    assert sol.ok
    u_want, p_want, slack_want = _oracle(s, x0, x_ref, u_ref, dist, normals, bounds)
    np.testing.assert_allclose(sol.command, u_want, atol=2e-3)
    np.testing.assert_allclose(sol.positions, p_want, atol=2e-3)
    assert sol.slack == pytest.approx(slack_want, abs=1e-3)
    assert np.linalg.norm(sol.inputs, axis=1).max() <= s.a_max + 1e-4  # the cone, as solved
    if case in ("free", "wall_out_of_reach"):
        assert sol.iterations == 0  # the unconstrained optimum was feasible: no solver call
    else:
        assert sol.iterations > 0


def test_mpc_respects_its_bounds_on_random_states():
    rng = np.random.default_rng(11)
    s = _settings(a_max=3.0)
    mpc = MPC(s)
    x_ref = _reference(10.0)
    normals = np.zeros((N, 2, 3))
    bounds = np.full((N, 2), -np.inf)
    normals[:, 0] = [0.0, 1.0, 0.0]
    bounds[:, 0] = -1.0
    for _ in range(30):
        x0 = x_ref[0].copy()
        x0[:3] += rng.normal(scale=1.0, size=3)
        x0[3:6] += rng.normal(scale=3.0, size=3)
        sol = mpc.solve(x0, x_ref, np.zeros((N, 3)), np.zeros((N, 3)), normals, bounds)
        assert sol.ok
        assert np.linalg.norm(sol.inputs, axis=1).max() <= s.a_max + 1e-4  # the cone, as solved
        # the wall holds at the constrained steps unless a slack says it was given up
        cs = sorted(set(range(s.block - 1, N, s.block)) | {N - 1})
        y = sol.positions[1:, 1][cs]
        assert np.all(y >= -1.0 - sol.slack - 1e-4)


def test_one_batch_of_drones_with_their_own_limits_equals_each_drone_against_the_oracle():
    """solve_many on drones that differ in v_max and a_max, some free and some constrained:
    each row equals the direct formulation at that drone's limits."""
    s = _settings()
    mpc = MPC(s)
    rng = np.random.default_rng(4)
    x_ref = _reference(10.0)
    dist = np.zeros((N, 3))
    u_ref = np.zeros((N, 3))
    limits = [(12.0, 4.0), (9.5, 4.0), (12.0, 2.0), (14.0, 6.0)]
    x0 = np.tile(x_ref[0], (4, 1))
    x0[:, :3] += rng.normal(scale=0.3, size=(4, 3))
    x0[2, 3:6] += [-6.0, 3.0, 0.0]  # wants more than its a_max of 2
    normals = np.zeros((4, N, 2, 3))
    bounds = np.full((4, N, 2), -np.inf)
    normals[3, :, 0] = [0.0, 1.0, 0.0]  # drone 3 behind a wall y >= 0.5
    bounds[3, :, 0] = 0.5
    out = mpc.solve_many(
        x0, np.tile(x_ref, (4, 1, 1)), np.tile(u_ref, (4, 1, 1)), np.tile(dist, (4, 1, 1)), normals, bounds,
        np.array([v for v, _ in limits]), np.array([a for _, a in limits]),
    )
    assert out.ok.all()
    assert (out.iterations > 0).tolist() == [False, True, True, True]  # drone 1: the reference flies above its 9.5
    for i, (v_max, a_max) in enumerate(limits):
        mine = _settings(v_max=v_max, a_max=a_max)
        u_want, p_want, _ = _oracle(mine, x0[i], x_ref, u_ref, dist, normals[i], bounds[i])
        np.testing.assert_allclose(out.commands[i], u_want, atol=2e-3)
        np.testing.assert_allclose(out.positions[i], p_want, atol=2e-3)
