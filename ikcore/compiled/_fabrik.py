"""FABRIK's passes, compiled (numba): the one coding of each, for one problem and a batch.

:func:`planar_pass` — one FABRIK iteration (backward and forward pass) of B problems on a planar
chain, the formulas of :mod:`ikcore.solvers.fabrik_planar` (its module docstring gives the
maths): points in the chain's plane as ``(x, y)``, link k of length ``l_k`` at the absolute angle
``θ_k = ψ_k + Σ_{i≤k} s_i q_i``. A single solve, a drag and the step mode are a batch of one;
a batch loops over its problems here, each with its own target or all with one.

Data (prepared once per solve by :mod:`ikcore.solvers.fabrik_planar`):

* ``G`` (6, n): per chain joint its link length l_k (m), ψ_k (rad), s_k = ±1, lower and upper
  limit (±inf where none) and free (1) / locked (0);
* ``qidx`` (n,): the q entry of each chain joint;
* ``Q`` (B, nq) the configurations, ``T`` (B or 1, 2) the in-plane targets (m), ``out`` (B, nq)
  the new configurations (written whole).

Like the other kernels (:mod:`ikcore.compiled._lm`): written over scalars (no slice
assignment, no array expressions), explicit signatures, compiled lazily — the first FABRIK solve
or ``python -m ikcore.compiled --warm`` (:data:`LAZY`).
"""

from __future__ import annotations

import math

import numpy as np

from . import njit

__all__ = ["LAZY", "SIGNATURES", "planar_pass"]

#: Compiled when FABRIK first runs (or by ``--warm``), not with the LM kernels.
LAZY = True

_EPS = 1e-12  # lengths and distances at or below this count as zero
_TWO_PI = 2.0 * math.pi

#: The entry points and their one signature each.
SIGNATURES = {
    "planar_pass": "void(float64[:, ::1], int64[::1], float64[:, ::1], float64[:, ::1], float64[:, ::1])",
}


@njit
def planar_pass(G, qidx, Q, T, out):  # pragma: no cover - compiled
    """One FABRIK iteration of each problem b: ``Q[b]`` → ``out[b]`` (see the module docstring).

    A target with ``|t| ≥ Σ l_k`` stretches the chain straight at it (every link at the angle
    of t; Σ l_k ≈ 0 and t at the base: the directions kept). Otherwise the backward pass
    ``P_n ← t``, ``P_k ← P_{k+1} + l_k (P_k − P_{k+1}) / |P_k − P_{k+1}|`` (a zero-length link:
    ``P_k ← P_{k+1}``; coincident points: ``P_k ← P_{k+1} − l_k e^{iθ_k}``), then the forward pass
    from the base: link k pointed at the backward point ``B_{k+1}`` seen from the new ``P_k``
    (where they coincide, or l_k = 0, the link keeps θ_k), its joint read as
    ``q_k ← q_k + s_k wrap(φ_k − ψ_k − Σ_{i<k} s_i q'_i − s_k q_k)`` with wrap to [−π, π), clamped
    to the limits (a locked joint keeps q_k), and ``P_{k+1}`` placed from the clamped value."""
    B, nq = Q.shape
    n = qidx.shape[0]
    nt = T.shape[0]
    total = 0.0
    for k in range(n):
        total += G[0, k]
    th = np.empty(n)
    bx = np.empty(n + 1)
    by = np.empty(n + 1)
    for b in range(B):
        tx = T[b if nt > 1 else 0, 0]
        ty = T[b if nt > 1 else 0, 1]
        for c in range(nq):
            out[b, c] = Q[b, c]
        acc = 0.0
        for k in range(n):  # absolute link angles
            acc += G[2, k] * Q[b, qidx[k]]
            th[k] = G[1, k] + acc
        dist = math.hypot(tx, ty)
        far = dist >= total
        if not far:  # the points, then the backward pass on them
            bx[0] = 0.0
            by[0] = 0.0
            for k in range(n):
                bx[k + 1] = bx[k] + G[0, k] * math.cos(th[k])
                by[k + 1] = by[k] + G[0, k] * math.sin(th[k])
            bx[n] = tx
            by[n] = ty
            for k in range(n - 1, -1, -1):
                L = G[0, k]
                if L <= _EPS:
                    bx[k] = bx[k + 1]
                    by[k] = by[k + 1]
                    continue
                dx = bx[k] - bx[k + 1]
                dy = by[k] - by[k + 1]
                r = math.hypot(dx, dy)
                if r > _EPS:
                    bx[k] = bx[k + 1] + L * dx / r
                    by[k] = by[k + 1] + L * dy / r
                else:  # coincident points: the link keeps its direction
                    bx[k] = bx[k + 1] - L * math.cos(th[k])
                    by[k] = by[k + 1] - L * math.sin(th[k])
        aim = math.atan2(ty, tx) if far else 0.0
        keep = far and dist <= _EPS
        cx = 0.0
        cy = 0.0
        acc = 0.0
        for k in range(n):  # the forward pass
            j = qidx[k]
            qj = Q[b, j]
            s = G[2, k]
            qk = qj
            if G[5, k] != 0.0:
                if far:
                    ang = th[k] if keep else aim
                elif G[0, k] <= _EPS:
                    ang = th[k]
                else:
                    gx = bx[k + 1] - cx
                    gy = by[k + 1] - cy
                    ang = th[k] if math.hypot(gx, gy) <= _EPS else math.atan2(gy, gx)
                x = ang - G[1, k] - acc - s * qj
                w = (x + math.pi) % _TWO_PI - math.pi
                qk = qj + s * w
                if qk < G[3, k]:
                    qk = G[3, k]
                if qk > G[4, k]:
                    qk = G[4, k]
            out[b, j] = qk
            if k == n - 1:
                break  # the site's new position is not needed
            acc += s * qk
            a = G[1, k] + acc
            cx += G[0, k] * math.cos(a)
            cy += G[0, k] * math.sin(a)
