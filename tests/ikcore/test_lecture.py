"""The lecture's Jacobian slides (ikcore.analysis.lecture) against finite differences and FK."""

from __future__ import annotations

import numpy as np
import pytest

from ikcore import fd_site_jacobian, forward_kinematics, presets, site_positions
from ikcore.analysis import lecture
from ikcore.errors import InputError
from ikcore.problem import Problem, position_goal
from ikcore.spatial import exp_so3, invert_transform, rot_y


def _tip(model, q, site="tip"):
    return site_positions(model, forward_kinematics(model, q), [model.site_index(site)])[0]


def _fd(f, x, k, eps=1e-6):
    xp, xm = x.copy(), x.copy()
    xp[k] += eps
    xm[k] -= eps
    return (f(xp) - f(xm)) / (2 * eps)


# -- the section θ(c) = θ₀ + c·θ* ------------------------------------------------------------------
@pytest.mark.parametrize("method", lecture.SECTION_METHODS)
def test_section_true_error_is_fk_and_prediction_is_the_tangent(method: str) -> None:
    m = presets.two_link_arm(1.0, 0.5)
    goal = np.array([0.9, 0.0, 0.7])
    pr = Problem(m, (position_goal("tip", goal),))
    q0 = np.array([0.3, 1.1])
    s = lecture.section(pr, q0, method, n=41)
    assert s.method == method
    # the true error is |goal − p(θ(c))| by ikcore's FK, at every sample
    for c, q, err in zip(s.c, s.q, s.error, strict=True):
        np.testing.assert_allclose(q, q0 + c * s.theta_star, atol=1e-14)
        assert err == pytest.approx(np.linalg.norm(goal - _tip(m, q)), abs=1e-12)
    # ∂p/∂c = Jθ*: the finite-difference derivative of p along the line
    dp = (_tip(m, q0 + 1e-6 * s.theta_star) - _tip(m, q0 - 1e-6 * s.theta_star)) / 2e-6
    np.testing.assert_allclose(s.dp_dc, dp, atol=1e-7)
    # the prediction |e − c Jθ*| starts equal and stays tangent (second-order gap)
    np.testing.assert_allclose(s.linear_error, np.linalg.norm(s.e - s.c[:, None] * s.dp_dc, axis=1))
    assert s.error[0] == pytest.approx(s.linear_error[0], abs=1e-14)
    small = s.c[1] - s.c[0]
    assert abs(s.gap[1]) < 5 * small**2 * np.abs(s.dp_dc).sum() ** 2 + 1e-12
    assert np.max(np.abs(s.gap)) > 1e-3  # ... and the real arm bends away from it


def test_newton_direction_is_the_inverse_and_reaches_the_goal_in_the_prediction() -> None:
    m = presets.two_link_arm()
    goal = np.array([1.2, 0.0, 0.8])
    pr = Problem(m, (position_goal("tip", goal),))
    q0 = np.array([0.4, 0.9])
    s = lecture.section(pr, q0)
    J2 = fd_site_jacobian(m, q0, "tip")[[0, 2]]  # the square x–z Jacobian of the lecture
    np.testing.assert_allclose(s.theta_star, np.linalg.solve(J2, (goal - _tip(m, q0))[[0, 2]]), atol=1e-7)
    assert s.rank == 2
    assert s.c_linear == pytest.approx(1.0)
    assert s.linear_error[np.argmin(np.abs(s.c - 1.0))] == pytest.approx(0.0, abs=1e-12)
    # the true error at c = 1 is what Newton's first step leaves: not zero (the linearisation moved)
    assert s.error[np.argmin(np.abs(s.c - 1.0))] > 1e-3


def test_transpose_direction_and_redundant_minimum_norm() -> None:
    m = presets.three_link_planar()
    goal = np.array([0.8, 0.0, 1.1])
    pr = Problem(m, (position_goal("tip", goal),))
    q0 = np.array([0.2, 0.5, -0.3])
    J = fd_site_jacobian(m, q0, "tip")[:3]
    e = goal - _tip(m, q0)
    st = lecture.section(pr, q0, "transpose")
    np.testing.assert_allclose(st.theta_star, J.T @ e, atol=1e-7)
    assert st.c_linear == pytest.approx(float(e @ J @ J.T @ e) / float(np.sum((J @ J.T @ e) ** 2)), rel=1e-6)
    sn = lecture.section(pr, q0, "newton")
    np.testing.assert_allclose(J @ sn.theta_star, e, atol=1e-7)  # reaches e exactly (linearly)
    null = np.linalg.svd(J[[0, 2]])[2][-1]  # the self-motion direction
    assert abs(float(null @ sn.theta_star)) < 1e-8  # the pseudo-inverse adds none of it


def test_singular_jacobian_drops_the_lost_direction() -> None:
    m = presets.two_link_arm()
    pr = Problem(m, (position_goal("tip", [0.0, 0.0, 2.5]),))  # straight up, out of reach
    s = lecture.section(pr, np.zeros(2))
    assert s.rank == 1 and s.sigma[-1] < 1e-9
    assert np.all(np.isfinite(s.theta_star)) and np.allclose(s.theta_star, 0.0)  # e ⟂ range(J)
    assert np.allclose(s.error, 0.5)  # nothing to gain along the line
    pr2 = Problem(m, (position_goal("tip", [0.3, 0.0, 2.0]),))
    s2 = lecture.section(pr2, np.zeros(2))
    assert s2.rank == 1 and np.linalg.norm(s2.theta_star) < 1.0  # finite, no 1/σ blow-up


def test_section_errors_name_the_fix() -> None:
    pr = Problem(presets.two_link_arm(), (position_goal("tip", [1.0, 0.0, 1.0]),))
    with pytest.raises(InputError, match="newton, transpose"):
        lecture.section(pr, np.zeros(2), "gauss")
    with pytest.raises(InputError, match="c_range"):
        lecture.section(pr, np.zeros(2), c_range=(1.0, 0.0))
    with pytest.raises(InputError, match="one configuration"):
        lecture.section(pr, np.zeros((3, 2)))


# -- naive concatenation of local Jacobians -----------------------------------------------------------
def test_naive_columns_are_the_local_derivatives_and_compose_to_the_world_jacobian() -> None:
    m = presets.panda()
    rng = np.random.default_rng(3)
    q = m.clip_to_limits(m.rest + rng.normal(0, 0.6, m.nq))
    nj = lecture.naive_jacobian(m, q, "flange")
    np.testing.assert_allclose(nj.world, fd_site_jacobian(m, q, "flange")[:3], atol=1e-7)
    for k in range(m.nq):
        j = int(m.dof_joint[k])

        def local(x, j=j):  # p seen from joint j's frame before its motion (frame re-evaluated at x)
            kin = forward_kinematics(m, x)
            T = lecture.joint_frames(m, kin)[j]
            return (invert_transform(T) @ np.append(_tip(m, x, "flange"), 1.0))[:3]

        np.testing.assert_allclose(nj.naive[:, k], _fd(local, q, k), atol=1e-7)
        np.testing.assert_allclose(nj.frames[k] @ nj.naive[:, k], nj.world[:, k], atol=1e-12)
    np.testing.assert_allclose(nj.column_error, np.linalg.norm(nj.naive - nj.world, axis=0))
    assert nj.error == pytest.approx(float(np.linalg.norm(nj.naive - nj.world)))
    assert nj.relative_error > 0.1  # a real arm's naive concatenation is badly wrong


def test_naive_planar_arm_closed_form() -> None:
    m = presets.three_link_planar()
    q = np.array([0.7, -0.4, 1.2])
    nj = lecture.naive_jacobian(m, q, "tip")
    for k in range(3):
        turn = float(q[:k].sum())  # column k lives in a frame turned by θ₁ + … + θ_{k}
        np.testing.assert_allclose(nj.naive[:, k], rot_y(-turn) @ nj.world[:, k], atol=1e-12)
        want = 2 * abs(np.sin(turn / 2)) * np.linalg.norm(nj.world[:, k])
        assert nj.column_error[k] == pytest.approx(want, abs=1e-12)
    assert nj.column_error[0] == 0.0
    assert lecture.naive_jacobian(m, np.array([0.0, 0.0, 0.0]), "tip").error == pytest.approx(0.0, abs=1e-15)


def test_the_naive_newton_step_misses_the_error() -> None:
    m = presets.two_link_arm()
    q = np.array([0.7, 0.9])
    nj = lecture.naive_jacobian(m, q, "tip")
    e = np.array([0.1, 0.0, -0.05])
    dq, dq_naive, moved = nj.newton_steps(e)
    J2 = fd_site_jacobian(m, q, "tip")[[0, 2]]
    np.testing.assert_allclose(dq, np.linalg.solve(J2, e[[0, 2]]), atol=1e-7)  # the true step reaches e
    np.testing.assert_allclose(dq_naive, np.linalg.solve(nj.naive[[0, 2]], e[[0, 2]]), atol=1e-9)
    np.testing.assert_allclose(moved, fd_site_jacobian(m, q, "tip")[:3] @ dq_naive, atol=1e-7)
    assert np.linalg.norm(moved - e) > 0.2 * np.linalg.norm(e)  # the naive step goes elsewhere


# -- ball joint: small rotation vs exact -----------------------------------------------------------------
@pytest.mark.parametrize("joint", ["upper_arm", "wrist"])
@pytest.mark.parametrize("angle", [0.0, 0.4, 1.3, 2.6])
def test_ball_exact_is_the_derivative_small_is_the_left_update(joint: str, angle: float) -> None:
    m = presets.ball_arm()
    rng = np.random.default_rng(int(angle * 10) + len(joint))
    q = rng.normal(0, 0.5, m.nq)
    q[3] = -0.8
    sl = m.joint_slice(joint)
    axis = rng.normal(size=3)
    q[sl] = angle * axis / np.linalg.norm(axis)
    bj = lecture.ball_jacobian(m, q, "palm", joint)
    assert bj.dofs == sl and bj.angle == pytest.approx(angle)
    for k in range(3):
        np.testing.assert_allclose(
            bj.exact[:, k], _fd(lambda x: _tip(m, x, "palm"), q, sl.start + k), atol=1e-7
        )
    # the small-rotation form is the exact derivative of the *left* update R_j exp([δ]) exp([r])
    kin = forward_kinematics(m, q)
    Rj = lecture.joint_frames(m, kin)[m.joint_index(joint), :3, :3]
    o = kin.T_world_frame[m.joint_index(joint), :3, 3]

    def left(d):
        return o + Rj @ exp_so3(d) @ Rj.T @ bj.lever

    for k in range(3):
        np.testing.assert_allclose(bj.small[:, k], _fd(left, np.zeros(3), k), atol=1e-7)
    if angle == 0.0:
        assert bj.error < 1e-12
    else:
        assert bj.relative_error > 0.1 * angle  # they part as |r| grows


def test_ball_gap_grows_with_the_angle() -> None:
    m = presets.ball_arm()
    q = np.zeros(m.nq)
    q[3] = -1.0
    angles = np.linspace(0.0, 2.5, 11)
    gap = lecture.ball_jacobian_gap(m, q, "palm", angles, axis=(0.3, 1.0, 0.2))
    assert gap[0] < 1e-12
    assert np.all(np.diff(gap) > 0)
    # near the identity J_l(r) − I ≈ ½[r]: the relative gap is first order in |r|, at most ≈ |r|/2
    assert 0.25 * angles[1] < gap[1] < 0.55 * angles[1]


def test_ball_errors_list_the_ball_joints() -> None:
    with pytest.raises(InputError, match="no ball joint"):
        lecture.ball_jacobian(presets.two_link_arm(), np.zeros(2), "tip")
    m = presets.ball_arm()
    with pytest.raises(InputError, match="'upper_arm', 'wrist'"):
        lecture.ball_jacobian(m, np.zeros(m.nq), "palm", "elbow")
