"""A solver never calls a target unreachable on weak evidence."""

from __future__ import annotations

import numpy as np

import ikcore as ik
from ikcore import presets
from ikcore.problem import Problem, Status, pose_goal, position_goal
from ikcore.solvers import solve


def _panda_target() -> np.ndarray:
    m = presets.panda()
    q = np.array([0.4, -0.3, 0.2, -2.0, 0.1, 1.9, 0.5])
    return ik.site_transforms(m, ik.forward_kinematics(m, q), [0])[0]


def test_a_minimum_made_by_joint_limits_is_stalled_not_unreachable() -> None:
    m = presets.panda()  # at rest the elbow sits on its upper limit (q4 = -0.0698)
    problem = Problem(m, (pose_goal("flange", _panda_target()),))
    stalled = 0
    for key in ("dls", "lm"):
        r = solve(problem, m.rest, key)
        if r.status is Status.CONVERGED:
            continue  # a method may find its way round the limit; then there is no verdict to check
        assert r.status is Status.STALLED, (key, r.status)
        assert "joint limits" in r.message and "not proof" in r.message
        assert r.closest_reach is None and r.active_limits[3]
        stalled += 1
    assert stalled >= 1  # the case this test is about did happen (both stall today)
    # the target really is reachable: another start gets there
    r = solve(problem, m.rest, "pinv")
    assert r.status is Status.CONVERGED


def test_a_target_beyond_every_reach_is_unreachable_even_against_limits() -> None:
    m = ik.chain("lim6", [1.0] * 6, lower=-0.6, upper=0.6)
    far = Problem(m, (position_goal("tip", [-7.0, 0.0, 0.0]),))
    r = solve(far, m.rest, "lm")
    assert r.status is Status.UNREACHABLE and r.active_limits.any()
    assert r.closest_reach is not None


def test_stretched_towards_an_outside_target_is_unreachable_with_the_closest_reach() -> None:
    m = presets.panda()
    c, radius = ik.reach_sphere(m, "flange")
    target = c + np.array([radius + 0.3, 0.0, 0.0])
    r = solve(Problem(m, (position_goal("flange", target),)), m.rest, "lm")
    assert r.status is Status.UNREACHABLE
    assert np.linalg.norm(r.closest_reach - c) <= radius + 1e-9


def test_register_and_unregister_a_solver() -> None:
    import dataclasses

    import pytest

    from ikcore import UnknownNameError
    from ikcore.solvers import SOLVERS, get_solver, register_solver, unregister_solver
    from ikcore.solvers.base import SolverParams

    @dataclasses.dataclass(frozen=True)
    class MineParams(SolverParams):
        pass

    base = get_solver("lm")
    info = dataclasses.replace(base, key="mine_test", name="mine", params_type=MineParams)
    register_solver(info)
    assert get_solver("mine_test") is info
    assert unregister_solver("mine_test") is info
    assert "mine_test" not in SOLVERS
    with pytest.raises(UnknownNameError, match="mine_test"):
        unregister_solver("mine_test")
    register_solver(info)  # its params class is free again
    unregister_solver("mine_test")
