"""The viewer's bridge to ``ikcore.solvers``: names, parameters as plain dicts, one solve.

The state keeps solver parameters as a plain ``dict`` (easy to edit, undo, save); this module
turns them into the solver's frozen params dataclass, validated by ikcore.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.base.state import AppState, Stepper
from ikcore import IkError, solvers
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
    """The solver's params dataclass from a dict (unknown keys are ignored, values validated).

    Built afresh for every solve (~13 µs: ikcore remembers validated values, and equal
    parameters share a solve's context), so a user solver loaded again gets its new class."""
    info = solver_info(name)
    known = {f.name for f in dataclasses.fields(info.params_type)}
    return info.params_type(**{k: v for k, v in values.items() if k in known})


def time_budget(state: AppState) -> float:
    """Seconds one interactive solve of ``state`` may take: :attr:`AppState.drag_time_budget`
    while a target is dragged, else :attr:`AppState.time_budget` — or the scene's
    ``settings.time_budget`` when that is smaller."""
    settings = dict(state.scene.settings) if state.scene is not None else {}
    budget = float(state.drag_time_budget if state.drag is not None else state.time_budget)
    scene_budget = settings.get("time_budget")
    if scene_budget is not None and 0 < float(scene_budget) < budget:
        budget = float(scene_budget)
    return budget


def make_problem(state: AppState, max_iterations: int = INTERACTIVE_MAX_ITERATIONS) -> Problem:
    """The ikcore problem the state describes — every goal of the scene, its tolerances, limits,
    locked joints, rest prior and the interactive :func:`time_budget`."""
    settings = dict(state.scene.settings) if state.scene is not None else {}
    kw = {k: settings[k] for k in ("tol_position", "tol_orientation") if k in settings}
    kw["time_budget"] = time_budget(state)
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
    """Solve the state's goals from its pose with its solver (raises ikcore errors).

    ``trace`` (the convergence plot's record of every iteration) stays on while a target is
    dragged: the plot follows the drag, and recording costs ~0.1 ms a solve (Panda tracking
    0.08 → 0.17 ms, the humanoid's 2.9 → 3.0 ms) against a 20–30 ms frame."""
    params = make_params(state.solver, state.solver_params)
    return solvers.solve(make_problem(state), state.q, params, trace=trace)


def solve_with(
    state: AppState, name: str, q0: Any, *, trace: bool = True, budget: float | None = None
) -> SolveResult:
    """Solve the state's goals from ``q0`` with solver ``name`` at its default parameters
    (``budget``: seconds, default :func:`time_budget`)."""
    info = solver_info(name)
    problem = make_problem(state)
    if budget is not None:
        problem = dataclasses.replace(problem, time_budget=min(float(budget), time_budget(state)))
    return solvers.solve(problem, q0, info.params_type(), trace=trace)


def start(state: AppState) -> Any:
    """Step mode: the solver's state before its first iteration, at the current pose."""
    return solvers.start(make_problem(state), state.q, make_params(state.solver, state.solver_params))


def step(state: AppState, solver_state: Any) -> Any:
    """Step mode: one more iteration from ``solver_state``."""
    return solvers.step(make_problem(state), solver_state, make_params(state.solver, state.solver_params))


def finish(state: AppState, solver_state: Any) -> SolveResult:
    """Step mode: the result (status, errors) at ``solver_state``."""
    return solvers.finish(make_problem(state), solver_state, make_params(state.solver, state.solver_params))


@dataclass(frozen=True)
class PoseCheck:
    """The goals evaluated at the current pose, without solving (a pose set by hand)."""

    source: str
    """how the pose was set ("solution 2 clicked", "undo", "joint slider"...)."""
    goals: tuple[tuple[str, bool, float, float], ...]
    """per goal: (name, met, position residual m, orientation residual rad)."""

    @property
    def all_met(self) -> bool:
        """Every goal within the problem's tolerances at this pose."""
        return all(m for _, m, _, _ in self.goals)


def check_pose(state: AppState, source: str) -> PoseCheck:
    """Evaluate every goal of ``state`` at ``state.q`` against the problem's tolerances — what
    the solver panel shows after a pose was set without a solve (a ghost click, undo, a joint
    slider). Raises ikcore errors like a solve."""
    from ikcore import forward_kinematics
    from ikcore.problem import goal_residuals, stack_goals

    problem = make_problem(state)
    errs, _ = stack_goals(problem, forward_kinematics(state.model, state.q))
    rows = []
    for k, (g, e) in enumerate(zip(problem.goals, errs, strict=True)):
        pos, rot = (float(v) for v in goal_residuals(g, e))
        met = pos <= problem.tol_position and rot <= problem.tol_orientation
        rows.append((g.label or f"goal {k + 1}", met, pos, rot))
    return PoseCheck(source, tuple(rows))


# =====================================================================================================
# the state's solve: what the update step does after an edit (app.loop.update)
# =====================================================================================================


def solve_again(state: AppState) -> None:
    """After an action that changed a target, the pose or the solver: solve the goals from the
    current pose (step mode: start a fresh stepped solve instead), and run the race when it is on."""
    q_start = state.q.copy()
    if state.ui.step_mode:
        restart_stepper(state)
    else:
        solve_now(state)
    if state.ui.race:
        run_race(state, q_start)


def solve_now(state: AppState) -> None:
    """Solve the state's goals from its current pose with its solver; keep q within limits.

    On any ikcore error the pose is kept and the error goes to ``state.message``.
    """
    try:
        result = solve(state)
    except IkError as exc:
        state.message = f"solver {state.solver}: {exc}"
        return
    state.solve_ms = result.wall_time * 1e3  # measured by the solver; shown only in live hosts
    if np.all(np.isfinite(result.q)):
        state.q = result.q.copy()
    state.result = result
    state.pose_check = None


def restart_stepper(state: AppState) -> None:
    """Step mode: start a fresh stepped solve from the current pose (no iteration yet)."""
    try:
        first = start(state)
    except IkError as exc:
        state.message = f"step mode: {exc}"
        state.stepper = None
        return
    state.stepper = Stepper([first], 0)
    show_step(state)


def show_step(state: AppState) -> None:
    st = state.stepper
    if st is None:
        return
    cur = st.current
    state.q = np.array(cur.q, dtype=float)
    state.result = finish(state, cur)
    state.pose_check = None


def pose_set(state: AppState, source: str) -> None:
    """The pose changed without a solve: drop the old result, evaluate the goals at the new pose
    (the solver panel shows them, not a stale or missing solve)."""
    state.result = None
    try:
        state.pose_check = check_pose(state, source)
    except IkError as exc:
        state.pose_check = None
        state.message = f"goals at this pose: {exc}"


def run_race(state: AppState, q_start: np.ndarray) -> None:
    """Race mode: every solver that accepts the goals, from ``q_start``, with its defaults.

    The racers share one interactive solve's time budget (:func:`time_budget`) equally, so a
    race frame's solves take about that budget in all, plus each solver's set-up: during a live
    drag (10 ms for ~8 racers) a slow racer (transpose, CCD) stops after ~1 ms with
    TIME_BUDGET, and the race is run again with the full budget when the drag ends
    (:func:`finish_race`). (A floor of 10 ms a racer made a Panda race drag frame spend ~25 ms in
    transpose and CCD alone.) ``q_start`` is kept in :attr:`AppState.race_start`."""
    names = solver_names()
    share = time_budget(state) / max(len(names), 1)
    results = {}
    for name in names:
        try:
            results[name] = solve_with(state, name, q_start, budget=share)
        except IkError:
            continue  # this method does not take these goals (e.g. an analytic 2-link solver)
    state.race = results
    state.race_start = np.array(q_start, dtype=float)
    state.race_step, state.race_playing = None, False  # a new race shows the answers


def finish_race(state: AppState) -> bool:
    """After a drag: run the race again from its start with the full budget when a racer ran
    out of its share of a drag frame's budget (TIME_BUDGET), so the race table and ghosts show
    how far each solver gets, not how far it got in ~1 ms. Returns whether it ran."""
    from ikcore.problem import Status

    if not state.ui.race or state.race_start is None or state.drag is not None:
        return False
    if not any(r.status is Status.TIME_BUDGET for r in state.race.values()):
        return False
    if len(state.race_start) != state.model.nq:
        return False
    run_race(state, state.race_start)
    return True
