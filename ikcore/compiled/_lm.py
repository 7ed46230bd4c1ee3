"""The compiled Levenberg–Marquardt kernel (numba) — ikcore's one LM — and the serial-chain
kinematics it runs on besides the tree evaluator; two entry points:

* :func:`lm_batch` — B problems, each through the one LM loop (written inside it), in place: the single
  solve and the drag (a batch of one), a batch's continuation after a verdict, a large batch
  (the caller splits it over threads: the kernel holds no GIL), the traced run (each
  iteration's state written into a preallocated trace array: the viewer's step mode and
  convergence plot), and — with no iteration — the goal evaluation of
  :class:`ikcore.goals.GoalStack` (``errors_only``: the start state without its Jacobian);
* :func:`chain_eval` — site transforms and 6×nq Jacobians of B configurations of a serial chain.

Data (prepared once per model / per solve by :mod:`ikcore.solvers._lmkernel` and
:mod:`ikcore.goals`, never here):

* the goals' evaluation, one of two:

  - a serial chain to one site (``P[chain]`` = goal kind + 1: 1 position, 2 orientation, 3
    pose): ``C`` (n+1, 4, 4), ``jq`` (n,) q index and ``jr`` (n,) revolute flag of each moving
    joint — :class:`ikcore.kinematics.chain.SerialChain`'s arrays: ``T(q) = C_0 M_1(q) C_1 ⋯
    M_n(q) C_n`` with ``M_k = Rz(q)`` or ``Tz(q)``; world Jacobian columns
    ``[z_k × (p − o_k); z_k]`` (revolute) and ``[z_k; 0]`` (prismatic), rows ``[v; ω]``; error
    ``e = [p_t − p; log(R_t Rᵀ)]`` (its position and / or orientation rows);
  - any goals on any tree (``P[chain]`` = 0): ``MI`` … ``GI``, the arrays of
    :mod:`ikcore.compiled._tree` (position, orientation, pose, centre of mass, loops);

  the targets ``tg`` (G, 3, 4) = ``[R_target | p_target]`` per goal;
* ``L`` (4, nq): lower limits, upper limits, free (1) / locked (0) entries, the rest pose;
* ``RW`` (2, m): each row's weight √w and its residual column (2g + 1 for an angle row of goal
  g, else 2g);
* ``P``: the parameters (:data:`P_FIELDS`), and per call ``max_it`` / ``it_stop`` / ``once`` /
  ``start``;
* the state ``S`` (:data:`S_FIELDS`), ``q`` (nq,), ``e`` (m,), ``J`` (m, nq), the residuals
  ``res`` (2G: per goal the norm of its length rows, m, and of its angle rows, rad), in place.

The iteration (written for one problem; the tests check it against a numpy oracle): the
weighted error ``ẽ = √w e`` clamped per goal (its length part to ``max_target_distance``, its
angle part to ``max_target_angle``), the damping ``λ = μ (w E_c + λ_min)`` (Sugihara) or
``μ w E_c`` (Chan & Lawrence), at least 1e-12, with ``E_c = ½|ẽ|²``; the step
``J̃ᵀ(J̃J̃ᵀ + λI)⁻¹ẽ`` (or ``(J̃ᵀJ̃ + λI)⁻¹J̃ᵀẽ`` when m > n, Cholesky) over the free joints, plus
with ``rest_weight = ρ > 0`` the pull ``(I − J̃⁺J̃) ρ (q_rest − q)`` in the goals' null space,
clamped to ``max_step``; joints that would cross a limit put on it and the rest re-solved with
the error left over (the active set, ``limit_passes`` times); the Jacobian analytic or by
central differences of e (``fd``, step ``fd_eps``); a step accepted when E = ½|√w e|² is finite
and not larger (μ ÷ μ_down, never below 1; else μ × μ_up, at most 1e12) — the LM rule, here and
nowhere else; progress as :func:`ikcore.solvers.loop.made_progress`. The loop stops when
every goal is within tolerance, after ``stall_patience`` iterations without progress, at
``max_it`` iterations, when E stops being finite, after one iteration (``once``) or — paused,
``S[DONE] = 0`` — at ``it_stop`` iterations, so the caller can check its clock and continue.
What the stop *means* (converged, unreachable, stalled, ...) is not decided here:
:func:`ikcore.solvers.verdicts.check` gives the verdict.

Compile time: every loop is written out over scalars (no slice assignment, no temporary array
expressions: those cost numba seconds of compile each), each helper called with one set of
argument types, two entry points with explicit signatures (a second specialisation — a literal
argument, a non-contiguous array — would compile everything again; the tree evaluator has no
entry point of its own, since every entry point that holds it compiles it again), compiled
once into the cache of :mod:`ikcore.compiled`; every helper is ``inner`` (no reference counting,
no Python wrapper: :func:`ikcore.compiled.njit`), and no helper is called with a literal where
it is also called with a variable (``_record``'s row was once both: two copies). No ``prange``: numba's parallel pipeline tripled
the compile time; threads over the nogil kernel give the same parallelism.
"""

from __future__ import annotations

import math

import numpy as np

from . import njit
from ._tree import _goals_at, _log, tree_work_size

__all__ = ["HELPERS", "P_FIELDS", "SIGNATURES", "S_FIELDS", "chain_eval", "lm_batch"]

#: The entries of the parameter vector ``P`` (float64; flags and counts as exact floats).
P_FIELDS = (
    "tol_position", "tol_orientation", "max_target_distance", "max_target_angle",
    "sugihara", "error_weight", "damping_min", "mu_up", "mu_down", "max_step", "stall_tol",
    "abs_progress", "limit_passes", "stall_patience", "limited", "chain", "fd", "fd_eps",
    "rest_weight", "errors_only",
)  # fmt: skip
#: The entries of the state vector ``S`` (float64): E, μ, the last λ and step norm, iteration and
#: stall counts, diverged, done, trace rows written by this call.
S_FIELDS = ("E", "mu", "lam", "step", "it", "stall", "diverged", "done", "traced")
S_SIZE = len(S_FIELDS)
E_, MU, LAM, STEP, IT, STALL, DIV, DONE, TRACED = range(S_SIZE)


@njit(inner=True)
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


@njit(inner=True)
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


@njit(inner=True)
def _damped(Jf, m, r, lam, A, y, out):  # pragma: no cover - compiled
    """``out = (J_fᵀJ_f + λI)⁻¹ J_fᵀ r`` over the m rows of J_f (m, n), in the smaller form:
    ``J_fᵀ (J_f J_fᵀ + λI)⁻¹ r`` (m × m) when m ≤ n; Cholesky of the SPD matrix A (k, k)."""
    n = Jf.shape[1]
    if m <= n:
        k = m
        for i in range(m):
            for j in range(i + 1):
                s = 0.0
                for c in range(n):
                    s += Jf[i, c] * Jf[j, c]
                A[i, j] = s
            A[i, i] += lam
            y[i] = r[i]
    else:
        k = n
        for i in range(n):
            for j in range(i + 1):
                s = 0.0
                for c in range(m):
                    s += Jf[c, i] * Jf[c, j]
                A[i, j] = s
            A[i, i] += lam
            s = 0.0
            for c in range(m):
                s += r[c] * Jf[c, i]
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
                s += y[i] * Jf[i, c]
            out[c] = s
    else:
        for c in range(n):
            out[c] = y[c]


@njit(inner=True)
def _clamp_step(dl, ms):  # pragma: no cover - compiled
    """Scale dl so that max |dl_k| ≤ ms (ms > 0)."""
    a = 0.0
    for x in dl:
        a = max(a, abs(x))
    if a > ms:
        sc = ms / a
        for k in range(dl.shape[0]):
            dl[k] *= sc


@njit(inner=True)
def _record(tr, row, q, res, step, lam, J):  # pragma: no cover - compiled
    """Trace row: q (nq), the residuals (2G), step, λ, J (m·nq)."""
    nq = q.shape[0]
    nc = res.shape[0]
    for k in range(nq):
        tr[row, k] = q[k]
    for c in range(nc):
        tr[row, nq + c] = res[c]
    o = nq + nc
    tr[row, o] = step
    tr[row, o + 1] = lam
    o += 2
    m = J.shape[0]
    for r in range(m):
        for c in range(nq):
            tr[row, o + r * nq + c] = J[r, c]


@njit(inner=True)
def _converged(res, tolp, tolo):  # pragma: no cover - compiled
    """Every goal within its tolerances: res (2G) = (length, angle) residuals per goal."""
    for c in range(res.shape[0]):
        if res[c] > (tolo if c % 2 else tolp):
            return False
    return True


_CHAIN = "float64[:, :, ::1], int64[::1], boolean[::1]"
_TREE = "int64[:, ::1], float64[:, :, ::1], float64[:, :, ::1], int64[::1], boolean[:, ::1], int64[:, ::1]"

#: The entry points and their one signature each (compiled by :func:`ikcore.compiled.warm`).
SIGNATURES = {
    "lm_batch": f"void({_CHAIN}, {_TREE}, float64[:, :, :, ::1], float64[:, ::1], float64[::1], "
    "float64[:, ::1], float64[:, ::1], float64[:, ::1], float64[:, ::1], float64[:, :, ::1], float64[:, ::1], "
    "int64, int64, int64, int64, float64[:, ::1])",
    "chain_eval": f"void({_CHAIN}, float64[:, ::1], float64[:, :, ::1], float64[:, :, ::1])",
}


_F1, _F2, _F3 = "float64[::1]", "float64[:, ::1]", "float64[:, :, ::1]"
#: The helpers a cold compile builds first, in worker processes of their own
#: (:func:`ikcore.compiled.warm`), for exactly the argument types lm_batch calls them with: its
#: compile (and chain_eval's) then loads them from the cache. (Types that drift from the call's
#: cost time, not correctness: lm_batch then compiles that helper itself; a test checks them.)
HELPERS = {
    "_tree._goals_at": f"(int64[:, ::1], {_F3}, {_F3}, int64[::1], boolean[:, ::1], int64[:, ::1], {_F3}, "
    f"{_F1}, {_F1}, {_F2}, boolean, {_F1})",
    "_fk": f"({_F3}, int64[::1], boolean[::1], {_F1}, {_F1}, {_F2}, int64, {_F2})",
    "_damped": f"({_F2}, int64, {_F1}, float64, {_F2}, {_F1}, {_F1})",
    "_record": f"({_F2}, int64, {_F1}, {_F1}, float64, float64, {_F2})",
    "_clamp_step": f"({_F1}, float64)",
    "_converged": f"({_F1}, float64, float64)",
    "_work_size": "(int64, int64, int64, int64)",
}


@njit(inner=True)
def _work_size(nq, m, nc, nb):  # pragma: no cover - compiled
    """Floats of the LM loop's work buffer: A, y, three m×nq, five m, five nq, two 2G, the
    chain's 6 + 6×nq, the tree evaluator's."""
    k = max(min(m, nq), 1)
    return k * k + k + 3 * m * nq + 5 * m + 5 * nq + 2 * nc + 6 + 6 * nq + tree_work_size(nb, nq)


@njit
def lm_batch(
    C, jq, jr, MI, MK, SK, SB, mask, GI, TG, L, P, RW, Q, SS, EE, JJ, RR, max_it, it_stop, once, start, TR
):  # pragma: no cover
    """B problems, rows of Q (B, nq), SS (B, S_SIZE), EE (B, m), JJ (B, m, nq), RR (B, 2G), in place:
    LM iterations from each state until it stops or reaches ``it_stop`` iterations (see the
    module docstring); problems whose ``S[DONE]`` is set are skipped (a continuation after the
    caller's clock check). TG (B or 1, G, 3, 4): their goals' targets. ``start``: clip q into the
    limits and evaluate it first (a fresh solve; μ, it, stall are the caller's). ``tr`` (K,
    nq + 2G + 2 + m·nq), for B = 1 only: one row per state (q, residuals, step, λ, J), the
    start's first; K = 0: none.

    The goals are evaluated by the serial chain's kernel (``P[chain]`` = the goal kind + 1; then
    C, jq, jr are the chain and TG[:, 0] its target) or by the tree evaluator (``P[chain]`` = 0:
    MI … GI, :func:`ikcore.compiled._tree.tree_eval`'s model and goal arrays).

    The one entry point of the LM (one problem is a batch of one). It holds no lock (``nogil``):
    a large batch is split over threads by the caller."""
    B, nq = Q.shape
    nt = TG.shape[0]
    none = TR[:0]
    wk = np.empty(_work_size(nq, EE.shape[1], RR.shape[1], MI.shape[0]))
    viol = np.zeros(nq, dtype=np.bool_)
    # each row's residual column (RW[1] as integers, once per call)
    rc = np.empty(EE.shape[1], dtype=np.int64)
    for r in range(rc.shape[0]):
        rc[r] = int(RW[1, r])
    for b in range(B):
        if SS[b, 7] != 0.0:
            continue
        # the LM loop of problem b (written here, not in a function of its own: each level of
        # calls compiles everything below it again); q, S, e, J, res in place
        tg = TG[b if nt > 1 else 0]
        tg0 = tg[0]
        q, S, e, J, res = Q[b], SS[b], EE[b], JJ[b], RR[b]
        tr = TR if b == 0 else none
        nq = q.shape[0]
        m = e.shape[0]
        nc = res.shape[0]
        tolp, tolo = P[0], P[1]
        dmax, amax = P[2], P[3]
        sugihara = P[4] != 0.0
        ew_, dmin, mu_up, mu_down = P[5], P[6], P[7], P[8]
        ms, stall_tol, abs_prog = P[9], P[10], P[11]
        passes, patience = int(P[12]), int(P[13])
        limited = P[14] != 0.0
        chain = int(P[15])
        fd = P[16] != 0.0
        h = P[17]
        rho = P[18]
        want_J = P[19] == 0.0  # (errors_only: the evaluation of the start alone, with max_it = 0)
        kmax = max(min(m, nq), 1)
        # the work arrays, views of the caller's one buffer wk (no allocation per problem)
        o = kmax * kmax
        A = wk[:o].reshape((kmax, kmax))
        y = wk[o : o + kmax]
        o += kmax
        Jw = wk[o : o + m * nq].reshape((m, nq))
        Jf = wk[o + m * nq : o + 2 * m * nq].reshape((m, nq))
        Jn = wk[o + 2 * m * nq : o + 3 * m * nq].reshape((m, nq))
        o += 3 * m * nq
        en = wk[o : o + m]
        ew = wk[o + m : o + 2 * m]
        rr = wk[o + 2 * m : o + 3 * m]
        ep = wk[o + 3 * m : o + 4 * m]
        em = wk[o + 4 * m : o + 5 * m]
        o += 5 * m
        dl = wk[o : o + nq]
        qn = wk[o + nq : o + 2 * nq]
        fixed = wk[o + 2 * nq : o + 3 * nq]
        fr = wk[o + 3 * nq : o + 4 * nq]
        zr = wk[o + 4 * nq : o + 5 * nq]
        o += 5 * nq
        resn = wk[o : o + nc]
        fc = wk[o + nc : o + 2 * nc]
        o += 2 * nc
        wk6 = wk[o : o + 6]
        J6 = wk[o + 6 : o + 6 + 6 * nq].reshape((6, nq))
        o += 6 + 6 * nq
        wt = wk[o:]
        K = tr.shape[0]
        # trace rows written (0; not the literal 0, which made numba compile _record twice, for
        # a literal row and for an int64 one)
        ntr = min(K, 0)
        E, mu, lam, step = S[0], S[1], S[2], S[3]
        it, stall = int(S[4]), int(S[5])
        diverged = S[6] != 0.0
        done = False
        fresh = start  # the start state still to evaluate (through the loop's one evaluation)
        jw_ok = False
        if start and limited:
            for k in range(nq):
                q[k] = min(max(q[k], L[0, k]), L[1, k])
        while True:
            if fresh:
                for c in range(nq):
                    qn[c] = q[c]
            else:
                if K > 0 and (start or it > int(S[4])):  # the state before this iteration, traced
                    _record(tr, ntr, q, res, step, lam, J)
                    ntr += 1
                if done or it >= it_stop:
                    break
                # the clamped, weighted error the step aims at (each goal's length part to
                # max_target_distance, its angle part to max_target_angle), and the damping from its E_c
                clamp = False
                for c in range(nc):
                    lim = amax if c % 2 else dmax
                    fc[c] = lim / res[c] if 0.0 < lim < res[c] else 1.0
                    clamp = clamp or fc[c] < 1.0
                Ec = 0.0
                for r in range(m):
                    x = e[r] * RW[0, r]
                    if clamp:
                        x *= fc[rc[r]]
                    ew[r] = x
                    Ec += x * x
                Ec *= 0.5
                # the LM damping (Sugihara: λ = μ (w E_c + λ_min); Chan & Lawrence: λ = μ w E_c)
                if sugihara:
                    lam = mu * (ew_ * Ec + dmin)
                else:
                    lam = mu * ew_ * Ec + 1e-12
                lam = max(lam, 1e-12)
                for r in range(m):
                    rr[r] = ew[r]
                if not jw_ok:  # J̃ = √w J, again only when J changed (a rejected step keeps it)
                    for r in range(m):
                        for c in range(nq):
                            Jw[r, c] = J[r, c] * RW[0, r]
                    jw_ok = True
                for c in range(nq):
                    fr[c] = L[2, c]
                    fixed[c] = 0.0
                    viol[c] = False
                # pass 0: the damped step over the free joints (plus the rest pull in the null space of
                # the goals); passes 1 … limit_passes: the active set (joints that would cross a limit
                # put on it, the rest re-solved with the error left over, ẽ − J̃ d_fixed)
                hit = False
                for kp in range(passes + 1):
                    if kp > 0:
                        for c in range(nq):
                            if viol[c]:
                                fixed[c] = min(max(qn[c], L[0, c]), L[1, c]) - q[c]
                                fr[c] = 0.0
                                for r in range(m):  # (J̃_f's other columns are as they were)
                                    Jf[r, c] = Jw[r, c] * fr[c]
                        for r in range(m):
                            s = ew[r]
                            for c in range(nq):
                                s -= Jw[r, c] * fixed[c]
                            rr[r] = s
                    else:
                        for r in range(m):
                            for c in range(nq):
                                Jf[r, c] = Jw[r, c] * fr[c]
                    _damped(Jf, m, rr, lam, A, y, dl)
                    if kp == 0 and rho > 0.0:
                        # (I − J̃⁺J̃) z with z = ρ (q_rest − q), J̃⁺ = J̃ᵀ(J̃J̃ᵀ + 1e-9 I)⁻¹ (the pull
                        # towards the rest pose that leaves the goals unchanged to first order)
                        for c in range(nq):
                            zr[c] = rho * (L[3, c] - q[c])
                        for r in range(m):
                            s = 0.0
                            for c in range(nq):
                                s += Jf[r, c] * zr[c]
                            en[r] = s
                        _damped(Jf, m, en, 1e-9, A, y, qn)
                        for c in range(nq):
                            dl[c] += zr[c] - qn[c]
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
            # the evaluation at qn (the one call site of the goals' code: each one compiles it
            # again): e, and J analytic or by central differences of e,
            # J[:, k] = −(e(q + h e_k) − e(q − h e_k)) / 2h (jv = 2k + 1, 2k + 2), the residuals
            # (each goal's length rows' norm, its angle rows') and E = ½ Σ (√w e)²
            wantv = want_J or not fresh
            nv = 2 * nq + 1 if fd and wantv else 1
            qk = 0.0
            for jv in range(nv):
                kv = (jv - 1) // 2
                out = en
                if jv % 2 == 1:
                    qk = qn[kv]
                    qn[kv] = qk + h
                    out = ep
                elif jv > 0:
                    qn[kv] = qk - h
                    out = em
                want = jv == 0 and wantv and not fd
                if chain > 0:  # the serial chain's kinematics: its position / orientation rows of 6
                    # (a pose goal's 6 rows straight into e and J; one kind alone through wk6, J6)
                    full = m == 6
                    _fk(C, jq, jr, qn, out if full else wk6, Jn if full and want else J6, chain - 1, tg0)
                    if not full:
                        r0 = 3 if chain == 2 else 0
                        for r in range(m):
                            out[r] = wk6[r0 + r]
                            if want:
                                for c in range(nq):
                                    Jn[r, c] = J6[r0 + r, c]
                else:
                    _goals_at(MI, MK, SK, SB, mask, GI, tg, qn, out, Jn, want, wt)
                if jv > 0 and jv % 2 == 0:
                    qn[kv] = qk
                    for r in range(m):
                        Jn[r, kv] = -(ep[r] - em[r]) / (2.0 * h)
            for c in range(nc):
                resn[c] = 0.0
            En = 0.0
            for r in range(m):
                x = en[r]
                resn[rc[r]] += x * x
                x *= RW[0, r]
                En += x * x
            for c in range(nc):
                resn[c] = math.sqrt(resn[c])
            En *= 0.5
            if fresh:  # the start state: taken whatever its error
                for r in range(m):
                    e[r] = en[r]
                    if want_J:
                        for c in range(nq):
                            J[r, c] = Jn[r, c]
                for c in range(nc):
                    res[c] = resn[c]
                E = En
                step = 0.0
                lam = math.nan
                done = _converged(res, tolp, tolo) or max_it <= 0
                fresh = False
                continue
            it += 1
            # the LM rule: a step is taken when E does not grow (μ ÷ μ_down, never below 1), else
            # rejected (μ × μ_up, at most 1e12)
            acc = En <= E and math.isfinite(En)
            mu = max(mu / mu_down, 1.0) if acc else min(mu * mu_up, 1e12)
            if acc:
                prog = (E - En) > stall_tol * E or (math.sqrt(2 * E) - math.sqrt(2 * max(En, 0.0))) > abs_prog
                d2 = 0.0
                for c in range(nq):
                    d2 += (qn[c] - q[c]) * (qn[c] - q[c])
                    q[c] = qn[c]
                step = math.sqrt(d2)
                for r in range(m):
                    e[r] = en[r]
                    for c in range(nq):
                        J[r, c] = Jn[r, c]
                for c in range(nc):
                    res[c] = resn[c]
                E = En
                jw_ok = False
            else:
                diverged = not math.isfinite(En)
                prog = False
                step = 0.0
            stall = 0 if prog else stall + 1
            done = once != 0 or diverged or _converged(res, tolp, tolo) or stall >= patience or it >= max_it
        S[0], S[1], S[2], S[3] = E, mu, lam, step
        S[4], S[5], S[6] = it, stall, 1.0 if diverged else 0.0
        S[7] = 1.0 if done else 0.0
        S[8] = ntr


@njit
def chain_eval(C, jq, jr, Q, T, J):  # pragma: no cover - compiled
    """Site transforms T (B, 4, 4) and world Jacobians J (B, 6, nq) of configurations Q (B, nq)."""
    for b in range(Q.shape[0]):
        v = _kin(C, jq, jr, Q[b], J[b])
        for i in range(3):
            for j in range(4):
                T[b, i, j] = v[4 * i + j]
        T[b, 3, 0], T[b, 3, 1], T[b, 3, 2], T[b, 3, 3] = 0.0, 0.0, 0.0, 1.0
