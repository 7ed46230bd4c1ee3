"""The multi-goal solver's iteration: :class:`PrioritizedRule` on the common loop.

:class:`PrioritizedRule` is a stop / propose / evaluate / accept rule of
:class:`ikcore.solvers.loop.Rule`, run by :func:`ikcore.solvers.loop.advance` (one
iteration: :func:`step`) and :func:`~ikcore.solvers.loop.run_rule` (a solve), as
:class:`~ikcore.solvers.loop.ERule` is the Jacobian methods'. :func:`start` makes the state
before the first iteration. The levels come from :mod:`ikcore.solvers.prioritized.levels`, the
matrix part of the step from :mod:`ikcore.solvers.nullspace`.

One iteration (recursive null-space projection, Siciliano & Slotine 1991; Baerlocher & Boulic 2004)
---------------------------------------------------------------------------------------------------
With ``n`` free joint entries, ``P_{-1} = I`` (n × n) and ``dq = 0``, for each level k (rows e_k,
Jacobian J_k; the matrix part is :func:`ikcore.solvers.nullspace.prioritized_direction`, the levels
come from the common goal evaluator :class:`ikcore.goals.GoalStack`)::

    J̃_k   = J_k P_{k−1}                                   (the part level k can still move)
    dq    ← dq + J̃_kᵀ (J̃_k J̃_kᵀ + λ_k² I)⁻¹ (e_k − J_k dq)    (damped pseudo-inverse, per level)
    P_k   = P_{k−1} − V_r V_rᵀ                            (V_r: right singular vectors of J̃_k
                                                           with σ > sv_tol; P_k stays an exact
                                                           orthogonal projector)

and finally the posture task ``dq ← dq + P_last z`` with
``z = min(rest_weight, 1)·(q_rest − q) + reference_weight·(q_ref − q) − limit_avoidance·h∇H``,
the lowest level of all (it cannot disturb any goal to first order: ``J_k P_last = 0``).
``∇H`` is the gradient of Liégeois' limit-distance criterion
``H(q) = ½ Σ_j ((q_j − m_j)/h_j)²`` (m_j the middle of joint j's range, h_j its half width).
Because every lower-level step lies in the null space of the higher levels' Jacobians,
``J_k dq`` is exactly what level k alone asked for: a lower-priority goal never degrades a
higher one to first order, and the next iteration removes the second-order drift. (Near a
*singular* optimum of a higher level — an arm stretched towards an unreachable target — the
higher level's restoring force is itself second order; there the lower levels slow its
convergence, they cannot make it worse: see the acceptance rule.)

``max_step`` is a budget on ``|dq|_∞`` spent in priority order: a level whose increment would
overrun it is shortened and the levels below get nothing that iteration (uniform scaling of the
whole step would let a big lower-level step throttle a higher level).

Joint limits (unilateral constraints) — the clamping loop
---------------------------------------------------------
The step is solved for the joints that are free; a joint whose ``q + dq`` would leave
``[lower, upper]`` is clamped onto its limit (its motion moves to the right-hand side,
``e_k − J_k dq_clamped``) and the step is solved again without it, until no free joint violates
(at most n passes; an active-set method in the spirit of Baerlocher & Boulic). Iterates never leave
the limits. ``Problem.locked`` joints never move.

Damping, acceptance and settling (why contradictory goals never oscillate)
--------------------------------------------------------------------------
Each level has its own damping λ_k (units of the Jacobian: m or rad per unit q). A trial step is
accepted when it is *lexicographically* no worse in the weighted squared errors
``E_k = Σ w_g |e_g|²``. Walking the levels from the top: a level that improved while not met
decides (accept) — so a higher level still off its tolerance always wins; a level that got worse
decides (reject) unless its largest residual stayed within 10 tolerances before and after, or its
linear model says it can be met and it stayed within 100 tolerances (second-order drift from the
levels below, which the next Newton correction removes); otherwise the next level is looked at.
Residuals are measured per goal in units of their own tolerance (m / tol_position,
rad / tol_orientation), so lengths and angles are never mixed in these tests. Any other increase,
however small, rejects: an unmet level at a compromise can only go down.

On rejection the damping of the deciding level and every lower one is multiplied by 4 — or only
of the lower ones when the deciding level was within its band (its own correction was small, so
the drift of the levels below is the culprit, and it keeps correcting at full strength) — and the
posture gain is halved. On acceptance the damping follows the deciding level's gain ratio
ρ = actual / predicted decrease, by Nielsen's rule λ ← λ · max(1/3, 1 − (2ρ − 1)³) (the levels
above: / 3), within [min_damping, max_damping]. When the hard level is more than 10 tolerances off, the iteration is
a pure Newton step on the hard goals alone (restoration). The merit of an unmet level never
increases, so the iterates settle — the joint change per iteration going to 0 — instead of
oscillating, at a compromise of the same-level goals in proportion to their weights (for two
goals pulled apart along a line, ``w_a r_a = w_b r_b``).

Hard goals at every answer
--------------------------
Whatever ends a solve (settling, the iteration cap or the time budget — also when the other goals
are met and it ends CONVERGED), it first spends up to 5 Newton steps on the hard goals alone
(the minimum-norm step ``J_hᵀ(J_h J_hᵀ + λ²I)⁻¹ e_h`` within the bounds, kept while it lowers
their error) until they are within ``constraint_tol`` (2e-7 m / rad), so a foot plant or a loop
is never returned open when it can be closed. With ``feasible_trials`` every trial point gets the
same projection (up to 3 steps, the first Jacobian reused) before it is judged: every iterate
then holds the hard goals, the acceptance test compares the other levels at feasible points, and
the trial's Jacobian is kept for the next iteration (a chord step). ``stationary_tol`` > 0 adds
a settle test for interactive use: the solve ends (STALLED / UNREACHABLE, see below) as soon as
every unmet level's gradient within the motion left to it is below ``stationary_tol`` relative
(``|J̃_kᵀ r_k| ≤ tol ‖J̃_k‖_F |r_k|``, :func:`prioritized_direction`), i.e. first-order optimal,
instead of creeping towards the compromise for tens of iterations. The humanoid preset uses both
(``assets/scenes/humanoid.json``). A solve stops

* CONVERGED — every goal within the problem's tolerances (the iterations go on while the hard
  goals are above ``constraint_tol``, 2e-7 m / rad by default, or the posture step is above
  ``null_space_tol``, and stop CONVERGED when that settles);
* STALLED / UNREACHABLE — the iterates settled (step below ``step_tol``, damping above
  ``max_damping``, or ``stall_patience`` iterations without progress) with goals unmet;
  UNREACHABLE when every unmet goal is at a stationary point of its own error (beyond reach),
  STALLED when some goal is held back by a higher-priority goal, by the same-level compromise or
  by joint limits — each goal's report says which
  (:func:`ikcore.solvers.prioritized.finish`);
* MAX_ITERATIONS / TIME_BUDGET — out of budget.

Shapes: ``q`` (nq,); errors (m,) stacked in the order of ``problem.goals``; Jacobians (m, nq).
Units: metres for position rows, radians for orientation rows.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...errors import InputError, ShapeError
from ...kinematics import Kinematics, forward_kinematics
from ...problem import Problem, Status
from ..loop import Rule, Stop, advance
from ..nullspace import prioritized_direction
from .diagnosis import _unmet_proven
from .levels import _BAND, _check_q0, _Context, _context, _goals_met, _level_norms, _total_error
from .params import PrioritizedParams, PrioritizedState, _evolve

__all__ = ["PrioritizedRule", "start", "step"]  # (_start: for solve)

Array = NDArray[np.float64]


def start(
    problem: Problem,
    q0: ArrayLike,
    params: PrioritizedParams | None = None,
    *,
    trace: bool = False,
    lower: ArrayLike | None = None,
    upper: ArrayLike | None = None,
    reference: ArrayLike | None = None,
) -> PrioritizedState:
    """The state before the first iteration (q0 clipped into the bounds; q0 is not modified).

    ``lower`` / ``upper`` (nq,) optionally tighten the bounds of this solve beyond the joint limits
    (e.g. a joint-velocity bound around the previous frame); ``reference`` (nq,) is the pose the
    ``reference_weight`` posture term pulls towards (default: q0). ``trace`` records every
    iteration for :attr:`SolveResult.trace`.
    """
    params = params or PrioritizedParams()
    _check_problem(problem)
    return _start(problem, q0, params, _context(problem, params.mode), trace, lower, upper, reference)


def _start(
    problem: Problem,
    q0: ArrayLike,
    params: PrioritizedParams,
    ctx: _Context,
    trace: bool,
    lower: ArrayLike | None,
    upper: ArrayLike | None,
    reference: ArrayLike | None,
) -> PrioritizedState:
    """:func:`start` with the problem's context given (:func:`~ikcore.solvers.prioritized.solve`
    has it from its rule: one context look-up per solve)."""
    model = problem.model
    q = _check_q0(problem, q0)
    lo = problem.lower.copy()
    hi = problem.upper.copy()
    for arr, name in ((lower, "lower"), (upper, "upper")):
        if arr is None:
            continue
        a = np.asarray(arr, dtype=float)
        if a.shape != (model.nq,) or np.any(np.isnan(a)):
            raise ShapeError(f"{name} bounds must be {model.nq} numbers without NaN, got shape {a.shape}")
        if name == "lower":
            lo = np.maximum(lo, a)
        else:
            hi = np.minimum(hi, a)
    if (lo > hi).any():
        k = int(np.argmax(lo > hi))
        raise InputError(f"bounds are empty for {model.dof_names[k]}: lower {lo[k]} > upper {hi[k]}")
    q = np.clip(q, lo, hi)
    ref = q.copy() if reference is None else _check_q0(problem, reference, "reference")
    targets = ctx.stack.prepare(ctx.stack.targets_of(problem.goals))
    e, kin = ctx.stack.errors(q, targets)
    lam = np.full(ctx.levels, params.damping)
    st = PrioritizedState(
        q=q, e=e, J=None, damping=lam, lower=lo, upper=hi, reference=ref,
        started=time.perf_counter(), tracing=trace, _kin=kin, _targets=targets,
    )  # fmt: skip
    if trace:
        st = _evolve(
            st,
            trace_error=(_total_error(ctx, e),),
            trace_q=(q.copy(),),
            trace_step=(0.0,),
            trace_damping=(float(lam.max()) if lam.size else math.nan,),
        )
    return st


def _check_problem(problem: Problem) -> None:
    if not isinstance(problem, Problem):
        raise InputError(f"expected a Problem, got {type(problem).__name__}")


def _posture(problem: Problem, q: Array, ref: Array, params: PrioritizedParams) -> Array | None:
    """The lowest-level task z (nq,): rest prior + reference pull + limit avoidance, or None."""
    z = None
    model = problem.model
    if problem.rest_weight > 0:
        z = min(problem.rest_weight, 1.0) * (model.rest - q)
    if params.reference_weight > 0:
        zr = params.reference_weight * (ref - q)
        z = zr if z is None else z + zr
    if params.limit_avoidance > 0:
        lo, hi = model.lower, model.upper
        finite = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
        if finite.any():
            mid = np.where(finite, 0.5 * (lo + hi), 0.0)
            half = np.where(finite, 0.5 * (hi - lo), 1.0)
            # −h ∇H with H = ½ Σ ((q − m)/h)²: a pull towards mid-range, in units of q per unit gain
            za = np.where(finite, -params.limit_avoidance * (q - mid) / half, 0.0)
            z = za if z is None else z + za
    return z


def _lex_compare(
    old: Array, new: Array, predicted: Array, band: Array, n_old: Array, n_new: Array, met_old: Array,
    band_f: Array, cap_f: Array,
) -> int:  # fmt: skip
    """Compare per-level errors lexicographically: ``−(k+1)`` if level k decides and improved,
    ``k+1`` if it decides and got worse, 0 if every level tied.

    ``old`` / ``new`` / ``predicted`` (L,) are the weighted squared errors E_k before, after and
    as the linear model predicted; ``n_old`` / ``n_new`` (L,) the level's largest residual in units
    of its tolerance (position / tol_position, angle / tol_orientation: unit-consistent);
    ``met_old`` whether the level was met (hard goals: within ``constraint_tol``).

    A level *decides* when it improved while unmet — so a higher level not yet met always wins —
    or when it got worse, unless both values lie within ``band_f`` tolerances, or its linear
    model predicted it can be met (``predicted`` ≤ ``band``) and it stayed within ``cap_f``
    tolerances (second-order drift from the levels below, which the next Newton correction
    removes; for the hard goals both factors are 1, so a foot plant never slides beyond its
    tolerance, not even in an intermediate iterate). Any other increase, however small, is "worse",
    so a level at a compromise can only go down (no limit cycle hiding below a threshold).
    """
    for k in range(old.size):
        a, b = old[k], new[k]
        if b < a:
            if not met_old[k]:
                return -(k + 1)
            continue
        if b > a:
            if n_old[k] <= band_f[k] and n_new[k] <= band_f[k]:
                continue
            if predicted[k] <= band[k] and n_new[k] <= cap_f[k]:
                continue
            return k + 1
    return 0


def step(
    problem: Problem, state: PrioritizedState, params: PrioritizedParams | None = None
) -> PrioritizedState:
    """One iteration from ``state`` (returned unchanged when the solve has already ended).

    Proposes the prioritized step, evaluates the goals there and accepts or rejects it (see the
    module docstring); sets ``done`` when the solve ends. The viewer's step mode calls this. It is
    one iteration of the common loop (:func:`ikcore.solvers.loop.advance`) with
    :class:`PrioritizedRule`.
    """
    return advance(PrioritizedRule(problem, params or PrioritizedParams()), state)


@dataclass(eq=False)
class _Proposal:
    """What :meth:`PrioritizedRule.propose` hands on: the state (with its Jacobian), the step
    ``dq`` (nq,) and its size ``|dq|_∞``, the weighted rows in level order (``ew`` (m,), ``Jw``
    (m, nq)), the per-level errors before (``E_old``, ``n_old``, ``n_met_old``), whether the hard
    goals are met and tight, the posture task ``z`` and whether this is a restoration step."""

    state: PrioritizedState
    met: bool
    z: Array | None
    J: Array
    ew: Array
    Jw: Array
    E_old: Array
    n_old: Array
    n_met_old: Array
    restore: bool
    dq: Array
    size: float


class PrioritizedRule(Rule):
    """The prioritized iteration on the common loop (:class:`ikcore.solvers.loop.Rule`).

    ``stop``: CONVERGED when every goal is met tightly and there is no posture task; the
    iteration cap (UNREACHABLE with proof, else MAX_ITERATIONS) and the time budget, both after
    restoring the hard goals (:func:`_end`). ``propose``: the strictly prioritized, damped step
    (:func:`prioritized_direction`, a chord Jacobian while polishing, a pure Newton step on the
    hard goals when they are more than 10 tolerances off) — or the end when every unmet level is
    stationary (``stationary_tol``), the posture settled (``null_space_tol``) or the step is below
    ``step_tol``. ``evaluate``: the goals at ``q + dq``, projected back onto the hard goals with
    ``feasible_trials``. ``accept``: the lexicographic test (:func:`_lex_compare`), damping per
    level, the stall counter and the trace; the end once the damping or the patience runs out.
    """

    __slots__ = ("ctx", "params", "problem")

    def __init__(self, problem: Problem, params: PrioritizedParams) -> None:
        self.problem = problem
        self.params = params
        self.ctx = _context(problem, params.mode)

    def ended(self, W: PrioritizedState) -> bool:
        return W.done is not None

    def stop(self, W: PrioritizedState) -> Stop | None:
        problem, ctx, params, state = self.problem, self.ctx, self.params, W
        if state.done is not None:
            return Stop(state)
        met, tight = _goals_met(problem, ctx, state.e, params)
        if tight and _posture(problem, state.q, state.reference, params) is None:
            return Stop(_evolve(state, done=Status.CONVERGED))
        if state.iteration >= problem.max_iterations:
            # a far target is UNREACHABLE (with proof), whichever budget ran out first
            out = (
                Status.UNREACHABLE
                if not met and _unmet_proven(problem, ctx, state)
                else Status.MAX_ITERATIONS
            )
            return Stop(_end(problem, ctx, state, params, Status.CONVERGED if met else out))
        if problem.time_budget is not None and time.perf_counter() - state.started > problem.time_budget:
            return Stop(_end(problem, ctx, state, params, Status.CONVERGED if met else Status.TIME_BUDGET))
        return None

    def propose(self, W: PrioritizedState) -> _Proposal | Stop:
        problem, ctx, params, state = self.problem, self.ctx, self.params, W
        q, e = state.q, state.e
        met, tight = _goals_met(problem, ctx, e, params)
        z = _posture(problem, q, state.reference, params)
        J = state.J
        if J is None:
            if (
                state._J_prev is not None
                and 0.0 < state.last_step <= params.reuse_jacobian
                and not tight
                and bool((_level_norms(problem, ctx, e, params)[0] <= ctx.band_f).all())
            ):  # chord (Shamanskii) step while polishing: every level is within 10× its tolerance
                # and the iterate barely moved, so the previous Jacobian is kept once
                J = state._J_prev
                state = _evolve(state, J=J, _J_reused=True, _J_prev=None)
            else:
                kin = state._kin if state._kin is not None else forward_kinematics(problem.model, q)
                J = ctx.stack.jacobian(kin)
                state = _evolve(state, J=J, _J_reused=False)
        ew = ctx.sw * e[ctx.perm]
        Jw = ctx.sw[:, None] * J[ctx.perm]
        errs = [ew[a:b] for a, b in ctx.bounds]
        jacs = [Jw[a:b] for a, b in ctx.bounds]
        E_old = (e * e) @ ctx.level_matrix
        n_old, n_met_old = _level_norms(problem, ctx, e, params)
        restore = bool(ctx.hard_level.size and ctx.hard_level[0] and n_old[0] > _BAND)
        if restore:  # hard goals off their tolerance: a pure Newton step back onto them first
            errs, jacs, z = errs[:1], jacs[:1], None
        if z is not None and state.posture_scale != 1.0:
            z = z * state.posture_scale
        settle = params.stationary_tol > 0 and not restore and not met  # (the settle test below)
        grads: list[float] = []
        dq, _, _ = prioritized_direction(
            errs, jacs, state.damping[: len(errs)], free=ctx.free, lower=state.lower - q, upper=state.upper - q,
            posture=z, sv_tol=params.sv_tol, max_step=params.max_step, gradients=grads if settle else None,
        )  # fmt: skip
        if settle:
            unmet = n_met_old > 1.0
            if all(g <= params.stationary_tol for g, u in zip(grads, unmet, strict=True) if u):
                # every unmet level is at a stationary point of its own error in the motion the
                # levels above leave it (first-order optimal): more iterations only creep
                st = _evolve(state, last_step=0.0)
                return Stop(_end(problem, ctx, st, params, _settled_status(problem, ctx, st, params, met)))
        size = float(np.max(np.abs(dq))) if dq.size else 0.0
        if size > params.max_step:
            dq = dq * (params.max_step / size)
            size = params.max_step
        if met and tight and size <= params.null_space_tol:
            return Stop(_evolve(state, done=Status.CONVERGED, last_step=size))
        if size <= params.step_tol:
            st = _evolve(state, last_step=size)
            return Stop(_end(problem, ctx, st, params, _settled_status(problem, ctx, st, params, met)))
        return _Proposal(state, met, z, J, ew, Jw, E_old, n_old, n_met_old, restore, dq, size)

    def evaluate(self, W: PrioritizedState, step: _Proposal) -> tuple:
        """``(q_new, e_new, kin_new, finite, restoration steps, the trial's Jacobian or None)``."""
        problem, ctx, params, state = self.problem, self.ctx, self.params, step.state
        q_new = np.clip(state.q + step.dq, state.lower, state.upper)  # rounding only: dq respects the bounds
        tg = state._targets if state._targets is not None else ctx.stack.targets_of(problem.goals)
        e_new, kin_new = ctx.stack.errors(q_new, tg)
        ok = bool(np.isfinite(e_new).all())
        if ok and params.feasible_trials and not step.restore:  # back onto the hard goals before judging
            q_new, e_new, kin_new, n_fix, J_trial = _restore_hard(
                problem, ctx, params, q_new, e_new, kin_new, tg, state.lower, state.upper, steps=3,
                full_jacobian=True,
            )  # fmt: skip
        else:
            n_fix, J_trial = 0, None
        return q_new, e_new, kin_new, ok, n_fix, J_trial

    def accept(self, W: PrioritizedState, step: _Proposal, trial: tuple) -> PrioritizedState:
        problem, ctx, params, state = self.problem, self.ctx, self.params, step.state
        q_new, e_new, kin_new, ok, n_fix, J_trial = trial
        met, z, J, E_old, n_old, size = step.met, step.z, step.J, step.E_old, step.n_old, step.size
        lam = state.damping.copy()
        E_new = (e_new * e_new) @ ctx.level_matrix if ok else E_old
        res = step.ew - step.Jw @ step.dq  # (all levels: the predicted residual of the step actually taken)
        pred_res = (res * res) @ ctx.level_ind
        if ok:
            n_new, _ = _level_norms(problem, ctx, e_new, params)
            cmp = _lex_compare(
                E_old, E_new, pred_res, ctx.band, n_old, n_new, step.n_met_old <= 1.0, ctx.band_f, ctx.cap_f
            )
        else:
            cmp = 1
        it = state.iteration + 1
        if cmp <= 0:  # accept; adapt the damping from the deciding level's gain ratio
            if cmp == 0:
                lam = lam / 3.0
            else:
                k = -cmp - 1
                pred = float(E_old[k] - pred_res[k])
                rho = (E_old[k] - E_new[k]) / pred if pred > 0 else 1.0
                lam[:k] /= 3.0
                lam[k:] *= max(1.0 / 3.0, 1.0 - (2.0 * min(rho, 1.0) - 1.0) ** 3)  # Nielsen (1999)
            lam = np.clip(lam, params.min_damping, params.max_damping)
            progress = bool((E_old - E_new > 1e-12 * np.maximum(E_old, 1e-300)).any())
            done = None
            if z is None and _goals_met(problem, ctx, e_new, params)[1]:
                done = Status.CONVERGED  # (saves the viewer and solve() one more call to find out)
            if J_trial is not None:  # the trial point's Jacobian, a restoration away from q_new: kept
                # for the next iteration as a chord step (recomputed if that step fails)
                jac = {"J": J_trial, "_J_prev": None, "_J_reused": n_fix > 0}
            else:
                jac = {"J": None, "_J_prev": None if state._J_reused else J, "_J_reused": False}
            new = _evolve(
                state, q=q_new, e=e_new, _kin=kin_new, damping=lam, iteration=it, last_step=size,
                posture_scale=min(1.0, 2.0 * state.posture_scale),
                stall=0 if progress or met else state.stall + 1, done=done, **jac,
            )  # fmt: skip
            taken = size
        else:  # reject: more damping on the level that got worse and every level below it — or, when
            # that level was within its band before (its own step was a small correction, so the drift
            # of the levels below is the culprit), only on those: it keeps correcting at full strength
            k = cmp - 1
            if n_old[k] <= ctx.band_f[k] and k + 1 < lam.size and not step.restore:
                lam[k + 1 :] *= 4.0
            else:
                lam[k:] *= 4.0
            # (a reused Jacobian that failed is recomputed at this iterate)
            jac = {"J": None, "_J_prev": None, "_J_reused": False} if state._J_reused else {}
            new = _evolve(
                state, damping=lam, iteration=it, last_step=0.0, posture_scale=0.5 * state.posture_scale,
                stall=state.stall + 1, **jac,
            )  # fmt: skip
            taken = 0.0
            if lam[k] > params.max_damping:
                new = _end(problem, ctx, new, params, _settled_status(problem, ctx, new, params, met))
        if new.done is None and new.stall >= params.stall_patience:
            new = _end(problem, ctx, new, params, _settled_status(problem, ctx, new, params, met))
        if state.tracing:
            new = _evolve(
                new,
                trace_error=(*state.trace_error, _total_error(ctx, new.e)),
                trace_q=(*state.trace_q, new.q.copy()),
                trace_step=(*state.trace_step, taken),
                trace_damping=(*state.trace_damping, float(lam.max()) if lam.size else math.nan),
            )
        return new


def _restore_hard(
    problem: Problem,
    ctx: _Context,
    params: PrioritizedParams,
    q: Array,
    e: Array,
    kin: Kinematics,
    targets: Any,
    lower: Array,
    upper: Array,
    *,
    steps: int,
    chord: bool = True,
    full_jacobian: bool = False,
) -> tuple[Array, Array, Kinematics, int, Array | None]:
    """Newton steps on the hard goals alone from ``q``: ``(q, e, kin, steps taken, J)``.

    Each step is level 0's damped (λ = ``min_damping``) minimum-norm Gauss–Newton step within the
    bounds, ``dq = J_hᵀ (J_h J_hᵀ + λ² I)⁻¹ e_h`` (weighted rows, clamping loop), kept only while it
    lowers the hard level's squared error; the steps stop once every hard goal is within
    ``constraint_tol`` (and the problem's tolerances). The minimum-norm step is the smallest joint
    change that closes the constraints to first order, so it disturbs the soft goals as little as
    any correction can. With ``chord`` the hard Jacobian of the first step is kept for the next
    ones: they move q by about the residual, so it stays accurate to that order (a drift of 1e-4 m
    comes back to ~1e-8 m in two steps). With ``full_jacobian`` the first step evaluates the whole
    stack's Jacobian at the starting ``q`` and returns it as ``J`` (None when no step was needed):
    the caller keeps it for the next iteration, whose point differs from it only by the
    restoration (a chord step: one Jacobian per iteration, not two).
    """
    if ctx.hard_stack is None:
        return q, e, kin, 0, None
    a, b = ctx.bounds[0]
    sw = ctx.sw[a:b]
    rows = ctx.perm[a:b]
    col = ctx.level_matrix[:, 0]
    Jh = J_full = None
    taken = 0
    for _ in range(steps):
        if _level_norms(problem, ctx, e, params)[1][0] <= 1.0:
            break
        if Jh is None or not chord:
            if full_jacobian and J_full is None:
                J_full = ctx.stack.jacobian(kin)
                Jh = sw[:, None] * J_full[rows]
            else:
                Jh = sw[:, None] * ctx.hard_stack.jacobian(kin)
            if not ctx.free.all():
                Jh[:, ~ctx.free] = 0.0
        r = sw * e[rows]
        # the plain minimum-norm step (one small m_h × m_h solve), re-solved without the joints it
        # pushes through a bound they already sit on (a straight knee); the clamping loop only
        # when that is not enough or the step would overrun max_step
        Ja = Jh
        fast = False
        for _ in range(3):
            try:
                dq = Ja.T @ np.linalg.solve(Ja @ Ja.T + params.min_damping**2 * np.eye(r.size), r)
            except np.linalg.LinAlgError:
                break
            q1 = q + dq
            out = (q1 < lower) | (q1 > upper)
            if not out.any():
                fast = bool(np.isfinite(dq).all() and float(np.abs(dq).max()) <= params.max_step)
                break
            if not np.all((q[out] <= lower[out]) | (q[out] >= upper[out])):
                break
            Ja = Ja.copy() if Ja is Jh else Ja
            Ja[:, out] = 0.0
        if not fast:
            dq, _, _ = prioritized_direction(
                [r], [Jh], [params.min_damping], free=ctx.free, lower=lower - q, upper=upper - q,
                sv_tol=params.sv_tol, max_step=params.max_step,
            )  # fmt: skip
        q1 = np.clip(q + dq, lower, upper)
        e1, kin1 = ctx.stack.errors(q1, targets)
        if not (np.isfinite(e1).all() and float((e1 * e1) @ col) < float((e * e) @ col)):
            break
        q, e, kin = q1, e1, kin1
        taken += 1
    return q, e, kin, taken, J_full


def _end(
    problem: Problem, ctx: _Context, state: PrioritizedState, params: PrioritizedParams, status: Status
) -> PrioritizedState:
    """Finish with ``status`` — after restoring the hard goals when they are off.

    Whatever ended the solve (convergence of the other goals at the iteration cap, budget, stall,
    compromise), the hard goals may sit off ``constraint_tol``; up to 5 Newton steps on the hard
    level alone (:func:`_restore_hard`, kept only while they reduce its error) put them back, so a
    foot plant or a loop closure is never returned open when it can be closed. The status is then
    re-checked (CONVERGED only if every goal is met).
    """
    if ctx.hard_stack is None:
        return _evolve(state, done=status)
    tg = state._targets if state._targets is not None else ctx.stack.targets_of(problem.goals)
    for _ in range(5):
        kin = state._kin if state._kin is not None else forward_kinematics(problem.model, state.q)
        q, e, kin, n, _ = _restore_hard(
            problem, ctx, params, state.q, state.e, kin, tg, state.lower, state.upper, steps=1
        )
        if not n:
            break
        state = _evolve(
            state, q=q, e=e, J=None, _kin=kin, _J_reused=False, _J_prev=None,
            iteration=state.iteration + 1, last_step=float(np.max(np.abs(q - state.q))),
        )  # fmt: skip
        if state.tracing:
            state = _evolve(
                state,
                trace_error=(*state.trace_error, _total_error(ctx, e)),
                trace_q=(*state.trace_q, q.copy()),
                trace_step=(*state.trace_step, state.last_step),
                trace_damping=(*state.trace_damping, params.min_damping),
            )
    met = _goals_met(problem, ctx, state.e, params)[0]
    if met:
        status = Status.CONVERGED
    elif status is Status.CONVERGED:  # the restoration could not keep what was met
        status = Status.STALLED
    return _evolve(state, done=status)


def _settled_status(
    problem: Problem, ctx: _Context, state: PrioritizedState, params: PrioritizedParams, met: bool
) -> Status:
    if met:
        return Status.CONVERGED
    return Status.UNREACHABLE if _unmet_proven(problem, ctx, state) else Status.STALLED
