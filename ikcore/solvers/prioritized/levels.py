"""The multi-goal solver's levels, built from the common goal evaluator (:class:`ikcore.goals.GoalStack`).

Levels
------
Goals are grouped into *levels*. Hard goals (foot plants, loop closures) always form level 0 on
their own. In ``mode="priority"`` the soft goals follow, one level per distinct ``priority`` value
(smaller value = higher priority); in ``mode="weighted"`` all soft goals share one level and are
blended by their weights only. Within a level, a goal of weight w contributes the rows
``√w e`` and ``√w J`` (so the level minimises ``Σ w_g |e_g − J_g dq|²``).

What a solve of one problem *structure* needs — the levels' rows in the stack's order, their
weights, the acceptance test's bands — is the :class:`_Context` (:func:`_context`, kept in the
model's derived table: a drag's frames differ only by their targets). Here too: the per-level
residuals in units of their tolerances (:func:`_level_norms`, what the acceptance test and the
settle tests read), whether the goals are met (:func:`_goals_met`) and, for the viewer, the rank
and the degrees of freedom left at each level (:func:`level_info`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...cache import derived_table
from ...errors import InputError, ShapeError
from ...goals import GoalStack
from ...model import Model
from ...problem import Problem
from ..nullspace import level_projectors
from .params import _MODES, PrioritizedParams

__all__ = ["LevelInfo", "build_levels", "level_info"]

Array = NDArray[np.float64]

#: A level's residuals may wander within _BAND tolerances while lower levels are pursued (the next
#: iteration's Newton correction removes that second-order drift; hard goals are polished to
#: constraint_tol, and restored before an unconverged solve returns) ...
_BAND = 10.0
#: ... and a level that its linear model says can be met may drift up to _CAP × _BAND tolerances.
_CAP = 10.0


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
    any_hard: bool
    level_of_goal: NDArray[np.bool_]  # (L, G): goal g is in level k
    hard_stack: GoalStack | None = None
    """the hard goals alone (level 0 when there are any), in level-0 row order: their Jacobian
    for the restoration steps (cheaper than the whole stack's)."""
    memo: list = field(default_factory=list, repr=False, compare=False)
    """the last few (e, residuals) pairs, by identity of e (e arrays are never modified)."""
    reasons_memo: list = field(default_factory=list, repr=False, compare=False)
    """the last iterate's per-goal reasons (:func:`~ikcore.solvers.prioritized.diagnosis._reasons`)."""
    norms_memo: list = field(default_factory=list, repr=False, compare=False)
    """the last few (e, constraint_tol, (level norms, met, tight)) (:func:`_at`)."""
    proof_memo: list = field(default_factory=list, repr=False, compare=False)
    """[q, problem, {goal: proven}]: the unreachability proofs at the last iterate (:func:`~ikcore.solvers.prioritized.diagnosis._proven`)."""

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
        hard=np.array([g.hard for g in problem.goals], dtype=bool),
        any_hard=any(g.hard for g in problem.goals),
        level_of_goal=goal_level[None, :] == np.arange(len(groups))[:, None],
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


def _check_q0(problem: Problem, q0: ArrayLike, name: str = "q0") -> Array:
    q = problem.model.check_q(q0, name)
    if q.ndim != 1:
        raise ShapeError(
            f"{name} must be a single configuration of shape ({problem.model.nq},), got {q.shape}"
        )
    return q.copy()


def _total_error(ctx: _Context, e: Array) -> float:
    pos, ori = ctx.residuals(e)
    return float(pos.sum() + ori.sum())


def _goals_met(problem: Problem, ctx: _Context, e: Array, params: PrioritizedParams) -> tuple[bool, bool]:
    """(every goal within the problem's tolerance, and hard goals also within constraint_tol) —
    read from :func:`_at` (computed once per error array)."""
    at = _at(problem, ctx, e, params)
    return at[2], at[3]


def _level_norms(problem: Problem, ctx: _Context, e: Array, params: PrioritizedParams) -> tuple[Array, Array]:
    """Per level (L,): the largest goal residual in units of its tolerance, and the same with the
    hard goals measured against ``constraint_tol`` (> 1 means "not met"). Max over any batch axis.
    Read from :func:`_at` (computed once per error array)."""
    at = _at(problem, ctx, e, params)
    return at[0], at[1]


def _at(problem: Problem, ctx: _Context, e: Array, params: PrioritizedParams) -> tuple:
    """``(n, n_met, met, tight)`` at the errors ``e``: the level norms of :func:`_level_norms` and
    the two flags of :func:`_goals_met` — remembered for the last few error arrays (by identity: e
    arrays are never modified), so the several readers of one iterate (the stop test, the step,
    the acceptance test, the settle tests) compute them once. The tolerances are the context's
    (its key holds them); ``constraint_tol`` is part of the memo's key."""
    ct = params.constraint_tol
    memo = ctx.norms_memo
    for ee, c, out in memo:
        if ee is e and c == ct:
            return out
    pos, ori = ctx.residuals(e)
    tp, to = problem.tol_position, problem.tol_orientation
    met = bool((pos <= tp).all() and (ori <= to).all())
    tight = met
    if met and ctx.any_hard:
        h = ctx.hard
        tight = bool((pos[h] <= min(ct, tp)).all() and (ori[h] <= min(ct, to)).all())
    if pos.ndim > 1:
        pos, ori = pos.max(axis=tuple(range(pos.ndim - 1))), ori.max(axis=tuple(range(ori.ndim - 1)))
    r = np.maximum(pos / tp, ori / to)
    # per level, the largest of its goals' (the residuals are ≥ 0: the other goals count as 0)
    n = np.where(ctx.level_of_goal, r, 0.0).max(axis=1, initial=0.0)
    if ctx.any_hard:
        r_met = np.where(ctx.hard, np.maximum(pos / min(ct, tp), ori / min(ct, to)), r)
        n_met = np.where(ctx.level_of_goal, r_met, 0.0).max(axis=1, initial=0.0)
    else:
        n_met = n
    n.flags.writeable = n_met.flags.writeable = False  # (shared by every caller of the memo)
    out = (n, n_met, met, tight)
    memo.insert(0, (e, ct, out))
    del memo[4:]
    return out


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
    _, ranks = level_projectors([Jw[a:b] for a, b in ctx.bounds], params.sv_tol)
    left = cols.size
    out = []
    for k, (a, b) in enumerate(ctx.bounds):
        left -= ranks[k]
        names = tuple(problem.goals[i].label for i in ctx.groups[k])
        out.append(LevelInfo(k, names, b - a, ranks[k], left))
    return out
