"""The analysis window's Section tab and the Jacobian tab's two comparisons, through the real
frame function (headless EGL, scripted actions and clicks)."""

from __future__ import annotations

import numpy as np
import pytest

from app.base import actions as A
from app.base import solving
from app.base.events import MouseButton, MouseMove
from app.features.scenes import load_preset
from app.hosts.headless import HeadlessHost
from app.loop import update
from app.playground import Playground
from app.ui import analysis_lecture, analysis_panel, analysis_widgets
from ikcore import forward_kinematics, site_positions
from ikcore.analysis import lecture

W, H = 1280, 720


@pytest.fixture(scope="module")
def host() -> HeadlessHost:
    with HeadlessHost(W, H) as h:
        yield h


def _click(host: HeadlessHost, app: Playground, box: tuple[float, float, float, float]) -> None:
    x, y = 0.5 * (box[0] + box[2]), 0.5 * (box[1] + box[3])
    for ev in ([MouseMove(x, y)], [MouseButton(0, True)], [MouseButton(0, False)], []):
        host.frame(ev, 1 / 60, app.build)


def _away(app: Playground, q: tuple[float, ...]) -> None:
    """Put the arm somewhere that does not meet the goal (a pose set by hand is not solved)."""
    app.dispatch(A.SetPose(q, source="test"))


def test_show_section_opens_the_window_on_the_section_tab(host: HeadlessHost) -> None:
    app = Playground(load_preset("two_link"))
    host.run(app.build, frames=2)
    assert not analysis_panel.window_open(app.state.ui)
    _away(app, (0.3, 0.5))
    app.dispatch(A.Toggle("show_section"))
    host.run(app.build, frames=3)
    assert analysis_panel.window_open(app.state.ui)
    assert "section plot" in app.cspace.hit_boxes  # the Section tab was brought to the front
    sec = app.cspace.section
    want = lecture.section(
        solving.make_problem(app.state), app.state.q, "newton", n=analysis_lecture.SECTION_SAMPLES
    )
    np.testing.assert_allclose(sec.theta_star, want.theta_star)
    np.testing.assert_allclose(sec.error, want.error)
    # the numbers the tab plots: the true error by FK at θ₀ + c·θ*, and the prediction
    m, goal = app.state.model, app.state.target_position(0)
    tips = site_positions(m, forward_kinematics(m, sec.q), [0])[:, 0]
    np.testing.assert_allclose(sec.error, np.linalg.norm(goal - tips, axis=1), atol=1e-12)
    assert sec.linear_error[np.argmin(np.abs(sec.c - 1.0))] == pytest.approx(0.0, abs=1e-9)
    assert app.state.error == ""


def test_the_transpose_choice_is_a_click(host: HeadlessHost) -> None:
    app = Playground(load_preset("two_link"))
    _away(app, (0.3, 0.5))
    app.state.ui.show_section = True
    host.run(app.build, frames=3)
    assert app.state.section_method == "newton"
    _click(host, app, app.cspace.hit_boxes["section transpose"])
    assert app.state.section_method == "transpose"
    host.frame([], 1 / 60, app.build)
    sec = app.cspace.section
    assert sec.method == "transpose"
    np.testing.assert_allclose(sec.theta_star, sec.J.T @ sec.e)


def test_the_2dof_heatmap_shows_the_section_line() -> None:
    st = load_preset("two_link")
    st.q = np.array([0.3, 0.5])
    st.ui.show_section = True
    view = analysis_widgets.CSpaceView()
    cmap = analysis_widgets.cspace_map(st, view)
    line = analysis_lecture.section_on_map(st, view, cmap)
    sec = view.section
    np.testing.assert_allclose(line[0], st.q)  # c = 0: θ₀
    np.testing.assert_allclose(line[-1], st.q + sec.c[-1] * sec.theta_star)  # straight: θ₀ + c·θ*
    # a 7-DOF arm: θ* moves DOF outside the map's plane, so no line is claimed there
    pd = load_preset("panda")
    update.apply(pd, [A.SetTarget(0, (0.4, 0.2, 0.5))])
    pd.q = pd.model.rest.copy()
    pview = analysis_widgets.CSpaceView()
    assert analysis_lecture.section_on_map(pd, pview, analysis_widgets.cspace_map(pd, pview)) is None


def test_the_3d_view_draws_the_true_path_and_the_straight_prediction(host: HeadlessHost) -> None:
    app = Playground(load_preset("two_link"))
    _away(app, (0.3, 0.5))
    host.run(app.build, frames=2)
    n0 = len(app._draw_list().line_segments)
    app.dispatch(A.Toggle("show_section"))
    host.run(app.build, frames=2)
    trails = analysis_lecture.section_trails(app.state, app.cspace, (0, 0, 1), (1, 1, 0))
    true, straight = trails[0][0], trails[1][0]
    assert len(app._draw_list().line_segments) - n0 == (len(true) - 1) + (len(straight) - 1)
    np.testing.assert_allclose(true[0], straight[0])  # both start at the tip p(θ₀)
    sec = app.cspace.section
    assert len(straight) == 2  # the prediction is a straight line: p₀ + c·Jθ* for c in [0, c_max]
    at_1 = straight[0] + (straight[1] - straight[0]) / sec.c[-1]
    np.testing.assert_allclose(at_1, app.state.target_position(0), atol=1e-9)  # reaches g at c = 1
    cs = sec.c[:: analysis_lecture.SECTION_TRAIL_EVERY]
    k1 = int(np.argmin(np.abs(cs - 1.0)))
    assert cs[k1] == pytest.approx(1.0)
    assert np.linalg.norm(true[k1] - app.state.target_position(0)) > 1e-3  # the arm does not
    m = app.state.model
    np.testing.assert_allclose(
        true[k1], site_positions(m, forward_kinematics(m, sec.theta0 + sec.theta_star), [0])[0]
    )


@pytest.mark.parametrize(
    ("preset", "toggle"),
    [("three_link_planar", "naive_jacobian"), ("ball_arm", "ball_small_rotation")],
)
def test_a_comparison_toggle_opens_the_jacobian_tab(host: HeadlessHost, preset: str, toggle: str) -> None:
    app = Playground(load_preset(preset))
    host.run(app.build, frames=2)
    app.dispatch(A.Toggle(toggle))
    host.run(app.build, frames=3)
    assert analysis_panel.window_open(app.state.ui)
    assert app.state.error == ""
    img = host.read_pixels()
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50
    # the gap curve of the ball comparison is computed for the first ball joint
    if toggle == "ball_small_rotation":
        _angles, gap = app.cspace.gap
        assert gap[0] < 1e-12 and np.all(np.diff(gap[:8]) > 0)


def test_a_bad_section_method_is_refused() -> None:
    st = load_preset("two_link")
    update.apply(st, [A.SetSectionMethod("gauss")])
    assert st.section_method == "newton" and "newton, transpose" in st.message
