"""Step mode of the iterative methods (the viewer's "step"): one iteration at a time.

Between steps a :class:`~ikcore.solvers.base.SolverState` carries the one-problem
:class:`~ikcore.solvers.loop.IterState` and the loop's status code in a
:class:`~ikcore.solvers.loop.Paused`. :func:`start_state` evaluates the start, :func:`step_state`
makes one iteration of the E rule (:func:`~ikcore.solvers.loop.iterate`) and applies the stop
test (:func:`~ikcore.solvers.verdicts.check`), :func:`finish_state` gives the result of a
(possibly unfinished) state with the verdict the solve would get if it stopped there.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..problem import Problem, SolveResult, Status
from .base import SolverParams, SolverState
from .drivers import make_result
from .loop import Context, IterState, Method, Paused, _evaluate, _init, iterate
from .verdicts import _CODE_MESSAGES, _RUN, _STATUS, _TIME, _verdict, check

__all__ = ["finish_state", "start_state", "step_state"]

Array = NDArray[np.float64]


def start_state(problem: Problem, method: Method, q0: Array, params: SolverParams) -> SolverState:
    """The state before the first iteration (q0 clipped into the limits; its error evaluated)."""
    q0 = problem.model.check_q(q0, "q0")
    ctx = Context.make(problem, params)
    W = _init(ctx, method, q0[None].copy(), None)
    code, W = check(ctx, W, problem.max_iterations, False)
    return _to_state(method, W, code)


def _to_state(method: Method, W: IterState, code: NDArray[np.int64]) -> SolverState:
    q = W.q[0].copy()
    q.flags.writeable = False
    c = int(code[0])
    return SolverState(
        q=q,
        iteration=int(W.it[0]),
        damping=float(W.lam[0]),
        error=float(W.res[0].sum()),
        step_norm=float(W.step[0]),
        solver=method.key,
        status=None if c == _RUN else _STATUS[c],
        e=W.e[0].copy(),
        J=W.J[0].copy(),
        paused=Paused(W, c),
    )


def _from_state(state: SolverState, paused: Paused) -> IterState:
    """The one-problem state to continue from: ``paused.work`` with the configuration, error,
    Jacobian, counters and damping the public fields of ``state`` hold."""
    return paused.work.but(
        q=np.array(state.q, dtype=float)[None],
        e=np.array(state.e)[None],
        J=np.array(state.J)[None],
        it=np.array([state.iteration], dtype=np.int64),
        step=np.array([state.step_norm]),
        lam=np.array([state.damping]),
    )


def step_state(problem: Problem, method: Method, state: SolverState, params: SolverParams) -> SolverState:
    """One iteration from ``state`` (a finished state is returned unchanged).

    The error and Jacobian are re-evaluated for ``problem`` at ``state.q`` first, so stepping
    stays right when the target moved between steps (the viewer's step mode during a drag); for
    an unchanged problem that gives the very numbers the state cached.
    """
    if state.done:
        return state
    if state.e is None or state.J is None or state.paused is None:
        return start_state(problem, method, state.q, params)
    ctx = Context.make(problem, params)
    W = _from_state(state, state.paused)
    if W.e.shape[1] != ctx.ev.m:
        return start_state(problem, method, state.q, params)  # the goals changed shape
    e, J, E, res = _evaluate(ctx, W.q, None)
    W = iterate(ctx, method, W.but(e=e, J=J, E=E, res=res))
    code, W = check(ctx, W, problem.max_iterations, False)
    return _to_state(method, W, code)


def finish_state(problem: Problem, method: Method, state: SolverState, params: SolverParams) -> SolveResult:
    """A :class:`SolveResult` for the configuration a (possibly unfinished) state holds."""
    ctx = Context.make(problem, params)
    e = state.e if state.e is not None else ctx.ev.error(np.asarray(state.q)[None])[0]
    res = ctx.ev.residuals(e[None])[0]
    status = state.status
    message = ""
    paused = state.paused
    code = None if paused is None or paused.code == _RUN else paused.code
    if status is None and ctx.ev.converged(res[None])[0]:
        status = Status.CONVERGED
    elif status is None:  # paused before a verdict: what the solve would say if it stopped here
        if state.J is not None and paused is not None:
            W = _from_state(state, paused)
        else:
            W = _init(ctx, method, np.asarray(state.q)[None], None)
        c, _ = _verdict(ctx, W, np.ones(1, dtype=bool), state.iteration, True)
        code = int(c[0])
        status = Status.MAX_ITERATIONS if code == _TIME else _STATUS[code]
    if code is not None:
        message = _CODE_MESSAGES.get(int(code), "")
    return make_result(ctx, state.q, e, res, status, state.iteration, 0.0, method.key, message=message)
