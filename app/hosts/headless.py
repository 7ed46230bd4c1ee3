"""Headless host: a standalone EGL context (Mesa llvmpipe works without a GPU or X server)
rendering the frame into an offscreen framebuffer.

Example::

    with HeadlessHost(1280, 720) as host:
        host.run(app.build, frames=3)
        host.save_png("out.png")
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path

import moderngl
import numpy as np

from app.base.events import Event
from app.hosts.errors import EGLUnavailableError
from app.loop.frame_runner import BuildFn, FrameOutput, FrameRunner
from app.render.gpu import release_framebuffers

EGL_HINT = (
    "headless rendering needs EGL and Mesa's OpenGL drivers; on Debian/Ubuntu run "
    "`apt-get install libegl1 libgl1-mesa-dri`"
)


def create_egl_context() -> moderngl.Context:
    """A standalone OpenGL 3.3+ core context on EGL; :class:`EGLUnavailableError` if missing."""
    try:
        return moderngl.create_standalone_context(backend="egl", require=330)
    except Exception as exc:  # moderngl/glcontext raise plain Exception subclasses
        raise EGLUnavailableError(f"could not create an EGL OpenGL context ({exc}); {EGL_HINT}") from exc


class HeadlessHost:
    """Renders frames offscreen.

    Args:
        width, height: framebuffer size in pixels.
        ctx: an existing moderngl context to use (not released by :meth:`close`); by default a
            new EGL context is created and owned.
        **runner_options: passed to :class:`FrameRunner` (``msaa``, ``fxaa``, ``font_size``,
            ``ui_scale``...).
    """

    def __init__(
        self,
        width: int = 1280,
        height: int = 720,
        *,
        ctx: moderngl.Context | None = None,
        **runner_options: object,
    ) -> None:
        self._own_ctx = ctx is None
        self.ctx = create_egl_context() if ctx is None else ctx
        self._fbo: moderngl.Framebuffer | None = None
        self._color: moderngl.Renderbuffer | None = None
        self.resize(width, height)
        self.runner = FrameRunner(self.ctx, **runner_options)  # type: ignore[arg-type]
        self.last_output: FrameOutput | None = None

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        assert self._fbo is not None
        return self._fbo.size

    @property
    def fbo(self) -> moderngl.Framebuffer:
        """The offscreen framebuffer frames are drawn into."""
        assert self._fbo is not None
        return self._fbo

    def resize(self, width: int, height: int) -> None:
        """Recreate the offscreen framebuffer at a new size."""
        if width <= 0 or height <= 0:
            raise ValueError(f"framebuffer size must be positive, got {width}x{height}")
        if self._fbo is not None and self._fbo.size == (width, height):
            return
        self._release_fbo()
        self._color = self.ctx.renderbuffer((width, height), 4)
        self._fbo = self.ctx.framebuffer(color_attachments=[self._color])

    def frame(self, events: Sequence[Event], dt: float, build: BuildFn) -> None:
        """Draw one frame; its :class:`FrameOutput` is kept in :attr:`last_output`."""
        self.last_output = self.runner.frame(events, dt, self.fbo, build)

    def run(self, build: BuildFn, frames: int | Iterable[Sequence[Event]] = 1, dt: float = 1 / 60) -> None:
        """Draw several frames: ``frames`` is a count (no input) or one event list per frame."""
        script = [()] * frames if isinstance(frames, int) else frames
        for events in script:
            self.frame(events, dt, build)

    def read_pixels(self, components: int = 3) -> np.ndarray:
        """The framebuffer as (H, W, components) uint8, top row first."""
        w, h = self.size
        self.ctx.finish()
        data = self.fbo.read(components=components, alignment=1)
        return np.frombuffer(data, dtype=np.uint8).reshape(h, w, components)[::-1].copy()

    def save_png(self, path: str | Path) -> Path:
        """Write the framebuffer to a PNG (RGB) with Pillow; returns the path."""
        from PIL import Image

        p = Path(path)
        Image.fromarray(self.read_pixels(3)).save(p)
        return p

    def _release_fbo(self) -> None:
        release_framebuffers(self.ctx, [o for o in (self._fbo, self._color) if o is not None])
        self._fbo = self._color = None

    def close(self) -> None:
        """Release GL resources (and the context if this host created it)."""
        if getattr(self, "runner", None) is not None:
            self.runner.release()
            self.runner = None  # type: ignore[assignment]
        self._release_fbo()
        if self._own_ctx:
            self.ctx.release()

    def __enter__(self) -> HeadlessHost:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
