"""A goal's target rotation is checked every time the target moves (each frame of a drag): the
check in Python floats gives numpy's verdict (``allclose(R Rᵀ, I, atol=1e-6)`` and det ≥ 0)."""

from __future__ import annotations

import numpy as np
import pytest

import ikcore as ik
from ikcore.problem import _rotation_ok, orientation_goal, pose_goal
from ikcore.spatial import exp_so3


def _numpy_verdict(R: np.ndarray) -> bool:
    return bool(np.allclose(R @ R.T, np.eye(3), atol=1e-6) and np.linalg.det(R) >= 0)


def test_the_float_check_agrees_with_numpy() -> None:
    rng = np.random.default_rng(0)
    agree = 0
    for k in range(2000):
        R = exp_so3(rng.normal(size=3) * 2.0)
        scale = 10.0 ** rng.uniform(-8, -3)  # around the tolerance: some pass, some fail
        R = R + rng.normal(size=(3, 3)) * scale
        if k % 5 == 0:
            R = R * np.array([1.0, 1.0, -1.0])  # a reflection (det −1)
        assert _rotation_ok(R.tolist()) == _numpy_verdict(R), R
        agree += _numpy_verdict(R)
    assert 100 < agree < 1900  # both verdicts were exercised


@pytest.mark.parametrize("make", [orientation_goal, pose_goal])
def test_a_reflection_or_a_sheared_target_is_refused(make) -> None:
    for bad in (np.diag([1.0, 1.0, -1.0]), np.array([[1.0, 0.01, 0], [0, 1, 0], [0, 0, 1]])):
        T = np.eye(4)
        T[:3, :3] = bad
        with pytest.raises(ik.InputError, match="not orthonormal with det"):
            make("tip", T if make is pose_goal else bad)
    g = make("tip", np.eye(4) if make is pose_goal else np.eye(3))
    g.with_target(np.eye(4) if make is pose_goal else np.eye(3))  # a proper rotation passes
