"""The prioritized solver's shortcuts give the answers of the long way (issues 13 / 18: its speed).

Each shortcut — proofs asked per unmet goal, the context reused across a drag, the diagnosis
made when asked — is checked against what the solver computed without it."""

from __future__ import annotations

import numpy as np

from ikcore import presets
from ikcore.problem import Problem, Status, position_goal
from ikcore.solvers import prioritized as P
from ikcore.solvers.prioritized import diagnosis
from ikcore.solvers.prioritized.diagnosis import _diagnose, _proven
from ikcore.solvers.prioritized.levels import _context
from ikcore.solvers.prioritized.params import PrioritizedParams
from ikcore.solvers.prioritized.rule import PrioritizedRule, start, step
from ikcore.solvers.verdicts import proven_unreachable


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
    ctx = _context(problem, "priority")
    assert [_proven(problem, ctx, r.q, i) for i in (1, 0)] == [False, True]
    assert r.status is Status.STALLED  # goal 1 unmet without a proof: not UNREACHABLE
    assert r.goals[0].reason.startswith("out of reach")
    assert np.all(np.isfinite(r.q))


def _textbook_step(errors, jacobians, damping, sv_tol):
    """The recursive damped null-space step from SVDs (Siciliano & Slotine; no bounds): the
    reference the compiled step is checked against."""
    n = jacobians[0].shape[1]
    P, dq, ranks = np.eye(n), np.zeros(n), []
    for e, J, lam in zip(errors, jacobians, damping, strict=True):
        Jt = J @ P
        U, s, Vt = np.linalg.svd(Jt, full_matrices=False)
        dq = dq + P @ (Vt.T @ ((s / (s * s + lam * lam)) * (U.T @ (e - J @ dq))))
        Vr = Vt[s > sv_tol]
        P = P - Vr.T @ Vr
        ranks.append(int(Vr.shape[0]))
    return dq, ranks


def test_the_compiled_step_is_the_textbook_recursion() -> None:
    """``prioritized_direction`` (compiled, its eigen-decompositions by tridiagonal QL) gives the
    SVD-built recursion's step and ranks — full-rank, rank-deficient (a repeated row) and
    over-determined levels — and the clamping loop keeps the step within its bounds with the
    clamped entries on them. (Replaces the check that the numpy coding's bare eigh was numpy's.)"""
    from ikcore.solvers.nullspace import prioritized_direction

    rng = np.random.default_rng(7)
    for trial in range(200):
        n = int(rng.integers(2, 41))
        sizes = [int(rng.integers(1, 13)) for _ in range(int(rng.integers(1, 4)))]
        errs = [rng.normal(size=m) for m in sizes]
        jacs = [rng.normal(size=(m, n)) for m in sizes]
        if trial % 3 == 0 and sizes[0] > 1:
            jacs[0][-1] = 2.0 * jacs[0][0]  # rank deficient
        lam = rng.uniform(1e-4, 0.3, size=len(sizes))
        dq, clamped, ranks = prioritized_direction(errs, jacs, lam)
        ref, ref_ranks = _textbook_step(errs, jacs, lam, 1e-6)
        assert ranks == ref_ranks and not clamped.any()
        np.testing.assert_allclose(dq, ref, rtol=0, atol=1e-9 * (1 + np.abs(ref).max()))
        lo, hi = -rng.uniform(0, 0.2, n), rng.uniform(0, 0.2, n)
        dq, clamped, _ = prioritized_direction(errs, jacs, lam, lower=lo, upper=hi)
        assert np.all(dq >= lo - 1e-12) and np.all(dq <= hi + 1e-12)
        assert np.all(np.isclose(dq[clamped], lo[clamped]) | np.isclose(dq[clamped], hi[clamped]))


def test_the_null_space_kernels_helpers_are_compiled_once_for_their_declared_types() -> None:
    """``_nullspace.HELPERS`` declares how ``direction`` calls its helpers (a cold compile builds
    them first, in parallel workers): each must have exactly one compile in the cache, of its
    declared types — a declaration that drifted from the call (a literal 0 for a counter, say)
    leaves a second one, compiled again inside direction's own compile."""
    from numba.core.sigutils import normalize_signature

    from ikcore.compiled import _nullspace, cache_dir, kernels

    assert cache_dir() is not None
    kernels()
    for name, sig in _nullspace.HELPERS.items():
        index = getattr(_nullspace, name)._cache._cache_file._load_index()
        assert [key[0] for key in index] == [tuple(normalize_signature(sig)[0])], (name, list(index))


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
    """An unmet answer's reasons — and its message, which lists them — are diagnosed on first
    read, once, and they are what diagnosing the final state right away gives; the status is
    decided without them."""
    p, q0 = _cart_stalled()
    params = PrioritizedParams()
    st = start(p, q0, params)
    while st.done is None:
        st = step(p, st, params)
    ctx = _context(p, params.mode)
    eager = _diagnose(p, ctx, st, params)  # before finish: what the reasons must be
    calls = []
    real = _diagnose
    monkeypatch.setattr(diagnosis, "_diagnose", lambda *a: calls.append(1) or real(*a))
    ctx.reasons_memo.clear()
    r = P.finish(p, st, params)
    assert r.status is Status.STALLED and not r.goals[1].met and r.position_error > 1.0
    assert calls == []  # decided, nothing diagnosed yet
    assert r.message == f"1 of 2 goals unmet: {r.goals[1].name} ({eager[1]})"
    assert calls == [1] and "higher-priority" in eager[1]
    assert [g.reason for g in r.goals] == ["", eager[1]] and calls == [1]  # once for both
    r2 = P.finish(p, st, params)
    assert [g.reason for g in r2.goals] == ["", eager[1]] and calls == [1]  # the memo: same state


def test_a_lazily_explained_answer_equals_hashes_copies_and_pickles_as_the_plain_one() -> None:
    import copy
    import dataclasses
    import pickle

    from ikcore.problem import GoalReport, SolveResult

    p, q0 = _cart_stalled()
    lazy = P.solve(p, q0)
    assert type(lazy) is not SolveResult and isinstance(lazy, SolveResult)
    assert type(lazy.goals[1]) is not GoalReport and isinstance(lazy.goals[1], GoalReport)
    plain_goal = GoalReport(
        **{f.name: getattr(lazy.goals[1], f.name) for f in dataclasses.fields(GoalReport)}
    )
    plain = SolveResult(**{f.name: getattr(lazy, f.name) for f in dataclasses.fields(SolveResult)})
    assert plain_goal.reason.startswith("blocked by higher-priority") and plain_goal.reason in plain.message
    for other in (pickle.loads(pickle.dumps(P.solve(p, q0))), copy.deepcopy(P.solve(p, q0))):
        assert type(other) is SolveResult and type(other.goals[1]) is GoalReport
        assert other.message == plain.message and other.goals == plain.goals
    again = P.solve(p, q0)
    g = again.goals[1]
    assert g == plain_goal and plain_goal == g and hash(g) == hash(plain_goal)
    assert dataclasses.replace(again, solver="x").message == plain.message
    assert dataclasses.replace(g, name="x").reason == plain_goal.reason
    assert again.goals == plain.goals and again.message == plain.message


def _humanoid_drag():
    import dataclasses

    from ikcore import solvers
    from ikcore.benchmarks.humanoid import far_drag_targets
    from ikcore.io import load_scene, preset_path

    scene = load_scene(preset_path("humanoid"))
    info = solvers.get_solver(scene.solver)
    known = {f.name for f in dataclasses.fields(info.params_type)}
    params = info.params_type(**{k: v for k, v in scene.solver_params.items() if k in known})
    targets = far_drag_targets(np.array(scene.goals[2].target), 12)[1:4]
    return scene, params, targets


def _frame(scene, goals, **kw):
    return Problem(scene.model, tuple(goals), max_iterations=100, rest_weight=0.01, **kw)


def test_a_drag_reuses_one_context_and_it_answers_as_a_fresh_one() -> None:
    """Frames of a drag differ only by targets: every frame's solve gets the same prepared
    context (``_context``), and its answers are bit for bit those of a solve whose context was
    just built (the cache emptied before each frame)."""
    scene, params, targets = _humanoid_drag()
    cache = scene.model._derived.setdefault("prioritized_contexts", {})
    q_reused = q_fresh = scene.model.clip_to_limits(scene.start_q)
    seen = set()
    for t in targets:
        goals = list(scene.goals)
        goals[2] = goals[2].with_target(t)
        p = _frame(scene, goals)
        reused = P.solve(p, q_reused, params)
        seen.add(id(_context(p, params.mode)))
        cache.clear()
        fresh = P.solve(p, q_fresh, params)
        assert reused.status is fresh.status and reused.iterations == fresh.iterations
        assert np.array_equal(reused.q, fresh.q)
        assert [g.reason for g in reused.goals] == [g.reason for g in fresh.goals]
        q_reused, q_fresh = reused.q, fresh.q
    p = _frame(scene, scene.goals)
    assert _context(p, params.mode) is _context(_frame(scene, goals), params.mode)  # targets only


def test_a_changed_goal_structure_gets_its_own_context() -> None:
    """Whatever a context holds (levels, weights, hard rows, tolerances, locked joints, rows) is
    in its key: each change below gets another context, whose solve is a fresh context's."""
    import dataclasses

    scene, params, _ = _humanoid_drag()
    base = list(scene.goals)
    hand = base[2]
    variants = {
        "weight": [*base[:2], dataclasses.replace(hand, weight=4.0), *base[3:]],
        "priority": [*base[:2], dataclasses.replace(hand, priority=5), *base[3:]],
        "hard": [*base[:2], dataclasses.replace(hand, hard=True), *base[3:]],
        "site": [*base[:2], dataclasses.replace(hand, site="head_top"), *base[3:]],
        "axes": [*base[:4], dataclasses.replace(base[4], axes="xyz")],
        "fewer goals": base[:4],
    }
    q0 = scene.model.clip_to_limits(scene.start_q)
    p0 = _frame(scene, base)
    ctx0 = _context(p0, params.mode)
    problems = {k: _frame(scene, g) for k, g in variants.items()}
    problems["tolerance"] = _frame(scene, base, tol_position=1e-3)
    problems["locked"] = _frame(scene, base, locked=(7,))
    cache = scene.model._derived.setdefault("prioritized_contexts", {})
    for name, p in problems.items():
        ctx = _context(p, params.mode)
        assert ctx is not ctx0, name
        assert ctx.stack.m == sum(g.rows for g in p.goals), name
        P.solve(p0, q0, params)  # the base context in use just before
        reused = P.solve(p, q0, params)
        cache.clear()
        fresh = P.solve(p, q0, params)
        assert reused.status is fresh.status and np.array_equal(reused.q, fresh.q), name
    assert _context(p0, "weighted") is not _context(p0, "priority")


# -- one loop (issue 16): the prioritized step and the E rule are rules of loop.advance ------------
def test_the_prioritized_solver_runs_on_the_common_loop() -> None:
    """``step`` is one :func:`loop.advance` of :class:`PrioritizedRule`, and ``solve`` is
    :func:`loop.run_rule` of it: driving the rule by hand through the common loop's parts
    (stop → propose → evaluate → accept) gives every iterate and the answer bit for bit."""
    from ikcore.solvers import loop as I

    scene, params, targets = _humanoid_drag()
    goals = list(scene.goals)
    goals[2] = goals[2].with_target(targets[1])
    p = _frame(scene, goals)
    q0 = scene.model.clip_to_limits(scene.start_q)
    rule = PrioritizedRule(p, params)
    assert isinstance(rule, I.Rule)
    st = by_hand = start(p, q0, params)
    kinds = set()
    while st.done is None:
        stepped = step(p, st, params)
        end = rule.stop(by_hand)
        if end is None:
            proposal = rule.propose(by_hand)
            if type(proposal) is I.Stop:
                by_hand, kind = proposal.state, "propose"
            else:
                by_hand, kind = rule.accept(by_hand, proposal, rule.evaluate(by_hand, proposal)), "accept"
        else:
            by_hand, kind = end.state, "stop"
        kinds.add(kind)
        assert np.array_equal(stepped.q, by_hand.q) and stepped.done is by_hand.done
        assert stepped.iteration == by_hand.iteration
        st = by_hand = stepped
    assert "accept" in kinds and kinds - {"accept"}  # iterations, then an end from a test
    solved = P.solve(p, q0, params)
    assert np.array_equal(solved.q, P.finish(p, st, params).q) and solved.status is st.done
    assert np.array_equal(I.run_rule(rule, start(p, q0, params)).q, st.q)


def test_iterate_is_the_e_rule_on_the_common_loop() -> None:
    """``loop.iterate`` (every Jacobian method's batched iteration) is :meth:`Rule.iterate` of
    :class:`ERule` (propose → evaluate → accept; :func:`advance` adds the stop tests): its parts by hand give the same next states bit for bit (a batch of trees;
    a rejecting rule turns some steps down, DLS backtracks). (LM iterates in its compiled kernel,
    ``LMMethod.iterate1``, not through ERule.)"""
    from ikcore.solvers import loop as I
    from ikcore.solvers.jacobian import DLSMethod, DLSParams

    class Rejecting(DLSMethod):  # the accept rule of a method that rejects (as LM's did)
        rejects = True

    model = presets.humanoid()
    p = Problem(model, (position_goal("l_palm", [0.4, 0.3, 1.2]), position_goal("r_palm", [0.3, -0.2, 0.9])))
    rng = np.random.default_rng(2)
    Q = np.stack([model.rest + rng.normal(0, 0.4, model.nq) for _ in range(3)])
    for method, params in ((DLSMethod(), DLSParams()), (Rejecting(), DLSParams(damping=0.01))):
        ctx = I.Context.make(p, params)
        W = I._init(ctx, method, Q, None)
        for _ in range(4):
            rule = I.ERule(ctx, method)
            step = rule.propose(W)
            by_hand = rule.accept(W, step, rule.evaluate(W, step))
            N = I.iterate(ctx, method, W)
            assert np.array_equal(N.q, by_hand.q) and np.array_equal(N.E, by_hand.E)
            assert np.array_equal(N.stall, by_hand.stall)
            W = N
        assert np.all(W.it == 4)
