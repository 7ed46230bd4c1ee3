"""The compiled Levenberg–Marquardt kernel on a serial chain (numba), and the chain kinematics it
runs on — one implementation, two entry points:

* :func:`lm_batch` — B problems, each through the one LM loop :func:`_lm`, in place: the single
  solve and the drag (a batch of one), a batch's continuation after a verdict, a large batch
  (the caller splits it over threads: the kernel holds no GIL), and the traced run (each
  iteration's state written into a preallocated trace array: the viewer's step mode and
  convergence plot);
* :func:`chain_eval` — site transforms and 6×nq Jacobians of B configurations.

Data (prepared once per model / per solve by :mod:`ikcore.solvers.jacobian`, never here):

* the chain ``C`` (n+1, 4, 4), ``jq`` (n,) q index and ``jr`` (n,) revolute flag of each moving
  joint — :class:`ikcore.kinematics.chain.SerialChain`'s arrays: ``T(q) = C_0 M_1(q) C_1 ⋯
  M_n(q) C_n`` with ``M_k = Rz(q)`` or ``Tz(q)``; world Jacobian columns ``[z_k × (p − o_k); z_k]``
  (revolute) and ``[z_k; 0]`` (prismatic), rows ``[v; ω]`` (m/rad, rad/rad);
* the goal: ``kind`` (0 position, 1 orientation, 2 pose) and its target ``tg`` (3, 4) =
  ``[R_target | p_target]``; error ``e = [p_t − p; log(R_t Rᵀ)]`` (the same formulas as
  :meth:`ikcore.solvers.evaluate.Evaluator.eval_flat` and :func:`ikcore.spatial.log_so3`);
* ``L`` (3, nq): lower limits, upper limits, free (1) / locked (0) entries;
* ``P``: the parameters (:data:`P_FIELDS`), and per call ``max_it`` / ``it_stop`` / ``once`` /
  ``start``;
* the state ``S`` (:data:`S_FIELDS`), ``q`` (nq,), ``e`` (6,), ``J`` (6, nq), updated in place.

The iteration is :class:`ikcore.solvers.jacobian.LMRule`'s and
:func:`ikcore.solvers.iterative.made_progress`'s, written for one problem (the tests check it
against the numpy iteration of :class:`~ikcore.solvers.jacobian.LMMethod`): the clamped error
``ẽ`` (position part to ``max_target_distance``, angle part to ``max_target_angle``), ``λ`` from
``μ`` and ``E_c = ½|ẽ|²``, the step ``J̃ᵀ(J̃J̃ᵀ + λI)⁻¹ẽ`` (or ``(J̃ᵀJ̃ + λI)⁻¹J̃ᵀẽ`` when m > n,
Cholesky) over the free joints, clamped to ``max_step``; joints that would cross a limit put on it
and the rest re-solved with the error left over (the active set, ``limit_passes`` times); a step
accepted when E = ½|√w e|² is finite and not larger (μ ÷ μ_down, never below 1; else μ × μ_up, at
most 1e12). The loop stops when the goal is within tolerance, after ``stall_patience``
iterations without progress, at ``max_it`` iterations, when E stops being finite, after one
iteration (``once``) or — paused, ``S[DONE] = 0`` — at ``it_stop`` iterations, so the caller can
check its clock and continue. What the stop *means* (converged, unreachable, stalled, ...) is
not decided here: :func:`ikcore.solvers.iterative.check` gives the verdict.

Compile time: every loop is written out over scalars (no slice assignment, no temporary array
expressions: those cost numba seconds of compile each), one call site of each helper, two entry
points with explicit signatures (a second specialisation — a literal argument, a non-contiguous
array — would compile everything again), compiled once into the cache of :mod:`ikcore.compiled`.
No ``prange``: numba's parallel pipeline tripled the compile time; threads over the nogil kernel
give the same parallelism.
"""

from __future__ import annotations

import math

import numpy as np

from . import njit
from ._tree import _log

__all__ = ["P_FIELDS", "SIGNATURES", "S_FIELDS", "chain_eval", "lm_batch"]

#: The entries of the parameter vector ``P`` (float64; flags and counts as exact floats).
P_FIELDS = (
    "sqrt_w", "tol_position", "tol_orientation", "max_target_distance", "max_target_angle",
    "sugihara", "error_weight", "damping_min", "mu_up", "mu_down", "max_step", "stall_tol",
    "abs_progress", "limit_passes", "stall_patience", "limited", "row0", "rows",
)  # fmt: skip
#: The entries of the state vector ``S`` (float64): E, residuals, μ, the last λ and step norm,
#: iteration and stall counts, diverged, done, trace rows written by this call.
S_FIELDS = ("E", "rp", "ro", "mu", "lam", "step", "it", "stall", "diverged", "done", "traced")
S_SIZE = len(S_FIELDS)
E_, RP, RO, MU, LAM, STEP, IT, STALL, DIV, DONE, TRACED = range(S_SIZE)


@njit
def _kin(C, jq, jr, q, J):  # pragma: no cover - compiled
    """The chain at q: world Jacobian into J (6, nq); returns the site pose's 3×4 entries row by
    row (rotation and position)."""
    n = jq.shape[0]
    nq = J.shape[1]
    for r in range(6):
        for c in range(nq):
            J[r, c] = 0.0
    x00, x01, x02, x03 = C[0, 0, 0], C[0, 0, 1], C[0, 0, 2], C[0, 0, 3]
    x10, x11, x12, x13 = C[0, 1, 0], C[0, 1, 1], C[0, 1, 2], C[0, 1, 3]
    x20, x21, x22, x23 = C[0, 2, 0], C[0, 2, 1], C[0, 2, 2], C[0, 2, 3]
    for k in range(n):
        qi = jq[k]
        # joint k's axis z and origin o, parked in its column until p is known
        J[3, qi], J[4, qi], J[5, qi] = x02, x12, x22
        J[0, qi], J[1, qi], J[2, qi] = x03, x13, x23
        if jr[k]:  # X · Rz(q)
            c = math.cos(q[qi])
            s = math.sin(q[qi])
            x00, x01 = c * x00 + s * x01, c * x01 - s * x00
            x10, x11 = c * x10 + s * x11, c * x11 - s * x10
            x20, x21 = c * x20 + s * x21, c * x21 - s * x20
        else:  # X · Tz(q)
            d = q[qi]
            x03 += d * x02
            x13 += d * x12
            x23 += d * x22
        f = C[k + 1]
        a0, a1, a2 = x00, x01, x02
        x00 = a0 * f[0, 0] + a1 * f[1, 0] + a2 * f[2, 0]
        x01 = a0 * f[0, 1] + a1 * f[1, 1] + a2 * f[2, 1]
        x02 = a0 * f[0, 2] + a1 * f[1, 2] + a2 * f[2, 2]
        x03 = a0 * f[0, 3] + a1 * f[1, 3] + a2 * f[2, 3] + x03
        a0, a1, a2 = x10, x11, x12
        x10 = a0 * f[0, 0] + a1 * f[1, 0] + a2 * f[2, 0]
        x11 = a0 * f[0, 1] + a1 * f[1, 1] + a2 * f[2, 1]
        x12 = a0 * f[0, 2] + a1 * f[1, 2] + a2 * f[2, 2]
        x13 = a0 * f[0, 3] + a1 * f[1, 3] + a2 * f[2, 3] + x13
        a0, a1, a2 = x20, x21, x22
        x20 = a0 * f[0, 0] + a1 * f[1, 0] + a2 * f[2, 0]
        x21 = a0 * f[0, 1] + a1 * f[1, 1] + a2 * f[2, 1]
        x22 = a0 * f[0, 2] + a1 * f[1, 2] + a2 * f[2, 2]
        x23 = a0 * f[0, 3] + a1 * f[1, 3] + a2 * f[2, 3] + x23
    for k in range(n):
        qi = jq[k]
        z0, z1, z2 = J[3, qi], J[4, qi], J[5, qi]
        if jr[k]:
            d0, d1, d2 = x03 - J[0, qi], x13 - J[1, qi], x23 - J[2, qi]
            J[0, qi] = z1 * d2 - z2 * d1
            J[1, qi] = z2 * d0 - z0 * d2
            J[2, qi] = z0 * d1 - z1 * d0
        else:
            J[0, qi], J[1, qi], J[2, qi] = z0, z1, z2
            J[3, qi], J[4, qi], J[5, qi] = 0.0, 0.0, 0.0
    return x00, x01, x02, x03, x10, x11, x12, x13, x20, x21, x22, x23


@njit
def _fk(C, jq, jr, q, e, J, kind, tg):  # pragma: no cover - compiled
    """World Jacobian J (6, nq) and goal error e (6,) at q (unused rows 0); returns (rp, ro)."""
    x00, x01, x02, x03, x10, x11, x12, x13, x20, x21, x22, x23 = _kin(C, jq, jr, q, J)
    rp = 0.0
    ro = 0.0
    for r in range(6):
        e[r] = 0.0
    if kind != 1:
        e[0] = tg[0, 3] - x03
        e[1] = tg[1, 3] - x13
        e[2] = tg[2, 3] - x23
        rp = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    if kind != 0:
        # M = R_t · Rᵀ (the rotation still to go, world frame), then its log
        m00 = tg[0, 0] * x00 + tg[0, 1] * x01 + tg[0, 2] * x02
        m01 = tg[0, 0] * x10 + tg[0, 1] * x11 + tg[0, 2] * x12
        m02 = tg[0, 0] * x20 + tg[0, 1] * x21 + tg[0, 2] * x22
        m10 = tg[1, 0] * x00 + tg[1, 1] * x01 + tg[1, 2] * x02
        m11 = tg[1, 0] * x10 + tg[1, 1] * x11 + tg[1, 2] * x12
        m12 = tg[1, 0] * x20 + tg[1, 1] * x21 + tg[1, 2] * x22
        m20 = tg[2, 0] * x00 + tg[2, 1] * x01 + tg[2, 2] * x02
        m21 = tg[2, 0] * x10 + tg[2, 1] * x11 + tg[2, 2] * x12
        m22 = tg[2, 0] * x20 + tg[2, 1] * x21 + tg[2, 2] * x22
        w0, w1, w2 = _log(m00, m01, m02, m10, m11, m12, m20, m21, m22)
        e[3], e[4], e[5] = w0, w1, w2
        ro = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    return rp, ro


@njit
def _damped(Jf, r0, m, r, lam, A, y, out):  # pragma: no cover - compiled
    """``out = (J_fᵀJ_f + λI)⁻¹ J_fᵀ r`` over rows r0 … r0+m of J_f (6, n), in the smaller form:
    ``J_fᵀ (J_f J_fᵀ + λI)⁻¹ r`` (m × m) when m ≤ n; Cholesky of the SPD matrix A (k, k)."""
    n = Jf.shape[1]
    if m <= n:
        k = m
        for i in range(m):
            for j in range(i + 1):
                s = 0.0
                for c in range(n):
                    s += Jf[r0 + i, c] * Jf[r0 + j, c]
                A[i, j] = s
            A[i, i] += lam
            y[i] = r[r0 + i]
    else:
        k = n
        for i in range(n):
            for j in range(i + 1):
                s = 0.0
                for c in range(m):
                    s += Jf[r0 + c, i] * Jf[r0 + c, j]
                A[i, j] = s
            A[i, i] += lam
            s = 0.0
            for c in range(m):
                s += r[r0 + c] * Jf[r0 + c, i]
            y[i] = s
    # Cholesky A = L Lᵀ in the lower triangle, its diagonal kept as 1 / L_jj (multiplications
    # instead of divisions; a pivot ≤ 0 from rounding taken as 1e-300)
    for j in range(k):
        s = A[j, j]
        for t in range(j):
            s -= A[j, t] * A[j, t]
        inv = 1.0 / math.sqrt(max(s, 1e-300))
        A[j, j] = inv
        for i in range(j + 1, k):
            s = A[i, j]
            for t in range(j):
                s -= A[i, t] * A[j, t]
            A[i, j] = s * inv
    for i in range(k):
        s = y[i]
        for t in range(i):
            s -= A[i, t] * y[t]
        y[i] = s * A[i, i]
    for i in range(k - 1, -1, -1):
        s = y[i]
        for t in range(i + 1, k):
            s -= A[t, i] * y[t]
        y[i] = s * A[i, i]
    if m <= n:
        for c in range(n):
            s = 0.0
            for i in range(m):
                s += y[i] * Jf[r0 + i, c]
            out[c] = s
    else:
        for c in range(n):
            out[c] = y[c]


@njit
def _clamp_step(dl, ms):  # pragma: no cover - compiled
    """Scale dl so that max |dl_k| ≤ ms (ms > 0)."""
    a = 0.0
    for x in dl:
        a = max(a, abs(x))
    if a > ms:
        sc = ms / a
        for k in range(dl.shape[0]):
            dl[k] *= sc


@njit
def _record(tr, row, q, rp, ro, step, lam, J):  # pragma: no cover - compiled
    """Trace row: q (nq), rp, ro, step, λ, J (6·nq)."""
    nq = q.shape[0]
    for k in range(nq):
        tr[row, k] = q[k]
    tr[row, nq] = rp
    tr[row, nq + 1] = ro
    tr[row, nq + 2] = step
    tr[row, nq + 3] = lam
    o = nq + 4
    for r in range(6):
        for c in range(nq):
            tr[row, o + r * nq + c] = J[r, c]


@njit
def _lm(
    C, jq, jr, kind, tg, L, P, q, S, e, J, max_it, it_stop, once, start, tr, wk, viol
):  # pragma: no cover
    """The LM loop of one problem (see the module docstring); q, S, e, J in place. ``wk`` /
    ``viol``: work buffers of at least :func:`_work_size` floats / nq bools."""
    nq = q.shape[0]
    sw = P[0]
    w2 = sw * sw
    tolp, tolo = P[1], P[2]
    dmax, amax = P[3], P[4]
    sugihara = P[5] != 0.0
    ew_, dmin, mu_up, mu_down = P[6], P[7], P[8], P[9]
    ms, stall_tol, abs_prog = P[10], P[11], P[12]
    passes, patience = int(P[13]), int(P[14])
    limited = P[15] != 0.0
    r0, m = int(P[16]), int(P[17])
    kmax = max(min(m, nq), 1)
    # the work arrays, views of the caller's one buffer wk (no allocation per problem)
    o = kmax * kmax
    A = wk[:o].reshape((kmax, kmax))
    y = wk[o : o + kmax]
    o += kmax
    Jw = wk[o : o + 6 * nq].reshape((6, nq))
    Jf = wk[o + 6 * nq : o + 12 * nq].reshape((6, nq))
    Jn = wk[o + 12 * nq : o + 18 * nq].reshape((6, nq))
    o += 18 * nq
    en = wk[o : o + 6]
    ew = wk[o + 6 : o + 12]
    rr = wk[o + 12 : o + 18]
    o += 18
    dl = wk[o : o + nq]
    qn = wk[o + nq : o + 2 * nq]
    fixed = wk[o + 2 * nq : o + 3 * nq]
    fr = wk[o + 3 * nq : o + 4 * nq]
    ntr = 0
    K = tr.shape[0]
    E, rp, ro, mu, lam, step = S[0], S[1], S[2], S[3], S[4], S[5]
    it, stall = int(S[6]), int(S[7])
    diverged = S[8] != 0.0
    done = False
    if start:
        if limited:
            for k in range(nq):
                q[k] = min(max(q[k], L[0, k]), L[1, k])
        rp, ro = _fk(C, jq, jr, q, e, J, kind, tg)
        E = 0.5 * w2 * (rp * rp + ro * ro)
        step = 0.0
        lam = math.nan
        done = (rp <= tolp and ro <= tolo) or max_it <= 0
    while True:
        if K > 0 and (start or it > int(S[6])):  # the state before this iteration, traced
            _record(tr, ntr, q, rp, ro, step, lam, J)
            ntr += 1
        if done or it >= it_stop:
            break
        # the clamped, weighted error the step aims at, and the damping from its E_c
        fp = dmax / rp if 0.0 < dmax < rp else 1.0
        fa = amax / ro if 0.0 < amax < ro else 1.0
        for r in range(6):
            x = e[r] if sw == 1.0 else e[r] * sw
            ew[r] = x * (fa if r >= 3 else fp) if (fp < 1.0 or fa < 1.0) else x
        Ec = 0.5 * w2 * (rp * rp * fp * fp + ro * ro * fa * fa)
        if sugihara:
            lam = mu * (ew_ * Ec + dmin)
        else:
            lam = mu * ew_ * Ec + 1e-12
        lam = max(lam, 1e-12)
        for r in range(6):
            rr[r] = ew[r]
            for c in range(nq):
                Jw[r, c] = J[r, c] if sw == 1.0 else J[r, c] * sw
        for c in range(nq):
            fr[c] = L[2, c]
            fixed[c] = 0.0
            viol[c] = False
        # pass 0: the damped step over the free joints; passes 1 … limit_passes: the active set
        # (joints that would cross a limit put on it, the rest re-solved with the error left
        # over, ẽ − J̃ d_fixed)
        hit = False
        for kp in range(passes + 1):
            if kp > 0:
                for c in range(nq):
                    if viol[c]:
                        fixed[c] = min(max(qn[c], L[0, c]), L[1, c]) - q[c]
                        fr[c] = 0.0
                for r in range(6):
                    s = ew[r]
                    for c in range(nq):
                        s -= Jw[r, c] * fixed[c]
                    rr[r] = s
            for r in range(6):
                for c in range(nq):
                    Jf[r, c] = Jw[r, c] * fr[c]
            _damped(Jf, r0, m, rr, lam, A, y, dl)
            for c in range(nq):
                if fr[c] == 0.0:
                    dl[c] = 0.0
            if ms > 0.0 and nq > 0:
                _clamp_step(dl, ms)
            any_v = False
            for c in range(nq):
                dl[c] += fixed[c]
                qn[c] = q[c] + dl[c]
                viol[c] = limited and fr[c] != 0.0 and (qn[c] < L[0, c] or qn[c] > L[1, c])
                any_v = any_v or viol[c]
            hit = hit or any_v
            if not any_v:
                break
        if hit:
            for c in range(nq):
                qn[c] = min(max(qn[c], L[0, c]), L[1, c])
        finite = True
        for c in range(nq):
            if not math.isfinite(dl[c]):
                finite = False
        if not finite:  # a degenerate Jacobian produced NaN: take no step
            for c in range(nq):
                qn[c] = q[c]
        rpn, ron = _fk(C, jq, jr, qn, en, Jn, kind, tg)
        En = 0.5 * w2 * (rpn * rpn + ron * ron)
        it += 1
        acc = En <= E and math.isfinite(En)
        mu = max(mu / mu_down, 1.0) if acc else min(mu * mu_up, 1e12)
        if acc:
            prog = (E - En) > stall_tol * E or (math.sqrt(2 * E) - math.sqrt(2 * max(En, 0.0))) > abs_prog
            d2 = 0.0
            for c in range(nq):
                d2 += (qn[c] - q[c]) * (qn[c] - q[c])
                q[c] = qn[c]
            step = math.sqrt(d2)
            for r in range(6):
                e[r] = en[r]
                for c in range(nq):
                    J[r, c] = Jn[r, c]
            E, rp, ro = En, rpn, ron
        else:
            diverged = not math.isfinite(En)
            prog = False
            step = 0.0
        stall = 0 if prog else stall + 1
        done = once != 0 or diverged or (rp <= tolp and ro <= tolo) or stall >= patience or it >= max_it
    S[0], S[1], S[2], S[3], S[4], S[5] = E, rp, ro, mu, lam, step
    S[6], S[7], S[8] = it, stall, 1.0 if diverged else 0.0
    S[9] = 1.0 if done else 0.0
    S[10] = ntr


_CHAIN = "float64[:, :, ::1], int64[::1], boolean[::1]"

#: The entry points and their one signature each (compiled by :func:`ikcore.compiled.warm`).
SIGNATURES = {
    "lm_batch": f"void({_CHAIN}, int64, float64[:, :, ::1], float64[:, ::1], float64[::1], float64[:, ::1], "
    "float64[:, ::1], float64[:, ::1], float64[:, :, ::1], int64, int64, int64, int64, float64[:, ::1])",
    "chain_eval": f"void({_CHAIN}, float64[:, ::1], float64[:, :, ::1], float64[:, :, ::1])",
}


@njit
def _work_size(nq):  # pragma: no cover - compiled
    """Floats of :func:`_lm`'s work buffer for nq joints (A, y, three 6×nq, three 6, four nq)."""
    k = max(min(6, nq), 1)
    return k * k + k + 18 * nq + 18 + 4 * nq


@njit
def lm_batch(C, jq, jr, kind, TG, L, P, Q, S, E6, J6, max_it, it_stop, once, start, tr):  # pragma: no cover
    """B problems, rows of Q (B, nq), S (B, S_SIZE), E6 (B, 6), J6 (B, 6, nq), in place: LM
    iterations from each state until it stops or reaches ``it_stop`` iterations (see the module
    docstring); problems whose ``S[DONE]`` is set are skipped (a continuation after the
    caller's clock check). TG (B or 1, 3, 4): their targets. ``start``: clip q into the limits
    and evaluate it first (a fresh solve; μ, it, stall are the caller's). ``tr`` (K, 7·nq + 4),
    for B = 1 only: one row per state (q, rp, ro, step, λ, J), the start's first; K = 0: none.

    The one entry point of the LM (one problem is a batch of one). It holds no lock (``nogil``):
    a large batch is split over threads by the caller."""
    B, nq = Q.shape
    nt = TG.shape[0]
    none = tr[:0]
    wk = np.empty(_work_size(nq))
    viol = np.zeros(nq, dtype=np.bool_)
    for b in range(B):
        if S[b, 9] == 0.0:
            _lm(C, jq, jr, kind, TG[b if nt > 1 else 0], L, P, Q[b], S[b], E6[b], J6[b],
                max_it, it_stop, once, start, tr if b == 0 else none, wk, viol)  # fmt: skip


@njit
def chain_eval(C, jq, jr, Q, T, J):  # pragma: no cover - compiled
    """Site transforms T (B, 4, 4) and world Jacobians J (B, 6, nq) of configurations Q (B, nq)."""
    for b in range(Q.shape[0]):
        v = _kin(C, jq, jr, Q[b], J[b])
        for i in range(3):
            for j in range(4):
                T[b, i, j] = v[4 * i + j]
        T[b, 3, 0], T[b, 3, 1], T[b, 3, 2], T[b, 3, 3] = 0.0, 0.0, 0.0, 1.0
