"""Several goals at once: strict task priorities, weighted blending, limits and a posture prior.

The multi-goal solver of ikcore. It takes the same :class:`~ikcore.problem.Problem` as every other
solver and returns the same :class:`~ikcore.problem.SolveResult`, with a per-goal report that says
which goals were met, the residual of each, the priority level it was pursued at and — for the
viewer's "why did it not reach" panel — a reason when it was not met (diagnosed when first read).
It runs on the common iteration loop (:func:`ikcore.solvers.loop.advance`):
:class:`~ikcore.solvers.prioritized.rule.PrioritizedRule` is its stop / propose / evaluate /
accept rule, as :class:`~ikcore.solvers.loop.ERule` is the Jacobian methods'.

This module is the solver's interface: :func:`solve` (from a start to a result), :func:`finish`
(the :class:`~ikcore.problem.SolveResult` of a state: statuses decided, reasons diagnosed when
first read) and the registry entries ``"prioritized"`` and ``"weighted"`` (:func:`solver_infos`,
registered by :mod:`ikcore.solvers`). The solver itself, by concept:

* :mod:`.params` — :class:`~.params.PrioritizedParams`, :class:`~.params.WeightedParams` and the
  iteration state :class:`~.params.PrioritizedState`;
* :mod:`.levels` — the levels built from the common goal evaluator
  (:class:`ikcore.goals.GoalStack`): hard goals first, then by priority or one weighted level;
  per-level norms; :func:`~.levels.level_info` for the viewer;
* :mod:`.rule` — :class:`~.rule.PrioritizedRule` on the common loop, :func:`~.rule.start` and
  :func:`~.rule.step`: the iteration, limits, damping, acceptance, restoring the hard goals,
  when a solve stops (the maths, in its docstring);
* :mod:`.diagnosis` — per-goal unreachability proofs and reasons, diagnosed when first read;
* the null-space maths, in matrix terms, is :mod:`ikcore.solvers.nullspace`.

Shapes: ``q`` (nq,); errors (m,) stacked in the order of ``problem.goals``; Jacobians (m, nq).
Units: metres for position rows, radians for orientation rows.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...goals import GoalStack
from ...problem import Problem, SolveResult, Status, Trace, goal_reports
from ..base import SolverInfo, SolverState
from ..loop import run_rule
from ..nullspace import prioritized_direction
from .diagnosis import _closest_reach, _ExplainedReport, _ExplainedResult, _Explanation, _fields_of
from .levels import LevelInfo, _Context, _context, _goals_met, _total_error, build_levels, level_info
from .params import PrioritizedParams, PrioritizedState, WeightedParams
from .rule import PrioritizedRule, _check_problem, _start, start, step

#: The package's public names: those of the module it was split from (its interface, the
#: parameters and state, the levels for the viewer, the step for step mode, the maths).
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


def finish(problem: Problem, state: PrioritizedState, params: PrioritizedParams | None = None) -> SolveResult:
    """The :class:`SolveResult` of a (finished or interrupted) state, with per-goal reports.

    The status and residuals are decided here; the unmet goals' reasons, and the message that
    lists them, are diagnosed when first read (:class:`_Explanation`)."""
    params = params or PrioritizedParams()
    return _finish(problem, state, params, _context(problem, params.mode))


def _finish(
    problem: Problem, state: PrioritizedState, params: PrioritizedParams, ctx: _Context
) -> SolveResult:
    """:func:`finish` with the problem's context given (:func:`solve` has it from its rule)."""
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
    loop, :func:`ikcore.solvers.loop.run_rule`, with :class:`PrioritizedRule`).

    ``lower`` / ``upper`` / ``reference`` / ``trace``: see :func:`start`. Returns a
    :class:`SolveResult` whose ``goals`` hold one :class:`GoalReport` per goal (met, residuals,
    level, reason).
    """
    params = params or PrioritizedParams()
    _check_problem(problem)
    rule = PrioritizedRule(problem, params)
    st = _start(problem, q0, params, rule.ctx, trace, lower, upper, reference)
    st = run_rule(rule, st)  # the common loop (ikcore.solvers.loop)
    return _finish(problem, st, params, rule.ctx)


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
