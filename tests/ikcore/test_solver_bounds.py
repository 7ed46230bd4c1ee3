"""Bounded work: no solver creeps at a held target, CCD's work does not grow with the goal count
past its time budget, restarts are on by default within a time budget."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

import ikcore as ik
from ikcore import presets
from ikcore.problem import Problem, Status, pose_goal, position_goal
from ikcore.solvers import CCDParams, LMParams, solve

_HELD = ("transpose", "pinv", "dls", "sdls", "lm", "ccd", "prioritized", "weighted")


def _panda_targets() -> dict[str, np.ndarray]:
    m = presets.panda()
    c, radius = ik.reach_sphere(m, m.site_names[0])
    far, inner = np.eye(4), np.eye(4)
    far[:3, 3] = c + np.array([radius + 0.5, 0.0, 0.0])  # beyond reach
    inner[:3, 3] = c + np.array([0.0, 0.0, -0.05])  # inside the ball, under the shoulder
    return {"far": far, "inner": inner}


@pytest.fixture
def counting_clock(monkeypatch: pytest.MonkeyPatch) -> None:
    """``time.perf_counter`` advancing 0.2 ms per call: wall-time budgets (automatic restarts,
    TIME_BUDGET) then end after the same work on every call, whatever the machine's load.

    Without it a held target's answer depends on the load: restarts run for a wall-time budget,
    so a call on a loaded machine may fit more restarts than the call that settled, and a new
    restart may find a better minimum (CI and a load-5 run saw pinv jump 3.1 rad at "inner").
    That is a jump found by more work, not the creep this test is for."""
    ticks = iter(range(1, 1 << 62))
    monkeypatch.setattr(time, "perf_counter", lambda: next(ticks) * 2e-4)


@pytest.mark.parametrize("key", _HELD)
@pytest.mark.parametrize("where", ["far", "inner"])
def test_no_solver_creeps_at_a_held_target(key: str, where: str, counting_clock: None) -> None:
    """The viewer re-solves from each answer while the target is held. Before: SDLS at a pose
    beyond reach moved every call (3.6e-7 … decaying, 1.5e-4 rad seen in the window), the
    transpose method under the shoulder 1.9e-6 rad per call."""
    m = presets.panda()
    problem = Problem(m, (pose_goal(m.site_names[0], _panda_targets()[where]),))
    q = m.rest.copy()
    for _ in range(40):  # settle: until a call leaves q as it was (SDLS never did)
        r = solve(problem, q, key)
        if np.array_equal(r.q, q):
            break
        q = r.q
    else:
        pytest.fail(
            f"{key} still moves after 40 solves at a held target ({float(np.abs(r.q - q).max()):.2g})"
        )
    for _ in range(4):
        r = solve(problem, q, key)
        assert not r.status.ok
        assert np.array_equal(r.q, q), (key, where, r.status, float(np.abs(r.q - q).max()))


def _many_goals(n: int) -> Problem:
    m = presets.humanoid()
    kin = ik.forward_kinematics(m, m.random_q(np.random.default_rng(5), span=0.3))
    goals = []
    for i in range(n):
        s = m.site_names[i % len(m.site_names)]
        p = ik.site_transforms(m, kin, [m.site_index(s)])[0][:3, 3]
        goals.append(position_goal(s, p, name=f"g{i}"))
    return Problem(m, tuple(goals))


def test_ccd_has_a_time_budget_reported_as_time_budget() -> None:
    """201 goals on the humanoid took 14.7 s per CCD solve (no budget existed: CCDParams had no
    time_budget). A solve now stops at its budget with TIME_BUDGET."""
    assert CCDParams().time_budget > 0
    conflicting = _many_goals(201)
    moved = conflicting.with_goals(
        tuple(
            g.with_target(g.target + 0.3 * np.sin(np.arange(3) + i)) for i, g in enumerate(conflicting.goals)
        )
    )
    r = solve(moved, None, CCDParams(time_budget=1e-6))
    assert r.status is Status.TIME_BUDGET and r.iterations <= 2


@pytest.mark.parametrize("name", ["panda", "telescoping_arm"])
def test_ccd_with_many_copies_of_a_goal_is_the_same_as_one_goal_of_their_weight(name: str) -> None:
    """The goal-vectorised sweep: for pins and prismatic joints each joint's optimum is linear in
    the goals' weights, so 40 copies of a pose goal move the joints as one goal of weight 40."""
    m = getattr(presets, name)()
    site = m.site_names[0]
    T = ik.site_transforms(m, ik.forward_kinematics(m, m.random_q(np.random.default_rng(2))), [0])[0]
    many = tuple(pose_goal(site, T, name=f"g{i}") for i in range(40))
    p = CCDParams(time_budget=0.0)
    for n in (1, 5):
        a = solve(Problem(m, many, max_iterations=n), m.rest, p)
        b = solve(Problem(m, (pose_goal(site, T, weight=40.0),), max_iterations=n), m.rest, p)
        assert a.iterations == b.iterations
        np.testing.assert_allclose(a.q, b.q, atol=1e-9)


SHARED = Path(__file__).parents[2].parent / "shared" / "urdf"  # as tests/ikcore/test_io_urdf.py


def _urdf_pose_targets(name: str, site: str, n: int):
    from ikcore.io.urdf import load_urdf

    m, _ = load_urdf(SHARED / f"{name}.urdf")
    Q = m.random_q(np.random.default_rng(13), n)
    T = ik.site_transforms(m, ik.forward_kinematics(m, Q), [m.site_index(site)])[:, 0]
    return m, [Problem(m, (pose_goal(site, T[i]),)) for i in range(n)]


@pytest.mark.skipif(not SHARED.is_dir(), reason=f"real robot URDFs not found at {SHARED}")
@pytest.mark.parametrize(("name", "site"), [("panda", "panda_grasptarget"), ("sawyer", "right_l6")])
def test_restarts_are_on_by_default_for_full_pose_goals_on_real_arms(name: str, site: str) -> None:
    """Full-pose targets (FK of random in-limit configurations) from home: the default LM used
    to give up after its first attempt (Panda URDF 18/30, Sawyer 28/30). By default a failed
    single solve now restarts from seeded random configurations within ``restart_budget``
    (0.1 s; here 10 s so the count of restarts, not the machine's speed, decides)."""
    from ikcore.solvers import LMParams

    assert LMParams().auto_restarts and LMParams().restarts == 0 and 0 < LMParams().restart_budget < 1
    m, problems = _urdf_pose_targets(name, site, 30)
    once = LMParams(auto_restarts=False)
    default = LMParams(restart_budget=10.0)
    first = [solve(p, m.rest, once) for p in problems]
    failed = [p for p, r in zip(problems, first, strict=True) if not r.status.ok]
    assert failed  # the case this test is about happens
    for p in failed:
        r = solve(p, m.rest, default)
        assert r.status.ok and "random restart" in r.message, (r.status, r.message)
    # a first attempt that converges (the tracking path) never restarts
    for p, r0 in zip(problems, first, strict=True):
        if r0.status.ok:
            r = solve(p, m.rest, LMParams())
            assert r.status.ok and "restart" not in r.message and r.iterations == r0.iterations
            break


def test_restarts_at_a_held_target_keep_the_answer() -> None:
    """LM's restarts at an unreachable pose end in the same local minimum again and again, their
    E differing by rounding. Before: a restart whose E was lower by 1e-16 relative replaced the
    answer (q moved by 1.2e-9 rad), so a held target crept whenever the wall-clock restart budget
    let another restart run (CI, loaded: test_no_solver_creeps_at_a_held_target[inner-lm]). An
    explicit count makes it deterministic: 500 restarts, none better by more than rounding."""
    m = presets.panda()
    problem = Problem(m, (pose_goal(m.site_names[0], _panda_targets()["inner"]),))
    settle = LMParams(restarts=100, auto_restarts=False)  # counts, not the wall clock
    q = m.rest.copy()
    for _ in range(40):
        r = solve(problem, q, settle)
        if np.array_equal(r.q, q):
            break
        q = r.q
    r = solve(problem, q, LMParams(restarts=500, auto_restarts=False))
    assert not r.status.ok and "500 random restart(s)" in r.message
    assert np.array_equal(r.q, q), float(np.abs(r.q - q).max())
