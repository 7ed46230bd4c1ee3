"""The timeline (app/features/timeline.py, the Timeline window): a target trajectory solved per frame,
played by the frame's dt and scrubbed, through actions and the real frame function."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.base import actions as A
from app.base import solving
from app.base.events import MouseButton, MouseMove
from app.features import timeline
from app.features.scenes import load_preset
from app.hosts.headless import HeadlessHost
from app.loop import update
from app.playground import Playground
from ikcore import forward_kinematics, site_positions
from ikcore.trajectory import bspline_basis

W, H = 1280, 720


@pytest.fixture(scope="module")
def host() -> HeadlessHost:
    with HeadlessHost(W, H) as h:
        yield h


@pytest.fixture(autouse=True)
def generous_budgets(monkeypatch: pytest.MonkeyPatch) -> None:
    # wall-clock budgets make tests load-sensitive on a busy machine: give every fit plenty
    monkeypatch.setattr(timeline, "TRACK_BUDGET_S", 600.0)
    monkeypatch.setattr(timeline, "SPLINE_BUDGET_S", 120.0)


def _tip(state, Q):
    m = state.model
    return site_positions(m, forward_kinematics(m, Q), [m.site_index(state.goals[0].site)])[..., 0, :]


def _path(state, n=41):
    return tuple(tuple(float(v) for v in p) for p in timeline.demo_path(state, 0, n))


def _state(name="two_link"):
    st = load_preset(name)
    solving.solve_now(st)
    return st


@pytest.mark.parametrize("name", ["two_link", "three_link_planar", "ball_joint", "humanoid"])
def test_track_poses_reach_their_targets(name: str) -> None:
    st = _state(name)
    path = _path(st)
    q_start = st.q.copy()
    update.apply(st, [A.SetTimeline(path, 3.0, 0, "track")])
    tl = st.timeline
    assert isinstance(tl, timeline.Timeline) and tl.fit == "track"
    # 41 keys over 3 s are sampled at 30 frames per second along their polyline, keys kept
    assert tl.n == 121
    np.testing.assert_allclose(tl.path[::3], np.array(path), atol=1e-12)
    P = tl.path
    tips = _tip(st, tl.poses)
    np.testing.assert_allclose(tl.errors, np.linalg.norm(tips - P, axis=1), atol=1e-12)  # FK, not a claim
    assert tl.met.all(), (name, tl.message)
    assert np.all(tl.errors <= 1e-4)
    assert tl.max_step == pytest.approx(float(np.max(np.abs(np.diff(tl.poses, axis=0)))))
    assert f"{tl.n}/{tl.n} frames meet the goals" in tl.message
    # warm start: the first frame moves from the pose before the timeline by a small step only
    assert float(np.max(np.abs(tl.poses[0] - q_start))) < 0.1
    assert all(m.within_limits(q).all() for m, q in ((st.model, q) for q in tl.poses))


def test_a_frame_out_of_reach_is_reported_not_met() -> None:
    st = _state()
    path = [(0.5, 0.0, 1.0), (1.0, 0.0, 1.0), (3.0, 0.0, 0.0), (1.0, 0.0, 1.2)]  # |p| = 3 > l1 + l2
    update.apply(st, [A.SetTimeline(tuple(path), 1.5)])
    tl = st.timeline
    assert tl.n == 46  # 3 key intervals of 15 frames (30 per second)
    np.testing.assert_allclose(tl.path[[0, 15, 30, 45]], path, atol=1e-12)
    assert tl.met[[0, 15, 45]].all() and not tl.met[30]
    assert tl.errors[30] == pytest.approx(1.0, abs=1e-3)  # stretched towards it: 3 − 2
    reach = np.linalg.norm(tl.path, axis=1)
    np.testing.assert_array_equal(tl.met, reach <= 2.0)  # exactly the frames out of reach fail
    assert f"{int(tl.met.sum())}/46 frames" in tl.message


def test_max_joint_step_bounds_a_track() -> None:
    st = _state()
    path = _path(st, 11)
    update.apply(st, [A.SetTimeline(path, 1.0, 0, "track", 0.01)])
    assert st.timeline.max_step <= 0.01 + 1e-12
    assert not st.timeline.met.all()  # a loop needs faster joints: the track lags, and says so


def test_spline_is_a_curve_through_control_points_checked_by_fk() -> None:
    st = _state()
    path = _path(st, 31)
    update.apply(st, [A.SetTimeline(path, 2.0, 0, "spline")])
    tl = st.timeline
    assert tl.fit == "spline" and tl.control is not None and tl.control.shape == (timeline.SPLINE_CONTROL, 2)
    s = np.linspace(0.0, 1.0, tl.n)
    np.testing.assert_allclose(tl.poses, bspline_basis(timeline.SPLINE_CONTROL, s) @ tl.control, atol=1e-12)
    np.testing.assert_allclose(tl.path[::2], np.array(path), atol=1e-12)  # 31 keys over 2 s: 61 frames
    np.testing.assert_allclose(tl.errors, np.linalg.norm(_tip(st, tl.poses) - tl.path, axis=1), atol=1e-12)
    assert tl.met.tolist() == (tl.errors <= 1e-4).tolist()
    assert np.max(tl.errors) < 0.02  # 8 control points follow the loop to a few mm
    # between the samples the pose is the curve itself, and the target the path interpolated
    q, target = tl.pose_at(0.7)
    np.testing.assert_allclose(
        q, (bspline_basis(timeline.SPLINE_CONTROL, [0.35]) @ tl.control)[0], atol=1e-12
    )
    x = 0.7 / tl.h
    k = int(x)
    np.testing.assert_allclose(target, (k + 1 - x) * tl.path[k] + (x - k) * tl.path[k + 1], atol=1e-12)


def test_seek_shows_that_frame_and_clear_restores_the_scene() -> None:
    st = _state()
    q0, target0 = st.q.copy(), st.target_position(0)
    path = _path(st)
    update.apply(st, [A.SetTimeline(path, 4.0)])
    tl = st.timeline
    update.apply(st, [A.TimelineSeek(1.3)])
    k = round(1.3 / tl.h)
    assert tl.frame == k and not tl.playing
    np.testing.assert_allclose(st.q, tl.poses[k])
    np.testing.assert_allclose(st.target_position(0), tl.path[k])
    assert st.pose_check is not None and st.pose_check.all_met
    update.apply(st, [A.TimelineSeek(99.0)])
    assert tl.t == 4.0 and tl.frame == tl.n - 1
    update.apply(st, [A.ClearTimeline()])
    assert st.timeline is None
    np.testing.assert_allclose(st.q, q0)
    np.testing.assert_allclose(st.target_position(0), target0)


@pytest.mark.parametrize(
    ("act", "words"),
    [
        (A.SetTimeline(((0.0, 0.0, 1.0),), 1.0), "at least 2 points"),
        (A.SetTimeline(((0.0, 0.0, 1.0), (0.0, 0.0, math.nan)), 1.0), "NaN"),
        (A.SetTimeline(((0.0, 0.0, 1.0), (0.1, 0.0, 1.0)), 0.0), "duration must be seconds > 0"),
        (A.SetTimeline(((0.0, 0.0, 1.0), (0.1, 0.0, 1.0)), 1.0, 0, "bezier"), "valid: track, spline"),
        (A.SetTimeline(((0.0, 0.0, 1.0), (0.1, 0.0, 1.0)), 1.0, 3), "valid: 0 (position(tip))"),
        (A.TimelineSeek(1.0), "no timeline"),
    ],
)
def test_bad_timeline_input_names_the_fix_and_keeps_the_scene(act: A.Action, words: str) -> None:
    st = _state()
    q = st.q.copy()
    update.apply(st, [act])
    assert words in st.message
    assert st.timeline is None
    np.testing.assert_array_equal(st.q, q)


def test_play_advances_by_the_frames_dt_and_loops(host: HeadlessHost) -> None:
    app = Playground(load_preset("two_link"))
    host.run(app.build, frames=1)
    app.dispatch(A.SetTimeline(_path(app.state), 2.0))
    host.run(app.build, frames=1)
    tl = app.state.timeline
    assert app.state.ui.show_timeline and tl.t == 0.0
    app.dispatch(A.TimelinePlay(True))
    host.run(app.build, frames=1, dt=0.25)  # the action applies, then this frame's dt plays
    assert tl.playing and tl.t == pytest.approx(0.25)
    host.run(app.build, frames=5, dt=0.1)
    assert tl.t == pytest.approx(0.75)
    np.testing.assert_allclose(app.state.q, tl.poses[tl.frame])
    np.testing.assert_allclose(app.end_effector(), tl.path[tl.frame], atol=1e-4)  # the arm is on the path
    host.run(app.build, frames=3, dt=0.5)  # 2.25 s: past the end, wraps around
    assert tl.t == pytest.approx(0.25)
    app.dispatch(A.TimelinePlay(True, loop=False))
    host.run(app.build, frames=4, dt=0.5)
    assert tl.t == 2.0 and not tl.playing  # stops at the end without loop
    app.dispatch(A.TimelinePlay(False))
    host.run(app.build, frames=2, dt=0.5)
    assert tl.t == 2.0


def _click(host: HeadlessHost, app: Playground, box: tuple[float, float, float, float]) -> None:
    x, y = 0.5 * (box[0] + box[2]), 0.5 * (box[1] + box[3])
    for ev in ([MouseMove(x, y)], [MouseButton(0, True)], [MouseButton(0, False)], []):
        host.frame(ev, 1 / 60, app.build)


def test_the_window_opens_a_demo_plays_it_and_the_view_draws_the_path(host: HeadlessHost) -> None:
    app = Playground(load_preset("two_link"))
    app.dispatch(A.Toggle("show_timeline"))
    host.run(app.build, frames=3)
    lines_before = len(app._draw_list().line_segments)
    _click(host, app, app.timeline_view.hit_boxes["demo track"])
    tl = app.state.timeline
    assert isinstance(tl, timeline.Timeline) and tl.met.all()
    dl = app._draw_list()
    # the target path and the end effector's path: a polyline each, thinned to TRAIL_POINTS
    assert len(dl.line_segments) - lines_before == 2 * (timeline.TRAIL_POINTS - 1)
    drawn = timeline.trails(app.state, (1, 1, 1), (1, 1, 1))[0][0]
    assert all(np.min(np.linalg.norm(tl.path - p, axis=1)) < 1e-12 for p in drawn)  # points of the path
    _click(host, app, app.timeline_view.hit_boxes["play"])
    assert tl.playing
    t0 = tl.t
    host.run(app.build, frames=10, dt=0.05)
    assert tl.t == pytest.approx(t0 + 0.5, abs=1e-9)
    _click(host, app, app.timeline_view.hit_boxes["close"])
    assert app.state.timeline is None
    assert app.state.error == ""


def _screen(app: Playground, p: np.ndarray) -> tuple[float, float]:
    px, _ = app.state.camera.project(np.asarray(p, dtype=float), W, H)
    return float(px[0, 0]), float(px[0, 1])


def test_a_recorded_drag_becomes_a_timeline_with_the_drags_own_time(host: HeadlessHost) -> None:
    app = Playground(load_preset("two_link"))
    host.run(app.build, frames=2)
    q0, start = app.state.q.copy(), app.state.target_position(0)
    app.dispatch(A.TimelineRecord(True))
    host.frame([], 1 / 60, app.build)
    assert isinstance(app.state.timeline, timeline.Recording)
    end = np.array([0.9, 0.0, 1.2])
    x0, y0 = _screen(app, start)
    x1, y1 = _screen(app, end)
    host.frame([MouseMove(x0, y0)], 0.05, app.build)
    host.frame([MouseButton(0, True)], 0.05, app.build)
    seen = []
    for t in np.linspace(0, 1, 11)[1:]:
        host.frame([MouseMove(x0 + t * (x1 - x0), y0 + t * (y1 - y0))], 0.05, app.build)
        seen.append(app.state.target_position(0))
    host.frame([MouseButton(0, False)], 0.05, app.build)
    host.frame([], 0.05, app.build)
    tl = app.state.timeline
    assert isinstance(tl, timeline.Timeline) and tl.fit == "track"
    rec_frames = tl.n
    assert tl.duration == pytest.approx(0.05 * (len(seen)), abs=0.051)  # the drag's frames × dt, no clock
    assert rec_frames == round(tl.duration * timeline.FRAMES_PER_SECOND) + 1
    np.testing.assert_allclose(tl.path[-1], seen[-1], atol=1e-9)  # ends where the drag let go
    assert np.linalg.norm(tl.path[0] - start) < 0.05  # and starts where it began
    np.testing.assert_allclose(tl.q_before, q0)  # the track starts from the pose before the drag
    assert tl.met.all()
    app.dispatch(A.ClearTimeline())
    host.frame([], 1 / 60, app.build)
    np.testing.assert_allclose(app.state.q, q0)


def test_recording_without_a_drag_changes_nothing() -> None:
    st = _state()
    q = st.q.copy()
    update.apply(st, [A.TimelineRecord(True)])
    timeline.advance(st, 0.1)
    update.apply(st, [A.TimelineRecord(False)])
    assert st.timeline is None and "no drag" in st.message
    np.testing.assert_array_equal(st.q, q)


def test_timeline_actions_survive_a_session_file_round_trip() -> None:
    from app.loop.session import action_from_dict, action_to_dict

    st = _state()
    path = _path(st, 11)
    acts = [A.SetTimeline(path, 1.0, 0, "track"), A.TimelinePlay(True, loop=False), A.TimelineSeek(0.4)]
    again = [action_from_dict(action_to_dict(a)) for a in acts]
    st2 = _state()
    update.apply(st, acts)
    update.apply(st2, again)
    np.testing.assert_array_equal(st.timeline.poses, st2.timeline.poses)
    assert (st2.timeline.t, st2.timeline.loop, st2.timeline.playing) == (0.4, False, False)
