"""One loop (issue 16): every driver of an iterative solve runs on ``loop.run_rule``.

A single solve that needs a verdict (a batch of one), a traced one, a batch, restart rounds and
the prioritized solver each iterate through the common loop's :func:`~ikcore.solvers.loop.advance`
— the E rule as :class:`~ikcore.solvers.drivers._BatchRule` over a shrinking batch, the
multi-goal solver as :class:`~ikcore.solvers.prioritized.PrioritizedRule`.
"""

from __future__ import annotations

import numpy as np
import pytest

from ikcore import forward_kinematics, presets, site_transforms
from ikcore.problem import Problem, pose_goal, position_goal
from ikcore.solvers import DLSParams, LMParams, loop, prioritized, solve, solve_batch

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


@pytest.fixture
def rules(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The rule type of every :func:`advance` the common loop makes."""
    seen: list[str] = []
    real = loop.advance

    def counting(rule, W):
        seen.append(type(rule).__name__)
        return real(rule, W)

    monkeypatch.setattr(loop, "advance", counting)
    return seen


def _panda_far():
    m = presets.panda()
    T = site_transforms(m, forward_kinematics(m, m.random_q(np.random.default_rng(1), 1)), [0])[0, 0]
    T[0, 3] += 3.0  # beyond the reach ball: the first attempt stops and needs its verdict
    return Problem(m, (pose_goal(m.site_names[0], T),))


def test_a_single_solve_and_a_traced_one_run_on_the_common_loop(rules: list[str]) -> None:
    pr = _panda_far()
    r = solve(pr, READY, LMParams(auto_restarts=False))
    assert r.status.name == "UNREACHABLE" and rules and set(rules) == {"_BatchRule"}
    rules.clear()
    t = solve(pr, READY, LMParams(auto_restarts=False), trace=True)
    assert np.array_equal(t.q, r.q) and t.status is r.status and t.iterations == r.iterations
    # (the kernel records the attempt's states; the loop gives the last one its verdict)
    assert set(rules) == {"_BatchRule"} and len(t.trace.error) == t.iterations + 1


def test_a_batch_and_restart_rounds_run_on_the_common_loop(rules: list[str]) -> None:
    m = presets.panda()
    T = site_transforms(m, forward_kinematics(m, m.random_q(np.random.default_rng(2), 40)), [0])[:, 0]
    pr = Problem(m, (pose_goal(m.site_names[0], T[0]),))
    b = solve_batch(pr, np.tile(READY, (40, 1)), T, DLSParams(auto_restarts=False, restarts=2))
    assert b.status.shape == (40,) and set(rules) == {"_BatchRule"}
    rules.clear()
    r = solve(
        pr.with_goals((pr.goals[0].with_target(T[5]),)), m.rest, DLSParams(auto_restarts=False), trace=True
    )
    # a numpy method iterates on the loop: one advance (stop test, iteration) per traced state
    assert set(rules) == {"_BatchRule"} and len(rules) == len(r.trace.error) == r.iterations + 1


def test_the_prioritized_solver_runs_on_the_same_loop(rules: list[str]) -> None:
    m = presets.humanoid()
    pr = Problem(m, (position_goal("l_palm", [0.4, 0.3, 1.2]), position_goal("r_palm", [0.3, -0.2, 0.9])))
    prioritized.solve(pr, m.rest, prioritized.PrioritizedParams())
    assert rules and set(rules) == {"PrioritizedRule"}
