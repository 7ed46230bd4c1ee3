"""Solver parameters and switches: each test fails if its switch were removed, made a constant or broken.

First iterations are compared with the formulas of the module docstrings (ikcore/solvers/jacobian.py,
ccd.py, evaluate.py) on hand-built cases; the rate tests pin success rates measured on fixed seeds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import ikcore as ik
from ikcore import presets
from ikcore.model_builder import ModelBuilder
from ikcore.problem import Problem, SolveResult, Status, pose_goal, position_goal
from ikcore.solvers import (
    CCDParams,
    DLSParams,
    Evaluator,
    FABRIKParams,
    JacobianTransposeParams,
    LMParams,
    PseudoInverseParams,
    SDLSParams,
    SolverParams,
    solve,
    start,
    step,
)
from ikcore.spatial import exp_so3, left_jacobian_so3, log_so3

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def _pose(model: ik.Model, q: np.ndarray) -> np.ndarray:
    """World pose (4, 4) of the model's first site at q."""
    return ik.site_transforms(model, ik.forward_kinematics(model, q), [0])[0]


def _jac(model: ik.Model, q: np.ndarray) -> np.ndarray:
    """Geometric Jacobian (6, nq) of the model's first site at q."""
    return ik.site_jacobians(model, ik.forward_kinematics(model, q), [0])[0]


def _goal_problem(model: ik.Model, target: np.ndarray, **kw: object) -> Problem:
    site = model.site_names[0]
    g = pose_goal(site, target) if np.shape(target) == (4, 4) else position_goal(site, target)
    return Problem(model, (g,), **kw)  # type: ignore[arg-type]


def _first_step(r: SolveResult) -> np.ndarray:
    assert r.trace is not None
    return r.trace.q[1] - r.trace.q[0]


def _max_joint_steps(r: SolveResult) -> np.ndarray:
    """max_k |Δq_k| of every iteration of a traced solve."""
    assert r.trace is not None
    return np.abs(np.diff(r.trace.q, axis=0)).max(axis=1)


def _dls_step(J: np.ndarray, e: np.ndarray, lam: float) -> np.ndarray:
    return J.T @ np.linalg.solve(J @ J.T + lam * lam * np.eye(J.shape[0]), e)


def _clamped(e: np.ndarray, dmax: float, amax: float) -> np.ndarray:
    """A pose error (6,) with its position part shortened to dmax and its rotation part to amax."""
    out = e.copy()
    for sl, lim in ((slice(0, 3), dmax), (slice(3, 6), amax)):
        n = float(np.linalg.norm(e[sl]))
        if lim > 0 and n > lim:
            out[sl] *= lim / n
    return out


# -- 1. LM damping variants ---------------------------------------------------------------------------


@pytest.mark.parametrize("jacobian", ["analytic", "finite_difference"])  # the float loop / batched propose
@pytest.mark.parametrize("variant", ["sugihara", "chan"])
@pytest.mark.parametrize("offset", [0.3, 5.0])  # 5 m: E is that of the error clamped to 2 m
def test_lm_first_damping_follows_the_variant_formula(jacobian: str, variant: str, offset: float) -> None:
    """λ = μ(w·E + λ_min) (Sugihara) or μ·w·E (Chan), μ = 1 and E = ½|ẽ_clamped|² on iteration 1."""
    m = presets.panda()
    T0 = _pose(m, READY)
    T = T0.copy()
    T[:3, 3] += [offset, 0.2, -0.1]
    T[:3, :3] = exp_so3(np.array([0.1, -0.2, 0.2])) @ T0[:3, :3]
    w, lam_min = 0.7, 0.05
    p = LMParams(variant=variant, error_weight=w, damping_min=lam_min, jacobian=jacobian)
    r = solve(_goal_problem(m, T), READY, p, trace=True)
    assert r.trace is not None
    ep = min(float(np.linalg.norm(T[:3, 3] - T0[:3, 3])), p.max_target_distance)
    er = float(np.linalg.norm(log_so3(T[:3, :3] @ T0[:3, :3].T)))
    E = 0.5 * (ep * ep + er * er)
    want = w * E + lam_min if variant == "sugihara" else w * E
    assert r.trace.damping[1] == pytest.approx(want, rel=1e-9, abs=1e-11)


# -- 2. DLS error gain ---------------------------------------------------------------------------------


@pytest.mark.parametrize("offset", [(0.2, 0.0, -0.1), (-2.0, 0.0, -1.0)])  # the far one is clamped to 0.5 m
def test_dls_error_gain_adds_gain_times_the_clamped_error_squared(offset: tuple[float, ...]) -> None:
    """With error_gain = g the first damping obeys λ² = λ_0² + g·|ẽ_clamped|² (ẽ weighted)."""
    m = presets.planar_chain(3)
    q0 = np.array([0.3, -0.4, 0.5])
    p0 = _pose(m, q0)[:3, 3]
    t = p0 + np.array(offset)
    weight, gain = 4.0, 2.0
    pr = Problem(m, (position_goal("tip", t, weight=weight),))
    lam = []
    for g in (0.0, gain):
        r = solve(pr, q0, DLSParams(error_gain=g), trace=True)
        assert r.trace is not None
        lam.append(float(r.trace.damping[1]))
    ec = min(float(np.linalg.norm(t - p0)), DLSParams().max_target_distance)
    assert lam[1] > lam[0]
    assert lam[1] ** 2 - lam[0] ** 2 == pytest.approx(gain * weight * ec * ec, rel=1e-9)


# -- 3. pseudo-inverse cut-off --------------------------------------------------------------------------


def test_pinv_rcond_keeps_or_drops_the_tiny_singular_direction() -> None:
    """A nearly straight 2-link arm: a small rcond takes the huge σ_min⁻¹ step, a large one drops it."""
    m = presets.two_link_arm()
    q0 = np.array([0.0, 1e-3])
    J = _jac(m, q0)[:3]
    U, S, Vt = np.linalg.svd(J, full_matrices=False)
    assert S[1] / S[0] < 1e-3  # one tiny singular value (σ ≈ 4.5e-4 vs 2.2)
    e = 0.1 * U[:, 0] - 0.1 * U[:, 1]  # along both directions (the tiny one: pull the tip inwards)
    pr = _goal_problem(m, _pose(m, q0)[:3, 3] + e)
    steps = {}
    for rcond in (1e-8, 1e-2):
        r = solve(pr, q0, PseudoInverseParams(rcond=rcond, max_step=0.0, backtrack=False), trace=True)
        keep = S > rcond * S[0]
        want = Vt.T @ (np.where(keep, 1.0 / S, 0.0) * (U.T @ e))
        np.testing.assert_allclose(_first_step(r), want, rtol=1e-7, atol=1e-10)
        steps[rcond] = float(np.linalg.norm(_first_step(r)))
    assert steps[1e-8] > 1e3 * steps[1e-2]


# -- 4. target clamping ---------------------------------------------------------------------------------


@pytest.mark.parametrize(("dmax", "amax"), [(0.3, 0.2), (0.3, 0.0), (0.0, 0.2)])
def test_target_clamping_shortens_the_first_dls_step(dmax: float, amax: float) -> None:
    """A far pose target: the clamped first step is shorter than the unclamped one and equals the DLS
    step towards the error clamped to max_target_distance / max_target_angle."""
    m = presets.panda()
    T0, J = _pose(m, READY), _jac(m, READY)
    T = T0.copy()
    T[:3, 3] += [1.5, -1.0, 0.5]
    T[:3, :3] = exp_so3(np.array([0.0, 1.2, 0.9])) @ T0[:3, :3]
    e = np.concatenate([T[:3, 3] - T0[:3, 3], log_so3(T[:3, :3] @ T0[:3, :3].T)])
    pr = _goal_problem(m, T, use_limits=False)
    base = DLSParams(adaptive=False, damping=0.1, max_step=0.0, backtrack=False)
    free = solve(pr, READY, base.replace(max_target_distance=0.0, max_target_angle=0.0), trace=True)
    clamped = solve(pr, READY, base.replace(max_target_distance=dmax, max_target_angle=amax), trace=True)
    np.testing.assert_allclose(_first_step(free), _dls_step(J, e, 0.1), atol=1e-10)
    np.testing.assert_allclose(_first_step(clamped), _dls_step(J, _clamped(e, dmax, amax), 0.1), atol=1e-10)
    assert np.linalg.norm(_first_step(clamped)) < 0.95 * np.linalg.norm(_first_step(free))


# -- 5. / 6. step clamps -----------------------------------------------------------------------------------


def _panda_pose_targets(n: int, seed: int) -> np.ndarray:
    m = presets.panda()
    Q = m.random_q(np.random.default_rng(seed), n)
    return ik.site_transforms(m, ik.forward_kinematics(m, Q), [0])[:, 0]


@pytest.mark.parametrize(
    "params",
    [DLSParams(), LMParams(), PseudoInverseParams(), JacobianTransposeParams()],
    ids=["dls", "lm", "pinv", "transpose"],
)
def test_max_step_bounds_every_iteration(params: SolverParams) -> None:
    """max_step = 0.1: no iteration moves a joint further; with max_step = 0 the same solve does."""
    m = presets.panda()
    T = _panda_pose_targets(1, 5)[0]
    pr = _goal_problem(m, T, use_limits=False)  # no clipping: Δq is the step itself
    clamped = solve(pr, READY, params.replace(max_step=0.1), trace=True)
    free = solve(pr, READY, params.replace(max_step=0.0), trace=True)
    assert _max_joint_steps(clamped).max() <= 0.1 + 1e-12
    assert _max_joint_steps(free).max() > 0.15


def test_sdls_gamma_max_bounds_every_iteration() -> None:
    """SDLS's γ_max caps max_k |Δq_k| of each iteration; a wide γ_max lets the same solve step further."""
    m = presets.panda()
    for T in _panda_pose_targets(2, 5):
        pr = _goal_problem(m, T, use_limits=False)
        for g in (0.1, 0.3):
            r = solve(pr, READY, SDLSParams(gamma_max=g), trace=True)
            assert _max_joint_steps(r).max() <= g + 1e-12
        wide = solve(pr, READY, SDLSParams(gamma_max=math.pi), trace=True)
        assert _max_joint_steps(wide).max() > 0.5


# -- 7. joint limits inside the step ------------------------------------------------------------------------


def _chain3_with_a_tight_elbow(lo: float, hi: float) -> ik.Model:
    """presets.planar_chain(3) but joint 2 limited to [lo, hi]."""
    b = ModelBuilder("chain3_tight")
    b.add_body("l1", None, "revolute", axis=(0, 1, 0))
    b.add_body("l2", "l1", "revolute", axis=(0, 1, 0), origin=(0, 0, 1), lower=lo, upper=hi)
    b.add_body("l3", "l2", "revolute", axis=(0, 1, 0), origin=(0, 0, 1))
    b.add_site("tip", "l3", position=(0, 0, 1))
    return b.build()


@pytest.mark.parametrize(
    "params",
    [LMParams(), DLSParams(), PseudoInverseParams(), SDLSParams()],
    ids=["lm", "dls", "pinv", "sdls"],
)
def test_limit_passes_reach_a_target_sooner_than_clipping(params: SolverParams) -> None:
    """The target needs joint 2 on its limit: clamp-and-re-solve lets the other joints compensate in
    the same step, so it converges in fewer iterations than clipping afterwards (limit_passes = 0,
    which for DLS / pinv stalls); the limit holds in every iterate either way."""
    m = _chain3_with_a_tight_elbow(-0.2, 0.2)
    t = _pose(m, np.array([-0.5, 0.2, 1.2]))[:3, 3]
    pr = _goal_problem(m, t)
    q0 = np.array([0.0, 0.15, 0.0])
    runs = {lp: solve(pr, q0, params.replace(limit_passes=lp), trace=True) for lp in (3, 0)}
    for r in runs.values():
        assert r.trace is not None
        assert np.all(r.trace.q >= m.lower - 1e-12) and np.all(r.trace.q <= m.upper + 1e-12)
    assert runs[3].status is Status.CONVERGED
    assert runs[0].status is not Status.CONVERGED or runs[0].iterations > runs[3].iterations


# -- 8. Jacobian transpose step size ----------------------------------------------------------------------


def test_transpose_first_step_is_buss_alpha_times_jt_e() -> None:
    """dq = α Jᵀe with α = ⟨e, JJᵀe⟩ / ⟨JJᵀe, JJᵀe⟩ from ikcore's Jacobian at q0 (a near target:
    neither the 0.5 m target clamp nor the 0.2 rad step clamp is active); the trace reports α."""
    m = presets.panda()
    p0 = _pose(m, READY)[:3, 3]
    e = np.array([0.03, -0.02, 0.04])
    J = _jac(m, READY)[:3]
    g = J.T @ e
    Jg = J @ g
    alpha = float(e @ Jg) / float(Jg @ Jg)
    want = alpha * g
    assert np.abs(want).max() < JacobianTransposeParams().max_step
    r = solve(_goal_problem(m, p0 + e), READY, JacobianTransposeParams(), trace=True)
    assert r.trace is not None
    np.testing.assert_allclose(_first_step(r), want, rtol=1e-9, atol=1e-13)
    assert r.trace.damping[1] == pytest.approx(alpha, rel=1e-9)
    assert r.status is Status.CONVERGED


# -- 9. CCD's exact per-joint optimum -----------------------------------------------------------------------


def _one_joint(kind: str, **kw: object) -> ik.Model:
    b = ModelBuilder(f"one_{kind}")
    b.add_body("a", None, kind, **kw)  # type: ignore[arg-type]
    b.add_site("s", "a", position=(0.5, 0.1, 0.2))
    return b.build()


def _one_sweep(pr: Problem, q0: np.ndarray) -> np.ndarray:
    s = step(pr, start(pr, q0, CCDParams()), CCDParams())
    assert s.iteration == 1
    return np.asarray(s.q)


def test_ccd_pin_goes_to_the_closest_point_of_its_circle() -> None:
    """A target off the site's circle (other radius and height): one sweep turns the pin to the
    target's azimuth, θ* = 0.8 − atan2(0.1, 0.5), i.e. the closest point of the circle."""
    o = np.array([0.1, -0.2, 0.3])
    m = _one_joint("revolute", axis=(0, 0, 1), origin=tuple(o))
    t = o + np.array([0.3 * math.cos(0.8), 0.3 * math.sin(0.8), 0.7])
    q = _one_sweep(_goal_problem(m, t), np.zeros(1))
    assert q[0] == pytest.approx(0.8 - math.atan2(0.1, 0.5), abs=1e-12)
    p = _pose(m, q)[:3, 3] - o
    assert math.atan2(p[1], p[0]) == pytest.approx(0.8, abs=1e-12)


def test_ccd_prism_goes_to_the_least_squares_point_of_its_axis() -> None:
    """One sweep of a prismatic joint moves by d* = a·(t − p) (the target is off the axis)."""
    a = np.array([1.0, 1.0, 0.5]) / 1.5
    m = _one_joint("prismatic", axis=tuple(a), origin=(0.1, 0.0, 0.0))
    p0 = _pose(m, np.zeros(1))[:3, 3]
    t = p0 + 0.4 * a + np.array([0.3, -0.3, 0.0])  # (0.3, -0.3, 0) ⟂ a
    q = _one_sweep(_goal_problem(m, t), np.zeros(1))
    assert q[0] == pytest.approx(float(a @ (t - p0)), abs=1e-12)
    assert q[0] == pytest.approx(0.4, abs=1e-12)


@pytest.mark.parametrize("pose", [False, True], ids=["position", "pose"])
def test_ccd_ball_reaches_a_reachable_target_in_one_sweep(pose: bool) -> None:
    """A ball joint on a tilted mount, starting away from 0: one sweep's rotation (minimal for a
    position, Wahba for a pose), composed with the joint's own rotation, reaches the target."""
    m = _one_joint("ball", origin=(0.0, 0.0, 1.0), rpy=(0.3, -0.2, 0.5))
    T = _pose(m, np.array([-0.5, 0.7, 0.9]))
    pr = _goal_problem(m, T if pose else T[:3, 3])
    s = step(pr, start(pr, np.array([0.2, -0.4, 0.3]), CCDParams()), CCDParams())
    assert s.iteration == 1 and s.status is Status.CONVERGED
    Tq = _pose(m, np.asarray(s.q))
    np.testing.assert_allclose(Tq[:3, 3], T[:3, 3], atol=1e-12)
    if pose:
        np.testing.assert_allclose(Tq[:3, :3], T[:3, :3], atol=1e-12)


# -- 10. finite differences ---------------------------------------------------------------------------------


def test_finite_difference_jacobian_matches_the_analytic_one() -> None:
    """Evaluator(jacobian="finite_difference"): position rows equal the geometric Jacobian; rotation
    rows are the derivative of the log error, J_r(φ)⁻¹ J_ω — J_ω itself at zero error; fd_eps is used."""
    m = presets.panda()
    Q = m.random_q(np.random.default_rng(30), 4)
    Ts = ik.site_transforms(m, ik.forward_kinematics(m, Q), [0])[:, 0]
    pos = _goal_problem(m, Ts[0][:3, 3])
    ea, Ja = Evaluator(pos)(Q)
    ef, Jf = Evaluator(pos, jacobian="finite_difference")(Q)
    np.testing.assert_allclose(ef, ea, atol=1e-14)
    np.testing.assert_allclose(Jf, Ja, atol=1e-8)
    _, Jcoarse = Evaluator(pos, jacobian="finite_difference", fd_eps=1e-2)(Q)
    assert np.abs(Jcoarse - Ja).max() > 1e-6  # the step h is really the one asked for
    # pose goal: at the target configuration itself (e = 0) FD = analytic ...
    at0 = _goal_problem(m, Ts[1])
    _, Ja0 = Evaluator(at0)(Q[1:2])
    _, Jf0 = Evaluator(at0, jacobian="finite_difference")(Q[1:2])
    np.testing.assert_allclose(Jf0, Ja0, atol=1e-8)
    # ... elsewhere the rotation rows carry the log map's right-Jacobian inverse
    ea, Ja = Evaluator(at0)(Q)
    _, Jf = Evaluator(at0, jacobian="finite_difference")(Q)
    np.testing.assert_allclose(Jf[:, :3], Ja[:, :3], atol=1e-8)
    for i in range(Q.shape[0]):
        Jr_inv = np.linalg.inv(left_jacobian_so3(ea[i, 3:]).T)
        np.testing.assert_allclose(Jf[i, 3:], Jr_inv @ Ja[i, 3:], atol=1e-7)


def _fd_cases() -> list[tuple[str, SolverParams, bool]]:
    return [
        ("transpose", JacobianTransposeParams(), False),
        ("sdls", SDLSParams(), False),
        ("lm", LMParams(), True),
        ("dls", DLSParams(), True),
    ]


@pytest.mark.parametrize(("key", "params", "pose"), _fd_cases(), ids=[c[0] for c in _fd_cases()])
def test_finite_difference_solves_reach_the_analytic_answer(
    key: str, params: SolverParams, pose: bool
) -> None:
    """The same solve with jacobian="finite_difference" converges to the analytic answer (1e-6).

    Pose goals lock joint 3 (targets made with it at 0): on the redundant 7-DOF arm the FD rotation
    rows (J_r⁻¹ J_ω, documented as "J_ω up to O(|e|)") pick another point of the self-motion
    manifold (up to 2e-2 rad away) — correct but not comparable."""
    m = presets.panda()
    rng = np.random.default_rng(32 if pose else 31)
    if pose:
        Q = m.random_q(rng, 3)
        Q[:, 2] = 0.0
        targets = list(ik.site_transforms(m, ik.forward_kinematics(m, Q), [0])[:, 0])
        kw: dict[str, object] = {"locked": (2,), "tol_position": 1e-8, "tol_orientation": 1e-8}
    elif key == "transpose":  # slow far away: targets near the start
        p0 = _pose(m, READY)[:3, 3]
        targets = [p0 + d for d in ([0.05, -0.04, 0.03], [-0.1, 0.05, 0.1], [0.0, 0.1, -0.1])]
        kw = {}
    else:
        Q = m.random_q(rng, 3)
        targets = list(ik.site_positions(m, ik.forward_kinematics(m, Q))[:, 0])
        kw = {}
    for t in targets:
        pr = _goal_problem(m, t, **kw)
        a = solve(pr, READY, params, trace=True)
        b = solve(pr, READY, params.replace(jacobian="finite_difference"), trace=True)
        assert a.status is b.status is Status.CONVERGED, (a.status, b.status)
        np.testing.assert_allclose(b.q, a.q, atol=1e-6)
        if not pose:  # the solver really differentiates numerically: a coarse h shows in step 1
            c = solve(pr, READY, params.replace(jacobian="finite_difference", fd_eps=1e-2), trace=True)
            assert np.abs(_first_step(b) - _first_step(a)).max() < 1e-9
            assert np.abs(_first_step(c) - _first_step(a)).max() > 1e-7


# -- 11. a 100-link chain tracking a target ------------------------------------------------------------------


def _chain100_track() -> tuple[ik.Model, np.ndarray, np.ndarray]:
    """Targets (31, 3) ≤ 5 cm apart from a smooth joint path of presets.planar_chain(100, 0.1)."""
    m = presets.planar_chain(100, 0.1)
    k = np.arange(100)
    S = np.linspace(0.0, 0.3, 31)
    Q = np.array([0.03 * np.sin(0.05 * k + s) + 0.02 * np.cos(0.11 * k - 2 * s) for s in S])
    return m, Q, ik.site_positions(m, ik.forward_kinematics(m, Q))[:, 0]


@pytest.mark.parametrize(
    ("params", "n", "rate"),
    [(LMParams(), 30, 0.95), (DLSParams(), 30, 0.95), (FABRIKParams(), 20, 0.9)],
    ids=["lm", "dls", "fabrik"],
)
def test_hundred_link_chain_tracks_a_smooth_path(params: SolverParams, n: int, rate: float) -> None:
    """Each solve starts from the previous answer. Measured: LM, DLS 30/30 with no joint jump
    > 0.5 rad; FABRIK 20/20 (slowly: its passes per solve grow from 10 to 151 along the path and
    it runs out of iterations from target 24 on, so only the first 20 are run)."""
    m, Q, P = _chain100_track()
    q = Q[0].copy()
    ok, jumps = 0, 0
    for t in P[1 : n + 1]:
        r = solve(_goal_problem(m, t), q, params)
        ok += r.status is Status.CONVERGED
        jumps += bool(np.abs(r.q - q).max() > 0.5)
        q = r.q
    assert ok / n >= rate
    if not isinstance(params, FABRIKParams):
        assert jumps == 0


# -- 12. Panda success rates --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("params", "pose", "rate"),
    [
        (SDLSParams(), True, 0.75),  # measured 17/20
        (LMParams(), True, 0.7),  # measured 16/20 (no restarts)
        (JacobianTransposeParams(), False, 0.85),  # measured 19/20
        (CCDParams(), False, 0.85),  # measured 19/20
    ],
    ids=["sdls-pose", "lm-pose", "transpose-position", "ccd-position"],
)
def test_panda_success_rate_from_the_ready_pose(params: SolverParams, pose: bool, rate: float) -> None:
    """20 fixed-seed reachable targets (random_q + forward kinematics), each solved from the ready
    pose: the measured rate minus a margin; answers stay within the limits."""
    m = presets.panda()
    ok = 0
    for T in _panda_pose_targets(20, 12):
        r = solve(_goal_problem(m, T if pose else T[:3, 3]), READY, params)
        assert m.within_limits(r.q)
        ok += r.status is Status.CONVERGED
    assert ok / 20 >= rate
