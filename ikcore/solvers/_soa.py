"""Levenberg–Marquardt over a large batch in struct-of-arrays layout — the fast batched path.

:func:`~ikcore.solvers.iterative.iterate` keeps a batch as arrays of small matrices (``J`` of
shape (B, m, n)); numpy then spends ~0.1 µs per tiny matrix product and more on the bookkeeping of
every problem's iteration state. Here a batch is a set of *rows over the batch*: ``Q`` is (n, b), the
error ``e`` (m, b), the Jacobian ``J`` (m, n, b), so every operation is one element-wise numpy call
over b problems (~0.7 ns per element on this machine), the kinematics comes from the generated
chain code (:mod:`ikcore.kinematics.chain`) and the normal equations are assembled and Cholesky-solved entry by
entry.

The iteration is the same as :class:`~ikcore.solvers.jacobian.LMMethod`'s (the tests check the
results agree): the clamped error ``ẽ``; ``λ = μ(w·½|ẽ|² + λ_min)`` (Sugihara) or ``μ w ½|ẽ|²``
(Chan); the step ``d = Jᵀ(JJᵀ + λI)⁻¹ẽ`` (or ``(JᵀJ + λI)⁻¹Jᵀẽ`` when m > n) clamped to
``max_step``; joints that would cross a limit are fixed on it and the rest re-solved (the
active set, ``limit_passes`` times); the step is accepted when E = ½|√w e|² does not grow
(μ ÷ μ_down, else μ × μ_up). A problem leaves the batch when it converges, stalls
(``stall_patience`` iterations without progress), runs out of iterations or its error stops being
finite; the caller (:func:`~ikcore.solvers.iterative._run`) then gives each the same verdict as
for any other path (converged, unreachable, stalled, ...).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from ..problem import GoalKind
from .evaluate import SoAGoal
from .iterative import IterState, made_progress

Array = NDArray[np.float64]

__all__ = ["chol_solve_soa", "damped_soa", "lm_batch"]

#: Below this many unfinished problems, each continues in the one-problem loop.
_HANDOVER = 32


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


def _clamp(d: Array, max_step: float) -> Array:
    if max_step <= 0:
        return d
    a = np.abs(d).max(axis=0)
    return d * np.minimum(1.0, max_step / np.maximum(a, 1e-300))


def lm_batch(
    ctx: Any,
    Q0: Array,
    rows: NDArray[np.int64] | None,
    max_iterations: int,
    deadline: float | None,
    single: Callable[[IterState], IterState | None] | None = None,
) -> IterState | None:
    """Run LM on every problem of the batch until each converges or needs a verdict; returns the
    :class:`~ikcore.solvers.iterative.IterState` (AoS layout, all B problems), or None
    when this path does not apply (no generated code, finite differences, a rest prior, ...).

    An iteration here costs ~600 numpy calls whatever the batch size, so once fewer than
    ``_HANDOVER`` problems are left, each straggler continues on its own through ``single``
    (the one-problem loop :meth:`~ikcore.solvers.jacobian.LMMethod.run1`, given its state)."""
    from .jacobian import LMMemory, LMRule  # (jacobian imports this module)

    ev = ctx.ev
    if ev.code is None or ev.fd or ctx.problem.rest_weight > 0 or ev.single is None:
        return None
    p = ctx.params
    B, n = Q0.shape
    sw = float(ev.sqrt_w[0])
    w2 = sw * sw
    tolp, tolo = ctx.tol2
    lo = ctx.lo[:, None]
    hi = ctx.hi[:, None]
    free = ctx.free[:, None].astype(float)
    free_all = bool(ctx.free.all())
    limited = ctx.limited
    dmax, amax = p.max_target_distance, p.max_target_angle
    rule = LMRule.of(p)
    ms, passes = p.max_step, p.limit_passes
    stall_tol, patience = p.stall_tol, p.stall_patience
    abs_prog = ctx.abs_progress
    kind = ev.kind
    n_lin = 3 if kind in (GoalKind.POSITION, GoalKind.POSE) else 0

    tgt = ev._target(rows, B)
    kin = SoAGoal(ev, np.broadcast_to(tgt, (B, *tgt.shape[1:])))
    Q = np.ascontiguousarray((np.minimum(np.maximum(Q0, ctx.lo), ctx.hi) if limited else Q0).T)
    e, J, rp, ro = kin(Q)
    E = 0.5 * w2 * (rp * rp + ro * ro)
    m = e.shape[0]
    mu = np.ones(B)
    it = np.zeros(B, dtype=np.int64)
    stall = np.zeros(B, dtype=np.int64)
    step = np.zeros(B)
    lamv = np.full(B, np.nan)
    div = np.zeros(B, dtype=bool)
    # outputs (SoA), written when a problem leaves the batch
    oQ, oe, oJ = np.empty((n, B)), np.empty((m, B)), np.empty((m, n, B))
    orp, oro, oE, omu = np.empty(B), np.empty(B), np.empty(B), np.empty(B)
    oit, ostall = np.empty(B, dtype=np.int64), np.empty(B, dtype=np.int64)
    ostep, olam, odiv = np.empty(B), np.empty(B), np.empty(B, dtype=bool)
    idx = np.arange(B)

    def leave(mask: NDArray[np.bool_]) -> None:
        k = np.flatnonzero(mask)
        dst = idx[k]
        oQ[:, dst], oe[:, dst], oJ[:, :, dst] = Q[:, k], e[:, k], J[:, :, k]
        orp[dst], oro[dst], oE[dst], omu[dst] = rp[k], ro[k], E[k], mu[k]
        oit[dst], ostall[dst], ostep[dst], olam[dst], odiv[dst] = it[k], stall[k], step[k], lamv[k], div[k]

    conv = (rp <= tolp) & (ro <= tolo)
    out = conv | (max_iterations <= 0)
    while True:
        if out.any():
            leave(out)
            keep = np.flatnonzero(~out)
            if keep.size == 0:
                break
            idx = idx[keep]
            Q, e, J = Q[:, keep], e[:, keep], J[:, :, keep]
            rp, ro, E, mu = rp[keep], ro[keep], E[keep], mu[keep]
            it, stall, step, lamv, div = it[keep], stall[keep], step[keep], lamv[keep], div[keep]
            kin.take(keep)
        if deadline is not None and time.perf_counter() > deadline:
            leave(np.ones(idx.size, dtype=bool))
            break
        if single is not None and idx.size < _HANDOVER:
            for k in range(idx.size):
                W1 = IterState(
                    q=Q[:, k][None].copy(), e=e[:, k][None].copy(), J=J[:, :, k][None].copy(),
                    E=E[k : k + 1].copy(), res=np.array([[rp[k], ro[k]]]),
                    rows=None if rows is None else rows[idx[k] : idx[k] + 1],
                    it=it[k : k + 1].copy(), stall=stall[k : k + 1].copy(), step=step[k : k + 1].copy(),
                    lam=lamv[k : k + 1].copy(), kicks=np.zeros(1, dtype=np.int64),
                    diverged=div[k : k + 1].copy(), memory=LMMemory(mu[k : k + 1].copy()),
                )  # fmt: skip
                N = single(W1)
                if N is None:
                    break
                i = idx[k]
                oQ[:, i], oe[:, i], oJ[:, :, i] = N.q[0], N.e[0], N.J[0]
                orp[i], oro[i] = N.res[0]
                oE[i], omu[i], oit[i], ostall[i] = N.E[0], cast(LMMemory, N.memory).mu[0], N.it[0], N.stall[0]
                ostep[i], olam[i], odiv[i] = N.step[0], N.lam[0], N.diverged is not None and N.diverged[0]
            else:
                break
            raise AssertionError("run1 declined a problem lm_batch accepted")  # pragma: no cover
        # -- the step ------------------------------------------------------------------------
        ew = e if sw == 1.0 else e * sw
        Jw = J if sw == 1.0 else J * sw
        fp = np.minimum(1.0, dmax / np.maximum(rp, 1e-300)) if dmax > 0 else None
        fa = np.minimum(1.0, amax / np.maximum(ro, 1e-300)) if amax > 0 else None
        if fp is not None or fa is not None:
            ew = ew.copy()
            if fp is not None and n_lin:
                ew[:n_lin] *= fp
            if fa is not None and m > n_lin:
                ew[n_lin:] *= fa
        f2 = (rp * fp) ** 2 if fp is not None else rp * rp
        g2 = (ro * fa) ** 2 if fa is not None else ro * ro
        Ec = 0.5 * w2 * (f2 + g2)
        lam = rule.damping(mu, Ec)
        Jf = Jw if free_all else Jw * free
        d = damped_soa(Jf, ew, lam)
        if not free_all:
            d = d * free
        d = _clamp(d, ms)
        if limited:
            qn = Q + d
            viol = (qn < lo) | (qn > hi)
            hit = viol.any(axis=0)
            if passes and hit.any():
                # re-solve only the problems that still cross a limit after each pass (one
                # that crosses none keeps its step: another pass would give the same)
                s = np.flatnonzero(hit)
                fr_all = np.broadcast_to(free > 0, (n, s.size)).copy()
                fixed_all = np.zeros((n, s.size))
                act = np.arange(s.size)
                vs, ds = viol[:, s], d[:, s]
                for k in range(passes):
                    sa = s[act]
                    qa = Q[:, sa]
                    Ja = Jw[:, :, sa]
                    fixed = np.where(vs, np.minimum(np.maximum(qa + ds, lo), hi) - qa, fixed_all[:, act])
                    fr = fr_all[:, act] & ~vs
                    r = ew[:, sa] - np.einsum("mnb,nb->mb", Ja, fixed)
                    dd = damped_soa(Ja * fr, r, lam[sa]) * fr
                    ds = _clamp(dd, ms) + fixed
                    d[:, sa] = ds
                    fixed_all[:, act], fr_all[:, act] = fixed, fr
                    qn_a = qa + ds
                    vs = fr & ((qn_a < lo) | (qn_a > hi))
                    still = vs.any(axis=0)
                    if not still.any() or k == passes - 1:
                        break
                    act, vs, ds = act[still], vs[:, still], ds[:, still]
        bad = ~np.isfinite(d).all(axis=0)
        if bad.any():  # a degenerate Jacobian produced NaN: take no step there
            d[:, bad] = 0.0
        qn = Q + d
        if limited:
            qn = np.minimum(np.maximum(qn, lo), hi)
        en, Jn, rpn, ron = kin(qn)
        En = 0.5 * w2 * (rpn * rpn + ron * ron)
        it = it + 1
        fin = np.isfinite(En)
        acc = rule.accepts(E, En)
        prog = acc & made_progress(E, np.where(fin, En, 0.0), stall_tol, abs_prog)
        dq = qn - Q
        step = np.where(acc, np.sqrt((dq * dq).sum(axis=0)), 0.0)
        if acc.all():
            Q, e, J, E, rp, ro = qn, en, Jn, En, rpn, ron
        else:
            Q = np.where(acc, qn, Q)
            e = np.where(acc, en, e)
            J = np.where(acc, Jn, J)
            E, rp, ro = np.where(acc, En, E), np.where(acc, rpn, rp), np.where(acc, ron, ro)
        mu = rule.next_mu(mu, acc)
        stall = np.where(prog, 0, stall + 1)
        lamv = lam
        div = ~fin
        conv = (rp <= tolp) & (ro <= tolo)
        out = conv | div | (stall >= patience) | (it >= max_iterations)

    return IterState(
        q=np.ascontiguousarray(oQ.T),
        e=np.ascontiguousarray(oe.T),
        J=np.ascontiguousarray(oJ.transpose(2, 0, 1)),
        E=oE,
        res=np.stack([orp, oro], axis=1),
        rows=rows,
        it=oit,
        stall=ostall,
        step=ostep,
        lam=olam,
        kicks=np.zeros(B, dtype=np.int64),
        diverged=odiv,
        memory=LMMemory(omu),
    )
