"""The host-agnostic frame: input events -> ImGui + app ``build`` callback -> pixels.

:class:`FrameRunner` draws one whole frame (3D scene + ImGui panels) into any moderngl
framebuffer from explicit inputs: the events of this frame, ``dt`` and the app's ``build``
callback. It never reads a clock or a window, so the glfw window host, the headless EGL host and
tests all call the same code and a scripted session replays to the same pixels.

Build-callback protocol
-----------------------
``build(frame: FrameInput) -> FrameOutput`` is called once per frame between
``imgui.new_frame()`` (plus ``ImGuizmo.begin_frame()``) and ``imgui.render()``, with this
runner's ImGui / ImPlot / ImGuizmo contexts current, so it may call any ``imgui``, ``implot``
or ``im_guizmo`` function to build panels. It returns the scene draw list and the camera to
draw it with. ``frame.view_events`` holds the events ImGui did not capture (mouse events when
``io.want_capture_mouse`` is false, keyboard events when ``io.want_capture_keyboard`` is false;
key *releases* are always forwarded so the 3D view never sees a key stuck down): turn those into
3D-view actions (orbit, pan, zoom, pick). Note that ImGuizmo does not set
``want_capture_mouse``; check ``im_guizmo.is_over()`` / ``is_using()`` in the callback.

Input pacing
------------
ImGui collapses several changes of the same input within one frame (a press and a release of a
button in one frame would be a lost click), so by default the runner *trickles* events itself:
each frame takes queued events up to the first one that would conflict (the same rules as
ImGui's ``io.config_input_trickle_event_queue``) and leaves the rest queued for the following
frames; ImGui's own trickling is turned off, so every event a frame reports in
``FrameInput.events`` was applied to ImGui in that frame. ``trickle=False`` applies all events
of a call at once. :attr:`FrameRunner.pending_events` tells how many are still queued.

Units and HiDPI
---------------
One unit everywhere: **framebuffer pixels**. Input events (see :mod:`app.base.events`), ImGui's
display size (= the framebuffer size; ``display_framebuffer_scale`` stays 1), every ImGui
coordinate (window rectangles, item rectangles, hit boxes), :class:`FrameInput` and the scene's
``view_rect`` are in framebuffer pixels, top-left origin. A host on a screen whose window
coordinates are not pixels (macOS Retina, Wayland with scaling: framebuffer 2x the window) converts
its cursor positions before making events (:func:`app.hosts.window.window_to_framebuffer`).

How big the UI is drawn is a separate knob, the **UI scale** (``ui_scale``, 1 = the sizes the UI
is written in; the window host uses the monitor's content scale). :meth:`FrameRunner.set_ui_scale`
rebuilds the style from scratch at that scale: ``style.scale_all_sizes(scale)`` (paddings,
spacings, roundings, scrollbar and grab sizes), ``style.font_scale_dpi = scale`` (ImGui 1.92 bakes
glyphs at the final pixel size, so text at 2x is rasterised at 32 px, not magnified), the ImPlot
paddings and default sizes and the ImGuizmo handle sizes; the scene's line widths
(:attr:`~app.render.draw_list.SceneDrawList.line_width`, written at 1x) are multiplied by it when the
frame is drawn. App code that lays out panels in pixels multiplies its own constants by
:attr:`FrameInput.ui_scale` (or :func:`app.ui.scale.ui_scale` inside a panel). So a frame at UI
scale 2 into a 2x framebuffer lays out the same UI as scale 1 at 1x, every rectangle doubled.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import imgui_bundle
import moderngl
import numpy as np
from imgui_bundle import imgui, implot
from imgui_bundle.imguizmo import im_guizmo

from app.base.camera import OrbitCamera
from app.base.events import MODIFIER_KEYS, Char, Event, Key, MouseButton, MouseMove, MouseWheel, imgui_key
from app.render.draw_list import SceneDrawList
from app.render.imgui_renderer import ImGuiRenderer
from app.render.scene import SceneRenderer
from app.render.target import SceneTarget

FRAME_ROUNDING = 0.0
"""corner radius (px at UI scale 1) of the panels' frames (fields, sliders, buttons) and slider
grabs: square, as ImGui draws them by default (see :meth:`FrameRunner._apply_scale`)."""
DEFAULT_FONT = (
    Path(imgui_bundle.__file__).resolve().parent / "assets" / "fonts" / "Roboto" / "Roboto-Regular.ttf"
)
"""Roboto Regular shipped with imgui-bundle (falls back to ImGui's built-in font if missing)."""
MATH_FONT = DEFAULT_FONT.parents[1] / "latex" / "latinmodern-math.otf"
"""Latin Modern Math (shipped with imgui-bundle), merged in for Greek letters and maths symbols."""


def maths_font() -> Path:
    """The DejaVu Sans subset shipped in ``assets/fonts`` (sub- and superscripts θ₁, Jᵀ, J⁺, ⁻¹,
    which neither Roboto nor Latin Modern Math has), merged in after :data:`MATH_FONT`."""
    from ikcore.resources import shipped_dir

    return shipped_dir("assets") / "fonts" / "DejaVuSans-maths.ttf"


@dataclass(frozen=True)
class FrameInput:
    """What the app's ``build`` callback gets each frame.

    Attributes:
        width, height: framebuffer size in pixels (the 3D view covers all of it).
        dt: seconds since the previous frame, as given by the host.
        frame_index: 0 for the first frame of this runner.
        events: every event applied to ImGui this frame, in order.
        view_events: the subset ImGui did not capture; feed these to the 3D view.
        mouse_pos: last known cursor position (x, y) in framebuffer pixels (top-left origin),
            ``None`` before the first :class:`~app.base.events.MouseMove`.
        ui_wants_mouse: ``io.want_capture_mouse`` for this frame.
        ui_wants_keyboard: ``io.want_capture_keyboard`` for this frame.
        ui_scale: the UI scale of this frame (see "Units and HiDPI" in the module docstring):
            multiply pixel sizes written at 1x (panel widths, pick radii) by it.
    """

    width: int
    height: int
    dt: float
    frame_index: int
    events: tuple[Event, ...]
    view_events: tuple[Event, ...]
    mouse_pos: tuple[float, float] | None
    ui_wants_mouse: bool
    ui_wants_keyboard: bool
    ui_scale: float = 1.0

    @property
    def aspect(self) -> float:
        """width / height."""
        return self.width / max(self.height, 1)


@dataclass
class FrameOutput:
    """What the ``build`` callback returns: the 3D scene and the camera to draw it with, and
    the UI theme and zoom the app wants (applied from the next frame on: ImGui's style cannot
    change inside a frame)."""

    scene: SceneDrawList
    camera: OrbitCamera
    theme: str = "dark"
    """``"dark"`` or ``"projector"`` (light, high contrast; see :data:`THEMES`)."""
    min_ui_scale: float = 0.0
    """draw the UI at least this big (presentation mode's large text; 0 = the host's UI scale)."""


THEMES = ("dark", "projector")
"""UI themes: the desk's dark one, and the projector's light high-contrast one (presentation mode)."""

_DARK_COLOURS = (
    (imgui.Col_.window_bg, (0.13, 0.135, 0.15, 0.94)),
    (imgui.Col_.frame_bg, (0.21, 0.22, 0.25, 1.0)),
    (imgui.Col_.frame_bg_hovered, (0.27, 0.29, 0.33, 1.0)),
    (imgui.Col_.frame_bg_active, (0.31, 0.34, 0.39, 1.0)),
)
_PROJECTOR_COLOURS = (  # black text on near-white: 19:1; disabled text still 7:1
    (imgui.Col_.text, (0.0, 0.0, 0.0, 1.0)),
    (imgui.Col_.text_disabled, (0.25, 0.25, 0.27, 1.0)),
    (imgui.Col_.window_bg, (0.97, 0.97, 0.96, 1.0)),
    (imgui.Col_.menu_bar_bg, (0.90, 0.90, 0.89, 1.0)),
    (imgui.Col_.popup_bg, (1.0, 1.0, 1.0, 1.0)),
    (imgui.Col_.border, (0.35, 0.35, 0.38, 1.0)),
    (imgui.Col_.frame_bg, (0.86, 0.87, 0.89, 1.0)),
    (imgui.Col_.button, (0.80, 0.85, 0.95, 1.0)),
    (imgui.Col_.header, (0.78, 0.84, 0.95, 1.0)),
    (imgui.Col_.check_mark, (0.0, 0.25, 0.70, 1.0)),
    (imgui.Col_.slider_grab, (0.10, 0.35, 0.80, 1.0)),
)

BuildFn = Callable[[FrameInput], FrameOutput]
"""The app's per-frame callback (see the module docstring)."""


def _split_batch(events: deque[Event]) -> list[Event]:
    """Pop the longest prefix of ``events`` that ImGui can apply in one frame without losing
    an input change (rules mirror ImGui's trickle queue)."""
    batch: list[Event] = []
    buttons: set[int] = set()
    keys: set[str] = set()
    moved = wheeled = texted = False
    while events:
        e = events[0]
        if isinstance(e, MouseMove):
            if buttons:
                break
            moved = True
        elif isinstance(e, MouseButton):
            if e.button in buttons or wheeled:
                break
            buttons.add(e.button)
        elif isinstance(e, MouseWheel):
            if moved or buttons:
                break
            wheeled = True
        elif isinstance(e, Key):
            if e.key in keys or texted or buttons:
                break
            keys.add(e.key)
        elif isinstance(e, Char):
            if keys or buttons or moved or wheeled:
                break
            texted = True
        batch.append(events.popleft())
    return batch


IMPLOT_SIZES = (
    "annotation_padding",
    "digital_padding",
    "digital_spacing",
    "label_padding",
    "legend_inner_padding",
    "legend_padding",
    "legend_spacing",
    "major_tick_len",
    "minor_tick_len",
    "mouse_pos_padding",
    "plot_default_size",
    "plot_min_size",
    "plot_padding",
)
"""ImPlot style sizes scaled with the UI (line thicknesses stay 1 px, like ImGui's borders)."""
_GIZMO_1X = {
    a: float(getattr(im_guizmo.get_style(), a))
    for a in (
        "center_circle_size",
        "hatched_axis_line_thickness",
        "rotation_line_thickness",
        "rotation_outer_line_thickness",
        "scale_line_circle_size",
        "scale_line_thickness",
        "translation_line_arrow_size",
        "translation_line_thickness",
    )
}
"""ImGuizmo's (process-global) handle sizes at 1x; each frame sets them for its runner's scale."""


def _check_scale(scale: float) -> float:
    s = float(scale)
    if not (math.isfinite(s) and 0.25 <= s <= 8.0):
        raise ValueError(f"UI scale must be between 0.25 and 8, got {scale!r}")
    return s


def _copy_size(v: object) -> float | tuple[float, float]:
    return (float(v.x), float(v.y)) if isinstance(v, imgui.ImVec2) else float(v)  # type: ignore[arg-type]


def _scaled_size(v: float | tuple[float, float], scale: float) -> float | imgui.ImVec2:
    if scale == 1.0:
        return imgui.ImVec2(*v) if isinstance(v, tuple) else v
    if isinstance(v, tuple):
        return imgui.ImVec2(math.trunc(v[0] * scale), math.trunc(v[1] * scale))
    return math.trunc(v * scale)


class FrameRunner:
    """Owns the per-window rendering state and draws frames.

    Owns: an ImGui context and an ImPlot context (made current around each frame and restored
    afterwards), the ImGui renderer, the :class:`SceneRenderer` and the scene target
    (MSAA framebuffer, resized on demand). The moderngl context is borrowed.

    Args:
        ctx: moderngl context (headless EGL or a window's).
        msaa: scene MSAA samples, one of 0, 2, 4.
        fxaa: FXAA post pass on the scene (costly on llvmpipe; see ``app/cli/bench_render.py``).
        font_path: TTF for the UI; ``None`` = Roboto from imgui-bundle, ``""`` = ImGui default.
        font_size: UI font size in pixels at UI scale 1.
        trickle: pace conflicting input events over frames (see the module docstring).
        ini_path: where ImGui saves window layout; ``None`` disables ``imgui.ini``.
        ui_scale: how big the UI is drawn (see "Units and HiDPI"); :meth:`set_ui_scale`
            changes it later (e.g. the window moved to a monitor of another content scale).
    """

    def __init__(
        self,
        ctx: moderngl.Context,
        *,
        msaa: int = 2,
        fxaa: bool = False,
        font_path: str | Path | None = None,
        font_size: float = 16.0,
        trickle: bool = True,
        ini_path: str | Path | None = None,
        ui_scale: float = 1.0,
    ) -> None:
        self.ctx = ctx
        self.font_size = float(font_size)
        self._ui_scale = _check_scale(ui_scale)
        self._theme = "dark"
        self._min_scale = 0.0
        self._restyle = False
        self.trickle = trickle
        self._pending: deque[Event] = deque()
        self._held_keys: set[str] = set()
        self._mouse_pos: tuple[float, float] | None = None
        self.frame_index = 0
        self.target = SceneTarget(ctx, msaa=msaa, fxaa=fxaa)
        prev = imgui.get_current_context()
        self._imgui = imgui.create_context()
        try:
            imgui.set_current_context(self._imgui)
            self._implot = implot.create_context()
            implot.set_current_context(self._implot)
            io = imgui.get_io()
            io.set_ini_filename(str(ini_path) if ini_path is not None else None)
            io.config_input_trickle_event_queue = False
            io.display_size = imgui.ImVec2(1280, 720)
            self._load_fonts(font_path, font_size)
            self._plot_sizes_1x = {a: _copy_size(getattr(implot.get_style(), a)) for a in IMPLOT_SIZES}
            self._apply_scale()
            self.imgui_renderer = ImGuiRenderer(ctx)
            self.scene_renderer = SceneRenderer(ctx)
        finally:
            if prev is not None:
                imgui.set_current_context(prev)

    # ------------------------------------------------------------------------ setup
    @staticmethod
    def _load_fonts(font_path: str | Path | None, font_size: float) -> None:
        io = imgui.get_io()
        path = DEFAULT_FONT if font_path is None else Path(font_path) if font_path else None
        if path is None:
            return
        if not path.is_file():
            if font_path is not None:
                raise FileNotFoundError(f"UI font not found: {path}")
            return
        # ImGui 1.92 fonts are dynamic: glyphs are baked at the size they are drawn at
        # (font_size_base x font_scale_dpi), so one load serves every UI scale, crisp
        io.fonts.add_font_from_file_ttf(str(path), font_size)
        if MATH_FONT.is_file():
            # fallback glyphs for the maths in solver descriptions (λ, σ, ᵀ, ⁻¹, ≤, ...)
            cfg = imgui.ImFontConfig()
            cfg.merge_mode = True
            io.fonts.add_font_from_file_ttf(str(MATH_FONT), font_size, cfg)
        if maths_font().is_file():
            # the formula panel's sub- and superscripts (θ₁, ᵀ, ⁺, ⁻¹): ImGui 1.92 loads glyphs on
            # demand, so no glyph ranges are needed, only a font that has them
            cfg = imgui.ImFontConfig()
            cfg.merge_mode = True
            io.fonts.add_font_from_file_ttf(str(maths_font()), font_size, cfg)

    def _apply_scale(self) -> None:
        """Rebuild the ImGui style (and ImPlot sizes) at :attr:`effective_scale`, in the app's
        theme, from the 1x values, so changing the scale back and forth never
        accumulates rounding. Context must be current."""
        scale = self.effective_scale
        imgui.get_current_context().style = imgui.Style()  # ImGui's defaults (1x)
        style = imgui.get_style()
        style.font_size_base = self.font_size
        style.window_rounding = 6.0
        # square frames and grabs (ImGui's default): a rounded one is a convex polygon of ~28
        # points with an anti-aliased fringe, ~80 triangles instead of 2, and on llvmpipe every
        # triangle costs: rounding 4 drew 1,226 of the panels' 4,062 triangles in a Panda drag
        # frame (~1.4 ms of CPU a frame, paired A/B at load ~7)
        style.frame_rounding = FRAME_ROUNDING
        style.grab_rounding = FRAME_ROUNDING
        style.window_border_size = 0.0
        if self._theme == "projector":
            imgui.style_colors_light()
            implot.style_colors_light()
            style.window_border_size = 1.0
            colours = _PROJECTOR_COLOURS
        else:
            imgui.style_colors_dark()
            implot.style_colors_auto()  # ImPlot's default: follows the ImGui colours
            colours = _DARK_COLOURS
        for col, rgba in colours:
            style.set_color_(col, imgui.ImVec4(*rgba))
        if scale != 1.0:
            style.scale_all_sizes(scale)
        style.font_scale_dpi = scale
        plot_style = implot.get_style()
        for attr, v in self._plot_sizes_1x.items():
            setattr(plot_style, attr, _scaled_size(v, scale))

    @property
    def ui_scale(self) -> float:
        """The UI scale (see "Units and HiDPI" in the module docstring)."""
        return self._ui_scale

    @property
    def effective_scale(self) -> float:
        """What the UI is drawn at: the UI scale, or the app's :attr:`FrameOutput.min_ui_scale`
        when that is bigger."""
        return max(self._ui_scale, self._min_scale)

    def _follow_app(self, out: FrameOutput) -> None:
        """Take the theme and the least UI scale the app asked for; the style is rebuilt before
        the next frame."""
        theme = out.theme if out.theme in THEMES else "dark"
        least = min(max(float(out.min_ui_scale), 0.0), 8.0) if math.isfinite(out.min_ui_scale) else 0.0
        if (theme, least) != (self._theme, self._min_scale):
            self._theme, self._min_scale = theme, least
            self._restyle = True

    def set_ui_scale(self, scale: float) -> None:
        """Draw the UI at another scale from the next frame on (fonts, style, plot and gizmo
        sizes, scene line widths). Call between frames. ValueError unless 0.25 <= scale <= 8."""
        scale = _check_scale(scale)
        if scale == self._ui_scale:
            return
        self._ui_scale = scale
        with self.current():
            self._apply_scale()

    @contextlib.contextmanager
    def current(self) -> Iterator[None]:
        """Make this runner's ImGui / ImPlot / ImGuizmo contexts current (restored on exit)."""
        prev = imgui.get_current_context()
        prev_plot = implot.get_current_context()
        imgui.set_current_context(self._imgui)
        implot.set_imgui_context(self._imgui)
        implot.set_current_context(self._implot)
        im_guizmo.set_im_gui_context(self._imgui)
        try:
            yield
        finally:
            if prev is not None and prev is not self._imgui:
                imgui.set_current_context(prev)
                implot.set_imgui_context(prev)
                im_guizmo.set_im_gui_context(prev)
            if prev_plot is not None:
                implot.set_current_context(prev_plot)

    @property
    def pending_events(self) -> int:
        """Events queued for later frames (input pacing)."""
        return len(self._pending)

    # ------------------------------------------------------------------------ input
    def _apply(self, io: imgui.IO, e: Event) -> None:
        if isinstance(e, MouseMove):
            io.add_mouse_pos_event(float(e.x), float(e.y))
            self._mouse_pos = (float(e.x), float(e.y))
        elif isinstance(e, MouseButton):
            io.add_mouse_button_event(int(e.button), bool(e.pressed))
        elif isinstance(e, MouseWheel):
            io.add_mouse_wheel_event(float(e.dx), float(e.dy))
        elif isinstance(e, Key):
            io.add_key_event(imgui_key(e.key), bool(e.pressed))
            if e.pressed:
                self._held_keys.add(e.key)
            else:
                self._held_keys.discard(e.key)
            mod = MODIFIER_KEYS.get(e.key)
            if mod is not None:
                down = any(MODIFIER_KEYS.get(k) == mod for k in self._held_keys)
                io.add_key_event(getattr(imgui.Key, mod), down)
        elif isinstance(e, Char):
            io.add_input_characters_utf8(e.text)

    @staticmethod
    def _view_events(batch: Sequence[Event], want_mouse: bool, want_keyboard: bool) -> tuple[Event, ...]:
        out = []
        for e in batch:
            if isinstance(e, (MouseMove, MouseButton, MouseWheel)):
                if want_mouse:
                    continue
            elif isinstance(e, Key):
                if want_keyboard and e.pressed:
                    continue
            elif isinstance(e, Char):
                if want_keyboard:
                    continue
            out.append(e)
        return tuple(out)

    # ------------------------------------------------------------------------ frame
    def frame(
        self,
        events: Iterable[Event],
        dt: float,
        fb: moderngl.Framebuffer,
        build: BuildFn,
        *,
        fb_has_depth: bool | None = None,
    ) -> FrameOutput:
        """Draw one frame into ``fb`` and return what ``build`` returned.

        Args:
            events: input events since the previous frame (framebuffer pixels, top-left origin).
            dt: seconds since the previous frame (> 0; clamped to >= 1e-6).
            fb: destination framebuffer (window's default framebuffer or an FBO). Its size is
                the display size; it is fully overwritten.
            build: the app callback (see the module docstring).
            fb_has_depth: whether ``fb`` has a depth buffer the scene may use; ``None`` = it has
                a depth attachment (an FBO made with one). With depth and without MSAA / FXAA the
                scene is drawn straight into ``fb`` (:attr:`SceneTarget.direct`), else offscreen
                and copied.
        """
        self._pending.extend(events)
        if self.trickle:
            batch = _split_batch(self._pending)
        else:
            batch = list(self._pending)
            self._pending.clear()
        w, h = fb.size
        if w <= 0 or h <= 0:
            raise ValueError(f"framebuffer size must be positive, got {w}x{h} (skip frames while minimised)")
        with self.current():
            if self._restyle:
                self._restyle = False
                self._apply_scale()
            io = imgui.get_io()
            io.display_size = imgui.ImVec2(float(w), float(h))
            io.display_framebuffer_scale = imgui.ImVec2(1.0, 1.0)  # one unit: framebuffer pixels
            io.delta_time = max(float(dt), 1e-6)
            gizmo_style = im_guizmo.get_style()
            for attr, v in _GIZMO_1X.items():
                setattr(gizmo_style, attr, v * self.effective_scale)
            for e in batch:
                self._apply(io, e)
            imgui.new_frame()
            try:
                im_guizmo.begin_frame()
                want_m, want_k = bool(io.want_capture_mouse), bool(io.want_capture_keyboard)
                fi = FrameInput(
                    width=w,
                    height=h,
                    dt=float(dt),
                    frame_index=self.frame_index,
                    events=tuple(batch),
                    view_events=self._view_events(batch, want_m, want_k),
                    mouse_pos=self._mouse_pos,
                    ui_wants_mouse=want_m,
                    ui_wants_keyboard=want_k,
                    ui_scale=self.effective_scale,
                )
                out = build(fi)
                if not isinstance(out, FrameOutput):
                    raise TypeError(
                        f"build callback must return FrameOutput(scene, camera), got {type(out).__name__}"
                    )
            except BaseException:
                with contextlib.suppress(Exception):
                    imgui.end_frame()
                raise
            imgui.render()
            depth = fb.depth_attachment is not None if fb_has_depth is None else fb_has_depth
            self.target.ensure((w, h), fb if depth else None)
            scene = out.scene
            if self.effective_scale != 1.0 and len(scene.line_width):  # widths are written at 1x
                scene = dataclasses.replace(
                    scene, line_width=np.asarray(scene.line_width, dtype=np.float32) * self.effective_scale
                )
            self._follow_app(out)
            self.scene_renderer.render(scene, out.camera, self.target)
            self.target.present(fb)
            self.imgui_renderer.render(imgui.get_draw_data(), fb)
        self.frame_index += 1
        return out

    def set_msaa(self, msaa: int) -> None:
        """Switch the scene's MSAA samples (0, 2, 4): the offscreen targets are rebuilt."""
        if msaa == self.target.msaa:
            return
        fxaa = self.target.fxaa
        self.target.release()
        self.target = SceneTarget(self.ctx, msaa=msaa, fxaa=fxaa)

    def release(self) -> None:
        """Free GL objects and destroy the ImGui / ImPlot contexts."""
        with self.current():
            self.imgui_renderer.release()
        self.scene_renderer.release()
        self.target.release()
        cur = imgui.get_current_context()
        imgui.set_current_context(self._imgui)
        implot.destroy_context(self._implot)
        imgui.destroy_context(self._imgui)
        if cur is not None and cur is not self._imgui:
            imgui.set_current_context(cur)
