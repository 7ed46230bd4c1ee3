"""Issue 13, item 7 and the app side of item 8: the viewer's logic, driven through the real
frame function (headless EGL, scripted actions and input events)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.base import actions as A
from app.base import solving
from app.base.events import MouseButton, MouseMove
from app.features.scenes import load_preset
from app.hosts.headless import HeadlessHost
from app.playground import Playground
from app.ui import solver_panel
from app.view import overlays
from ikcore import analysis as an
from ikcore import problem as P
from ikcore.problem import Status

W, H = 1280, 720


@pytest.fixture(scope="module")
def host() -> HeadlessHost:
    with HeadlessHost(W, H) as h:
        yield h


def _goals_met_at(app: Playground, q: np.ndarray) -> solving.PoseCheck:
    state = app.state
    keep = state.q
    state.q = np.asarray(q, dtype=float)
    try:
        return solving.check_pose(state, "test")
    finally:
        state.q = keep


# -- ghosts solve every goal ----------------------------------------------------------------------
def test_humanoid_ghosts_meet_every_goal_not_only_the_first(host: HeadlessHost) -> None:
    # before: the search solved goal 0 (left foot) only; a ghost had its right foot 0.83 m off
    app = Playground(load_preset("humanoid"))
    host.run(app.build, frames=3)
    ghosts = app._ghosts()
    assert ghosts, "the humanoid's default target has other solutions to show"
    assert len(app.overlays.solutions.problem.goals) == len(app.state.goals)
    for g in ghosts:
        check = _goals_met_at(app, g.q)
        assert check.all_met, check.goals


def test_three_link_lists_its_two_elbows_when_the_orientation_goal_counts(host: HeadlessHost) -> None:
    # before: 54 "distinct solutions" (the orientation goal was ignored: a 1-D family sampled)
    app = Playground(load_preset("three_link_planar"))
    app.state.ui.show_jacobian_panel = True
    host.run(app.build, frames=3)
    sols = app.overlays.solutions
    assert sols is not None and sols.count == 2
    assert {s.branch for s in sols.solutions} == {"elbow_up", "elbow_down"}
    for s in sols.solutions:
        assert _goals_met_at(app, s.q).all_met


# -- a branch outside the limits is drawn distinctly ----------------------------------------------
def _two_link_with_elbow_limit(host: HeadlessHost) -> Playground:
    app = Playground(load_preset("two_link"))
    q = app.state.q
    elbow = 1
    lo, hi = (0.0, math.pi) if q[elbow] > 0 else (-math.pi, 0.0)  # the current elbow's side only
    app.dispatch(A.SetJointLimits(elbow, lo, hi))
    host.run(app.build, frames=3)
    return app


def test_a_ghost_outside_the_joint_limits_is_red_dashed_and_labelled(host: HeadlessHost) -> None:
    app = _two_link_with_elbow_limit(host)
    ghosts = app._ghosts()
    assert len(ghosts) == 1 and not ghosts[0].limits_ok
    assert not app.state.model.within_limits(ghosts[0].q)
    dl = app._draw_list()
    ghost_rows = dl.capsule_rgba[:, 3] < 1.0
    assert ghost_rows.sum() == 2
    np.testing.assert_allclose(dl.capsule_rgba[ghost_rows, :3], [overlays.GHOST_LIMITS_RGB] * 2, atol=1e-6)
    assert np.all(dl.capsule_rgba[ghost_rows, 3] < 0.3)  # fainter than an ordinary ghost (0.35)
    dashes = np.all(np.isclose(dl.line_rgba[:, :3], overlays.GHOST_LIMITS_RGB, atol=1e-6), axis=1)
    assert dashes.sum() >= 2 * 6  # a dashed centre line along each link
    assert [t for t, _, _ in app.ghost_labels] == [ghosts[0].label]
    assert "violates limits" in ghosts[0].label


def test_an_ordinary_ghost_is_not_flagged(host: HeadlessHost) -> None:
    app = Playground(load_preset("two_link"))
    host.run(app.build, frames=3)
    ghosts = app._ghosts()
    assert len(ghosts) == 1 and ghosts[0].limits_ok
    assert app.ghost_labels == []


# -- step mode ------------------------------------------------------------------------------------
def test_step_mode_says_paused_with_the_total_and_follows_a_moved_target(host: HeadlessHost) -> None:
    app = Playground(load_preset("chain10"))
    app.dispatch(A.SelectSolver("dls"), A.SetPose(tuple(app.state.model.rest)), A.SetStepMode(True))
    host.run(app.build, frames=2)
    assert app.state.error == ""
    t0 = app.state.target_position(0)
    new = t0 + np.array([-0.6, 0.0, -0.4])
    app.dispatch(A.SetTarget(0, tuple(new)))
    host.run(app.build, frames=2)
    for _ in range(7):
        app.dispatch(A.StepForward())
        host.frame([], 1 / 60, app.build)
    st = app.state.stepper
    assert app.state.error == ""
    assert st is not None and st.index == 7 and not st.current.done
    # before: "7 / 7" and status "max_iterations" (iteration budget spent) while merely paused
    assert (
        solver_panel.step_label(app.state) == f"paused at iteration 7 of {solving.INTERACTIVE_MAX_ITERATIONS}"
    )
    assert solver_panel.status_text(app.state) == "paused (step mode)"
    # before: the solution list / ghosts kept the old target's solutions in step mode
    sols = app.overlays.solutions
    assert sols is not None
    np.testing.assert_allclose(sols.problem.goals[0].target, new)
    moved = new + np.array([0.2, 0.0, 0.3])
    app.dispatch(A.SetTarget(0, tuple(moved)))
    host.run(app.build, frames=2)
    assert app.state.stepper is not None and app.state.stepper.index == 0  # restarted on the new target
    np.testing.assert_allclose(app.overlays.solutions.problem.goals[0].target, moved)


# -- the c-space marker stays within the limits -------------------------------------------------
def test_dragging_the_cspace_marker_past_a_limit_clamps_the_pose_and_the_marker(host: HeadlessHost) -> None:
    app = Playground(load_preset("panda"))
    app.state.ui.show_jacobian_panel = True
    app.cspace.select_tab = "C-space"
    host.run(app.build, frames=4)
    m = app.state.model
    b = app.cspace.hit_boxes["cspace marker"]
    x, y = 0.5 * (b[0] + b[2]), 0.5 * (b[1] + b[3])
    host.frame([MouseMove(x, y)], 1 / 60, app.build)
    host.frame([MouseButton(0, True)], 1 / 60, app.build)
    for k in range(1, 16):
        host.frame([MouseMove(x - 40 * k, y - 12 * k)], 1 / 60, app.build)  # far past q1's lower limit
        assert m.within_limits(app.state.q)
        mi, mj = app.cspace.marker_at
        assert m.lower[0] - 1e-9 <= mi <= m.upper[0] + 1e-9 and m.lower[1] - 1e-9 <= mj <= m.upper[1] + 1e-9
    host.frame([MouseButton(0, False)], 1 / 60, app.build)
    assert app.state.q[0] == pytest.approx(m.lower[0])  # it went as far as allowed
    assert app.state.pose_check is not None and app.state.pose_check.source == "the c-space marker"


# -- the solver panel shows the real state after a ghost click or an undo -------------------------
def test_after_a_ghost_click_the_panel_shows_the_goals_at_that_pose(host: HeadlessHost) -> None:
    app = Playground(load_preset("two_link"))
    host.run(app.build, frames=3)
    (ghost,) = app._ghosts()
    app.dispatch(A.SetPose(tuple(ghost.q), source="a clicked ghost"))
    host.frame([], 1 / 60, app.build)
    assert app.state.result is None
    # before: "no solve yet: drag the target"
    assert solver_panel.status_text(app.state) == "pose from a clicked ghost, not solved"
    assert app.state.pose_check.all_met  # a ghost meets every goal


def test_after_an_undo_the_panel_shows_the_goals_at_the_restored_pose(host: HeadlessHost) -> None:
    app = Playground(load_preset("two_link"))
    host.run(app.build, frames=2)
    app.dispatch(A.SetJoint(0, 0.3))
    host.frame([], 1 / 60, app.build)
    assert solver_panel.status_text(app.state).startswith("pose from joint slider")
    app.dispatch(A.Undo())
    host.frame([], 1 / 60, app.build)
    assert solver_panel.status_text(app.state) == "pose from undo, not solved"
    assert app.state.pose_check.all_met  # the pose before the slider move was solved
    app.dispatch(A.Solve())
    host.frame([], 1 / 60, app.build)
    assert app.state.pose_check is None and solver_panel.status_text(app.state) == "converged"


# -- opening over unsaved edits asks, like quitting -------------------------------------------------
def test_opening_a_preset_over_unsaved_edits_asks_first(host: HeadlessHost) -> None:
    app = Playground(load_preset("two_link"))
    host.frame([], 1 / 60, app.build)
    app.dispatch(A.SetTarget(0, (0.8, 0.0, 0.9)))
    host.frame([], 1 / 60, app.build)
    assert app.state.dirty
    app.dispatch(A.LoadPreset("panda"))
    host.run(app.build, frames=2)  # the question shows (a modal popup)
    assert app.state.scene_name == "two_link" and app.state.open_asked == A.LoadPreset("panda")
    app.dispatch(A.CancelOpen())
    host.frame([], 1 / 60, app.build)
    assert app.state.scene_name == "two_link" and app.state.open_asked is None and app.state.dirty
    app.dispatch(A.LoadPreset("panda"))
    host.frame([], 1 / 60, app.build)
    app.dispatch(A.ConfirmOpen(save=False))
    host.frame([], 1 / 60, app.build)
    assert app.state.scene_name == "panda" and not app.state.dirty


def test_save_and_open_saves_first(host: HeadlessHost, tmp_path) -> None:  # type: ignore[no-untyped-def]
    app = Playground(load_preset("two_link"))
    app.state.scene_path = str(tmp_path / "mine.scene.json")
    app.dispatch(A.SetTarget(0, (0.8, 0.0, 0.9)))
    app.dispatch(A.LoadPreset("panda"), A.ConfirmOpen(save=True))
    host.frame([], 1 / 60, app.build)
    assert app.state.scene_name == "panda"
    assert (tmp_path / "mine.scene.json").is_file()


def test_a_clean_scene_opens_without_asking(host: HeadlessHost) -> None:
    app = Playground(load_preset("two_link"))
    app.dispatch(A.LoadPreset("panda"))
    host.frame([], 1 / 60, app.build)
    assert app.state.scene_name == "panda" and app.state.open_asked is None


# -- a "branch switched" note lasts only while it is true -------------------------------------------
def test_the_branch_switched_note_is_cleared_by_the_next_edit(host: HeadlessHost) -> None:
    app = Playground(load_preset("two_link"))
    host.run(app.build, frames=3)
    (ghost,) = app._ghosts()
    q_prev = app.state.q.copy()
    app.state.q = ghost.q.copy()  # the other elbow: what a jump looks like between two frames
    app._check_branch(q_prev, app.overlays.solutions)
    assert app.state.branch_note.startswith("branch switched")
    host.frame([], 1 / 60, app.build)
    app.dispatch(A.OrbitView(5.0, 0.0))  # looking around does not move the arm: still true
    host.frame([], 1 / 60, app.build)
    assert app.state.branch_note.startswith("branch switched")
    app.dispatch(A.SetPose(tuple(q_prev), source="a clicked ghost"))  # back on the first branch
    host.frame([], 1 / 60, app.build)
    assert app.state.branch_note == ""  # before: the stale message stayed


# -- every interactive solve and ghost search is time-bounded ----------------------------------------
def _many_goals(app: Playground, n: int) -> None:
    state = app.state
    sites = state.model.site_names
    rng = np.random.default_rng(0)
    goals = [P.position_goal(sites[k % len(sites)], rng.uniform(-3, 3, 3) * [1, 0, 1]) for k in range(n)]
    state.goals = tuple(goals)


def test_a_scene_with_201_goals_solves_within_the_time_budget(host: HeadlessHost) -> None:
    app = Playground(load_preset("chain10"))
    app.dispatch(A.SelectSolver("dls"))
    host.frame([], 1 / 60, app.build)
    _many_goals(app, 201)
    app.state.time_budget = 0.005
    problem = solving.make_problem(app.state)
    assert problem.time_budget == 0.005  # before: None, a solve ran to its iteration cap
    app.dispatch(A.Solve())
    host.frame([], 1 / 60, app.build)
    res = app.state.result
    assert res is not None and res.status is Status.TIME_BUDGET
    assert res.iterations < solving.INTERACTIVE_MAX_ITERATIONS
    assert solver_panel.status_text(app.state) == "time_budget"


def test_race_solvers_share_the_budget(host: HeadlessHost) -> None:
    app = Playground(load_preset("chain10"))
    host.frame([], 1 / 60, app.build)
    _many_goals(app, 201)
    app.state.time_budget = 0.02
    app.dispatch(A.SetRace(True))
    host.frame([], 1 / 60, app.build)
    assert app.state.race
    assert any(r.status is Status.TIME_BUDGET for r in app.state.race.values())


def test_the_ghost_search_reports_a_spent_budget(host: HeadlessHost) -> None:
    app = Playground(load_preset("chain10"))
    host.frame([], 1 / 60, app.build)
    _many_goals(app, 201)
    app.overlays.time_budget = 1e-4
    sols = app.overlays.solution_set(app.state)
    assert sols is not None and sols.timed_out
    state = load_preset("two_link")
    full = an.find_solutions(solving.make_problem(state), state.q, method="multistart", time_budget=5.0)
    assert not full.timed_out


def test_the_cspace_map_gets_coarser_instead_of_freezing_the_window() -> None:
    from app.ui.analysis_widgets import CSPACE_RES, bounded_cspace_map
    from ikcore.problem import Problem

    state = load_preset("chain10")
    sites = state.model.site_names
    rng = np.random.default_rng(0)
    goals = tuple(P.position_goal(sites[0], rng.uniform(-3, 3, 3) * [1, 0, 1]) for _ in range(201))
    problem = Problem(state.model, goals)
    # before: always 96 x 96 — 15.8 s for these 201 goals, every time a target moved
    cmap, res = bounded_cspace_map(problem, 0, 1, state.q, budget=1e-3)
    assert res == 16 and cmap.error.shape == (16, 16)
    small = load_preset("two_link")
    _, res_small = bounded_cspace_map(Problem(small.model, small.goals), 0, 1, small.q, budget=30.0)
    assert res_small == CSPACE_RES


def test_the_live_window_bounds_every_analysis() -> None:
    live = Playground(load_preset("two_link"), live=True)
    assert live.overlays.time_budget == overlays.SOLUTION_BUDGET_S
    assert live.overlays.verify_budget == overlays.VERIFY_BUDGET_S
    assert live.overlays.sampling_budget == overlays.SAMPLING_BUDGET_S
    from app.ui import analysis_widgets

    assert live.cspace.budget == analysis_widgets.CSPACE_BUDGET_S
    headless = Playground(load_preset("two_link"))
    for b in (headless.overlays.time_budget, headless.overlays.verify_budget, headless.cspace.budget):
        assert b is not None and 0 < b < 60
