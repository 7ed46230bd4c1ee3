"""The viewer's bridge to ``ikcore.solvers``: names, parameters as plain dicts, one solve.

The state keeps solver parameters as a plain ``dict`` (easy to edit, undo, save); this module
turns them into the solver's frozen params dataclass, validated by ikcore.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from app.state import AppState
from ikcore import solvers
from ikcore.problem import Problem, SolveResult

#: Iteration cap per frame while dragging (a drag re-solves every frame, warm-started).
INTERACTIVE_MAX_ITERATIONS = 100


def solver_names() -> list[str]:
    """Registry keys in the order the UI lists them."""
    return list(solvers.SOLVERS)


def offered_solver_names(state: AppState) -> list[str]:
    """The registry keys the solver menu offers for the state's goals: all but the methods that
    refuse its hard goals (a foot plant among several goals: only the prioritized solver holds it).
    The selected solver stays listed, so the menu always shows what is in use."""
    return [
        n
        for n in solver_names()
        if n == state.solver or solvers.SOLVERS[n].refused_hard_goal(state.goals) is None
    ]


def solver_info(name: str) -> Any:
    """The registry entry of a solver (raises UnknownNameError listing valid names)."""
    return solvers.get_solver(name)


def default_params(info: Any) -> dict[str, Any]:
    """The solver's default parameters as a plain dict."""
    return dataclasses.asdict(info.params_type())


def make_params(name: str, values: dict[str, Any]) -> Any:
    """The solver's params dataclass from a dict (unknown keys are ignored, values validated)."""
    info = solver_info(name)
    known = {f.name for f in dataclasses.fields(info.params_type)}
    return info.params_type(**{k: v for k, v in values.items() if k in known})


def make_problem(state: AppState, max_iterations: int = INTERACTIVE_MAX_ITERATIONS) -> Problem:
    """The ikcore problem the state describes."""
    settings = dict(state.scene.settings) if state.scene is not None else {}
    kw = {k: settings[k] for k in ("tol_position", "tol_orientation") if k in settings}
    names = state.model.dof_names
    kw["locked"] = tuple(names.index(n) for n in state.locked if n in names)
    return Problem(
        state.model,
        state.goals,
        use_limits=state.use_limits,
        max_iterations=max_iterations,
        rest_weight=state.rest_weight,
        **kw,
    )


def solve(state: AppState, *, trace: bool = True) -> SolveResult:
    """Solve the state's goals from its pose with its solver (raises ikcore errors)."""
    params = make_params(state.solver, state.solver_params)
    return solvers.solve(make_problem(state), state.q, params, trace=trace)


def solve_with(state: AppState, name: str, q0: Any, *, trace: bool = True) -> SolveResult:
    """Solve the state's goals from ``q0`` with solver ``name`` at its default parameters."""
    info = solver_info(name)
    return solvers.solve(make_problem(state), q0, info.params_type(), trace=trace)


def start(state: AppState) -> Any:
    """Step mode: the solver's state before its first iteration, at the current pose."""
    return solvers.start(make_problem(state), state.q, make_params(state.solver, state.solver_params))


def step(state: AppState, solver_state: Any) -> Any:
    """Step mode: one more iteration from ``solver_state``."""
    return solvers.step(make_problem(state), solver_state, make_params(state.solver, state.solver_params))


def finish(state: AppState, solver_state: Any) -> SolveResult:
    """Step mode: the result (status, errors) at ``solver_state``."""
    return solvers.finish(make_problem(state), solver_state, make_params(state.solver, state.solver_params))
