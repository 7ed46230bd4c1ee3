"""ikcore.analysis solution enumeration: analytic branches, multi-start, discrete vs connected."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ikcore as ik
import ikcore.analysis as an
from ikcore import presets
from ikcore.analysis._refine import Task, refine
from ikcore.errors import InputError
from ikcore.problem import Problem, pose_goal, position_goal


def _tip(model: ik.Model, q: np.ndarray) -> np.ndarray:
    return ik.site_transforms(model, ik.forward_kinematics(model, q))[..., 0, :, :]


def _same(model: ik.Model, A: np.ndarray, B: np.ndarray, tol: float = 1e-6) -> bool:
    """Every row of A matches a row of B (wrapped), and vice versa."""
    D = np.abs(an.config_delta(model, A[:, None], B[None])).max(axis=-1)
    return bool((D.min(axis=1) < tol).all() and (D.min(axis=0) < tol).all())


def test_two_link_analytic_branches_are_found_by_the_multistart_too() -> None:
    m = presets.two_link_arm(1.0, 0.6)
    pr = Problem(m, (position_goal("tip", [0.8, 0.0, 0.9]),))
    exact = an.find_solutions(pr, np.zeros(2))
    assert exact.method == "analytic" and exact.count == 2 and exact.kind == "discrete"
    assert {s.branch for s in exact.solutions} == {"elbow_up", "elbow_down"}
    for s in exact.solutions:
        np.testing.assert_allclose(_tip(m, s.q)[:3, 3], [0.8, 0, 0.9], atol=1e-12)
        assert s.converged and s.limits_ok and s.manipulability > 0
    multi = an.find_solutions(pr, np.zeros(2), method="multistart")
    assert multi.method == "multistart" and multi.count == 2
    assert _same(m, exact.Q, multi.Q)
    assert sum(s.seeds for s in multi.solutions) == multi.n_converged
    # nearest first
    assert multi.solutions[0].distance <= multi.solutions[1].distance
    # at the outer circle the two branches merge into one (singular) solution
    edge = an.find_solutions(Problem(m, (position_goal("tip", [1.6, 0.0, 0.0]),)), np.zeros(2))
    assert edge.count == 1 and edge.solutions[0].inverse_condition < 1e-6
    # outside the annulus: none, honestly
    far = Problem(m, (position_goal("tip", [2.0, 0.0, 0.0]),))
    assert an.find_solutions(far, np.zeros(2)).count == 0
    assert an.find_solutions(far, np.zeros(2), method="multistart").count == 0


def test_branches_outside_the_limits_are_flagged() -> None:
    m = ik.chain("lim", [1.0, 0.6], lower=-0.2, upper=2.5)
    pr = Problem(m, (position_goal("tip", [0.8, 0.0, 0.9]),))
    sols = an.find_solutions(pr, np.zeros(2))
    assert sols.count == 2
    assert sorted(s.limits_ok for s in sols.solutions) == [False, True]
    multi = an.find_solutions(pr, np.zeros(2), method="multistart")
    assert multi.count == 1 and multi.solutions[0].limits_ok  # the solver respects the limits


def test_three_link_position_target_is_a_connected_one_dimensional_family() -> None:
    m = presets.three_link_planar()  # links 1.0, 0.8, 0.5
    # at 1.5 m the wrist circle crosses the outer boundary of links 1–2: elbow up and down join
    d = 1.5
    pr = Problem(m, (position_goal("tip", [d * math.sin(0.3), 0.0, d * math.cos(0.3)]),))
    sols = an.find_solutions(pr, np.zeros(3))
    assert sols.method == "multistart" and sols.kind == "manifold" and sols.self_motion_dim == 1
    assert sols.count > 10  # samples along the self-motion curve
    con = an.is_connected(sols)
    assert con.connected and con.n_components == 1
    # at 1.0 m the wrist circle lies inside the annulus: two separate loops (elbow up / down)
    d = 1.0
    pr = Problem(m, (position_goal("tip", [d * math.sin(0.3), 0.0, d * math.cos(0.3)]),))
    sols = an.find_solutions(pr, np.zeros(3))
    con = an.is_connected(sols)
    assert not con.connected and con.n_components == 2
    # the components are the elbow signs
    elbow = np.sign(an.wrap_angle(sols.Q[:, 1]))
    for c in range(2):
        assert abs(elbow[con.component == c].sum()) == (con.component == c).sum()


def test_three_link_pose_target_has_two_discrete_solutions() -> None:
    m = presets.three_link_planar()
    q_true = np.array([0.3, 0.8, -0.9])
    pr = Problem(m, (pose_goal("tip", _tip(m, q_true)),))
    exact = an.find_solutions(pr, np.zeros(3))
    assert exact.method == "analytic" and exact.count == 2 and exact.self_motion_dim == 0
    assert np.abs(an.config_delta(m, exact.Q, q_true)).max(axis=1).min() < 1e-9  # the true pose is one
    for q in exact.Q:
        np.testing.assert_allclose(_tip(m, q), _tip(m, q_true), atol=1e-9)
    multi = an.find_solutions(pr, np.zeros(3), method="multistart")
    assert multi.count == 2 and multi.kind == "discrete"
    assert _same(m, exact.Q, multi.Q)
    con = an.is_connected(multi)
    assert not con.connected and con.n_components == 2 and con.walks == 0


def test_redundant_panda_position_target_is_connected() -> None:
    m = presets.panda()
    pr = Problem(m, (position_goal("flange", [0.0, 0.5, 0.8]),))
    sols = an.find_solutions(pr, m.rest, 64)
    assert sols.kind == "manifold" and sols.self_motion_dim == 4
    assert sols.count >= 20
    for s in sols.solutions:
        assert s.converged and s.limits_ok
        assert np.linalg.norm(_tip(m, s.q)[:3, 3] - [0.0, 0.5, 0.8]) <= pr.tol_position
    con = an.is_connected(sols)
    assert con.connected and con.n_components == 1 and con.joined > 0


def test_ur5_pose_solutions_are_discrete_and_reproduce_the_pose() -> None:
    m = presets.ur5()
    q_true = np.array([0.4, -1.2, 1.3, -0.6, 1.1, 0.3])
    T = _tip(m, q_true)
    pr = Problem(m, (pose_goal("tool", T),))
    sols = an.find_solutions(pr, np.zeros(6), 64, rng=1, seeds=[q_true + 0.05])
    assert sols.kind == "discrete" and sols.count >= 2
    for s in sols.solutions:
        Ts = _tip(m, s.q)
        assert np.linalg.norm(Ts[:3, 3] - T[:3, 3]) <= pr.tol_position
    # distinct solutions are distinct configurations (beyond the clustering tolerance)
    Q = sols.Q
    D = np.abs(an.config_delta(m, Q[:, None], Q[None])).max(axis=-1) + np.eye(len(Q)) * 10
    assert D.min() > sols.cluster_tol


def test_refine_clamps_to_limits_and_reports_honestly() -> None:
    m = ik.chain("lim", [1.0, 0.6], lower=-0.5, upper=0.5)
    pr = Problem(m, (position_goal("tip", [1.5, 0.0, 0.0]),))  # needs θ1 ≈ π/2: out of limits
    Q0 = np.random.default_rng(0).uniform(-0.5, 0.5, (16, 2))
    res = refine(pr, Q0)
    assert m.within_limits(res.Q).all()
    assert not res.converged.any()
    task = Task(pr)
    _, _, pos, _ = task(res.Q)
    np.testing.assert_allclose(pos, res.position_error, atol=1e-12)


def test_find_solutions_rejects_bad_input() -> None:
    m = presets.two_link_arm()
    pr = Problem(m, (position_goal("tip", [0.8, 0.0, 0.9]),))
    with pytest.raises(InputError):
        an.find_solutions(pr, np.zeros(3))
    with pytest.raises(InputError):
        an.find_solutions(pr, np.zeros(2), method="magic")
    with pytest.raises(InputError):
        an.find_solutions(pr, np.zeros(2), n_seeds=0, method="multistart")
    with pytest.raises(InputError):
        an.find_solutions(
            Problem(presets.panda(), (position_goal("flange", [0.3, 0, 0.5]),)),
            np.zeros(7),
            method="analytic",
        )


def test_fit_to_limits_shifts_by_two_pi() -> None:
    m = ik.chain("lim", [1.0, 1.0], lower=0.0, upper=6.0)
    q = an.fit_to_limits(m, np.array([-0.5, 7.0]))
    np.testing.assert_allclose(q, [2 * math.pi - 0.5, 7.0 - 2 * math.pi])
    free = presets.two_link_arm()
    np.testing.assert_allclose(
        an.fit_to_limits(free, np.array([4.0, -4.0])), [4.0 - 2 * math.pi, 2 * math.pi - 4.0]
    )


def test_multistart_can_use_the_solver_package_batch() -> None:
    m = presets.two_link_arm(1.0, 0.6)
    pr = Problem(m, (position_goal("tip", [0.8, 0.0, 0.9]),))
    ours = an.find_solutions(pr, np.zeros(2), 16, method="multistart")
    theirs = an.find_solutions(pr, np.zeros(2), 16, method="multistart", solver="dls")
    assert theirs.count == 2 and _same(m, ours.Q, theirs.Q, tol=1e-4)


def test_time_budget_caps_the_multistart() -> None:
    m = presets.panda()
    pr = Problem(m, (position_goal("flange", [0.0, 0.5, 0.8]),))
    quick = an.find_solutions(pr, m.rest, 64, time_budget=0.0)
    full = an.find_solutions(pr, m.rest, 64)
    assert quick.n_converged < full.n_converged
    assert all(s.converged for s in quick.solutions)


def test_locked_entries_stay_put_and_reduce_the_self_motion() -> None:
    m = presets.panda()
    pr = Problem(m, (position_goal("flange", [0.3, 0.3, 0.5]),), locked=(0,))
    q0 = m.rest.copy()
    q0[0] = 0.7
    sols = an.find_solutions(pr, q0)
    assert sols.count > 0 and sols.self_motion_dim == 3
    np.testing.assert_array_equal(sols.Q[:, 0], 0.7)


def test_dls_step_takes_the_small_system_when_there_are_more_rows_than_joints() -> None:
    # Jᵀ (J Jᵀ + λI)⁻¹ e == (JᵀJ + λI)⁻¹ Jᵀ e; the n × n form keeps 201 goals cheap (issue 13)
    from ikcore.analysis._refine import dls_step

    rng = np.random.default_rng(3)
    for m, n in ((603, 10), (12, 5), (3, 7), (6, 6)):
        J = rng.normal(size=(3, m, n))
        e = rng.normal(size=(3, m))
        lam = rng.uniform(0.1, 1.0, 3)
        ref = np.stack([J[b].T @ np.linalg.solve(J[b] @ J[b].T + lam[b] * np.eye(m), e[b]) for b in range(3)])
        np.testing.assert_allclose(dls_step(e, J, lam), ref, atol=1e-10)


def test_position_and_orientation_goals_on_one_site_use_the_closed_form() -> None:
    # issue 13: three_link listed 54 "distinct solutions" (the orientation goal was ignored)
    m = presets.three_link_planar()
    q = np.array([0.4, 0.7, -0.5])
    T = _tip(m, q)
    pr = Problem(
        m, (position_goal("tip", T[:3, 3]), ik.problem.orientation_goal("tip", T[:3, :3], weight=0.5))
    )
    sols = an.find_solutions(pr, m.rest)
    assert sols.method == "analytic" and sols.count == 2
    assert all(s.converged for s in sols.solutions)
    assert min(float(np.abs(an.config_delta(m, s.q, q)).max()) for s in sols.solutions) < 1e-8


def test_find_solutions_says_when_its_time_budget_cut_seeds_short() -> None:
    m = presets.planar_chain(10)
    pr = Problem(m, (position_goal("tip", [0.5, 0.0, 0.8]),))
    assert an.find_solutions(pr, m.rest, method="multistart", time_budget=1e-9).timed_out
    assert not an.find_solutions(pr, m.rest, method="multistart").timed_out
