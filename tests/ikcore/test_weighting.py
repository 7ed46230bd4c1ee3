"""One weighting convention everywhere: a goal of weight w contributes √w·e to the stacked error,
so every solver minimises Σ_i w_i |e_i|².

Two contradictory goals pin it: the cart's hands pulled 10 m apart with 2 m of arms settle where
``w_l r_l = w_r r_r`` (the minimum of ``w_l r_l² + w_r r_r²`` with ``r_l + r_r = 8 m``), so for
weights 1 : 3 the residuals split 6 m : 2 m. A solver that weighted rows by w instead (objective
Σ w² |e|²) would split them 7.2 m : 0.8 m (ratio 9). (The Jacobian methods' target clamping
is switched off here: it shortens each goal's error before weighting, which moves the compromise.)
"""

from __future__ import annotations

import numpy as np
import pytest

from ikcore.analysis._refine import Task, refine
from ikcore.problem import Problem, position_goal
from ikcore.solvers import DLSParams, LMParams, solve, solve_batch
from ikcore.solvers.evaluate import Evaluator
from ikcore.solvers.prioritized.params import PrioritizedParams, WeightedParams

from .multigoal_models import cart_two_arms

W_L, W_R = 1.0, 3.0
Q0 = np.array([0.0, 0.3, 0.2, -0.3, 0.1])


def _problem() -> Problem:
    return Problem(
        cart_two_arms(),
        (position_goal("l_tip", [-5, 0, 1], weight=W_L), position_goal("r_tip", [5, 0, 1], weight=W_R)),
        max_iterations=400,
    )


def _split(res_l: float, res_r: float) -> None:
    assert res_l + res_r == pytest.approx(8.0, abs=1e-3)
    assert res_l / res_r == pytest.approx(W_R / W_L, rel=1e-3)


@pytest.mark.parametrize(
    "params",
    [
        LMParams(auto_restarts=False, max_target_distance=0.0),
        DLSParams(auto_restarts=False, max_target_distance=0.0),
        WeightedParams(),
        PrioritizedParams(),
    ],
    ids=["lm", "dls", "weighted", "prioritized-one-level"],
)
def test_single_solves_minimise_sum_of_w_times_squared_error(params) -> None:
    r = solve(_problem(), Q0, params)
    _split(*(g.position_residual for g in r.goals))


def test_batch_minimises_sum_of_w_times_squared_error() -> None:
    b = solve_batch(
        _problem(), np.stack([Q0, Q0 + 0.05, Q0 - 0.05]), params=LMParams(max_target_distance=0.0)
    )
    for pos in b.position_error:  # the larger residual is the left hand's (6 m)
        assert pos == pytest.approx(6.0, abs=1e-3)


def test_analysis_refinement_minimises_sum_of_w_times_squared_error() -> None:
    p = _problem()
    out = refine(p, np.stack([Q0, Q0 + 0.05]), max_iterations=400)
    ev = Evaluator(p)
    for q in out.Q:
        res = ev.residuals(ev.error(q[None]))[0]
        _split(res[0], res[2])


def test_analysis_task_rows_are_sqrt_w_times_the_goal_error() -> None:
    p = _problem()
    ev = Evaluator(p)
    e, J = ev(Q0[None])
    te, tJ, _, _ = Task(p)(Q0[None])
    np.testing.assert_allclose(te, e * ev.sqrt_w, atol=1e-12)
    np.testing.assert_allclose(tJ, J * ev.sqrt_w[:, None], atol=1e-12)
    np.testing.assert_allclose(ev.sqrt_w, np.repeat(np.sqrt([W_L, W_R]), 3))
