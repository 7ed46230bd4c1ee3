"""Whole-frame tests on EGL: demo scene + ImGui, input routing, determinism, lean frames."""

import dataclasses

import moderngl
import numpy as np
import pytest

from app.base.camera import OrbitCamera
from app.base.events import Key, MouseButton, MouseMove, MouseWheel
from app.cli.demo import LINK_RGB, DemoApp
from app.hosts.headless import HeadlessHost
from app.loop.frame_runner import FrameInput, FrameOutput
from app.render.draw_list import DEFAULT_BACKGROUND, SceneDrawList

from .conftest import H, W

BG = np.round(np.asarray(DEFAULT_BACKGROUND) * 255).astype(int)


def _px(img: np.ndarray, xy: np.ndarray) -> np.ndarray:
    x, y = (int(v) for v in np.floor(xy))
    return img[y, x].astype(int)


def _is_link_colour(rgb: np.ndarray) -> bool:
    r, g, b = (int(c) for c in rgb)
    return r > 150 and r > g + 30 and g > b + 30


def _scene_only(demo: DemoApp):
    """A build callback drawing the demo scene without any UI."""

    def build(fi: FrameInput) -> FrameOutput:
        return FrameOutput(demo.scene(), demo.camera)

    return build


def test_demo_draws_the_arm_in_link_colour_over_background(host: HeadlessHost, demo: DemoApp) -> None:
    host.run(demo.build, 3)
    img = host.read_pixels()
    assert img.shape == (H, W, 3) and img.dtype == np.uint8
    px, depth = demo.camera.project(demo.link_midpoints(), W, H)
    assert np.all(depth > 0)
    for p in px:
        assert _is_link_colour(_px(img, p)), f"pixel {p} is {_px(img, p)}, expected ~{LINK_RGB}"
    # top-right corner (sky above the horizon) is plain background
    corner = img[:20, -40:].reshape(-1, 3).astype(int)
    assert np.abs(corner - BG).max() <= 1


def test_planar_orthographic_view(gl_ctx: moderngl.Context) -> None:
    demo = DemoApp(planar=True)
    assert demo.camera.orthographic
    with HeadlessHost(W, H, ctx=gl_ctx) as host:
        host.run(demo.build, 3)
        img = host.read_pixels()
        assert host.last_output is not None and host.last_output.scene.grid_plane == "xz"
    px, _ = demo.camera.project(demo.link_midpoints(), W, H)
    for p in px:
        assert _is_link_colour(_px(img, p))
    # x to the right, z up: the elbow is right of and above the base
    j, _ = demo.camera.project(demo.joints(), W, H)
    assert j[1, 0] > j[0, 0] and j[1, 1] < j[0, 1]


def test_imgui_window_covers_its_rect_only(
    host: HeadlessHost, gl_ctx: moderngl.Context, demo: DemoApp
) -> None:
    host.run(demo.build, 3)
    with_ui = host.read_pixels().astype(int)
    with HeadlessHost(W, H, ctx=gl_ctx) as bare:
        bare.run(_scene_only(demo), 3)
        no_ui = bare.read_pixels().astype(int)
    assert demo.window_rect is not None
    x, y, w, h = (int(v) for v in demo.window_rect)
    assert w > 100 and h > 100
    diff = np.abs(with_ui - no_ui).max(axis=2) > 0
    inside = diff[y + 2 : y + h - 2, x + 2 : x + w - 2]
    assert inside.mean() > 0.9, "the ImGui window should change (almost) every pixel it covers"
    outside = diff.copy()
    outside[max(y - 2, 0) : y + h + 2, max(x - 2, 0) : x + w + 2] = False
    assert outside.mean() == 0.0, "nothing outside the ImGui window may change"


def test_click_on_button_registers_and_is_not_forwarded(host: HeadlessHost, demo: DemoApp) -> None:
    host.run(demo.build, 2)  # warm-up: the window exists and has a layout
    assert demo.button_rect is not None
    bx, by, bw, bh = demo.button_rect
    cx, cy = bx + bw / 2, by + bh / 2
    # one call queues move + press + release; the runner spreads them over frames (no lost click)
    host.frame([MouseMove(cx, cy), MouseButton(0, True), MouseButton(0, False)], 1 / 60, demo.build)
    assert host.runner.pending_events == 1
    host.run(demo.build, 2)
    assert host.runner.pending_events == 0
    assert demo.clicks == 1
    assert not any(isinstance(e, (MouseButton, MouseMove)) for e in demo.view_events)

    # a click in the 3D view is forwarded, and does not press the button
    demo.view_events.clear()
    host.run(demo.build, [[MouseMove(W * 0.8, H * 0.8)], [MouseButton(0, True)], [MouseButton(0, False)], []])
    kinds = [(type(e).__name__, getattr(e, "pressed", None)) for e in demo.view_events]
    assert ("MouseButton", True) in kinds and ("MouseButton", False) in kinds
    assert ("MouseMove", None) in kinds
    assert demo.clicks == 1


def test_view_events_drive_the_camera_but_ui_wheel_does_not(host: HeadlessHost, demo: DemoApp) -> None:
    host.run(demo.build, 2)
    d0 = demo.camera.distance
    host.run(demo.build, [[MouseMove(W * 0.7, H * 0.6)], [MouseWheel(0, 2)], []])
    d1 = demo.camera.distance
    assert d1 < d0
    x, y, w, h = demo.window_rect  # type: ignore[misc]
    host.run(demo.build, [[MouseMove(x + w / 2, y + h / 2)], [MouseWheel(0, 2)], []])
    assert demo.camera.distance == pytest.approx(d1)
    az0 = demo.camera.azimuth
    host.run(
        demo.build,
        [
            [MouseMove(W * 0.7, H * 0.6)],
            [MouseButton(0, True)],
            [MouseMove(W * 0.7 + 40, H * 0.6)],
            [MouseButton(0, False)],
        ],
    )
    assert demo.camera.azimuth != az0
    assert demo.camera.distance == pytest.approx(d1)


def test_keys_are_forwarded_unless_imgui_wants_the_keyboard(host: HeadlessHost, demo: DemoApp) -> None:
    host.run(demo.build, 2)
    host.run(
        demo.build, [[Key("left_ctrl", True)], [Key("z", True)], [Key("z", False)], [Key("left_ctrl", False)]]
    )
    keys = [(e.key, e.pressed) for e in demo.view_events if isinstance(e, Key)]
    assert keys == [("left_ctrl", True), ("z", True), ("z", False), ("left_ctrl", False)]


def test_rendering_is_deterministic(gl_ctx: moderngl.Context) -> None:
    script = [
        [],
        [MouseMove(500, 300)],
        [MouseButton(0, True)],
        [MouseMove(540, 320)],
        [MouseButton(0, False)],
        [],
    ]
    imgs = []
    for _ in range(2):
        demo = DemoApp()
        with HeadlessHost(W, H, ctx=gl_ctx) as host:
            host.run(demo.build, script)
            imgs.append(host.read_pixels().tobytes())
    assert imgs[0] == imgs[1]


def test_implot_and_imguizmo_draw(host: HeadlessHost, gl_ctx: moderngl.Context) -> None:
    demo = DemoApp(show_gizmo=True)
    host.run(demo.build, 3)
    assert demo.gizmo_drawn
    img = host.read_pixels().astype(int)
    plain = DemoApp()
    with HeadlessHost(W, H, ctx=gl_ctx) as h2:
        h2.run(plain.build, 3)
        ref = h2.read_pixels().astype(int)
    tx, ty = demo.camera.project(np.asarray(demo.target), W, H)[0][0]
    x0, y0 = int(tx), int(ty)
    region = np.abs(img - ref)[max(y0 - 80, 0) : y0 + 80, max(x0 - 80, 0) : x0 + 80].max(axis=2)
    assert (region > 30).sum() > 200, "the translate gizmo should draw around the target"
    # the log-scale implot plot draws inside the window: its lines are not the window colour
    x, y, w, h = (int(v) for v in demo.window_rect)  # type: ignore[misc]
    panel = img[y + 110 : y + h - 10, x + 10 : x + w - 10].reshape(-1, 3)
    assert len(np.unique(panel, axis=0)) > 50


def test_gizmo_drag_moves_the_target(host: HeadlessHost) -> None:
    demo = DemoApp(show_gizmo=True)
    host.run(demo.build, 2)
    # ImGuizmo's translate arrows start at the target and point along the axes; the world-x
    # arrow shaft a few pixels along +x on screen
    (p0, p1), _ = demo.camera.project(np.array([demo.target, np.add(demo.target, [0.05, 0, 0])]), W, H)
    d = (p1 - p0) / np.linalg.norm(p1 - p0)
    grab = p0 + d * 40
    before = demo.target
    host.run(
        demo.build,
        [
            [MouseMove(*grab)],
            [],
            [MouseButton(0, True)],
            [MouseMove(*(grab + d * 30))],
            [MouseMove(*(grab + d * 60))],
            [MouseButton(0, False)],
            [],
        ],
    )
    assert demo.target[0] > before[0] + 0.01, (before, demo.target)


def test_no_gl_objects_are_created_per_frame(
    gl_ctx: moderngl.Context, monkeypatch: pytest.MonkeyPatch
) -> None:
    demo = DemoApp()
    with HeadlessHost(W, H, ctx=gl_ctx) as host:
        host.run(demo.build, 4)  # warm-up: font atlas, targets, grid geometry
        calls: list[str] = []
        for name in (
            "buffer",
            "texture",
            "program",
            "vertex_array",
            "simple_vertex_array",
            "framebuffer",
            "renderbuffer",
            "depth_renderbuffer",
            "depth_texture",
            "simple_framebuffer",
            "sampler",
        ):
            orig = getattr(gl_ctx, name)

            def counted(*a, _orig=orig, _name=name, **k):
                calls.append(_name)
                return _orig(*a, **k)

            monkeypatch.setattr(gl_ctx, name, counted)
        script = [
            [MouseMove(600, 300)],
            [MouseButton(0, True)],
            [MouseMove(640, 310)],
            [MouseButton(0, False)],
            [MouseWheel(0, 1)],
            [],
        ]
        host.run(demo.build, script)
        # bigger scenes grow the persistent buffers in place (orphan) instead of creating new ones
        big = demo.scene()

        def build_big(fi: FrameInput) -> FrameOutput:
            n = 200
            return FrameOutput(
                dataclasses.replace(
                    big,
                    sphere_centre=np.random.default_rng(0).uniform(-0.5, 0.5, (n, 3)).astype(np.float32),
                    sphere_radius=np.full(n, 0.01, np.float32),
                    sphere_rgba=np.tile(np.float32([0.2, 0.8, 0.6, 1.0]), (n, 1)),
                ),
                demo.camera,
            )

        host.run(build_big, 2)
        assert calls == [], f"GL objects created during frames: {calls}"


@pytest.mark.parametrize(("msaa", "fxaa"), [(0, False), (2, False), (4, False), (0, True), (2, True)])
def test_antialiasing_settings(gl_ctx: moderngl.Context, msaa: int, fxaa: bool) -> None:
    demo = DemoApp()
    with HeadlessHost(W, H, ctx=gl_ctx, msaa=msaa, fxaa=fxaa) as host:
        host.run(_scene_only(demo), 2)
        img = host.read_pixels()
    px, _ = demo.camera.project(demo.link_midpoints(), W, H)
    for p in px:
        assert _is_link_colour(_px(img, p))
    if msaa:  # edge pixels get intermediate values
        assert len(np.unique(img.reshape(-1, 3), axis=0)) > 500


def test_bad_msaa_is_a_clear_error(gl_ctx: moderngl.Context) -> None:
    with pytest.raises(ValueError, match="msaa must be one of"):
        HeadlessHost(64, 64, ctx=gl_ctx, msaa=3)


def test_build_must_return_frame_output_and_errors_do_not_break_the_runner(
    host: HeadlessHost, demo: DemoApp
) -> None:
    with pytest.raises(TypeError, match="FrameOutput"):
        host.frame([], 1 / 60, lambda fi: SceneDrawList())  # type: ignore[arg-type, return-value]

    def boom(fi: FrameInput) -> FrameOutput:
        raise RuntimeError("app bug")

    with pytest.raises(RuntimeError, match="app bug"):
        host.frame([], 1 / 60, boom)
    host.run(demo.build, 3)
    assert _is_link_colour(_px(host.read_pixels(), demo.camera.project(demo.link_midpoints(), W, H)[0][0]))


def test_frame_input_reports_size_and_capture_flags(host: HeadlessHost, demo: DemoApp) -> None:
    seen: list[FrameInput] = []

    def build(fi: FrameInput) -> FrameOutput:
        seen.append(fi)
        return demo.build(fi)

    host.run(build, 2)
    x, y, _w, h = demo.window_rect  # type: ignore[misc]
    host.run(build, [[MouseMove(x + 20, y + h / 2)], [MouseMove(W - 50, H - 50)]])
    assert [f.frame_index for f in seen] == [0, 1, 2, 3]
    assert (seen[0].width, seen[0].height, seen[0].aspect) == (W, H, W / H)
    assert seen[2].ui_wants_mouse and seen[2].view_events == ()
    assert not seen[3].ui_wants_mouse and seen[3].view_events == (MouseMove(W - 50, H - 50),)
    assert seen[3].mouse_pos == (W - 50, H - 50)


def test_resizing_the_host(host: HeadlessHost, demo: DemoApp) -> None:
    host.run(demo.build, 2)
    host.resize(400, 300)
    host.run(demo.build, 2)
    img = host.read_pixels()
    assert img.shape == (300, 400, 3)
    assert isinstance(host.last_output, FrameOutput)
    assert isinstance(host.last_output.camera, OrbitCamera)


def test_save_png(host: HeadlessHost, demo: DemoApp, tmp_path) -> None:
    from PIL import Image

    host.run(demo.build, 2)
    p = host.save_png(tmp_path / "f.png")
    assert np.array_equal(np.asarray(Image.open(p)), host.read_pixels())


def test_without_msaa_the_scene_is_drawn_straight_into_the_frame_and_looks_the_same(
    gl_ctx: moderngl.Context,
) -> None:
    # issue 18: no MSAA and no FXAA means nothing to resolve, so the scene goes into the
    # destination itself (its depth buffer) instead of an offscreen texture copied across; the
    # pixels are those of the offscreen path (forced here by an FBO without depth)
    from app.features.scenes import load_preset
    from app.playground import Playground

    with HeadlessHost(W, H, ctx=gl_ctx, msaa=0) as host:
        app = Playground(load_preset("panda"))
        host.run(app.build, 3)
        assert host.runner.target.fbo is host.fbo, "drawn into the host's framebuffer"
        direct = host.read_pixels()
        color = gl_ctx.renderbuffer((W, H), 4)
        plain = gl_ctx.framebuffer(color_attachments=[color])  # no depth: the offscreen path
        host.runner.frame([], 1 / 60, plain, app.build)
        assert host.runner.target.fbo is not plain
        gl_ctx.finish()
        data = plain.read(components=3, alignment=1)
        offscreen = np.frombuffer(data, dtype=np.uint8).reshape(H, W, 3)[::-1]
        host.frame([], 1 / 60, app.build)  # back to direct (the offscreen buffers are freed)
        assert host.runner.target.fbo is host.fbo
        again = host.read_pixels()
        release = [plain, color]
        from app.render.gpu import release_framebuffers

        release_framebuffers(gl_ctx, release)
    assert np.array_equal(direct, offscreen)
    assert np.array_equal(direct, again)
