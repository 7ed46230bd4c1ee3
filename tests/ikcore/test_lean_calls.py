"""The lean call path of a single solve (issue 18): what is prepared once per structure is never
stale, and what is built without a dataclass ``__init__`` is complete.

* ``Goal.with_target`` checks only the new target (the rest was validated when the goal was
  built) — and still refuses every bad one;
* ``Problem.with_goals`` skips the site check for goals on sites the problem already names —
  and validates any other goal;
* ``Context.make`` keeps one context per structure in the model's derived table and copies it
  for each problem with its own targets: a new target is read, an edited model (a new object)
  never reuses the old model's arrays;
* ``SolveResult`` / ``GoalReport`` built field by field carry every field.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import ikcore as ik
from ikcore import presets
from ikcore.errors import InputError, UnknownNameError
from ikcore.problem import GoalReport, Problem, SolveResult, Status, pose_goal, position_goal
from ikcore.solvers import LMParams, solve
from ikcore.solvers.iterative import Context

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def _pose(m, q):
    return ik.site_transforms(m, ik.forward_kinematics(m, q), [0])[0]


def test_with_target_refuses_every_bad_target_and_keeps_the_rest() -> None:
    g = pose_goal("tip", np.eye(4), weight=2.0, priority=3, name="hand")
    for bad, match in (
        (np.eye(3), "shape"),
        (np.full((4, 4), np.nan), "not finite"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), "not orthonormal"),
    ):
        with pytest.raises(InputError, match=match):
            g.with_target(bad)
    inf = np.eye(4)
    inf[0, 3] = np.inf
    with pytest.raises(InputError, match="not finite"):
        g.with_target(inf)
    T = np.eye(4)
    T[:3, 3] = (0.1, 0.2, 0.3)
    moved = g.with_target(T)
    assert (moved.weight, moved.priority, moved.name, moved.label, moved.site) == (
        2.0,
        3,
        "hand",
        "hand",
        "tip",
    )
    np.testing.assert_array_equal(moved.target, T)
    assert not moved.target.flags.writeable
    T[0, 3] = 9.0  # the goal holds its own copy
    assert moved.target[0, 3] == 0.1
    np.testing.assert_array_equal(g.target, np.eye(4))  # the original is unchanged


def test_a_huge_but_finite_target_is_accepted() -> None:
    """Finite entries whose sum would overflow are finite (no shortcut through the sum)."""
    g = position_goal("tip", [0.0, 0.0, 0.0])
    big = g.with_target([1e308, 1e308, 0.0])
    assert big.target[0] == 1e308
    assert position_goal("tip", [1e308, 1e308, 0.0]).target[1] == 1e308
    with pytest.raises(InputError, match="not finite"):
        g.with_target([1e308, np.nan, 0.0])


def test_with_goals_validates_goals_on_other_sites() -> None:
    m = presets.panda()
    site = m.site_names[0]
    pr = Problem(m, (pose_goal(site, _pose(m, READY)),), tol_position=2e-4)
    same = pr.with_goals((pr.goals[0].with_target(_pose(m, READY + 0.1)),))
    assert same.tol_position == 2e-4 and same.model is m and same.goals[0].site == site
    assert same == dataclasses.replace(pr, goals=same.goals)  # every field the same
    with pytest.raises(UnknownNameError):
        pr.with_goals((position_goal("no_such_site", [0.0, 0.0, 0.0]),))
    with pytest.raises(InputError):
        pr.with_goals(())


def test_a_new_target_of_the_same_structure_is_the_one_solved() -> None:
    """One context per structure, copied per problem: alternating targets are each reached."""
    m = presets.panda()
    site = m.site_names[0]
    p = LMParams()
    base = Problem(m, (pose_goal(site, _pose(m, READY)),))
    rng = np.random.default_rng(3)
    for _ in range(6):
        q_goal = np.clip(READY + rng.uniform(-0.3, 0.3, 7), m.lower, m.upper)
        T = _pose(m, q_goal)
        r = solve(base.with_goals((base.goals[0].with_target(T),)), READY, p)
        assert r.status is Status.CONVERGED
        got = _pose(m, r.q)
        assert np.linalg.norm(got[:3, 3] - T[:3, 3]) <= 1e-4


def test_an_edited_model_never_reuses_the_old_models_context() -> None:
    """The same goals and parameters on a model whose limits were edited: the solve obeys the
    new limits (a stale context would clip into the old ones)."""
    m = presets.panda()
    site = m.site_names[0]
    p = LMParams()
    T = _pose(m, np.clip(READY + 0.4, m.lower, m.upper))
    pr = Problem(m, (pose_goal(site, T),))
    c1 = Context.make(pr, p)
    assert Context.make(pr, p).lo is c1.lo  # the structure's context is reused ...
    upper = m.upper.copy()
    upper[0] = 0.1  # joint 1 may no longer go above 0.1 rad (the target wants 0.4)
    m2 = dataclasses.replace(m, upper=upper)
    pr2 = Problem(m2, (pose_goal(site, T),))
    c2 = Context.make(pr2, p)
    assert c2.hi[0] == 0.1 and c1.hi[0] != 0.1  # ... but not across models
    r = solve(pr2, READY, p)
    assert r.q[0] <= 0.1 + 1e-12
    assert solve(pr, READY, p).q[0] > 0.1  # (the old model's solve does go past it)


def test_results_built_field_by_field_carry_every_field() -> None:
    m = presets.panda()
    pr = Problem(m, (pose_goal(m.site_names[0], _pose(m, READY + 0.05)),))
    r = solve(pr, READY, LMParams())
    assert set(r.__dict__) == {f.name for f in dataclasses.fields(SolveResult)}
    assert all(set(g.__dict__) == {f.name for f in dataclasses.fields(GoalReport)} for g in r.goals)
    assert dataclasses.replace(r).__dict__.keys() == r.__dict__.keys()
    assert r.goals[0].met and r.goals[0].name == pr.goals[0].label
