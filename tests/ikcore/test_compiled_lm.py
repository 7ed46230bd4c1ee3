"""The compiled LM kernel (:mod:`ikcore.compiled._lm`, driven by :mod:`ikcore.solvers._lmkernel`)
against the numpy code that stays: the tree kinematics, the evaluator's goal errors, and the
batched iteration of :class:`~ikcore.solvers.jacobian.LMMethod` (``propose`` / ``after`` through
:func:`~ikcore.solvers.iterative.iterate`, the path of rest priors and finite differences).
Same q to rounding, same iteration counts, the same statuses through the same verdict code."""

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
from ikcore.model import ModelBuilder
from ikcore.problem import Problem, Status, orientation_goal, pose_goal, position_goal
from ikcore.solvers import LMParams, solve
from ikcore.solvers import _lmkernel as K
from ikcore.solvers.iterative import Context, Method, _init, iterate
from ikcore.solvers.jacobian import LMMethod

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
    C, jq, jr = K._chain(ctx)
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
        e_ref = ev._single_error(ev.kernel.transforms(q[None]), ev._target(None, 1))
        _, J_ref = ev.kernel.evaluate(q[None])
        np.testing.assert_allclose(e, e_ref, atol=1e-12)
        np.testing.assert_allclose(J, ev._single_jac(J_ref), atol=1e-12)
        np.testing.assert_allclose(res, ev.residuals(e_ref), atol=1e-12)
        assert it == 0 and mu == 1.0


def _locked_panda_problem(t: np.ndarray) -> Problem:
    m = presets.panda()
    return Problem(m, (pose_goal(m.site_names[0], t),), locked=(2,))


PARAMS = {
    "default": (LMParams(), False),
    # Chan & Lawrence damping, the target clamps on, no active set, a tight step clamp
    "chan-clamped": (
        LMParams(variant="chan", max_target_distance=0.1, max_target_angle=0.3, limit_passes=0, max_step=0.2),
        False,
    ),
    "locked-joint": (LMParams(), True),
}


@pytest.mark.parametrize("case", sorted(PARAMS))
def test_one_compiled_iteration_equals_the_numpy_iteration(case: str) -> None:
    """One LM iteration through the kernel and through the generic batched propose / accept code
    (a batch of 2 keeps it off every one-problem shortcut): the LMRule maths (damping, accept /
    reject, μ), the clamps, the active set of joints that hit a limit, locked joints."""
    params, locked = PARAMS[case]
    m = presets.panda()
    rng = np.random.default_rng(11)
    T = ik.site_transforms(m, ik.forward_kinematics(m, m.random_q(rng, 30)), [0])[:, 0]
    method = LMMethod()
    checked = rejected = 0
    for t in T:
        pr = _locked_panda_problem(t) if locked else Problem(m, (pose_goal(m.site_names[0], t),))
        ctx = Context.make(pr, params)
        W = _init(ctx, method, READY[None].copy(), None)
        for _ in range(6):  # a few iterations in, limits get touched (the active set)
            fast = K.run1(ctx, W, 0, None, once=True)
            slow = iterate(ctx, method, W.take(np.array([0, 0])))  # (a batch of 2: the numpy code)
            np.testing.assert_allclose(fast.q[0], slow.q[0], atol=1e-12)
            np.testing.assert_allclose(fast.E[0], slow.E[0], rtol=1e-9, atol=1e-15)
            np.testing.assert_allclose(fast.lam[0], slow.lam[0], rtol=1e-12)
            assert fast.memory.mu[0] == slow.memory.mu[0] and fast.stall[0] == slow.stall[0]
            assert fast.it[0] == slow.it[0] == W.it[0] + 1
            rejected += fast.memory.mu[0] > W.memory.mu[0]
            W = fast
            checked += 1
    assert checked == 180
    assert rejected > 0 or case != "default"  # the reject branch ran too


def _numpy_lm(monkeypatch: pytest.MonkeyPatch) -> None:
    """LMMethod without its kernel paths: the batched numpy iteration (propose / after)."""
    for name in ("solve1", "run1", "iterate1", "run_batch"):
        monkeypatch.setattr(LMMethod, name, getattr(Method, name))


def test_compiled_solves_equal_numpy_solves(monkeypatch: pytest.MonkeyPatch) -> None:
    """Whole single solves (reachable, beyond reach, from outside the limits, already solved;
    every third traced) through the kernel and through the numpy iteration: the same statuses
    from the same verdict code, iteration counts, q to rounding, traces."""
    m = presets.panda()
    rng = np.random.default_rng(31)
    Q = m.random_q(rng, 30)
    T = ik.site_transforms(m, ik.forward_kinematics(m, Q), [0])[:, 0]
    far = T[:4].copy()
    far[:, :3, 3] *= 3.0
    cases = [(t, q0) for t in np.concatenate([T, far]) for q0 in (READY, m.upper + 0.3)] + [(T[7], Q[7])]

    def run() -> list:
        return [
            solve(
                Problem(m, (pose_goal(m.site_names[0], t),)),
                q0,
                LMParams(auto_restarts=False),
                trace=k % 3 == 0,
            )
            for k, (t, q0) in enumerate(cases)
        ]

    fast = run()
    _numpy_lm(monkeypatch)
    slow = run()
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
