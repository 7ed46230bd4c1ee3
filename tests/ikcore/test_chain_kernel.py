"""One compiled chain per (model, site): the solvers' single and batched paths, the analysis and
its float32 position sweeps all run the compiled kinematics of ONE SerialChain (one joint step,
ikcore.compiled._lm._joint_row, for the pose kernel and the position sweep); derived data lives in
the model's table of ikcore.cache, never on the (frozen) model."""

from __future__ import annotations

import dataclasses
import gc
import importlib.util
import math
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
from ikcore.compiled import _lm, _sweep, kernels, lazy_kernels
from ikcore.kinematics.chain import serial_chain
from ikcore.kinematics.planar import PlanarGeometry
from ikcore.problem import Problem, pose_goal
from ikcore.solvers import LMParams, solve, solve_batch
from ikcore.solvers.analytic import planar_geometry as solver_planar_geometry
from ikcore.solvers.evaluate import Evaluator

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def test_the_solvers_batches_and_analysis_share_one_chain(monkeypatch: pytest.MonkeyPatch) -> None:
    m = presets.panda()
    problem = Problem(m, (pose_goal(m.site_names[0], np.eye(4)),))
    ch = serial_chain(m, 0)
    assert ch is not None and serial_chain(m, 0) is ch
    ev = Evaluator(problem)
    assert ev.kernel is ch
    assert all(a is b for a, b in zip(ev.kernel_model[:3], ch.arrays, strict=True))  # the LM kernel's chain
    assert Task(problem).chain is ch  # the analysis' refinement

    calls: Counter[str] = Counter()
    lm = kernels()

    def counting(fn: Callable[..., None], key: str) -> Callable[..., None]:
        def counted(*a: Any) -> None:
            calls[key] += 1
            fn(*a)

        return counted

    monkeypatch.setattr(lm, "chain_eval", counting(lm.chain_eval, "compiled"))
    sweep = lazy_kernels("_sweep")
    monkeypatch.setattr(sweep, "chain_points", counting(sweep.chain_points, "sweep"))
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
    assert calls["sweep"] == 1
    p, a = ch.positions(Q, approach=True)  # float64 positions: the pose kernel
    assert calls["compiled"] == 3
    Ts, Js = ch.evaluate(Q[:8])  # a small batch: the same kernel again
    assert calls["compiled"] == 4 and calls["sweep"] == 1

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


def _ulp32(x: np.ndarray) -> np.ndarray:
    """The float32 spacing at |x| (float64)."""
    return np.spacing(np.abs(x).astype(np.float32)).astype(float)


@pytest.mark.parametrize(
    "make",
    [
        presets.panda,
        presets.ur5,
        presets.telescoping_arm,
        presets.three_link_planar,
        lambda: presets.planar_chain(30, 0.1),
    ],
)
def test_the_float32_sweep_is_the_pose_kernel_rounded(make: Callable[[], ik.Model]) -> None:
    """The float32 position sweep (ikcore.compiled._sweep) is the pose kernel's float64 kinematics
    at the float32 configurations, rounded once: within half a float32 ulp (the generated float32
    code it replaced computed in float32 throughout: several ulp off). 700 configurations: two
    whole blocks of 256 and a part one. The float64 positions are the pose kernel's, bit for bit."""
    m = make()
    ch = serial_chain(m, 0)
    assert ch is not None
    Q = m.random_q(np.random.default_rng(5), 700)
    Q32 = Q.astype(np.float32)
    T = ch.transforms(Q32.astype(float))
    p, a = ch.positions(Q32, approach=True, dtype=np.float32)
    assert p.dtype == np.float32 and a.dtype == np.float32 and p.shape == a.shape == (700, 3)
    # each coordinate contiguous (the (3, B) rows the kernel writes, transposed): the maps reduce
    # and bin per coordinate, which over C-ordered (B, 3) float32 rows numpy does ~100x slower
    assert p.flags.f_contiguous and a.flags.f_contiguous
    for got, want in ((p, T[:, :3, 3]), (a, T[:, :3, 2])):
        assert np.all(np.abs(got - want) <= 0.5 * _ulp32(want) + 1e-12)
    np.testing.assert_array_equal(ch.positions(Q32, dtype=np.float32), p)  # without the axes: the same
    p64, a64 = ch.positions(Q, approach=True)
    T64 = ch.transforms(Q)
    np.testing.assert_array_equal(p64, T64[:, :3, 3])
    np.testing.assert_array_equal(a64, T64[:, :3, 2])
    assert ch.positions(Q[:0], dtype=np.float32).shape == (0, 3)
    with pytest.raises(ik.InputError, match=r"float32 or np\.float64"):
        ch.positions(Q, dtype=np.float16)
    with pytest.raises(ik.InputError, match=r"Q must have shape"):
        ch.positions(Q[:, :-1], dtype=np.float32)  # (before: a bare IndexError)
    np.testing.assert_array_equal(ch.positions(Q32[0], dtype=np.float32), p[:1])


def test_the_sweep_and_the_pose_kernel_share_one_joint_step() -> None:
    """One coding of the chain kinematics: the pose kernel (_kin) and the position sweep
    (chain_points) both step the frame with _lm._joint_row; no generated code is left."""
    assert _sweep._joint_row is _lm._joint_row
    assert "_joint_row" in _lm._kin.py_func.__code__.co_names
    assert "_joint_row" in _sweep.chain_points.py_func.__code__.co_names
    for helper in (_sweep._sincos, _lm._joint_row):  # compile time: no wrappers, no refcounts
        assert helper.targetoptions.get("no_cpython_wrapper") and helper.targetoptions.get("_nrt") is False
    assert set(_sweep.SIGNATURES) == {"chain_points"}
    # lazy: not among the solvers' kernels (a cold cache's first solve does not compile it)
    assert _sweep.LAZY and not hasattr(kernels(), "chain_points")
    assert importlib.util.find_spec("ikcore.kinematics._codegen") is None
    for gone in ("source", "_backward", "label"):
        assert not hasattr(serial_chain(presets.panda(), 0), gone)


def test_the_sweep_sine_and_cosine() -> None:
    """_sweep._sincos (the vectorisable polynomial) within 2 float64 ulp of the C library's over
    ±20 rad, next to multiples of π/2 and up to its range; beyond the range and for non-finite
    angles the sweep takes the C library's values (a two-link arm: its tip is the angles' cos / sin)."""
    import numba

    @numba.njit(cache=False)
    def sincos(x: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
        for i in range(x.shape[0]):
            out[0, i], out[1, i] = _sweep._sincos(x[i])

    rng = np.random.default_rng(3)
    k = np.arange(-40, 41) * (math.pi / 2)
    x = np.concatenate(
        [
            np.linspace(-20, 20, 40_001),
            k,
            np.nextafter(k, np.inf),
            np.nextafter(k, -np.inf),
            k + 1e-9,
            rng.uniform(-_sweep.SINCOS_RANGE, _sweep.SINCOS_RANGE, 20_000),
        ]
    )
    out = np.empty((2, x.size))
    sincos(x, out)
    assert np.abs(out[0] - np.sin(x)).max() <= 4.5e-16
    assert np.abs(out[1] - np.cos(x)).max() <= 4.5e-16

    m = presets.two_link_arm()
    ch = serial_chain(m, 0)
    assert ch is not None
    Q = np.array([[1e12 + 0.5, 0.3], [-3e15, 1e7], [0.2, 2e5], [np.nan, 0.0], [np.inf, 0.1]])
    p = ch.positions(Q.astype(np.float32), dtype=np.float32)
    want = ch.transforms(Q.astype(np.float32).astype(float))[:, :3, 3]
    assert np.all(np.abs(p[:3] - want[:3]) <= 0.5 * _ulp32(want[:3]) + 1e-12)
    assert np.isnan(p[3:]).any(axis=1).all()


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
