"""Every Levenberg–Marquardt driver reads the one rule (:class:`ikcore.solvers.jacobian.LMRule`):
the compiled kernel (one problem, a batch) and the batched numpy iterations (a rest prior, a
finite-difference solve). Changing the rule there changes them all: a damping floor of 1e3
slows each of them down. The analysis' multi-start refinement is a driver of the
Jacobian methods' damped least squares (:class:`ikcore.solvers.jacobian.DLSMethod`), likewise."""

from __future__ import annotations

import numpy as np
import pytest

from ikcore import presets
from ikcore.analysis._refine import refine
from ikcore.problem import Problem, position_goal
from ikcore.solvers import LMParams, solve, solve_batch
from ikcore.solvers.jacobian import DLSMethod, LMRule


def _problem(**kw) -> Problem:
    return Problem(presets.panda(), (position_goal("flange", [0.4, 0.2, 0.5]),), **kw)


def _runs() -> dict[str, int]:
    p = _problem()
    rng = np.random.default_rng(0)
    Q = np.clip(rng.uniform(-1, 1, (96, 7)), p.lower, p.upper)
    plain = LMParams(auto_restarts=False)
    return {
        "single": solve(p, p.model.rest, plain).iterations,
        "batch": int(solve_batch(p, Q, params=plain).iterations.sum()),
        "batched-iterate": solve(_problem(rest_weight=0.01), p.model.rest, plain).iterations,
        "traced-fd": solve(
            p, p.model.rest, LMParams(auto_restarts=False, jacobian="finite_difference")
        ).iterations,
    }


def test_every_lm_driver_reads_the_one_rule(monkeypatch: pytest.MonkeyPatch) -> None:
    """The rule's parameters come from LMRule.of for every driver: the compiled kernel (single
    solves, batches) and the numpy iterations (a rest prior, finite differences). (The kernel's
    compiled formulas are pinned to LMRule's to 1e-12 in test_compiled_lm.)"""
    base = _runs()
    of = LMRule.of

    def stiff(p: LMParams) -> LMRule:  # a damping floor of 1e3: tiny steps
        r = of(p)
        return LMRule(r.sugihara, r.error_weight, 1e3, r.mu_up, r.mu_down)

    monkeypatch.setattr(LMRule, "of", staticmethod(stiff))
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
