"""HiDPI: the UI scale (fonts, style, layout) and the window → framebuffer coordinate conversion.

One unit everywhere: framebuffer pixels (see "Units and HiDPI" in app/loop/frame_runner.py). A frame
at UI scale 2 into a framebuffer twice as big must lay out the 1x UI with every rectangle doubled,
and input in framebuffer pixels must still drag the arm. Headless (EGL), never skipped.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import moderngl
import numpy as np
import pytest
from imgui_bundle import imgui
from imgui_bundle.imgui import internal as imgui_internal

from app.base import actions as A
from app.base.events import MouseButton, MouseMove
from app.cli.options import parse_ui_scale
from app.features.scenes import load_preset
from app.hosts.headless import HeadlessHost, create_egl_context
from app.hosts.window import WindowHost, window_to_framebuffer
from app.loop.frame_runner import FrameInput, FrameOutput
from app.loop.input import PICK_RADIUS_PX
from app.playground import Playground
from app.ui import common
from ikcore.problem import Status

W, H = 960, 540
START = (0.6, 0.0, 1.0)
"""where the drag tests put the target first: in the 3D view between the panels."""
WINDOWS = ("Solver", "Model", "##status", "Analysis")


@pytest.fixture(scope="module")
def ctx() -> Iterator[moderngl.Context]:
    c = create_egl_context()
    yield c
    c.release()


@pytest.fixture(scope="module")
def host1(ctx: moderngl.Context) -> Iterator[HeadlessHost]:
    with HeadlessHost(W, H, ctx=ctx) as h:
        yield h


@pytest.fixture(scope="module")
def host2(ctx: moderngl.Context) -> Iterator[HeadlessHost]:
    with HeadlessHost(2 * W, 2 * H, ctx=ctx, ui_scale=2.0) as h:
        yield h


def _layout(host: HeadlessHost) -> tuple[Playground, dict[str, tuple[float, ...]], float]:
    """Render the 2-link preset with the analysis window open; return the app, the rectangles
    (x0, y0, x1, y1) of the docked windows and the solution rows, and the font size used."""
    app = Playground(load_preset("two_link"))
    app.state.ui.show_jacobian_panel = True
    app.cspace.select_tab = "Solutions"
    rects: dict[str, tuple[float, ...]] = {}
    font: list[float] = []

    def build(frame: FrameInput) -> FrameOutput:
        out = app.build(frame)
        for name in WINDOWS:
            win = imgui_internal.find_window_by_name(name)
            assert win is not None, f"no ImGui window {name!r}"
            rects[name] = (win.pos.x, win.pos.y, win.pos.x + win.size.x, win.pos.y + win.size.y)
        font[:] = [imgui.get_font_size()]
        return out

    host.run(build, frames=3)
    rects.update({k: v for k, v in app.cspace.hit_boxes.items() if k.startswith("solution ")})
    return app, rects, font[0]


def test_ui_scale_2_into_a_2x_framebuffer_lays_out_the_1x_ui_doubled(
    host1: HeadlessHost, host2: HeadlessHost
) -> None:
    _, one, font1 = _layout(host1)
    _, two, font2 = _layout(host2)
    assert (font1, font2) == (16.0, 32.0)  # glyphs baked at the drawn size: crisp, not magnified
    assert set(one) == set(two) and {"solution 1", "solution 2"} <= set(one)
    for name in WINDOWS:  # docked windows: placed by the layout, exactly doubled
        np.testing.assert_allclose(two[name], 2 * np.array(one[name]), atol=1.0, err_msg=name)
    for name in ("solution 1", "solution 2"):  # table rows: font metrics and paddings, +-2 px
        np.testing.assert_allclose(two[name], 2 * np.array(one[name]), atol=2.0, err_msg=name)
    rect1 = Playground(load_preset("two_link")).view_rect(W, H, 1.0)
    rect2 = Playground(load_preset("two_link")).view_rect(2 * W, 2 * H, 2.0)
    assert rect2 == tuple(2 * v for v in rect1)


def test_the_1x_layout_at_scale_2_would_not_match(host1: HeadlessHost, host2: HeadlessHost) -> None:
    """The check above can fail: drawn at scale 1 into the 2x framebuffer, the panels keep their
    1x size (a tiny UI on a HiDPI screen) — what the scale fixes."""
    _, one, _ = _layout(host1)
    host2.runner.set_ui_scale(1.0)
    try:
        _, tiny, font = _layout(host2)
    finally:
        host2.runner.set_ui_scale(2.0)
    assert font == 16.0
    # the panel keeps its 1x width (PANEL_W), not twice the 1x layout's
    assert tiny["Solver"][2] - tiny["Solver"][0] == pytest.approx(common.PANEL_W)
    assert tiny["Solver"][2] - tiny["Solver"][0] < 2 * (one["Solver"][2] - one["Solver"][0])


def _screen(app: Playground, p: np.ndarray, w: int, h: int) -> tuple[float, float]:
    px, _ = app.state.camera.project(p, w, h)
    return float(px[0, 0]), float(px[0, 1])


def _app_with_target_in_view(host: HeadlessHost) -> Playground:
    app = Playground(load_preset("two_link"))
    app.dispatch(A.SetTarget(0, START))
    host.frame([], 1 / 60, app.build)
    x, _ = _screen(app, app.state.target_position(0), *host.size)
    rect = app.view_rect(*host.size, host.runner.ui_scale)
    assert rect is not None and rect[0] + 20 * host.runner.ui_scale < x < rect[0] + rect[2]
    return app


def test_a_drag_at_ui_scale_2_moves_the_end_effector_onto_the_target(host2: HeadlessHost) -> None:
    w, h = host2.size
    app = _app_with_target_in_view(host2)
    end = np.array([0.2, 0.0, 1.3])  # reachable: |p| = 1.32 < l1 + l2 = 2
    (x0, y0), (x1, y1) = _screen(app, app.state.target_position(0), w, h), _screen(app, end, w, h)
    host2.frame([MouseMove(x0, y0)], 1 / 60, app.build)
    host2.frame([MouseButton(0, True)], 1 / 60, app.build)
    assert app.state.drag is not None, "the press on the target did not grab it"
    for t in np.linspace(0, 1, 12)[1:]:
        host2.frame([MouseMove(x0 + t * (x1 - x0), y0 + t * (y1 - y0))], 1 / 60, app.build)
    host2.frame([MouseButton(0, False)], 1 / 60, app.build)
    host2.frame([], 1 / 60, app.build)
    np.testing.assert_allclose(app.state.target_position(0), end, atol=1e-2)
    assert app.state.result is not None and app.state.result.status is Status.CONVERGED
    np.testing.assert_allclose(app.end_effector(), end, atol=1e-2)


@pytest.mark.parametrize("scale", [1.0, 2.0])
def test_the_pick_radius_grows_with_the_ui_scale(
    host1: HeadlessHost, host2: HeadlessHost, scale: float
) -> None:
    host = host2 if scale == 2.0 else host1
    w, h = host.size
    app = _app_with_target_in_view(host)
    x, y = _screen(app, app.state.target_position(0), w, h)
    off = 1.5 * PICK_RADIUS_PX  # outside the 1x radius, inside the 2x one
    host.frame([MouseMove(x - off, y)], 1 / 60, app.build)
    host.frame([MouseButton(0, True)], 1 / 60, app.build)
    grabbed = app.state.drag is not None
    host.frame([MouseButton(0, False)], 1 / 60, app.build)
    assert grabbed is (scale == 2.0)


def test_changing_the_scale_back_restores_the_1x_style_exactly(ctx: moderngl.Context) -> None:
    def sizes(host: HeadlessHost) -> dict[str, object]:
        with host.runner.current():
            s = imgui.get_style()
            return {
                a: (getattr(s, a).x, getattr(s, a).y)
                if isinstance(getattr(s, a), imgui.ImVec2)
                else getattr(s, a)
                for a in (
                    "window_padding",
                    "frame_padding",
                    "item_spacing",
                    "scrollbar_size",
                    "font_scale_dpi",
                )
            }

    with HeadlessHost(64, 64, ctx=ctx) as host:
        fresh = sizes(host)
        for s in (1.5, 2.0, 1.25, 3.0, 1.0):
            host.runner.set_ui_scale(s)
        assert sizes(host) == fresh
        host.runner.set_ui_scale(2.0)
        doubled = sizes(host)
        assert doubled["frame_padding"] == (2 * fresh["frame_padding"][0], 2 * fresh["frame_padding"][1])  # type: ignore[index]
        assert doubled["font_scale_dpi"] == 2.0
        with pytest.raises(ValueError, match="UI scale"):
            host.runner.set_ui_scale(0.0)


# ------------------------------------------------------------------ window host (no display)
@pytest.mark.parametrize(
    ("pos", "window", "fb", "expected"),
    [
        ((100.0, 50.0), (640, 400), (1280, 800), (200.0, 100.0)),  # Retina / scaled Wayland
        ((100.0, 50.0), (640, 400), (640, 400), (100.0, 50.0)),  # X11, Windows: pixels
        ((639.5, 399.5), (640, 400), (1280, 800), (1279.0, 799.0)),  # bottom-right corner
        ((10.0, 10.0), (400, 300), (600, 600), (15.0, 20.0)),  # per axis
        ((3.0, 4.0), (0, 0), (0, 0), (3.0, 4.0)),  # minimised: left as is
    ],
)
def test_window_coordinates_map_to_framebuffer_pixels(
    pos: tuple[float, float], window: tuple[int, int], fb: tuple[int, int], expected: tuple[float, float]
) -> None:
    assert window_to_framebuffer(*pos, window, fb) == pytest.approx(expected)


class _FakeGlfw:
    def __init__(self, window: tuple[int, int], fb: tuple[int, int], content: tuple[float, float]) -> None:
        self.window, self.fb, self.content = window, fb, content

    def get_window_size(self, _w: object) -> tuple[int, int]:
        return self.window

    def get_framebuffer_size(self, _w: object) -> tuple[int, int]:
        return self.fb

    def get_window_content_scale(self, _w: object) -> tuple[float, float]:
        return self.content


class _FakeRunner:
    def __init__(self) -> None:
        self.scales: list[float] = []

    def set_ui_scale(self, s: float) -> None:
        self.scales.append(s)


def _window_host(glfw: _FakeGlfw, auto: bool) -> WindowHost:
    host = object.__new__(WindowHost)  # the callbacks only, without a display
    host._glfw = glfw
    host.window = object()
    host._events = []
    host.runner = _FakeRunner()  # type: ignore[assignment]
    host.auto_ui_scale = auto
    return host


def test_the_window_host_emits_cursor_events_in_framebuffer_pixels() -> None:
    host = _window_host(_FakeGlfw((640, 400), (1280, 800), (2.0, 2.0)), auto=True)
    host._on_cursor(None, 320.0, 100.5)
    assert host._events == [MouseMove(640.0, 201.0)]
    assert host.content_scale() == 2.0


def test_the_window_host_follows_the_content_scale_unless_it_is_fixed() -> None:
    host = _window_host(_FakeGlfw((640, 400), (1280, 800), (2.0, 2.0)), auto=True)
    host._on_content_scale(None, 1.5, 1.5)  # moved to a 150 % monitor
    host._on_content_scale(None, 0.0, 0.0)  # nonsense is ignored
    assert host.runner.scales == [1.5]  # type: ignore[attr-defined]
    fixed = _window_host(_FakeGlfw((640, 400), (640, 400), (1.0, 1.0)), auto=False)
    fixed._on_content_scale(None, 2.0, 2.0)
    assert fixed.runner.scales == []  # type: ignore[attr-defined]
    assert _window_host(_FakeGlfw((1, 1), (1, 1), (float("nan"), 0.0)), auto=True).content_scale() == 1.0


def test_scene_line_widths_grow_with_the_ui_scale(host1: HeadlessHost, host2: HeadlessHost) -> None:
    """A 3-pixel line at 1x is 6 pixels wide at 2x (the 3D view's lines are written at 1x)."""
    from app.base.camera import OrbitCamera
    from app.render.draw_list import SceneBuilder

    scene = (
        SceneBuilder()
        .line((-0.5, 0.0, 0.0), (0.5, 0.0, 0.0), (1.0, 0.0, 0.0), width=3.0)
        .build(show_grid=False, show_axes=False, background=(0.0, 0.0, 0.0))
    )
    cam = OrbitCamera.planar_xz(half_height=1.0)

    def thickness(host: HeadlessHost) -> float:
        host.frame([], 1 / 60, lambda _f: FrameOutput(scene, cam))
        col = host.read_pixels().astype(float)[:, host.size[0] // 2]
        assert col[:, 1:].max() == 0  # only the red line in that column
        return float(col[:, 0].sum() / 255)  # its coverage: the line's width in pixels

    assert thickness(host1) == pytest.approx(3.0, abs=0.3)
    assert thickness(host2) == pytest.approx(6.0, abs=0.3)


# ------------------------------------------------------------------ command line
def test_parse_ui_scale() -> None:
    assert parse_ui_scale("auto") is None
    assert parse_ui_scale("AUTO") is None
    assert parse_ui_scale("1.5") == 1.5
    for bad in ("0", "-1", "nan", "9", "big"):
        with pytest.raises(ValueError, match="UI scale"):
            parse_ui_scale(bad)


def test_render_ui_scale_option(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """(Last in this file: ``ikplay render`` makes and releases its own EGL context, which leaves
    no context current for the module's hosts.)"""
    from PIL import Image

    from app.cli.render import main

    paths = {}
    for s in ("1", "2"):
        paths[s] = tmp_path / f"s{s}.png"
        assert main(["two_link", "-o", str(paths[s]), "--size", "320x200", "--ui-scale", s]) == 0
    a, b = (np.asarray(Image.open(paths[s])) for s in ("1", "2"))
    assert a.shape == b.shape == (200, 320, 3)
    assert (np.abs(a.astype(int) - b).max(axis=2) > 8).mean() > 0.05  # the panels are bigger
    assert main(["two_link", "-o", str(tmp_path / "x.png"), "--ui-scale", "zero"]) == 1
    assert "UI scale" in capsys.readouterr().err
