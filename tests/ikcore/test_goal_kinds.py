"""The one goal evaluation (ikcore.goals): each goal kind's rows against the definitions, computed
here from the site transforms / Jacobians and the centre of mass, for one configuration and a
batch; the row layout every residual reads; stack_goals is the same evaluation split per goal."""

from __future__ import annotations

import numpy as np
import pytest

from ikcore import forward_kinematics, presets
from ikcore.goals import GoalStack, angle_rows
from ikcore.kinematics import center_of_mass, com_jacobian, site_jacobians, site_transforms
from ikcore.problem import (
    Problem,
    com_goal,
    foot_plant,
    loop_closure,
    orientation_goal,
    pose_goal,
    position_goal,
    stack_goals,
)
from ikcore.solvers.evaluate import Evaluator
from ikcore.spatial import exp_so3, rot_x, rot_z


@pytest.fixture(scope="module")
def humanoid():
    return presets.humanoid()


def _goals(m):
    T = site_transforms(m, forward_kinematics(m, m.rest))
    S = {n: T[i] for i, n in enumerate(m.site_names)}
    R = np.eye(4)
    R[:3, :3] = rot_x(0.3)
    return (
        position_goal("l_palm", [0.3, 0.2, 1.1], weight=2.0),
        foot_plant("l_sole", S["l_sole"]),
        orientation_goal("head_top", rot_z(0.4)),
        com_goal([0.05, -0.02, 0.9], axes="xy"),
        pose_goal("r_palm", S["r_palm"] @ R),
        loop_closure("l_palm", "r_palm", pose=True),
        loop_closure("l_palm", "head_top"),
        com_goal([0.0, 0.0, 0.8], axes="z"),
    )


def _reference(m, goals, q):
    """Per goal (e, J) from the definitions: e = desired − current (the rotation still to go as
    the rotation vector w with exp(w) R_current = R_desired), J = the current value's Jacobian."""
    kin = forward_kinematics(m, q)
    names = list(m.site_names)
    T = site_transforms(m, kin)
    Js = site_jacobians(m, kin, np.arange(m.ns))
    c, Jc = center_of_mass(m, kin), com_jacobian(m, kin)
    out = []
    for g in goals:
        if g.kind.value == "com":
            ax = {"xy": [0, 1], "z": [2]}[g.axes]
            out.append(((g.target - c)[ax], Jc[ax], None))
            continue
        a = names.index(g.site)
        if g.kind.value == "loop":
            b = names.index(g.other_site)
            ep = T[b, :3, 3] - T[a, :3, 3]
            Jd = Js[a] - Js[b]
            if g.loop_pose:
                out.append((ep, Jd, (T[b, :3, :3], T[a, :3, :3])))
            else:
                out.append((ep, Jd[:3], None))
            continue
        t = g.target
        if g.kind.value == "position":
            out.append((t - T[a, :3, 3], Js[a, :3], None))
        elif g.kind.value == "orientation":
            out.append((np.zeros(0), Js[a, 3:], (t, T[a, :3, :3])))
        else:
            out.append((t[:3, 3] - T[a, :3, 3], Js[a], (t[:3, :3], T[a, :3, :3])))
    return out


def _check(goals, e_list, J_list, ref) -> None:
    for g, e, J, (ep, Jr, rot) in zip(goals, e_list, J_list, ref, strict=True):
        np.testing.assert_allclose(J, Jr, atol=1e-12, err_msg=g.label)
        n = ep.size
        np.testing.assert_allclose(e[:n], ep, atol=1e-12, err_msg=g.label)
        if rot is not None:
            Rt, Rc = rot
            w = e[n:]
            assert w.shape == (3,) and np.linalg.norm(w) <= np.pi + 1e-12
            np.testing.assert_allclose(exp_so3(w) @ Rc, Rt, atol=1e-10, err_msg=g.label)
        else:
            assert e.size == n


def test_every_goal_kind_matches_its_definition(humanoid) -> None:
    m = humanoid
    goals = _goals(m)
    stack = GoalStack(m, goals)
    assert {type(k).__name__ for k in stack.kinds} == {
        "PositionGoals",
        "OrientationGoals",
        "PoseGoals",
        "ComGoals",
        "LoopGoals",
    }
    rng = np.random.default_rng(3)
    Q = m.rest + rng.normal(0, 0.3, (5, m.nq))
    for q in Q:
        e, J = stack.evaluate(q)
        es = [e[s.rows] for s in stack.slots]
        Jl = [J[s.rows] for s in stack.slots]
        _check(goals, es, Jl, _reference(m, goals, q))
        # stack_goals: the same evaluation, split per goal
        e2, J2 = stack_goals(Problem(m, goals), forward_kinematics(m, q))
        _check(goals, e2, J2, _reference(m, goals, q))
    # a batch equals its configurations one by one
    eb, Jb = stack.evaluate(Q)
    for i, q in enumerate(Q):
        e1, J1 = stack.evaluate(q)
        np.testing.assert_allclose(eb[i], e1, atol=1e-12)
        np.testing.assert_allclose(Jb[i], J1, atol=1e-12)


def test_targets_come_from_the_caller_not_from_the_cached_stack(humanoid) -> None:
    """GoalStack.of is shared by every problem of a structure: the targets passed are used."""
    m = humanoid
    g = (position_goal("l_palm", [0.3, 0.2, 1.1]),)
    moved = (g[0].with_target([0.1, 0.0, 0.5]),)
    stack = GoalStack.of(m, g)
    assert GoalStack.of(m, moved) is stack
    q = m.rest
    e_moved, _ = stack.evaluate(q, stack.targets_of(moved))
    e_ref, _ = GoalStack(m, moved).evaluate(q)
    np.testing.assert_allclose(e_moved, e_ref, atol=1e-15)
    (e_split,), _ = stack_goals(Problem(m, moved), forward_kinematics(m, q))
    np.testing.assert_allclose(e_split, e_ref, atol=1e-15)


def test_one_row_layout_for_the_stack_and_the_evaluator(humanoid) -> None:
    m = humanoid
    goals = _goals(m)
    stack = GoalStack(m, goals)
    ev = Evaluator(Problem(m, goals))
    ang = np.concatenate([angle_rows(g) for g in goals])
    np.testing.assert_array_equal(ev.row_angle, ang)
    assert [int(sum(angle_rows(g))) for g in goals] == [0, 3, 3, 0, 3, 3, 0, 0]
    # both residual matrices sum each goal's length rows and angle rows (different column orders)
    G = len(goals)
    np.testing.assert_array_equal(ev.residual_matrix[:, 0::2], stack.residual_matrix[:, :G])
    np.testing.assert_array_equal(ev.residual_matrix[:, 1::2], stack.residual_matrix[:, G:])


def test_an_empty_batch_evaluates_to_empty_rows(humanoid) -> None:
    """B = 0 configurations (a finite-difference Jacobian of a model with nq = 0 asks for them)
    give (0, m) errors and (0, m, nq) Jacobians of every kind; reshape(B, -1) failed on them."""
    m = humanoid
    goals = _goals(m)
    stack = GoalStack(m, goals)
    e, J = stack.evaluate(np.zeros((0, m.nq)))
    assert e.shape == (0, stack.m) and J.shape == (0, stack.m, m.nq)
