"""A broken solver, to see how the playground reports a bug in your code.

``ikplay --solver assets/examples/broken_solver.py``: the error popup names the exception and
the line below; the previously selected solver stays selected and the app keeps running.

The bug: the Jacobian J has 3 rows (a position goal) and nq columns, so it is not square and
``np.linalg.inv`` raises ``LinAlgError``. (The fix: ``np.linalg.pinv(J)``, or a damped
least-squares step.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ikcore import forward_kinematics
from ikcore.problem import stack_goals
from ikcore.solvers import SolverInfo, SolverParams


@dataclass(frozen=True)
class BrokenParams(SolverParams):
    """No parameters."""


def solve(problem, q0, params, trace, rng):
    """Newton's method with an inverse that does not exist for a non-square J."""
    q = np.array(q0, dtype=float)
    for _ in range(problem.max_iterations):
        es, Js = stack_goals(problem, forward_kinematics(problem.model, q))
        e, J = np.concatenate(es), np.concatenate(Js)
        q = q + np.linalg.inv(J) @ e  # <- the bug: J is (3, nq)
    return q


SOLVER = SolverInfo(
    key="broken_newton",
    name="Broken Newton",
    description="inverts a non-square Jacobian (raises LinAlgError)",
    params_type=BrokenParams,
    solve=solve,
)
