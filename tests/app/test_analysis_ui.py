"""Every solution, the workspace and the c-space section in the real UI (scripted clicks)."""

from __future__ import annotations

import numpy as np
import pytest

from app.base import actions as A
from app.base.events import MouseButton, MouseMove
from app.features.scenes import load_preset
from app.hosts.headless import HeadlessHost
from app.playground import Playground
from ikcore import analysis as an
from ikcore import forward_kinematics, site_positions

W, H = 1280, 720


@pytest.fixture(scope="module")
def host() -> HeadlessHost:
    with HeadlessHost(W, H) as h:
        yield h


def _click(host: HeadlessHost, app: Playground, box: tuple[float, float, float, float]) -> None:
    x, y = 0.5 * (box[0] + box[2]), 0.5 * (box[1] + box[3])
    for ev in ([MouseMove(x, y)], [MouseButton(0, True)], [MouseButton(0, False)], []):
        host.frame(ev, 1 / 60, app.build)


def _open(host: HeadlessHost, name: str, tab: str) -> Playground:
    app = Playground(load_preset(name))
    app.state.ui.show_jacobian_panel = True
    app.cspace.select_tab = tab
    host.run(app.build, frames=3)
    return app


def test_the_two_link_arm_lists_two_solutions_and_clicking_one_selects_it(host: HeadlessHost) -> None:
    app = _open(host, "two_link", "Solutions")
    sols = app.overlays.solutions
    assert sols is not None and sols.count == 2
    assert {s.branch for s in sols.solutions} == {"elbow_up", "elbow_down"}
    k, other = next(
        (i + 1, s)
        for i, s in enumerate(sols.solutions)
        if an.config_distance(app.state.model, s.q, app.state.q) > 0.1
    )
    assert f"solution {k}" in app.cspace.hit_boxes
    tip = app.end_effector()
    _click(host, app, app.cspace.hit_boxes[f"solution {k}"])
    np.testing.assert_allclose(app.state.q, other.q, atol=1e-9)
    np.testing.assert_allclose(app.end_effector(), tip, atol=1e-9)  # same target, other elbow


def test_the_other_branch_is_drawn_as_a_ghost(host: HeadlessHost) -> None:
    app = _open(host, "two_link", "Solutions")
    dl = app._draw_list()
    ghost = dl.capsule_rgba[:, 3] < 1.0
    assert ghost.sum() == 2  # the other elbow branch: two translucent links
    app.dispatch(A.Toggle("show_solutions"))
    host.frame([], 1 / 60, app.build)
    assert (app._draw_list().capsule_rgba[:, 3] < 1.0).sum() == 0


def test_dragging_the_cspace_marker_moves_the_arm(host: HeadlessHost) -> None:
    app = _open(host, "two_link", "C-space")
    box = app.cspace.hit_boxes["cspace marker"]
    q0 = app.state.q.copy()
    x, y = 0.5 * (box[0] + box[2]), 0.5 * (box[1] + box[3])
    events = [[MouseMove(x, y)], [MouseButton(0, True)]]
    events += [[MouseMove(x + 8 * k, y)] for k in range(1, 8)]
    events += [[MouseButton(0, False)], []]
    for ev in events:
        host.frame(ev, 1 / 60, app.build)
    dq = app.state.q - q0
    assert dq[0] > 0.2 and abs(dq[1]) < 0.05  # moved along the x DOF (joint1) only
    m = app.state.model
    p = site_positions(m, forward_kinematics(m, app.state.q))[0]
    np.testing.assert_allclose(app.end_effector(), p)


def test_the_workspace_overlay_matches_the_exact_annulus(host: HeadlessHost) -> None:
    app = _open(host, "two_link", "Solutions")
    dl = app._draw_list()
    v = dl.tri_vertices.astype(float)
    assert len(v) > 100
    r = np.hypot(v[:, 0], v[:, 2])
    region = an.two_link_region(app.state.model)
    cell = 2 * region.r_max * 1.02 / 220
    assert r.max() <= region.r_max + 1.5 * cell  # the filled cells stay inside the outer circle
    app.dispatch(A.Toggle("show_workspace"))
    host.frame([], 1 / 60, app.build)
    assert len(app._draw_list().tri_vertices) == 0


def test_the_jacobian_tab_shows_the_live_jacobian_and_the_ellipsoid(host: HeadlessHost) -> None:
    app = _open(host, "panda", "Jacobian")
    dl = app._draw_list()
    yellow = np.all(np.abs(dl.line_rgba[:, :3] - (1.0, 0.85, 0.3)) < 1e-3, axis=1)
    assert yellow.sum() == 3 * 48  # three principal ellipses of the velocity ellipsoid
    assert app.state.error == ""


def test_clicking_the_ghost_in_the_3d_view_makes_it_the_current_pose(host: HeadlessHost) -> None:
    app = _open(host, "two_link", "Solutions")
    app.state.ui.show_jacobian_panel = False
    host.frame([], 1 / 60, app.build)
    ghosts = app.pointer.ghosts
    assert len(ghosts) == 1
    m = app.state.model
    kin = forward_kinematics(m, ghosts[0])
    elbow = kin.T_world_frame[1, :3, 3]  # the ghost's elbow is away from the real arm
    px, _ = app.state.camera.project(elbow, W, H)
    tip = app.end_effector()
    _click(host, app, (px[0, 0], px[0, 1], px[0, 0], px[0, 1]))
    np.testing.assert_allclose(app.state.q, ghosts[0], atol=1e-12)
    np.testing.assert_allclose(app.end_effector(), tip, atol=1e-9)
