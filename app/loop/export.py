"""File › Export figure: the current view as a PNG at a chosen size, with the panels or the 3D
view alone, optionally on a transparent background.

The figure is one more frame of the running app drawn into an offscreen framebuffer of the
chosen size (the same frame function every host uses), with the user's camera as it is: the
view is not framed again for the figure's size, so a 2x figure is the window at twice the
resolution, and a 16:9 figure of a 4:3 window shows the same height of the scene. Nothing of
the app's state changes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import moderngl
import numpy as np

from app.loop.frame_runner import FrameInput, FrameOutput, FrameRunner
from app.render.gpu import release_framebuffers

SIZES: tuple[tuple[str, tuple[int, int] | float], ...] = (
    ("the window's size", 1.0),
    ("2x the window", 2.0),
    ("1280 x 720", (1280, 720)),
    ("1920 x 1080", (1920, 1080)),
    ("3840 x 2160", (3840, 2160)),
)
"""the sizes the export popup offers: a factor of the window's framebuffer or pixels."""

MAX_SIDE = 8192
"""largest figure side, pixels (llvmpipe's texture limit is 16384; 8192² RGBA is 256 MB)."""


@dataclass(frozen=True)
class Figure:
    """What to export: ``path`` (PNG), ``size`` (pixels or a factor of the window), ``panels``
    (the whole window; else the 3D view alone) and ``transparent`` (3D view alone only: the
    background's alpha is 0)."""

    path: str
    size: tuple[int, int] | float = 1.0
    panels: bool = True
    transparent: bool = False

    def pixels(self, window: tuple[int, int]) -> tuple[int, int]:
        """The figure's (width, height) for a window framebuffer of ``window`` pixels."""
        if isinstance(self.size, tuple):
            w, h = self.size
        else:
            w, h = round(window[0] * self.size), round(window[1] * self.size)
        if not (1 <= w <= MAX_SIDE and 1 <= h <= MAX_SIDE):
            raise ValueError(f"a figure is 1..{MAX_SIDE} pixels a side, not {w}x{h}")
        return int(w), int(h)


def straight_alpha(rgba: np.ndarray) -> np.ndarray:
    """Premultiplied colour (what blending onto a transparent clear leaves: c·a) → the straight
    alpha PNG expects (c), (H, W, 4) uint8."""
    a = rgba[..., 3:4].astype(np.float32)
    c = rgba[..., :3].astype(np.float32) * 255.0 / np.maximum(a, 1.0)
    out = rgba.copy()
    out[..., :3] = np.where(a > 0, np.clip(np.rint(c), 0, 255), 0).astype(np.uint8)
    return out


def render_figure(runner: FrameRunner, app: object, window: tuple[int, int], figure: Figure) -> np.ndarray:
    """Draw ``app`` (a :class:`~app.playground.Playground`) once at the figure's size and
    return (H, W, 3) or, transparent, (H, W, 4) uint8, top row first. The app's camera, framing
    and panel toggle are restored afterwards; one frame at ``dt`` ≈ 0 advances nothing."""
    ctx: moderngl.Context = runner.ctx
    w, h = figure.pixels(window)
    state = app.state  # type: ignore[attr-defined]
    keep = (state.camera, state.framed_for, state.ui.panels)
    scale = w / window[0] if not isinstance(figure.size, tuple) else 1.0
    state.ui.panels = figure.panels
    app.figure = not figure.panels  # type: ignore[attr-defined]
    app.offscreen = True  # type: ignore[attr-defined]  # not a frame the user saw: not recorded
    rb = ctx.renderbuffer((w, h), 4)
    fbo = ctx.framebuffer(color_attachments=[rb])
    transparent = figure.transparent and not figure.panels

    def build(frame: FrameInput) -> FrameOutput:
        # the user's view at the figure's size: no new framing for it
        state.framed_for = (
            frame.width,
            frame.height,
            app._view_rect(frame.width, frame.height, frame.ui_scale),
        )  # type: ignore[attr-defined]
        out = app.build(frame)  # type: ignore[attr-defined]
        if transparent:
            out = dataclasses.replace(out, scene=dataclasses.replace(out.scene, background_alpha=0.0))
        return out

    ui_scale = runner.ui_scale
    try:
        if scale != 1.0:
            runner.set_ui_scale(ui_scale * scale)  # "2x the window": the same layout, twice the pixels
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        runner.frame([], 1e-6, fbo, build)
        ctx.finish()
        comps = 4 if transparent else 3
        data = fbo.read(components=comps, alignment=1)
    finally:
        if scale != 1.0:
            runner.set_ui_scale(ui_scale)
        state.camera, state.framed_for, state.ui.panels = keep
        app.figure = app.offscreen = False  # type: ignore[attr-defined]
        release_framebuffers(ctx, [fbo, rb])
    img = np.frombuffer(data, dtype=np.uint8).reshape(h, w, comps)[::-1].copy()
    return straight_alpha(img) if transparent else img


def save_figure(pixels: np.ndarray, path: str | Path) -> Path:
    """Write the figure as a PNG (RGB or RGBA); returns the absolute path."""
    from PIL import Image

    p = Path(path).expanduser().resolve()
    p.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(pixels).save(p)
    return p
