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


def _cart_stalled():
    from .multigoal_models import cart_two_arms

    p = Problem(
        cart_two_arms(),
        (
            position_goal("l_tip", [-5, 0, 1], priority=1),
            position_goal("r_tip", [5, 0, 1], weight=3.0, priority=2),
        ),
    )
    return p, np.array([0.0, 0.3, 0.2, -0.3, 0.1])


def test_the_diagnosis_is_made_when_a_reason_is_read_and_is_the_eager_one(monkeypatch) -> None:
    """An unmet answer's reasons are diagnosed on first read, once, and they are what diagnosing
    the final state right away gives; the status and the message (which names the unmet goals,
    shown every frame) are made without them."""
    p, q0 = _cart_stalled()
    params = P.PrioritizedParams()
    st = P.start(p, q0, params)
    while st.done is None:
        st = P.step(p, st, params)
    ctx = P._context(p, params.mode)
    eager = P._diagnose(p, ctx, st, params)  # before finish: what the reasons must be
    calls = []
    real = P._diagnose
    monkeypatch.setattr(P, "_diagnose", lambda *a: calls.append(1) or real(*a))
    ctx.reasons_memo.clear()
    r = P.finish(p, st, params)
    assert r.status is Status.STALLED and not r.goals[1].met
    assert r.message == f"1 of 2 goals unmet: {r.goals[1].name} (see each goal's reason)"
    assert calls == []  # decided and described, nothing diagnosed yet
    assert [g.reason for g in r.goals] == ["", eager[1]] and "higher-priority" in eager[1]
    assert calls == [1]
    assert [g.reason for g in r.goals] == ["", eager[1]] and calls == [1]  # once


def test_a_lazily_explained_report_equals_hashes_copies_and_pickles_as_the_plain_one() -> None:
    import copy
    import dataclasses
    import pickle

    from ikcore.problem import GoalReport

    p, q0 = _cart_stalled()
    lazy = P.solve(p, q0).goals[1]
    assert type(lazy) is not GoalReport and isinstance(lazy, GoalReport)
    plain = GoalReport(**{f.name: getattr(lazy, f.name) for f in dataclasses.fields(GoalReport)})
    assert plain.reason.startswith("blocked by higher-priority")
    for other in (
        pickle.loads(pickle.dumps(P.solve(p, q0))).goals[1],
        copy.deepcopy(P.solve(p, q0).goals[1]),
    ):
        assert type(other) is GoalReport and other == plain
    again = P.solve(p, q0).goals[1]
    assert again == plain and plain == again and hash(again) == hash(plain)
    assert dataclasses.replace(again, name="x").reason == plain.reason
    assert again.reason == plain.reason
