"""Smoothness over time (issue 4): tracking with a velocity bound, and spline control points."""

from __future__ import annotations

import numpy as np
import pytest

from ikcore import chain, forward_kinematics, presets
from ikcore.errors import InputError
from ikcore.kinematics import site_positions, site_transforms
from ikcore.problem import Problem, Status, foot_plant, orientation_goal, position_goal
from ikcore.trajectory import (
    SplineParams,
    TrackParams,
    bspline_basis,
    curve_points,
    fit_spline,
    spline_errors,
    track,
)

from .multigoal_models import site_pose


def _tip(model, q):
    return site_positions(model, forward_kinematics(model, q))[0]


def test_bspline_basis_partition_endpoints_smoothness() -> None:
    s = np.linspace(0, 1, 401)
    B = bspline_basis(7, s)
    assert B.shape == (401, 7)
    np.testing.assert_allclose(B.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(B >= -1e-15)
    np.testing.assert_allclose(B[0], np.eye(7)[0], atol=1e-12)  # q(0) = c_0
    np.testing.assert_allclose(B[-1], np.eye(7)[-1], atol=1e-12)  # q(1) = c_{K-1}
    # C²: second differences of a cubic spline shrink like h² (no kinks)
    d2 = np.abs(np.diff(B, 2, axis=0)).max()
    assert d2 < 300 * (s[1] - s[0]) ** 2  # a kink would give O(h) ≈ 1e-2
    with pytest.raises(InputError):
        bspline_basis(3, s)


def test_spline_chain_rule_jacobian_matches_finite_differences() -> None:
    arm = presets.ball_arm()
    rng = np.random.default_rng(0)
    samples = [
        (position_goal("palm", [0.3, 0.1, 0.9]), orientation_goal("palm", np.eye(3), priority=2)),
        (position_goal("palm", [0.2, -0.2, 1.0]), orientation_goal("palm", np.eye(3), priority=2)),
    ]
    p = Problem(arm, samples[0])
    C = arm.rest + rng.uniform(-0.5, 0.5, (5, arm.nq))
    _, J = spline_errors(p, samples, C, times=[0.3, 0.8])
    assert J.shape == (2, 6, 5, arm.nq)
    h = 1e-6
    for k in range(5):
        for j in range(arm.nq):
            Cp, Cm = C.copy(), C.copy()
            Cp[k, j] += h
            Cm[k, j] -= h
            d = (
                spline_errors(p, samples, Cp, times=[0.3, 0.8])[0]
                - spline_errors(p, samples, Cm, times=[0.3, 0.8])[0]
            ) / (2 * h)
            # e = desired − current, J = d(current)/dc, so de/dc = −J. Position rows exactly;
            # (orientation rows: d log(R_t Rᵀ) equals the geometric J_ω only up to O(|e|))
            np.testing.assert_allclose(-d[:, :3], J[:, :3, k, j], atol=1e-6)
    # orientation rows: the chain rule's structure, ∂e_t/∂c_k = B_k(s_t) J_t(q(s_t))
    from ikcore.goals import GoalStack

    B = bspline_basis(5, [0.3, 0.8])
    for t in range(2):
        _, Jt = GoalStack(arm, samples[t]).evaluate(B[t] @ C)
        for k in range(5):
            np.testing.assert_allclose(J[t, :, k, :], B[t, k] * Jt, atol=1e-12)


def test_fit_spline_meets_keyframes_within_limits_and_smoothly() -> None:
    arm = presets.ball_arm()
    rng = np.random.default_rng(4)
    keys = [arm.clip_to_limits(arm.rest + rng.uniform(-0.8, 0.8, arm.nq)) for _ in range(3)]
    samples = [(position_goal("palm", _tip(arm, q)),) for q in keys]
    q0 = arm.rest.copy()
    res = fit_spline(Problem(arm, samples[0]), samples, q0, SplineParams(n_control=7))
    assert res.status is Status.CONVERGED, res.message
    assert all(r.met for row in res.reports for r in row)
    for q, (g,) in zip(res.sample_q, samples, strict=True):
        assert np.linalg.norm(_tip(arm, q) - g.target) <= 1e-4
    traj = res.trajectory
    np.testing.assert_allclose(traj.q[0], q0, atol=1e-12)  # fix_start
    assert np.all(arm.within_limits(traj.q))  # on the whole curve, not only at the samples
    assert np.all(arm.within_limits(res.control))
    # no jumps: a per-step change of a dense C² curve, bounded and close to its median
    assert res.max_step <= 4 * np.median(traj.steps)
    assert res.iterations < 100


def test_fit_spline_humanoid_keeps_feet_planted_at_every_sample() -> None:
    m = presets.humanoid()
    T = site_transforms(m, forward_kinematics(m, m.rest))
    site = {n: T[i] for i, n in enumerate(m.site_names)}
    plants = (foot_plant("l_sole", site["l_sole"]), foot_plant("r_sole", site["r_sole"]))
    hand0 = site["r_palm"][:3, 3]
    samples = [(*plants, position_goal("r_palm", hand0 + np.array([0.1, -0.05, 0.1]) * k)) for k in (1, 2, 3)]
    res = fit_spline(Problem(m, samples[0]), samples, m.rest, SplineParams(n_control=5))
    assert res.status is Status.CONVERGED, res.message
    for q in res.sample_q:
        for foot in ("l_sole", "r_sole"):
            assert np.linalg.norm(site_pose(m, q, foot)[:3, 3] - site[foot][:3, 3]) < 1e-6
    assert np.all(m.within_limits(res.trajectory.q))


def _circle_frames(arm, q0, n=80, radius=0.25):
    p0 = _tip(arm, q0)
    frames = []
    for t in range(1, n + 1):
        a = 2 * np.pi * t / n
        frames.append((position_goal("tip", p0 + radius * np.array([np.cos(a) - 1, 0.0, np.sin(a)])),))
    return frames


@pytest.mark.parametrize("target_curve", ["circle", "control_points"])
def test_track_has_bounded_per_step_change_and_no_jumps(target_curve) -> None:
    arm = chain("five", [0.35] * 5, lower=-2.0, upper=2.0)
    q0 = np.array([0.4, 0.3, 0.3, 0.3, 0.3])
    if target_curve == "circle":
        frames = _circle_frames(arm, q0)
    else:  # a target curve given by control points (x–z plane)
        p0 = _tip(arm, q0)
        ctrl = p0 + np.array([[0, 0, 0], [-0.3, 0, 0.2], [-0.5, 0, -0.2], [-0.2, 0, -0.4], [0.0, 0, -0.1]])
        goal = position_goal("tip", p0)
        frames = [(goal.with_target(pt),) for pt in curve_points(ctrl, 80)]
    p = Problem(arm, frames[0])
    v = 0.08
    r = track(p, frames, q0, TrackParams(max_joint_step=v))
    assert r.converged.all(), [x.message for x in r.results if not x.status.ok][:3]
    assert r.max_step <= v + 1e-12
    steps = r.trajectory.steps
    assert r.max_step <= 4 * np.median(steps)  # no jumps on a smooth target
    assert np.all(arm.within_limits(r.trajectory.q))


def test_track_velocity_bound_turns_a_target_jump_into_a_bounded_catch_up() -> None:
    arm = chain("five", [0.35] * 5, lower=-2.0, upper=2.0)
    q0 = np.array([0.4, 0.3, 0.3, 0.3, 0.3])
    p0 = _tip(arm, q0)
    frames = [(position_goal("tip", p0),)] * 5 + [
        (position_goal("tip", p0 + np.array([-0.6, 0, -0.3])),)
    ] * 25
    p = Problem(arm, frames[0])
    v = 0.05
    bounded = track(p, frames, q0, TrackParams(max_joint_step=v))
    free = track(p, frames, q0, TrackParams(max_joint_step=None))
    assert free.max_step > 3 * v  # the target jump makes the unbounded answer jump
    assert bounded.max_step <= v + 1e-12  # ... the bounded one never does
    ok = bounded.converged
    assert not ok[5]  # the jump frame is honestly reported unmet while catching up
    assert ok[-1]  # ... and reached later
    assert bounded.results[5].goals[0].reason  # with a reason for the viewer


def test_track_does_not_mutate_and_checks_input() -> None:
    arm = chain("three", [0.5] * 3)
    q0 = np.zeros(3)
    frames = [(position_goal("tip", [0.3, 0, 1.2]),)]
    track(Problem(arm, frames[0]), frames, q0)
    assert np.array_equal(q0, np.zeros(3))
    with pytest.raises(InputError):
        TrackParams(max_joint_step=-1.0)
    with pytest.raises(InputError):
        track(Problem(arm, frames[0]), [], q0)
    with pytest.raises(InputError):  # samples with different goal structures
        fit_spline(
            Problem(arm, frames[0]),
            [frames[0], (position_goal("tip", [0, 0, 1]), position_goal("tip", [0, 0, 1]))],
            q0,
        )
