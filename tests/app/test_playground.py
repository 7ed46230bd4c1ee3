"""The real frame function driven by scripted input events, headless on EGL (never skipped)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from app.base import actions as A
from app.base.events import MouseButton, MouseMove, MouseWheel
from app.features.scenes import load_preset, open_scene, preset_menu
from app.hosts.headless import HeadlessHost
from app.playground import Playground
from ikcore import forward_kinematics, site_positions
from ikcore.problem import Status

W, H = 1280, 720


@pytest.fixture(scope="module")
def host() -> HeadlessHost:
    with HeadlessHost(W, H) as h:
        yield h


def _screen(app: Playground, p: np.ndarray) -> tuple[float, float]:
    px, _ = app.state.camera.project(p, W, H)
    return float(px[0, 0]), float(px[0, 1])


def _drag(host: HeadlessHost, app: Playground, start: np.ndarray, end: np.ndarray, steps: int = 12) -> None:
    host.frame([], 1 / 60, app.build)  # warm-up frame (it frames the camera: project after it)
    x0, y0 = _screen(app, start)
    x1, y1 = _screen(app, end)
    host.frame([MouseMove(x0, y0)], 1 / 60, app.build)
    host.frame([MouseButton(0, True)], 1 / 60, app.build)
    for t in np.linspace(0, 1, steps)[1:]:
        host.frame([MouseMove(x0 + t * (x1 - x0), y0 + t * (y1 - y0))], 1 / 60, app.build)
    host.frame([MouseButton(0, False)], 1 / 60, app.build)
    host.frame([], 1 / 60, app.build)


def test_dragging_the_target_moves_the_end_effector_onto_it(host: HeadlessHost) -> None:
    app = Playground(load_preset("two_link"))
    start = app.state.target_position(0)
    end = np.array([1.1, 0.0, 0.7])  # reachable: |p| = 1.30 < l1 + l2 = 2
    _drag(host, app, start, end)
    target = app.state.target_position(0)
    np.testing.assert_allclose(target, end, atol=2e-2)  # the mouse ray hit within a pixel or so
    assert app.state.drag is None
    assert app.state.result is not None and app.state.result.status is Status.CONVERGED
    np.testing.assert_allclose(app.end_effector(), target, atol=1e-4)


def test_drag_beyond_reach_reports_unreachable_with_closest_reach(host: HeadlessHost) -> None:
    app = Playground(load_preset("two_link"))
    m = app.state.model
    reach = float(np.linalg.norm(site_positions(m, forward_kinematics(m, np.zeros(m.nq)))[0]))  # l1 + l2
    far = np.array([1.0, 0.0, 0.5]) * (reach + 0.4) / np.hypot(1.0, 0.5)
    _drag(host, app, app.state.target_position(0), far, steps=6)
    res = app.state.result
    assert res is not None and res.status is Status.UNREACHABLE
    assert res.closest_reach is not None
    np.testing.assert_allclose(res.closest_reach, far * reach / np.linalg.norm(far), atol=2e-3)
    np.testing.assert_allclose(app.end_effector(), res.closest_reach, atol=1e-6)  # stretched towards it


def test_wheel_over_the_view_zooms_but_over_a_panel_it_does_not(host: HeadlessHost) -> None:
    app = Playground(load_preset("panda"))
    host.frame([MouseMove(W / 2, H / 2)], 1 / 60, app.build)
    d0 = app.state.camera.distance  # after the first frame: it frames the robot in the view
    host.frame([MouseWheel(0, 2)], 1 / 60, app.build)
    host.frame([], 1 / 60, app.build)
    d1 = app.state.camera.distance
    assert d1 < d0
    host.frame([MouseMove(60, 200)], 1 / 60, app.build)  # over the model panel
    host.frame([MouseWheel(0, 2)], 1 / 60, app.build)
    host.frame([], 1 / 60, app.build)
    assert app.state.camera.distance == pytest.approx(d1)


def test_switching_solvers_changes_the_result(host: HeadlessHost) -> None:
    app = Playground(load_preset("chain10"))
    from app.base import solving

    names = [n for n in solving.solver_names() if n in ("dls", "ccd", "jacobian_transpose", "pinv", "lm")]
    assert len(names) >= 2
    results = {}
    for name in names[:2]:
        app.dispatch(A.SetPose(tuple(app.state.model.rest)), A.SelectSolver(name))
        host.frame([], 1 / 60, app.build)
        assert app.state.solver == name
        results[name] = app.state.result
    a, b = (results[n] for n in names[:2])
    assert a is not None and b is not None
    assert a.iterations != b.iterations or not np.allclose(a.q, b.q)


def test_a_bad_preset_keeps_the_scene_and_shows_the_error(host: HeadlessHost) -> None:
    app = Playground(load_preset("two_link"))
    q = app.state.q.copy()
    app.dispatch(A.LoadPreset("no_such_robot"))
    host.frame([], 1 / 60, app.build)
    assert "no_such_robot" in app.state.error
    assert app.state.scene_name == "two_link"
    np.testing.assert_array_equal(app.state.q, q)


def test_undo_restores_the_target_after_a_drag(host: HeadlessHost) -> None:
    app = Playground(load_preset("two_link"))
    before = app.state.target_position(0)
    _drag(host, app, before, np.array([0.6, 0.0, 1.2]), steps=4)
    assert not np.allclose(app.state.target_position(0), before)
    app.dispatch(A.Undo())
    host.frame([], 1 / 60, app.build)
    np.testing.assert_allclose(app.state.target_position(0), before)


@pytest.mark.parametrize("name", [n for n, _ in preset_menu()])
def test_every_preset_renders_and_solves_its_default_target(host: HeadlessHost, name: str) -> None:
    app = Playground(load_preset(name))
    host.run(app.build, frames=2)
    img = host.read_pixels()
    assert img.shape == (H, W, 3)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50  # a real picture, not a blank frame
    res = app.state.result
    assert res is not None and res.status is Status.CONVERGED, (name, res and res.status, res and res.message)
    kin = forward_kinematics(app.state.model, app.state.q)
    site = app.state.model.site_index(app.state.goals[0].site)
    assert np.all(np.isfinite(site_positions(app.state.model, kin, [site])))


def test_rendering_is_deterministic(host: HeadlessHost) -> None:
    imgs = []
    for _ in range(2):
        app = Playground(load_preset("panda"))
        host.run(app.build, frames=3)
        imgs.append(host.read_pixels())
    assert np.array_equal(imgs[0], imgs[1])


def test_a_bug_in_a_panel_is_shown_and_the_app_keeps_running(
    host: HeadlessHost, monkeypatch: pytest.MonkeyPatch
) -> None:
    from app.ui import model_panel

    app = Playground(load_preset("panda"))
    host.frame([], 1 / 60, app.build)
    q = app.state.q.copy()

    def broken(*_args: object) -> list:
        import imgui_bundle.imgui as imgui

        imgui.begin("half-built window")  # left open on purpose: ImGui's stack must be recovered
        raise RuntimeError("boom")

    monkeypatch.setattr(model_panel, "model_panel", broken)
    host.run(app.build, frames=3)
    assert "boom" in app.state.error and "scene is kept" in app.state.error
    np.testing.assert_array_equal(app.state.q, q)
    monkeypatch.undo()
    app.dispatch(A.DismissError())
    host.run(app.build, frames=2)
    assert app.state.error == ""
    assert len(np.unique(host.read_pixels().reshape(-1, 3), axis=0)) > 50


def test_pose_goal_gizmo_rotation_edit_is_applied(host: HeadlessHost) -> None:
    from ikcore.spatial import rot_z

    app = Playground(load_preset("panda"))
    host.frame([], 1 / 60, app.build)
    T = np.array(app.state.goals[0].target)
    T[:3, :3] = rot_z(0.3) @ T[:3, :3]
    app.dispatch(A.SetTargetPose(0, tuple(map(tuple, T))))  # what the gizmo emits
    host.frame([], 1 / 60, app.build)
    res = app.state.result
    assert res is not None and res.status is Status.CONVERGED
    from ikcore import site_transforms

    Ts = site_transforms(app.state.model, forward_kinematics(app.state.model, app.state.q), [0])[0]
    np.testing.assert_allclose(Ts[:3, :3], T[:3, :3], atol=1e-3)


SHARED_URDF = Path(__file__).resolve().parents[2].parent / "shared" / "urdf"


@pytest.mark.parametrize("robot", ["shipped panda", "panda", "sawyer", "laikago"])
def test_the_real_urdf_robots_open_in_the_viewer(host: HeadlessHost, robot: str) -> None:
    path = SHARED_URDF / f"{robot}.urdf"
    if robot == "shipped panda":  # in every clone
        path = Path(__file__).resolve().parents[2] / "assets" / "robots" / "panda" / "urdf" / "panda.urdf"
    elif not SHARED_URDF.is_dir():
        pytest.skip(f"the shared robot files are not beside this clone ({SHARED_URDF})")
    app = Playground(open_scene(path))
    host.run(app.build, frames=2)
    assert app.state.model.nb >= 12
    assert app.state.result is not None and app.state.result.status is Status.CONVERGED
    img = host.read_pixels()
    arm_px, _ = app.state.camera.project(app.end_effector(), W, H)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50
    assert 0 <= arm_px[0, 0] < W and 0 <= arm_px[0, 1] < H  # the end effector is in view


def test_msaa_can_be_switched_at_run_time(host: HeadlessHost) -> None:
    app = Playground(load_preset("panda"))
    host.run(app.build, frames=2)
    with_msaa = host.read_pixels()
    host.runner.set_msaa(0)
    try:
        host.run(app.build, frames=2)
        without = host.read_pixels()
        assert host.runner.target.msaa == 0
        differ = np.any(with_msaa != without, axis=2)
        assert 0 < differ.mean() < 0.05  # only silhouette pixels change
    finally:
        host.runner.set_msaa(2)
