"""Damped least squares over a large batch in struct-of-arrays layout (the batched Jacobian
methods' normal equations, :func:`ikcore.solvers.jacobian.damped_step`).

Batched numpy keeps a batch as arrays of small matrices (``J`` of shape (B, m, n)) and spends
~0.1 µs per tiny matrix product; here a batch is a set of *rows over the batch* — ``J`` (m, n, b),
``r`` (m, b) — so every operation is one element-wise numpy call over b problems and the normal
equations are assembled and Cholesky-solved entry by entry. (The Levenberg–Marquardt batch on a
serial chain runs in the compiled kernel instead, :mod:`ikcore.compiled._lm`.)
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

__all__ = ["chol_solve_soa", "damped_soa"]


def chol_solve_soa(A: Any, r: Array) -> Array:
    """Solve ``A x = r`` for symmetric positive definite A given as rows of (b,) arrays (a
    (k, k, b) array or nested lists; only ``A[i][j]``, j ≤ i, is read); r (k, b) → x (k, b).
    Cholesky entry by entry: ~k³/6 element-wise numpy calls over the batch instead of b tiny
    LAPACK calls — several times faster at b = 10,000."""
    k = r.shape[0]
    L: list[list[Any]] = [[None] * k for _ in range(k)]
    inv = [None] * k
    for j in range(k):
        s = A[j][j]
        for t in range(j):
            s = s - L[j][t] * L[j][t]
        ljj = np.sqrt(np.maximum(s, 1e-300))
        inv[j] = 1.0 / ljj  # type: ignore[call-overload]
        for i in range(j + 1, k):
            s = A[i][j]
            for t in range(j):
                s = s - L[i][t] * L[j][t]
            L[i][j] = s * inv[j]
    y: list[Any] = [None] * k
    for i in range(k):
        s = r[i]
        for t in range(i):
            s = s - L[i][t] * y[t]
        y[i] = s * inv[i]
    x: list[Any] = [None] * k
    for i in range(k - 1, -1, -1):
        s = y[i]
        for t in range(i + 1, k):
            s = s - L[t][i] * x[t]
        x[i] = s * inv[i]
    return np.array(x)


def damped_soa(J: Array, r: Array, lam: Array) -> Array:
    """``(JᵀJ + λI)⁻¹ Jᵀ r`` for J (m, n, b), r (m, b), λ (b,) → (n, b), in the smaller form."""
    m, n, _ = J.shape
    if m <= n:
        A = [
            [np.einsum("nb,nb->b", J[i], J[j]) + (lam if i == j else 0.0) for j in range(i + 1)]
            for i in range(m)
        ]
        y = chol_solve_soa(A, r)
        return np.einsum("mnb,mb->nb", J, y)
    A = [
        [np.einsum("mb,mb->b", J[:, i], J[:, j]) + (lam if i == j else 0.0) for j in range(i + 1)]
        for i in range(n)
    ]
    return chol_solve_soa(A, np.einsum("mnb,mb->nb", J, r))
