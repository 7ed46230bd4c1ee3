"""The stop tests of the common loop and the verdicts of stopped solves, with the UNREACHABLE proofs.

* **Stopping** (:func:`check`, before every iteration, per problem):

  - CONVERGED when every goal's position residual ≤ ``tol_position`` and orientation residual
    ≤ ``tol_orientation``;
  - otherwise, after ``max_iterations`` iterations, or after ``stall_patience`` consecutive
    iterations without progress (relative decrease of E ≤ ``stall_tol`` and decrease of the
    weighted error norm ≤ 1 % of the smaller tolerance; a rejected step counts), or
    when the time budget is spent, the verdict is decided by the *stationarity* test below.

* **Unreachable vs stalled** (the documented criterion, decided in one place, :func:`_verdict`;
  the prioritized solvers use the same test through :func:`proven_unreachable`). UNREACHABLE
  needs proof, one of:

  1. the target lies outside the reach ball of the site (:func:`ikcore.kinematics.reach_sphere`:
     the sum of the link lengths and prismatic travels from the first moving joint, a sound
     upper bound) — certain, whatever the start and the limits, so a far target (3× reach,
     10⁶ m) is UNREACHABLE however the iterations ended, with ``closest_reach`` = where the site
     ended;
  2. a *confirmed* minimum: with the weighted error ``ẽ`` and Jacobian ``J̃``, the projected
     gradient ``g = P(J̃ᵀ ẽ)`` (dropping locked joints and joints on a limit pushed outwards),
     ``ρ = |g| / (‖J̃‖_F |ẽ|) ≤ grad_tol`` (``0.01 · grad_tol`` when the iterations ran out) with
     and without the limits; then the second-order test :func:`_probe_minimum` (a
     finite-difference Hessian and probes along its negative directions, the singular
     direction and every joint axis) finds no descent — a zero gradient at a saddle, a folded
     (q = −π) or stretched singular start is *not* a minimum: the probe moves the arm off it and
     the solve goes on; and ``_GLOBAL_SEEDS`` seeded short LM descents from other starts
     (:func:`_beaten_elsewhere`) get no lower (else STALLED: a local minimum, not a dead end).

  A minimum only the limits make is STALLED ("not proof"), as is a stationary point the test
  could not confirm. Otherwise the solver stopped while a descent direction still existed:
  STALLED (no progress), MAX_ITERATIONS or TIME_BUDGET. Statuses are decided from these values
  (the codes below, ``_VERDICTS``), never from message strings.

The one-problem and the batched cases are one coding (a single solve is a batch of one).
:func:`_beaten_elsewhere` runs seeded solves inside a verdict, so it imports the batch driver
(:func:`ikcore.solvers.drivers._run`) and LM at call time, not at import.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..problem import GoalKind, Problem, Status
from .base import SolverParams
from .loop import Context, IterState, Method, _evaluate, _init

__all__ = ["check", "lower", "proven_unreachable"]

Array = NDArray[np.float64]


# status codes inside the loop
_RUN, _CONV, _MAXIT, _STALL, _UNREACH, _DIVERGED, _TIME, _LIMIT, _UNPROVEN, _MINIMUM, _LOCAL = range(11)


#: per verdict code: the status it reports, and its own message ("": the status's, ``_MESSAGES``)
_VERDICTS: dict[int, tuple[Status, str]] = {
    _CONV: (Status.CONVERGED, ""),
    _MAXIT: (Status.MAX_ITERATIONS, ""),
    _STALL: (Status.STALLED, ""),
    _DIVERGED: (Status.DIVERGED, ""),
    _TIME: (Status.TIME_BUDGET, ""),
    # the two proofs of UNREACHABLE: the reach ball (_UNREACH), a confirmed minimum (_MINIMUM)
    _UNREACH: (
        Status.UNREACHABLE,
        "target outside the reach of the chain (beyond its reach ball): closest reach reported",
    ),
    _MINIMUM: (
        Status.UNREACHABLE,
        "error at a confirmed local minimum above tolerance (stationary, and the second-order test "
        "found no descent): no motion from here reduces it; closest reach reported",
    ),
    # a minimum that only the joint limits create: STALLED, never UNREACHABLE (the target may
    # well be reachable from another start, as restarts often show)
    _LIMIT: (
        Status.STALLED,
        "stopped against joint limits at a local minimum: the limits block every descent direction "
        "from here; this is not proof the target is out of reach (try restarts or another start pose)",
    ),
    # a stationary point the second-order test did not confirm as a minimum (a saddle it could
    # not leave, or its escapes ran out): STALLED, never UNREACHABLE
    _UNPROVEN: (
        Status.STALLED,
        "stopped at a stationary point (a saddle or a singular pose, e.g. a folded or stretched arm) "
        "that the second-order test could not confirm as a minimum: not proof the target is out of "
        "reach (try restarts or another start pose)",
    ),
    # a confirmed local minimum that another start beats: STALLED (the target may well be reachable)
    _LOCAL: (
        Status.STALLED,
        "stopped at a local minimum of the error (no motion from here reduces it), but another start "
        "gets closer to the target: not out of reach (restarts or another start pose find it)",
    ),
}


_STATUS = {c: s for c, (s, _) in _VERDICTS.items()}


_CODE_MESSAGES = {c: m for c, (_, m) in _VERDICTS.items() if m}


_CONV_1 = np.array([_CONV])


_RUN_1 = np.array([_RUN])


_CONV_1.flags.writeable = False


_RUN_1.flags.writeable = False


def _stationary(ctx: Context, W: IterState, grad_tol: float) -> NDArray[np.bool_]:
    """Stationary with the limits *and* without them: a true minimum, not one the limits make."""
    rho, rho_free = _gradient_ratios(ctx, W)
    return (rho <= grad_tol) & (rho_free <= grad_tol)


def _gradient_ratio(ctx: Context, W: IterState, *, limits: bool = True) -> Array:
    """ρ = |P(J̃ᵀẽ)| / (‖J̃‖_F |ẽ|) per problem (0 when the error is 0). ``limits=False`` keeps
    the gradient of joints sitting on a limit (only locked joints are dropped)."""
    return _gradient_ratios(ctx, W)[0 if limits else 1]


def _gradient_ratios(ctx: Context, W: IterState) -> tuple[Array, Array]:
    """(ρ with the limits, ρ without them) per problem (b,), one gradient for both:
    ``g = J̃ᵀẽ``; P drops locked joints, and with the limits also joints on a limit that g
    pushes outwards; ``ρ = |P g| / (‖J̃‖_F |ẽ|)``. (Few array calls, matrix products rather
    than einsum: this runs for every stopped attempt, a single solve's too, where each call's
    overhead is most of the cost.)"""
    ew, Jw = W.e, W.J
    if not ctx.unit_w:
        sw = ctx.ev.sqrt_w
        ew = ew * sw
        Jw = Jw * sw[:, None]
    b, m, n = Jw.shape
    g = (ew[:, None, :] @ Jw).reshape(b, n)
    g2 = g * g
    # kept with the limits: inside the band on the side g pushes towards (g = 0 adds nothing)
    lo_t, hi_t = ctx.grad_bands
    inside = np.where(g < 0, W.q > lo_t, W.q < hi_t)
    ff = ctx.free_f
    jj = Jw.reshape(b, 1, m * n) @ Jw.reshape(b, m * n, 1)
    ee = ew.reshape(b, 1, m) @ ew.reshape(b, m, 1)
    scale = np.maximum(np.sqrt(jj.reshape(b) * ee.reshape(b)), 1e-300)
    return np.sqrt((g2 * inside) @ ff) / scale, np.sqrt(g2 @ ff) / scale


def _out_of_reach(ctx: Context, W: IterState) -> NDArray[np.bool_]:
    """Per problem: the target is certainly out of reach (outside :attr:`Context.reach`). The
    goal's own target (no batch rows) is tested once per solve."""
    B = W.q.shape[0]
    if ctx.reach is None:
        return np.zeros(B, dtype=bool)
    if W.rows is None:
        far = ctx.scratch.get("out_of_reach")
        if far is None:
            far = ctx.scratch["out_of_reach"] = bool(_far(ctx, ctx.ev._target(None, 1))[0])
        return np.full(B, far)
    return _far(ctx, ctx.ev._target(W.rows, B))


def _far(ctx: Context, tgt: Array) -> NDArray[np.bool_]:
    """(k,) targets (k, 3) or (k, 4, 4) outside the reach ball by more than the tolerance."""
    centre, radius = ctx.reach  # type: ignore[misc]
    p = tgt if ctx.ev.kind is GoalKind.POSITION else tgt[..., :3, 3]
    d = np.sqrt(((p - centre) ** 2).sum(axis=-1))
    return d > radius + ctx.problem.tol_position


def _probe_minimum(
    ctx: Context, W: IterState, cand: NDArray[np.bool_], *, move: bool = True
) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]]:
    """The second-order test of apparent minima: ``(escaped, verified, limit_held)`` per problem.

    A stationary point of ``E = ½|ẽ|²`` with e ≠ 0 may be a saddle or a maximum rather than a
    minimum — a folded arm (q = −π: the site on the base, the gradient exactly 0, every bend
    of the elbow helps), or a stretched arm whose target lies inside the workspace (J has lost
    rank, Jᵀe = 0, yet bending helps). For each candidate (at most ``_MAX_KICKS`` escapes per
    solve):

    1. the Hessian ``H = ∂²E/∂q²`` over the free joints by central differences of the gradient
       ``−J̃ᵀẽ`` (step ``_HESS_H``; 2·nq evaluations), symmetrised; λ_min its smallest eigenvalue;
    2. E at ``q ± s·v`` for s in ``_PROBE_STEPS`` and v each of: the eigenvectors of H with
       negative eigenvalues (two most negative), the right singular vector of J̃'s smallest
       singular value (null space included), and — for nq ≤ ``_AXIS_PROBE_MAX_NQ`` — every free
       joint axis; probes are clipped into the limits.

    If a probe lowers E by more than a relative ``_PROBE_GAIN`` the point is not a minimum: with
    ``move`` the problem moves to the best probe and continues (its stall counter reset), and it
    is ``escaped``. Otherwise it is ``verified`` a minimum when ``λ_min ≥ −_CURV_TOL · max|λ|``
    (no descent to second order either); when H has a clearly negative direction that the
    probes could not use because joints sit on a limit, it is ``limit_held`` (a minimum the
    limits make, not evidence of an unreachable target). A candidate with neither flag is an
    unconfirmed stationary point: never reported UNREACHABLE.
    """
    B = cand.shape[0]
    escaped = np.zeros(B, dtype=bool)
    verified = np.zeros(B, dtype=bool)
    held = np.zeros(B, dtype=bool)
    c = np.flatnonzero(cand & (W.kicks < _MAX_KICKS))
    if c.size == 0:
        return escaped, verified, held
    n = W.q.shape[1]
    free = np.asarray(ctx.free, dtype=bool)
    fidx = np.flatnonzero(free)
    rows = W.rows
    sw = ctx.ev.sqrt_w
    q = W.q[c]
    k = c.size
    E0 = W.E[c]
    # 1. Hessian of E by central differences of the gradient −J̃ᵀẽ (free joints only)
    nf = fidx.size
    h = _HESS_H
    steps = np.zeros((nf, n))
    steps[np.arange(nf), fidx] = h
    Qh = np.concatenate(
        [(q[:, None, :] + steps[None]).reshape(-1, n), (q[:, None, :] - steps[None]).reshape(-1, n)]
    )
    rh = None if rows is None else np.tile(np.repeat(rows[c], nf), 2)
    eh, Jh = ctx.ev(Qh, rh)
    gh = -np.einsum("bmn,bm->bn", Jh * (sw * sw)[:, None], eh)[:, fidx]  # ∇E at each probe
    gp, gm = gh[: k * nf].reshape(k, nf, nf), gh[k * nf :].reshape(k, nf, nf)
    H = (gp - gm) / (2.0 * h)
    H = 0.5 * (H + np.swapaxes(H, 1, 2))
    H = np.where(np.isfinite(H), H, 0.0)
    lam, V = np.linalg.eigh(H)
    lam_min = lam[:, 0]
    scale = np.maximum(np.abs(lam).max(axis=1), 1e-300)
    negative = lam_min < -_CURV_TOL * scale
    # 2. probe directions (k, d, n)
    dirs = []
    for j in range(min(2, nf)):
        d = np.zeros((k, n))
        d[:, fidx] = V[:, :, j]
        dirs.append(d)
    Jw = W.J[c] * sw[:, None] * free
    _, _, Vt = np.linalg.svd(Jw, full_matrices=True)
    dirs.append(Vt[:, -1, :])
    if n <= _AXIS_PROBE_MAX_NQ:
        for j in fidx:
            d = np.zeros((k, n))
            d[:, j] = 1.0
            dirs.append(d)
    D = np.stack(dirs, axis=1)  # (k, d, n)
    S = np.array([s * sign for s in _PROBE_STEPS for sign in (1.0, -1.0)])
    P = q[:, None, None, :] + S[None, :, None, None] * D[:, None, :, :]  # (k, s, d, n)
    ns, nd = S.size, D.shape[1]
    Qp = P.reshape(-1, n)
    if ctx.limited:
        Qp = np.clip(Qp, ctx.lo, ctx.hi)
    rp = None if rows is None else np.repeat(rows[c], ns * nd)
    e, J, E, res = _evaluate(ctx, Qp, rp)
    E = np.where(np.isfinite(E), E, np.inf).reshape(k, ns * nd)
    best = np.argmin(E, axis=1)
    Eb = E[np.arange(k), best]
    ok = Eb < E0 * (1.0 - _PROBE_GAIN)
    on_lim = (
        ((q <= ctx.lo + 1e-9) | (q >= ctx.hi - 1e-9))[:, free].any(axis=1)
        if ctx.limited
        else np.zeros(k, dtype=bool)
    )
    verified[c] = ~ok & ~negative
    held[c] = ~ok & negative & on_lim
    kicks = W.kicks.copy()
    if move and ok.any():
        sel = c[ok]
        pk = np.arange(k)[ok] * (ns * nd) + best[ok]
        for key, val in (("q", Qp), ("e", e), ("J", J), ("E", E.reshape(-1)), ("res", res)):
            arr = getattr(W, key).copy()
            arr[sel] = val[pk]
            setattr(W, key, arr)
        W.stall = W.stall.copy()
        W.stall[sel] = 0
        kicks[sel] += 1
        escaped[sel] = True
    W.kicks = kicks
    return escaped, verified, held


_MAX_KICKS = 8


_HESS_H = 1e-5


_PROBE_STEPS = (1e-3, 0.05, 0.3)


_PROBE_GAIN = 1e-7


_CURV_TOL = 1e-6


_AXIS_PROBE_MAX_NQ = 24


def check(
    ctx: Context, W: IterState, max_iterations: int, out_of_time: bool
) -> tuple[NDArray[np.int64], IterState]:
    """Status code per problem (_RUN to continue, else the verdict) and the state, which a
    saddle escape (see :func:`_probe_minimum`) may have changed. The verdict of a stopped,
    unconverged problem is :func:`_verdict`'s."""
    p = ctx.params
    res = W.res
    if res.shape[0] == 1 and res.shape[1] == 2:  # one goal, one problem: floats are cheaper
        (rp, ro), (tp, to) = res[0].tolist(), ctx.tol2
        conv = np.array([rp <= tp and ro <= to])
    else:
        conv = ctx.ev.converged(res)
    if not ctx.can_move:
        return np.where(conv, _CONV, np.where(_out_of_reach(ctx, W), _UNREACH, _STALL)), W
    patience = p.settings.stall_patience
    div = W.diverged
    if conv.shape[0] == 1 and not out_of_time and (div is None or not div[0]):
        if conv[0]:
            return _CONV_1, W
        if W.stall[0] < patience and W.it[0] < max_iterations:
            return _RUN_1, W
    code = np.where(conv, _CONV, _RUN)
    stop = ~conv & ((W.stall >= patience) | (W.it >= max_iterations))
    if out_of_time:
        stop = ~conv
    if not ctx.verdicts:
        plain = np.where(W.stall >= patience, _STALL, _TIME if out_of_time else _MAXIT)
        code = np.where(stop, plain, code)
        return (code if div is None else np.where(div & ~conv, _DIVERGED, code)), W
    if np.count_nonzero(stop) or (div is not None and np.count_nonzero(div)):
        W = W.but()  # a saddle escape changes the copy, not the caller's state
        verdict, escaped = _verdict(ctx, W, stop, max_iterations, out_of_time)
        stop &= ~escaped
        code = np.where(stop, verdict, code)
        if div is not None:
            code = np.where(div & ~conv, _DIVERGED, code)
    return code, W


def _verdict(
    ctx: Context,
    W: IterState,
    stop: NDArray[np.bool_],
    max_iterations: int,
    out_of_time: bool,
    *,
    move: bool = True,
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """The one place that decides why a stopped, unconverged solve stopped (every iterative
    method: the Jacobian ones, CCD, FABRIK; :func:`goal_unreachable` gives the same test to the
    prioritized solvers). Returns ``(code, escaped)`` per problem; ``escaped`` problems were
    moved off a saddle (W changed) and go on.

    * UNREACHABLE with proof only: the target lies outside the reach ball (certain, whatever
      the start and the limits — a far target is UNREACHABLE however the iterations ended), or
      the solve is at a minimum that the second-order test :func:`_probe_minimum` confirmed
      (stationary with and without the limits, no probe lowers E, no negative curvature).
    * STALLED (``_LIMIT``) when the limits make the minimum; STALLED (``_UNPROVEN``) when the
      point looks stationary but the test could not confirm a minimum (or its escapes ran out);
    * else STALLED / MAX_ITERATIONS / TIME_BUDGET by what ran out.
    """
    p = ctx.params
    patience, gt = p.settings.stall_patience, p.settings.grad_tol
    stalled = W.stall >= patience
    other = np.where(stalled, _STALL, _TIME if out_of_time else _MAXIT)
    far = stop & _out_of_reach(ctx, W)
    code = np.where(far, _UNREACH, other)
    escaped = np.zeros(stop.shape[0], dtype=bool)
    rest = stop & ~far
    if not np.count_nonzero(rest):
        return code, escaped
    thr = np.where(stalled, gt, 1e-2 * gt)
    rho, rho_free = _gradient_ratios(ctx, W)
    stat = rest & (rho <= thr)
    if not np.count_nonzero(stat):
        return code, escaped
    free_stat = rho_free <= thr
    code = np.where(stat & ~free_stat, _LIMIT, code)  # the limits block every descent direction
    cand = stat & free_stat
    if np.count_nonzero(cand) and not out_of_time:  # out of time: no probing, the verdict is TIME_BUDGET
        esc, ver, held = _probe_minimum(ctx, W, cand & (W.it < max_iterations) if move else cand, move=move)
        unproven = cand & ~esc & ~ver & ~held
        if ctx.confirm and (cand & ver).any():
            # a confirmed local minimum is still no proof when another start gets lower
            beaten = _beaten_elsewhere(ctx, W.q, W.E, W.rows, cand & ver)
            code = np.where(cand & ver & beaten, _LOCAL, code)
            ver = ver & ~beaten
        code = np.where(cand & ver, _MINIMUM, code)
        code = np.where(cand & held, _LIMIT, code)
        code = np.where(unproven, np.where(stalled, _UNPROVEN, other), code)
        escaped = esc
    return code, escaped


def _beaten_elsewhere(
    ctx: Context, q: Array, E: Array, rows: NDArray[np.int64] | None, cand: NDArray[np.bool_]
) -> NDArray[np.bool_]:
    """Per problem (configurations q (b, nq), their E (b,), target rows): some other start
    reaches a lower error than this confirmed local minimum.

    For each candidate, ``_GLOBAL_SEEDS`` seeded uniformly random in-limit configurations (the
    same ones every time: repeated verdicts at a held target agree) each get
    ``_GLOBAL_ITERATIONS`` Levenberg–Marquardt iterations, run side by side as one batch; the
    candidate is beaten when one of them ends with E below ``(1 − 1e-6)·E``. This does not make
    a local minimum a proof (nothing short of an exact solver does), but it turns the classic
    false verdict — a 6-DOF arm in a local minimum of the pose error, for a target it reaches
    from elsewhere — into STALLED.
    """
    from .drivers import _run  # (a solve inside the verdict: the driver is imported at call time)
    from .jacobian import LMMethod, LMParams

    out = np.zeros(cand.shape[0], dtype=bool)
    c = np.flatnonzero(cand)
    if c.size == 0:
        return out
    k = _GLOBAL_SEEDS
    sub = Context.make(ctx.problem, LMParams(), ctx.ev.targets, confirm=False)  # no nested check
    g = np.random.default_rng(0)
    Q = np.clip(ctx.problem.model.random_q(g, k), ctx.lo, ctx.hi)
    Q = np.tile(Q, (c.size, 1))
    src = np.repeat(c, k)
    Q[:, ~ctx.free] = q[src][:, ~ctx.free]
    rr = None if rows is None else rows[src]
    o = _run(sub, LMMethod(), Q, rr, _GLOBAL_ITERATIONS, None)
    best = o.E.reshape(c.size, k).min(axis=1)
    out[c] = lower(best, E[c])
    return out


def lower(E_new: Any, E_old: Any) -> Any:
    """True where ``E_new`` is lower than ``E_old`` by more than rounding: ``E_new < E_old (1 −
    1e-6)`` (E = ½|√w e|², so |e| lower by about 5e-7 relative). Another start that ends in the
    same minimum differs from it by rounding only (q by ~1e-9 rad); such an answer is not
    "better", so a re-solve at a held target keeps its q (the viewer re-solves every frame) and
    a minimum is not "beaten elsewhere" by itself."""
    return E_new < E_old * (1.0 - 1e-6)


_GLOBAL_SEEDS = 8


_GLOBAL_ITERATIONS = 40


@dataclass(frozen=True)
class _ProofParams(SolverParams):
    """The settings :func:`proven_unreachable` judges with (a stalled solve, a strict gradient)."""

    grad_tol: float = 1e-3
    stall_patience: int = 1
    stall_tol: float = 0.0


def proven_unreachable(problem: Problem, q: Array, *, grad_tol: float = 1e-3) -> NDArray[np.bool_]:
    """(G,) per goal of ``problem``: True when goal i is unmet at ``q`` and provably cannot be
    met from here — its target is outside the reach ball of its site, or ``q`` is a confirmed
    minimum of that goal's own error (:func:`_verdict`, the test every iterative method uses:
    stationary with and without the limits at relative gradient ≤ ``grad_tol``, and no probe of
    the second-order test lowers it). A met goal, a saddle, a singular start or a minimum the
    limits make give False. The prioritized / weighted solvers decide UNREACHABLE with this.
    """
    q = problem.model.check_q(q, "q")
    out = np.zeros(len(problem.goals), dtype=bool)
    params = _ProofParams(grad_tol=grad_tol)
    for i, g in enumerate(problem.goals):
        sub = problem.with_goals((g,))
        ctx = Context.make(sub, params)
        W = _init(ctx, Method(), np.asarray(q, dtype=float)[None].copy(), None)
        if ctx.ev.converged(W.res)[0]:
            continue
        W.stall = np.ones(1, dtype=np.int64)
        if not ctx.can_move:
            out[i] = bool(_out_of_reach(ctx, W)[0])
            continue
        code, _ = _verdict(ctx, W, np.ones(1, dtype=bool), 1 << 30, False, move=False)
        out[i] = int(code[0]) in (_UNREACH, _MINIMUM)
    return out
