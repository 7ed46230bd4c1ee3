"""The prioritized solver's shortcuts give the answers of the long way (issues 13 / 18: its speed).

Each shortcut — proofs asked per unmet goal, the context reused across a drag, the diagnosis
made when asked — is checked against what the solver computed without it."""

from __future__ import annotations

import numpy as np

from ikcore import presets
from ikcore.problem import Problem, Status, position_goal
from ikcore.solvers import prioritized as P
from ikcore.solvers.iterative import proven_unreachable


def test_a_proof_of_one_goal_is_that_goals_entry_of_the_whole_problem() -> None:
    """``_proven`` asks ``proven_unreachable`` for one goal at a time (the settled status needs
    the unmet goals only, and stops at the first without a proof): each answer must be the goal's
    entry of the whole problem's answer — a beyond-reach goal proven, a reachable one not."""
    arm = presets.ball_arm()
    goals = (
        position_goal("palm", [2.0, 0.0, 1.2]),  # 1.25 m beyond the 0.75 m arm: proven
        position_goal("palm", [0.2, 0.1, 0.6], priority=2),  # reachable, held back by goal 0
    )
    problem = Problem(arm, goals)
    r = P.solve(problem, arm.rest + 0.1)
    whole = proven_unreachable(problem, r.q)
    assert whole.tolist() == [True, False]
    ctx = P._context(problem, "priority")
    assert [P._proven(problem, ctx, r.q, i) for i in (1, 0)] == [False, True]
    assert r.status is Status.STALLED  # goal 1 unmet without a proof: not UNREACHABLE
    assert r.goals[0].reason.startswith("out of reach")
    assert np.all(np.isfinite(r.q))


def test_the_bare_eigh_is_numpys_eigh() -> None:
    """``nullspace._eigh`` calls the gufunc behind ``np.linalg.eigh`` without its checks: the
    values and vectors must be numpy's, bit for bit (the null-space step's projectors and
    damped steps are built from them)."""
    from ikcore.solvers.nullspace import _eigh

    rng = np.random.default_rng(7)
    for m in (1, 2, 8, 12):
        A = rng.normal(size=(m, 40))
        G = A @ A.T
        w, U = _eigh(G)
        w0, U0 = np.linalg.eigh(G)
        assert np.array_equal(w, w0) and np.array_equal(U, U0)
