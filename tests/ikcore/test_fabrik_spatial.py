"""FABRIK on spatial chains of pins and balls (the tentacle, the ball arm, the Panda, the UR5):
reachable targets converge, the limits always hold, a batch equals its elements one by one, the
one compiled pass equals a plain numpy reference of the maths and serves a single solve and a
batch alike, a smooth path is tracked, and chains or goals it cannot take are refused."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

import ikcore as ik
from ikcore import presets
from ikcore.errors import SolverError
from ikcore.problem import Problem, Status, pose_goal, position_goal
from ikcore.solvers import FABRIKParams, solve, solve_batch
from ikcore.solvers.ccd import _best_rotation, _cross, _dot
from ikcore.solvers.drivers import batch_solve
from ikcore.solvers.fabrik import FABRIKMethod, _chain
from ikcore.solvers.fabrik_planar import _Chain
from ikcore.solvers.fabrik_spatial import _Spatial, _spatial_pass
from ikcore.solvers.loop import Context, _init
from ikcore.spatial import exp_so3, log_so3

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])  # the Panda's ready pose

PRESETS: dict[str, Callable[[], ik.Model]] = {
    "tentacle": presets.tentacle,
    "ball_arm": presets.ball_arm,
    "panda": presets.panda,
    "ur5": presets.ur5,
}


def _start(m: ik.Model) -> np.ndarray:
    return READY.copy() if m.name == "panda" else m.rest.copy()


def _tips(m: ik.Model, Q: np.ndarray) -> np.ndarray:
    return ik.site_positions(m, ik.forward_kinematics(m, Q))[..., 0, :]


def _reachable(m: ik.Model, n: int, seed: int) -> np.ndarray:
    """n reachable site positions: forward kinematics of in-limit random configurations."""
    return _tips(m, m.random_q(np.random.default_rng(seed), n))


def _problem(m: ik.Model, target: np.ndarray, **kw: object) -> Problem:
    return Problem(m, (position_goal(m.site_names[0], target),), **kw)  # type: ignore[arg-type]


# converged share of 40 reachable targets, each solved one by one from the rest pose (the Panda:
# its ready pose), measured: tentacle 1.0 (median 8 passes), ball_arm 0.70 (12 STALLED: the elbow
# starts on its limit, 0, and FABRIK's straight-arm fixed point holds it there), panda 1.0 (median
# 19.5), ur5 0.925 (3 out of iterations: FABRIK creeps near full stretch)
MIN_SHARE = {"tentacle": 0.95, "ball_arm": 0.6, "panda": 0.9, "ur5": 0.85}


@pytest.mark.parametrize("name", list(PRESETS))
def test_converges_on_reachable_targets(name: str) -> None:
    m = PRESETS[name]()
    T = _reachable(m, 40, seed=11)
    q0 = _start(m)
    ok = 0
    for t in T:
        pr = _problem(m, t)
        r = solve(pr, q0, FABRIKParams())
        assert r.solver == "fabrik"
        assert np.all(np.isfinite(r.q)) and m.within_limits(r.q, tol=1e-12)
        err = float(np.linalg.norm(_tips(m, r.q) - t))
        assert r.position_error == pytest.approx(err, abs=1e-12)
        if r.status is Status.CONVERGED:
            ok += 1
            assert err <= pr.tol_position
        else:
            assert r.status in (Status.STALLED, Status.MAX_ITERATIONS, Status.UNREACHABLE), r.status
    assert ok / len(T) >= MIN_SHARE[name], ok / len(T)


def test_spatial_chains_take_the_spatial_path_and_planar_ones_the_planar_path() -> None:
    for name, make in PRESETS.items():
        m = make()
        ch = _chain(Context.make(_problem(m, np.zeros(3)), FABRIKParams()))
        assert isinstance(ch, _Spatial), name
        assert len(ch.body) == (32 if name == "tentacle" else 3 if name == "ball_arm" else m.nq)
    m = presets.planar_chain(10)
    assert isinstance(_chain(Context.make(_problem(m, np.zeros(3)), FABRIKParams())), _Chain)


@pytest.mark.parametrize("name", list(PRESETS))
def test_limits_never_violated(name: str) -> None:
    m = PRESETS[name]()
    rng = np.random.default_rng(21)
    T = np.vstack([_reachable(m, 6, seed=22), rng.normal(size=(3, 3)) * 3.0])  # some out of reach
    for i, t in enumerate(T):
        q0 = _start(m) if i % 2 == 0 else m.random_q(rng)
        r = solve(_problem(m, t, max_iterations=60), q0, FABRIKParams(), trace=True)
        assert r.trace is not None and len(r.trace.q) >= 2
        assert np.all(m.within_limits(np.asarray(r.trace.q), tol=1e-12)), i
    # every proposed configuration (before the loop's own clip) lies within the limits, also in
    # the batched pass; joints end up on their limits, so the clamps are exercised
    B = 40
    T = np.vstack([_reachable(m, B // 2, seed=23), rng.normal(size=(B // 2, 3)) * 2.0])
    ctx = Context.make(_problem(m, T[0]), FABRIKParams(), T)
    Q = m.random_q(rng, B)
    rows = np.arange(B)
    on_limit = 0
    for _ in range(10):
        dq, _ = FABRIKMethod().propose(ctx, _init(ctx, FABRIKMethod(), Q, rows))
        Qn = Q + dq
        assert np.all(m.within_limits(Qn, tol=1e-12))
        on_limit += int(np.sum((np.abs(Qn - m.lower) <= 1e-12) | (np.abs(Qn - m.upper) <= 1e-12)))
        Q = Qn
    if name != "ur5":  # the UR5's ±2π limits are never met
        assert on_limit > 0


@pytest.mark.parametrize("name", list(PRESETS))
def test_batch_equals_one_by_one(name: str) -> None:
    m = PRESETS[name]()
    rng = np.random.default_rng(31)
    T = np.vstack([_reachable(m, 10, seed=32), rng.normal(size=(2, 3)) * 4.0])
    Q0 = np.tile(_start(m), (len(T), 1))
    Q0[1::2] = m.random_q(rng, len(T))[1::2]  # mixed starts
    params = FABRIKParams()
    pr = _problem(m, T[0], max_iterations=80)
    br = batch_solve(pr, FABRIKMethod(), Q0, T, params)
    br2 = solve_batch(pr, Q0, T, params)
    np.testing.assert_array_equal(br.q, br2.q)
    for i in range(len(T)):
        r = solve(_problem(m, T[i], max_iterations=80), Q0[i], params)
        assert br.status[i] is r.status, i
        if i < 10:
            np.testing.assert_allclose(br.q[i], r.q, atol=1e-9, rtol=0, err_msg=f"element {i}")
            assert br.iterations[i] == r.iterations, i
        else:
            # out of reach, stretched: a ball joint's twist about the straight arm is free, and the
            # minimal rotation towards a target nearly behind the arm turns rounding into visible
            # differences of q; the reach is the same
            assert br.position_error[i] == pytest.approx(r.position_error, abs=1e-6), i
    assert br.converged.any() and not br.converged.all()


def _mv(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    return (R @ v[:, :, None])[:, :, 0]


def _reference_pass(ch: _Spatial, Q: np.ndarray, T: np.ndarray, ws: float) -> np.ndarray:
    """One constrained-FABRIK iteration in plain numpy over the batch (the module docstring's
    maths, as the batched pass was before it was compiled; kept as an oracle): the tree
    kinematics for the points, CCD's Wahba (``_best_rotation``: its SVD) and the pin rule shared
    with CCD (``pin_angles``, itself checked against a brute-force maximum in test_rotations.py)."""
    from ikcore.compiled import lazy_kernels

    two_pi = 2.0 * np.pi
    model = ch.model
    JI, lengths, L = ch.arrays[4], ch.arrays[5], ch.arrays[6]
    body, n = list(JI[0]), JI.shape[1]
    q = np.array(Q, dtype=float)
    kin = ik.forward_kinematics(model, Q)
    Fj = kin.T_world_frame[:, body]
    P = np.concatenate([Fj[:, :, :3, 3], ik.site_positions(model, kin, [ch.site])], axis=1)
    B = P.copy()
    B[:, n] = T
    for k in range(n - 1, 0, -1):
        nxt = B[:, k + 1]
        if lengths[k] <= 1e-12:
            B[:, k] = nxt
            continue
        d = B[:, k] - nxt
        r = np.sqrt(_dot(d, d))
        ok = r > 1e-12
        u = P[:, k + 1] - P[:, k]
        B[:, k] = np.where(ok[:, None], nxt + d * (lengths[k] / np.where(ok, r, 1.0))[:, None], nxt - u)
    R = np.tile(np.eye(3), (len(Q), 1, 1))
    t = np.zeros((len(Q), 3))
    for k in range(n):
        if not JI[4, k]:
            continue
        m, s0 = int(JI[3, k]), int(JI[2, k])
        sel = [m] if (ws <= 0.0 or m == n) else [m, n]
        w = np.array([1.0, ws])[: len(sel)]
        c = _mv(R, P[:, k]) + t
        rr = (P[:, sel] - P[:, k][:, None]) @ np.swapaxes(R, 1, 2)
        Fr = R @ Fj[:, k, :3, :3]
        ss = B[:, sel] - c[:, None]
        if JI[1, k]:
            sl = slice(s0, s0 + 3)
            Rwj = Fr @ exp_so3(-q[:, sl])
            rn = np.clip(log_so3(np.swapaxes(Rwj, 1, 2) @ _best_rotation(rr, ss, w) @ Fr), L[0, sl], L[1, sl])
            rn = np.where(L[2, sl] != 0.0, rn, q[:, sl])
            q[:, sl] = rn
            D = Rwj @ exp_so3(rn) @ np.swapaxes(Fr, 1, 2)
        else:
            a = Fr[:, :, 2]
            a3 = a[:, None]
            ra = _dot(rr, a3)
            k1 = (_dot(rr, ss) - ra * _dot(ss, a3)) @ w
            k2 = _dot(_cross(a3, rr), ss) @ w
            sc = np.sqrt(_dot(rr, rr) * _dot(ss, ss)) @ w
            act = np.hypot(k1, k2) - k1 > 1e-12 * sc + 1e-300
            qj = q[:, s0]
            th = np.empty(len(qj))
            lo, hi = np.maximum(L[0, s0] - qj, -two_pi), np.minimum(L[1, s0] - qj, two_pi)
            lazy_kernels("_rotations").pin_angles(k1, k2, lo, hi, th)
            th = np.where(act, th, 0.0)
            q[:, s0] = qj + th
            D = exp_so3(a * th[:, None])
            D[~act] = np.eye(3)
        R, t = D @ R, np.where(act[:, None], _mv(D, t - c) + c, t) if not JI[1, k] else _mv(D, t - c) + c
    return q


@pytest.mark.parametrize("name", list(PRESETS))
@pytest.mark.parametrize("site_weight", [0.0, 1.0, 4.0])
def test_the_compiled_pass_equals_the_reference(name: str, site_weight: float) -> None:
    """The one compiled pass gives the numpy reference's q (random starts: no degenerate fit),
    also with locked joints, per-problem targets and one shared target."""
    m = PRESETS[name]()
    rng = np.random.default_rng(41)
    Q = m.random_q(rng, 25)
    T = np.vstack([_reachable(m, 15, seed=42), rng.normal(size=(10, 3)) * 2.0])
    for locked in ((), (1, 4)):
        ctx = Context.make(_problem(m, T[0], locked=locked), FABRIKParams(site_weight=site_weight), T)
        ch = _chain(ctx)
        assert isinstance(ch, _Spatial)
        A = _spatial_pass(ch, Q, T, site_weight)
        assert not np.array_equal(A, Q)
        np.testing.assert_allclose(A, _reference_pass(ch, Q, T, site_weight), atol=1e-11, rtol=0)
        one = _spatial_pass(ch, Q, T[:1], site_weight)  # one target for all
        np.testing.assert_allclose(
            one, _reference_pass(ch, Q, np.tile(T[0], (25, 1)), site_weight), atol=1e-11
        )
        for j in locked:
            np.testing.assert_array_equal(A[:, j], Q[:, j])


def test_a_straight_ball_arm_turns_without_twist() -> None:
    """From the straight rest pose every point lies on one line, so a ball joint fitting two of
    them (its link end and the site) has a whole circle of equally good rotations; the pass takes
    the minimal one, no twist about the arm. (Before, the SVD of the rank-1 fit picked LAPACK's
    arbitrary completion: twists of up to its ±2 rad limit.)"""
    m = presets.ball_arm()
    T = _reachable(m, 12, seed=43)
    ctx = Context.make(_problem(m, T[0]), FABRIKParams(site_weight=1.0), T)
    ch = _chain(ctx)
    assert isinstance(ch, _Spatial)
    A = _spatial_pass(ch, np.tile(m.rest, (len(T), 1)), T, 1.0)
    axis = ik.forward_kinematics(m, m.rest).T_world_frame[0, :3, :3].T @ np.array([0.0, 0.0, 1.0])
    assert np.abs(A[:, 0:3] @ axis).max() < 1e-12  # the shoulder's rotation vector ⊥ the arm
    assert np.linalg.norm(A[:, 0:3], axis=1).min() > 1e-3  # and it did turn


def test_a_single_solve_and_a_batch_run_the_one_compiled_pass(monkeypatch: pytest.MonkeyPatch) -> None:
    from ikcore.compiled import _fabrik, lazy_kernels

    ns = lazy_kernels("_fabrik")
    assert ns.spatial_pass is _fabrik.spatial_pass
    calls: list[int] = []
    kernel = ns.spatial_pass

    def counting(*args: object) -> None:
        calls.append(args[9].shape[0])  # type: ignore[attr-defined]
        kernel(*args)

    monkeypatch.setattr(ns, "spatial_pass", counting)
    m = presets.panda()
    T = _reachable(m, 5, seed=44)
    pr = _problem(m, T[0], max_iterations=60)
    r = solve(pr, READY, FABRIKParams())
    assert r.iterations > 0 and calls == [1] * r.iterations
    calls.clear()
    br = batch_solve(pr, FABRIKMethod(), np.tile(READY, (len(T), 1)), T, FABRIKParams())
    assert calls[0] == len(T) and sum(calls) == int(br.iterations.sum())


def test_one_pass_moves_the_site_towards_the_target() -> None:
    """From rest, one pass takes the tentacle's tip most of the way to a reachable target."""
    m = presets.tentacle()
    T = _reachable(m, 30, seed=51)
    ctx = Context.make(_problem(m, T[0]), FABRIKParams(), T)
    ch = _chain(ctx)
    Q = np.tile(m.rest, (len(T), 1))
    before = np.linalg.norm(_tips(m, Q) - T, axis=1)
    after = np.linalg.norm(_tips(m, _spatial_pass(ch, Q, T, 1.0)) - T, axis=1)  # type: ignore[arg-type]
    assert np.all(after < 0.5 * before)


def _tentacle_path(n: int = 61) -> tuple[ik.Model, np.ndarray, np.ndarray]:
    """A smooth in-limit motion of the tentacle (curled: the tip stays 1.65–2.0 m from the base,
    away from full stretch) and its tip path."""
    m = presets.tentacle()
    k = np.arange(m.nq)
    Q = np.array([0.3 * np.sin(0.4 * k + 2 * np.pi * u) + 0.1 for u in np.linspace(0.0, 1.0, n)])
    return m, Q, _tips(m, Q)


def test_tentacle_tracks_a_smooth_path() -> None:
    """Each solve starts from the previous answer. Measured: 60/60 converged, median 12 passes."""
    m, Q, P = _tentacle_path()
    q = Q[0].copy()
    ok, its = 0, []
    for t in P[1:]:
        r = solve(_problem(m, t), q, FABRIKParams())
        ok += r.status is Status.CONVERGED
        assert m.within_limits(r.q, tol=1e-12)
        its.append(r.iterations)
        q = r.q
    assert ok / (len(P) - 1) >= 0.95
    assert np.median(its) <= 30


def test_locked_joints_stay() -> None:
    m = presets.ball_arm()
    t = _reachable(m, 1, seed=61)[0]
    q0 = np.array([0.2, -0.1, 0.3, -0.5, 0.1, 0.0, 0.2])
    r = solve(_problem(m, t, locked=(0, 3)), q0, FABRIKParams())
    assert r.q[0] == q0[0] and r.q[3] == q0[3]
    assert not np.allclose(r.q, q0)


def test_refuses_prismatic_chains_and_other_goals() -> None:
    m = presets.telescoping_arm()
    with pytest.raises(SolverError, match=r"'extend1'.*prismatic.*'ccd' or 'lm'"):
        solve(_problem(m, np.array([0.3, 0.0, 0.8])), m.rest, FABRIKParams())
    with pytest.raises(SolverError, match="prismatic"):
        solve_batch(_problem(m, np.array([0.3, 0.0, 0.8])), np.tile(m.rest, (3, 1)), None, FABRIKParams())
    t = presets.tentacle()
    with pytest.raises(SolverError, match="pose"):
        solve(Problem(t, (pose_goal("tip", np.eye(4)),)), t.rest, FABRIKParams())
    with pytest.raises(SolverError):
        goals = (position_goal("tip", np.array([0.1, 0.0, 2.0])), position_goal("tip", np.zeros(3)))
        solve(Problem(t, goals), t.rest, FABRIKParams())
