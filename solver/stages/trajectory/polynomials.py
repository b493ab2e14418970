"""Polynomial algebra of the minimum-snap pieces: the basis, the Gram matrix of a derivative,
the layout of the unknowns, the closed form and the free variables (see the package docstring)."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from ...linalg import exact_inverse, mat_mul
from .minsnap_kernel import endpoint_closed_form

FloatArray = NDArray[np.float64]


# ----------------------------------------------------------------------------------------------
# Polynomial algebra
# ----------------------------------------------------------------------------------------------


def _falling(j: NDArray[np.int64], r: int) -> FloatArray:
    """``j! / (j - r)!`` (0 where j < r)."""
    out = np.ones(len(j), dtype=float)
    for q in range(r):
        out *= j - q
    return np.where(j >= r, out, 0.0)


def basis(tau: FloatArray, r: int, degree: int) -> FloatArray:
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
class Layout:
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


def layout(
    points: FloatArray, times: FloatArray, r: int, degree: int, fixed: NDArray[np.bool_] | None = None
) -> Layout:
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
    b0 = {q: basis(np.array([0.0]), q, degree)[0] for q in range(4)}
    b1 = {q: basis(np.array([1.0]), q, degree)[0] for q in range(4)}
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
    return Layout(n, N, T, hess, scale, rows[:count], rhs[:count], hover, points, fixed)


def closed_form(
    points: FloatArray, times: FloatArray, r: int = 4, degree: int = 7, fixed: NDArray[np.bool_] | None = None
) -> tuple[FloatArray, float]:
    """Unconstrained minimum-snap (``r = 4``) coefficients (n, D + 1, 3) and cost.

    Degree 7 (eight coefficients = position and three derivatives at each end of a piece) uses
    the endpoint-derivative form (:func:`closed_form_endpoints`); other degrees the KKT system
    ``[[2H, A^T], [A, 0]] [c; lambda] = [0; b]`` (:func:`solve_layout`).
    """
    fixed = np.ones(len(points), dtype=bool) if fixed is None else fixed
    if degree == 7:
        return closed_form_endpoints(points, times, fixed, r)
    return solve_layout(layout(points, times, r, degree, fixed))


@functools.cache
def endpoint_inverse(degree: int) -> FloatArray:
    """``E^-1`` (D + 1, D + 1), shared (not to be written): ``E`` has the rows of position and its first three
    derivatives at ``tau = 0`` and ``1``, then the unit rows of coefficients 8..D (the Hermite
    system of degree 7 for ``D = 7``); exact (:func:`solver.linalg.exact_inverse`), once per
    degree."""
    e = np.vstack(
        [basis(np.array([0.0]), q, degree) for q in range(4)]
        + [basis(np.array([1.0]), q, degree) for q in range(4)]
        + [np.eye(degree + 1)[j : j + 1] for j in range(8, degree + 1)]
    )
    return exact_inverse(e)


def endpoint_maps(r: int) -> tuple[FloatArray, FloatArray]:
    """``M`` (8, 8) from endpoint derivatives in scaled time to the coefficients of a degree-7
    piece, and ``R = M^T G_r M``, the cost matrix in endpoint derivatives."""
    key = r
    if key not in _ENDPOINT_CACHE:
        m = endpoint_inverse(7)
        _ENDPOINT_CACHE[key] = (m, mat_mul(mat_mul(m.T, gram(r, 7)), m))
    return _ENDPOINT_CACHE[key]


_ENDPOINT_CACHE: dict[int, tuple[FloatArray, FloatArray]] = {}


def closed_form_endpoints(
    points: FloatArray, times: FloatArray, fixed: NDArray[np.bool_], r: int = 4
) -> tuple[FloatArray, float]:
    """The degree-7 closed form in endpoint derivatives, compiled
    (:func:`solver.stages.trajectory.minsnap_kernel.endpoint_closed_form`), and its cost
    ``J = sum_k T_k^(1 - 2r) c_k^T G_r c_k`` from the scaled-time coefficients ``c_k`` of each
    piece: a sum of terms that are each at least 0, so that rounding cannot make it negative."""
    m_map, r_tau = endpoint_maps(r)
    times = np.ascontiguousarray(times, dtype=float)
    coeffs = endpoint_closed_form(
        np.ascontiguousarray(points, dtype=float),
        times,
        np.ascontiguousarray(fixed, dtype=np.bool_),
        m_map,
        r_tau,
        r,
    )
    weights = np.diff(times) ** (1 - 2 * r)
    cost = float(np.einsum("kic,ij,kjc,k->", coeffs, gram(r, 7), coeffs, weights))
    return coeffs, cost


def solve_layout(lay: Layout) -> tuple[FloatArray, float]:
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


def free_map(lay: Layout) -> tuple[sparse.csr_matrix, FloatArray]:
    """``G`` (nN, nz) and ``g_0`` (nN, 3) with ``c = G z + g_0`` for every coefficient vector
    that meets the equalities of :func:`layout`, ``z`` (nz, 3) the free quantities.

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
    inv = endpoint_inverse(D)
    index = _free_index(lay)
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


def _free_index(lay: Layout) -> dict[tuple[int, int], int]:
    """The column of each free quantity of :func:`free_map`: ``(m, 0)`` the position of free
    knot ``m``; ``(m, q)`` derivative ``q`` = 1, 2, 3 of a knot not at an end or a hover;
    ``(-1 - k, j)`` coefficient ``j >= 8`` of piece ``k`` unless it is a hover."""
    n, N = lay.n, lay.N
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
    return index
