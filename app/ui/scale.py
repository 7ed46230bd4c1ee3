"""The UI scale inside a panel (HiDPI): sizes in ``app/ui`` are written at 1x, in pixels, and
multiplied by the scale of the current ImGui context, which
:meth:`app.loop.frame_runner.FrameRunner.set_ui_scale` keeps in ``style.font_scale_dpi``.

Every coordinate stays in framebuffer pixels (see "Units and HiDPI" in :mod:`app.loop.frame_runner`).
"""

from __future__ import annotations

from imgui_bundle import imgui


def ui_scale() -> float:
    """The current ImGui context's UI scale (1 = the sizes the UI is written in)."""
    return float(imgui.get_style().font_scale_dpi) or 1.0


def px(size: float) -> float:
    """A size written at 1x, in framebuffer pixels at the current UI scale."""
    return size * ui_scale()
