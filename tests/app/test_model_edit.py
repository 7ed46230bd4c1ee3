"""Editing the model from the UI: link lengths, limits, kinds, locks, adding / removing links."""

from __future__ import annotations

import numpy as np
import pytest

from app.base import actions as A
from app.features import model_edit
from app.features.scenes import load_preset, scene_from_state
from app.hosts.headless import HeadlessHost
from app.loop import update
from app.playground import Playground
from ikcore import ModelError, forward_kinematics, presets, site_positions
from ikcore import analysis as an
from ikcore.problem import Status


def test_link_length_edit_moves_the_next_joint_and_keeps_the_rest() -> None:
    m = presets.two_link_arm(1.0, 1.0)
    m2 = model_edit.set_link_length(m, 0, 1.5)
    assert model_edit.link_length(m2, 0) == pytest.approx(1.5)
    assert model_edit.link_length(m2, 1) == pytest.approx(1.0)
    p = site_positions(m2, forward_kinematics(m2, [0.0, 0.0]))[0]
    np.testing.assert_allclose(p, [0, 0, 2.5], atol=1e-12)
    with pytest.raises(ModelError, match="must be finite and >= 0"):
        model_edit.set_link_length(m, 0, float("nan"))


def test_add_and_remove_links() -> None:
    m = presets.two_link_arm(1.0, 1.0)
    m3 = model_edit.add_link(m)
    assert m3.nq == 3 and m3.site_names == ("tip",)
    p = site_positions(m3, forward_kinematics(m3, np.zeros(3)))[0]
    np.testing.assert_allclose(p, [0, 0, 3.0], atol=1e-12)
    m2 = model_edit.remove_link(m3)
    assert m2.nq == 2
    np.testing.assert_allclose(
        site_positions(m2, forward_kinematics(m2, np.zeros(2)))[0], [0, 0, 2.0], atol=1e-12
    )
    with pytest.raises(ModelError):
        model_edit.remove_link(model_edit.remove_link(m2))  # the root cannot go


def test_kind_and_limit_edits_and_q_remap() -> None:
    m = presets.two_link_arm()
    m2 = model_edit.set_joint_kind(m, 1, "prismatic")
    assert m2.kind(1).name == "PRISMATIC"
    q = model_edit.remap_q(m, np.array([0.3, 0.7]), m2)
    assert q[0] == pytest.approx(0.3)
    m3 = model_edit.set_joint_limits(m, 1, -0.5, 0.5)
    assert m3.lower[1] == -0.5 and m3.upper[1] == 0.5
    with pytest.raises(ModelError, match="exceeds"):
        model_edit.set_joint_limits(m, 1, 1.0, -1.0)
    m4 = model_edit.set_joint_kind(m, 1, "ball")
    assert m4.nq == 4


def test_editing_the_link_length_updates_the_workspace_and_saves_in_full() -> None:
    state = load_preset("two_link")
    update.apply(state, [A.SetLinkLength(0, 1.5)])
    region = an.two_link_region(state.model)
    assert region.r_max == pytest.approx(2.5)
    assert state.result is not None and state.result.status is Status.CONVERGED
    scene = scene_from_state(state)
    assert scene.model_ref is None and scene.model is state.model  # the edited model is saved itself
    update.apply(state, [A.Undo()])
    assert an.two_link_region(state.model).r_max == pytest.approx(2.0)  # the edit is undone


def test_undo_and_redo_of_adding_a_link() -> None:
    state = load_preset("two_link")
    update.apply(state, [A.AddLink()])
    assert state.model.nq == 3 and state.q.shape == (3,)
    update.apply(state, [A.Undo()])
    assert state.model.nq == 2 and state.q.shape == (2,)
    update.apply(state, [A.Redo(), A.Solve()])
    assert state.model.nq == 3 and state.result is not None


def test_lock_keeps_a_joint_while_solving() -> None:
    state = load_preset("three_link_planar")
    update.apply(state, [A.ToggleLock(1)])
    q1 = state.q[1]
    update.apply(state, [A.SetTarget(0, (0.9, 0.0, 1.2)), A.Solve()])
    assert state.q[1] == pytest.approx(q1)
    update.apply(state, [A.ToggleLock(1)])
    assert state.locked == ()


def test_limits_edit_is_respected_by_the_solver() -> None:
    state = load_preset("chain10")
    update.apply(state, [A.SetJointLimits(0, -0.2, 0.2), A.SetTarget(0, (1.5, 0.0, 1.5)), A.Solve()])
    assert -0.2 - 1e-9 <= state.q[0] <= 0.2 + 1e-9


def test_bad_edits_are_refused_and_nothing_changes() -> None:
    state = load_preset("two_link")
    m = state.model
    update.apply(state, [A.SetJointLimits(0, 1.0, -1.0)])
    assert state.model is m and "refused" in state.message


def test_the_edit_ui_adds_a_link_through_the_real_frame() -> None:
    with HeadlessHost(1280, 720) as host:
        app = Playground(load_preset("two_link"))
        app.dispatch(A.AddLink())
        host.run(app.build, frames=2)
        assert app.state.model.nq == 3
        assert app.state.result is not None and app.state.result.status is Status.CONVERGED
        assert len(app._draw_list().capsule_ends) >= 3
