"""Every Levenberg–Marquardt driver reads the one rule (:class:`ikcore.solvers.jacobian.LMRule`):
the one-problem loop, the struct-of-arrays batch, the batched iterations (a rest prior, a trace
of a finite-difference solve) and the analysis' multi-start refinement. Changing the rule there
changes them all: a damping that never lets μ fall below 1e6 slows each of them down."""

from __future__ import annotations

import numpy as np
import pytest

from ikcore import presets
from ikcore.analysis._refine import refine
from ikcore.problem import Problem, position_goal
from ikcore.solvers import LMParams, solve, solve_batch
from ikcore.solvers.jacobian import LMRule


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
        "refine": int(refine(p, Q[:8]).iterations.sum()),
    }


def test_every_lm_driver_reads_the_one_rule(monkeypatch: pytest.MonkeyPatch) -> None:
    base = _runs()
    damping = LMRule.damping

    def stiff(self: LMRule, mu, Ec):  # μ never below 1e6: tiny steps
        return damping(self, np.maximum(mu, 1e6) if not isinstance(mu, float) else max(mu, 1e6), Ec)

    monkeypatch.setattr(LMRule, "damping", stiff)
    slow = _runs()
    for name, n in base.items():
        assert slow[name] > n, (name, n, slow[name])
