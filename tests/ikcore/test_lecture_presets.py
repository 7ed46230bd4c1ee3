"""The joint slides' presets (ball_joint, prism_arm, gantry, two_link_unequal): their models match
the lecture's formulas, and the shipped scenes open and solve through app.features.scenes.load_preset."""

from __future__ import annotations

import numpy as np
import pytest

from app.base import solving
from app.features.scenes import load_preset, preset_menu
from ikcore import JointKind, fd_site_jacobian, forward_kinematics, presets, site_positions
from ikcore.analysis import analytic_solutions, lecture
from ikcore.problem import Problem, Status, position_goal
from ikcore.spatial import exp_so3

NEW = ("ball_joint", "prism_arm", "gantry", "two_link_unequal")


def _tip(model, q):
    return site_positions(model, forward_kinematics(model, q), [model.site_index("tip")])[0]


@pytest.mark.parametrize("name", NEW)
def test_preset_is_in_the_menu_opens_and_solves_its_target(name: str) -> None:
    menu = dict(preset_menu())
    assert name in menu and menu[name] and "\n" not in menu[name]
    state = load_preset(name)
    res = solving.solve(state)
    assert res.status is Status.CONVERGED, (name, res.status, res.message)
    p = _tip(state.model, res.q)
    assert np.linalg.norm(p - state.target_position(0)) <= 1e-4
    assert state.model.within_limits(res.q).all()


def test_ball_joint_is_rodrigues() -> None:
    m = presets.ball_joint()
    assert [JointKind(int(k)) for k in m.joint_kind] == [JointKind.BALL] and m.nq == 3
    r = np.array([0.4, -1.1, 0.7])
    np.testing.assert_allclose(_tip(m, r), exp_so3(r) @ [0, 0, 1.0], atol=1e-12)
    J = fd_site_jacobian(m, r, "tip")[:3]
    assert np.linalg.matrix_rank(J, tol=1e-6) == 2  # spinning about the link does not move the tip
    assert lecture.ball_jacobian(m, np.zeros(3), "tip").error < 1e-12


def test_prism_arm_is_polar_and_its_prismatic_column_is_the_axis() -> None:
    m = presets.prism_arm()
    assert [JointKind(int(k)) for k in m.joint_kind] == [JointKind.REVOLUTE, JointKind.PRISMATIC]
    th, d = 0.6, 0.35
    rad = 0.8 + d
    np.testing.assert_allclose(_tip(m, [th, d]), rad * np.array([np.sin(th), 0, np.cos(th)]), atol=1e-12)
    J = fd_site_jacobian(m, np.array([th, d]), "tip")[:3]
    np.testing.assert_allclose(J[:, 0], rad * np.array([np.cos(th), 0, -np.sin(th)]), atol=1e-7)
    np.testing.assert_allclose(J[:, 1], [np.sin(th), 0, np.cos(th)], atol=1e-7)
    assert m.planar and (m.lower[1], m.upper[1]) == (0.0, 1.0)


def test_gantry_is_linear_and_one_newton_step_solves_it() -> None:
    m = presets.gantry()
    assert [JointKind(int(k)) for k in m.joint_kind] == [JointKind.PRISMATIC, JointKind.PRISMATIC]
    np.testing.assert_allclose(_tip(m, [0.4, 0.5]), [0.4, 0.0, 0.8], atol=1e-12)
    for q in ([0.0, 0.0], [-0.7, 1.1]):
        J = fd_site_jacobian(m, np.array(q), "tip")[:3]
        np.testing.assert_allclose(J, [[1, 0], [0, 0], [0, 1]], atol=1e-7)
    goal = np.array([-0.3, 0.0, 1.2])
    s = lecture.section(Problem(m, (position_goal("tip", goal),)), np.zeros(2))
    k = int(np.argmin(np.abs(s.c - 1.0)))
    assert s.error[k] < 1e-12  # the linearisation is exact: the true error follows the prediction
    np.testing.assert_allclose(s.error, s.linear_error, atol=1e-12)


def test_two_link_unequal_has_the_annulus_hole() -> None:
    state = load_preset("two_link_unequal")
    m = state.model
    assert m.nq == 2
    np.testing.assert_allclose(np.linalg.norm(_tip(m, [0.3, np.pi])), 0.5, atol=1e-12)  # folded: 1 − 0.5
    np.testing.assert_allclose(np.linalg.norm(_tip(m, [0.3, 0.0])), 1.5, atol=1e-12)
    inside_hole = Problem(m, (position_goal("tip", [0.2, 0.0, 0.2]),))
    assert analytic_solutions(inside_hole).count == 0  # |p| = 0.28 < l1 − l2: no solution
    ring = Problem(m, (position_goal("tip", [0.9, 0.0, 0.6]),))
    assert analytic_solutions(ring).count == 2  # elbow up and down
