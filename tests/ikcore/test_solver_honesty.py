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
    from ikcore.solvers import DLSParams, LMParams

    for key, params in (("dls", DLSParams(auto_restarts=False)), ("lm", LMParams(auto_restarts=False))):
        r = solve(problem, m.rest, params)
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


def test_a_folded_start_is_a_saddle_not_a_minimum() -> None:
    """q = −π folds the arm onto its base: the gradient is exactly 0 (a maximum along the elbow,
    flat along the shoulder). Every method without restarts used to stop there UNREACHABLE
    with a residual of the full arm length; the second-order probe now moves it off (the
    prioritized solver stays and says so)."""
    from ikcore.solvers import DLSParams, JacobianTransposeParams, LMParams, PseudoInverseParams, SDLSParams

    m = presets.two_link_arm()
    folded = np.full(m.nq, -np.pi)
    target = ik.site_transforms(m, ik.forward_kinematics(m, np.zeros(m.nq)), [0])[0][:3, 3]
    problem = Problem(m, (position_goal("tip", target),))
    one = {"auto_restarts": False}  # the first attempt's own verdict
    for params in (LMParams(**one), DLSParams(**one), PseudoInverseParams(**one),
                   SDLSParams(**one), JacobianTransposeParams(**one), "prioritized"):  # fmt: skip
        r = solve(problem, folded, params)
        assert r.status is not Status.UNREACHABLE, (params, r.message)
        if params == "prioritized":  # it does not perturb the start; it reports it as such
            assert r.status is Status.STALLED and "folded arm" in r.message, r.message
        elif isinstance(params, JacobianTransposeParams):  # slow at a target on the reach boundary
            assert r.position_error < 0.05, r.position_error  # was 2 m: it left the fold
        else:
            assert r.status is Status.CONVERGED, (params, r.status, r.position_error)


def test_a_local_minimum_that_another_start_beats_is_stalled() -> None:
    """A UR5 pose target (the FK of its stretched pose) from the folded start: LM ends in a true
    local minimum of the pose error (no perturbation lowers it; 1.9 cm off) — not proof the
    target is out of reach, since other starts reach it."""
    from ikcore.solvers import LMParams

    m = presets.ur5()
    site = m.site_names[-1]
    T = ik.site_transforms(m, ik.forward_kinematics(m, np.zeros(m.nq)), [m.site_index(site)])[0]
    r = solve(Problem(m, (pose_goal(site, T),)), np.full(m.nq, -np.pi), LMParams(auto_restarts=False))
    assert r.status is Status.STALLED, r.status
    assert r.position_error > 1e-3 and "another start" in r.message


def test_far_targets_are_unreachable_for_every_solver_with_the_closest_reach() -> None:
    """10⁶ m and 3× the reach: outside the reach ball is proof, however the iterations ended
    (pinv / DLS / SDLS ended MAX_ITERATIONS or STALLED, prioritized STALLED)."""
    from ikcore.solvers import SOLVERS

    m = presets.telescoping_arm()
    site = m.site_names[-1]
    c, radius = ik.reach_sphere(m, site)
    for d in (3.0 * radius, 1e6):
        problem = Problem(m, (position_goal(site, c + np.array([0.0, 0.6, 0.8]) * d),))
        for key in ("transpose", "pinv", "dls", "sdls", "lm", "ccd", "prioritized", "weighted"):
            SOLVERS[key].check_problem(problem)
            r = solve(problem, m.rest, key)
            assert r.status is Status.UNREACHABLE, (key, d, r.status)
            assert r.closest_reach is not None and np.linalg.norm(r.closest_reach - c) <= radius + 1e-9
