"""The position sweeps of a serial chain (numba): the site position (and z axis) of many
configurations, in float32 rows — the analysis' sampled reachability maps (100,000
configurations each). One entry point, :func:`chain_points`.

The kinematics is the chain kernel's own: the frame ``X = C_0 · M_1(q_1) · C_1 ⋯ M_n(q_n) · C_n``
built joint by joint with :func:`ikcore.compiled._lm._joint_row`, the step :func:`~ikcore.compiled._lm._kin`
(the pose and Jacobian of the solvers and of :func:`~ikcore.compiled._lm.chain_eval`) takes too, in
float64; only the end result is rounded to float32. (``C`` (n+1, 4, 4), ``jq`` (n,) q index and ``jr``
(n,) revolute flag of each moving joint: :class:`ikcore.kinematics.chain.SerialChain`'s arrays.)

What differs is the order of the loops, for speed: ``_kin`` runs one configuration at a time
(scalar); here a block of :data:`BLOCK` configurations goes through each joint together, row by
row of X, so the innermost loop runs over the block with no branch and no call, and LLVM
vectorises it (4 float64 lanes on AVX2). Its cos / sin are :func:`_sincos` — a polynomial that
vectorises too (the C library's ``cos`` / ``sin`` are one scalar call per value: for 100,000
Panda configurations ~8× the whole sweep). Measured on the Panda, 100,000 configurations: 4.7 ms
of CPU where the generated numpy code it replaced took 12.6 ms (same loaded 2-core machine).

Compile time: one entry point with one signature (:data:`SIGNATURES`), helpers ``inner``
(:func:`ikcore.compiled.njit`); scalar loops only (see :mod:`ikcore.compiled._lm`).
"""

from __future__ import annotations

import math

import numpy as np

from . import njit
from ._lm import _joint_row

__all__ = ["BLOCK", "LAZY", "SIGNATURES", "chain_points"]

#: Compiled on the first sweep (an analysis map) or by ``--warm``, not with the solvers' kernels:
#: a cold cache's first solve does not wait for it (:func:`ikcore.compiled.lazy_kernels`).
LAZY = True

#: Configurations per block: the block's frames X (12 × BLOCK float64), joint values and cos / sin
#: stay in the L1 / L2 cache.
BLOCK = 256

#: Largest |q| (rad) :func:`_sincos` reduces exactly (n · π/2 with n < 2^19: every product of the
#: reduction exact); beyond, the C library's cos / sin (one scalar call each).
SINCOS_RANGE = 1e5

#: The entry point and its one signature (compiled by :func:`ikcore.compiled.warm`).
SIGNATURES = {
    "chain_points": "void(float64[:, :, ::1], int64[::1], boolean[::1], float32[:, ::1], float32[:, ::1], "
    "float32[:, ::1])",
}


@njit(inner=True)
def _sincos(x):  # pragma: no cover - compiled
    """``(sin x, cos x)`` for |x| ≤ :data:`SINCOS_RANGE`, within 2 ulp (float64), with no call and
    no integer arithmetic (so that a loop over it vectorises): ``x = n π/2 + r``, |r| ≤ π/4, by
    Cody–Waite reduction with π/2 in three parts (each product with n exact), the minimax
    polynomials of fdlibm's ``__kernel_sin`` / ``__kernel_cos`` in r, the quadrant n mod 4
    picking and signing them. NaN and ±inf give NaN."""
    n = np.rint(x * 6.36619772367581382433e-01)  # x · 2/π
    r = (
        (x - n * 1.57079632673412561417e00) - n * 6.07710050630396597660e-11
    ) - n * 2.02226624871116645580e-21
    z = r * r
    sr = r + r * z * (
        -1.66666666666666324348e-01
        + z
        * (
            8.33333333332248946124e-03
            + z
            * (
                -1.98412698298579493134e-04
                + z
                * (
                    2.75573137070700676789e-06
                    + z * (-2.50507602534068634195e-08 + z * 1.58969099521155010221e-10)
                )
            )
        )
    )
    cr = (
        1.0
        - 0.5 * z
        + z
        * z
        * (
            4.16666666666666019037e-02
            + z
            * (
                -1.38888888888741095749e-03
                + z
                * (
                    2.48015872894767294178e-05
                    + z
                    * (
                        -2.75573143513906633035e-07
                        + z * (2.08757232129817482790e-09 + z * -1.13596475577881948265e-11)
                    )
                )
            )
        )
    )
    m = n - 4.0 * np.floor(n * 0.25)  # n mod 4, as a float
    odd = m == 1.0 or m == 3.0
    sn = cr if odd else sr
    cs = sr if odd else cr
    sn = -sn if m >= 2.0 else sn
    cs = -cs if (m == 1.0 or m == 2.0) else cs
    return sn, cs


@njit
def chain_points(C, jq, jr, Q, P, A):  # pragma: no cover - compiled
    """Site positions P (3, B) and — when A has B columns, not 0 — z axes A (3, B) of the chain at
    the configurations Q (B, nq), float32 in and out, float64 inside (see the module docstring).
    P and A are coordinate-major (struct of arrays), as the maps read them: their transposes are
    the (B, 3) rows, whose per-coordinate reductions (min, max, binning) then run over
    contiguous memory (over a C-ordered (B, 3) float32 array numpy's ``min(axis=0)`` is ~100×
    slower).

    Single-threaded and holding no lock (``nogil``): a caller may split a batch over threads."""
    n = jq.shape[0]
    B = Q.shape[0]
    app = A.shape[1] > 0
    X = np.empty((12, BLOCK))  # the block's frames, entry (i, j) of X in row 4i + j
    QB = np.empty((max(n, 1), BLOCK))  # the block's joint values, path joint k in row k
    CB = np.empty(BLOCK)
    SB = np.empty(BLOCK)
    for b0 in range(0, B, BLOCK):
        m = min(BLOCK, B - b0)
        big = False
        for i in range(m):
            for k in range(n):
                x = np.float64(Q[b0 + i, jq[k]])
                QB[k, i] = x
                big = big or not abs(x) <= SINCOS_RANGE
        for r in range(12):
            v = C[0, r // 4, r % 4]
            for i in range(m):
                X[r, i] = v
        for k in range(n):
            rev = jr[k]
            f = C[k + 1]
            qb = QB[k]
            if rev:
                for i in range(m):
                    s, c = _sincos(qb[i])
                    SB[i] = s
                    CB[i] = c
                if big:  # (rare: a huge or non-finite angle)
                    for i in range(m):
                        if not abs(qb[i]) <= SINCOS_RANGE:
                            SB[i] = math.sin(qb[i])
                            CB[i] = math.cos(qb[i])
            else:
                for i in range(m):
                    CB[i] = qb[i]
                    SB[i] = 0.0
            # the step of _kin, row by row of X over the block (the branch on rev taken out of
            # the inner loop, so that it vectorises; rev, not a literal True / False: a literal
            # argument would compile _joint_row a second time)
            for row in range(3):
                x0, x1, x2, x3 = X[4 * row], X[4 * row + 1], X[4 * row + 2], X[4 * row + 3]
                if rev:
                    for i in range(m):
                        a0, a1, a2, a3 = _joint_row(x0[i], x1[i], x2[i], x3[i], CB[i], SB[i], rev, f)
                        x0[i] = a0
                        x1[i] = a1
                        x2[i] = a2
                        x3[i] = a3
                else:
                    for i in range(m):
                        a0, a1, a2, a3 = _joint_row(x0[i], x1[i], x2[i], x3[i], CB[i], SB[i], rev, f)
                        x0[i] = a0
                        x1[i] = a1
                        x2[i] = a2
                        x3[i] = a3
        for i in range(m):
            P[0, b0 + i] = X[3, i]
            P[1, b0 + i] = X[7, i]
            P[2, b0 + i] = X[11, i]
        if app:
            for i in range(m):
                A[0, b0 + i] = X[2, i]
                A[1, b0 + i] = X[6, i]
                A[2, b0 + i] = X[10, i]
