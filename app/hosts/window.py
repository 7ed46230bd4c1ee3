"""glfw window host: turns window input into :mod:`app.base.events` and draws with the same
:class:`~app.loop.frame_runner.FrameRunner` as the headless host.

* Input: cursor position (converted from window to framebuffer pixels), mouse buttons, scroll,
  keys (modifiers are key events; auto-repeat is left to ImGui), text, framebuffer resize.
* HiDPI: events are in framebuffer pixels (:func:`window_to_framebuffer`: on macOS Retina or
  scaled Wayland glfw reports the cursor in window coordinates, half the framebuffer's), and
  the UI scale is the window's content scale (``glfw.get_window_content_scale``, 2 on a
  200 % screen) unless a fixed ``ui_scale`` is given; it follows the window to a monitor of
  another scale (content-scale callback). With the automatic scale the window is also created
  at the content scale (``SCALE_TO_MONITOR``: a 1280x760 request is 2560x1520 pixels on a 200 %
  X11 / Windows screen, where window coordinates are pixels). See "Units and HiDPI" in
  :mod:`app.loop.frame_runner`.
* Frames render into an offscreen FBO of the framebuffer's current size (exactly what the
  headless host renders), which one ``glBlitFramebuffer`` copies into the window's default
  framebuffer before ``swap_buffers`` (vsync by default). moderngl keeps the default
  framebuffer at the size it had when the context was created (``detect_framebuffer(0).size``
  never changes, and its blits and scissor boxes are clipped to it), so drawing into it with
  moderngl left black bands and a garbled UI after every resize; the blit is called directly
  (:class:`_ScreenBlit`) with the size glfw reports.
* :meth:`WindowHost.capture` renders a frame into the offscreen FBO and returns its pixels;
  :meth:`WindowHost.read_window_pixels` reads back what reached the window's own framebuffer.

Note: creating an EGL standalone context before a GLX window in the same process made X fail
with BadAccess here; open the window first, or use separate processes.
"""

from __future__ import annotations

import ctypes
import math
import time
from collections.abc import Sequence

import moderngl
import numpy as np

from app.base.events import Char, Event, Key, MouseButton, MouseMove, MouseWheel, Resize, glfw_key_to_name
from app.hosts.errors import NoDisplayError
from app.loop.frame_runner import BuildFn, FrameOutput, FrameRunner
from app.render.gpu import release_framebuffers

NO_DISPLAY_HINT = (
    "no display available for a window (DISPLAY/WAYLAND_DISPLAY unset or the server refused); "
    "use `ikplay render` for headless output, or run under a virtual display: `xvfb-run -a ...`"
)


def window_to_framebuffer(
    x: float, y: float, window_size: tuple[int, int], framebuffer_size: tuple[int, int]
) -> tuple[float, float]:
    """A cursor position in window coordinates (what glfw reports) → framebuffer pixels.

    The ratio is taken per axis from the current sizes (2 on a Retina display, 1 on X11 and
    Windows, where window coordinates are pixels); a zero-sized window (minimised) leaves the
    position as it is."""
    (ww, wh), (fw, fh) = window_size, framebuffer_size
    return (x * fw / ww if ww > 0 else x, y * fh / wh if wh > 0 else y)


def _valid_scale(s: float) -> bool:
    return math.isfinite(s) and 0.25 <= s <= 8.0


_GL_SCISSOR_TEST = 0x0C11
_GL_READ_FRAMEBUFFER = 0x8CA8
_GL_DRAW_FRAMEBUFFER = 0x8CA9
_GL_COLOR_BUFFER_BIT = 0x4000
_GL_NEAREST = 0x2600


class _ScreenBlit:
    """``glBlitFramebuffer`` between two framebuffer objects (0 = the window's), full size.

    Called through the context's own function pointers (``glfw.get_proc_address``) because
    moderngl's :meth:`~moderngl.Context.copy_framebuffer` clips a blit to the default
    framebuffer to its stale creation size. The scissor test is switched off first (it clips
    blits too). Every moderngl draw sets its own framebuffer, viewport and scissor state, so
    nothing needs restoring."""

    def __init__(self, glfw: object) -> None:
        def fn(name: str, *argtypes: type) -> ctypes._CFuncPtr:  # type: ignore[name-defined]
            address = glfw.get_proc_address(name)  # type: ignore[attr-defined]
            if not address:
                raise NoDisplayError(f"the OpenGL context has no {name}; {NO_DISPLAY_HINT}")
            return ctypes.CFUNCTYPE(None, *argtypes)(address)

        u, i = ctypes.c_uint, ctypes.c_int
        self._bind = fn("glBindFramebuffer", u, u)
        self._disable = fn("glDisable", u)
        self._blit = fn("glBlitFramebuffer", i, i, i, i, i, i, i, i, u, u)

    def __call__(self, src_glo: int, dst_glo: int, size: tuple[int, int]) -> None:
        w, h = size
        self._disable(_GL_SCISSOR_TEST)
        self._bind(_GL_READ_FRAMEBUFFER, src_glo)
        self._bind(_GL_DRAW_FRAMEBUFFER, dst_glo)
        self._blit(0, 0, w, h, 0, 0, w, h, _GL_COLOR_BUFFER_BIT, _GL_NEAREST)


class WindowHost:
    """An interactive window.

    Args:
        width, height: requested window size in screen coordinates.
        title: window title.
        vsync: swap interval 1 (True) or 0.
        visible: show the window (hidden windows still render; useful in tests).
        ui_scale: fixed UI scale; ``None`` (the default) uses the window's content scale and
            follows it when the window moves to another monitor.
        **runner_options: passed to :class:`FrameRunner` (``msaa``, ``fxaa``, ``font_size``...).

    Raises:
        NoDisplayError: glfw cannot initialise or create the window/context.
    """

    def __init__(
        self,
        width: int = 1280,
        height: int = 720,
        title: str = "ikplay",
        *,
        vsync: bool = True,
        visible: bool = True,
        ui_scale: float | None = None,
        **runner_options: object,
    ) -> None:
        import glfw

        self._glfw = glfw
        self._events: list[Event] = []
        try:
            ok = glfw.init()
        except Exception as exc:  # glfw may raise GLFWError depending on ERROR_REPORTING
            raise NoDisplayError(f"glfw.init() failed: {exc}; {NO_DISPLAY_HINT}") from exc
        if not ok:
            raise NoDisplayError(f"glfw.init() failed; {NO_DISPLAY_HINT}")
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        glfw.window_hint(glfw.SAMPLES, 0)
        glfw.window_hint(glfw.VISIBLE, bool(visible))
        self.auto_ui_scale = ui_scale is None
        if self.auto_ui_scale and hasattr(glfw, "SCALE_TO_MONITOR"):
            glfw.window_hint(glfw.SCALE_TO_MONITOR, True)
        try:
            window = glfw.create_window(int(width), int(height), title, None, None)
        except Exception as exc:
            glfw.terminate()
            raise NoDisplayError(f"glfw could not create a window: {exc}; {NO_DISPLAY_HINT}") from exc
        if not window:
            glfw.terminate()
            raise NoDisplayError(f"glfw could not create an OpenGL 3.3 window; {NO_DISPLAY_HINT}")
        self.window = window
        glfw.make_context_current(window)
        glfw.swap_interval(1 if vsync else 0)
        self.ctx = moderngl.create_context(require=330)
        scale = self.content_scale() if ui_scale is None else ui_scale
        self.runner = FrameRunner(self.ctx, ui_scale=scale, **runner_options)  # type: ignore[arg-type]
        self._blit = _ScreenBlit(glfw)
        self._windowed: tuple[int, int, int, int] | None = None
        """(x, y, width, height) of the window before it went fullscreen; None = windowed."""
        self._capture_fbo: moderngl.Framebuffer | None = None
        self._capture_rb: moderngl.Renderbuffer | None = None
        self._last_time: float | None = None
        self.last_output: FrameOutput | None = None

        glfw.set_cursor_pos_callback(window, self._on_cursor)
        glfw.set_mouse_button_callback(window, self._on_button)
        glfw.set_scroll_callback(window, self._on_scroll)
        glfw.set_key_callback(window, self._on_key)
        glfw.set_char_callback(window, self._on_char)
        glfw.set_framebuffer_size_callback(window, self._on_fb_size)
        glfw.set_window_content_scale_callback(window, self._on_content_scale)

    # ------------------------------------------------------------------ HiDPI
    def content_scale(self) -> float:
        """The window's content scale (monitor DPI / 96 on X11 and Windows; 2 on Retina); 1
        if glfw reports nothing usable."""
        try:
            sx, sy = self._glfw.get_window_content_scale(self.window)
        except Exception:  # very old glfw
            return 1.0
        s = max(float(sx), float(sy))
        return s if _valid_scale(s) else 1.0

    @property
    def ui_scale(self) -> float:
        """The UI scale the frames are drawn at."""
        return self.runner.ui_scale

    def _on_content_scale(self, _w: object, sx: float, sy: float) -> None:
        s = max(float(sx), float(sy))
        if self.auto_ui_scale and _valid_scale(s):
            self.runner.set_ui_scale(s)  # between frames: callbacks run inside poll_events

    # ------------------------------------------------------------------ glfw callbacks
    def _on_cursor(self, _w: object, x: float, y: float) -> None:
        g = self._glfw
        fx, fy = window_to_framebuffer(
            x, y, g.get_window_size(self.window), g.get_framebuffer_size(self.window)
        )
        self._events.append(MouseMove(fx, fy))

    def _on_button(self, _w: object, button: int, action: int, _mods: int) -> None:
        if 0 <= button <= 4 and action in (self._glfw.PRESS, self._glfw.RELEASE):
            self._events.append(MouseButton(button, action == self._glfw.PRESS))

    def _on_scroll(self, _w: object, dx: float, dy: float) -> None:
        self._events.append(MouseWheel(dx, dy))

    def _on_key(self, _w: object, key: int, _scancode: int, action: int, _mods: int) -> None:
        name = glfw_key_to_name(key)
        if name is not None and action in (self._glfw.PRESS, self._glfw.RELEASE):
            self._events.append(Key(name, action == self._glfw.PRESS))

    def _on_char(self, _w: object, codepoint: int) -> None:
        self._events.append(Char(chr(codepoint)))

    def _on_fb_size(self, _w: object, width: int, height: int) -> None:
        self._events.append(Resize(width, height))

    # ------------------------------------------------------------------ frames
    @property
    def framebuffer_size(self) -> tuple[int, int]:
        """Current framebuffer size (pixels)."""
        w, h = self._glfw.get_framebuffer_size(self.window)
        return int(w), int(h)

    @property
    def fullscreen(self) -> bool:
        """True while the window covers its monitor (:meth:`set_fullscreen`)."""
        return self._windowed is not None

    def set_fullscreen(self, on: bool) -> None:
        """Cover the window's monitor (the primary one when glfw cannot tell) at its video
        mode, or go back to the window's earlier position and size. The framebuffer-size
        callback then reports the new size like any resize. Without a monitor it stays as is."""
        g = self._glfw
        if bool(on) == self.fullscreen:
            return
        if on:
            monitor = g.get_window_monitor(self.window) or g.get_primary_monitor()
            mode = g.get_video_mode(monitor) if monitor else None
            if mode is None:
                return
            x, y = g.get_window_pos(self.window)
            w, h = g.get_window_size(self.window)
            self._windowed = (int(x), int(y), int(w), int(h))
            g.set_window_monitor(
                self.window, monitor, 0, 0, mode.size.width, mode.size.height, mode.refresh_rate
            )
        else:
            x, y, w, h = self._windowed  # type: ignore[misc]
            self._windowed = None
            g.set_window_monitor(self.window, None, x, y, w, h, 0)

    def should_close(self) -> bool:
        """True once the user asked to close the window."""
        return bool(self._glfw.window_should_close(self.window))

    def poll(self) -> list[Event]:
        """Process window-system events; returns (and clears) the input collected so far."""
        self._glfw.poll_events()
        events, self._events = self._events, []
        return events

    def step(
        self,
        build: BuildFn,
        dt: float | None = None,
        events: Sequence[Event] | None = None,
        swap: bool = True,
    ) -> FrameOutput | None:
        """Poll input, draw one frame into the window and (by default) swap buffers.

        Returns what ``build`` returned, or ``None`` if no frame was drawn because the window
        is minimised (zero-sized framebuffer; its input is kept for the next frame).

        Args:
            build: the app callback.
            dt: seconds since the last frame; measured with a monotonic clock if ``None``.
            events: use these instead of the window's input (scripted runs; window input is
                then discarded).
            swap: present the frame (``False`` lets a caller read the back buffer first).
        """
        polled = self.poll()
        use = list(events) if events is not None else polled
        if 0 in self.framebuffer_size:  # minimised: keep the input for the next real frame
            self._events[:0] = polled
            self._glfw.wait_events_timeout(0.1)
            return None
        now = time.perf_counter()
        if dt is None:
            dt = 1 / 60 if self._last_time is None else max(now - self._last_time, 1e-6)
        self._last_time = now
        off = self._offscreen()
        self.last_output = self.runner.frame(use, dt, off, build)
        self._blit(off.glo, 0, off.size)
        if swap:
            self._glfw.swap_buffers(self.window)
        return self.last_output

    def run(self, build: BuildFn, max_frames: int | None = None) -> None:
        """Interactive loop until the window is closed (or ``max_frames`` frames)."""
        n = 0
        while not self.should_close() and (max_frames is None or n < max_frames):
            self.step(build)
            n += 1

    def _offscreen(self) -> moderngl.Framebuffer:
        size = self.framebuffer_size
        if self._capture_fbo is None or self._capture_fbo.size != size:
            self._release_capture()
            self._capture_rb = self.ctx.renderbuffer(size, 4)
            self._capture_fbo = self.ctx.framebuffer(color_attachments=[self._capture_rb])
        return self._capture_fbo

    def _read(self, fbo: moderngl.Framebuffer) -> np.ndarray:
        self.ctx.finish()
        w, h = fbo.size
        data = fbo.read(components=3, alignment=1)
        return np.frombuffer(data, dtype=np.uint8).reshape(h, w, 3)[::-1].copy()

    def read_window_pixels(self) -> np.ndarray:
        """The window's back buffer as (H, W, 3) uint8, top row first (call before swapping).

        The default framebuffer is blitted into the offscreen FBO first (moderngl's direct read
        of framebuffer 0 selects GL_COLOR_ATTACHMENT0 and raises GL_INVALID_OPERATION)."""
        off = self._offscreen()
        self._blit(0, off.glo, off.size)
        return self._read(off)

    def capture(self, build: BuildFn, events: Sequence[Event] = (), dt: float = 1 / 60) -> np.ndarray:
        """Render one more frame into the offscreen FBO (the window's size) and return it as
        (H, W, 3) uint8, top row first (the window itself is not updated)."""
        off = self._offscreen()
        self.last_output = self.runner.frame(events, dt, off, build)
        return self._read(off)

    def _release_capture(self) -> None:
        release_framebuffers(self.ctx, [o for o in (self._capture_fbo, self._capture_rb) if o is not None])
        self._capture_fbo = self._capture_rb = None

    def close(self) -> None:
        """Release GL resources, destroy the window and terminate glfw."""
        if getattr(self, "runner", None) is not None:
            self.runner.release()
            self.runner = None  # type: ignore[assignment]
        self._release_capture()
        self._glfw.destroy_window(self.window)
        self._glfw.terminate()

    def __enter__(self) -> WindowHost:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
