"""The lecture's words in the UI: branch names that mean the same thing everywhere, pin / ball /
prism, θᵢ for joints without better names."""

from __future__ import annotations

import numpy as np
import pytest

import ikcore as ik
from ikcore import analysis as an
from ikcore import presets
from ikcore.problem import Problem, Status, position_goal
from ikcore.solvers import solve, solve_batch
from ikcore.solvers.analytic import ELBOW_DOWN, ELBOW_UP, TwoLinkParams

# targets right of, left of, and far left-below the shoulder (which sits at the origin)
TARGETS = [(1.2, 0.0, 0.8), (-1.2, 0.0, 0.8), (-0.9, 0.0, -0.6), (0.7, 0.0, -1.1), (-1.5, 0.0, 0.2)]


def _elbow_height_over_line(m: ik.Model, q: np.ndarray, t: np.ndarray) -> float:
    """How far the elbow lies above the line shoulder → target, measured along world z at the
    elbow's x (positive = above)."""
    kin = ik.forward_kinematics(m, q)
    shoulder, elbow = kin.T_world_frame[0, :3, 3], kin.T_world_frame[1, :3, 3]
    d = t - shoulder
    # the line z(x) = shoulder_z + (x − shoulder_x) d_z / d_x (the targets are never straight up)
    line_z = shoulder[2] + (elbow[0] - shoulder[0]) * d[2] / d[0]
    return float(elbow[2] - line_z)


@pytest.mark.parametrize("target", TARGETS)
def test_elbow_up_puts_the_elbow_above_the_shoulder_target_line_on_both_sides(target) -> None:
    m = presets.two_link_arm(1.0, 0.7)
    t = np.array(target)
    pr = Problem(m, (position_goal("tip", t),))
    up = solve(pr, m.rest, TwoLinkParams(branch=ELBOW_UP))
    down = solve(pr, m.rest, TwoLinkParams(branch=ELBOW_DOWN))
    assert up.status is down.status is Status.CONVERGED
    assert _elbow_height_over_line(m, up.q, t) > 1e-3
    assert _elbow_height_over_line(m, down.q, t) < -1e-3
    # the batched closed form picks the same branches
    for branch, q in ((ELBOW_UP, up.q), (ELBOW_DOWN, down.q)):
        b = solve_batch(pr, np.tile(m.rest, (2, 1)), np.tile(t, (2, 1)), TwoLinkParams(branch=branch))
        np.testing.assert_allclose(b.q[0], q, atol=1e-9)
    # and the solution list names them the same way
    sols = an.analytic_solutions(pr, m.rest)
    assert sols is not None and {s.branch for s in sols.solutions} == {ELBOW_UP, ELBOW_DOWN}
    for s in sols.solutions:
        h = _elbow_height_over_line(m, s.q, t)
        assert (h > 0) == (s.branch == ELBOW_UP)


def test_the_solution_list_and_the_solver_parameter_use_the_same_branch_names() -> None:
    import dataclasses

    choices = dataclasses.fields(TwoLinkParams)[0].metadata["choices"]
    for name in ("two_link", "three_link_planar"):
        from app.base.solving import make_problem
        from app.features.scenes import load_preset

        st = load_preset(name)
        if name == "three_link_planar":  # a pose goal: the 3-link closed form's two elbows
            from ikcore.problem import pose_goal

            T = np.eye(4)
            T[:3, 3] = (1.2, 0.0, 0.9)
            st.goals = (pose_goal("tip", T),)
        sols = an.find_solutions(make_problem(st), st.q)
        assert sols.method == "analytic"
        assert {s.branch for s in sols.solutions} <= set(choices), name


def test_joints_get_the_lectures_symbols_only_where_they_have_no_better_name() -> None:
    from app.base.words import dof_label, dof_symbol, kind_tooltip, kind_word
    from ikcore import JointKind

    two = presets.two_link_arm()
    assert [dof_label(two, k) for k in range(2)] == ["θ₁", "θ₂"]  # its names are joint1, joint2
    assert [dof_label(presets.tentacle(), k) for k in range(3)] == ["θ₁", "θ₂", "θ₃"]  # j1, j2 ...
    panda = presets.panda()
    assert dof_label(panda, 3) == "panda_link4_joint"  # a real name stays
    assert dof_symbol(panda, 3) == "θ₄"  # (the formulas write the symbol)
    tele = presets.telescoping_arm()
    assert [dof_label(tele, k) for k in range(tele.nq)] == list(tele.dof_names)
    assert [dof_symbol(tele, k) for k in range(tele.nq)] == ["θ₁", "d₂", "θ₃", "d₄"]
    ball = presets.ball_arm()
    assert dof_symbol(ball, 1) == "r₁[y]" and dof_symbol(ball, 3) == "θ₄"
    assert [kind_word(k) for k in (JointKind.REVOLUTE, JointKind.BALL, JointKind.PRISMATIC)] == [
        "pin",
        "ball",
        "prism",
    ]
    assert "revolute" in kind_tooltip(JointKind.REVOLUTE) and "prismatic" in kind_tooltip(JointKind.PRISMATIC)
