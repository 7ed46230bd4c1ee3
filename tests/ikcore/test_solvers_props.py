"""Property-based: no solver returns NaN / inf or breaks its contract, whatever the problem."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ikcore as ik
from ikcore import presets
from ikcore.problem import Problem, Status, orientation_goal, pose_goal, position_goal
from ikcore.solvers import (
    CCDParams,
    DLSParams,
    FABRIKParams,
    JacobianTransposeParams,
    LMParams,
    PseudoInverseParams,
    SDLSParams,
    solve,
    solve_batch,
)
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


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    model=random_trees(max_bodies=6),
    seed=st.integers(0, 2**31 - 1),
    far=_FAR,
    kind=st.sampled_from(["position", "orientation", "pose", "two"]),
    which=st.integers(0, len(JACOBIAN) + 1),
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
    params = [*JACOBIAN, CCDParams(), LMParams(jacobian="finite_difference")][which]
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


@settings(max_examples=25, deadline=None)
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
