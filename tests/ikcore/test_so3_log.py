"""The one SO(3) log / exp pair of ikcore.spatial: the batched log, its Python-float form and the
exp agree at every angle (0, small, generic, near π, exactly π), and the solvers use no other."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ikcore.solvers._soa as soa
import ikcore.solvers.evaluate as evaluate
import ikcore.solvers.fabrik_spatial as fabrik_spatial
import ikcore.solvers.prioritized as prioritized
from ikcore.solvers.prioritized import diagnosis, levels, params, rule
from ikcore.spatial import exp_so3, log_so3, log_so3_floats


def _vectors() -> np.ndarray:
    rng = np.random.default_rng(8)
    axes = rng.normal(size=(12, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = [0.0, 1e-9, 1e-5, 0.3, 2.0, math.pi - 2e-3, math.pi - 1e-5, math.pi]
    return np.concatenate([axes * a for a in angles])  # 96 rotation vectors


def test_batched_and_float_logs_agree_and_invert_exp() -> None:
    r = _vectors()
    R = exp_so3(r)
    w = log_so3(R)  # 96 rotations: the numpy path
    wf = np.array([log_so3_floats(*M.ravel().tolist()) for M in R])  # one by one: the float path
    np.testing.assert_allclose(w, wf, atol=1e-12)
    np.testing.assert_allclose(exp_so3(w), R, atol=1e-12)  # exp ∘ log = id (at π: either sign)
    theta = np.linalg.norm(r, axis=1)
    np.testing.assert_allclose(np.linalg.norm(w, axis=1), theta, atol=1e-9)
    away = theta < math.pi - 1e-6  # below π the vector itself comes back
    np.testing.assert_allclose(w[away], r[away], atol=1e-9)
    # leading shapes: one rotation, a few (float path) and a (2, 48) batch
    np.testing.assert_allclose(log_so3(R[5]), w[5], atol=1e-15)
    np.testing.assert_allclose(log_so3(R[:4]), w[:4], atol=1e-15)
    np.testing.assert_allclose(log_so3(R.reshape(2, 48, 3, 3)), w.reshape(2, 48, 3), atol=1e-15)


@pytest.mark.parametrize(
    "module", [evaluate, soa, prioritized, params, levels, rule, diagnosis, fabrik_spatial]
)
def test_the_solvers_carry_no_log_or_exp_of_their_own(module: object) -> None:
    own = {"fast_log_so3", "_log_floats", "_log1", "_log_soa", "_log_few", "_rodrigues"}
    assert not own & set(vars(module))


def test_the_kernels_compile_the_one_scalar_log_and_rodrigues() -> None:
    """The compiled kernels carry no log or Rodrigues of their own: ``_tree._log`` and
    ``_tree._rod`` are :func:`ikcore.spatial.log_so3_floats` and
    :func:`ikcore.spatial.rodrigues_floats` compiled, and the scalar Rodrigues coefficients are
    the batched ones (the exp of ``exp_so3``) at 0, small, generic and near-π angles."""
    from ikcore.compiled import _tree
    from ikcore.spatial import _rodrigues_coefficients, rodrigues_floats

    assert _tree._log.py_func is log_so3_floats
    assert _tree._rod.py_func is rodrigues_floats
    r = _vectors()
    theta = np.linalg.norm(r, axis=1)
    abc = np.array([rodrigues_floats(*v) for v in r.tolist()])
    np.testing.assert_allclose(abc, np.stack(_rodrigues_coefficients(theta), axis=1), rtol=1e-13, atol=1e-15)
