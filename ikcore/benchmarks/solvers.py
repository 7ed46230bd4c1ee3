"""Solver benchmark: every method on the standard problems, from home and while tracking a drag.

Problems (targets from random in-limit configurations, so reachable; fixed seeds):

* ``2-link`` — the lecture's arm, position goal;
* ``10-link`` — a planar chain of unit links, position goal (FABRIK's classic case);
* ``panda-pos`` / ``panda-pose`` — the Franka-Panda-like arm with its joint limits, position only
  and full pose (tolerances 1e-4 m and 1e-3 rad);
* ``100-link`` — a planar chain of 100 links of 0.1 m, position goal.

Start modes: ``home`` (a fixed start pose: the rest pose, or the Panda's "ready" pose) and
``track`` (the target follows a smooth path, moving a little each step, and each solve starts from
the previous answer, like a drag; ``jumps`` counts steps where any joint moved by more than
0.5 rad). ``success`` = converged; ``in-limits`` = converged with q within the joint limits.
Times are per solve call, building the moved goal and its problem included (``with_target``,
``with_goals``: how a caller solves a new target); ``p95 cpu ms`` is the
p95 of the process's CPU time over the same calls (on a busy machine the wall-clock p95 also
counts the time slices other processes took). The ``batch`` rows solve
many full-pose targets in one :func:`~ikcore.solvers.solve_batch` call and report solves/s;
``mean it`` is the mean of each problem's iterations, its restarts' included (a batch's cost:
the median hides the few problems that take many restarts).
"""

from __future__ import annotations

import time

import numpy as np

from .. import forward_kinematics, presets, site_transforms
from ..problem import Problem, pose_goal, position_goal
from ..solvers import (
    CCDParams,
    DLSParams,
    FABRIKParams,
    JacobianTransposeParams,
    LMParams,
    PseudoInverseParams,
    SDLSParams,
    TwoLinkParams,
    solve,
    solve_batch,
)

#: The Panda's usual "ready" pose (rad), the home start of the benchmark.
PANDA_READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def _targets(model, Q, pose):
    T = site_transforms(model, forward_kinematics(model, Q), [0])[:, 0]
    return T if pose else T[:, :3, 3]


def _goal(model, t, pose):
    site = model.site_names[0]
    return pose_goal(site, t) if pose else position_goal(site, t)


def _track_path(model, rng, steps, home, amp=0.6):
    """A smooth joint-space path (sum of two sinusoids per joint) clipped into the limits."""
    t = np.linspace(0.0, 1.0, steps)[:, None]
    f1, f2 = rng.uniform(0.5, 1.5, model.nq), rng.uniform(1.5, 3.0, model.nq)
    ph = rng.uniform(0, 2 * np.pi, (2, model.nq))
    Q = home + amp * (np.sin(2 * np.pi * f1 * t + ph[0]) - np.sin(ph[0])) * 0.6
    Q += amp * 0.4 * (np.sin(2 * np.pi * f2 * t + ph[1]) - np.sin(ph[1]))
    return np.clip(Q, model.lower + 1e-3, model.upper - 1e-3)


def _row(problem_name, solver, mode, n, ok, inlim, times, its, jumps=None, cpu=None):
    t = np.asarray(times) * 1e3
    c = t if cpu is None else np.asarray(cpu) * 1e3
    return {
        "problem": problem_name,
        "solver": solver,
        "start": mode,
        "n": int(n),
        "success %": 100.0 * float(np.mean(ok)),
        "in-limits %": 100.0 * float(np.mean(inlim)),
        "median ms": float(np.median(t)),
        "p95 ms": float(np.percentile(t, 95)),
        "p95 cpu ms": float(np.percentile(c, 95)),
        "median it": float(np.median(its)),
        # (a batch's cost: every problem's iterations, its restarts' included, over the problems)
        "mean it": round(float(np.mean(its)), 2),
        "jumps": "" if jumps is None else int(jumps),
        "solves/s": "",
    }


def _home(name, model, pose, key, params, q0, n, seed=1, base=None):
    rng = np.random.default_rng(seed)
    Q = model.random_q(rng, n)
    T = _targets(model, Q, pose)
    base = base or Problem(model, (_goal(model, T[0], pose),))
    ok, inl, times, its, cpu = [], [], [], [], []
    for i in range(n):
        c0 = time.process_time()
        t0 = time.perf_counter()
        r = solve(base.with_goals((base.goals[0].with_target(T[i]),)), q0, params)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        ok.append(r.status.ok)
        inl.append(r.status.ok and bool(model.within_limits(r.q)))
        its.append(r.iterations)
    return _row(name, key, "home", n, ok, inl, times, its, cpu=cpu)


def _track(name, model, pose, key, params, q0, steps, seed=2, amp=0.6):
    rng = np.random.default_rng(seed)
    Qp = _track_path(model, rng, steps, q0, amp)
    T = _targets(model, Qp, pose)
    base = Problem(model, (_goal(model, T[0], pose),))
    q = Qp[0].copy()
    ok, inl, times, its, cpu = [], [], [], [], []
    jumps = 0
    for i in range(steps):
        c0 = time.process_time()
        t0 = time.perf_counter()
        r = solve(base.with_goals((base.goals[0].with_target(T[i]),)), q, params)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        if np.abs(r.q - q).max() > 0.5:
            jumps += 1
        q = r.q
        ok.append(r.status.ok)
        inl.append(r.status.ok and bool(model.within_limits(r.q)))
        its.append(r.iterations)
    return _row(name, key, "track", steps, ok, inl, times, its, jumps, cpu)


def _batch(name, model, pose, params, B, seed=3):
    rng = np.random.default_rng(seed)
    Q = model.random_q(rng, B)
    T = _targets(model, Q, pose)
    pr = Problem(model, (_goal(model, T[0], pose),))
    Q0 = np.broadcast_to(PANDA_READY, (B, model.nq))
    t0 = time.perf_counter()
    r = solve_batch(pr, Q0, T, params)
    dt = time.perf_counter() - t0
    row = _row(
        name, "lm (batch)", "home", B, r.converged, r.converged & r.within_limits, [dt / B], r.iterations
    )
    row["solves/s"] = round(B / dt)
    return row


def run(quick: bool = False) -> list[dict]:
    """All rows; ``quick`` uses fewer targets (finishes in well under a minute)."""
    n_small = 30 if quick else 200
    n_panda = 100 if quick else 1000
    n_slow = 10 if quick else 50
    steps = 50 if quick else 300
    rows: list[dict] = []
    two = presets.two_link_arm()
    ten = presets.planar_chain(10)
    panda = presets.panda()
    hundred = presets.planar_chain(100, 0.1)
    lm, dls, pinv, sdls = LMParams(), DLSParams(), PseudoInverseParams(), SDLSParams()
    jt, ccd, fab = JacobianTransposeParams(), CCDParams(), FABRIKParams()
    lm_r = LMParams(restarts=100)
    # 2-link
    for key, p in [("two_link", TwoLinkParams()), ("lm", lm), ("dls", dls), ("pinv", pinv), ("sdls", sdls),
                   ("transpose", jt), ("ccd", ccd), ("fabrik", fab)]:  # fmt: skip
        rows.append(_home("2-link", two, False, key, p, two.rest, n_small))
    for key, p in [("two_link", TwoLinkParams()), ("lm", lm), ("dls", dls), ("fabrik", fab)]:
        rows.append(_track("2-link", two, False, key, p, np.array([0.3, 0.6]), steps))
    # 10-link
    for key, p in [("lm", lm), ("dls", dls), ("pinv", pinv), ("sdls", sdls), ("transpose", jt),
                   ("ccd", ccd), ("fabrik", fab)]:  # fmt: skip
        rows.append(_home("10-link", ten, False, key, p, ten.rest, n_small if key != "transpose" else n_slow))
    for key, p in [("lm", lm), ("dls", dls), ("fabrik", fab), ("ccd", ccd)]:
        rows.append(_track("10-link", ten, False, key, p, np.full(10, 0.15), steps))
    # Panda position only
    for key, p in [("lm", lm), ("dls", dls), ("pinv", pinv), ("sdls", sdls), ("ccd", ccd), ("fabrik", fab)]:
        rows.append(_home("panda-pos", panda, False, key, p, PANDA_READY, n_small))
    # Panda full pose
    rows.append(_home("panda-pose", panda, True, "lm", lm, PANDA_READY, n_panda))
    rows.append(_home("panda-pose", panda, True, "lm+restarts", lm_r, PANDA_READY, n_panda))
    for key, p in [("dls", dls), ("pinv", pinv), ("sdls", sdls), ("ccd", ccd)]:
        rows.append(
            _home("panda-pose", panda, True, key, p, PANDA_READY, n_slow if key == "ccd" else n_small)
        )
    for key, p in [("lm", lm), ("dls", dls)]:
        rows.append(_track("panda-pose", panda, True, key, p, PANDA_READY, steps * 2, amp=0.3))
    # 100-link chain
    for key, p in [("lm", lm), ("dls", dls), ("fabrik", fab)]:
        rows.append(_track("100-link", hundred, False, key, p, np.full(100, 0.02), steps))
    rows.append(_home("100-link", hundred, False, "lm", lm, np.full(100, 0.02), n_slow))
    # batched full pose
    rows.append(_batch("panda-pose", panda, True, LMParams(restarts=50), 1000 if quick else 10_000))
    return rows
