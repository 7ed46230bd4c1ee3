"""Solvers: convergence on reachable targets, analytic branches, honest verdicts, limits, batching."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import ikcore as ik
from ikcore import presets
from ikcore.errors import InputError, SolverError, UnknownNameError
from ikcore.kinematics.chain import serial_chain as chain_kernel
from ikcore.problem import Problem, Status, pose_goal, position_goal
from ikcore.solvers import (
    SOLVERS,
    CCDParams,
    DLSParams,
    FABRIKParams,
    JacobianTransposeParams,
    LMParams,
    PseudoInverseParams,
    SDLSParams,
    SolverInfo,
    SolverParams,
    ThreeLinkParams,
    TwoLinkParams,
    finish,
    get_solver,
    register_solver,
    solve,
    solve_batch,
    start,
    step,
)

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def _targets(model: ik.Model, n: int, seed: int, pose: bool = False) -> np.ndarray:
    Q = model.random_q(np.random.default_rng(seed), n)
    T = ik.site_transforms(model, ik.forward_kinematics(model, Q), [0])[:, 0]
    return T if pose else T[:, :3, 3]


def _problem(model: ik.Model, target: np.ndarray, **kw) -> Problem:
    site = model.site_names[0]
    g = pose_goal(site, target) if np.shape(target) == (4, 4) else position_goal(site, target)
    return Problem(model, (g,), **kw)


def _tip(model: ik.Model, q: np.ndarray) -> np.ndarray:
    return ik.site_positions(model, ik.forward_kinematics(model, q))[0]


def _longer(pr: Problem) -> Problem:
    return dataclasses.replace(pr, max_iterations=2000)


def _rate(model: ik.Model, params, targets, q0, **kw) -> float:
    ok = 0
    for t in targets:
        r = solve(_problem(model, t, **kw), q0, params)
        # honest status: converged <=> every goal report met <=> residuals within tolerance
        assert r.status.ok == all(g.met for g in r.goals)
        if r.status.ok:
            assert r.position_error <= 1e-4 and r.orientation_error <= 1e-3
        ok += r.status.ok
    return ok / len(targets)


# -- registry and parameters ---------------------------------------------------------------------------


def test_registry_lists_every_method_with_metadata() -> None:
    expected = {"two_link", "three_link", "transpose", "pinv", "dls", "sdls", "lm", "ccd", "fabrik"}
    assert expected <= set(SOLVERS)
    for key, info in SOLVERS.items():
        assert info.key == key and info.name and info.description
        assert issubclass(info.params_type, SolverParams)
        p = info.params_type()  # defaults are valid
        for f in dataclasses.fields(p):
            md = f.metadata
            assert md.get("help"), f"{key}.{f.name} has no help"
            if isinstance(getattr(p, f.name), str):
                assert "choices" in md
            elif not isinstance(getattr(p, f.name), bool):
                assert "min" in md and "max" in md, f"{key}.{f.name} needs a range"


def test_unknown_solver_lists_valid_names() -> None:
    with pytest.raises(UnknownNameError, match="lm"):
        get_solver("newton-raphson")
    with pytest.raises(UnknownNameError):
        solve(_problem(presets.two_link_arm(), np.array([1.0, 0, 1])), None, "nope")


def test_params_validated() -> None:
    with pytest.raises(InputError, match="damping"):
        DLSParams(damping=-1.0)
    with pytest.raises(InputError, match="jacobian"):
        LMParams(jacobian="symbolic")
    with pytest.raises(InputError, match="restarts"):
        LMParams(restarts=1.5)
    with pytest.raises(InputError):
        LMParams(max_step=float("nan"))


def test_register_user_solver_and_duplicates() -> None:
    @dataclasses.dataclass(frozen=True)
    class NoopParams(SolverParams):
        pass

    def noop(problem, q0, params, trace, rng):
        return solve(problem, q0, "lm")

    info = SolverInfo("user_noop", "Noop", "delegates to LM", NoopParams, noop, family="user")
    register_solver(info)
    try:
        r = solve(_problem(presets.two_link_arm(), np.array([1.0, 0, 1])), None, NoopParams())
        assert r.status is Status.CONVERGED
        with pytest.raises(SolverError, match="already registered"):
            register_solver(info)
        with pytest.raises(SolverError, match="single-step"):
            start(_problem(presets.two_link_arm(), np.array([1.0, 0, 1])), None, "user_noop")
    finally:
        SOLVERS.pop("user_noop")
        from ikcore import solvers

        solvers._BY_PARAMS.pop(NoopParams)


def test_solver_rejects_problems_it_cannot_take() -> None:
    panda = presets.panda()
    with pytest.raises(SolverError, match="planar chain"):
        solve(_problem(panda, np.array([0.3, 0.0, 0.5])), READY, "two_link")
    with pytest.raises(SolverError, match="pose"):
        solve(_problem(panda, np.eye(4)), READY, "fabrik")
    tele = presets.telescoping_arm()  # FABRIK moves points on rigid links: no prismatic joints
    with pytest.raises(SolverError, match="prismatic"):
        solve(_problem(tele, np.array([0.3, 0.0, 0.5])), tele.rest, "fabrik")


# -- convergence on reachable targets -------------------------------------------------------------------

ALL_ITERATIVE = [
    ("lm", LMParams(), 1.0),
    ("dls", DLSParams(), 1.0),
    ("pinv", PseudoInverseParams(), 1.0),
    ("sdls", SDLSParams(), 1.0),
    ("transpose", JacobianTransposeParams(), 0.6),
    ("ccd", CCDParams(), 0.75),
    ("fabrik", FABRIKParams(), 0.75),
]


@pytest.mark.parametrize(("key", "params", "rate"), [*ALL_ITERATIVE, ("two_link", TwoLinkParams(), 1.0)])
def test_two_link_reachable(key: str, params, rate: float) -> None:
    m = presets.two_link_arm(1.0, 0.7)
    # from the stretched (singular) rest pose; the pseudo-inverse may fold up and stall there
    assert _rate(m, params, _targets(m, 20, 1), m.rest) >= (0.85 if key == "pinv" else rate)
    assert _rate(m, params, _targets(m, 20, 21), np.array([0.4, 0.9])) >= (0.85 if key == "pinv" else rate)


@pytest.mark.parametrize(("key", "params", "rate"), ALL_ITERATIVE)
def test_ten_link_reachable(key: str, params, rate: float) -> None:
    m = presets.planar_chain(10)
    n = 8 if key == "transpose" else 15
    assert _rate(m, params, _targets(m, n, 2), m.rest) >= (rate if key != "transpose" else 0.5)


@pytest.mark.parametrize(
    ("key", "params", "rate"),
    [
        ("lm", LMParams(), 1.0),
        ("dls", DLSParams(), 1.0),
        ("pinv", PseudoInverseParams(), 1.0),
        ("sdls", SDLSParams(), 1.0),
        ("ccd", CCDParams(), 0.6),
    ],
)
def test_panda_position_reachable(key: str, params, rate: float) -> None:
    m = presets.panda()
    assert _rate(m, params, _targets(m, 12, 3), READY) >= rate


def test_panda_full_pose_lm_with_restarts_all_succeed_within_limits() -> None:
    m = presets.panda()
    T = _targets(m, 30, 4, pose=True)
    params = LMParams(restarts=20)
    for t in T:
        r = solve(_problem(m, t), READY, params)
        assert r.status is Status.CONVERGED, r
        assert m.within_limits(r.q)
        assert r.position_error <= 1e-4 and r.orientation_error <= 1e-3


@pytest.mark.parametrize(("key", "params"), [("pinv", PseudoInverseParams()), ("dls", DLSParams())])
def test_panda_full_pose_other_methods_mostly_succeed(key: str, params) -> None:
    m = presets.panda()
    assert _rate(m, params.replace(restarts=5), _targets(m, 10, 5, pose=True), READY) >= 0.9


def test_three_link_analytic_and_numeric() -> None:
    m = presets.three_link_planar()
    T = _targets(m, 15, 6, pose=True)
    for t in T:
        r = solve(_problem(m, t), m.rest, ThreeLinkParams())
        assert r.status is Status.CONVERGED
        assert len(r.solutions) >= 1
        for q in r.solutions:  # every branch reproduces the pose
            Tq = ik.site_transforms(m, ik.forward_kinematics(m, q), [0])[0]
            np.testing.assert_allclose(Tq, t, atol=1e-9)
    P = _targets(m, 15, 7)
    assert _rate(m, ThreeLinkParams(), P, m.rest) == 1.0
    assert _rate(m, LMParams(), P, m.rest) == 1.0


def test_three_link_orientation_tilted_out_of_the_plane_is_unreachable() -> None:
    """A planar arm only turns about its axis: a pose target tilted out of the plane is reported
    unreachable (not "stalled"), with the position and the in-plane turn still reached."""
    m = presets.three_link_planar()
    t = _targets(m, 1, 6, pose=True)[0]
    tilt = 0.5
    c, s_ = math.cos(tilt), math.sin(tilt)
    tilted = t.copy()
    tilted[:3, :3] = t[:3, :3] @ np.array([[1.0, 0.0, 0.0], [0.0, c, -s_], [0.0, s_, c]])
    axis = ik.forward_kinematics(m, m.rest).T_world_frame[0, :3, 2]  # the joints' common axis
    assert abs(float(axis @ (tilted[:3, :3] @ axis)) - 1.0) > 1e-3  # the rotation really tilts it
    r = solve(_problem(m, tilted), m.rest, ThreeLinkParams())
    assert r.status is Status.UNREACHABLE
    assert r.position_error < 1e-9
    assert "out of the arm's plane" in r.message
    assert solve(_problem(m, t), m.rest, ThreeLinkParams()).status is Status.CONVERGED


def test_multi_goal_tree_with_lm_and_dls() -> None:
    b = ik.ModelBuilder("fork")
    b.add_body("base", None, "revolute", axis=(0, 0, 1))
    b.add_body("a1", "base", "revolute", axis=(0, 1, 0), origin=(0, 0, 0.5))
    b.add_body("a2", "a1", "revolute", axis=(0, 1, 0), origin=(0, 0, 0.5))
    b.add_body("b1", "base", "revolute", axis=(1, 0, 0), origin=(0, 0, 0.5))
    b.add_body("b2", "b1", "revolute", axis=(1, 0, 0), origin=(0, 0, 0.5))
    b.add_site("ta", "a2", position=(0, 0, 0.5))
    b.add_site("tb", "b2", position=(0, 0, 0.5))
    m = b.build()
    q_true = np.array([0.3, 0.4, -0.5, 0.6, 0.2])
    P = ik.site_positions(m, ik.forward_kinematics(m, q_true))
    pr = Problem(m, (position_goal("ta", P[0]), position_goal("tb", P[1], weight=2.0)))
    for p in (LMParams(), DLSParams(), CCDParams(time_budget=0.0)):  # CCD: 2000 sweeps, no wall budget
        r = solve(pr, m.rest, p) if not isinstance(p, CCDParams) else solve(_longer(pr), m.rest, p)
        assert r.status is Status.CONVERGED
        assert len(r.goals) == 2 and all(g.met for g in r.goals)


# -- analytic 2-link -----------------------------------------------------------------------------------------


def test_two_link_branches_both_reproduce_target() -> None:
    m = presets.two_link_arm(1.0, 0.7)
    for t in _targets(m, 30, 8):
        r = solve(_problem(m, t), m.rest, "two_link")
        assert r.status is Status.CONVERGED
        assert len(r.solutions) == 2
        for q in r.solutions:
            np.testing.assert_allclose(_tip(m, q), t, atol=1e-12)
        up = solve(_problem(m, t), m.rest, TwoLinkParams(branch="elbow_up")).q
        down = solve(_problem(m, t), m.rest, TwoLinkParams(branch="elbow_down")).q
        assert not np.allclose(up, down)
        # the names mean what the docs say: reaching towards +x, elbow_up's elbow (the origin
        # of link2) lies above the line shoulder → target, elbow_down's below it
        if t[0] > 0.1:
            elbows = [ik.forward_kinematics(m, q).T_world_frame[1, :3, 3] for q in (up, down)]
            side = [float(t[0] * e[2] - t[2] * e[0]) for e in elbows]  # (t × e)·(−y) in the x-z plane
            assert side[0] > 0 > side[1]


@pytest.mark.parametrize(
    ("target", "radius"),
    [((3.0, 0.0, 2.0), 1.7), ((0.0, 0.0, -5.0), 1.7), ((0.1, 0.0, 0.05), 0.3), ((1e9, 0.0, 1e9), 1.7)],
)
def test_two_link_unreachable_gives_exact_boundary_point(target, radius: float) -> None:
    m = presets.two_link_arm(1.0, 0.7)
    t = np.array(target, dtype=float)
    r = solve(_problem(m, t), m.rest, "two_link")
    assert r.status is Status.UNREACHABLE
    expected = t / np.linalg.norm(t) * radius
    np.testing.assert_allclose(r.closest_reach, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(_tip(m, r.q), expected, atol=1e-12)


def test_two_link_boundary_cases_without_nan() -> None:
    m = presets.two_link_arm(1.0, 1.0)
    cases = [np.array([0.0, 0.0, 2.0]), np.array([2.0, 0.0, 0.0]), np.zeros(3), np.array([1e-14, 0, 0])]
    for t in cases:
        r = solve(_problem(m, t), m.rest, "two_link")
        assert np.all(np.isfinite(r.q))
        assert r.status is Status.CONVERGED, (t, r.status)
        np.testing.assert_allclose(_tip(m, r.q), t, atol=1e-9)
    # unequal links: the origin is inside the hole; a zero-length link degenerates to one link
    r = solve(_problem(presets.two_link_arm(1.0, 0.5), np.zeros(3)), None, "two_link")
    assert r.status is Status.UNREACHABLE and np.all(np.isfinite(r.q))
    assert abs(np.linalg.norm(r.closest_reach) - 0.5) < 1e-12
    z = presets.two_link_arm(1.0, 0.0)
    r = solve(_problem(z, np.array([0.0, 0.0, -1.0])), None, "two_link")
    assert r.status is Status.CONVERGED and np.all(np.isfinite(r.q))
    r = solve(_problem(z, np.array([0.0, 0.0, 2.0])), None, "two_link")
    assert r.status is Status.UNREACHABLE and np.all(np.isfinite(r.q))


def test_two_link_respects_limits() -> None:
    m = ik.chain("lim2", [1.0, 0.7], lower=-1.0, upper=1.0)
    for t in _targets(m, 20, 9):
        r = solve(_problem(m, t), m.rest, "two_link")
        assert r.status is Status.CONVERGED and m.within_limits(r.q)
        assert all(m.within_limits(q) for q in r.solutions)
    # reachable only by bending the elbow beyond its limit
    r = solve(_problem(m, np.array([0.0, 0.0, 0.35])), m.rest, "two_link")
    assert r.status is Status.UNREACHABLE and m.within_limits(r.q)


# -- unreachable targets with numerical methods -------------------------------------------------------------


@pytest.mark.parametrize(
    "params",
    [
        LMParams(),
        DLSParams(),
        PseudoInverseParams(),
        SDLSParams(),
        JacobianTransposeParams(),
        CCDParams(),
        FABRIKParams(),
    ],
)
def test_numerical_unreachable_is_reported_with_closest_reach(params) -> None:
    m = presets.two_link_arm(1.0, 0.7)
    t = np.array([2.0, 0.0, 2.5])
    r = solve(_problem(m, t, max_iterations=500), np.array([0.3, 0.4]), params)
    assert r.status is Status.UNREACHABLE, r.status
    expected = t / np.linalg.norm(t) * 1.7
    np.testing.assert_allclose(r.closest_reach, expected, atol=2e-3)
    assert not r.goals[0].met


@pytest.mark.parametrize(
    "params",
    [
        LMParams(),
        DLSParams(),
        DLSParams(adaptive=False),
        PseudoInverseParams(),
        SDLSParams(),
        JacobianTransposeParams(),
        CCDParams(),
    ],
)
def test_holding_unreachable_target_does_not_oscillate(params) -> None:
    for m, t, q0 in [
        (presets.two_link_arm(), np.array([3.0, 0.0, 1.0]), np.array([0.2, 0.5])),
        (presets.panda(), np.array([1.5, 0.3, 0.6]), READY),
    ]:
        pr = _problem(m, t, max_iterations=100_000)
        p = params.replace(stall_patience=100_000)
        s = start(pr, q0, p)
        steps = []
        for _ in range(150):
            s2 = step(pr, s, p)
            steps.append(float(np.abs(s2.q - s.q).max()))
            s = s2
        assert not s.done
        # the joint change per iteration dies out (measured: at most 1e-4 rad over the last 20
        # steps, Jacobian transpose on the Panda; a jumping or oscillating chain moves ~0.1–1 rad)
        assert max(steps[-20:]) < 3e-4, (type(params).__name__, steps[-5:])
        assert max(steps[-20:]) <= 0.01 * max(steps[:20]), (type(params).__name__, steps[:3])
        assert steps[-1] <= steps[9] + 1e-12


def test_fabrik_holding_an_unreachable_target_stays_stretched() -> None:
    """FABRIK stretches the chain straight at an out-of-reach target and stops there (its verdict
    is exact): further steps return the same state, so nothing can oscillate."""
    m = presets.planar_chain(10)
    t = np.array([20.0, 0.0, 3.0])  # the chain moves in the x-z plane
    pr = _problem(m, t)
    s = step(pr, start(pr, np.full(10, 0.1), FABRIKParams()), FABRIKParams())
    stretched = s.q.copy()
    for _ in range(30):
        s = step(pr, s, FABRIKParams())
        np.testing.assert_allclose(s.q, stretched, atol=1e-12)
    assert s.done and s.status is Status.UNREACHABLE
    tip = _tip(m, s.q)
    np.testing.assert_allclose(tip / np.linalg.norm(tip), t / np.linalg.norm(t), atol=1e-9)
    assert abs(np.linalg.norm(tip) - 10.0) < 1e-9


# -- limits ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "params",
    [
        LMParams(),
        DLSParams(),
        PseudoInverseParams(),
        SDLSParams(),
        JacobianTransposeParams(),
        CCDParams(),
    ],
)
def test_limits_never_violated(params) -> None:
    m = presets.panda()
    rng = np.random.default_rng(10)
    for i in range(4):
        t = rng.uniform([-0.9, -0.9, -0.3], [0.9, 0.9, 1.3]) if i % 2 else _targets(m, 1, 11 + i, True)[0]
        r = solve(_problem(m, t, max_iterations=60), READY, params, trace=True)
        assert m.within_limits(r.q)
        assert np.all(m.within_limits(r.trace.q))
        assert np.all(np.isfinite(r.trace.q))


def test_limited_planar_chain_fabrik_and_active_limits() -> None:
    m = ik.chain("lim10", [1.0] * 6, lower=-0.6, upper=0.6)
    t = _tip(m, np.full(6, 0.59))
    for p in (FABRIKParams(), LMParams(), DLSParams()):
        r = solve(_problem(m, t), m.rest, p, trace=True)
        assert np.all(m.within_limits(r.trace.q))
    far = _problem(m, np.array([-7.0, 0.0, 0.0]))
    r = solve(far, m.rest, LMParams())
    assert r.status is Status.UNREACHABLE and r.active_limits.any()


# -- batch, stepping, finite differences, caller arrays ----------------------------------------------------


def test_batch_equals_one_by_one() -> None:
    m = presets.panda()
    T = _targets(m, 16, 12, pose=True)
    Q0 = np.tile(READY, (16, 1))
    pr = _problem(m, T[0])
    jt = JacobianTransposeParams(auto_restarts=False)
    for p in (
        LMParams(auto_restarts=False),
        DLSParams(auto_restarts=False),
        PseudoInverseParams(auto_restarts=False),
        SDLSParams(auto_restarts=False),
        jt,
        LMParams(jacobian="finite_difference", auto_restarts=False),
    ):
        br = solve_batch(pr, Q0, T, p)
        assert br.q.shape == (16, 7) and len(br) == 16
        for i in range(16):
            r = solve(_problem(m, T[i]), READY, p)
            np.testing.assert_allclose(br.q[i], r.q, atol=1e-9)
            assert br.status[i] is r.status
            assert br.iterations[i] == r.iterations


def test_batch_with_restarts_reaches_every_pose() -> None:
    m = presets.panda()
    T = _targets(m, 200, 13, pose=True)
    br = solve_batch(_problem(m, T[0]), np.tile(READY, (200, 1)), T, LMParams(restarts=20))
    assert br.success_rate == 1.0
    assert np.all(br.within_limits)
    assert np.all(br.position_error <= 1e-4) and np.all(br.orientation_error <= 1e-3)


def test_batch_fallback_loop_and_shape_errors() -> None:
    # a method without a vectorised path (the analytic 3-link arm) is solved element by element
    m3 = presets.three_link_planar()
    T3 = _targets(m3, 5, 14)
    br = solve_batch(_problem(m3, T3[0]), np.zeros((5, 3)), T3, "three_link")
    assert br.q.shape == (5, 3) and br.converged.all()
    for i in range(5):
        np.testing.assert_allclose(br.q[i], solve(_problem(m3, T3[i]), np.zeros(3), "three_link").q)
    m = presets.planar_chain(4)
    T = _targets(m, 5, 14)
    br = solve_batch(_problem(m, T[0]), np.zeros((5, 4)), T, "fabrik")
    assert br.q.shape == (5, 4) and br.converged.sum() >= 4
    with pytest.raises(ik.ShapeError):
        solve_batch(_problem(m, T[0]), np.zeros((4, 4)), T, "lm")
    with pytest.raises(ik.ShapeError):
        solve_batch(_problem(m, T[0]), np.zeros((5, 4)), T[:, :2], "lm")
    bad = T.copy()
    bad[2, 1] = np.nan
    with pytest.raises(InputError, match="targets"):
        solve_batch(_problem(m, T[0]), np.zeros((5, 4)), bad, "lm")


@pytest.mark.parametrize(
    "params",
    [
        LMParams(),
        DLSParams(),
        PseudoInverseParams(),
        SDLSParams(),
        JacobianTransposeParams(),
        CCDParams(),
        FABRIKParams(),
        TwoLinkParams(),
    ],
)
def test_step_repeated_equals_solve(params) -> None:
    m = presets.two_link_arm(1.0, 0.7)
    for t in _targets(m, 3, 15):
        pr = _problem(m, t)
        r = solve(pr, np.array([0.1, 0.2]), params)
        s = start(pr, np.array([0.1, 0.2]), params)
        seen = [s]
        while not s.done:
            s = step(pr, s, params)
            seen.append(s)
        np.testing.assert_allclose(s.q, r.q, atol=1e-12)
        assert s.status is r.status
        assert finish(pr, s, params).status is r.status
        # earlier states are untouched (the viewer scrubs back through them)
        assert seen[0].iteration == 0 and seen[0].q[0] == 0.1


def test_finite_difference_jacobian_gives_the_same_solutions() -> None:
    m = presets.panda()
    for t in _targets(m, 4, 16):
        for p in (LMParams(), DLSParams()):
            a = solve(_problem(m, t), READY, p)
            b = solve(_problem(m, t), READY, p.replace(jacobian="finite_difference"))
            assert a.status is b.status is Status.CONVERGED
            np.testing.assert_allclose(a.q, b.q, atol=1e-4)
    m2 = presets.two_link_arm()
    for t in _targets(m2, 4, 17):
        a = solve(_problem(m2, t), np.array([0.1, 0.3]), PseudoInverseParams())
        b = solve(_problem(m2, t), np.array([0.1, 0.3]), PseudoInverseParams(jacobian="finite_difference"))
        np.testing.assert_allclose(a.q, b.q, atol=1e-6)


def test_caller_arrays_are_not_modified() -> None:
    m = presets.panda()
    T = _targets(m, 4, 18, pose=True)
    T_copy = T.copy()
    q0 = READY.copy()
    Q0 = np.tile(READY, (4, 1))
    Q0_copy = Q0.copy()
    pr = _problem(m, T[0])
    for p in (LMParams(restarts=2), DLSParams(), CCDParams()):
        solve(pr, q0, p, trace=True)
        s = start(pr, q0, p)
        step(pr, s, p)
    solve_batch(pr, Q0, T, LMParams(restarts=2))
    np.testing.assert_array_equal(q0, READY)
    np.testing.assert_array_equal(Q0, Q0_copy)
    np.testing.assert_array_equal(T, T_copy)
    ro = READY.copy()
    ro.flags.writeable = False
    assert solve(pr, ro, "lm").q.flags.writeable


def test_nan_inputs_rejected_with_typed_errors() -> None:
    m = presets.two_link_arm()
    with pytest.raises(InputError):
        position_goal("tip", [np.nan, 0.0, 1.0])
    with pytest.raises(InputError):
        solve(_problem(m, np.array([1.0, 0.0, 1.0])), np.array([np.nan, 0.0]), "lm")
    with pytest.raises(ik.ShapeError):
        solve(_problem(m, np.array([1.0, 0.0, 1.0])), np.zeros(3), "dls")


def test_trace_records_every_iteration() -> None:
    m = presets.panda()
    t = _targets(m, 1, 19, pose=True)[0]
    r = solve(_problem(m, t), READY, LMParams(), trace=True)
    k = r.iterations + 1
    tr = r.trace
    assert tr.error.shape == (k,) and tr.q.shape == (k, 7) and tr.step.shape == (k,)
    assert tr.damping.shape == (k,) and tr.singular_values.shape == (k, 6)
    assert tr.error[-1] < tr.error[0]
    np.testing.assert_allclose(tr.q[-1], r.q)
    assert r.wall_time > 0 and r.solver == "lm"


def test_tracking_has_no_jumps() -> None:
    m = presets.panda()
    base = ik.site_transforms(m, ik.forward_kinematics(m, READY), [0])[0]
    q = READY.copy()
    for k in range(40):
        T = base.copy()
        T[:3, 3] += 0.2 * np.array([math.sin(0.1 * k), math.cos(0.1 * k) - 1, 0.3 * math.sin(0.05 * k)])
        r = solve(_problem(m, T), q, LMParams())
        assert r.status is Status.CONVERGED
        assert np.abs(r.q - q).max() < 0.5
        q = r.q


def test_time_budget_is_honoured() -> None:
    m = presets.panda()
    t = np.array([2.0, 0.0, 0.5])  # unreachable: restarts keep trying until the budget runs out
    # (a locked joint: no reach-ball proof, so the restarts run; beyond the ball they are skipped)
    pr = _problem(m, t, time_budget=0.05, locked=(6,))
    r = solve(pr, READY, LMParams(restarts=10_000))
    assert r.status is Status.UNREACHABLE  # the best attempt's verdict, after the budget ran out
    assert "random restart" in r.message
    # restarts ran until the budget was spent, and stopped within a few attempts of it (each is
    # ~1 ms; 0.1 s of slack for a slow machine)
    assert 0.05 <= r.wall_time < 0.15


# -- the fast chain kernel ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "model", [presets.panda(), presets.ur5(), presets.planar_chain(13), presets.telescoping_arm()]
)
def test_fast_kernel_matches_kinematics(model: ik.Model) -> None:
    k = chain_kernel(model, 0)
    assert k is not None
    Q = model.random_q(np.random.default_rng(20), 9)
    T, J = k.evaluate(Q)
    kin = ik.forward_kinematics(model, Q)
    np.testing.assert_allclose(T, ik.site_transforms(model, kin, [0])[:, 0], atol=1e-12)
    np.testing.assert_allclose(J, ik.site_jacobians(model, kin, [0])[:, 0], atol=1e-12)
    np.testing.assert_allclose(k.transforms(Q), T, atol=1e-12)


def test_fast_kernel_declines_ball_joints() -> None:
    assert chain_kernel(presets.ball_arm(), 0) is None


def test_large_batch_uses_the_sequential_kernel_and_matches() -> None:
    m = presets.panda()
    T = _targets(m, 40, 22, pose=True)  # B ≥ 32: the sequential FK and the SoA Cholesky
    br = solve_batch(_problem(m, T[0]), np.tile(READY, (40, 1)), T, LMParams(auto_restarts=False))
    agree = 0
    for i in range(40):
        r = solve(_problem(m, T[i]), READY, LMParams(auto_restarts=False))
        agree += bool(np.allclose(br.q[i], r.q, atol=1e-6)) and br.status[i] is r.status
    assert agree >= 38  # rounding differs between the kernels; a rare accept/reject may flip


def test_rest_weight_and_locked_joints() -> None:
    m = presets.planar_chain(5)
    t = _tip(m, np.array([0.3, 0.2, 0.1, 0.4, 0.2]))
    free = solve(_problem(m, t), m.rest, LMParams())
    pulled = solve(_problem(m, t, rest_weight=0.05), m.rest, LMParams())
    assert free.status is pulled.status is Status.CONVERGED
    assert np.linalg.norm(pulled.q) <= np.linalg.norm(free.q) + 1e-9
    for p in (LMParams(), DLSParams(), CCDParams(), FABRIKParams()):
        r = solve(_problem(m, t, locked=(1,), max_iterations=500), np.full(5, 0.25), p)
        assert r.q[1] == 0.25
        assert r.status is Status.CONVERGED, type(p).__name__


def test_two_link_batch_matches_single_solves() -> None:
    m = ik.chain("lim2b", [1.0, 0.7], lower=-2.5, upper=2.5)
    rng = np.random.default_rng(23)
    T = np.concatenate([_targets(m, 60, 24), rng.uniform(-3, 3, (20, 3)) * [1, 0, 1], np.zeros((1, 3))])
    Q0 = m.clip_to_limits(rng.uniform(-2, 2, (len(T), 2)))
    for branch in ("closest", "elbow_up", "elbow_down"):
        p = TwoLinkParams(branch=branch)
        br = solve_batch(_problem(m, T[0]), Q0, T, p)
        assert get_solver("two_link").supports_batch
        for i, t in enumerate(T):
            r = solve(_problem(m, t), Q0[i], p)
            np.testing.assert_allclose(br.q[i], r.q, atol=1e-12)
            assert br.status[i] is r.status


def test_step_follows_a_target_moved_between_steps() -> None:
    m = presets.two_link_arm()
    a, b = np.array([1.0, 0.0, 1.0]), np.array([-0.8, 0.0, 1.1])
    s = start(_problem(m, a), np.array([0.2, 0.3]), "lm")
    for _ in range(3):
        s = step(_problem(m, a), s, "lm")
    while not s.done:
        s = step(_problem(m, b), s, "lm")  # the drag moved the target
    assert s.status is Status.CONVERGED
    np.testing.assert_allclose(_tip(m, s.q), b, atol=1e-4)


def test_adaptive_dls_damps_singularities_not_the_plane_a_planar_chain_cannot_leave() -> None:
    """A planar chain's 3-D position goal has a direction no configuration moves (off the plane).
    The adaptive rule damps by σ_min of the directions the joints do move: bent, the first
    step gets only λ_min; stretched straight (a real singularity), nearly the full λ."""
    m = presets.planar_chain(3)
    pr = _problem(m, np.array([1.0, 0.0, 2.0]))
    p = DLSParams()
    bent = solve(pr, np.array([0.3, 0.4, 0.2]), p, trace=True)
    assert bent.status is Status.CONVERGED
    assert bent.trace.damping[1] == pytest.approx(p.damping_min, rel=1e-9)
    stretched = solve(pr, np.zeros(3), p, trace=True)
    assert stretched.trace.damping[1] > 0.9 * p.damping


def test_dls_error_gain_uses_the_iterations_error_in_the_limit_re_solve() -> None:
    """λ² = λ_0² + error_gain·|ẽ|² with ẽ the iteration's (clamped) error, also when a joint hits
    its limit and the rest is re-solved (whose right-hand side is only the error left over)."""
    m = ik.chain("lim3", [1.0, 1.0, 1.0], lower=-0.4, upper=0.4)
    q0 = np.array([0.3, 0.3, 0.3])
    e = np.array([0.3, 0.0, -0.1])  # within DLS's 0.5 m target clamp
    t = _tip(m, q0) + e
    p = DLSParams(adaptive=False, damping=0.1, error_gain=2.0)
    r = solve(_problem(m, t), q0, p, trace=True)
    assert r.trace.q[1][0] == pytest.approx(0.4)  # the first step put joint 1 on its limit
    assert r.trace.damping[1] == pytest.approx(math.sqrt(0.1**2 + 2.0 * float(e @ e)), rel=1e-12)


@pytest.mark.parametrize("key", ["lm", "dls", "ccd", "two_link", "three_link"])
def test_batch_reports_the_active_limits_of_each_element(key: str) -> None:
    """BatchResult.active_limits (B, nq) is what each element's SolveResult.active_limits says,
    for the vectorised paths (Jacobian, CCD, the analytic 2-link arm) and the per-element loop."""
    m = {"two_link": ik.chain("lim2", [1.0, 0.7], lower=-1.0, upper=1.0),
         "three_link": presets.three_link_planar()}.get(key, presets.panda())  # fmt: skip
    rng = np.random.default_rng(4)
    T = _targets(m, 12, 13, pose=key == "three_link")
    if key != "three_link":
        T = T + rng.normal(scale=0.3, size=T.shape)  # some need a joint on its limit
    Q0 = np.tile(READY if m.nq == 7 else m.rest, (12, 1))
    br = solve_batch(_problem(m, T[0]), Q0, T, key)
    assert br.active_limits is not None and br.active_limits.shape == (12, m.nq)
    for i in range(12):
        r = solve(_problem(m, T[i]), Q0[i], key)
        np.testing.assert_array_equal(br.active_limits[i], r.active_limits)
    if key in ("lm", "two_link"):
        assert br.active_limits.any()  # the case is really exercised


def test_a_second_problem_of_the_same_goal_structure_is_solved_for_its_own_targets() -> None:
    """The evaluator's goal stack is cached by the goals' structure: it must take each problem's
    targets. It kept the first problem's: a second LM solve with moved targets said CONVERGED at
    once with residual 0 and the hands 0.2 m off (the gallery robots after the app had opened them)."""
    from ikcore import forward_kinematics, presets, site_positions
    from ikcore.problem import Problem, position_goal
    from ikcore.solvers import LMParams, solve

    model = presets.humanoid()
    hands = ("l_palm", "r_palm")
    idx = [model.site_names.index(s) for s in hands]
    at_rest = site_positions(model, forward_kinematics(model, model.rest), idx)
    first = Problem(model, tuple(position_goal(s, p) for s, p in zip(hands, at_rest, strict=True)))
    assert solve(first, model.rest, LMParams()).status.value == "converged"
    moved = at_rest + np.array([[0.1, 0.05, 0.1], [0.1, -0.05, 0.05]])
    second = first.with_goals(tuple(position_goal(s, p) for s, p in zip(hands, moved, strict=True)))
    r = solve(second, model.rest, LMParams())
    reached = site_positions(model, forward_kinematics(model, r.q), idx)
    assert r.status.value == "converged" and r.iterations > 0
    assert np.abs(reached - moved).max() <= second.tol_position * 1.01
