"""CCD vectorised over a batch: equal to one-by-one solves, each element on its own target, in limits."""

from __future__ import annotations

import numpy as np
import pytest

import ikcore as ik
from ikcore import presets
from ikcore.model import JointKind
from ikcore.problem import Goal, Problem, orientation_goal, pose_goal, position_goal
from ikcore.solvers import CCDParams, solve
from ikcore.solvers.ccd import CCDMethod
from ikcore.solvers.drivers import batch_solve
from ikcore.solvers.loop import Context, _init

from .multigoal_models import cart_two_arms, site_pose

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def _site_targets(model: ik.Model, n: int, seed: int, kind: str) -> np.ndarray:
    """Targets of site 0 at random in-limit configurations: (n, 3), (n, 3, 3) or (n, 4, 4)."""
    Q = model.random_q(np.random.default_rng(seed), n)
    T = ik.site_transforms(model, ik.forward_kinematics(model, Q), [0])[:, 0]
    return {"position": T[:, :3, 3], "orientation": T[:, :3, :3], "pose": T}[kind]


def _goal(model: ik.Model, kind: str, target: np.ndarray) -> Goal:
    make = {"position": position_goal, "orientation": orientation_goal, "pose": pose_goal}[kind]
    return make(model.site_names[0], target)


CASES = [
    ("two_link", presets.two_link_arm, "position"),
    ("planar_chain_10", lambda: presets.planar_chain(10), "position"),
    ("panda", presets.panda, "position"),
    ("panda", presets.panda, "pose"),
    ("ball_arm", presets.ball_arm, "position"),
    ("ball_arm", presets.ball_arm, "pose"),
    ("ball_arm", presets.ball_arm, "orientation"),
    ("telescoping_arm", presets.telescoping_arm, "position"),
]


@pytest.mark.parametrize(("name", "build", "kind"), CASES, ids=[f"{c[0]}-{c[2]}" for c in CASES])
def test_batch_equals_one_by_one(name: str, build, kind: str) -> None:
    m = build()
    B = 20
    T = _site_targets(m, B, 7, kind)
    Q0 = m.random_q(np.random.default_rng(8), B)
    problem = Problem(m, (_goal(m, kind, T[0]),))
    p = CCDParams(time_budget=0.0)  # a wall-time budget would make the comparison machine-dependent
    br = batch_solve(problem, CCDMethod(), Q0, T, p)
    assert br.q.shape == (B, m.nq) and br.solver == "ccd"
    for i in range(B):
        r = solve(problem.with_goals((_goal(m, kind, T[i]),)), Q0[i], p)
        np.testing.assert_allclose(br.q[i], r.q, atol=1e-10, rtol=0, err_msg=f"{name} element {i}")
        assert br.status[i] is r.status, (name, i, br.status[i], r.status)
        assert br.iterations[i] == r.iterations, (name, i)
    # the batch is not trivially solved (the comparison would then prove little)
    assert br.converged.sum() > 0 and br.iterations.sum() > 2 * B


def test_batch_with_shared_goals_equals_one_by_one() -> None:
    """Two position goals on a tree whose prismatic root moves both (no per-element targets)."""
    m = cart_two_arms()
    rng = np.random.default_rng(3)
    qt = m.random_q(rng, None)
    goals = tuple(position_goal(s, site_pose(m, qt, s)[:3, 3]) for s in ("l_tip", "r_tip"))
    problem = Problem(m, goals)
    Q0 = m.random_q(rng, 12)
    p = CCDParams(time_budget=0.0)  # deterministic: no wall-time budget
    br = batch_solve(problem, CCDMethod(), Q0, None, p)
    for i in range(Q0.shape[0]):
        r = solve(problem, Q0[i], p)
        np.testing.assert_allclose(br.q[i], r.q, atol=1e-10, rtol=0)
        assert br.status[i] is r.status and br.iterations[i] == r.iterations
    assert br.converged.sum() >= 6


# measured with these seeds: panda 0.915 (183 / 200), planar_chain(10) 1.0
@pytest.mark.parametrize(
    ("build", "q0", "min_rate"),
    [(presets.panda, READY, 0.88), (lambda: presets.planar_chain(10), None, 0.97)],
    ids=["panda", "planar_chain_10"],
)
def test_each_element_reaches_its_own_target(build, q0, min_rate: float) -> None:
    m = build()
    B = 200
    T = _site_targets(m, B, 100, "position")
    problem = Problem(m, (position_goal(m.site_names[0], T[0]),))
    Q0 = np.tile(m.rest if q0 is None else q0, (B, 1))
    br = batch_solve(problem, CCDMethod(), Q0, T, CCDParams())
    tip = ik.site_positions(m, ik.forward_kinematics(m, br.q), [0])[:, 0]
    dist = np.linalg.norm(tip - T, axis=1)
    ok = br.converged
    assert ok.mean() >= min_rate, ok.mean()
    assert np.all(dist[ok] <= problem.tol_position), dist[ok].max()
    np.testing.assert_allclose(br.position_error, dist, atol=1e-12)
    # the targets are spread out: reaching its own target means not reaching the first one's
    assert np.mean(np.linalg.norm(tip[ok] - T[0], axis=1) > 10 * problem.tol_position) > 0.9


@pytest.mark.parametrize(
    ("build", "kind"),
    [(presets.panda, "pose"), (presets.ball_arm, "pose"), (presets.telescoping_arm, "position")],
    ids=["panda", "ball_arm", "telescoping_arm"],
)
def test_sweeps_keep_the_batch_within_limits(build, kind: str) -> None:
    """Every sweep's proposal (before the loop's own clipping) and every answer respect the limits;
    half the targets are out of reach, so the arms press against their limits."""
    m = build()
    B = 64
    T = _site_targets(m, B, 21, kind)
    far = np.arange(B) % 2 == 0
    p = T[far] if kind == "position" else T[far, :3, 3]
    p = 10.0 * p / np.linalg.norm(p, axis=1, keepdims=True)  # 10 m out: beyond every arm's reach
    if kind == "position":
        T[far] = p
    else:
        T[far, :3, 3] = p
    problem = Problem(m, (_goal(m, kind, T[0]),))
    params = CCDParams()
    ctx = Context.make(problem, params, T)
    method = CCDMethod()
    rows = np.arange(B)
    Q = m.random_q(np.random.default_rng(22), B)
    site = [m.site_index(m.site_names[0])]
    tgt_p = T if kind == "position" else T[:, :3, 3]
    err = np.linalg.norm(ik.site_positions(m, ik.forward_kinematics(m, Q), site)[:, 0] - tgt_p, axis=1)
    on_limit = np.zeros(B, dtype=bool)
    for _ in range(30):
        dq, _lam = method.propose(ctx, _init(ctx, method, Q, rows))
        Q = Q + dq
        assert np.all(Q >= m.lower - 1e-12) and np.all(Q <= m.upper + 1e-12)
        on_limit |= np.any((Q <= m.lower + 1e-9) | (Q >= m.upper - 1e-9), axis=1)
        if kind == "position":
            # each joint moves to its exact optimum: a sweep never increases the position error
            e2 = np.linalg.norm(ik.site_positions(m, ik.forward_kinematics(m, Q), site)[:, 0] - tgt_p, axis=1)
            assert np.all(e2 <= err + 1e-12)
            err = e2
    assert on_limit[far].mean() > 0.5  # the limits were actually engaged
    br = batch_solve(problem, method, m.random_q(np.random.default_rng(23), B), T, params)
    assert np.all(br.within_limits)
    assert np.all(br.q >= m.lower - 1e-12) and np.all(br.q <= m.upper + 1e-12)
    assert not br.converged[far].any() and br.converged[~far].any()


def _ccd_objective(m: ik.Model, Q: np.ndarray, T: np.ndarray, w_ori: float) -> np.ndarray:
    """What a sweep minimises, per element: |p − t|² + w_ori Σ_c |u_c − v_c|² (pose targets T)."""
    S = ik.site_transforms(m, ik.forward_kinematics(m, Q), [0])[:, 0]
    dp = S[:, :3, 3] - T[:, :3, 3]
    dR = S[:, :3, :3] - T[:, :3, :3]
    return np.einsum("bi,bi->b", dp, dp) + w_ori * np.einsum("bij,bij->b", dR, dR)


@pytest.mark.parametrize("build", [presets.panda, presets.ball_arm], ids=["panda", "ball_arm"])
def test_the_root_joint_ends_a_sweep_at_its_exact_optimum(build) -> None:
    """The root is visited last, so after a sweep no change of the root joint alone may lower the
    objective (where neither the step bound nor a limit binds); a sweep never raises it."""
    m = build()
    B = 40
    T = _site_targets(m, B, 31, "pose")
    problem = Problem(m, (pose_goal(m.site_names[0], T[0]),))
    params = CCDParams()
    ctx = Context.make(problem, params, T)
    Q = m.random_q(np.random.default_rng(32), B)
    dq, _ = CCDMethod().propose(ctx, _init(ctx, CCDMethod(), Q, np.arange(B)))
    Qn = Q + dq
    w = params.orientation_weight
    f0, f1 = _ccd_objective(m, Q, T, w), _ccd_objective(m, Qn, T, w)
    assert np.all(f1 <= f0 + 1e-12)
    root = m.joint_slice(0)
    # elements where no bound binds the root: every entry inside its limits (a ball is clipped
    # per entry), and a pin's change below max_joint_step
    free = np.all((Qn[:, root] > m.lower[root] + 1e-6) & (Qn[:, root] < m.upper[root] - 1e-6), axis=1)
    if int(m.joint_kind[0]) == int(JointKind.REVOLUTE):
        free &= np.abs(dq[:, root.start]) < params.max_joint_step - 1e-6
    assert free.sum() >= B // 2
    for k in range(root.start, root.stop):
        for h in (1e-4, -1e-4):
            Qh = Qn.copy()
            Qh[:, k] += h
            fh = _ccd_objective(m, Qh, T, w)
            assert np.all(fh[free] >= f1[free] - 1e-12), (k, h, (f1 - fh)[free].max())
