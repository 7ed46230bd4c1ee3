"""The solver benchmark's batch row (``ikplay bench solvers``): its figures are the batch's own."""

from __future__ import annotations

import numpy as np

from ikcore import presets
from ikcore.benchmarks import solvers as bench
from ikcore.solvers import LMParams, solve_batch


def test_the_batch_row_reports_the_mean_iterations_restarts_included(monkeypatch) -> None:
    seen = {}

    def spy(*a, **k):
        r = solve_batch(*a, **k)
        seen["it"] = r.iterations
        return r

    monkeypatch.setattr(bench, "solve_batch", spy)
    row = bench._batch("panda-pose", presets.panda(), True, LMParams(restarts=5), 40)
    its = seen["it"]
    assert row["n"] == 40 and row["solves/s"] > 0
    assert row["mean it"] == round(float(np.mean(its)), 2)
    assert row["median it"] == float(np.median(its))
