"""The Python around one solve (issue 18, "lean calls"): each shortcut gives the full path's
answer.

* a target is validated once, when its goal is built or moved (``Goal.with_target``), never by
  a solve — and the float shortcut of that check gives the full check's verdict and message;
* a problem's structure (:attr:`Problem.structure`) is made once and carried along by
  ``with_goals`` while the goals keep theirs; equal parameters share one identity key;
* a result's per-goal reports are made when first read, equal to the eager ones, and pickled,
  copied and replaced as values;
* the benchmark's figures include building the moved goal and its problem.
"""

from __future__ import annotations

import copy
import dataclasses
import pickle

import numpy as np
import pytest

import ikcore as ik
from ikcore import presets
from ikcore import problem as problem_mod
from ikcore.benchmarks import solvers as bench
from ikcore.errors import InputError
from ikcore.problem import (
    _GOAL_KEPT,
    Goal,
    Key,
    Problem,
    SolveResult,
    Status,
    _checked_target,
    _checked_target_fully,
    com_goal,
    goal_reports,
    orientation_goal,
    pose_goal,
    position_goal,
)
from ikcore.solvers import LMParams, drivers, solve
from ikcore.solvers.loop import Context
from ikcore.spatial import exp_so3

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def _pose(m, q):
    return ik.site_transforms(m, ik.forward_kinematics(m, q), [0])[0]


def _verdict(fn, g, t):
    try:
        return ("ok", np.array(fn(g, np.array(t, dtype=float))).tolist())
    except InputError as e:
        return ("error", str(e))


def test_the_float_shortcut_gives_the_full_checks_verdict_and_message() -> None:
    """Random targets around the rotation tolerance, non-finite and huge entries in every place,
    wrong shapes: ``_checked_target`` (the shortcut first) and ``_checked_target_fully`` agree
    on accepting and on the error's text."""
    rng = np.random.default_rng(4)
    goals = {
        "pose": pose_goal("tip", np.eye(4)),
        "ori": orientation_goal("tip", np.eye(3)),
        "pos": position_goal("tip", np.zeros(3)),
        "com": com_goal(np.zeros(3)),
    }
    cases = []
    for _ in range(300):
        T = np.eye(4)
        T[:3, :3] = exp_so3(rng.normal(size=3)) + rng.normal(size=(3, 3)) * 10.0 ** rng.uniform(-8, -4)
        T[:3, 3] = rng.normal(size=3)
        cases.append(T)
    for bad in (np.nan, np.inf, -np.inf, 1e308):
        for i in range(16):
            T = np.eye(4)
            T.flat[i] = bad
            cases.append(T)
    cases += [np.eye(3), np.zeros(3), np.full(3, 1e308), np.array([1e308, 1e308, np.nan]), np.eye(4)[:3]]
    kinds = {"accepted": 0, "refused": 0}
    for T in cases:
        T = np.asarray(T, dtype=float)
        for name, g in goals.items():
            for t in (
                T,
                T[:3, :3] if T.ndim == 2 and T.shape[0] >= 3 else T,
                T[:3, 3] if T.shape == (4, 4) else T,
            ):
                a, b = _verdict(_checked_target, g, t), _verdict(_checked_target_fully, g, t)
                assert a == b, (name, t)
                kinds["accepted" if a[0] == "ok" else "refused"] += 1
    assert kinds["accepted"] > 100 and kinds["refused"] > 100  # both verdicts exercised


def test_a_target_is_validated_when_its_goal_moves_and_never_by_a_solve(monkeypatch) -> None:
    m = presets.panda()
    base = Problem(m, (pose_goal(m.site_names[0], _pose(m, READY)),))
    calls = []
    real = problem_mod._checked_target
    monkeypatch.setattr(problem_mod, "_checked_target", lambda g, t: calls.append(1) or real(g, t))
    pr = base.with_goals((base.goals[0].with_target(_pose(m, READY + 0.05)),))
    assert len(calls) == 1
    for q0 in (READY, READY + 0.01, READY - 0.01):
        assert solve(pr, q0, LMParams()).status.ok
    assert len(calls) == 1


def test_a_moved_goal_keeps_only_values_that_do_not_depend_on_the_target() -> None:
    """``with_target`` copies a goal's whole ``__dict__``: it only ever holds the fields and the
    target-free kept values (label, structure), also after solves have read the goal."""
    m = presets.panda()
    g = pose_goal(m.site_names[0], _pose(m, READY), name="hand")
    pr = Problem(m, (g,))
    solve(pr, READY, LMParams())
    solve(pr, READY, "dls")
    for goal in (g, g.with_target(_pose(m, READY + 0.1))):
        assert set(goal.__dict__) <= set(_GOAL_KEPT)
    moved = g.with_target(_pose(m, READY + 0.1))
    assert moved.structure is g.structure and moved.label == "hand"


def test_a_problems_structure_is_carried_while_the_goals_keep_theirs() -> None:
    m = presets.panda()
    site = m.site_names[0]
    base = Problem(m, (pose_goal(site, _pose(m, READY)),), tol_position=2e-4)
    moved = base.with_goals((base.goals[0].with_target(_pose(m, READY + 0.1)),))
    assert isinstance(base.structure, Key) and moved.structure is base.structure
    fresh = Problem(m, moved.goals, tol_position=2e-4)
    assert fresh.structure == moved.structure and hash(fresh.structure) == hash(moved.structure)
    heavier = base.with_goals((pose_goal(site, _pose(m, READY), weight=2.0),))
    assert heavier.structure != base.structure
    assert heavier.structure == Problem(m, heavier.goals, tol_position=2e-4).structure
    two = base.with_goals((base.goals[0], position_goal(site, [0.3, 0.0, 0.5])))
    assert two.structure == Problem(m, two.goals, tol_position=2e-4).structure != base.structure
    # the context is kept by it: another weight is another context (its own row weights)
    p = LMParams()
    assert Context.make(heavier, p).ev.sqrt_w[0] == pytest.approx(np.sqrt(2.0))
    assert Context.make(moved, p).ev.sqrt_w[0] == 1.0
    # a key pickles as its tuple (string hashes differ between processes)
    k = pickle.loads(pickle.dumps(moved.structure))
    assert type(k) is Key and k == moved.structure and hash(k) == hash(tuple(k))


def test_equal_parameters_share_one_identity_key() -> None:
    a, b = LMParams(damping_min=1e-5), LMParams(damping_min=1e-5)
    assert a.identity is b.identity and isinstance(a.identity, Key)
    assert LMParams(damping_min=2e-5).identity != a.identity


def test_the_reports_are_made_when_read_and_equal_the_eager_ones(monkeypatch) -> None:
    m = presets.panda()
    site = m.site_names[0]
    calls = []
    real = drivers.goal_reports
    monkeypatch.setattr(drivers, "goal_reports", lambda *a, **k: calls.append(1) or real(*a, **k))
    far = _pose(m, READY)
    far[:3, 3] *= 4.0
    for pr in (
        Problem(m, (pose_goal(site, _pose(m, READY + 0.05)),)),
        Problem(m, (position_goal(site, far[:3, 3]),)),
        Problem(m, (pose_goal(site, _pose(m, READY + 0.05)), position_goal(site, far[:3, 3], weight=0.1))),
    ):
        calls.clear()
        r = solve(pr, READY, LMParams())
        assert calls == []  # nothing built yet
        res = np.array([[x.position_residual, x.orientation_residual] for x in r.goals])
        assert calls == [1]
        eager = goal_reports(pr, res[:, 0], res[:, 1])
        assert r.goals == eager and len(r.goals) == len(pr.goals)
        assert r.position_error == max(res[:, 0]) and r.orientation_error == max(res[:, 1])
        assert [x.met for x in r.goals] == [
            bool(a <= pr.tol_position and b <= pr.tol_orientation) for a, b in res
        ]
        r.goals  # noqa: B018
        assert calls == [1]  # made once
        # every way a result is copied carries the reports as values
        for other in (pickle.loads(pickle.dumps(r)), copy.copy(r), copy.deepcopy(r), dataclasses.replace(r)):
            assert other.goals == eager
        r2 = solve(pr, READY, LMParams())
        assert "_goals" in r2.__dict__ and pickle.loads(pickle.dumps(r2)).goals == eager
        assert repr(r2).count("GoalReport(") == len(pr.goals)


def test_a_result_built_by_its_init_still_takes_its_reports() -> None:
    rep = goal_reports(
        Problem(presets.two_link_arm(), (position_goal("tip", [1.0, 0.5, 0.0]),)), [0.0], [0.0]
    )
    r = SolveResult(q=np.zeros(2), status=Status.CONVERGED, position_error=0.0, orientation_error=0.0,
                       iterations=1, wall_time=0.0, active_limits=np.zeros(2, bool), goals=rep)  # fmt: skip
    assert r.goals is rep
    assert SolveResult(q=np.zeros(2), status=Status.CONVERGED, position_error=0.0, orientation_error=0.0,
                          iterations=1, wall_time=0.0, active_limits=np.zeros(2, bool)).goals == ()  # fmt: skip
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.goals = ()  # type: ignore[misc]


def test_huge_finite_joint_values_pass_and_non_finite_ones_are_named() -> None:
    m = presets.panda()
    assert m.check_q(np.full(7, 1e308))[0] == 1e308  # (a sum of these overflows: the full test accepts)
    for bad in (np.nan, np.inf):
        q = READY.copy()
        q[3] = bad
        with pytest.raises(InputError, match=r"q0\[3\]"):
            m.check_q(q, "q0")


def test_the_benchmark_times_the_goal_building_too(monkeypatch) -> None:
    """A counting clock advanced by 1 s in ``with_target``: every timed call includes it."""
    clock = [0.0]
    monkeypatch.setattr(bench.time, "perf_counter", lambda: clock[0])
    real = Goal.with_target

    def slow(self, t):
        clock[0] += 1.0
        return real(self, t)

    monkeypatch.setattr(Goal, "with_target", slow)
    m = presets.two_link_arm()
    for row in (
        bench._home("2-link", m, False, "lm", LMParams(), m.rest, 5),
        bench._track("2-link", m, False, "lm", LMParams(), np.array([0.3, 0.6]), 5),
    ):
        assert row["median ms"] == pytest.approx(1000.0)


def test_the_kernels_state_carries_every_field_of_an_iteration_state() -> None:
    """``_lmkernel._work`` builds the state without the dataclass ``__init__``: every field is
    there, with the kernel's values."""
    from ikcore.solvers import _lmkernel
    from ikcore.solvers.loop import IterState

    m = presets.panda()
    far = _pose(m, READY)
    far[:3, 3] *= 4.0
    pr = Problem(m, (pose_goal(m.site_names[0], far),))
    ctx = Context.make(pr, LMParams())
    W = _lmkernel.solve1(ctx, READY.copy(), 5, None)  # (out of reach: a state, not a tuple)
    assert isinstance(W, IterState)
    assert set(W.__dict__) == {f.name for f in dataclasses.fields(IterState)}
    assert W.it.dtype == np.int64 and W.it[0] == 5 and W.q.shape == (1, 7) and W.kicks[0] == 0
    assert W.diverged.dtype == bool and W.memory.mu.shape == (1,)


def test_a_restart_generator_is_a_fresh_default_rng_stream_each_time() -> None:
    """The kept seed state gives ``default_rng(seed)``'s streams (floats, integers, normals),
    from the start every time."""
    for seed in (0, 3, 2**31 - 1):
        for _ in range(2):
            g, ref = drivers._restart_rng(LMParams(seed=seed), None), np.random.default_rng(seed)
            np.testing.assert_array_equal(g.random(7), ref.random(7))
            np.testing.assert_array_equal(g.integers(0, 1000, 5), ref.integers(0, 1000, 5))
            np.testing.assert_array_equal(g.normal(size=3), ref.normal(size=3))


def test_the_active_limits_are_made_when_read_from_the_answer_as_it_was(monkeypatch) -> None:
    """Deferred like the reports: equal to :func:`on_limits` of the answer, made once, and from
    the q the solve returned even when the reader changed ``result.q`` first."""
    from ikcore.solvers.base import on_limits

    m = presets.panda()
    calls = []
    real = drivers._on_bands
    monkeypatch.setattr(drivers, "_on_bands", lambda *a: calls.append(1) or real(*a))
    q_far = READY.copy()
    q_far[5] = m.upper[5] + 0.8  # (a pose past joint 6's limit: the answer ends on a limit)
    pr = Problem(m, (pose_goal(m.site_names[0], _pose(m, q_far)),))
    r = solve(pr, READY, LMParams())
    assert calls == []
    q = r.q.copy()
    r.q[:] = 0.0  # a reader that changes the answer in place
    got = r.active_limits
    assert calls == [1]
    np.testing.assert_array_equal(got, on_limits(pr, q))
    assert got.any() and r.active_limits is got and calls == [1]
    assert pickle.loads(pickle.dumps(solve(pr, READY, LMParams()))).active_limits.tolist() == got.tolist()
    off = Problem(m, pr.goals, use_limits=False)
    assert not solve(off, READY, LMParams()).active_limits.any()
