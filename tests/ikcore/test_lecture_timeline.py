"""ikcore.trajectory.fit_spline honours the problem's time budget (the timeline's spline fit)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ikcore import presets
from ikcore.problem import Problem, Status, position_goal
from ikcore.trajectory import SplineParams, fit_spline


def _samples(n: int = 12) -> list:
    a = np.linspace(0.0, 2 * np.pi, n)
    pts = np.stack([1.2 + 0.3 * np.cos(a), np.zeros(n), 0.9 + 0.3 * np.sin(a)], axis=1)
    return [(position_goal("tip", p),) for p in pts]


def test_a_spent_budget_stops_the_fit_and_says_so() -> None:
    m = presets.two_link_arm()
    base = Problem(m, (position_goal("tip", [1.2, 0.0, 0.9]),))
    q0 = np.array([0.9, 0.6])
    params = SplineParams(n_control=6, fix_start=False)
    free = fit_spline(base, _samples(), q0, params)
    assert free.iterations > 1
    tight = fit_spline(dataclasses.replace(base, time_budget=1e-9), _samples(), q0, params)
    assert tight.iterations == 1  # any iteration takes longer than a nanosecond
    assert tight.status is Status.TIME_BUDGET  # a loop is not met after one step: not "converged"
    assert not all(r.met for row in tight.reports for r in row)
