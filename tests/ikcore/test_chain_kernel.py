"""One compiled chain per (model, site): the solvers' single and batched paths, the analysis and
its float32 position sweeps all run the generated code of ONE SerialChain; derived data lives in
the model's table of ikcore.cache, never on the (frozen) model."""

from __future__ import annotations

import dataclasses
import gc
import pickle
import weakref
from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import ikcore as ik
from ikcore import presets
from ikcore.analysis._common import planar_geometry as analysis_planar_geometry
from ikcore.analysis._refine import Task
from ikcore.compiled import kernels
from ikcore.kinematics.chain import SerialChain, serial_chain
from ikcore.kinematics.planar import PlanarGeometry
from ikcore.problem import Problem, pose_goal
from ikcore.solvers import LMParams, solve, solve_batch
from ikcore.solvers.analytic import planar_geometry as solver_planar_geometry
from ikcore.solvers.evaluate import Evaluator

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def _count_calls(chain: SerialChain) -> Counter[str]:
    """Wrap the chain's compiled functions so that every call is counted by name."""
    calls: Counter[str] = Counter()
    for part in (chain._backward,):
        for name in ("position", "position_approach"):
            if name in part:
                fn = part[name]

                def wrapped(*a: Any, _fn: Callable[..., Any] = fn, _name: str = name) -> Any:
                    calls[_name] += 1
                    return _fn(*a)

                part[name] = wrapped
    return calls


def test_the_solvers_batches_and_analysis_share_one_chain(monkeypatch: pytest.MonkeyPatch) -> None:
    m = presets.panda()
    problem = Problem(m, (pose_goal(m.site_names[0], np.eye(4)),))
    ch = serial_chain(m, 0)
    assert ch is not None and serial_chain(m, 0) is ch
    ev = Evaluator(problem)
    assert ev.kernel is ch
    assert all(a is b for a, b in zip(ev.kernel_model[:3], ch.arrays, strict=True))  # the LM kernel's chain
    assert Task(problem).chain is ch  # the analysis' refinement

    calls = _count_calls(ch)
    lm = kernels()
    compiled = lm.chain_eval

    def counted(*a: Any) -> None:
        calls["compiled"] += 1
        compiled(*a)

    monkeypatch.setattr(lm, "chain_eval", counted)
    rng = np.random.default_rng(4)
    Q = m.random_q(rng, 40)
    kin = ik.forward_kinematics(m, Q)
    T = ik.site_transforms(m, kin, [0])[:, 0]
    J = ik.site_jacobians(m, kin, [0])[:, 0]

    T1, J1 = ch.evaluate(Q[:1])  # one configuration: the compiled kernel
    assert calls["compiled"] == 1
    TB, JB = ch.evaluate(Q)  # a batch of 40: the same kernel
    assert calls["compiled"] == 2
    p32 = ch.positions(Q, dtype=np.float32)  # the analysis' float32 position sweep
    p, a = ch.positions(Q, approach=True)
    assert calls["position"] == 1 and calls["position_approach"] == 1
    Ts, Js = ch.evaluate(Q[:8])  # a small batch: the same kernel again
    assert calls["compiled"] == 3

    np.testing.assert_allclose(T1[0], T[0], atol=1e-12)
    np.testing.assert_allclose(J1[0], J[0], atol=1e-12)
    np.testing.assert_allclose(TB, T, atol=1e-12)
    np.testing.assert_allclose(JB, J, atol=1e-12)
    np.testing.assert_allclose(Ts, T[:8], atol=1e-12)
    np.testing.assert_allclose(Js, J[:8], atol=1e-12)
    assert p32.dtype == np.float32
    np.testing.assert_allclose(p32, T[:, :3, 3], atol=2e-5)
    np.testing.assert_allclose(p, T[:, :3, 3], atol=1e-12)
    np.testing.assert_allclose(a, T[:, :3, 2], atol=1e-12)


@pytest.mark.parametrize("make", [presets.telescoping_arm, lambda: presets.planar_chain(30, 0.1)])
def test_every_driver_agrees_with_the_tree_kinematics(make: Callable[[], ik.Model]) -> None:
    """Prismatic joints and a long chain (30 links), batches of 1, 5 and 33."""
    m = make()
    ch = serial_chain(m, 0)
    assert ch is not None
    Q = m.random_q(np.random.default_rng(9), 33)
    kin = ik.forward_kinematics(m, Q)
    T = ik.site_transforms(m, kin, [0])[:, 0]
    J = ik.site_jacobians(m, kin, [0])[:, 0]
    for B in (1, 5, 33):
        TB, JB = ch.evaluate(Q[:B])
        np.testing.assert_allclose(TB, T[:B], atol=1e-12)
        np.testing.assert_allclose(JB, J[:B], atol=1e-12)
        np.testing.assert_allclose(ch.transforms(Q[:B]), T[:B], atol=1e-12)
        p, Jv = ch.position_jacobian_bl(Q[:B])  # the analysis' batch-last layout
        np.testing.assert_allclose(p, T[:B, :3, 3].T, atol=1e-12)
        np.testing.assert_allclose(Jv, J[:B, :3][:, :, ch.qidx].transpose(1, 2, 0), atol=1e-12)
    np.testing.assert_allclose(ch.positions(Q), T[:, :3, 3], atol=1e-12)


def test_a_model_is_a_frozen_value_without_caches() -> None:
    m = presets.panda()
    solve(Problem(m, (pose_goal(m.site_names[0], np.eye(4)),)), READY, LMParams())
    assert not hasattr(m, "__dict__")  # nothing can be hung on a model any more
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.name = "changed"  # type: ignore[misc]
    # a new attribute has no slot to go to (3.11's frozen-slots __setattr__ raises a TypeError)
    with pytest.raises((AttributeError, TypeError)):
        m.cache = {}  # type: ignore[attr-defined]
    assert serial_chain(m, 0) is not None
    assert m._derived  # the solve filled the model's derived table ...
    m2 = pickle.loads(pickle.dumps(m))
    assert m2._derived == {}  # ... which a copy does not carry (compiled code does not pickle)
    assert dataclasses.replace(m, name="edited")._derived == {}
    np.testing.assert_array_equal(m2.dof_mask, m.dof_mask)


def test_derived_data_dies_with_its_model() -> None:
    """The cache never keeps a model alive: after solves with the chain, a batch, the multi-goal
    solver (whose cached context refers back to the model) and an analysis, it is collected."""
    m = presets.panda()
    site = m.site_names[0]
    problem = Problem(m, (pose_goal(site, np.eye(4)),))
    solve(problem, READY, LMParams())
    solve(problem, READY, "prioritized")
    T = np.tile(np.eye(4), (40, 1, 1))
    solve_batch(problem, np.tile(READY, (40, 1)), T, LMParams(auto_restarts=False))
    ik.analysis.reachability_map_2d(m, n_samples=2000)
    ref = weakref.ref(m)
    del m, problem
    gc.collect()
    assert ref() is None


def test_one_planar_description_for_solvers_and_analysis() -> None:
    m = presets.three_link_planar()
    a = solver_planar_geometry(m, 0)
    b = analysis_planar_geometry(m, 0)
    assert isinstance(a, PlanarGeometry) and isinstance(b, PlanarGeometry)
    np.testing.assert_allclose(a.lengths, b.lengths)
    # the analysis reads the same chain about +y (angles from +z towards +x)
    np.testing.assert_allclose(b.axis, [0.0, 1.0, 0.0])
    Q = m.random_q(np.random.default_rng(2), 10)
    tip = ik.site_positions(m, ik.forward_kinematics(m, Q), [0])[:, 0]
    for g in (a, b):
        np.testing.assert_allclose(g.from_plane(g.tip(Q)), tip, atol=1e-12)
    np.testing.assert_allclose(b.tip(Q)[:, ::-1], tip[:, [0, 2]] - b.base, atol=1e-12)
    assert solver_planar_geometry(presets.panda(), 0) is None
    assert analysis_planar_geometry(m, 0) is b  # kept in the model's derived table


def test_position_goal_batch_in_float32_keeps_float32() -> None:
    m = presets.ur5()
    ch = serial_chain(m, 0)
    assert ch is not None
    Q = m.random_q(np.random.default_rng(1), 100).astype(np.float32)
    p, a = ch.positions(Q, approach=True, dtype=np.float32)
    assert p.dtype == np.float32 and a.dtype == np.float32
    kin = ik.forward_kinematics(m, Q.astype(float))
    np.testing.assert_allclose(p, ik.site_positions(m, kin, [0])[:, 0], atol=2e-5)
