"""A solver a student might write: the Jacobian-transpose method, in ~50 lines.

Load it into the playground with ``ikplay --solver assets/examples/student_transpose.py`` (or
File > "Load solver…"); it appears in the solver list as "Student Jacobian transpose (user)".
Edit and save this file while the playground runs: it is reloaded on the next frame.

Only ikcore's public API is used: ``forward_kinematics``, ``stack_goals`` (each goal's error
``e = desired - current`` and Jacobian ``J``), ``goal_residuals`` and the solver interface
(``SolverParams`` + ``param`` for the sliders, ``SolverInfo`` for the registry entry).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ikcore import forward_kinematics
from ikcore.problem import SolveResult, Status, Trace, goal_residuals, stack_goals
from ikcore.solvers import SolverInfo, SolverParams, param


@dataclass(frozen=True)
class StudentParams(SolverParams):
    """The two knobs of the method (shown as sliders in the solver panel)."""

    gain: float = param(1.0, min=0.05, max=2.0, help="scale on the optimal step α (1 = Buss's α)")
    max_step: float = param(0.2, min=0.01, max=1.0, help="largest joint change per iteration (rad)")


def _errors(problem, q):
    """Stacked error e, stacked Jacobian J and the per-goal residuals (position m, angle rad)."""
    es, Js = stack_goals(problem, forward_kinematics(problem.model, q))
    res = [tuple(float(v) for v in goal_residuals(g, e)) for g, e in zip(problem.goals, es, strict=True)]
    return np.concatenate(es), np.concatenate(Js), res


def solve(problem, q0, params, trace, rng):
    """dq = gain · α Jᵀe with α = ⟨e, JJᵀe⟩ / |JJᵀe|², clamped to ``max_step`` and to the joint
    limits, until every goal is met (or the iteration budget is spent)."""
    t0 = time.perf_counter()
    q = np.clip(np.array(q0, dtype=float), problem.lower, problem.upper)
    errs, qs = [], []
    status = Status.MAX_ITERATIONS
    it = 0
    for it in range(problem.max_iterations + 1):
        e, J, res = _errors(problem, q)
        errs.append(sum(p + o for p, o in res))
        qs.append(q.copy())
        if all(p <= problem.tol_position and o <= problem.tol_orientation for p, o in res):
            status = Status.CONVERGED
            break
        if it == problem.max_iterations:
            break
        g = J.T @ e  # the direction that reduces |e|² fastest
        Jg = J @ g
        alpha = (e @ Jg) / max(Jg @ Jg, 1e-12)  # Buss's step: the best α along g (linearised)
        dq = params.gain * alpha * g
        n = np.linalg.norm(dq)
        if n > params.max_step:
            dq *= params.max_step / n
        q = np.clip(q + dq, problem.lower, problem.upper)
    k = len(errs)
    return SolveResult(
        q=q,
        status=status,
        position_error=max(p for p, _ in res),
        orientation_error=max(o for _, o in res),
        iterations=it,
        wall_time=time.perf_counter() - t0,
        active_limits=(q <= problem.lower + 1e-9) | (q >= problem.upper - 1e-9),
        trace=Trace(np.array(errs), np.array(qs), np.zeros(k), np.full(k, np.nan)) if trace else None,
        solver="student_jt",
    )


SOLVER = SolverInfo(
    key="student_jt",
    name="Student Jacobian transpose",
    description="dq = α Jᵀe with Buss's α, clamped; written by a student with ikcore's public API",
    params_type=StudentParams,
    solve=solve,
    supports_multi_goal=True,
)
