"""The one-joint rotation rules (:mod:`ikcore.compiled._rotations`): one coding each, shared by
CCD's sweep and FABRIK's compiled passes, and right against plain references (a brute-force
maximum over a fine grid for the pin rule; the defining properties for the minimal rotation)."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

import ikcore as ik
from ikcore import presets
from ikcore.compiled import lazy_kernels
from ikcore.problem import Problem, position_goal
from ikcore.solvers import CCDParams, solve


def test_ccd_and_fabrik_share_one_coding_of_each_rule(monkeypatch: pytest.MonkeyPatch) -> None:
    """CCD has no pin rule or single-pair rotation of its own; FABRIK's kernel imports the very
    helpers the batched entry points loop over; a CCD solve (pins, a ball with one position
    goal) calls those entry points; the cache digest covers the new file."""
    import ikcore.compiled as c
    from ikcore.compiled import _fabrik, _rotations
    from ikcore.solvers import ccd

    assert not hasattr(ccd, "_pin_angle")
    assert "arctan2" not in inspect.getsource(ccd)  # (both numpy copies were built on it)
    assert _fabrik._pin_angle is _rotations._pin_angle
    assert _fabrik._minimal_rotation is _rotations._minimal_rotation
    assert "_pin_angle" in _rotations.pin_angles.py_func.__code__.co_names
    assert "_minimal_rotation" in _rotations.minimal_rotations.py_func.__code__.co_names
    assert "_rotations" in c._MODULES and c._MODULES.index("_rotations") < c._MODULES.index("_fabrik")

    ns = lazy_kernels("_rotations")
    calls = {"pin_angles": 0, "minimal_rotations": 0}
    for name in calls:
        real = getattr(ns, name)

        def counted(*args, _real=real, _name=name):
            calls[_name] += 1
            return _real(*args)

        monkeypatch.setattr(ns, name, counted)
    for m, calls_of in ((presets.ball_arm(), "minimal_rotations"), (presets.two_link_arm(), "pin_angles")):
        target = ik.site_transforms(m, ik.forward_kinematics(m, m.random_q(np.random.default_rng(3), 1)), [0])
        problem = Problem(m, (position_goal(m.site_names[0], target[0, 0, :3, 3]),))
        solve(problem, m.random_q(np.random.default_rng(4), 1)[0], CCDParams(time_budget=0.0))
        assert calls[calls_of] > 0, calls_of


def _objective(k1: float, k2: float, th: np.ndarray | float) -> np.ndarray | float:
    return k1 * np.cos(th) + k2 * np.sin(th)


def _pin_cases() -> list[tuple[float, float, float, float]]:
    rng = np.random.default_rng(16)
    cases = [
        (0.0, 0.0, -1.0, 1.0),  # k1 = k2 = 0: every θ optimal
        (0.0, 0.0, 0.0, 0.0),
        (1.0, 2.0, 0.0, 0.0),  # a_lo = a_hi
        (-1.0, 1e-3, 0.0, 0.0),
        (-1.0, 1e-9, -1.0, 1.0),  # θ* ≈ π, outside: the end with the larger objective
        (-1.0, -1e-9, -1.0, 1.0),
        (-1.0, 0.3, -0.2, 0.5),  # θ* excluded by both ends
        (0.2, -1.0, 0.0, 1.0),  # θ* = -1.37 excluded
        (-1.0, -0.1, -0.5, 3.2),  # θ* = -2.94, θ* + 2π = 3.34: both excluded
        (-1.0, -0.1, -0.5, 3.5),  # θ* + 2π = 3.34 allowed
        (-1.0, 0.1, -3.5, 0.5),  # θ* − 2π = -3.34 allowed
        (3.0, 4.0, -2 * math.pi, 2 * math.pi),
    ]
    for _ in range(300):
        k1, k2 = rng.normal(size=2) * 10.0 ** rng.uniform(-3, 2)
        a_lo, a_hi = -rng.uniform(0, 2 * math.pi), rng.uniform(0, 2 * math.pi)
        cases.append((float(k1), float(k2), float(a_lo), float(a_hi)))
    return cases


def test_the_pin_rule_is_the_brute_force_maximum_within_the_bounds() -> None:
    """``pin_angles`` gives, per case, an angle within [a_lo, a_hi] whose objective is at least
    the best of 200,001 grid angles there (the exact maximum is at least that) — also for
    a_lo = a_hi, k1 = k2 = 0, bounds that exclude θ* = atan2(k2, k1) and its 2π shifts."""
    cases = np.array(_pin_cases())
    k1, k2, a_lo, a_hi = (np.ascontiguousarray(cases[:, i]) for i in range(4))
    th = np.empty(len(cases))
    lazy_kernels("_rotations").pin_angles(k1, k2, a_lo, a_hi, th)
    for i in range(len(cases)):
        assert a_lo[i] <= th[i] <= a_hi[i], (cases[i], th[i])
        grid = np.linspace(a_lo[i], a_hi[i], 200_001)
        best = float(np.max(_objective(k1[i], k2[i], grid)))
        scale = math.hypot(k1[i], k2[i])
        assert _objective(k1[i], k2[i], th[i]) >= best - 1e-12 * scale - 1e-300, (cases[i], th[i])
    assert th[0] == 0.0 and th[1] == 0.0 and th[2] == 0.0 and th[3] == 0.0
    assert th[4] == 1.0 and th[5] == -1.0  # the end nearer θ* across the gap
    assert th[9] == pytest.approx(math.atan2(-0.1, -1.0) + 2 * math.pi, abs=1e-15)
    assert th[10] == pytest.approx(math.atan2(0.1, -1.0) - 2 * math.pi, abs=1e-15)


@pytest.mark.parametrize("scale", [1.0, 1e-3])
def test_the_minimal_rotation_takes_x_to_y_by_the_angle_between_them(scale: float) -> None:
    """``minimal_rotations``: a rotation (orthonormal, det 1) taking x̂ to ŷ about x × y by the
    angle between them (trace 1 + 2 cos ∠(x, y)), at metres and millimetres; y opposite x: a half
    turn about an axis ⊥ x; y along x or a zero vector: the identity."""
    rng = np.random.default_rng(7)
    X = rng.normal(size=(400, 3)) * scale
    Y = rng.normal(size=(400, 3)) * scale
    Y[:20] = -2.0 * X[:20]  # opposite
    X[20:23] = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]) * scale  # along the axes, opposite
    Y[20:23] = -X[20:23]
    Y[23:30] = 3.0 * X[23:30]  # along x
    X[30:33] = 0.0  # zero vectors
    Y[33:35] = 0.0
    D = np.empty((len(X), 3, 3))
    lazy_kernels("_rotations").minimal_rotations(X, Y, D)
    np.testing.assert_allclose(D @ np.swapaxes(D, 1, 2), np.broadcast_to(np.eye(3), D.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(D), 1.0, atol=1e-12)
    moving = np.r_[0:30, 35:400]
    xh = X[moving] / np.linalg.norm(X[moving], axis=1)[:, None]
    yh = Y[moving] / np.linalg.norm(Y[moving], axis=1)[:, None]
    np.testing.assert_allclose((D[moving] @ xh[:, :, None])[:, :, 0], yh, atol=1e-12)
    cos = np.clip(np.sum(xh * yh, axis=1), -1.0, 1.0)
    np.testing.assert_allclose(np.trace(D[moving], axis1=1, axis2=2), 1.0 + 2.0 * cos, atol=1e-12)
    gen = np.r_[35:400]  # the axis: x × y (fixed by D)
    ax = np.cross(X[gen], Y[gen])
    np.testing.assert_allclose((D[gen] @ ax[:, :, None])[:, :, 0], ax, atol=1e-12 * scale**2)
    np.testing.assert_allclose(D[23:35], np.broadcast_to(np.eye(3), (12, 3, 3)), atol=0.0)


def test_ccds_single_pair_ball_fit_is_the_shared_rule_and_keeps_a_centred_site() -> None:
    """CCD's one-pair Wahba fit is the compiled minimal rotation (same numbers); a site or target
    within 1e-12 m of the ball's centre (rounding noise, no direction) keeps the joint, as CCD's
    numpy copy did (the shared rule alone would turn the ball after the noise vector)."""
    from ikcore.solvers.ccd import _best_rotation

    rng = np.random.default_rng(5)
    X = rng.normal(size=(50, 1, 3))
    Y = rng.normal(size=(50, 1, 3))
    X[:3, 0] = [[1e-14, 0.0, 0.0], [0.0, -3e-13, 2e-13], [5e-13, 0.0, 0.0]]
    Y[3:5, 0] = [[0.0, 4e-13, 0.0], [1e-15, 0.0, 1e-15]]
    D = np.empty((50, 3, 3))
    lazy_kernels("_rotations").minimal_rotations(
        np.ascontiguousarray(X[:, 0]), np.ascontiguousarray(Y[:, 0]), D
    )
    R = _best_rotation(X, Y, np.ones(1))
    np.testing.assert_array_equal(R[5:], D[5:])
    np.testing.assert_array_equal(R[:5], np.broadcast_to(np.eye(3), (5, 3, 3)))
    assert not np.allclose(D[:5], np.eye(3))  # (what the shared rule alone gives there)
