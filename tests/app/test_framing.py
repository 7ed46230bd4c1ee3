"""Framing: after start, a preset load, R, panel toggles, a UI-scale change and a resize, every
target projects inside the 3D view the panels leave visible (issue 15). Headless (EGL).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import moderngl
import numpy as np
import pytest

from app.base import actions as A
from app.base.camera import OrbitCamera
from app.features.scenes import load_preset, load_robot_file, preset_menu
from app.hosts.headless import HeadlessHost, create_egl_context
from app.playground import Playground
from ikcore import forward_kinematics, site_positions

PRESETS = [name for name, _ in preset_menu()]
ROBOTS = sorted(Path(__file__).resolve().parents[1].joinpath("data").glob("*.urdf"))
W, H = 1280, 720


@pytest.fixture(scope="module")
def ctx() -> Iterator[moderngl.Context]:
    c = create_egl_context()
    yield c
    c.release()


def _visible_rect(app: Playground, w: int, h: int, scale: float) -> tuple[float, float, float, float]:
    rect = app.view_rect(w, h, scale)
    return (0.0, 0.0, float(w), float(h)) if rect is None else tuple(float(v) for v in rect)  # type: ignore[return-value]


def _assert_targets_visible(app: Playground, host: HeadlessHost, scale: float, when: str) -> None:
    state = app.state
    w, h = host.size
    x, y, rw, rh = _visible_rect(app, w, h, scale)
    goals = state.draggable_goals()
    assert goals, f"{state.scene_name} has a target to drag"
    pts = np.array([state.target_position(i) for i in goals])
    px, depth = state.camera.project(pts, w, h)
    inside = (px[:, 0] >= x) & (px[:, 0] <= x + rw) & (px[:, 1] >= y) & (px[:, 1] <= y + rh) & (depth > 0)
    assert inside.all(), (
        f"{state.scene_name}, {when}: targets {[state.goals[i].label for i in np.array(goals)[~inside]]} "
        f"at pixels {px[~inside].round(1).tolist()} are outside the 3D view {(x, y, rw, rh)} of a {w}x{h} frame"
    )


def _walk(app: Playground, host: HeadlessHost) -> None:
    """Start, R, panels off / on, analysis window, UI scale 2, resizes: targets stay visible."""
    host.run(app.build, frames=2)
    _assert_targets_visible(app, host, 1.0, "after start")
    app.dispatch(A.OrbitView(140, -60), A.ZoomView(6))  # the user looks elsewhere, zoomed in ...
    host.run(app.build, frames=1)
    app.dispatch(A.ResetView())  # ... and presses R
    host.run(app.build, frames=2)
    _assert_targets_visible(app, host, 1.0, "after R")
    for toggle in ("panels", "panels", "show_jacobian_panel"):
        app.dispatch(A.Toggle(toggle))
        host.run(app.build, frames=2)
        _assert_targets_visible(app, host, 1.0, f"after toggling {toggle}")
    host.runner.set_ui_scale(2.0)
    host.run(app.build, frames=2)
    _assert_targets_visible(app, host, 2.0, "at UI scale 2")
    w, h = host.size
    assert _visible_rect(app, w, h, 2.0)[2] >= w / 2, "UI scale 2 still leaves half the width to the 3D view"
    host.runner.set_ui_scale(1.0)
    app.dispatch(A.Toggle("show_jacobian_panel"))
    for size in ((1000, 600), (1600, 900), (800, 1000)):
        host.resize(*size)
        host.run(app.build, frames=2)
        _assert_targets_visible(app, host, 1.0, f"after a resize to {size}")


@pytest.mark.parametrize("name", PRESETS)
def test_preset_targets_stay_in_view(ctx: moderngl.Context, name: str) -> None:
    with HeadlessHost(W, H, ctx=ctx, msaa=0) as host:
        _walk(Playground(load_preset(name)), host)


@pytest.mark.parametrize("path", ROBOTS, ids=[p.stem for p in ROBOTS])
def test_robot_targets_stay_in_view(ctx: moderngl.Context, path: Path) -> None:
    with HeadlessHost(W, H, ctx=ctx, msaa=0) as host:
        _walk(Playground(load_robot_file(path)), host)


def test_preset_load_frames_the_new_scene(ctx: moderngl.Context) -> None:
    with HeadlessHost(W, H, ctx=ctx, msaa=0) as host:
        app = Playground(load_preset("two_link"))
        host.run(app.build, frames=2)
        for name in ("panda", "humanoid", "chain10"):
            app.dispatch(A.LoadPreset(name))
            host.run(app.build, frames=2)
            assert app.state.scene_name == name
            _assert_targets_visible(app, host, 1.0, "after opening it from the menu")


def test_two_link_start_is_clear_of_the_panels(ctx: moderngl.Context) -> None:
    """The issue's case: at start the 2-link tip and target sat under the Solver panel. Now the
    whole reach disc (radius l1 + l2 around the shoulder) is inside the 3D view."""
    with HeadlessHost(W, H, ctx=ctx, msaa=0) as host:
        app = Playground(load_preset("two_link"))
        host.run(app.build, frames=2)
        x, y, rw, rh = _visible_rect(app, W, H, 1.0)
        model = app.state.model
        stretched = forward_kinematics(model, np.zeros(model.nq))  # straight up: the tip at l1 + l2
        reach = float(np.linalg.norm(site_positions(model, stretched)[0]))
        assert reach == pytest.approx(2.0)  # the preset's l1 = l2 = 1
        ring = np.array([[reach * np.sin(a), 0.0, reach * np.cos(a)] for a in np.linspace(0, 2 * np.pi, 64)])
        px, _ = app.state.camera.project(ring, W, H)
        assert px[:, 0].min() >= x and px[:, 0].max() <= x + rw
        assert px[:, 1].min() >= y and px[:, 1].max() <= y + rh


@pytest.mark.parametrize("ortho", [False, True])
def test_fit_puts_points_in_an_offset_rect(ortho: bool) -> None:
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(40, 3)) * [0.8, 0.3, 0.5] + [1.0, -2.0, 0.5]
    cam = OrbitCamera(orthographic=ortho, azimuth=0.7, elevation=0.4)
    rect = (300.0, 22.0, 680.0, 500.0)
    f = cam.fit(pts, (W, H), rect, margin_px=10)
    px, depth = f.project(pts, W, H)
    assert np.all(depth > 0)
    assert px[:, 0].min() >= 310 - 1e-3 and px[:, 0].max() <= 970 + 1e-3
    assert px[:, 1].min() >= 32 - 1e-3 and px[:, 1].max() <= 512 + 1e-3
    # tight: the points fill the rectangle in at least one direction (within 1 %)
    fill = max(np.ptp(px[:, 0]) / 660, np.ptp(px[:, 1]) / 480)
    assert fill > 0.99
    assert (f.azimuth, f.elevation, f.orthographic) == (cam.azimuth, cam.elevation, cam.orthographic)
    assert f.orbit(40, 0).reset() == f  # the framed view is the home view


def _drawn_extent(scene, camera: OrbitCamera, w: int, h: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    """(N, 2) pixels: the extreme points, across the view, of every opaque capsule, sphere and
    pin-joint disc of a draw list (the figure, its site and target markers)."""
    right, up, _ = camera.basis()
    balls = []
    for c, r, rgba in (
        (
            np.asarray(scene.capsule_ends).reshape(-1, 3),
            np.repeat(scene.capsule_radius, 2),
            np.repeat(scene.capsule_rgba, 2, axis=0),
        ),
        (scene.sphere_centre, scene.sphere_radius, scene.sphere_rgba),
        (
            scene.cylinder_centre,
            np.hypot(scene.cylinder_radius, scene.cylinder_half_length),
            scene.cylinder_rgba,
        ),
    ):
        keep = np.asarray(rgba).reshape(-1, 4)[:, 3] >= 0.999  # not the ghosts (never framed)
        c, r = np.asarray(c, float).reshape(-1, 3)[keep], np.asarray(r, float).reshape(-1)[keep]
        balls += [c + s * r[:, None] * ax for ax in (right, up) for s in (1.0, -1.0)]
    px, _ = camera.project(np.concatenate(balls), w, h)
    return px


@pytest.mark.parametrize("analysis", [False, True], ids=["desk", "analysis window"])
@pytest.mark.parametrize("name", PRESETS)
def test_the_figure_as_drawn_is_framed_with_the_margin_at_start(
    ctx: moderngl.Context, name: str, analysis: bool
) -> None:
    """The framing counts the drawn size of the figure's balls and capsules, not only the joint
    origins: before, the humanoid's head and raised hand (balls) touched the top edge of the 3D
    view at first start (8 px free instead of the 24 px margin; with the analysis window open
    the head and the ellipsoid at its hand were cut)."""
    from app.view.framing import MARGIN_PX

    with HeadlessHost(W, H, ctx=ctx, msaa=0) as host:
        app = Playground(load_preset(name))
        app.state.ui.show_jacobian_panel = analysis
        host.run(app.build, frames=2)
        out = host.last_output
        x, y, rw, rh = _visible_rect(app, W, H, 1.0)
        px = _drawn_extent(out.scene, out.camera, W, H)
        free = min(px[:, 0].min() - x, x + rw - px[:, 0].max(), px[:, 1].min() - y, y + rh - px[:, 1].max())
        assert free >= MARGIN_PX - 1.5, (
            f"{name}: the drawn figure comes {free:.1f} px from the 3D view's edge"
        )
