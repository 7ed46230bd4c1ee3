"""Edits, files, quitting, autosave/recovery, race and step mode — through actions and frames."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from app.base import actions as A
from app.features.scenes import load_preset
from app.hosts.headless import HeadlessHost
from app.loop import update
from app.playground import AUTOSAVE_SECONDS, Playground
from ikcore.problem import Status


@pytest.fixture(scope="module")
def host() -> HeadlessHost:
    with HeadlessHost(1280, 720) as h:
        yield h


def test_quit_asks_first_when_there_are_unsaved_edits() -> None:
    state = load_preset("two_link")
    update.apply(state, [A.RequestQuit()])
    assert state.quit_now and not state.quit_asked  # nothing edited: quit at once
    state = load_preset("two_link")
    update.apply(state, [A.SetTarget(0, (0.5, 0.0, 1.0))])
    update.apply(state, [A.RequestQuit()])
    assert state.quit_asked and not state.quit_now
    update.apply(state, [A.CancelQuit()])
    assert not state.quit_asked and not state.quit_now
    update.apply(state, [A.RequestQuit(), A.ConfirmQuit(save=False)])
    assert state.quit_now


def test_save_then_open_round_trips_the_edited_scene(tmp_path: Path) -> None:
    state = load_preset("panda")
    update.apply(state, [A.SetTarget(0, (0.4, 0.2, 0.5)), A.SelectSolver("lm")])
    path = tmp_path / "mine.json"
    update.apply(state, [A.SaveScene(str(path))])
    assert not state.error and not state.dirty
    other = load_preset("two_link")
    update.apply(other, [A.OpenSceneFile(str(path))])
    assert other.model.name == "panda" and other.solver == "lm"
    np.testing.assert_allclose(other.target_position(0), (0.4, 0.2, 0.5))
    np.testing.assert_allclose(other.q, state.q)


def test_a_bad_scene_file_shows_the_error_and_keeps_the_scene(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(
        '{"version": 1, "model": {"preset": "panda"}, "goals": [{"kind": "position", "site": "nope"}]'
    )
    state = load_preset("two_link")
    q, goals = state.q.copy(), state.goals
    update.apply(state, [A.OpenSceneFile(str(bad))])
    assert "bad.json" in state.error
    assert state.scene_name == "two_link" and state.goals == goals
    np.testing.assert_array_equal(state.q, q)


def test_autosave_writes_the_recovery_file_and_the_next_start_offers_it(
    host: HeadlessHost, tmp_path: Path
) -> None:
    rec = tmp_path / "state" / "recovery.json"
    app = Playground(load_preset("two_link"), recovery_path=rec)
    assert app.state.recovery_offer is None
    app.dispatch(A.SetTarget(0, (0.3, 0.0, 1.5)))
    host.frame([], 0.5, app.build)
    assert not rec.exists()  # not yet: the autosave waits a few seconds after an edit
    frames = int(AUTOSAVE_SECONDS / 0.5) + 2
    host.run(app.build, frames=frames, dt=0.5)
    assert rec.is_file()
    saved = json.loads(rec.read_text())
    assert saved["goals"][0]["target"] == pytest.approx([0.3, 0.0, 1.5])
    # a "crash": a new session finds the file and offers it; restoring brings the target back
    app2 = Playground(load_preset("panda"), recovery_path=rec)
    assert app2.state.recovery_offer == str(rec)
    app2.dispatch(A.RestoreRecovery())
    host.frame([], 1 / 60, app2.build)
    assert app2.state.model.name == "two_link_arm"
    np.testing.assert_allclose(app2.state.target_position(0), (0.3, 0.0, 1.5))
    # a clean quit removes it
    app2.dispatch(A.RequestQuit(), A.ConfirmQuit(save=False))
    host.frame([], 1 / 60, app2.build)
    assert not rec.exists()


def test_race_mode_runs_every_solver_that_takes_the_goals() -> None:
    state = load_preset("chain10")
    # the race splits the interactive budget between the solvers (0.1 s each of 1 s); give them
    # room so a loaded machine does not turn a converging CCD into TIME_BUDGET
    state.time_budget = 10.0
    update.apply(state, [A.SetRace(True)])
    assert {"dls", "ccd", "fabrik", "lm"} <= set(state.race)
    assert "two_link" not in state.race  # the analytic 2-link solver does not take this model
    starts = {name: r.trace.q[0] for name, r in state.race.items() if r.trace is not None}
    for q0 in starts.values():  # all raced from the same pose (the one before the solve)
        np.testing.assert_allclose(q0, next(iter(starts.values())))
    assert all(r.status is Status.CONVERGED for r in state.race.values()), {
        n: r.status for n, r in state.race.items()
    }
    update.apply(state, [A.SetRace(False)])
    assert state.race == {}


def test_step_mode_goes_forward_and_back_and_reaches_the_solve() -> None:
    state = load_preset("panda_dh")
    start = tuple(state.model.clip_to_limits([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]))
    update.apply(state, [A.SelectSolver("dls"), A.SetPose(start), A.Solve()])
    assert state.result is not None and state.result.status is Status.CONVERGED
    q_solved = state.q.copy()
    update.apply(state, [A.SetStepMode(True), A.SetPose(start), A.Solve()])
    st = state.stepper
    assert st is not None and st.index == 0
    np.testing.assert_allclose(state.q, start)
    for _ in range(200):
        update.apply(state, [A.StepForward()])
        if state.stepper.history[-1].done:
            break
    assert state.result is not None and state.result.status is Status.CONVERGED
    np.testing.assert_allclose(state.q, q_solved, atol=1e-9)
    n = state.stepper.index
    update.apply(state, [A.StepBack(), A.StepBack()])
    assert state.stepper.index == n - 2
    np.testing.assert_allclose(state.q, state.stepper.history[n - 2].q)
    update.apply(state, [A.StepForward()])  # replayed, not recomputed
    assert len(state.stepper.history) == n + 1


def test_undo_redo_of_joint_edits() -> None:
    state = load_preset("panda")
    q0 = state.q.copy()
    update.apply(state, [A.SetJoint(0, 0.5)])
    assert state.q[0] == pytest.approx(0.5)
    update.apply(state, [A.Undo()])
    np.testing.assert_allclose(state.q, q0)
    update.apply(state, [A.Redo()])
    assert state.q[0] == pytest.approx(0.5)


def test_nan_target_is_refused_and_nothing_changes() -> None:
    state = load_preset("two_link")
    before = state.target_position(0)
    update.apply(state, [A.SetTarget(0, (float("nan"), 0.0, 1.0))])
    np.testing.assert_array_equal(state.target_position(0), before)
    assert "finite" in state.message


def test_goals_can_be_added_weighted_prioritised_and_removed() -> None:
    state = load_preset("ball_arm")
    n = len(state.goals)
    update.apply(state, [A.AddGoal("com")])
    assert len(state.goals) == n + 1 and state.goals[-1].kind.value == "com"
    update.apply(state, [A.SetGoalWeight(n, 5.0), A.SetGoalPriority(n, 2)])
    assert state.goals[n].weight == 5.0 and state.goals[n].priority == 2
    update.apply(state, [A.SetGoalWeight(n, -1.0)])
    assert state.goals[n].weight == 5.0 and "weight" in state.message
    update.apply(state, [A.RemoveGoal(n)])
    assert len(state.goals) == n
    update.apply(state, [A.AddGoal("position", "no_such_site")])
    assert "no_such_site" in state.message and len(state.goals) == n


def test_rest_prior_lowers_posture_error_without_moving_the_hands() -> None:
    state = load_preset("humanoid")
    start = tuple(state.q)
    update.apply(state, [A.SelectSolver("prioritized"), A.SetRestWeight(0.0), A.SetPose(start), A.Solve()])
    assert state.result is not None and state.result.status is Status.CONVERGED
    posture_off = float(np.linalg.norm(state.q[6:] - state.model.rest[6:]))
    update.apply(state, [A.SetRestWeight(0.5), A.SetPose(start), A.Solve()])
    assert state.result.status is Status.CONVERGED  # the goals are still met
    posture_on = float(np.linalg.norm(state.q[6:] - state.model.rest[6:]))
    assert posture_on < posture_off


def test_screenshot_requests_get_a_fresh_name_per_frame() -> None:
    state = load_preset("two_link")
    update.apply(state, [A.Screenshot()])
    first = state.screenshot_requested
    assert first is not None and first.startswith("ikplay-two_link-") and first.endswith(".png")
    state.frame_count += 5
    update.apply(state, [A.Screenshot()])
    assert state.screenshot_requested != first
    update.apply(state, [A.Screenshot("mine.png")])
    assert state.screenshot_requested == "mine.png"
