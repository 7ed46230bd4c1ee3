"""Every Levenberg–Marquardt driver runs the one compiled rule (:mod:`ikcore.compiled._lm`, its
parameters read once by :func:`ikcore.solvers._lmkernel._params`): a single solve, a batch, the
rest prior, finite differences, several goals on a tree. Changing the rule's parameters there
changes them all: a damping floor of 1e3 slows each of them down. The analysis' multi-start
refinement is a driver of the Jacobian methods' damped least squares
(:class:`ikcore.solvers.jacobian.DLSMethod`), likewise."""

from __future__ import annotations

import numpy as np
import pytest

from ikcore import presets
from ikcore.analysis._refine import refine
from ikcore.compiled._lm import P_FIELDS
from ikcore.problem import Problem, com_goal, position_goal
from ikcore.solvers import LMParams, _lmkernel, solve, solve_batch
from ikcore.solvers.jacobian import DLSMethod, LMMethod
from ikcore.solvers.loop import Method


def _problem(**kw) -> Problem:
    return Problem(presets.panda(), (position_goal("flange", [0.4, 0.2, 0.5]),), **kw)


def _runs() -> dict[str, int]:
    p = _problem()
    rng = np.random.default_rng(0)
    Q = np.clip(rng.uniform(-1, 1, (96, 7)), p.lower, p.upper)
    plain = LMParams(auto_restarts=False)
    h = presets.humanoid()
    tree = Problem(h, (position_goal("l_palm", [0.3, 0.3, 1.0]), com_goal([0.05, 0.0, 0.0], axes="xy")))
    return {
        "single": solve(p, p.model.rest, plain).iterations,
        "batch": int(solve_batch(p, Q, params=plain).iterations.sum()),
        "rest-prior": solve(_problem(rest_weight=0.01), p.model.rest, plain).iterations,
        "finite-differences": solve(
            p, p.model.rest, LMParams(auto_restarts=False, jacobian="finite_difference")
        ).iterations,
        "tree": solve(tree, h.rest, plain).iterations,
        "tree-batch": int(solve_batch(tree, np.tile(h.rest, (4, 1)), params=plain).iterations.sum()),
    }


def test_every_lm_driver_runs_the_one_compiled_rule(monkeypatch: pytest.MonkeyPatch) -> None:
    """The rule's parameters come from _lmkernel._params for every driver, and no numpy LM is
    left: LMMethod's batched numpy hooks are the base class's (propose raises)."""
    assert LMMethod.propose is Method.propose and LMMethod.after is Method.after
    base = _runs()
    params = _lmkernel._params

    def stiff(ctx):  # a damping floor of 1e3: tiny steps
        P = params(ctx).copy()
        P[P_FIELDS.index("damping_min")] = 1e3
        return P

    monkeypatch.setattr(_lmkernel, "_params", stiff)
    slow = _runs()
    for name, n in base.items():
        assert slow[name] > n, (name, n, slow[name])


def test_the_analysis_refinement_reads_the_dls_rule(monkeypatch: pytest.MonkeyPatch) -> None:
    p = _problem()
    Q = np.clip(np.random.default_rng(1).uniform(-1, 1, (8, 7)), p.lower, p.upper)
    base = int(refine(p, Q).iterations.sum())
    direction = DLSMethod._direction

    def stiff(self, ctx, Jf, r, e2):  # λ² grows by 1e4 · |ẽ|²: tiny steps
        return direction(self, ctx, Jf, r, e2 * 1e4)

    monkeypatch.setattr(DLSMethod, "_direction", stiff)
    assert int(refine(p, Q).iterations.sum()) > base
