"""The strictly prioritized, damped step, compiled: :func:`direction` (numba).

The one coding of :func:`ikcore.solvers.nullspace.prioritized_direction` (which describes the
maths and packs its arguments): for each clamping pass, the levels in priority order on the free
entries that are not clamped (reduced coordinates), per level ``J̃ = J_k P``, the eigen-
decomposition ``J̃ J̃ᵀ = U diag(σ²) Uᵀ`` (tridiagonal QL: m_k is a level's rows, a few to a few
tens), the damped increment ``P J̃ᵀ U diag(1/(σ² + λ²)) Uᵀ r``, the ``|dq|_∞`` budget spent in
priority order and the projector update ``P ← P − V_r V_rᵀ`` (``V_r = J̃ᵀ U_r / σ_r``,
σ_r² > sv_tol²; P kept as ``I − VᵀV``, the rows V the directions taken so far: O(m n r) per
level instead of O(m n²)); then the posture task, then the bounds check that clamps violating entries and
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

__all__ = ["HELPERS", "SIGNATURES", "direction"]


@njit(inner=True)
def _eigh(G, m, w, U, off):  # pragma: no cover - compiled
    """Eigen-decomposition of the symmetric G[:m, :m] (read only): eigenvalues into w[:m] (in no
    particular order), orthonormal eigenvectors into the columns of U[:m, :m]; ``off`` (m,) is work.
    Householder reduction to tridiagonal form, then the implicit QL iteration with Wilkinson
    shifts (tred2 / tqli, Numerical Recipes §11.2–11.3; LAPACK's dsteqr does the same): ~(4/3)m³
    + ~6m³ flops, against ~20m³ for cyclic Jacobi rotations at m = 12."""
    for i in range(m):
        for j in range(m):
            U[i, j] = G[i, j]
    # tred2 (NR), on U in place: afterwards U is the orthogonal Q, w the diagonal, off the sub-diagonal
    for i in range(m - 1, 0, -1):
        l = i - 1
        h = 0.0
        if l > 0:
            scale = 0.0
            for k in range(l + 1):
                scale += abs(U[i, k])
            if scale == 0.0:
                off[i] = U[i, l]
            else:
                for k in range(l + 1):
                    U[i, k] /= scale
                    h += U[i, k] * U[i, k]
                f = U[i, l]
                g = -math.sqrt(h) if f >= 0.0 else math.sqrt(h)
                off[i] = scale * g
                h -= f * g
                U[i, l] = f - g
                f = 0.0
                for j in range(l + 1):
                    U[j, i] = U[i, j] / h
                    g = 0.0
                    for k in range(j + 1):
                        g += U[j, k] * U[i, k]
                    for k in range(j + 1, l + 1):
                        g += U[k, j] * U[i, k]
                    off[j] = g / h
                    f += off[j] * U[i, j]
                hh = f / (h + h)
                for j in range(l + 1):
                    f = U[i, j]
                    g = off[j] - hh * f
                    off[j] = g
                    for k in range(j + 1):
                        U[j, k] -= f * off[k] + g * U[i, k]
        else:
            off[i] = U[i, l]
        w[i] = h
    w[0] = 0.0
    off[0] = 0.0
    for i in range(m):
        l = i - 1
        if w[i] != 0.0:
            for j in range(l + 1):
                g = 0.0
                for k in range(l + 1):
                    g += U[i, k] * U[k, j]
                for k in range(l + 1):
                    U[k, j] -= g * U[k, i]
        w[i] = U[i, i]
        U[i, i] = 1.0
        for j in range(l + 1):
            U[j, i] = 0.0
            U[i, j] = 0.0
    # tqli
    for i in range(1, m):
        off[i - 1] = off[i]
    if m:
        off[m - 1] = 0.0
    for l in range(m):
        it = 0
        while True:
            mm = l
            while mm < m - 1:
                dd = abs(w[mm]) + abs(w[mm + 1])
                if abs(off[mm]) <= 1e-300 or abs(off[mm]) + dd == dd:
                    break
                mm += 1
            if mm == l:
                break
            it += 1
            if it > 60:
                break
            g = (w[l + 1] - w[l]) / (2.0 * off[l])
            r = math.hypot(g, 1.0)
            g = w[mm] - w[l] + off[l] / (g + (r if g >= 0.0 else -r))
            s = 1.0
            c = 1.0
            p = 0.0
            i = mm - 1
            early = False
            while i >= l:
                f = s * off[i]
                b = c * off[i]
                r = math.hypot(f, g)
                off[i + 1] = r
                if r == 0.0:
                    w[i + 1] -= p
                    off[mm] = 0.0
                    early = True
                    break
                s = f / r
                c = g / r
                g = w[i + 1] - p
                r = (w[i] - g) * s + 2.0 * c * b
                p = s * r
                w[i + 1] = g + p
                g = c * r - b
                for k in range(m):
                    f = U[k, i + 1]
                    U[k, i + 1] = s * U[k, i] + c * f
                    U[k, i] = c * U[k, i] - s * f
                i -= 1
            if early:
                continue
            w[l] -= p
            off[l] = g
            off[mm] = 0.0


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
def _project(V, nv, v, na, out):  # pragma: no cover - compiled
    """``out[:na] = P v[:na]`` with ``P = I − Σ_j V[j] V[j]ᵀ`` (rows V[:nv, :na] orthonormal)."""
    for c in range(na):
        out[c] = v[c]
    for j in range(nv):
        s = 0.0
        for c in range(na):
            s += V[j, c] * v[c]
        for c in range(na):
            out[c] -= s * V[j, c]


@njit(inner=True)
def _row_dot(J, row, cols, na, x):  # pragma: no cover - compiled
    """``Σ_c J[row, cols[c]] x[c]``."""
    s = 0.0
    for c in range(na):
        s += J[row, cols[c]] * x[c]
    return s


@njit(inner=True)
def _projected(J, a, mk, cols, na, V, nv, Jt, G, row):  # pragma: no cover - compiled
    """``J̃ = J[a:a+mk, cols] P`` into Jt (P of :func:`_project`; symmetric, so each row of J̃ is
    P applied to the gathered row of J) and ``G = J̃ J̃ᵀ``."""
    for i in range(mk):
        for d in range(na):
            row[d] = J[a + i, cols[d]]
        _project(V, nv, row, na, Jt[i])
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
    V = np.empty((n, n))  # the directions the levels above took, as rows (P = I − VᵀV)
    Jt = np.empty((max(mk_max, 1), n))
    G = np.empty((max(mk_max, 1), max(mk_max, 1)))
    U = np.empty((max(mk_max, 1), max(mk_max, 1)))
    w = np.empty(max(mk_max, 1))
    off = np.empty(max(mk_max, 1))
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
        na = np.int64(0)  # (not the literal 0: the helpers are compiled for int64, HELPERS)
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
            nv = np.int64(0)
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
                _projected(J, a, mk, cols, na, V, nv, Jt, G, row)
                _eigh(G, mk, w, U, off)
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
                # back into the null space of the levels above (a weak direction gains up to
                # 1/(2λ), and its rounding error with it)
                _project(V, nv, zz, na, delta)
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
                    for i in range(mk):
                        if w[i] > sv2 and nv < na:  # (na directions: P = 0, nothing is left)
                            sq = math.sqrt(w[i])
                            for c in range(na):
                                V[nv, c] = JtU[c, i] / sq
                            nv += 1
            if has_z and not exhausted:
                for c in range(na):
                    zz[c] = z[cols[c]]
                _project(V, nv, zz, na, delta)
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


#: The helpers' argument types (how :func:`direction` calls them): a cold compile builds them in
#: its first phase, in parallel with the other modules' (:func:`ikcore.compiled.jobs`), and
#: direction's own compile, in the second phase, loads them from the cache.
_F1, _F2 = "float64[::1]", "float64[:, ::1]"
HELPERS = {
    "_eigh": f"({_F2}, int64, {_F1}, {_F2}, {_F1})",
    "_budget": f"({_F1}, {_F1}, int64, float64)",
    "_project": f"({_F2}, int64, {_F1}, int64, {_F1})",
    "_row_dot": f"({_F2}, int64, int64[::1], int64, {_F1})",
    "_projected": f"({_F2}, int64, int64, int64[::1], int64, {_F2}, int64, {_F2}, {_F2}, {_F1})",
}

SIGNATURES = {
    "direction": "void(float64[::1], float64[:, ::1], int64[::1], float64[::1], boolean[::1], "
    "float64[::1], float64[::1], float64[::1], boolean, float64, float64, boolean, float64[::1], "
    "boolean[::1], int64[::1], float64[::1], float64[::1], int64[::1])",
}
