"""FABRIK vectorised over a batch: a batch equals its elements solved one by one, each element is
solved for its own target, out-of-reach elements are reported, and the limits always hold."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

import ikcore as ik
from ikcore import presets
from ikcore.problem import Problem, Status, position_goal
from ikcore.solvers import FABRIKParams, solve
from ikcore.solvers.analytic import PlanarGeometry, planar_geometry
from ikcore.solvers.drivers import batch_solve
from ikcore.solvers.fabrik import FABRIKMethod
from ikcore.solvers.loop import Context, _init

# preset, its link lengths, and the joint-limit bound (rad) of its limited twin
CASES: dict[str, tuple[Callable[[], ik.Model], list[float], float]] = {
    "two_link": (presets.two_link_arm, [1.0, 1.0], 2.0),
    "chain10": (lambda: presets.planar_chain(10), [1.0] * 10, 1.0),
    "chain100": (lambda: presets.planar_chain(100, 0.1), [0.1] * 100, 0.3),
}
COMBOS = [(name, limits) for name in CASES for limits in (False, True)]


def _model(name: str, limits: bool) -> ik.Model:
    """The preset (no limits), or the same chain with joint limits ±bound."""
    make, lengths, bound = CASES[name]
    preset = make()
    if not limits:
        return preset
    m = ik.chain(preset.name, lengths, axis=(0.0, 1.0, 0.0), lower=-bound, upper=bound)
    q = m.random_q(np.random.default_rng(0), 3)
    np.testing.assert_allclose(_tips(m, q), _tips(preset, q), atol=1e-12)  # the same chain
    return m


def _tips(m: ik.Model, Q: np.ndarray) -> np.ndarray:
    return ik.site_positions(m, ik.forward_kinematics(m, Q))[..., 0, :]


def _targets(m: ik.Model, n_reach: int, n_far: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(T, reach, off)``: n_reach reachable targets (FK of in-limit random q), n_far in the
    chain's x–z plane beyond Σ l, and one off the plane (a reachable point moved 0.4 m along y)."""
    rng = np.random.default_rng(seed)
    reach = _tips(m, m.random_q(rng, n_reach))
    total = float(_tips(m, m.rest[None])[0, 2])  # the rest pose is straight up the z axis
    a = rng.uniform(-np.pi, np.pi, n_far)
    r = total * rng.uniform(1.05, 1.6, n_far)
    far = np.stack([r * np.sin(a), np.zeros(n_far), r * np.cos(a)], axis=1)
    off = reach[:1] + np.array([0.0, 0.4, 0.0])
    return np.vstack([reach, far, off]), reach, far


def _problem(m: ik.Model, target: np.ndarray, **kw: object) -> Problem:
    return Problem(m, (position_goal("tip", target),), **kw)  # type: ignore[arg-type]


@pytest.mark.parametrize(("name", "limits"), COMBOS)
def test_batch_equals_one_by_one(name: str, limits: bool) -> None:
    m = _model(name, limits)
    T, _, _ = _targets(m, 15, 3, seed=1)
    Q0 = np.tile(m.rest, (len(T) + 1, 1))
    Q0[1::2] = m.random_q(np.random.default_rng(2), len(Q0))[1::2]  # mixed starts
    # element 0 aims at its start pose's last joint: the first backward pass meets coincident
    # points (the guarded re-run of the whole batch), the other elements must not notice
    lengths = CASES[name][1]
    q = Q0[1]
    last = _tips(m, q[None])[0] - lengths[-1] * np.array([np.sin(q.sum()), 0.0, np.cos(q.sum())])
    T = np.vstack([last, T])
    Q0[0] = q
    params = FABRIKParams()
    br = batch_solve(_problem(m, T[0], max_iterations=80), FABRIKMethod(), Q0, T, params)
    assert br.q.shape == (len(T), m.nq)
    for i in range(len(T)):
        r = solve(_problem(m, T[i], max_iterations=80), Q0[i], params)
        assert r.solver == "fabrik"
        np.testing.assert_allclose(br.q[i], r.q, atol=1e-10, rtol=0, err_msg=f"element {i}")
        assert br.status[i] is r.status, i
        assert br.iterations[i] == r.iterations, i
    assert br.converged.sum() >= 8 and not br.converged.all()  # a real mix of verdicts


# converged share of the 48 reachable targets from the rest pose, measured: 0.96 / 0.96 (two_link
# without / with limits: FABRIK creeps near full stretch and near the base), 1.0 / 0.81 (chain10),
# 1.0 / 0.73 (chain100; limits of ±0.3 rad leave many targets reachable only the long way round)
MIN_SHARE = {
    ("two_link", False): 0.9,
    ("two_link", True): 0.9,
    ("chain10", False): 0.95,
    ("chain10", True): 0.72,
    ("chain100", False): 0.95,
    ("chain100", True): 0.63,
}


@pytest.mark.parametrize(("name", "limits"), COMBOS)
def test_each_element_is_solved_for_its_own_target(name: str, limits: bool) -> None:
    m = _model(name, limits)
    T, reach, far = _targets(m, 48, 3, seed=3)
    nr, nf = len(reach), len(far)
    gaps = np.linalg.norm(reach[:, None] - reach[None], axis=-1) + np.eye(nr)
    assert gaps.min() > 1e-3  # distinct targets: meeting one's own is not meeting another's
    pr = _problem(m, T[0])
    br = batch_solve(pr, FABRIKMethod(), np.tile(m.rest, (len(T), 1)), T, FABRIKParams())
    conv = br.converged
    assert conv[:nr].mean() >= MIN_SHARE[(name, limits)], conv[:nr].mean()
    err = np.linalg.norm(_tips(m, br.q) - T, axis=1)
    assert np.all(err[conv] <= pr.tol_position)
    np.testing.assert_allclose(br.position_error, err, atol=1e-9)
    # out of reach: never converged; the off-plane target is reached through its projection
    assert not conv[nr:].any()
    off = br.status[-1]
    assert off is Status.UNREACHABLE and br.position_error[-1] >= 0.4 - 1e-9
    dist = np.linalg.norm(far, axis=1)
    total = sum(CASES[name][1])
    for k in range(nf):
        s = br.status[nr + k]
        if not limits:
            # stretched straight at the target: exactly the closest reachable point
            assert s is Status.UNREACHABLE, (k, s)
            assert br.position_error[nr + k] == pytest.approx(dist[k] - total, abs=1e-9)
        else:
            # the clamped stretch is not the limits' constrained minimum, so the honest verdict
            # may be STALLED (a descent direction remains); it is never CONVERGED
            assert s in (Status.UNREACHABLE, Status.STALLED), (k, s)


@pytest.mark.parametrize("name", list(CASES))
def test_limits_never_violated(name: str) -> None:
    m = _model(name, True)
    bound = CASES[name][2]
    T, _, _ = _targets(m, 30, 6, seed=4)
    B = len(T)
    pr = _problem(m, T[0])
    params = FABRIKParams()
    # every proposed configuration (before the loop's own clip) lies within the limits
    ctx = Context.make(pr, params, T)
    Q = m.random_q(np.random.default_rng(5), B)
    rows = np.arange(B)
    on_limit = 0
    for _ in range(15):
        dq, _ = FABRIKMethod().propose(ctx, _init(ctx, FABRIKMethod(), Q, rows))
        Qn = Q + dq
        assert np.all(m.within_limits(Qn, tol=1e-12))
        on_limit += int(np.sum(np.abs(np.abs(Qn) - bound) <= 1e-12))
        Q = Qn
    assert on_limit > 0  # the clamp was exercised
    br = batch_solve(pr, FABRIKMethod(), np.tile(m.rest, (B, 1)), T, params)
    assert np.all(br.within_limits)
    for i in (0, 5, B - 3, B - 1):  # reachable, far and off-plane targets, every iterate
        r = solve(_problem(m, T[i]), m.rest, params, trace=True)
        assert r.trace is not None and np.all(m.within_limits(r.trace.q))


# -- one iteration against the per-problem code it replaced -------------------------------------------


def _reference_pass(
    geo: PlanarGeometry, q: np.ndarray, target: np.ndarray, lo: np.ndarray, hi: np.ndarray, free: np.ndarray
) -> np.ndarray:
    """The per-problem FABRIK iteration in plain floats, as it was before the batch version
    (kept verbatim as an oracle for the maths)."""
    L = [float(x) for x in geo.lengths]
    psi = [float(x) for x in geo.psi]
    sg = [float(x) for x in geo.sign]
    n = len(L)
    tx, ty = (float(v) for v in geo.to_plane(target))
    qv = [float(x) for x in q]
    idx = [int(k) for k in geo.qidx]
    th, acc = [], 0.0
    for k in range(n):
        acc += sg[k] * qv[idx[k]]
        th.append(psi[k] + acc)
    px, py = [0.0], [0.0]
    for k in range(n):
        px.append(px[-1] + L[k] * math.cos(th[k]))
        py.append(py[-1] + L[k] * math.sin(th[k]))
    total = sum(L)
    dist = math.hypot(tx, ty)
    if dist >= total:
        want: object = [math.atan2(ty, tx)] * n if dist > 1e-12 else th
    else:
        bx, by = px[:], py[:]
        bx[n], by[n] = tx, ty
        for k in range(n - 1, -1, -1):
            dx, dy = bx[k] - bx[k + 1], by[k] - by[k + 1]
            r = math.hypot(dx, dy)
            if L[k] <= 1e-12:
                bx[k], by[k] = bx[k + 1], by[k + 1]
            elif r > 1e-12:
                bx[k], by[k] = bx[k + 1] + L[k] * dx / r, by[k + 1] + L[k] * dy / r
            else:
                bx[k] = bx[k + 1] - L[k] * math.cos(th[k])
                by[k] = by[k + 1] - L[k] * math.sin(th[k])
        want = bx, by
    qn = list(qv)
    cx, cy, acc = 0.0, 0.0, 0.0
    for k in range(n):
        if dist >= total:
            ang = want[k]  # type: ignore[index]
        else:
            gx, gy = want[0][k + 1] - cx, want[1][k + 1] - cy  # type: ignore[index]
            ang = math.atan2(gy, gx) if (L[k] > 1e-12 and math.hypot(gx, gy) > 1e-12) else th[k]
        x = ang - psi[k] - acc - sg[k] * qv[idx[k]]
        qk = sg[k] * ((x + math.pi) % (2 * math.pi) - math.pi) + qv[idx[k]]
        j = idx[k]
        qk = min(max(qk, float(lo[j])), float(hi[j])) if free[j] else qv[j]
        qn[j] = qk
        acc += sg[k] * qk
        a = psi[k] + acc
        cx += L[k] * math.cos(a)
        cy += L[k] * math.sin(a)
    return np.array(qn)


def _mixed_chain() -> ik.Model:
    """Joints turning about +y and −y, a zero-length link, limits ±2.5."""
    b = ik.ModelBuilder("mixed")
    prev, z = None, 0.0
    for i, (length, sign) in enumerate([(0.8, 1), (0.0, 1), (0.6, -1), (0.5, 1), (0.4, -1)]):
        b.add_body(f"l{i}", prev, "revolute", axis=(0.0, float(sign), 0.0), origin=(0.0, 0.0, z),
                   lower=-2.5, upper=2.5)  # fmt: skip
        prev, z = f"l{i}", length
    b.add_site("tip", prev, position=(0.0, 0.0, z))
    return b.build()


@pytest.mark.parametrize(
    ("name", "limits", "locked"),
    [("two_link", False, ()), ("chain10", True, ()), ("chain10", True, (3,)), ("chain100", True, ()),
     ("mixed", True, ()), ("mixed", False, (0,))],
)  # fmt: skip
def test_one_iteration_matches_the_per_problem_code(name: str, limits: bool, locked: tuple[int, ...]) -> None:
    m = _mixed_chain() if name == "mixed" else _model(name, limits)
    geo = planar_geometry(m, 0)
    assert geo is not None
    rng = np.random.default_rng(6)
    T, _, _ = _targets(m, 12, 4, seed=7)
    # two elements whose joint lies on the target at the rest pose: both passes meet coincident
    # points (the guarded re-runs) there
    tip = _tips(m, m.rest[None])[0]
    T = np.vstack([T, tip * (1.0 - geo.lengths[-1] / geo.lengths.sum()), 0.5 * tip])
    pr = Problem(m, (position_goal("tip", T[0]),), use_limits=limits, locked=locked)
    ctx = Context.make(pr, FABRIKParams(), T)
    Q = m.random_q(rng, len(T))
    Q[-2:] = m.rest
    # a shrinking batch: problems keep their own targets through ``rows``
    rows = rng.permutation(len(T))[: len(T) - 3]
    rows = np.concatenate([rows[rows < len(T) - 2], [len(T) - 2, len(T) - 1]])
    W = _init(ctx, FABRIKMethod(), Q[rows], rows)
    dq, lam = FABRIKMethod().propose(ctx, W)
    assert dq.shape == (len(rows), m.nq) and np.all(np.isnan(lam))
    for i, r in enumerate(rows):
        ref = _reference_pass(geo, Q[r], T[r], ctx.lo, ctx.hi, ctx.free)
        np.testing.assert_allclose(W.q[i] + dq[i], ref, atol=1e-11, rtol=0, err_msg=f"row {r}")
    # without per-element targets (a single solve, the step mode) every problem aims at the goal
    ctx1 = Context.make(pr, FABRIKParams())
    dq1, _ = FABRIKMethod().propose(ctx1, _init(ctx1, FABRIKMethod(), Q[:3], None))
    for i in range(3):
        ref = _reference_pass(geo, Q[i], T[0], ctx1.lo, ctx1.hi, ctx1.free)
        np.testing.assert_allclose(Q[i] + dq1[i], ref, atol=1e-11, rtol=0)
    # a batch of one (a single solve) runs the same compiled pass: the same numbers, element by element
    for i, r in enumerate(rows):
        d1, _ = FABRIKMethod().propose(ctx, _init(ctx, FABRIKMethod(), Q[r : r + 1], rows[i : i + 1]))
        np.testing.assert_allclose(Q[r] + d1[0], W.q[i] + dq[i], atol=1e-11, rtol=0, err_msg=f"row {r}")


def test_a_single_solve_and_a_batch_run_the_one_compiled_pass(monkeypatch: pytest.MonkeyPatch) -> None:
    """The planar passes are coded once (:func:`ikcore.compiled._fabrik.planar_pass`): a single
    solve, the step mode and a batch all call that kernel, and nothing else iterates."""
    from ikcore.compiled import _fabrik, lazy_kernels

    ns = lazy_kernels("_fabrik")
    assert ns.planar_pass is _fabrik.planar_pass
    calls: list[int] = []
    kernel = ns.planar_pass

    def counting(G: np.ndarray, qidx: np.ndarray, Q: np.ndarray, T: np.ndarray, out: np.ndarray) -> None:
        calls.append(Q.shape[0])
        kernel(G, qidx, Q, T, out)

    monkeypatch.setattr(ns, "planar_pass", counting)
    m = _model("chain10", True)
    T, _, _ = _targets(m, 6, 1, seed=8)
    pr = _problem(m, T[0], max_iterations=40)
    r = solve(pr, m.rest, FABRIKParams())
    assert r.iterations > 0 and calls == [1] * r.iterations  # one call per iteration, a batch of one
    calls.clear()
    br = batch_solve(pr, FABRIKMethod(), np.tile(m.rest, (len(T), 1)), T, FABRIKParams())
    assert calls and calls[0] == len(T) and sum(calls) == int(br.iterations.sum())
