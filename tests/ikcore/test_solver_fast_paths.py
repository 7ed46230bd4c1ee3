"""The fast paths behind the solvers: generated chain code, the one-problem LM loop (run1) and the
struct-of-arrays batched LM — each checked against the general code it replaces."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ikcore as ik
from ikcore import presets
from ikcore.kinematics.chain import serial_chain as chain_code
from ikcore.model_builder import ModelBuilder
from ikcore.problem import GoalKind, Problem, Status, orientation_goal, pose_goal, position_goal
from ikcore.solvers import LMParams, solve, solve_batch
from ikcore.solvers._lmkernel import run_batch
from ikcore.solvers.jacobian import LMMethod
from ikcore.solvers.loop import Context, Method, _init, iterate

from .oracles import single_goal_error, single_goal_jacobian

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def _mixed_chain() -> ik.Model:
    """Revolute joints on tilted axes, a prismatic joint, a fixed joint and a side branch."""
    b = ModelBuilder("mixed")
    b.add_body("a", None, "revolute", axis=(0, 0, 1), lower=-2, upper=2)
    b.add_body(
        "b",
        "a",
        "revolute",
        axis=(0.3, 1, 0.2),
        origin=(0.1, 0.0, 0.4),
        rpy=(0.2, 0.0, 0.4),
        lower=-2,
        upper=2,
    )
    b.add_body("side", "a", "revolute", axis=(1, 0, 0), origin=(0.0, 0.2, 0.1))
    b.add_body("c", "b", "prismatic", axis=(1, 0, 0.5), origin=(0.3, 0.05, 0.0), lower=0, upper=0.4)
    b.add_body("d", "c", "fixed", origin=(0.0, 0.0, 0.2), rpy=(0.0, 0.5, 0.0))
    b.add_body("e", "d", "revolute", axis=(0, 1, 0), origin=(0.25, 0.0, 0.0), lower=-3, upper=3)
    b.add_site("tip", "e", position=(0.15, 0.02, -0.03))
    return b.build()


MODELS = {
    "panda": presets.panda,
    "ur5": presets.ur5,
    "two_link": presets.two_link_arm,
    "ten": lambda: presets.planar_chain(10),
    "telescoping": presets.telescoping_arm,
    "mixed": _mixed_chain,
}


@pytest.mark.parametrize("name", sorted(MODELS))
def test_the_chain_matches_the_kinematics(name: str) -> None:
    """The compiled pose + Jacobian (a batch and one configuration) and the generated position
    code, against the tree kinematics."""
    m = MODELS[name]()
    code = chain_code(m, 0)
    assert code is not None
    Q = m.random_q(np.random.default_rng(7), 64)
    kin = ik.forward_kinematics(m, Q)
    T = ik.site_transforms(m, kin, [0])[:, 0]
    J = ik.site_jacobians(m, kin, [0])[:, 0]
    Tb, Jb = code.evaluate(Q)
    np.testing.assert_allclose(Tb, T, atol=1e-12)
    np.testing.assert_allclose(Jb, J, atol=1e-12)
    for q, t, j in zip(Q[:8], T[:8], J[:8], strict=True):
        Tf, Jf = code.evaluate(q[None])
        np.testing.assert_allclose(Tf[0], t, atol=1e-12)
        np.testing.assert_allclose(Jf[0], j, atol=1e-12)
    np.testing.assert_allclose(code.positions(Q), T[:, :3, 3], atol=1e-12)


def test_generated_code_folds_constants() -> None:
    # the Panda's DH twists are 0 / ±90°: their cos(π/2) = 6.1e-17 becomes an exact 0
    code = chain_code(presets.panda(), 0)
    assert code is not None
    assert "def position(" in code.source and "6.123" not in code.source


def test_no_code_for_ball_joints() -> None:
    assert chain_code(presets.ball_arm(), 0) is None


@pytest.mark.parametrize("kind", [GoalKind.POSITION, GoalKind.ORIENTATION, GoalKind.POSE])
def test_the_evaluator_matches_the_tree_kinematics_for_one_configuration_and_a_batch(kind: GoalKind) -> None:
    """The evaluator's chain path (the LM kernel's own evaluation) against the plain reference
    (the tree kinematics and numpy's log), one configuration at a time and as one batch:
    random poses, plus poses whose rotation still to go is near π, within 1e-3 of it (the log
    map's other branch), small (< 1e-4 rad) and zero."""
    m = presets.panda()
    rng = np.random.default_rng(3)
    Tt = ik.site_transforms(m, ik.forward_kinematics(m, m.random_q(rng, 1)), [0])[0, 0]
    site = m.site_names[0]
    goal = {
        GoalKind.POSITION: position_goal(site, Tt[:3, 3]),
        GoalKind.ORIENTATION: orientation_goal(site, Tt[:3, :3]),
        GoalKind.POSE: pose_goal(site, Tt),
    }[kind]
    ctx = Context.make(Problem(m, (goal,)), LMParams())
    ev = ctx.ev
    q_goal = m.random_q(np.random.default_rng(3), 1)[0]  # the configuration the target came from
    near = [q_goal + np.eye(7)[6] * a for a in (np.pi - 2e-3, np.pi - 5e-4, 3e-5, 0.0)]
    Q = np.array([*m.random_q(rng, 20), *near])
    target = {GoalKind.POSITION: Tt[:3, 3], GoalKind.ORIENTATION: Tt[:3, :3]}.get(kind, Tt)
    e_ref = single_goal_error(m, Q, 0, kind, target)
    J_ref = single_goal_jacobian(m, Q, 0, kind)
    for i, q in enumerate(Q):
        e, J = ev(q[None])
        np.testing.assert_allclose(e[0], e_ref[i], atol=1e-12)
        np.testing.assert_allclose(J[0], J_ref[i], atol=1e-12)
        np.testing.assert_allclose(ev.error(q[None])[0], e_ref[i], atol=1e-12)
    e, J = ev(Q)
    np.testing.assert_allclose(e, e_ref, atol=1e-12)
    np.testing.assert_allclose(J, J_ref, atol=1e-12)
    res = ev.residuals(e)  # (B, 2): |position rows|, |angle rows|
    lin = {GoalKind.POSITION: e_ref, GoalKind.ORIENTATION: e_ref[:, :0]}.get(kind, e_ref[:, :3])
    ang = {GoalKind.POSITION: e_ref[:, :0], GoalKind.ORIENTATION: e_ref}.get(kind, e_ref[:, 3:])
    np.testing.assert_allclose(res[:, 0], np.linalg.norm(lin, axis=1), atol=1e-12)
    np.testing.assert_allclose(res[:, 1], np.linalg.norm(ang, axis=1), atol=1e-12)


def test_no_second_coding_of_the_chain_goal_error() -> None:
    """The chain goal's error is the kernel's: the evaluator keeps no error formula of its own
    (a float one for one configuration, a numpy one for a batch) beside it."""
    from ikcore.solvers import evaluate

    for name in ("eval_flat", "_single_error", "_single_jac", "_eval_one"):
        assert not hasattr(evaluate.Evaluator, name), name
    assert not hasattr(evaluate, "_CODE_MAX_NQ")


def test_run1_iteration_equals_the_batched_iteration() -> None:
    """One LM iteration through run1 and through the generic batched propose/accept code."""
    m = presets.panda()
    rng = np.random.default_rng(11)
    T = ik.site_transforms(m, ik.forward_kinematics(m, m.random_q(rng, 30)), [0])[:, 0]
    method = LMMethod()
    checked = 0
    for t in T:
        pr = Problem(m, (pose_goal(m.site_names[0], t),))
        ctx = Context.make(pr, LMParams())
        W = _init(ctx, method, READY[None].copy(), None)
        for _ in range(6):  # a few iterations in, limits get touched (the active set)
            fast = method.run1(ctx, W, 0, None, once=True)
            # the generic path: hide run1/iterate1 by calling the batched code on a batch of 2
            slow = iterate(ctx, method, W.take(np.array([0, 0])))
            np.testing.assert_allclose(fast.q[0], slow.q[0], atol=1e-12)
            np.testing.assert_allclose(fast.E[0], slow.E[0], rtol=1e-9, atol=1e-15)
            assert fast.memory.mu[0] == slow.memory.mu[0] and fast.stall[0] == slow.stall[0]
            W = fast
            checked += 1
    assert checked == 180


def test_solve1_gives_the_same_result_as_the_work_dict_path(monkeypatch: pytest.MonkeyPatch) -> None:
    """A single solve through LMMethod.solve1 (no iteration states while it goes well) against the same
    solve with solve1 hidden (_init, check, run1): reachable, unreachable and limit-stalled
    targets, a start outside the limits and a start already within tolerance."""
    m = presets.panda()
    rng = np.random.default_rng(31)
    Q = m.random_q(rng, 40)
    T = ik.site_transforms(m, ik.forward_kinematics(m, Q), [0])[:, 0]
    far = T[:5].copy()
    far[:, :3, 3] *= 3.0  # beyond the arm's reach
    starts = [READY, m.upper + 0.3, Q[7]]  # the last one solves target 7 before any iteration
    cases = [(t, q0) for t in np.concatenate([T, far]) for q0 in starts[:2]] + [(T[7], Q[7])]

    def run() -> list:
        out = []
        for k, (t, q0) in enumerate(cases):
            # every third one traced (the viewer's solves): the same trace either way
            r = solve(
                Problem(m, (pose_goal(m.site_names[0], t),)),
                q0,
                LMParams(auto_restarts=False),
                trace=k % 3 == 0,
            )
            out.append(r)
        return out

    fast = run()
    monkeypatch.setattr(LMMethod, "solve1", Method.solve1)  # the base's: not applicable
    slow = run()
    statuses = set()
    for a, b in zip(fast, slow, strict=True):
        assert a.status is b.status and a.iterations == b.iterations
        np.testing.assert_allclose(a.q, b.q, atol=1e-12)
        assert math.isclose(a.position_error, b.position_error, rel_tol=1e-9, abs_tol=1e-15)
        np.testing.assert_array_equal(a.active_limits, b.active_limits)
        assert (a.trace is None) == (b.trace is None)
        if a.trace is not None:
            assert len(a.trace.error) == len(b.trace.error) == a.iterations + 1
            for f in ("error", "q", "step", "damping", "singular_values"):
                np.testing.assert_allclose(getattr(a.trace, f), getattr(b.trace, f), atol=1e-12, err_msg=f)
        statuses.add(a.status)
    assert {Status.CONVERGED, Status.UNREACHABLE} <= statuses
    assert fast[-1].iterations == 0 and fast[-1].status is Status.CONVERGED


def test_struct_of_arrays_batch_matches_single_solves() -> None:
    m = presets.panda()
    rng = np.random.default_rng(21)
    B = 96  # ≥ 64: the struct-of-arrays path, with the handover to run1 for the last ones
    T = ik.site_transforms(m, ik.forward_kinematics(m, m.random_q(rng, B)), [0])[:, 0]
    pr = Problem(m, (pose_goal(m.site_names[0], T[0]),))
    br = solve_batch(pr, np.tile(READY, (B, 1)), T, LMParams(auto_restarts=False))
    agree = 0
    for i in range(B):
        r = solve(pr.with_goals((pr.goals[0].with_target(T[i]),)), READY, LMParams(auto_restarts=False))
        agree += bool(np.allclose(br.q[i], r.q, atol=1e-6)) and br.status[i] is r.status
    assert agree >= 0.95 * B  # rounding differs between layouts; a marginal accept may flip
    # every "converged" is true when re-checked through the general kinematics
    Tq = ik.site_transforms(m, ik.forward_kinematics(m, br.q), [0])[:, 0]
    dp = np.linalg.norm(Tq[:, :3, 3] - T[:, :3, 3], axis=1)
    ok = br.status == Status.CONVERGED
    assert ok.sum() >= 0.75 * B
    assert np.all(dp[ok] <= 1e-4)
    assert np.all(m.within_limits(br.q))


def test_struct_of_arrays_batch_is_honest_about_unreachable_targets() -> None:
    m = presets.panda()
    far = np.eye(4)
    far[:3, 3] = [3.0, 0.0, 0.5]  # outside the reach sphere
    rng = np.random.default_rng(5)
    Q = m.random_q(rng, 80)
    T = ik.site_transforms(m, ik.forward_kinematics(m, Q), [0])[:, 0]
    T[::4] = far
    pr = Problem(m, (pose_goal(m.site_names[0], T[0]),))
    br = solve_batch(pr, np.tile(READY, (80, 1)), T, LMParams())
    assert not any(s is Status.CONVERGED for s in br.status[::4])
    assert np.all(np.isfinite(br.q)) and np.all(m.within_limits(br.q))


def test_struct_of_arrays_handles_degenerate_input() -> None:
    m = presets.two_link_arm()
    rng = np.random.default_rng(1)
    B = 70
    T = rng.uniform(-3, 3, (B, 3))
    T[:5] = 0.0  # the shoulder: a singular Jacobian everywhere the arm folds
    pr = Problem(m, (position_goal(m.site_names[0], T[0]),))
    ctx = Context.make(pr, LMParams(), T)
    W = run_batch(ctx, np.zeros((B, 2)), np.arange(B), 200, None)
    assert W is not None
    for k in ("q", "e", "J", "E", "res"):
        assert np.all(np.isfinite(getattr(W, k))), k
    br = solve_batch(pr, np.zeros((B, 2)), T, LMParams())
    assert np.all(np.isfinite(br.q))


def test_first_restart_sends_joints_stuck_on_a_limit_the_long_way_round() -> None:
    from ikcore.solvers.drivers import _wrapped_seed

    m = presets.panda()
    ctx = Context.make(Problem(m, (pose_goal(m.site_names[0], np.eye(4)),)), LMParams(auto_restarts=False))
    q = READY.copy()
    q[6] = m.upper[6]  # the flange joint (range 5.8 rad > π) on its upper limit
    q[3] = m.upper[3]  # the elbow (range 3.0 rad < π) on its limit: left alone
    S, moved = _wrapped_seed(ctx, q[None])
    assert moved[0]
    assert S[0, 6] == m.lower[6] and S[0, 3] == q[3]
    np.testing.assert_array_equal(S[0, :3], q[:3])
    _, moved = _wrapped_seed(ctx, READY[None])
    assert not moved[0]
    # on the real failure mode: plain LM stalls with the flange joint on a limit; one restart
    # (the long way round) rescues at least a third of those targets
    rng = np.random.default_rng(1)
    T = ik.site_transforms(m, ik.forward_kinematics(m, m.random_q(rng, 150)), [0])[:, 0]
    stuck = rescued = 0
    for t in T:
        pr = Problem(m, (pose_goal(m.site_names[0], t),))
        r = solve(pr, READY, LMParams(auto_restarts=False))
        if r.status.ok or not r.active_limits[6]:
            continue
        stuck += 1
        r1 = solve(pr, READY, LMParams(restarts=1))
        rescued += r1.status is Status.CONVERGED
        assert "restart" in r1.message
        # the restart started from exactly the wrapped answer, with the restart budget
        S, moved = _wrapped_seed(ctx, r.q[None])
        assert moved[0]
        direct = solve(
            Problem(m, pr.goals, max_iterations=LMParams(auto_restarts=False).attempt_iterations),
            S[0],
            LMParams(auto_restarts=False),
        )
        if direct.status is Status.CONVERGED:
            np.testing.assert_allclose(r1.q, direct.q, atol=1e-9)
    assert stuck >= 5 and rescued >= stuck / 3


def test_models_with_generated_code_still_pickle() -> None:
    """A model crosses to a user solver's worker process; its caches must not stop that."""
    import pickle

    m = presets.panda()
    solve(Problem(m, (pose_goal(m.site_names[0], np.eye(4)),)), READY, LMParams())  # fills caches
    assert chain_code(m, 0) is not None
    m2 = pickle.loads(pickle.dumps(m))
    q = READY + 0.1
    T1, J1 = chain_code(m, 0).evaluate(q[None])
    T2, J2 = chain_code(m2, 0).evaluate(q[None])
    np.testing.assert_array_equal(T1, T2)
    np.testing.assert_array_equal(J1, J2)
