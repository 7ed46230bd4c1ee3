"""The lean call path of a single solve (issue 18): what is prepared once per structure is never
stale, and what is built without a dataclass ``__init__`` is complete.

* ``Goal.with_target`` checks only the new target (the rest was validated when the goal was
  built) — and still refuses every bad one;
* ``Problem.with_goals`` skips the site check for goals on sites the problem already names —
  and validates any other goal;
* ``Context.make`` keeps one context per structure in the model's derived table and copies it
  for each problem with its own targets: a new target is read, an edited model (a new object)
  never reuses the old model's arrays;
* ``SolveResult`` / ``GoalReport`` built field by field carry every field.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import ikcore as ik
from ikcore import presets
from ikcore.errors import InputError, UnknownNameError
from ikcore.problem import GoalReport, Problem, SolveResult, Status, pose_goal, position_goal
from ikcore.solvers import LMParams, solve
from ikcore.solvers.loop import Context

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def _pose(m, q):
    return ik.site_transforms(m, ik.forward_kinematics(m, q), [0])[0]


def test_with_target_refuses_every_bad_target_and_keeps_the_rest() -> None:
    g = pose_goal("tip", np.eye(4), weight=2.0, priority=3, name="hand")
    for bad, match in (
        (np.eye(3), "shape"),
        (np.full((4, 4), np.nan), "not finite"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), "not orthonormal"),
    ):
        with pytest.raises(InputError, match=match):
            g.with_target(bad)
    inf = np.eye(4)
    inf[0, 3] = np.inf
    with pytest.raises(InputError, match="not finite"):
        g.with_target(inf)
    T = np.eye(4)
    T[:3, 3] = (0.1, 0.2, 0.3)
    moved = g.with_target(T)
    assert (moved.weight, moved.priority, moved.name, moved.label, moved.site) == (
        2.0,
        3,
        "hand",
        "hand",
        "tip",
    )
    np.testing.assert_array_equal(moved.target, T)
    assert not moved.target.flags.writeable
    T[0, 3] = 9.0  # the goal holds its own copy
    assert moved.target[0, 3] == 0.1
    np.testing.assert_array_equal(g.target, np.eye(4))  # the original is unchanged


def test_a_huge_but_finite_target_is_accepted() -> None:
    """Finite entries whose sum would overflow are finite (no shortcut through the sum)."""
    g = position_goal("tip", [0.0, 0.0, 0.0])
    big = g.with_target([1e308, 1e308, 0.0])
    assert big.target[0] == 1e308
    assert position_goal("tip", [1e308, 1e308, 0.0]).target[1] == 1e308
    with pytest.raises(InputError, match="not finite"):
        g.with_target([1e308, np.nan, 0.0])


def test_with_goals_validates_goals_on_other_sites() -> None:
    m = presets.panda()
    site = m.site_names[0]
    pr = Problem(m, (pose_goal(site, _pose(m, READY)),), tol_position=2e-4)
    same = pr.with_goals((pr.goals[0].with_target(_pose(m, READY + 0.1)),))
    assert same.tol_position == 2e-4 and same.model is m and same.goals[0].site == site
    assert same == dataclasses.replace(pr, goals=same.goals)  # every field the same
    with pytest.raises(UnknownNameError):
        pr.with_goals((position_goal("no_such_site", [0.0, 0.0, 0.0]),))
    with pytest.raises(InputError):
        pr.with_goals(())


def test_a_new_target_of_the_same_structure_is_the_one_solved() -> None:
    """One context per structure, copied per problem: alternating targets are each reached."""
    m = presets.panda()
    site = m.site_names[0]
    p = LMParams()
    base = Problem(m, (pose_goal(site, _pose(m, READY)),))
    rng = np.random.default_rng(3)
    for _ in range(6):
        q_goal = np.clip(READY + rng.uniform(-0.3, 0.3, 7), m.lower, m.upper)
        T = _pose(m, q_goal)
        r = solve(base.with_goals((base.goals[0].with_target(T),)), READY, p)
        assert r.status is Status.CONVERGED
        got = _pose(m, r.q)
        assert np.linalg.norm(got[:3, 3] - T[:3, 3]) <= 1e-4


def test_an_edited_model_never_reuses_the_old_models_context() -> None:
    """The same goals and parameters on a model whose limits were edited: the solve obeys the
    new limits (a stale context would clip into the old ones)."""
    m = presets.panda()
    site = m.site_names[0]
    p = LMParams()
    T = _pose(m, np.clip(READY + 0.4, m.lower, m.upper))
    pr = Problem(m, (pose_goal(site, T),))
    c1 = Context.make(pr, p)
    assert Context.make(pr, p).lo is c1.lo  # the structure's context is reused ...
    upper = m.upper.copy()
    upper[0] = 0.1  # joint 1 may no longer go above 0.1 rad (the target wants 0.4)
    m2 = dataclasses.replace(m, upper=upper)
    pr2 = Problem(m2, (pose_goal(site, T),))
    c2 = Context.make(pr2, p)
    assert c2.hi[0] == 0.1 and c1.hi[0] != 0.1  # ... but not across models
    r = solve(pr2, READY, p)
    assert r.q[0] <= 0.1 + 1e-12
    assert solve(pr, READY, p).q[0] > 0.1  # (the old model's solve does go past it)


def test_results_built_field_by_field_carry_every_field() -> None:
    m = presets.panda()
    pr = Problem(m, (pose_goal(m.site_names[0], _pose(m, READY + 0.05)),))
    r = solve(pr, READY, LMParams())
    assert set(r.__dict__) == {f.name for f in dataclasses.fields(SolveResult)} - {
        "goals",
        "active_limits",
    } | {
        "_goals",
        "_active_limits",
    }
    assert all(set(g.__dict__) == {f.name for f in dataclasses.fields(GoalReport)} for g in r.goals)
    assert dataclasses.replace(r).__dict__.keys() == r.__dict__.keys()
    assert r.goals[0].met and r.goals[0].name == pr.goals[0].label


def _row(W, i, rows=None):
    from ikcore.solvers.loop import IterState

    k = slice(i, i + 1)
    return IterState(
        q=W.q[k], e=W.e[k], J=W.J[k], E=W.E[k], res=W.res[k], rows=rows, it=W.it[k], stall=W.stall[k],
        step=W.step[k], lam=W.lam[k], kicks=W.kicks[k], diverged=None if W.diverged is None else W.diverged[k],
        memory=W.memory.take(np.array([i])),
    )  # fmt: skip


def _ratios_by_hand(ctx, q, e, J):
    """ρ with and without the limits of one state from the definition, joint by joint in floats:
    g = J̃ᵀẽ; locked joints dropped, and with the limits joints on a limit g pushes outwards."""
    sw = ctx.ev.sqrt_w
    ew, Jw = e * sw, J * sw[:, None]
    g = ew @ Jw
    s_lim = s_free = 0.0
    for j, gj in enumerate(g.tolist()):
        if not ctx.free[j]:
            continue
        s_free += gj * gj
        if not ((q[j] <= ctx.lo[j] + 1e-12 and gj < 0) or (q[j] >= ctx.hi[j] - 1e-12 and gj > 0)):
            s_lim += gj * gj
    sc = max(math.sqrt(float((Jw * Jw).sum())) * math.sqrt(float(ew @ ew)), 1e-300)
    return math.sqrt(s_lim) / sc, math.sqrt(s_free) / sc


@pytest.mark.parametrize("weight, locked", [(1.0, ()), (2.5, (2,))])
def test_the_gradient_ratios_of_one_problem_and_of_a_batch_are_the_definition(weight, locked) -> None:
    """ρ with and without the limits (one coding for a batch and a batch of one) equals the
    definition computed joint by joint, for states on and off the limits, weighted rows,
    locked joints; each problem alone gives its ratios inside the batch."""
    from ikcore.solvers.loop import Method, _init
    from ikcore.solvers.verdicts import _gradient_ratios

    m = presets.panda()
    rng = np.random.default_rng(7)
    Q = np.clip(m.lower + (m.upper - m.lower) * rng.uniform(-0.15, 1.15, (40, 7)), m.lower, m.upper)
    pr = Problem(m, (pose_goal(m.site_names[0], _pose(m, READY), weight=weight),), locked=locked)
    ctx = Context.make(pr, LMParams())
    W = _init(ctx, Method(), Q, None)
    rho_b, free_b = _gradient_ratios(ctx, W)
    assert (rho_b < free_b).any()  # some joints on a limit were dropped
    for i in range(len(Q)):
        want = _ratios_by_hand(ctx, W.q[i], W.e[i], W.J[i])
        np.testing.assert_allclose([rho_b[i], free_b[i]], want, rtol=1e-12, atol=1e-300)
        r1, f1 = _gradient_ratios(ctx, _row(W, i))
        np.testing.assert_allclose([r1[0], f1[0]], want, rtol=1e-12, atol=1e-300)


def test_the_one_problem_verdict_is_the_batch_verdict() -> None:
    """Real stopped first attempts (Panda full pose from the ready pose: about one in six stops
    against a limit): the verdict of each alone (a batch of one, its own target) equals its
    verdict inside the batch (per-sample targets), and so does a far target's (the reach ball)."""
    from ikcore.solvers import _lmkernel as K
    from ikcore.solvers.verdicts import check

    m = presets.panda()
    n = 80
    T = _pose_batch(m, m.random_q(np.random.default_rng(1), n))
    T[-4:, 0, 3] += 5.0  # the last four beyond the reach ball
    pr = Problem(m, (pose_goal(m.site_names[0], T[0]),))
    p = LMParams()
    ctx_b = Context.make(pr, p, T)
    W = K.run_batch(ctx_b, np.tile(READY, (n, 1)), np.arange(n), 200, None)
    code_b, _ = check(ctx_b, W.but(), 200, False)
    seen = set()
    for i in range(n):
        ctx_1 = Context.make(pr.with_goals((pr.goals[0].with_target(T[i]),)), p)
        c1, _ = check(ctx_1, _row(W, i), 200, False)
        assert c1[0] == code_b[i], (i, c1[0], code_b[i])
        seen.add(int(c1[0]))
    assert len(seen - {0}) >= 2, seen  # several verdicts were exercised (0: still running)


def _pose_batch(m, Q):
    return ik.site_transforms(m, ik.forward_kinematics(m, Q), [0])[:, 0]


def test_random_configurations_are_the_uniform_draws() -> None:
    """``Model.random_q`` draws exactly ``rng.uniform(lo, hi)`` (restarts and their seeds keep
    their sequence), in one call of k or k calls of one."""
    for m in (presets.panda(), presets.planar_chain(5)):
        lo = np.where(np.isfinite(m.lower), m.lower, -np.pi)
        hi = np.where(np.isfinite(m.upper), m.upper, np.pi)
        for seed in range(5):
            want = np.random.default_rng(seed).uniform(lo, hi, size=(6, m.nq))
            np.testing.assert_array_equal(m.random_q(np.random.default_rng(seed), 6), want)
            g = np.random.default_rng(seed)
            np.testing.assert_array_equal(np.stack([m.random_q(g) for _ in range(6)]), want)


def test_restarts_in_rounds_give_the_sequential_answer(monkeypatch: pytest.MonkeyPatch) -> None:
    """A single solve's restarts run side by side in rounds; read in draw order they give the
    answer, the iteration count and the restart count of one restart at a time."""
    from ikcore.solvers import drivers

    m = presets.panda()
    T = _pose_batch(m, m.random_q(np.random.default_rng(1), 120))
    pr = Problem(m, (pose_goal(m.site_names[0], T[0]),))
    p = LMParams(restarts=40)  # an explicit count: no wall-clock budget decides how many run
    problems = [pr.with_goals((pr.goals[0].with_target(t),)) for t in T]
    rounds = [solve(x, READY, p) for x in problems]
    monkeypatch.setattr(drivers, "_RESTART_ROUND", 1)
    monkeypatch.setattr(drivers, "_RESTART_ROUND_MAX", 1)
    one_by_one = [solve(x, READY, p) for x in problems]
    restarted = 0
    for a, b in zip(rounds, one_by_one, strict=True):
        assert (a.status, a.iterations, a.message) == (b.status, b.iterations, b.message)
        np.testing.assert_allclose(a.q, b.q, atol=1e-9)
        restarted += "random restart" in a.message
    assert restarted >= 5  # (restarts were exercised)


def test_a_kernel_batch_restarts_its_stragglers_without_a_wide_fan(monkeypatch: pytest.MonkeyPatch) -> None:
    """With the compiled kernel a batch's cost is its problems' iterations: the restart rounds do
    not fan each of a few stragglers out to 16 random starts at once (fewer iterations in all,
    every problem still solved)."""
    from ikcore.solvers import drivers, solve_batch

    m = presets.panda()
    T = _pose_batch(m, m.random_q(np.random.default_rng(3), 300))
    pr = Problem(m, (pose_goal(m.site_names[0], T[0]),))
    Q0 = np.tile(READY, (300, 1))
    p = LMParams(restarts=50)
    lean = solve_batch(pr, Q0, T, p)
    monkeypatch.setattr(drivers, "_RESTART_BATCH_FAST", drivers._RESTART_BATCH)
    wide = solve_batch(pr, Q0, T, p)
    assert lean.converged.all() and wide.converged.all()
    assert lean.iterations.sum() < 0.85 * wide.iterations.sum()  # (5,628 and 7,917)


def test_the_restart_generator_is_default_rngs_stream() -> None:
    from ikcore.solvers.drivers import _restart_rng

    for seed in (0, 7):
        a = _restart_rng(LMParams(seed=seed), None).random(20)
        np.testing.assert_array_equal(a, np.random.default_rng(seed).random(20))
        np.testing.assert_array_equal(
            _restart_rng(LMParams(seed=seed), None).random(20), a
        )  # fresh each time


def test_equal_parameters_share_a_context_and_other_ones_do_not() -> None:
    """The viewer builds its parameters afresh for every solve: an equal object finds the
    structure's context (its prepared arrays), a changed value gets its own."""
    m = presets.panda()
    pr = Problem(m, (pose_goal(m.site_names[0], _pose(m, READY)),))
    a = Context.make(pr, LMParams(max_step=0.4))
    b = Context.make(pr, LMParams(max_step=0.4))
    c = Context.make(pr, LMParams(max_step=0.3))
    assert b.shared is a.shared and c.shared is not a.shared
    assert c.params.max_step == 0.3 and b.params.max_step == 0.4


def test_a_remembered_validation_never_admits_an_invalid_value() -> None:
    """Parameters whose values passed validation before are not checked again — keyed with
    the values' types: ``1 == True == 1.0``, yet 1 is no boolean."""
    assert LMParams(auto_restarts=True).auto_restarts is True
    with pytest.raises(InputError, match="true or false"):
        LMParams(auto_restarts=1)
    assert LMParams(stall_patience=6).settings.stall_patience == 6
    with pytest.raises(InputError, match="whole number"):
        LMParams(stall_patience=6.5)
    assert LMParams(max_step=0.25).settings is LMParams(max_step=0.25).settings  # (shared, frozen)


def test_a_copied_context_evaluates_its_own_problems_targets() -> None:
    """Several goals (the stacked evaluation): the context copied from the structure's first
    problem evaluates the new problem's targets — the same e and J as a fresh evaluator."""
    from ikcore.problem import orientation_goal
    from ikcore.solvers.evaluate import Evaluator

    m = presets.panda()
    site = m.site_names[0]
    T1, T2 = _pose(m, READY), _pose(m, np.clip(READY + 0.3, m.lower, m.upper))
    first = Problem(m, (position_goal(site, T1[:3, 3]), orientation_goal(site, T1[:3, :3], weight=0.5)))
    second = first.with_goals((first.goals[0].with_target(T2[:3, 3]), first.goals[1].with_target(T2[:3, :3])))
    p = LMParams()
    Context.make(first, p)
    ctx = Context.make(second, p)
    assert ctx.ev.stack is not None and ctx.problem is second
    Q = m.random_q(np.random.default_rng(2), 5)
    e, J = ctx.ev(Q)
    e0, J0 = Evaluator(second)(Q)
    np.testing.assert_array_equal(e, e0)
    np.testing.assert_array_equal(J, J0)
    assert not np.allclose(e, Evaluator(first)(Q)[0])  # (the targets differ)


def test_the_gradient_ratios_do_not_depend_on_the_weights_scale() -> None:
    """ρ = |P J̃ᵀẽ| / (‖J̃‖|ẽ|) is scale-free: a goal weighted 1e160 (√w = 1e80 on every row)
    has the ratios of weight 1. Squaring g or the product ‖J̃‖²|ẽ|² unscaled overflowed above
    ~1e154 (ρ read NaN: "not stationary", or 0: "stationary")."""
    from ikcore.solvers.loop import Method, _init
    from ikcore.solvers.verdicts import _gradient_ratios

    m = presets.panda()
    Q = np.clip(
        m.lower + (m.upper - m.lower) * np.random.default_rng(3).uniform(-0.1, 1.1, (12, 7)), m.lower, m.upper
    )
    out = []
    for w in (1.0, 1e160):
        pr = Problem(m, (pose_goal(m.site_names[0], _pose(m, READY), weight=w),))
        ctx = Context.make(pr, LMParams())
        out.append(_gradient_ratios(ctx, _init(ctx, Method(), Q, None)))
    for a, b in zip(out[0], out[1], strict=True):
        assert np.isfinite(b).all() and (a > 0).all()
        np.testing.assert_allclose(b, a, rtol=1e-12)
