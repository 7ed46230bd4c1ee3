"""Hard goals are hard (issue 13, item 2): a foot plant or a loop closure holds at every answer.

The humanoid preset (40 DOF: both feet planted as hard goals, hands reaching, the centre of mass
over the feet) is dragged the way the viewer drags it — each frame one solve with the scene's
default solver, warm-started from the previous frame's answer, 100 iterations at most — with the
left hand pulled FAR (1.8 m across, above the head, across the body: mostly out of reach).
Before the fix the preset's solver was DLS, which blends the feet with the hands by weight: the
feet slid by up to 12 cm on this path. Solvers that cannot hold a hard goal while they pursue
other goals now refuse it with a typed error naming the goal and the solver that can.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ikcore import solvers
from ikcore.benchmarks.humanoid import far_drag_targets
from ikcore.errors import SolverError
from ikcore.io import load_scene, preset_path
from ikcore.problem import Problem, Status, foot_plant, position_goal
from ikcore.solvers import prioritized as P
from ikcore.solvers.prioritized.params import PrioritizedParams, WeightedParams
from ikcore.solvers.prioritized.rule import start, step

FOOT_TOL = 1e-6  # m / rad: the bar of the issue (the solver polishes to constraint_tol = 2e-7)
INTERACTIVE_MAX_ITERATIONS = 100  # what the viewer allows a drag frame (app.base.solving)


@pytest.fixture(scope="module")
def humanoid_scene():
    return load_scene(preset_path("humanoid"))


def _problem(scene, goals) -> Problem:
    """The problem the viewer solves for the scene (its settings, the interactive cap)."""
    return Problem(
        scene.model,
        tuple(goals),
        max_iterations=INTERACTIVE_MAX_ITERATIONS,
        rest_weight=float(scene.settings.get("rest_weight", 0.0)),
    )


def _params(scene):
    info = solvers.get_solver(scene.solver)
    known = {f.name for f in dataclasses.fields(info.params_type)}
    return info.params_type(**{k: v for k, v in scene.solver_params.items() if k in known})


def _feet(result) -> list[float]:
    return [max(g.position_residual, g.orientation_residual) for g in result.goals if g.hard]


def test_the_humanoid_preset_uses_a_solver_that_holds_hard_goals(humanoid_scene) -> None:
    assert [g.label for g in humanoid_scene.goals if g.hard] == ["left foot", "right foot"]
    assert solvers.get_solver(humanoid_scene.solver).supports_hard_goals


def test_dragging_the_hand_far_keeps_both_feet_planted_at_every_answer(humanoid_scene) -> None:
    scene = humanoid_scene
    params = _params(scene)
    hand = 2
    assert scene.goals[hand].label == "left hand"
    start = np.array(scene.goals[hand].target)
    q = scene.model.clip_to_limits(scene.start_q)
    n = 120
    worst, out_of_reach = 0.0, 0
    for k, target in enumerate(far_drag_targets(start, n)):
        goals = list(scene.goals)
        goals[hand] = goals[hand].with_target(target)
        r = solvers.solve(_problem(scene, goals), q, params)
        q = r.q  # warm start, as the viewer does
        feet = _feet(r)
        assert max(feet) <= FOOT_TOL, (k, r.status, feet)
        assert all(g.met for g in r.goals if g.hard)
        worst = max(worst, *feet)
        hand_report = r.goals[hand]
        if r.status is Status.CONVERGED:
            assert all(g.met for g in r.goals)
        else:  # honest: something is unmet, and the report says what
            assert not all(g.met for g in r.goals)
        out_of_reach += hand_report.position_residual > 0.1
    # the path really is far: most frames leave the hand more than 10 cm short of its target
    assert out_of_reach > n // 2, out_of_reach
    assert worst <= FOOT_TOL


def test_a_hand_target_beyond_reach_is_reported_unmet_with_the_feet_held(humanoid_scene) -> None:
    scene = humanoid_scene
    goals = list(scene.goals)
    goals[2] = goals[2].with_target([3.0, 2.0, 1.5])  # ~3 m away: no pose of the body reaches it
    r = solvers.solve(_problem(scene, goals), scene.start_q, _params(scene))
    assert r.status in (Status.STALLED, Status.UNREACHABLE), r.status
    assert not r.status.ok
    hand = r.goals[2]
    assert not hand.met and hand.reason and hand.position_residual > 1.5
    assert max(_feet(r)) <= FOOT_TOL
    assert all(g.met for g in r.goals if g.hard)
    assert "left hand" in r.message


def test_stepping_with_feasible_trials_keeps_the_feet_at_every_iterate(humanoid_scene) -> None:
    # from a planted start, every iterate the viewer's step mode shows has the feet planted too
    scene = humanoid_scene
    params = _params(scene)
    assert params.feasible_trials
    goals = list(scene.goals)
    goals[2] = goals[2].with_target(np.add(goals[2].target, (0.3, 0.4, 0.3)))
    problem = _problem(scene, goals)
    q0 = solvers.solve(_problem(scene, scene.goals), scene.start_q, params).q
    st = start(problem, q0, params)
    seen = 0
    while st.done is None:
        st = step(problem, st, params)
        feet = _feet(P.finish(problem, st, params))
        assert max(feet) <= FOOT_TOL, (st.iteration, feet)
        seen += 1
    assert seen >= 2


@pytest.mark.parametrize(
    "key", sorted(k for k, i in solvers.SOLVERS.items() if not getattr(i, "supports_hard_goals", False))
)
def test_solvers_that_blend_goals_refuse_a_hard_goal_among_several(humanoid_scene, key) -> None:
    # feet + hands (no COM goal, which CCD does not take): refused because of the feet
    goals = [g for g in humanoid_scene.goals if g.label != "balance"]
    problem = _problem(humanoid_scene, goals)
    info = solvers.SOLVERS[key]
    with pytest.raises(SolverError) as exc:
        solvers.solve(problem, humanoid_scene.start_q, key)
    if info.supports_multi_goal:  # (one-goal methods refuse several goals before that)
        msg = str(exc.value)
        assert "left foot" in msg and "prioritized" in msg and repr(key) in msg
    with pytest.raises(SolverError):
        solvers.start(problem, humanoid_scene.start_q, key) if info.start else info.check_problem(problem)


def test_a_lone_hard_goal_is_an_ordinary_goal_for_every_solver(humanoid_scene) -> None:
    # alone, a hard goal is all the solver pursues: its status says whether it holds
    m = humanoid_scene.model
    plant = foot_plant("l_sole", humanoid_scene.goals[0].target)
    assert solvers.SOLVERS["dls"].refused_hard_goal((plant,)) is None
    r = solvers.solve(Problem(m, (plant,)), humanoid_scene.start_q, "dls")
    assert r.status is Status.CONVERGED and r.goals[0].met
    soft = (position_goal("l_palm", [0.3, 0.3, 1.2]), position_goal("r_palm", [0.3, -0.3, 1.2]))
    assert solvers.SOLVERS["dls"].refused_hard_goal(soft) is None


def test_prioritized_polishes_hard_goals_even_when_it_stops_at_once(humanoid_scene) -> None:
    # every goal within its tolerance but the feet 5e-5 m off (inside tol_position = 1e-4, far
    # outside constraint_tol): a budget that ends the solve before its first iteration used to
    # return that start as CONVERGED with the feet unpolished; now they come back to 2e-7
    scene = humanoid_scene
    q = P.solve(_problem(scene, scene.goals), scene.start_q, PrioritizedParams()).q.copy()
    q[0] += 5e-5  # the free root's x translation: the whole body, feet included, moves 50 µm
    for params in (PrioritizedParams(), WeightedParams(), PrioritizedParams(feasible_trials=True)):
        problem = Problem(scene.model, scene.goals, time_budget=1e-12, rest_weight=0.01)
        r = P.solve(problem, q, params)
        assert r.status is Status.CONVERGED and all(g.met for g in r.goals)
        assert max(_feet(r)) <= params.constraint_tol, (params.mode, _feet(r))
    # and stopped by the iteration cap far from settled: the feet still planted
    goals = list(scene.goals)
    goals[2] = goals[2].with_target(np.add(goals[2].target, (0.4, 0.5, 0.2)))
    for cap in (1, 2, 3, 5):
        problem = Problem(scene.model, tuple(goals), max_iterations=cap, rest_weight=0.01)
        r = P.solve(problem, scene.start_q, _params(scene))
        assert max(_feet(r)) <= FOOT_TOL, (cap, r.status, _feet(r))
