"""Several goals at once (issue 4): priorities, foot plants, COM, loops, rest prior, contradictions,
limits, per-goal reports. Every test compares against a figure that a wrong solver would miss."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ikcore import forward_kinematics, presets
from ikcore.errors import InputError, ShapeError
from ikcore.goals import GoalStack
from ikcore.kinematics import center_of_mass, site_positions, site_transforms
from ikcore.problem import (
    Problem,
    Status,
    com_goal,
    foot_plant,
    loop_closure,
    orientation_goal,
    pose_goal,
    position_goal,
    stack_goals,
)
from ikcore.solvers import prioritized as P
from ikcore.solvers.nullspace import level_projectors, prioritized_direction
from ikcore.solvers.prioritized.levels import level_info
from ikcore.solvers.prioritized.params import PrioritizedParams, WeightedParams
from ikcore.solvers.prioritized.rule import start, step
from ikcore.spatial import log_so3, rot_z

from .multigoal_models import cart_two_arms, four_bar, site_pose
from .strategies import random_trees


@pytest.fixture(scope="module")
def humanoid():
    return presets.humanoid()


def _poses(model, q):
    T = site_transforms(model, forward_kinematics(model, q))
    return {n: T[i] for i, n in enumerate(model.site_names)}


def _pose_diff(A, B):
    return float(np.linalg.norm(A[:3, 3] - B[:3, 3])), float(np.linalg.norm(log_so3(A[:3, :3] @ B[:3, :3].T)))


# -- the goal stack agrees with the shared contract ------------------------------------------------
def test_goal_stack_jacobian_is_the_derivative_of_its_errors(humanoid) -> None:
    """An independent pin of the one goal evaluation, whatever computes it (numpy or compiled):
    every row of J is minus the derivative of the stacked error e (e = desired − current), checked
    by central differences along random directions, e(q + h d) − e(q − h d) = −2 h J d + O(h³).
    The angle rows are checked where their error is zero (targets taken from FK at q), where the
    rotation-vector error's derivative is exactly −ω; the loop closures' position rows are
    checked at a non-zero error. ``stack_goals`` is the same evaluation split per goal."""
    m = humanoid
    rng = np.random.default_rng(1)
    q = m.rest + rng.normal(0, 0.3, m.nq)
    T = _poses(m, q)
    goals = (
        foot_plant("l_sole", T["l_sole"]),
        pose_goal("r_palm", T["r_palm"]),
        position_goal("l_palm", [0.3, 0.2, 1.1], weight=2.0, priority=2),
        orientation_goal("head_top", T["head_top"][:3, :3], priority=3),
        com_goal([0.05, 0.0, 0.9], axes="xy"),
        loop_closure("l_palm", "head_top"),
    )
    stack = GoalStack(m, goals)
    e, J = stack.evaluate(q)
    assert e.shape == (J.shape[0],) and J.shape[1] == m.nq
    assert np.linalg.norm(e) > 0.1  # the position, COM and loop rows are away from zero
    h = 1e-6
    for _ in range(4):
        d = rng.normal(0, 1, m.nq)
        fd = (stack.evaluate(q + h * d)[0] - stack.evaluate(q - h * d)[0]) / (2 * h)
        np.testing.assert_allclose(fd, -J @ d, atol=2e-7)
    # a sign flip or a column shift in any one goal's block would break the line above; the split
    # per goal is the same numbers in the goals' order
    e2, J2 = stack_goals(Problem(m, goals), forward_kinematics(m, q))
    assert [len(x) for x in e2] == [6, 6, 3, 3, 2, 3]
    np.testing.assert_array_equal(np.concatenate(e2), e)
    np.testing.assert_array_equal(np.concatenate(J2), J)


# -- strict priority ------------------------------------------------------------------------------
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(model=random_trees(max_bodies=8), seed=st.integers(0, 2**31 - 1))
def test_lower_priority_never_degrades_higher_on_random_trees(model, seed) -> None:
    """J_hi dq is the same with and without the lower goal (and the posture task) — to first
    order the lower level cannot change the higher level's error, whatever the tree."""
    if model.ns < 2 or model.nq < 2:
        return
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.5, 1.5, model.nq)
    hi_site, lo_site = rng.choice(model.ns, 2, replace=False)
    hi = position_goal(model.site_names[hi_site], rng.uniform(-2, 2, 3), priority=1)
    T_lo = np.eye(4)
    T_lo[:3, :3] = rot_z(rng.uniform(-3, 3))
    T_lo[:3, 3] = rng.uniform(-2, 2, 3)
    lo = pose_goal(model.site_names[lo_site], T_lo, weight=5.0, priority=2)
    stack = GoalStack(model, (hi, lo))
    e, J = stack.evaluate(q)
    lam = float(rng.choice([1e-3, 1e-2, 0.3]))
    only_hi, _, _ = prioritized_direction([e[:3]], [J[:3]], [lam])
    both, _, _ = prioritized_direction(
        [e[:3], np.sqrt(5.0) * e[3:]],
        [J[:3], np.sqrt(5.0) * J[3:]],
        [lam, lam],
        posture=rng.normal(size=model.nq),
    )
    a, b = J[:3] @ only_hi, J[:3] @ both
    # to rounding (measured ≤ 4e-14 relative over 4,000 random trees; the eigh-based projector
    # leaked up to 4e-6 here, hence the bound)
    assert np.linalg.norm(a - b) <= 1e-11 * max(1.0, float(np.linalg.norm(both))), (a, b)


def test_level_projectors_are_the_steps_projectors() -> None:
    """``level_projectors`` (the diagnosis' and ``level_info``'s projectors, from SVDs): each one
    an orthogonal projector that the levels above cannot see through (``J_j P_k = 0``, j < k),
    with the ranks ``prioritized_direction``'s step uses, and the posture task's step is the last
    projector applied to it (a step with no levels left to move: a wide, a square and a
    rank-deficient level)."""
    rng = np.random.default_rng(3)
    n = 9
    low_rank = rng.normal(size=(4, 2)) @ rng.normal(size=(2, n))
    jacs = [rng.normal(size=(3, n)), low_rank, rng.normal(size=(2, n)), rng.normal(size=(n, n))]
    projs, ranks = level_projectors(jacs, 1e-6)
    _, _, step_ranks = prioritized_direction([np.zeros(J.shape[0]) for J in jacs], jacs, [1e-3] * 4)
    assert ranks == step_ranks == [3, 2, 2, 2]
    for k, Pk in enumerate(projs):
        np.testing.assert_allclose(Pk, Pk.T, atol=1e-12)
        np.testing.assert_allclose(Pk @ Pk, Pk, atol=1e-12)
        assert round(float(np.trace(Pk))) == n - sum(ranks[:k])
        for J in jacs[:k]:
            np.testing.assert_allclose(J @ Pk, 0.0, atol=1e-10)
    z = rng.normal(size=n)
    three = jacs[:3]
    dq, _, _ = prioritized_direction([np.zeros(J.shape[0]) for J in three], three, [1e-3] * 3, posture=z)
    last, _ = level_projectors([*three, np.zeros((1, n))], 1e-6)
    np.testing.assert_allclose(dq, last[3] @ z, atol=1e-10)


def test_lower_priority_does_not_degrade_the_higher_one_nonlinear() -> None:
    """Nonlinear check on an unreachable high-priority position goal (its optimum is a singular,
    stretched arm) with a lower-priority orientation goal: every accepted iterate only lowers the
    high goal's residual, which ends at the residual it reaches alone (to 2e-5 m, the slow linear
    convergence towards a singular optimum), while the lower goal's error drops."""
    arm = presets.ball_arm()
    far = position_goal("palm", [1.5, 0.4, 1.0], priority=1)  # 0.75 m arm: beyond reach
    R = rot_z(1.0) @ np.diag([1.0, -1.0, -1.0])
    low = orientation_goal("palm", R, priority=2)
    q0 = arm.rest + 0.2
    alone = P.solve(Problem(arm, (far,)), q0)
    both = P.solve(Problem(arm, (far, low), max_iterations=1500), q0, trace=True)
    assert alone.goals[0].position_residual > 0.1  # really unreachable
    assert both.goals[0].position_residual == pytest.approx(alone.goals[0].position_residual, abs=2e-5)
    assert both.trace is not None
    e, _ = GoalStack(arm, (far,)).evaluate(both.trace.q)
    hi = np.linalg.norm(e, axis=1)
    assert np.all(np.diff(hi) <= 1e-12)
    before = float(np.linalg.norm(log_so3(R @ site_pose(arm, q0, "palm")[:3, :3].T)))
    assert both.goals[1].orientation_residual < 0.8 * before  # (the wrist's ±1 rad limits bind)
    assert both.goals[0].level == 0 and both.goals[1].level == 1


# -- humanoid: foot plants, COM --------------------------------------------------------------------
def test_foot_plants_hold_while_hands_reach() -> None:
    from ikcore.benchmarks.humanoid import humanoid_frames

    model, problems, q0 = humanoid_frames(25)
    T0 = _poses(model, q0)
    q = q0
    for p in problems:
        r = P.solve(p, q)
        assert r.status is Status.CONVERGED, r.message
        q = r.q
        T = _poses(model, q)
        for foot in ("l_sole", "r_sole"):
            dp, dr = _pose_diff(T[foot], T0[foot])
            assert dp < 1e-6 and dr < 1e-6, (foot, dp, dr)
        for hand, g in zip(("l_palm", "r_palm"), p.goals[3:], strict=True):
            assert np.linalg.norm(T[hand][:3, 3] - g.target) <= p.tol_position
    # the hands really moved: 25 frames of a 0.1 m circle, plus 25–35 cm from rest
    assert np.linalg.norm(T["l_palm"][:3, 3] - T0["l_palm"][:3, 3]) > 0.3


def test_com_goal_met_on_humanoid_while_a_hand_reaches(humanoid) -> None:
    m = humanoid
    T = _poses(m, m.rest)
    feet_mid = 0.5 * (T["l_sole"][:3, 3] + T["r_sole"][:3, 3])
    plants = (foot_plant("l_sole", T["l_sole"]), foot_plant("r_sole", T["r_sole"]))
    reach = position_goal("r_palm", T["r_palm"][:3, 3] + [0.45, -0.1, 0.45], priority=2)
    com = com_goal(feet_mid + np.array([0.02, 0.0, 0.0]), axes="xy", priority=1)
    with_com = P.solve(Problem(m, (*plants, com, reach)), m.rest)
    without = P.solve(Problem(m, (*plants, reach)), m.rest)
    kin = forward_kinematics(m, with_com.q)
    assert with_com.status is Status.CONVERGED, with_com.message
    assert np.abs(center_of_mass(m, kin)[:2] - com.target[:2]).max() < 1e-4
    assert with_com.goals[2].met and with_com.goals[3].met
    # without the COM goal the reach moves the COM forward: the goal did something
    c_free = center_of_mass(m, forward_kinematics(m, without.q))
    assert np.abs(c_free[:2] - com.target[:2]).max() > 5e-3


# -- closed loops -----------------------------------------------------------------------------------
def test_four_bar_closes_and_keeps_one_dof() -> None:
    m = four_bar()
    loop = loop_closure("coupler_end", "rocker_end")
    p = Problem(m, (loop,))
    r = P.solve(p, np.array([0.3, 1.2, -0.3]))
    gap = np.linalg.norm(site_pose(m, r.q, "coupler_end")[:3, 3] - site_pose(m, r.q, "rocker_end")[:3, 3])
    assert r.status is Status.CONVERGED and gap < 1e-6
    # null-space dimension of the loop Jacobian at the closed pose = 1
    _, J = GoalStack(m, (loop,)).evaluate(r.q)
    s = np.linalg.svd(J, compute_uv=False)
    assert m.nq - int(np.sum(s > 1e-8 * s.max())) == 1
    assert level_info(p, r.q)[0].remaining_dof == 1
    # ... and that DOF is usable: drive the crank angle with a lower-priority goal, loop stays shut
    crank = position_goal("crank_end", [0.4 * np.sin(1.2), 0, 0.4 * np.cos(1.2)], priority=1)
    r2 = P.solve(Problem(m, (loop, crank)), r.q)
    gap2 = np.linalg.norm(site_pose(m, r2.q, "coupler_end")[:3, 3] - site_pose(m, r2.q, "rocker_end")[:3, 3])
    assert r2.status is Status.CONVERGED and gap2 < 1e-6
    assert r2.q[0] == pytest.approx(1.2, abs=1e-3) and abs(r2.q[0] - r.q[0]) > 0.5


# -- rest pose in the null space --------------------------------------------------------------------
def test_rest_pose_prior_reduces_posture_error_without_changing_goal_error(humanoid) -> None:
    m = humanoid
    rng = np.random.default_rng(3)
    q0 = m.clip_to_limits(m.rest + rng.uniform(-0.3, 0.3, m.nq))
    q0[:6] = m.rest[:6]
    T = _poses(m, q0)
    goals = (
        foot_plant("l_sole", T["l_sole"]),
        foot_plant("r_sole", T["r_sole"]),
        position_goal("l_palm", T["l_palm"][:3, 3]),
        position_goal("r_palm", T["r_palm"][:3, 3]),
    )
    plain = P.solve(Problem(m, goals), q0)
    prior = P.solve(Problem(m, goals, rest_weight=0.5), q0)
    assert np.array_equal(plain.q, q0)  # goals already met: nothing to do without a prior
    assert prior.status is Status.CONVERGED
    before = np.linalg.norm(q0 - m.rest)
    after = np.linalg.norm(prior.q - m.rest)
    assert after < 0.7 * before, (before, after)
    for g0, g1 in zip(plain.goals, prior.goals, strict=True):  # goal error unchanged
        assert abs(g1.position_residual - g0.position_residual) < 1e-6
        assert abs(g1.orientation_residual - g0.orientation_residual) < 1e-6


# -- contradictory goals ----------------------------------------------------------------------------
def _cart_problem(w_l: float, w_r: float, **kw) -> Problem:
    return Problem(
        cart_two_arms(),
        (position_goal("l_tip", [-5, 0, 1], weight=w_l, **kw), position_goal("r_tip", [5, 0, 1], weight=w_r)),
    )


@pytest.mark.parametrize("params", [WeightedParams(), PrioritizedParams()], ids=["weighted", "one-level"])
def test_contradictory_goals_settle_with_residuals_split_by_weight(params) -> None:
    """Hands pulled 10 m apart, 2 m of arms: the cart settles where w_l r_l = w_r r_r
    (r_l + r_r = 8 m → r_l = 6, r_r = 2 for weights 1 : 3), without oscillating."""
    p = _cart_problem(1.0, 3.0)
    q0 = np.array([0.0, 0.3, 0.2, -0.3, 0.1])
    r = P.solve(p, q0, params, trace=True)
    assert r.status in (Status.STALLED, Status.UNREACHABLE) and not r.status.ok
    res_l, res_r = (g.position_residual for g in r.goals)
    assert res_r < res_l
    assert res_l / res_r == pytest.approx(3.0, rel=1e-4)
    assert r.q[0] == pytest.approx(2.0, abs=1e-5)
    # settled: the joint change per iteration goes to 0, and the weighted error never rose
    assert r.trace is not None
    assert np.max(r.trace.step[-5:]) < 1e-5
    stack = GoalStack(p.model, p.goals)
    e, _ = stack.evaluate(r.trace.q)
    merit = (e[:, :3] ** 2).sum(1) * 1.0 + (e[:, 3:] ** 2).sum(1) * 3.0
    assert np.all(np.diff(merit) <= 1e-9 * merit[:-1])
    assert all(not g.met and "compromise" in g.reason for g in r.goals)


def test_humanoid_hands_pulled_apart_settle_with_feet_planted(humanoid) -> None:
    m = humanoid
    T = _poses(m, m.rest)
    goals = (
        foot_plant("l_sole", T["l_sole"]),
        foot_plant("r_sole", T["r_sole"]),
        position_goal("l_palm", [0, 3, 1.3], weight=1.0),  # 6 m apart: far beyond the arm span
        position_goal("r_palm", [0, -3, 1.3], weight=4.0),
    )
    r = P.solve(Problem(m, goals, max_iterations=400), m.rest, WeightedParams(), trace=True)
    assert r.status in (Status.STALLED, Status.UNREACHABLE), r.status  # settled, not out of budget
    # settled: the last steps are µrad-sized (the arms swing by ~1 rad on the way; measured
    # ≤ 3.6e-6 rad over the last 12, at 167 iterations)
    assert r.trace is not None and np.max(r.trace.step[-5:]) < 1e-5
    assert r.goals[0].met and r.goals[1].met  # the feet never gave way
    assert r.goals[3].position_residual < r.goals[2].position_residual  # heavier goal: closer
    assert all(not g.met and g.reason for g in r.goals[2:])


def test_contradictory_goals_by_priority_higher_wins() -> None:
    p = Problem(
        cart_two_arms(),
        (
            position_goal("l_tip", [-5, 0, 1], priority=1),
            position_goal("r_tip", [5, 0, 1], weight=3.0, priority=2),
        ),
    )
    r = P.solve(p, np.array([0.0, 0.3, 0.2, -0.3, 0.1]))
    assert r.goals[0].met and not r.goals[1].met
    assert r.goals[1].position_residual == pytest.approx(8.0, abs=1e-5)
    assert "higher-priority" in r.goals[1].reason
    assert r.status is Status.STALLED


# -- limits -------------------------------------------------------------------------------------------
def test_limits_never_violated_and_reported(humanoid) -> None:
    m = humanoid
    rng = np.random.default_rng(7)
    T = _poses(m, m.rest)
    plants = (foot_plant("l_sole", T["l_sole"]), foot_plant("r_sole", T["r_sole"]))
    hit_limit = False
    for _ in range(6):
        goals = (
            *plants,
            position_goal("l_palm", rng.uniform([-0.6, -0.6, 0.0], [0.8, 0.9, 2.2]), priority=1),
            position_goal("r_palm", rng.uniform([-0.6, -0.9, 0.0], [0.8, 0.6, 2.2]), priority=1),
            pose_goal("head_top", T["head_top"], priority=2),
        )
        r = P.solve(Problem(m, goals, max_iterations=60), m.rest, trace=True)
        assert r.trace is not None
        assert np.all(m.within_limits(r.trace.q, tol=1e-12)), "an iterate left the joint limits"
        assert np.all(np.isfinite(r.q))
        hit_limit |= bool(r.active_limits.any())
    assert hit_limit  # the random targets did press joints against their limits


def test_null_space_limit_avoidance_moves_away_from_limits() -> None:
    from ikcore import chain

    arm = chain("limited5", [0.3] * 5, lower=-1.2, upper=1.2)
    q0 = np.array([1.15, -1.1, 0.2, 1.1, -0.3])  # three joints close to their ±1.2 rad limits
    target = site_pose(arm, q0, "tip")[:3, 3]
    p = Problem(arm, (position_goal("tip", target),))
    plain = P.solve(p, q0)
    r = P.solve(p, q0, PrioritizedParams(limit_avoidance=0.3))
    H = lambda q: float(np.sum((q / 1.2) ** 2))  # noqa: E731 - Liégeois' criterion, mid-range 0
    assert np.array_equal(plain.q, q0)  # without avoidance nothing moves (goal already met)
    assert r.goals[0].met and r.status is Status.CONVERGED
    assert H(r.q) < 0.6 * H(q0), (H(q0), H(r.q))
    assert np.max(np.abs(r.q)) < 1.0


# -- step mode, registry, inputs ----------------------------------------------------------------------
def test_step_mode_reaches_the_same_answer_and_never_mutates(humanoid) -> None:
    m = humanoid
    T = _poses(m, m.rest)
    p = Problem(m, (foot_plant("l_sole", T["l_sole"]), position_goal("r_palm", [0.4, -0.3, 1.2])))
    q0 = m.rest.copy()
    q0_copy = q0.copy()
    direct = P.solve(p, q0)
    st0 = start(p, q0)
    st = st0
    states = [st]
    while st.done is None:
        st = step(p, st)
        states.append(st)
    stepped = P.finish(p, st)
    np.testing.assert_array_equal(direct.q, stepped.q)
    assert direct.status == stepped.status and len(states) > 2
    assert np.array_equal(q0, q0_copy) and np.array_equal(st0.q, m.rest)  # nothing mutated


def test_registry_entries(humanoid) -> None:
    import ikcore.solvers as S

    assert "prioritized" in S.SOLVERS and "weighted" in S.SOLVERS
    p = Problem(humanoid, (position_goal("r_palm", [0.3, -0.3, 1.1]), com_goal([0, 0, 0], axes="xy")))
    r = S.solve(p, humanoid.rest, "prioritized")
    assert r.status is Status.CONVERGED and r.solver == "prioritized"
    st = S.start(p, humanoid.rest, "weighted")
    while not st.done:
        st = S.step(p, st, "weighted")
    assert S.finish(p, st, "weighted").status is Status.CONVERGED


def test_bad_input_raises_typed_errors(humanoid) -> None:
    p = Problem(humanoid, (position_goal("r_palm", [0.3, -0.3, 1.1]),))
    with pytest.raises(ShapeError):
        P.solve(p, np.zeros(3))
    with pytest.raises(InputError):
        P.solve(p, np.full(humanoid.nq, np.nan))
    with pytest.raises(InputError):
        PrioritizedParams(damping=-1.0)
    with pytest.raises(InputError):
        PrioritizedParams(mode="sideways")
    with pytest.raises(InputError):
        P.solve(p, humanoid.rest, lower=humanoid.rest + 1, upper=humanoid.rest - 1)


def test_unreachable_single_goal_is_reported_out_of_reach() -> None:
    arm = presets.ball_arm()
    r = P.solve(Problem(arm, (position_goal("palm", [2.0, 0.0, 1.2]),)), arm.rest + 0.1)
    assert r.status is Status.UNREACHABLE
    assert r.goals[0].reason.startswith("out of reach")
    assert np.all(np.isfinite(r.q))
    # closest reach ≈ shoulder-to-target distance minus arm length (0.35 + 0.3 + 0.1)
    assert r.goals[0].position_residual == pytest.approx(np.linalg.norm([2.0, 0, 0]) - 0.75, abs=1e-3)


def test_site_positions_helper_consistent(humanoid) -> None:
    # guard for the helpers used above (site order)
    p = site_positions(humanoid, forward_kinematics(humanoid, humanoid.rest))
    assert p.shape == (humanoid.ns, 3)
