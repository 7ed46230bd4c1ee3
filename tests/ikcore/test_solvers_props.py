"""Property-based: no solver returns NaN / inf or breaks its contract, whatever the problem."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ikcore as ik
from ikcore import presets
from ikcore.errors import SolverError
from ikcore.model import JointKind
from ikcore.problem import Problem, Status, orientation_goal, pose_goal, position_goal
from ikcore.solvers import (
    CCDParams,
    DLSParams,
    FABRIKParams,
    JacobianTransposeParams,
    LMParams,
    PseudoInverseParams,
    SDLSParams,
    ThreeLinkParams,
    TwoLinkParams,
    solve,
    solve_batch,
)
from ikcore.solvers.analytic import planar_geometry
from ikcore.spatial import exp_so3, make_transform

from .strategies import random_trees

JACOBIAN = [LMParams(), DLSParams(), DLSParams(adaptive=False), PseudoInverseParams(), SDLSParams(),
            JacobianTransposeParams()]  # fmt: skip


def _sane(model: ik.Model, problem: Problem, r) -> None:
    assert r.q.shape == (model.nq,)
    assert np.all(np.isfinite(r.q))
    assert np.isfinite(r.position_error) and np.isfinite(r.orientation_error)
    if problem.use_limits:
        assert model.within_limits(r.q, tol=1e-9)
    assert r.status.ok == all(g.met for g in r.goals)
    if r.closest_reach is not None:
        assert np.all(np.isfinite(r.closest_reach))


_FAR = st.sampled_from([0.0, 1e-9, 1.0, 3.0, 1e3, 1e9])


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    model=random_trees(max_bodies=6),
    seed=st.integers(0, 2**31 - 1),
    far=_FAR,
    kind=st.sampled_from(["position", "orientation", "pose", "two"]),
    which=st.integers(0, len(JACOBIAN) + 2),
    limits=st.booleans(),
)
def test_random_trees_never_nan(model, seed, far, kind, which, limits) -> None:
    rng = np.random.default_rng(seed)
    s = int(rng.integers(model.ns))
    site = model.site_names[s]
    R = exp_so3(rng.normal(size=3))
    p = rng.normal(size=3) * far
    if kind == "position":
        goals = (position_goal(site, p),)
    elif kind == "orientation":
        goals = (orientation_goal(site, R),)
    elif kind == "pose":
        goals = (pose_goal(site, make_transform(p, R=R)),)
    else:
        other = model.site_names[(s + 1) % model.ns]
        goals = (position_goal(site, p), pose_goal(other, make_transform(-p, R=R), weight=0.5))
    pr = Problem(model, goals, use_limits=limits, max_iterations=30)
    q0 = model.clip_to_limits(rng.uniform(-1.5, 1.5, model.nq)) if rng.random() < 0.7 else model.rest
    params = [*JACOBIAN, CCDParams(), LMParams(jacobian="finite_difference"), FABRIKParams()][which]
    if isinstance(params, FABRIKParams):  # one position goal; a typed refusal only for a slider
        pr = Problem(model, (position_goal(site, p),), use_limits=limits, max_iterations=30)
        path = [j for j in range(model.nb) if model.ancestors_mask[model.site_body[s], j]]
        if any(int(model.joint_kind[j]) in (int(JointKind.PRISMATIC), int(JointKind.FREE)) for j in path):
            with pytest.raises(SolverError, match="revolute and ball joints only"):
                solve(pr, q0, params)
            return
    r = solve(pr, q0, params)
    _sane(model, pr, r)


@pytest.mark.parametrize("params", [*JACOBIAN, CCDParams(), FABRIKParams()])
def test_degenerate_planar_problems(params) -> None:
    chains = [
        ik.chain("zero_link", [1.0, 0.0, 0.5]),  # a zero-length link
        ik.chain("all_zero", [0.0, 0.0]),  # no reach at all
        presets.planar_chain(5),
        presets.two_link_arm(),
    ]
    targets = [np.zeros(3), np.array([0.0, 0.0, 1e9]), np.array([1e9, 0.0, -1e9]),
               np.array([0.0, 0.0, 1.0]), np.array([1e-12, 0.0, 0.0]), np.array([0.3, 2.0, 0.1])]  # fmt: skip
    for m in chains:
        for t in targets:
            for q0 in (m.rest, np.full(m.nq, np.pi)):  # stretched (singular) and folded starts
                pr = Problem(m, (position_goal("tip", t),), max_iterations=40)
                r = solve(pr, q0, params)
                _sane(m, pr, r)
                if np.linalg.norm(t) > 100:
                    assert r.status is not Status.CONVERGED
                    if q0 is m.rest and isinstance(params, LMParams):  # LM recognises it quickly
                        r = solve(dataclasses.replace(pr, max_iterations=300), q0, params)
                        assert r.status is Status.UNREACHABLE, (m.name, t, r.status)


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), B=st.integers(1, 12))
def test_batch_never_nan_and_matches_shapes(seed: int, B: int) -> None:
    m = presets.panda()
    rng = np.random.default_rng(seed)
    T = np.array([make_transform(rng.normal(size=3) * rng.choice([0.1, 1.0, 1e6]), R=exp_so3(rng.normal(size=3)))
                  for _ in range(B)])  # fmt: skip
    Q0 = m.clip_to_limits(rng.uniform(-3, 3, (B, 7)))
    pr = Problem(m, (pose_goal("flange", T[0]),), max_iterations=25)
    r = solve_batch(pr, Q0, T, LMParams(restarts=1))
    assert r.q.shape == (B, 7) and np.all(np.isfinite(r.q))
    assert np.all(m.within_limits(r.q))
    assert np.all(np.isfinite(r.position_error)) and np.all(np.isfinite(r.orientation_error))
    conv = r.converged
    assert np.all(r.position_error[conv] <= 1e-4) and np.all(r.orientation_error[conv] <= 1e-3)


def test_singular_stretched_start_reaches_inner_target() -> None:
    """From the exactly stretched rest pose J has lost rank; the second-order probe bends the arm."""
    m = presets.planar_chain(4)
    t = np.array([0.0, 0.0, 2.0])  # straight above, inside the reach: only bending helps
    for params in (LMParams(), DLSParams(), PseudoInverseParams(), JacobianTransposeParams()):
        r = solve(Problem(m, (position_goal("tip", t),), max_iterations=500), m.rest, params)
        assert r.status is Status.CONVERGED, (type(params).__name__, r.status)


def _nasty_targets(rng: np.random.Generator, n: int, reach: float) -> np.ndarray:
    """n positions (n, 3): reachable, at the origin, on the reach boundary, just outside it, at
    1e9 m, within 1e-12 of the origin — in equal shares, shuffled."""
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    scale = rng.choice([0.5 * reach, 0.0, reach, reach * (1 + 1e-9), reach + 1e-3, 1e9, 1e-12], size=n)
    return d * scale[:, None]


# (method, least share of the known-reachable position / pose targets solved): measured 0.84 / 0.42,
# 0.80 / 0.30, 0.79 / 0.28, 0.77 / 0.27, 0.86 / 0.09, 0.12 / 0.0 and 0.98 / 0.73 from these starts
_BATCH_RATES = [
    (LMParams(), 0.75, 0.3),
    (DLSParams(), 0.7, 0.2),
    (DLSParams(adaptive=False), 0.7, 0.2),
    (PseudoInverseParams(), 0.65, 0.18),
    (SDLSParams(), 0.75, 0.04),
    (JacobianTransposeParams(), 0.06, 0.0),
    (LMParams(restarts=2), 0.9, 0.6),
]


@pytest.mark.parametrize(("params", "pos_rate", "pose_rate"), _BATCH_RATES)
def test_thousands_of_batched_problems_never_nan(params, pos_rate: float, pose_rate: float) -> None:
    """Per method 2,000 position and 1,000 pose problems in two batches on the Panda (limits on),
    from random, stretched (singular) and all-on-a-limit starts, with reachable, boundary, origin
    and far targets: every answer finite and within the limits, every "converged" really within
    tolerance, the reported errors the real ones, nothing beyond the reach reported as
    converged, and most of the targets known to be reachable solved."""
    m = presets.panda()
    rng = np.random.default_rng(5)
    c, radius = ik.reach_sphere(m, "flange")
    reach = radius + 0.4  # the nasty targets reach 0.4 m past the ball every position lies in
    n = 2000
    Q0 = m.random_q(rng, n)
    Q0[::3] = m.clip_to_limits(np.zeros(7))  # the stretched arm: J loses rank
    Q0[1::3] = m.lower  # everything on a limit
    P = c + _nasty_targets(rng, n, reach)
    # a quarter are the flange poses of random in-limit configurations (known to be reachable)
    Tr = ik.site_transforms(m, ik.forward_kinematics(m, m.random_q(rng, n)), [0])[:, 0]
    known = np.arange(n) % 4 == 3
    P[known] = Tr[known, :3, 3]
    for pose in (False, True):
        k = n // 2 if pose else n
        if pose:
            turns = rng.normal(size=(k, 3)) * rng.choice([0.0, 1.0, np.pi], (k, 1))
            R = np.array([exp_so3(v) for v in turns])
            R[known[:k]] = Tr[:k][known[:k], :3, :3]
            T = np.array([make_transform(P[i], R=R[i]) for i in range(k)])
            pr = Problem(m, (pose_goal("flange", T[0]),), max_iterations=30)
        else:
            T = P
            pr = Problem(m, (position_goal("flange", T[0]),), max_iterations=30)
        r = solve_batch(pr, Q0[:k], T, params)
        assert np.all(np.isfinite(r.q)) and np.all(m.within_limits(r.q))
        assert np.all(np.isfinite(r.position_error)) and np.all(np.isfinite(r.orientation_error))
        conv = r.converged
        assert np.all(r.position_error[conv] <= 1e-4) and np.all(r.orientation_error[conv] <= 1e-3)
        Tq = ik.site_transforms(m, ik.forward_kinematics(m, r.q), [0])[:, 0]
        tp = T[:, :3, 3] if pose else T
        assert not conv[np.linalg.norm(tp - c, axis=1) > radius + 1e-6].any()  # out of reach
        np.testing.assert_allclose(
            r.position_error, np.linalg.norm(Tq[:, :3, 3] - tp, axis=1), rtol=1e-6, atol=1e-9
        )
        assert conv[known[:k]].mean() >= (pose_rate if pose else pos_rate)


def test_analytic_solvers_on_thousands_of_degenerate_targets() -> None:
    """The analytic 2-link and 3-link solvers on targets at the origin, on both boundary
    circles, just outside them, far away and off the plane, for arms with equal, unequal and
    zero-length links: never NaN, every listed branch within the limits, a converged answer and
    every branch reproduce the target, and an unreachable one reports a finite closest point."""
    rng = np.random.default_rng(9)
    arms = [presets.two_link_arm(1.0, 0.7), presets.two_link_arm(1.0, 1.0), ik.chain("zero", [1.0, 0.0])]
    for m in arms:
        l1, l2 = (float(x) for x in planar_geometry(m, 0).lengths)
        radii = [
            0.0,
            abs(l1 - l2),
            l1 + l2,
            (l1 + l2) * (1 + 1e-12),
            abs(l1 - l2) * (1 - 1e-12),
            1e9,
            0.5 * (l1 + l2),
        ]
        a = rng.uniform(-np.pi, np.pi, 1200)
        rad = rng.choice(radii, 1200)
        off = rng.choice([0.0, 0.0, 0.0, 0.3], 1200)
        T = np.stack([rad * np.sin(a), off, rad * np.cos(a)], axis=1)
        for q0 in (m.rest, np.array([0.5, np.pi])):
            for i in range(0, 1200, 3):
                pr = Problem(m, (position_goal("tip", T[i]),))
                r = solve(pr, q0, TwoLinkParams())
                _sane(m, pr, r)
                for q in r.solutions:
                    assert np.all(np.isfinite(q)) and m.within_limits(q)
                    if r.status is Status.CONVERGED:
                        tip = ik.site_positions(m, ik.forward_kinematics(m, q))[0]
                        assert np.linalg.norm(tip - T[i]) <= 1e-4
                if r.status is Status.UNREACHABLE:
                    assert r.closest_reach is not None and np.all(np.isfinite(r.closest_reach))
            rb = solve_batch(
                Problem(m, (position_goal("tip", T[0]),)), np.tile(q0, (1200, 1)), T, TwoLinkParams()
            )
            assert np.all(np.isfinite(rb.q))
    m3 = presets.three_link_planar()
    for k in range(600):
        ang = rng.uniform(-np.pi, np.pi)
        rad = rng.choice([0.0, 0.3, 1.3, 2.3, 2.3 * (1 + 1e-12), 5.0, 1e9])
        R = exp_so3(
            np.array([0.0, 1.0, 0.0]) * rng.uniform(-4, 4)
            + np.array([1.0, 0.0, 0.0]) * rng.choice([0.0, 0.4])
        )
        t = make_transform(np.array([rad * np.sin(ang), 0.0, rad * np.cos(ang)]), R=R)
        goal = pose_goal("tip", t) if k % 2 else position_goal("tip", t[:3, 3])
        pr = Problem(m3, (goal,))
        r = solve(pr, m3.rest, ThreeLinkParams())
        _sane(m3, pr, r)
        for q in r.solutions:
            assert np.all(np.isfinite(q))
