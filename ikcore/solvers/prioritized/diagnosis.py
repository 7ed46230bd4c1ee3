"""Why an unmet goal stopped where it is: the multi-goal solver's per-goal proofs and reasons.

* the unreachability proofs, per goal (:func:`_proven`: the test every iterative solver uses,
  :func:`ikcore.solvers.verdicts.proven_unreachable`, asked for one goal at a time and
  remembered for the last iterate; :func:`_unmet_proven`: every unmet goal proven, which makes
  a settled solve UNREACHABLE rather than STALLED);
* the reasons (:func:`_diagnose`): out of reach, held by joint limits, blocked by higher-priority
  goals, a compromise with the goals of its own level — from the gradient of the goal's own
  error over the free joints, projected as the levels above leave it;
* the lazy explanation of an answer (:class:`_Explanation`, :class:`_ExplainedReport`,
  :class:`_ExplainedResult`): a drag's results carry reasons and a message that are diagnosed
  only when first read; equal, pickled and copied as the plain report / result.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...kinematics import forward_kinematics
from ...problem import GoalKind, GoalReport, Problem, SolveResult
from ..nullspace import level_projectors
from ..verdicts import proven_unreachable
from .levels import _Context
from .params import PrioritizedParams, PrioritizedState

Array = NDArray[np.float64]


def _unmet_proven(problem: Problem, ctx: _Context, state: PrioritizedState) -> bool:
    """True when every unmet goal is provably out of reach from ``state.q`` — by the test every
    iterative solver uses (:func:`_proven`: the reach ball, or a confirmed minimum of the goal's
    own error; never a saddle or a folded start). Stops at the first unmet goal without a proof."""
    pos, ori = ctx.residuals(state.e)
    unmet = [i for i in range(len(problem.goals))
             if pos[i] > problem.tol_position or ori[i] > problem.tol_orientation]  # fmt: skip
    return bool(unmet) and all(_proven(problem, ctx, state.q, i) for i in unmet)


def _proven(problem: Problem, ctx: _Context, q: Array, i: int) -> bool:
    """:func:`ikcore.solvers.verdicts.proven_unreachable` of goal ``i`` alone at ``q`` (the test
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
    """:func:`_diagnose`, remembered for the last state diagnosed (step mode finishes the same
    state again whenever it is shown)."""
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
    Jw = ctx.sw[:, None] * J[ctx.perm][:, cols]
    projs, _ = level_projectors([Jw[a:b] for a, b in ctx.bounds], params.sv_tol)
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
    level, a Jacobian, proofs) is made when a reason or the result's message is read (the
    viewer's goal tooltip, its solver panel after a drag, a test). The status never depends on
    it (it is decided before, in the rule's tests and :func:`finish`). ``state`` is immutable,
    so the answer is the one an eager diagnosis gave.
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


def _fields_of(report: GoalReport) -> dict[str, Any]:
    """A report's fields by name (a lazy reason is made)."""
    return {f.name: getattr(report, f.name) for f in fields(GoalReport)}


def _closest_reach(problem: Problem, e: Array) -> Array | None:
    """Where the site ended (m), for an unreachable single position / pose goal (else None)."""
    if len(problem.goals) != 1 or problem.goals[0].kind not in (GoalKind.POSITION, GoalKind.POSE):
        return None
    t = problem.goals[0].target
    return np.array((t if t.shape == (3,) else t[:3, 3]) - e[:3], dtype=float)
