"""Small linear algebra with the same bits on every processor.

numpy hands ``a @ b``, ``np.dot``, ``np.linalg.norm`` of a vector and ``np.linalg.inv`` to BLAS
and LAPACK (OpenBLAS in the wheels), whose kernels are chosen for the processor at start-up
(``OPENBLAS_CORETYPE``): each sums in its own order, with or without fused multiply-adds, so
the last bits of a result differ between processors. A plan must not (a corner's turn angle
from ``u1 @ u2`` once moved a conflict box by 1e-12 m, and the schedule then picked another of
two equally good routes: docs/determinism.md). The planning chain uses these instead: sums in
a fixed order through ``numpy.multiply(...).sum()`` and ``einsum`` (neither calls BLAS, and
each is the same loop on every processor), and rational arithmetic for the inverses of the
small integer matrices of the Hermite maps. The closed loop's filter and controller keep BLAS
(see the docs).
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def vec_dot(a: FloatArray, b: FloatArray) -> float:
    """``a . b`` of two vectors ``(k,)``, summed in a fixed order (numpy's pairwise sum, the
    same on every processor).

    Not ``a @ b`` nor ``np.dot``, which call BLAS (see the module docstring). Rows of arrays go
    through ``einsum``, which does not.
    """
    return float(np.multiply(a, b).sum())


def vec_norm(v: FloatArray) -> float:
    """``|v|`` of a vector ``(k,)`` (``np.linalg.norm`` of a vector calls BLAS; see
    :func:`vec_dot`)."""
    return math.sqrt(vec_dot(v, v))


def mat_mul(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a @ b`` of an array ``(..., k)`` and a matrix ``(k, m)`` or a vector ``(k,)``, without
    BLAS (see :func:`vec_dot`): the same bits on every processor."""
    b = np.asarray(b)
    return np.einsum("...k,k->...", a, b) if b.ndim == 1 else np.einsum("...k,km->...m", a, b)


def exact_inverse(a: FloatArray) -> FloatArray:
    """The inverse of a small matrix of integers, in rational arithmetic and rounded once.

    ``np.linalg.inv`` would run LAPACK on the processor's BLAS kernels; the Hermite maps of the
    flights and of the minimum-snap pieces are exact rationals, so they are the same numbers
    everywhere (and correctly rounded).

    Raises
    ------
    ValueError
        When ``a`` has a non-integer entry or is singular.
    """
    n = len(a)
    if not np.array_equal(a, np.round(a)):
        raise ValueError("exact_inverse: the matrix must have integer entries")
    rows = [[Fraction(int(x)) for x in a[i]] + [Fraction(int(i == j)) for j in range(n)] for i in range(n)]
    for c in range(n):
        pivot = next((r for r in range(c, n) if rows[r][c] != 0), None)
        if pivot is None:
            raise ValueError("exact_inverse: the matrix is singular")
        rows[c], rows[pivot] = rows[pivot], rows[c]
        head = rows[c][c]
        rows[c] = [x / head for x in rows[c]]
        for r in range(n):
            if r != c and rows[r][c] != 0:
                f = rows[r][c]
                rows[r] = [x - f * y for x, y in zip(rows[r], rows[c])]
    return np.array([[float(x) for x in row[n:]] for row in rows])


__all__ = ["exact_inverse", "mat_mul", "vec_dot", "vec_norm"]
