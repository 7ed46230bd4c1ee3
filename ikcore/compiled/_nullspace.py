"""The strictly prioritized, damped step, compiled: :func:`direction` (numba).

The one coding of :func:`ikcore.solvers.nullspace.prioritized_direction` (which describes the
maths and packs its arguments): for each clamping pass, the levels in priority order on the free
entries that are not clamped (reduced coordinates), per level ``J̃ = J_k P``, the eigen-
decomposition ``J̃ J̃ᵀ = U diag(σ²) Uᵀ`` (cyclic Jacobi: m_k is a level's rows, a few to a few
tens), the damped increment ``P J̃ᵀ U diag(1/(σ² + λ²)) Uᵀ r``, the ``|dq|_∞`` budget spent in
priority order and the projector update ``P ← P − V_r V_rᵀ`` (``V_r = J̃ᵀ U_r / σ_r``,
σ_r² > sv_tol²); then the posture task, then the bounds check that clamps violating entries and
solves again. Written with explicit loops (no slice assignments: they cost seconds of compile).

Arrays: ``E`` (m,) the levels' rows stacked in level order, ``J`` (m, n), ``B`` (L + 1,) each
level's first row and the end, ``lam2`` (L,) λ², ``free`` (n,), ``lower`` / ``upper`` (n,) the step's
bounds (±inf: none), ``z`` (n,) the posture task (read when ``has_z``); outputs ``dq`` (n,),
``clamped`` (n,), ``ranks`` (L,), ``incs`` (L + 1,), ``grads`` (L,) and ``flags`` (1,): 1 when the
last pass had free entries (``incs`` and ``grads`` were written), else 0.
"""

from __future__ import annotations

import math

import numpy as np

from . import njit

__all__ = ["SIGNATURES", "direction"]


@njit(inner=True)
def _jacobi(G, m, w, U):  # pragma: no cover - compiled
    """Eigen-decomposition of the symmetric G[:m, :m] (overwritten): eigenvalues into w[:m],
    eigenvectors into the columns of U[:m, :m]. Cyclic Jacobi rotations until the off-diagonal
    part is below 1e-16 of the norm (or 60 sweeps); accurate to rounding in every eigenvalue."""
    for i in range(m):
        for j in range(m):
            U[i, j] = 0.0
        U[i, i] = 1.0
    norm2 = 0.0
    for i in range(m):
        for j in range(m):
            norm2 += G[i, j] * G[i, j]
    for _ in range(60):
        off = 0.0
        for p in range(m - 1):
            for q in range(p + 1, m):
                off += G[p, q] * G[p, q]
        if off <= 1e-32 * norm2 or off == 0.0:
            break
        for p in range(m - 1):
            for q in range(p + 1, m):
                apq = G[p, q]
                if apq == 0.0:
                    continue
                theta = (G[q, q] - G[p, p]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(m):
                    gp = G[k, p]
                    gq = G[k, q]
                    G[k, p] = c * gp - s * gq
                    G[k, q] = s * gp + c * gq
                for k in range(m):
                    gp = G[p, k]
                    gq = G[q, k]
                    G[p, k] = c * gp - s * gq
                    G[q, k] = s * gp + c * gq
                for k in range(m):
                    up = U[k, p]
                    uq = U[k, q]
                    U[k, p] = c * up - s * uq
                    U[k, q] = s * up + c * uq
    for i in range(m):
        w[i] = G[i, i]


@njit(inner=True)
def _budget(x, d, na, limit):  # pragma: no cover - compiled
    """Largest α ∈ [0, 1] with ``|x + α d|_∞ ≤ limit`` (given ``|x|_∞ ≤ limit``)."""
    big = 0.0
    for c in range(na):
        big = max(big, abs(x[c] + d[c]))
    if na == 0 or big <= limit:
        return 1.0
    a = math.inf
    for c in range(na):
        if d[c] > 0.0:
            a = min(a, (limit - x[c]) / d[c])
        elif d[c] < 0.0:
            a = min(a, (-limit - x[c]) / d[c])
    return min(max(a, 0.0), 1.0)


@njit(inner=True)
def _matvec(P, v, na, out):  # pragma: no cover - compiled
    """``out[:na] = P[:na, :na] @ v[:na]``."""
    for c in range(na):
        s = 0.0
        for d in range(na):
            s += P[c, d] * v[d]
        out[c] = s


@njit(inner=True)
def _row_dot(J, row, cols, na, x):  # pragma: no cover - compiled
    """``Σ_c J[row, cols[c]] x[c]``."""
    s = 0.0
    for c in range(na):
        s += J[row, cols[c]] * x[c]
    return s


@njit(inner=True)
def _projected(J, a, mk, cols, na, P, have_P, Jt, G, row):  # pragma: no cover - compiled
    """``J̃ = J[a:a+mk, cols] P`` into Jt (P the identity when not ``have_P``) and ``G = J̃ J̃ᵀ``.
    P is symmetric: its rows are read (contiguous), each J row gathered into ``row`` first."""
    for i in range(mk):
        for d in range(na):
            row[d] = J[a + i, cols[d]]
        if have_P:
            for c in range(na):
                s = 0.0
                for d in range(na):
                    s += P[c, d] * row[d]
                Jt[i, c] = s
        else:
            for c in range(na):
                Jt[i, c] = row[c]
    for i in range(mk):
        for l in range(i + 1):
            s = 0.0
            for c in range(na):
                s += Jt[i, c] * Jt[l, c]
            G[i, l] = s
            G[l, i] = s


@njit
def direction(
    E, J, B, lam2, free, lower, upper, z, has_z, sv2, max_step, want_grads, dq, clamped, ranks, incs,
    grads, flags,
):  # fmt: skip  # pragma: no cover - compiled
    """One prioritized step into ``dq`` (see the module docstring for the arrays)."""
    n = J.shape[1]
    L = B.shape[0] - 1
    mk_max = 0
    for k in range(L):
        mk_max = max(mk_max, B[k + 1] - B[k])
    dq_fixed = np.zeros(n)
    cols = np.empty(n, np.int64)
    every = np.arange(n)
    row = np.empty(n)
    x = np.empty(n)
    delta = np.empty(n)
    zz = np.empty(n)
    P = np.empty((n, n))
    Jt = np.empty((max(mk_max, 1), n))
    G = np.empty((max(mk_max, 1), max(mk_max, 1)))
    U = np.empty((max(mk_max, 1), max(mk_max, 1)))
    w = np.empty(max(mk_max, 1))
    r = np.empty(max(mk_max, 1))
    Utr = np.empty(max(mk_max, 1))
    JtU = np.empty((n, max(mk_max, 1)))
    for j in range(n):
        clamped[j] = False
    for k in range(L):
        ranks[k] = 0
    any_fixed = False
    flags[0] = 0
    for _ in range(n + 1):
        na = 0
        for j in range(n):
            if free[j] and not clamped[j]:
                cols[na] = j
                na += 1
        for j in range(n):
            dq[j] = dq_fixed[j]
        if na:
            flags[0] = 1
            for c in range(na):
                x[c] = 0.0
            have_P = False
            exhausted = False
            for k in range(L + 1):
                incs[k] = 0.0
            for k in range(L):
                grads[k] = math.inf
            for k in range(L):
                a = B[k]
                mk = B[k + 1] - a
                # r = e_k − J_k dq_fixed − J_k,a x  (what the levels above and the clamps did)
                for i in range(mk):
                    ri = E[a + i]
                    if any_fixed:
                        ri -= _row_dot(J, a + i, every, n, dq_fixed)
                    if k:
                        ri -= _row_dot(J, a + i, cols, na, x)
                    r[i] = ri
                _projected(J, a, mk, cols, na, P, have_P, Jt, G, row)
                _jacobi(G, mk, w, U)
                for i in range(mk):
                    w[i] = max(w[i], 0.0)
                for c in range(na):
                    for i in range(mk):
                        s = 0.0
                        for l in range(mk):
                            s += Jt[l, c] * U[l, i]
                        JtU[c, i] = s
                for i in range(mk):
                    s = 0.0
                    for l in range(mk):
                        s += U[l, i] * r[l]
                    Utr[i] = s
                if want_grads:  # |J̃ᵀ r| = |diag(σ) Uᵀ r| (J̃ᵀ U has orthogonal columns)
                    gn = 0.0
                    ws = 0.0
                    rr = 0.0
                    for i in range(mk):
                        gn += w[i] * Utr[i] * Utr[i]
                        ws += w[i]
                        rr += r[i] * r[i]
                    sc = math.sqrt(ws) * math.sqrt(rr)
                    grads[k] = math.sqrt(gn) / sc if sc > 0 else 0.0
                for c in range(na):
                    s = 0.0
                    for i in range(mk):
                        s += JtU[c, i] * (Utr[i] / (w[i] + lam2[k]))
                    zz[c] = s
                if have_P:
                    # back into the null space of the levels above (a weak direction gains up
                    # to 1/(2λ), and its rounding error with it)
                    _matvec(P, zz, na, delta)
                else:
                    for c in range(na):
                        delta[c] = zz[c]
                inc = 0.0
                big = 0.0
                for c in range(na):
                    inc = max(inc, abs(delta[c]))
                    big = max(big, abs(x[c] + delta[c]))
                if big > max_step:
                    alpha = _budget(x, delta, na, max_step)
                    if alpha < 1.0:
                        for c in range(na):
                            x[c] += alpha * delta[c]
                        incs[k] = alpha * inc
                        exhausted = True
                        break
                incs[k] = inc
                for c in range(na):
                    x[c] += delta[c]
                nk = 0
                for i in range(mk):
                    if w[i] > sv2:
                        nk += 1
                ranks[k] = nk
                if nk and (k < L - 1 or has_z):  # (the last projector is unused)
                    if not have_P:
                        for c in range(na):
                            for d in range(na):
                                P[c, d] = 0.0
                            P[c, c] = 1.0
                        have_P = True
                    for i in range(mk):
                        if w[i] > sv2:
                            sq = math.sqrt(w[i])
                            for c in range(na):
                                zz[c] = JtU[c, i] / sq
                            for c in range(na):
                                for d in range(na):
                                    P[c, d] -= zz[c] * zz[d]
            if has_z and not exhausted:
                for c in range(na):
                    zz[c] = z[cols[c]]
                if have_P:
                    _matvec(P, zz, na, delta)
                else:
                    for c in range(na):
                        delta[c] = zz[c]
                big = 0.0
                for c in range(na):
                    big = max(big, abs(x[c] + delta[c]))
                if big > max_step:
                    alpha = _budget(x, delta, na, max_step)
                    for c in range(na):
                        delta[c] *= alpha
                inc = 0.0
                for c in range(na):
                    inc = max(inc, abs(delta[c]))
                    x[c] += delta[c]
                incs[L] = inc
            for c in range(na):
                dq[cols[c]] += x[c]
        viol = False
        for j in range(n):
            if not clamped[j] and (dq[j] < lower[j] - 1e-12 or dq[j] > upper[j] + 1e-12):
                viol = True
                clamped[j] = True
                dq_fixed[j] = min(max(dq[j], lower[j]), upper[j])
        if not viol:
            break
        any_fixed = True


SIGNATURES = {
    "direction": "void(float64[::1], float64[:, ::1], int64[::1], float64[::1], boolean[::1], "
    "float64[::1], float64[::1], float64[::1], boolean, float64, float64, boolean, float64[::1], "
    "boolean[::1], int64[::1], float64[::1], float64[::1], int64[::1])",
}
