"""Several goals at once: strict task priorities, weighted blending, limits and a posture prior.

The multi-goal solver of ikcore. It takes the same :class:`~ikcore.problem.Problem` as every other
solver and returns the same :class:`~ikcore.problem.SolveResult`, with a per-goal report that says
which goals were met, the residual of each, the priority level it was pursued at and — for the
viewer's "why did it not reach" panel — a reason when it was not met (diagnosed when first read).
It runs on the common iteration loop (:func:`ikcore.solvers.iterative.advance`):
:class:`PrioritizedRule` is its stop / propose / evaluate / accept rule, as
:class:`~ikcore.solvers.iterative.ERule` is the Jacobian methods'.

Levels
------
Goals are grouped into *levels*. Hard goals (foot plants, loop closures) always form level 0 on
their own. In ``mode="priority"`` the soft goals follow, one level per distinct ``priority`` value
(smaller value = higher priority); in ``mode="weighted"`` all soft goals share one level and are
blended by their weights only. Within a level, a goal of weight w contributes the rows
``√w e`` and ``√w J`` (so the level minimises ``Σ w_g |e_g − J_g dq|²``).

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
  by joint limits — each goal's report says which (:func:`finish`);
* MAX_ITERATIONS / TIME_BUDGET — out of budget.

Shapes: ``q`` (nq,); errors (m,) stacked in the order of ``problem.goals``; Jacobians (m, nq).
Units: metres for position rows, radians for orientation rows.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..cache import derived_table
from ..errors import InputError, ShapeError
from ..goals import GoalStack
from ..kinematics import (
    Kinematics,
    forward_kinematics,
)
from ..model import Model
from ..problem import GoalKind, GoalReport, Problem, SolveResult, Status, Trace, goal_reports
from .base import SolverInfo, SolverParams, SolverState, param
from .iterative import Rule, Stop, advance, proven_unreachable, run_rule
from .nullspace import prioritized_direction

__all__ = [
    "GoalStack",
    "LevelInfo",
    "PrioritizedParams",
    "PrioritizedState",
    "WeightedParams",
    "build_levels",
    "finish",
    "level_info",
    "prioritized_direction",
    "solve",
    "solver_infos",
    "start",
    "step",
]

Array = NDArray[np.float64]

_MODES = ("priority", "weighted")
#: A level's residuals may wander within _BAND tolerances while lower levels are pursued (the next
#: iteration's Newton correction removes that second-order drift; hard goals are polished to
#: constraint_tol, and restored before an unconverged solve returns) ...
_BAND = 10.0
#: ... and a level that its linear model says can be met may drift up to _CAP × _BAND tolerances.
_CAP = 10.0


# ------------------------------------------------------------------------------------------------
# parameters
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PrioritizedParams(SolverParams):
    """Settings of the multi-goal solver (registry key ``"prioritized"``); defaults suit the humanoid.

    ``mode="priority"`` honours ``Goal.priority`` strictly; ``"weighted"`` blends all soft goals
    by weight (hard goals still come first). See the module docstring for the maths.
    """

    mode: str = param("priority", choices=_MODES, help="strict priority levels, or one weighted level")
    damping: float = param(1e-2, min=1e-9, max=10.0, log=True, help="initial λ of every level (m or rad)")
    min_damping: float = param(1e-6, min=1e-12, max=10.0, log=True, help="damping floor λ_min (m or rad)")
    max_damping: float = param(
        1e4, min=1e-3, max=1e8, log=True, help="λ above which a level counts as settled (m or rad)"
    )
    sv_tol: float = param(
        1e-6, min=1e-12, max=0.1, log=True, help="σ below which a direction stays free for lower levels"
    )
    max_step: float = param(0.5, min=1e-6, max=10.0, help="largest |dq|_∞ per iteration (rad / m)")
    step_tol: float = param(
        1e-10, min=1e-15, max=1e-2, log=True, help="settled when |dq|_∞ is below (rad / m)"
    )
    constraint_tol: float = param(
        2e-7, min=1e-12, max=1e-2, log=True, help="hard goals are polished to this residual (m / rad)"
    )
    reuse_jacobian: float = param(
        0.05,
        min=0.0,
        max=1.0,
        help="polishing: after a step with |dq|_∞ below this, reuse J once (0 = never)",
    )
    stationary_tol: float = param(
        0.0,
        min=0.0,
        max=0.1,
        help="settled once every unmet level's relative gradient is below this (0 = off; the viewer's "
        "humanoid uses 1e-3)",
    )
    feasible_trials: bool = param(
        False,
        help="project every trial point back onto the hard goals before judging it (hard goals held "
        "at every iterate; the viewer's humanoid uses it)",
    )
    stall_patience: int = param(
        10, min=1, max=1000, integer=True, help="settled after this many iterations without progress"
    )
    null_space_tol: float = param(
        1e-4, min=1e-12, max=1.0, log=True, help="with a posture term: stop once its step is below (rad / m)"
    )
    limit_avoidance: float = param(
        0.0, min=0.0, max=1.0, help="gain of the null-space joint-limit avoidance gradient (0 = off)"
    )
    reference_weight: float = param(
        0.0,
        min=0.0,
        max=1.0,
        help="null-space pull towards the reference pose (previous frame), per iteration",
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.min_damping > self.max_damping:
            raise InputError(
                f"{type(self).__name__}.min_damping={self.min_damping} exceeds max_damping={self.max_damping}"
            )


@dataclass(frozen=True)
class WeightedParams(PrioritizedParams):
    """The same solver blending every soft goal by weight (registry key ``"weighted"``)."""

    mode: str = param("weighted", choices=_MODES, help="strict priority levels, or one weighted level")


# ------------------------------------------------------------------------------------------------
# levels
# ------------------------------------------------------------------------------------------------
def build_levels(problem: Problem, mode: str = "priority") -> list[list[int]]:
    """Goal indices per level, highest first: hard goals first, then by priority (``"priority"``)
    or all soft goals in one level (``"weighted"``). Empty levels are dropped."""
    if mode not in _MODES:
        raise InputError(f"mode {mode!r} invalid; valid: {', '.join(_MODES)}")
    goals = problem.goals
    hard = [i for i, g in enumerate(goals) if g.hard]
    soft = [i for i, g in enumerate(goals) if not g.hard]
    levels: list[list[int]] = [hard] if hard else []
    if mode == "weighted":
        if soft:
            levels.append(soft)
    else:
        for p in sorted({int(goals[i].priority) for i in soft}):
            levels.append([i for i in soft if int(goals[i].priority) == p])
    return levels


@dataclass(frozen=True, eq=False)
class _Context:
    """What a solve of one problem *structure* needs (cached: frames differ only by targets)."""

    model: Model
    stack: GoalStack
    groups: tuple[tuple[int, ...], ...]
    goal_level: NDArray[np.int64]  # (G,) level of each goal
    perm: NDArray[np.int64]  # (m,) stacked rows reordered level by level
    sw: Array  # (m,) √weight of the reordered rows
    bounds: tuple[tuple[int, int], ...]  # per level: [a, b) in the reordered rows
    level_matrix: Array  # (m, L): (e*e) @ level_matrix = weighted squared error per level (stack order)
    level_ind: Array  # (m, L): indicator per level in the reordered rows
    band: Array  # (L,) tie band of E_k in the acceptance test (hard level: its tolerance)
    band_f: Array  # (L,) tie band in tolerances (hard level 1, others _BAND)
    cap_f: Array  # (L,) drift cap in tolerances (hard level 1, others _BAND × _CAP)
    w_pos: Array  # (L,) Σ weight of the level's goals with length rows
    w_ori: Array  # (L,) Σ weight of the level's goals with angle rows
    hard_level: NDArray[np.bool_]  # (L,) True for the level of hard goals
    free: NDArray[np.bool_]
    hard: NDArray[np.bool_]  # (G,)
    hard_stack: GoalStack | None = None
    """the hard goals alone (level 0 when there are any), in level-0 row order: their Jacobian
    for the restoration steps (cheaper than the whole stack's)."""
    memo: list = field(default_factory=list, repr=False, compare=False)
    """the last few (e, residuals) pairs, by identity of e (e arrays are never modified)."""
    reasons_memo: list = field(default_factory=list, repr=False, compare=False)
    """the last iterate's per-goal reasons (:func:`_reasons`)."""
    norms_memo: list = field(default_factory=list, repr=False, compare=False)
    """the last few (e, constraint_tol, level norms) (:func:`_level_norms`)."""
    proof_memo: list = field(default_factory=list, repr=False, compare=False)
    """[q, problem, {goal: proven}]: the unreachability proofs at the last iterate (:func:`_proven`)."""

    def residuals(self, e: Array) -> tuple[Array, Array]:
        """``stack.residuals(e)``, remembered for the last few error arrays."""
        for ee, r in self.memo:
            if ee is e:
                return r
        r = self.stack.residuals(e)
        self.memo.insert(0, (e, r))
        del self.memo[4:]
        return r

    @property
    def levels(self) -> int:
        return len(self.bounds)


def _context(problem: Problem, mode: str) -> _Context:
    # in the model's derived table, so the cache dies with it (ikcore.cache)
    cache: dict[tuple, _Context] = derived_table(problem.model, "prioritized_contexts")
    key = (
        mode,
        problem.tol_position,
        problem.tol_orientation,
        problem.locked,
        tuple(
            (g.kind, g.site, g.other_site, g.axes, g.loop_pose, g.weight, int(g.priority), g.hard)
            for g in problem.goals
        ),
    )
    hit = cache.get(key)
    if hit is not None:
        return hit
    model = problem.model
    stack = GoalStack.of(model, problem.goals)
    groups = build_levels(problem, mode)
    G = len(problem.goals)
    goal_level = np.zeros(G, dtype=np.int64)
    perm, sw, bounds, band, w_pos, w_ori = [], [], [], [], [], []
    level_matrix = np.zeros((stack.m, len(groups)))
    a = 0
    for k, idx in enumerate(groups):
        s = 0.0
        w_pos.append(sum(problem.goals[i].weight for i in idx if problem.goals[i].has_position))
        w_ori.append(sum(problem.goals[i].weight for i in idx if problem.goals[i].has_orientation))
        for i in idx:
            goal_level[i] = k
            g = problem.goals[i]
            rows = stack.slots[i].rows
            perm.append(np.arange(rows.start, rows.stop))
            sw.append(np.full(g.rows, math.sqrt(g.weight)))
            level_matrix[rows, k] = g.weight
            tol2 = (problem.tol_position**2 if g.has_position else 0.0) + (
                problem.tol_orientation**2 if g.has_orientation else 0.0
            )
            s += _BAND**2 * g.weight * tol2
        b = a + sum(problem.goals[i].rows for i in idx)
        bounds.append((a, b))
        band.append(s)
        a = b
    level_ind = np.zeros((stack.m, len(groups)))
    for k, (a, b) in enumerate(bounds):
        level_ind[a:b, k] = 1.0
    free = np.ones(model.nq, dtype=bool)
    if problem.locked:
        free[list(problem.locked)] = False
    ctx = _Context(
        model=model,
        stack=stack,
        groups=tuple(tuple(g) for g in groups),
        goal_level=goal_level,
        perm=np.concatenate(perm),
        sw=np.concatenate(sw),
        bounds=tuple(bounds),
        level_matrix=level_matrix,
        level_ind=level_ind,
        band=np.array(band),
        band_f=np.full(len(groups), _BAND),
        cap_f=np.full(len(groups), _BAND * _CAP),
        w_pos=np.array(w_pos),
        w_ori=np.array(w_ori),
        hard_level=np.array([all(problem.goals[i].hard for i in idx) for idx in groups]),
        free=free,
        hard=np.array([g.hard for g in problem.goals]),
        hard_stack=(
            GoalStack.of(model, [problem.goals[i] for i in groups[0]])
            if groups and all(problem.goals[i].hard for i in groups[0])
            else None
        ),
    )
    if len(cache) > 64:
        cache.clear()
    cache[key] = ctx
    return ctx


# ------------------------------------------------------------------------------------------------
# state, step, solve
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class PrioritizedState:
    """Everything one iteration needs; :func:`step` returns a new state (the old one is untouched).

    ``q`` (nq,) the current iterate; ``e`` (m,) its stacked goal errors (order of
    ``problem.goals``); ``J`` (m, nq) their Jacobian once computed (None until an iteration needs
    it); ``damping`` (L,) λ per level; ``done`` is the final :class:`Status` once the solve has
    ended (None while running); ``lower`` / ``upper`` (nq,) the bounds of this solve.
    """

    q: Array
    e: Array
    J: Array | None
    damping: Array
    lower: Array
    upper: Array
    reference: Array
    iteration: int = 0
    done: Status | None = None
    last_step: float = 0.0
    stall: int = 0
    """consecutive iterations without progress (rejected, or every level's error changed by less
    than 1e-12 relatively)."""
    posture_scale: float = 1.0
    started: float = 0.0
    tracing: bool = False
    trace_error: tuple[float, ...] = ()
    trace_q: tuple[Array, ...] = ()
    trace_step: tuple[float, ...] = ()
    trace_damping: tuple[float, ...] = ()
    _kin: Kinematics | None = field(default=None, repr=False)
    _J_prev: Array | None = field(default=None, repr=False)
    """the Jacobian of the previous iterate (chord step: reused after a small accepted step)."""
    _J_reused: bool = False
    _targets: tuple | None = field(default=None, repr=False)


def _check_q0(problem: Problem, q0: ArrayLike, name: str = "q0") -> Array:
    q = problem.model.check_q(q0, name)
    if q.ndim != 1:
        raise ShapeError(
            f"{name} must be a single configuration of shape ({problem.model.nq},), got {q.shape}"
        )
    return q.copy()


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
    ctx = _context(problem, params.mode)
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
    if np.any(lo > hi):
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
        st = replace(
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


def _total_error(ctx: _Context, e: Array) -> float:
    pos, ori = ctx.residuals(e)
    return float(pos.sum() + ori.sum())


def _goals_met(problem: Problem, ctx: _Context, e: Array, params: PrioritizedParams) -> tuple[bool, bool]:
    """(every goal within the problem's tolerance, and hard goals also within constraint_tol)."""
    pos, ori = ctx.residuals(e)
    met = bool(np.all(pos <= problem.tol_position) and np.all(ori <= problem.tol_orientation))
    if not met or not ctx.hard.any():
        return met, met
    h = ctx.hard
    tight = bool(
        np.all(pos[h] <= min(params.constraint_tol, problem.tol_position))
        and np.all(ori[h] <= min(params.constraint_tol, problem.tol_orientation))
    )
    return met, tight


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


def _level_norms(problem: Problem, ctx: _Context, e: Array, params: PrioritizedParams) -> tuple[Array, Array]:
    """Per level (L,): the largest goal residual in units of its tolerance, and the same with the
    hard goals measured against ``constraint_tol`` (> 1 means "not met"). Max over any batch axis.
    Remembered for the last few error arrays (by identity: e arrays are never modified)."""
    ct = params.constraint_tol
    memo = ctx.norms_memo
    for ee, c, out in memo:
        if ee is e and c == ct:
            return out
    pos, ori = ctx.residuals(e)
    if pos.ndim > 1:
        pos, ori = pos.max(axis=tuple(range(pos.ndim - 1))), ori.max(axis=tuple(range(ori.ndim - 1)))
    tp, to = problem.tol_position, problem.tol_orientation
    r = np.maximum(pos / tp, ori / to)
    r_met = np.where(ctx.hard, np.maximum(pos / min(ct, tp), ori / min(ct, to)), r)
    n = np.zeros(ctx.levels)
    n_met = np.zeros(ctx.levels)
    np.maximum.at(n, ctx.goal_level, r)
    np.maximum.at(n_met, ctx.goal_level, r_met)
    n.flags.writeable = n_met.flags.writeable = False  # (shared by every caller of the memo)
    out = (n, n_met)
    memo.insert(0, (e, ct, out))
    del memo[4:]
    return out


def step(
    problem: Problem, state: PrioritizedState, params: PrioritizedParams | None = None
) -> PrioritizedState:
    """One iteration from ``state`` (returned unchanged when the solve has already ended).

    Proposes the prioritized step, evaluates the goals there and accepts or rejects it (see the
    module docstring); sets ``done`` when the solve ends. The viewer's step mode calls this. It is
    one iteration of the common loop (:func:`ikcore.solvers.iterative.advance`) with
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
    """The prioritized iteration on the common loop (:class:`ikcore.solvers.iterative.Rule`).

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
            return Stop(replace(state, done=Status.CONVERGED))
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
                and bool(np.all(_level_norms(problem, ctx, e, params)[0] <= ctx.band_f))
            ):  # chord (Shamanskii) step while polishing: every level is within 10× its tolerance
                # and the iterate barely moved, so the previous Jacobian is kept once
                J = state._J_prev
                state = replace(state, J=J, _J_reused=True, _J_prev=None)
            else:
                kin = state._kin if state._kin is not None else forward_kinematics(problem.model, q)
                J = ctx.stack.jacobian(kin)
                state = replace(state, J=J, _J_reused=False)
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
                st = replace(state, last_step=0.0)
                return Stop(_end(problem, ctx, st, params, _settled_status(problem, ctx, st, params, met)))
        size = float(np.max(np.abs(dq))) if dq.size else 0.0
        if size > params.max_step:
            dq = dq * (params.max_step / size)
            size = params.max_step
        if met and tight and size <= params.null_space_tol:
            return Stop(replace(state, done=Status.CONVERGED, last_step=size))
        if size <= params.step_tol:
            st = replace(state, last_step=size)
            return Stop(_end(problem, ctx, st, params, _settled_status(problem, ctx, st, params, met)))
        return _Proposal(state, met, z, J, ew, Jw, E_old, n_old, n_met_old, restore, dq, size)

    def evaluate(self, W: PrioritizedState, step: _Proposal) -> tuple:
        """``(q_new, e_new, kin_new, finite, restoration steps, the trial's Jacobian or None)``."""
        problem, ctx, params, state = self.problem, self.ctx, self.params, step.state
        q_new = np.clip(state.q + step.dq, state.lower, state.upper)  # rounding only: dq respects the bounds
        tg = state._targets if state._targets is not None else ctx.stack.targets_of(problem.goals)
        e_new, kin_new = ctx.stack.errors(q_new, tg)
        ok = bool(np.all(np.isfinite(e_new)))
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
            progress = bool(np.any(E_old - E_new > 1e-12 * np.maximum(E_old, 1e-300)))
            done = None
            if z is None and _goals_met(problem, ctx, e_new, params)[1]:
                done = Status.CONVERGED  # (saves the viewer and solve() one more call to find out)
            if J_trial is not None:  # the trial point's Jacobian, a restoration away from q_new: kept
                # for the next iteration as a chord step (recomputed if that step fails)
                jac = {"J": J_trial, "_J_prev": None, "_J_reused": n_fix > 0}
            else:
                jac = {"J": None, "_J_prev": None if state._J_reused else J, "_J_reused": False}
            new = replace(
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
            new = replace(
                state, damping=lam, iteration=it, last_step=0.0, posture_scale=0.5 * state.posture_scale,
                stall=state.stall + 1, **jac,
            )  # fmt: skip
            taken = 0.0
            if lam[k] > params.max_damping:
                new = _end(problem, ctx, new, params, _settled_status(problem, ctx, new, params, met))
        if new.done is None and new.stall >= params.stall_patience:
            new = _end(problem, ctx, new, params, _settled_status(problem, ctx, new, params, met))
        if state.tracing:
            new = replace(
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
                fast = bool(np.all(np.isfinite(dq)) and float(np.max(np.abs(dq))) <= params.max_step)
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
        if not (np.all(np.isfinite(e1)) and float((e1 * e1) @ col) < float((e * e) @ col)):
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
        return replace(state, done=status)
    tg = state._targets if state._targets is not None else ctx.stack.targets_of(problem.goals)
    for _ in range(5):
        kin = state._kin if state._kin is not None else forward_kinematics(problem.model, state.q)
        q, e, kin, n, _ = _restore_hard(
            problem, ctx, params, state.q, state.e, kin, tg, state.lower, state.upper, steps=1
        )
        if not n:
            break
        state = replace(
            state, q=q, e=e, J=None, _kin=kin, _J_reused=False, _J_prev=None,
            iteration=state.iteration + 1, last_step=float(np.max(np.abs(q - state.q))),
        )  # fmt: skip
        if state.tracing:
            state = replace(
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
    return replace(state, done=status)


def _settled_status(
    problem: Problem, ctx: _Context, state: PrioritizedState, params: PrioritizedParams, met: bool
) -> Status:
    if met:
        return Status.CONVERGED
    return Status.UNREACHABLE if _unmet_proven(problem, ctx, state) else Status.STALLED


def _unmet_proven(problem: Problem, ctx: _Context, state: PrioritizedState) -> bool:
    """True when every unmet goal is provably out of reach from ``state.q`` — by the test every
    iterative solver uses (:func:`_proven`: the reach ball, or a confirmed minimum of the goal's
    own error; never a saddle or a folded start). Stops at the first unmet goal without a proof."""
    pos, ori = ctx.residuals(state.e)
    unmet = [i for i in range(len(problem.goals))
             if pos[i] > problem.tol_position or ori[i] > problem.tol_orientation]  # fmt: skip
    return bool(unmet) and all(_proven(problem, ctx, state.q, i) for i in unmet)


def _proven(problem: Problem, ctx: _Context, q: Array, i: int) -> bool:
    """:func:`ikcore.solvers.iterative.proven_unreachable` of goal ``i`` alone at ``q`` (the test
    is per goal, so asking for one goal gives that goal's entry of the whole problem's answer),
    remembered for the last ``q`` (by identity: iterates are never modified) — the settled status
    and the diagnosis of the same answer ask for the same proofs."""
    memo = ctx.proof_memo
    if not memo or memo[0] is not q or memo[1] is not problem:
        memo[:] = [q, problem, {}]
    known: dict[int, bool] = memo[2]
    if i not in known:
        known[i] = bool(proven_unreachable(problem.with_goals((problem.goals[i],)), q)[0])
    return known[i]


def _reasons(
    problem: Problem, ctx: _Context, state: PrioritizedState, params: PrioritizedParams
) -> list[str]:
    """:func:`_diagnose`, remembered for the last iterate (the settled status and :func:`finish`
    ask for the same one: one SVD per level instead of two)."""
    memo = ctx.reasons_memo
    key = (state.e, state.q, state.J, state.lower, state.upper)
    if memo and memo[0][1] is params and all(a is b for a, b in zip(memo[0][0], key, strict=True)):
        return list(memo[0][2])
    out = _diagnose(problem, ctx, state, params)
    memo[:] = [(key, params, tuple(out))]
    return out


def _diagnose(
    problem: Problem, ctx: _Context, state: PrioritizedState, params: PrioritizedParams
) -> list[str]:
    """A reason per goal ("" when met): why an unmet goal stopped where it is.

    Looks at the gradient ``g = J_gᵀ e_g`` of the goal's own squared error (free joints only):
    ``|g| ≤ 1e-4 ‖J_g‖ |e_g|`` → out of reach (a stationary point of its own error); the same once
    joints pushing into a bound are dropped → held by joint limits; once projected onto the null
    space of the higher levels → blocked by higher-priority goals; otherwise a compromise with the
    goals of its own level (or, alone in its level, still moving when the solve stopped).
    """
    stack = ctx.stack
    e, q = state.e, state.q
    J = None if state._J_reused else state.J
    if J is None:
        J = stack.jacobian(state._kin if state._kin is not None else forward_kinematics(problem.model, q))
    pos, ori = stack.residuals(e)
    names = [g.label for g in problem.goals]
    out = [""] * len(problem.goals)
    cols = np.flatnonzero(ctx.free)
    at_lo = (q <= state.lower + 1e-9)[cols]
    at_hi = (q >= state.upper - 1e-9)[cols]
    projs: list[Array] = []
    P = np.eye(cols.size)
    Jw = ctx.sw[:, None] * J[ctx.perm][:, cols]
    for a, b in ctx.bounds:
        projs.append(P.copy())
        _, s, Vt = np.linalg.svd(Jw[a:b] @ P, full_matrices=False)
        Vr = Vt[s > params.sv_tol]
        P = P - Vr.T @ Vr
    tiny = 1e-4
    for i, _g in enumerate(problem.goals):
        if pos[i] <= problem.tol_position and ori[i] <= problem.tol_orientation:
            continue
        k = int(ctx.goal_level[i])
        sl = stack.slots[i].rows
        eg, Jg = e[sl], J[sl][:, cols]
        grad = Jg.T @ eg
        scale = max(float(np.linalg.norm(Jg)) * float(np.linalg.norm(eg)), 1e-300)
        if np.linalg.norm(grad) <= tiny * scale:
            out[i] = (
                "out of reach: its error is stationary over every free joint"
                if _proven(problem, ctx, q, i)
                else "at a stationary point of its own error that is no proof (a saddle, a singular "
                "pose such as a folded arm, or a local minimum another start beats)"
            )
            continue
        blocked = (at_lo & (grad < 0)) | (at_hi & (grad > 0))
        g_lim = np.where(blocked, 0.0, grad)
        if np.linalg.norm(g_lim) <= tiny * scale:
            lim = [problem.model.dof_names[int(cols[j])] for j in np.flatnonzero(blocked)]
            out[i] = "held by joint limits / bounds: " + ", ".join(lim[:6]) + (" ..." if len(lim) > 6 else "")
            continue
        if k > 0 and np.linalg.norm(projs[k] @ g_lim) <= tiny * scale:
            higher = [names[j] for j in range(len(names)) if ctx.goal_level[j] < k]
            out[i] = "blocked by higher-priority goal(s): " + ", ".join(higher)
            continue
        same = [names[j] for j in range(len(names)) if ctx.goal_level[j] == k and j != i]
        if same:
            out[i] = "compromise (by weight) with same-level goal(s): " + ", ".join(same)
        else:
            out[i] = "still moving when the solve stopped"
    return out


class _Explanation:
    """The per-goal reasons of one answer (:func:`_reasons`), diagnosed on first read.

    A drag re-solves every frame and most frames' reasons are never looked at (the bench rows,
    a batch, an interim TIME_BUDGET answer the next frame replaces); the diagnosis (an SVD per
    level, a Jacobian, proofs) is made when the viewer's "why" tooltip or a test reads a reason. The status never depends on it (it is decided before, in :func:`step` /
    :func:`finish`). ``state`` is immutable, so the answer is the one an eager diagnosis gave.
    """

    __slots__ = ("_args", "_out")

    def __init__(self, problem: Problem, ctx: _Context, state: PrioritizedState, params: PrioritizedParams):
        self._args: tuple | None = (problem, ctx, state, params)
        self._out: tuple[str, ...] | None = None

    def reasons(self) -> tuple[str, ...]:
        if self._out is None:
            args = self._args
            assert args is not None
            self._out = tuple(_reasons(*args))
            self._args = None  # (the diagnosed state need not be kept alive)
        return self._out


class _ExplainedReport(GoalReport):
    """A :class:`GoalReport` whose ``reason`` is diagnosed when first read: built with
    ``reason=(explanation, goal index)`` (:class:`_Explanation`), it reads as the string. Equal
    to, hashed, pickled and copied as the plain report with that reason."""

    def _get_reason(self) -> str:
        v = self.__dict__["_reason"]
        if type(v) is tuple:
            why, i = v
            v = self.__dict__["_reason"] = why.reasons()[i]
        return v

    def _set_reason(self, value: Any) -> None:  # (the frozen dataclass's __init__ stores through it)
        self.__dict__["_reason"] = value

    reason = property(_get_reason, _set_reason)  # type: ignore[assignment]

    def __reduce__(self) -> tuple:
        return GoalReport, tuple(_fields_of(self).values())

    def __eq__(self, other: object) -> bool:
        return isinstance(other, GoalReport) and _fields_of(self) == _fields_of(other)

    __hash__ = GoalReport.__hash__


class _ExplainedResult(SolveResult):
    """A :class:`SolveResult` whose ``message`` — the unmet goals with their reasons — is made
    when first read (built with ``message=reports``, the tuple of reports it lists). Equal to,
    pickled and copied as, the plain result with that message."""

    def _get_message(self) -> str:
        v = self.__dict__["_message"]
        if type(v) is tuple:
            v = self.__dict__["_message"] = _unmet_message(v)
        return v

    def _set_message(self, value: Any) -> None:  # (the frozen dataclass's __init__ stores through it)
        self.__dict__["_message"] = value

    message = property(_get_message, _set_message)  # type: ignore[assignment]

    def __reduce__(self) -> tuple:
        return SolveResult, tuple(getattr(self, f.name) for f in fields(SolveResult))

    def __eq__(self, other: object) -> bool:  # (the plain result's test: its fields as a tuple)
        if not isinstance(other, SolveResult):
            return NotImplemented
        return _compared(self) == _compared(other)

    __hash__ = SolveResult.__hash__


def _compared(result: SolveResult) -> tuple:
    return tuple(getattr(result, f.name) for f in fields(SolveResult) if f.compare)


def _unmet_message(reports: tuple[GoalReport, ...]) -> str:
    """The result's line for unmet goals: each with its reason (diagnosed here if not yet)."""
    unmet = [r for r in reports if not r.met]
    return f"{len(unmet)} of {len(reports)} goals unmet: " + "; ".join(
        f"{r.name} ({r.reason or 'unmet'})" for r in unmet
    )


def finish(problem: Problem, state: PrioritizedState, params: PrioritizedParams | None = None) -> SolveResult:
    """The :class:`SolveResult` of a (finished or interrupted) state, with per-goal reports.

    The status and residuals are decided here; the unmet goals' reasons, and the message that
    lists them, are diagnosed when first read (:class:`_Explanation`)."""
    params = params or PrioritizedParams()
    ctx = _context(problem, params.mode)
    pos, ori = ctx.residuals(state.e)
    met_all, _ = _goals_met(problem, ctx, state.e, params)
    status = state.done
    if status is None:
        status = Status.CONVERGED if met_all else Status.MAX_ITERATIONS
    if status is Status.CONVERGED and not met_all:  # never claim convergence that did not happen
        status = Status.STALLED
    reports = goal_reports(problem, pos, ori, levels=ctx.goal_level)
    q = state.q.copy()
    model = problem.model
    if problem.use_limits:
        active = (q <= model.lower + 1e-9) | (q >= model.upper - 1e-9)
    else:
        active = np.zeros(model.nq, dtype=bool)
    why = None if met_all else _Explanation(problem, ctx, state, params)
    if why is not None:
        reports = tuple(
            r if r.met else _ExplainedReport(**{**_fields_of(r), "reason": (why, i)})
            for i, r in enumerate(reports)
        )
    trace = None
    if state.tracing and state.trace_q:
        trace = Trace(
            error=np.array(state.trace_error),
            q=np.array(state.trace_q),
            step=np.array(state.trace_step),
            damping=np.array(state.trace_damping),
        )
    kind = SolveResult if why is None else _ExplainedResult
    return kind(
        q=q,
        status=status,
        position_error=float(pos.max()) if pos.size else 0.0,
        orientation_error=float(ori.max()) if ori.size else 0.0,
        iterations=state.iteration,
        wall_time=time.perf_counter() - state.started,
        active_limits=active,
        goals=reports,
        trace=trace,
        solver="weighted" if params.mode == "weighted" else "prioritized",
        message=f"all {len(reports)} goals met in {state.iteration} iterations" if why is None else reports,
        closest_reach=_closest_reach(problem, state.e) if status is Status.UNREACHABLE else None,
    )


def _fields_of(report: GoalReport) -> dict[str, Any]:
    """A report's fields by name (a lazy reason is made)."""
    return {f.name: getattr(report, f.name) for f in fields(GoalReport)}


def _closest_reach(problem: Problem, e: Array) -> Array | None:
    """Where the site ended (m), for an unreachable single position / pose goal (else None)."""
    if len(problem.goals) != 1 or problem.goals[0].kind not in (GoalKind.POSITION, GoalKind.POSE):
        return None
    t = problem.goals[0].target
    return np.array((t if t.shape == (3,) else t[:3, 3]) - e[:3], dtype=float)


def solve(
    problem: Problem,
    q0: ArrayLike,
    params: PrioritizedParams | None = None,
    *,
    trace: bool = False,
    lower: ArrayLike | None = None,
    upper: ArrayLike | None = None,
    reference: ArrayLike | None = None,
) -> SolveResult:
    """Solve ``problem`` from ``q0`` (not modified): iterate :func:`step` until it ends (the common
    loop, :func:`ikcore.solvers.iterative.run_rule`, with :class:`PrioritizedRule`).

    ``lower`` / ``upper`` / ``reference`` / ``trace``: see :func:`start`. Returns a
    :class:`SolveResult` whose ``goals`` hold one :class:`GoalReport` per goal (met, residuals,
    level, reason).
    """
    params = params or PrioritizedParams()
    st = start(problem, q0, params, trace=trace, lower=lower, upper=upper, reference=reference)
    st = run_rule(PrioritizedRule(problem, params), st)  # the common loop (ikcore.solvers.iterative)
    return finish(problem, st, params)


# ------------------------------------------------------------------------------------------------
# introspection for the viewer / tests
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LevelInfo:
    """One priority level at a configuration: its goals, rows, the rank it uses and the DOF left."""

    level: int
    goals: tuple[str, ...]
    rows: int
    rank: int
    """directions this level uses (singular values of its projected Jacobian above sv_tol)."""
    remaining_dof: int
    """null-space dimension left for the levels below (free joints minus the ranks so far)."""


def level_info(problem: Problem, q: ArrayLike, params: PrioritizedParams | None = None) -> list[LevelInfo]:
    """Rank and remaining degrees of freedom of every level at ``q`` (a closed four-bar: 1 left)."""
    params = params or PrioritizedParams()
    ctx = _context(problem, params.mode)
    _, J = ctx.stack.evaluate(_check_q0(problem, q, "q"), ctx.stack.targets_of(problem.goals))
    cols = np.flatnonzero(ctx.free)
    Jw = ctx.sw[:, None] * J[ctx.perm][:, cols]
    P = np.eye(cols.size)
    left = cols.size
    out = []
    for k, (a, b) in enumerate(ctx.bounds):
        _, s, Vt = np.linalg.svd(Jw[a:b] @ P, full_matrices=False)
        Vr = Vt[s > params.sv_tol]
        P = P - Vr.T @ Vr
        left -= Vr.shape[0]
        names = tuple(problem.goals[i].label for i in ctx.groups[k])
        out.append(LevelInfo(k, names, b - a, int(Vr.shape[0]), left))
    return out


# ------------------------------------------------------------------------------------------------
# registry adapters (ikcore.solvers registers these: keys "prioritized" and "weighted")
# ------------------------------------------------------------------------------------------------
def _wrap(key: str, st: PrioritizedState, problem: Problem, mode: str) -> SolverState:
    ctx = _context(problem, mode)
    q = st.q.copy()
    q.flags.writeable = False
    return SolverState(
        q=q,
        iteration=st.iteration,
        damping=float(st.damping.max()) if st.damping.size else math.nan,
        error=_total_error(ctx, st.e),
        step_norm=st.last_step,
        solver=key,
        status=st.done,
        memory={"prioritized": st},
        e=st.e,
        J=st.J,
    )


def _unwrap(problem: Problem, state: SolverState, params: PrioritizedParams) -> PrioritizedState:
    inner = state.memory.get("prioritized") if state.memory else None
    if isinstance(inner, PrioritizedState):
        return inner
    return start(problem, state.q, params)


def solver_infos() -> tuple[SolverInfo, SolverInfo]:
    """Registry entries for ``"prioritized"`` and ``"weighted"`` (registered by ikcore.solvers)."""

    def make(key: str, name: str, description: str, ptype: type[PrioritizedParams]) -> SolverInfo:
        def _solve(problem: Problem, q0: Array, p: PrioritizedParams, trace: bool, rng: Any) -> SolveResult:
            return solve(problem, q0, p, trace=trace)

        def _start(problem: Problem, q0: Array, p: PrioritizedParams) -> SolverState:
            return _wrap(key, start(problem, q0, p), problem, p.mode)

        def _step(problem: Problem, state: SolverState, p: PrioritizedParams) -> SolverState:
            return _wrap(key, step(problem, _unwrap(problem, state, p), p), problem, p.mode)

        def _finish(problem: Problem, state: SolverState, p: PrioritizedParams) -> SolveResult:
            return finish(problem, _unwrap(problem, state, p), p)

        return SolverInfo(
            key=key,
            name=name,
            description=description,
            params_type=ptype,
            solve=_solve,
            start=_start,
            step=_step,
            finish=_finish,
            supports_multi_goal=True,
            supports_hard_goals=True,
            family="prioritized",
        )

    return (
        make(
            "prioritized",
            "Strict priorities (null space)",
            "levels solved in the null space of the higher ones (damped, per level); hard goals first; "
            "limits by a clamping loop; rest pose in the last null space",
            PrioritizedParams,
        ),
        make(
            "weighted",
            "Weighted blend",
            "hard goals first, every other goal blended by weight in one damped least-squares level",
            WeightedParams,
        ),
    )
