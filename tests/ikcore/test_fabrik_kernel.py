"""FABRIK's compiled passes (:mod:`ikcore.compiled._fabrik`) as kernels: covered by the cache's
digest, compiled lazily (the LM's first use does not compile them; the first FABRIK solve and
``--warm`` do), few entry points, every helper ``inner``."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest


def test_the_cache_digest_covers_the_fabrik_kernels(monkeypatch: pytest.MonkeyPatch) -> None:
    """numba's cache checks a function's own file only; the one digest of every kernel source
    must include _fabrik.py, or an edit there would load stale machine code."""
    import ikcore.compiled as c

    read: list[str] = []
    real = Path.read_bytes

    def spy(self: Path) -> bytes:
        read.append(self.name)
        return real(self)

    monkeypatch.setattr(Path, "read_bytes", spy)
    c._digest()
    assert "_fabrik.py" in read and "_lm.py" in read and "_tree.py" in read


def test_the_lm_does_not_compile_fabrik_and_the_first_fabrik_solve_does() -> None:
    """In a fresh process: :func:`ikcore.compiled.kernels` (the LM's) leaves FABRIK's entry
    points uncompiled and unloaded; the first FABRIK solve brings both in (the module is one
    unit), a spatial one then compiles nothing more; and
    :func:`ikcore.compiled.warm` (``--warm``) covers them."""
    code = textwrap.dedent(
        """
        import numpy as np
        import ikcore.compiled as c
        from ikcore import presets
        from ikcore.problem import Problem, position_goal
        from ikcore.solvers import FABRIKParams, LMParams, solve
        from ikcore.compiled import _fabrik as F
        m = presets.two_link_arm()
        pr = Problem(m, (position_goal("tip", np.array([1.0, 0.0, 1.0])),))
        solve(pr, m.rest, LMParams())
        print(len(F.planar_pass.signatures), len(F.spatial_pass.signatures), hasattr(c.kernels(), "planar_pass"))
        solve(pr, m.rest, FABRIKParams())
        print(len(F.planar_pass.signatures), len(F.spatial_pass.signatures))
        t = presets.tentacle()
        solve(Problem(t, (position_goal("tip", np.array([0.3, 0.0, 1.5])),)), t.rest, FABRIKParams())
        print(c.lazy_kernels("_fabrik").spatial_pass is F.spatial_pass, len(F.spatial_pass.signatures))
        print(sorted(vars(c.warm()).keys() & {"lm_batch", "planar_pass"}), c.cache_is_warm())
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines() == ["0 0 False", "1 1", "True 1", "['lm_batch'] True"], out.stdout


def test_two_entry_points_and_every_helper_inner() -> None:
    """Compile time: FABRIK has two entry points (planar, spatial) with one signature each; every
    helper only kernels call — its own and the rotation rules it shares with CCD
    (:mod:`ikcore.compiled._rotations`) — is ``inner`` (no reference counting, no Python / C
    wrapper)."""
    from numba.core.registry import CPUDispatcher

    from ikcore.compiled import _fabrik, _rotations

    assert set(_fabrik.SIGNATURES) == {"planar_pass", "spatial_pass"} and _fabrik.LAZY
    assert set(_rotations.SIGNATURES) == {"pin_angles", "minimal_rotations"} and _rotations.LAZY
    seen = 0
    for mod in (_fabrik, _rotations):
        for name, disp in vars(mod).items():
            if not isinstance(disp, CPUDispatcher) or disp.py_func.__module__ != mod.__name__:
                continue
            opts = disp.targetoptions
            if name in mod.SIGNATURES:
                assert not opts.get("no_cpython_wrapper"), name
            else:
                seen += 1
                assert opts.get("no_cpython_wrapper") and opts.get("_nrt") is False, (name, opts)
    assert seen >= 5


@pytest.mark.parametrize("scale", [1.0, 1e-3])
def test_the_two_pair_wahba_fit_equals_the_svd_at_any_scale(scale: float) -> None:
    """The ball joints' two-pair fit (``_wahba2``, closed form) gives the SVD's optimum
    (:func:`ikcore.solvers.ccd._best_rotation`) for vectors of metres and of millimetres. (With
    absolute thresholds on the unnormalised cross products, ~30 % of the 1 mm pairs were taken
    as parallel: off the optimum by up to 0.76 of the objective's scale.)"""
    import numba

    from ikcore.compiled import _fabrik
    from ikcore.solvers.ccd import _best_rotation

    @numba.njit
    def fit(X, Y, w):  # pragma: no cover - compiled
        A = np.empty((3, 3))
        D = np.empty((3, 3))
        _fabrik._wahba2(X, Y, w, A, D)
        return D

    rng = np.random.default_rng(12)
    X = rng.normal(size=(300, 2, 3)) * scale
    Y = rng.normal(size=(300, 2, 3)) * scale
    w = np.array([1.0, 0.7])
    R = _best_rotation(X, Y, w)
    D = np.array([fit(X[i], Y[i], w) for i in range(len(X))])
    np.testing.assert_allclose(D @ np.swapaxes(D, 1, 2), np.broadcast_to(np.eye(3), D.shape), atol=1e-12)
    np.testing.assert_allclose(D, R, atol=1e-9)  # (random pairs: the optimum is unique)
