"""The compiled LM kernel (:mod:`ikcore.compiled._lm`, driven by :mod:`ikcore.solvers._lmkernel`),
the one Levenberg–Marquardt of ikcore, against the numpy code that stays: the tree kinematics, the
evaluator's goal errors, and a numpy oracle of one iteration built from the Jacobian methods'
shared pieces (the clamps, the active set, the rest pull); the chain's kinematics against the
tree evaluator inside the one LM loop. Same q to rounding, same iteration counts, the same
statuses through the same verdict code."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import ikcore as ik
from ikcore import presets
from ikcore.compiled import kernels
from ikcore.model_builder import ModelBuilder
from ikcore.problem import GoalKind, Problem, Status, com_goal, orientation_goal, pose_goal, position_goal
from ikcore.solvers import LMParams, evaluate, solve
from ikcore.solvers import _lmkernel as K
from ikcore.solvers import jacobian as J_
from ikcore.solvers.jacobian import LMMethod
from ikcore.solvers.loop import Context, _evaluate, _init, made_progress

from .oracles import single_goal_error, single_goal_jacobian

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def _mixed_chain() -> ik.Model:
    """Tilted revolute axes, a prismatic joint, a fixed joint, a side branch, an unlimited joint."""
    b = ModelBuilder("mixed")
    b.add_body("a", None, "revolute", axis=(0, 0, 1), lower=-2, upper=2)
    b.add_body(
        "b", "a", "revolute", axis=(0.3, 1, 0.2), origin=(0.1, 0, 0.4), rpy=(0.2, 0, 0.4), lower=-2, upper=2
    )
    b.add_body("side", "a", "revolute", axis=(1, 0, 0), origin=(0.0, 0.2, 0.1))
    b.add_body("c", "b", "prismatic", axis=(1, 0, 0.5), origin=(0.3, 0.05, 0.0), lower=0, upper=0.4)
    b.add_body("d", "c", "fixed", origin=(0.0, 0.0, 0.2), rpy=(0.0, 0.5, 0.0))
    b.add_body("e", "d", "revolute", axis=(0, 1, 0), origin=(0.25, 0.0, 0.0))
    b.add_site("tip", "e", position=(0.15, 0.02, -0.03))
    return b.build()


MODELS = {
    "panda": presets.panda,
    "ur5": presets.ur5,
    "two_link": presets.two_link_arm,
    "telescoping": presets.telescoping_arm,
    "mixed": _mixed_chain,
    "hundred": lambda: presets.planar_chain(100, 0.1),
}


@pytest.mark.parametrize("name", sorted(MODELS))
def test_compiled_chain_matches_the_tree_kinematics(name: str) -> None:
    m = MODELS[name]()
    ctx = Context.make(Problem(m, (position_goal(m.site_names[0], np.zeros(3)),)), LMParams())
    C, jq, jr = ctx.ev.kernel.arrays
    Q = m.random_q(np.random.default_rng(7), 16)
    T = np.empty((16, 4, 4))
    J = np.empty((16, 6, m.nq))
    kernels().chain_eval(C, jq, jr, Q, T, J)
    kin = ik.forward_kinematics(m, Q)
    np.testing.assert_allclose(T, ik.site_transforms(m, kin, [0])[:, 0], atol=1e-12)
    np.testing.assert_allclose(J, ik.site_jacobians(m, kin, [0])[:, 0], atol=1e-12)


@pytest.mark.parametrize("kind", ["position", "orientation", "pose"])
def test_compiled_goal_error_matches_the_evaluator(kind: str) -> None:
    """e, J and the residuals at the start of a solve, including rotations still to go within
    1e-3 rad of π (the log's other branch), below 1e-4 rad and zero."""
    m = presets.panda()
    q_goal = m.random_q(np.random.default_rng(3), 1)[0]
    Tt = ik.site_transforms(m, ik.forward_kinematics(m, q_goal[None]), [0])[0, 0]
    site = m.site_names[0]
    goal = {"position": position_goal(site, Tt[:3, 3]), "orientation": orientation_goal(site, Tt[:3, :3]),
            "pose": pose_goal(site, Tt)}[kind]  # fmt: skip
    ctx = Context.make(Problem(m, (goal,), use_limits=False), LMParams())  # (no clipping of q)
    ev = ctx.ev
    near = [q_goal + np.eye(7)[6] * a for a in (np.pi - 2e-3, np.pi - 5e-4, 3e-5, 1e-7)]
    for q in [*m.random_q(np.random.default_rng(4), 20), *near]:
        W = K.solve1(ctx, q, 0, None)  # no iteration: the start state
        if type(W) is tuple:  # already within tolerance: (q, e, J, rp, ro, iterations)
            e, J, res, it, mu = W[1][None], W[2][None], np.array([W[3:5]]), W[5], 1.0
        else:
            e, J, res, it, mu = W.e, W.J, W.res, int(W.it[0]), float(W.memory.mu[0])
        kind_ = goal.kind
        target = {GoalKind.POSITION: Tt[:3, 3], GoalKind.ORIENTATION: Tt[:3, :3]}.get(kind_, Tt)
        e_ref = single_goal_error(m, q[None], 0, kind_, target)
        J_ref = single_goal_jacobian(m, q[None], 0, kind_)
        np.testing.assert_allclose(e, e_ref, atol=1e-12)
        np.testing.assert_allclose(J, J_ref, atol=1e-12)
        np.testing.assert_allclose(res, ev.residuals(e_ref), atol=1e-12)
        assert it == 0 and mu == 1.0


def _numpy_lm_iteration(ctx: Context, W):
    """The test's oracle: one LM iteration in numpy, from the shared Jacobian-method pieces of
    :mod:`ikcore.solvers.jacobian` (target clamps, the active set, the rest pull in the goals'
    null space, the damped step) and the LM rule written out (Sugihara / Chan & Lawrence damping
    from the clamped error, accept when E does not grow, μ ÷ μ_down or × μ_up) — the numpy
    iteration the kernel replaced."""
    p = ctx.params
    sw = ctx.ev.sqrt_w
    ew = J_._clamp_targets(ctx, W, W.e * sw)
    Jw = W.J * sw[:, None]
    Ec = 0.5 * np.einsum("bi,bi->b", ew, ew)
    mu = W.memory.mu

    def direction(Jf, r, sel):
        m_, E_ = (mu, Ec) if sel is None else (mu[sel], Ec[sel])
        if p.variant == "sugihara":
            lam = m_ * (p.error_weight * E_ + p.damping_min)
        else:
            lam = m_ * p.error_weight * E_ + 1e-12
        lam = np.maximum(lam, 1e-12)
        return J_.damped_step(Jf, r, lam), lam

    dq, lam = J_._active_set_step(ctx, W, direction, Jw, ew)
    dq = np.where(np.isfinite(dq).all(axis=1)[:, None], dq, 0.0)
    qn = np.clip(W.q + dq, ctx.lo, ctx.hi) if ctx.limited else W.q + dq
    E = _evaluate(ctx, qn, W.rows)[2]
    acc = np.isfinite(E) & (E <= W.E)
    mu_n = np.where(acc, np.maximum(mu / p.mu_down, 1.0), np.minimum(mu * p.mu_up, 1e12))
    q = np.where(acc[:, None], qn, W.q)
    E = np.where(acc, E, W.E)
    prog = acc & made_progress(W.E, E, p.stall_tol, ctx.abs_progress)
    return q, E, lam, mu_n, np.where(prog, 0, W.stall + 1)


def _panda(t, **kw):
    m = presets.panda()
    return Problem(m, (pose_goal(m.site_names[0], t),), **kw)


def _humanoid(t, **kw):
    """Four goals and the COM on a tree of free and ball joints (the kernel's tree path)."""
    m = presets.humanoid()
    S = dict(zip(m.site_names, ik.site_transforms(m, ik.forward_kinematics(m, m.rest)), strict=True))
    goals = (
        pose_goal("l_sole", S["l_sole"]), pose_goal("r_sole", S["r_sole"]),
        position_goal("l_palm", t[:3, 3] * 0.5 + [0.1, 0.2, 0.6], weight=2.0),
        orientation_goal("head_top", t[:3, :3]), com_goal([0.02, 0.0, 0.0], axes="xy"),
    )  # fmt: skip
    return Problem(m, goals, **kw)


CASES = {
    "default": (_panda, LMParams(), {}),
    # Chan & Lawrence damping, the target clamps on, no active set, a tight step clamp
    "chan-clamped": (
        _panda,
        LMParams(variant="chan", max_target_distance=0.1, max_target_angle=0.3, limit_passes=0, max_step=0.2),
        {},
    ),
    "locked-joint": (_panda, LMParams(), {"locked": (2,)}),
    "rest-prior": (_panda, LMParams(), {"rest_weight": 0.05}),
    "finite-differences": (_panda, LMParams(jacobian="finite_difference"), {}),
    "humanoid": (_humanoid, LMParams(max_target_distance=0.2), {}),
    "humanoid-rest": (_humanoid, LMParams(), {"rest_weight": 0.01}),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_one_compiled_iteration_equals_the_numpy_reference(case: str) -> None:
    """One LM iteration of the kernel (a batch of 2: the batched entry) against the numpy
    oracle above: the damping, accept / reject and μ, the clamps, the active set of joints that
    hit a limit, locked joints, the rest prior, finite differences, several weighted goals and
    the COM on a tree."""
    make, params, kw = CASES[case]
    m = presets.panda()
    rng = np.random.default_rng(11)
    T = ik.site_transforms(m, ik.forward_kinematics(m, m.random_q(rng, 30)), [0])[:, 0]
    method = LMMethod()
    checked = rejected = 0
    tol = 1e-9 if case == "finite-differences" else 1e-12  # (differences of e divided by 2h)
    for t in T[:10] if make is _humanoid else T:
        ctx = Context.make(make(t, **kw), params)
        q0 = READY if make is _panda else ctx.problem.model.rest + 0.1
        W = _init(ctx, method, np.array([q0, q0]), None)
        for _ in range(6):  # a few iterations in, limits get touched (the active set)
            fast = K.run1(ctx, W, 0, None, once=True)
            q, E, lam, mu, stall = _numpy_lm_iteration(ctx, W)
            np.testing.assert_allclose(fast.q, q, atol=tol)
            np.testing.assert_allclose(fast.E, E, rtol=1e-9, atol=1e-15)
            np.testing.assert_allclose(fast.lam, lam, rtol=1e-12)
            np.testing.assert_array_equal(fast.memory.mu, mu)
            np.testing.assert_array_equal(fast.stall, stall)
            assert (fast.it == W.it + 1).all()
            rejected += fast.memory.mu[0] > W.memory.mu[0]
            W = fast
            checked += 1
    assert checked == (60 if make is _humanoid else 180)
    assert rejected > 0 or case != "default"  # the reject branch ran too


def _tree_path(monkeypatch: pytest.MonkeyPatch) -> None:
    """Evaluators built from now on see no serial chain: one goal goes through the compiled tree
    evaluator (fresh models: the structures are cached per model)."""
    monkeypatch.setattr(evaluate, "serial_chain", lambda model, site: None)


def test_the_tree_path_solves_a_chain_as_the_chain_path_does(monkeypatch: pytest.MonkeyPatch) -> None:
    """Whole single solves (reachable, beyond reach, from outside the limits, already solved;
    every third traced) through the chain's kinematics and through the tree evaluator, in the
    one LM loop: the same statuses from the same verdict code, iteration counts, q to rounding,
    traces."""
    m = presets.panda()
    rng = np.random.default_rng(31)
    Q = m.random_q(rng, 30)
    T = ik.site_transforms(m, ik.forward_kinematics(m, Q), [0])[:, 0]
    far = T[:4].copy()
    far[:, :3, 3] *= 3.0
    cases = [(t, q0) for t in np.concatenate([T, far]) for q0 in (READY, m.upper + 0.3)] + [(T[7], Q[7])]

    def run() -> list:
        mm = presets.panda()
        return [
            solve(
                Problem(mm, (pose_goal(mm.site_names[0], t),)),
                q0,
                LMParams(auto_restarts=False),
                trace=k % 3 == 0,
            )
            for k, (t, q0) in enumerate(cases)
        ]

    fast = run()
    _tree_path(monkeypatch)
    slow = run()
    assert (
        Context.make(Problem(presets.panda(), (pose_goal("flange", T[0]),)), LMParams()).ev.stack is not None
    )
    statuses = set()
    for a, b in zip(fast, slow, strict=True):
        assert a.status is b.status and a.iterations == b.iterations
        np.testing.assert_allclose(a.q, b.q, atol=1e-9)
        np.testing.assert_array_equal(a.active_limits, b.active_limits)
        if a.trace is not None:
            assert len(a.trace.error) == len(b.trace.error) == a.iterations + 1
            for f in ("error", "q", "step", "damping", "singular_values"):
                np.testing.assert_allclose(getattr(a.trace, f), getattr(b.trace, f), atol=1e-9, err_msg=f)
        statuses.add(a.status)
    assert {Status.CONVERGED, Status.UNREACHABLE} <= statuses
    assert fast[-1].iterations == 0 and fast[-1].status is Status.CONVERGED


def test_a_threaded_batch_equals_its_problems_one_by_one(monkeypatch: pytest.MonkeyPatch) -> None:
    """A batch split over two threads runs exactly the arithmetic of each problem alone."""
    monkeypatch.setenv("IKPLAY_THREADS", "2")
    m = presets.panda()
    B = 2 * K._THREAD_MIN + 11
    T = ik.site_transforms(m, ik.forward_kinematics(m, m.random_q(np.random.default_rng(5), B)), [0])[:, 0]
    pr = Problem(m, (pose_goal(m.site_names[0], T[0]),))
    ctx = Context.make(pr, LMParams(), T)
    W = K.run_batch(ctx, np.tile(READY, (B, 1)), np.arange(B), 60, None)
    conv = 0
    for i in range(0, B, 7):
        c1 = Context.make(pr.with_goals((pr.goals[0].with_target(T[i]),)), LMParams())
        r = K.solve1(c1, READY, 60, None)
        q1, it1 = (r[0], r[5]) if type(r) is tuple else (r.q[0], int(r.it[0]))
        np.testing.assert_array_equal(W.q[i], q1)
        assert W.it[i] == it1
        conv += type(r) is tuple
    assert conv > 0.5 * len(range(0, B, 7))


def test_a_deadline_pauses_the_kernel_between_chunks() -> None:
    """The kernel has no clock: the driver runs it CHUNK iterations at a time and checks the
    deadline in between; chunks do not change the arithmetic."""
    m = presets.planar_chain(100, 0.1)
    far = np.array([20.0, 0.0, 0.0])  # beyond reach: the error keeps its size, steps keep coming
    ctx = Context.make(Problem(m, (position_goal(m.site_names[0], far),)), LMParams(stall_patience=10**6))
    q0 = np.full(100, 0.3)
    late = K.solve1(ctx, q0, 10_000, time.perf_counter() - 1.0)
    assert type(late) is not tuple and late.it[0] == K.CHUNK  # stopped after the first chunk
    a = K.solve1(ctx, q0, 3 * K.CHUNK + 5, None)
    b = K.solve1(ctx, q0, 3 * K.CHUNK + 5, time.perf_counter() + 600.0)
    np.testing.assert_array_equal(a.q, b.q)
    assert a.it[0] == b.it[0] == 3 * K.CHUNK + 5


def test_an_unwritable_cache_folder_compiles_in_memory(tmp_path) -> None:
    """No writable cache (a read-only home): ikcore imports, says where the kernels go, and a
    kernel compiled through ikcore's settings runs — never a failed import. (numba's own
    ``cache=True`` raises "no locator available" at decoration where it finds no folder to write,
    as for this function, whose source is a string.)"""
    # (a folder below a plain file cannot be made, even by root, whom chmod does not stop)
    blocker = tmp_path / "blocker"
    blocker.write_text("")
    home = blocker / "home"
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("XDG_CACHE_HOME", "IKPLAY_CACHE_DIR", "NUMBA_CACHE_DIR")
    }
    env["HOME"] = str(home)
    code = textwrap.dedent(
        """
        import ikcore.solvers
        from ikcore.compiled import cache_dir, jit_status, njit
        assert cache_dir() is None, cache_dir()
        print(jit_status())

        @njit("float64(float64)")
        def twice(x):
            return 2.0 * x

        print(twice(2.5))
        """
    )
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "not writable: kernels compile in memory" in out.stdout and "5.0" in out.stdout


def test_the_cache_folder_follows_xdg(tmp_path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("IKPLAY_CACHE_DIR", "NUMBA_CACHE_DIR")}
    env["XDG_CACHE_HOME"] = str(tmp_path / "xdg")
    code = "import os, ikcore.compiled as c; print(c.cache_dir()); print(os.environ['NUMBA_CACHE_DIR'])"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    want = str(tmp_path / "xdg" / "ikplay" / "numba")
    assert out.stdout.split() == [want, want]


def test_a_copy_of_the_package_elsewhere_loads_the_same_compile(tmp_path) -> None:
    """The cache is keyed by the kernel source's content, not its path: an installed wheel (or
    this copy) loads what the checkout compiled instead of compiling again (~20 s)."""
    import shutil

    import ikcore

    kernels()  # compiled or loaded here first
    shutil.copytree(
        os.path.dirname(ikcore.__file__), tmp_path / "ikcore", ignore=shutil.ignore_patterns("__pycache__")
    )
    code = textwrap.dedent(
        f"""
        import ikcore, ikcore.compiled as c
        assert ikcore.__file__.startswith({str(tmp_path)!r}), ikcore.__file__
        m = c.warm()
        print(sum(m.lm_batch.stats.cache_hits.values()), sum(m.lm_batch.stats.cache_misses.values()))
        """
    )
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300, cwd=tmp_path
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["1", "0"], out.stdout  # loaded from the cache, not compiled


def test_a_large_batch_checks_its_deadline_every_few_iterations() -> None:
    """10,000 problems past their deadline stop after one short chunk, not 64 iterations each."""
    m = presets.panda()
    B = 10_000
    T = ik.site_transforms(m, ik.forward_kinematics(m, m.random_q(np.random.default_rng(8), B)), [0])[:, 0]
    ctx = Context.make(Problem(m, (pose_goal(m.site_names[0], T[0]),)), LMParams(), T)
    W = K.run_batch(ctx, np.tile(READY, (B, 1)), np.arange(B), 200, time.perf_counter() - 1.0)
    assert W.it.max() == max(1, K._CHUNK_WORK // B) < K.CHUNK


def test_every_helper_kernel_compiles_inner_and_only_entry_points_have_wrappers() -> None:
    """Compile time: a helper that only other kernels call is ``inner`` (no reference counting,
    no Python / C wrapper) — numba would otherwise generate, type and optimise that code at
    every level of calls (~4 s of a ~22 s cold compile); only the entry points keep them."""
    from numba.core.registry import CPUDispatcher

    from ikcore.compiled import _lm, _tree

    entry = {name for mod in (_lm, _tree) for name in mod.SIGNATURES}
    assert entry == {"lm_batch", "chain_eval"}
    seen = 0
    for mod in (_lm, _tree):
        for name, disp in vars(mod).items():
            if not isinstance(disp, CPUDispatcher) or disp.py_func.__module__ != mod.__name__:
                continue
            opts = disp.targetoptions
            if name in entry:
                assert not opts.get("no_cpython_wrapper"), name
            else:
                seen += 1
                assert opts.get("no_cpython_wrapper") and opts.get("_nrt") is False, (name, opts)
    assert seen >= 15
