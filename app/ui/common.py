"""What the panels share: the popups' typed text (:class:`Scratch`), docked windows and their
width, status colours, tooltips."""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

from imgui_bundle import imgui

from ikcore.problem import Status


def _unorm8(c: float) -> int:
    """A colour channel as the GPU stores it (0..1 → 0..255, rounded)."""
    return int(min(max(c, 0.0), 1.0) * 255.0 + 0.5)


def opaque_over(rgba: Sequence[float], behind: Sequence[float]) -> tuple[float, float, float, float]:
    """``rgba`` blended over the opaque colour ``behind`` (``src·a + dst·(1 − a)``), computed on
    the 8-bit values the framebuffer holds, so that drawing the result opaque leaves the pixels
    drawing ``rgba`` translucently over ``behind`` leaves."""
    a = _unorm8(rgba[3]) / 255.0
    mixed = (
        _unorm8(c) / 255.0 * a + _unorm8(b) / 255.0 * (1.0 - a) for c, b in zip(rgba[:3], behind, strict=True)
    )
    r, g, b = (_unorm8(c) / 255.0 for c in mixed)
    return (r, g, b, 1.0)


@contextlib.contextmanager
def docked_background(behind: Sequence[float] | None) -> Iterator[None]:
    """Around a docked window's ``begin``: with ``behind`` (the colour under it: the 3D view's
    clear colour, since the scene draws geometry only inside its view rectangle, between the
    docked windows), the window's translucent background is drawn opaque, pre-blended over
    ``behind`` — the same pixels, and on llvmpipe a flat opaque fill costs about half a blended
    one (the docked panels are ~40 % of a 1280×720 frame). ``None``, or an opaque background
    already (the projector theme): the style's own colour."""
    c = imgui.get_style().color_(imgui.Col_.window_bg)
    if behind is None or c.w >= 1.0:
        yield
        return
    imgui.push_style_color(imgui.Col_.window_bg, imgui.ImVec4(*opaque_over((c.x, c.y, c.z, c.w), behind)))
    try:
        yield
    finally:
        imgui.pop_style_color()


def fixed_window(
    title: str,
    x: float,
    y: float,
    w: float,
    h: float,
    closable: bool = False,
    behind: Sequence[float] | None = None,
) -> bool | None:
    """Begin a docked panel at a fixed place and size; returns ``begin``'s "still open" flag.
    ``behind``: the colour under the window when it is only the 3D view's clear colour (see
    :func:`docked_background`)."""
    imgui.set_next_window_pos(imgui.ImVec2(x, y), imgui.Cond_.always)
    imgui.set_next_window_size(imgui.ImVec2(w, h), imgui.Cond_.always)
    flags = imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_resize | imgui.WindowFlags_.no_collapse
    with docked_background(behind):
        return imgui.begin(title, True if closable else None, flags)[1]


@dataclass
class Scratch:
    """Text typed into popups (transient UI, not part of the scene; owned by the Playground)."""

    open_path: str = ""
    save_path: str = ""
    solver_path: str = ""
    show_open: bool = False
    show_save: bool = False
    show_solver: bool = False
    show_export: bool = False
    export_path: str = ""
    export_size: int = 1
    """index into :data:`app.loop.export.SIZES`."""
    export_panels: bool = True
    export_transparent: bool = False
    show_clip: bool = False
    open_question: str = ""
    """the text of the unsaved-edits question before opening another scene."""
    clip_path: str = ""
    clip_size: int = 0
    """index into :data:`app.loop.clip.SIZES`."""
    clip_panels: bool = False
    show_robots: bool = False
    """File › Robots is open (:mod:`app.ui.gallery`)."""
    robot_selected: str = ""
    robot_thumbs: dict = dataclasses.field(default_factory=dict)
    """gallery robot -> (ImGui texture id, w, h), or None when it has no picture (filled in by
    :class:`app.view.thumbnails.ThumbnailBook` between frames)."""
    robot_info: dict = dataclasses.field(default_factory=dict)
    """gallery robot -> (DOF text, end effectors text), filled in with the thumbnails."""
    robot_hit_boxes: dict = dataclasses.field(default_factory=dict)
    """gallery robot -> its Open button's rectangle (x0, y0, x1, y1) last frame (for tests)."""


STATUS_COLOURS = {
    Status.CONVERGED: (0.35, 0.9, 0.5, 1.0),
    Status.UNREACHABLE: (1.0, 0.4, 0.35, 1.0),
    Status.STALLED: (1.0, 0.75, 0.3, 1.0),
    Status.MAX_ITERATIONS: (1.0, 0.75, 0.3, 1.0),
    Status.DIVERGED: (1.0, 0.3, 0.3, 1.0),
    Status.TIME_BUDGET: (1.0, 0.75, 0.3, 1.0),
}
STATUS_COLOURS_PROJECTOR = {  # the same meanings, dark enough for 4.5:1 on the light theme
    Status.CONVERGED: (0.0, 0.42, 0.15, 1.0),
    Status.UNREACHABLE: (0.72, 0.05, 0.05, 1.0),
    Status.STALLED: (0.55, 0.30, 0.0, 1.0),
    Status.MAX_ITERATIONS: (0.55, 0.30, 0.0, 1.0),
    Status.DIVERGED: (0.72, 0.05, 0.05, 1.0),
    Status.TIME_BUDGET: (0.55, 0.30, 0.0, 1.0),
}
PANEL_W = 300.0
"""width of the docked side panels at UI scale 1 (multiply by the UI scale; see app/ui/scale.py)."""
PANEL_MAX_FRACTION = 0.25
"""a side panel never takes more than this fraction of the frame's width, so a small window or a
large UI scale (2 at 1280x720) still leaves half the width to the 3D view."""


def panel_width(frame_w: float, scale: float = 1.0) -> float:
    """Width of each docked side panel, pixels: ``PANEL_W`` at the UI scale, at most
    ``PANEL_MAX_FRACTION`` of the frame's width."""
    return min(PANEL_W * scale, PANEL_MAX_FRACTION * frame_w)


def ui_text(text: str) -> str:
    """Text as the UI fonts can draw it. Since the maths font (:func:`app.loop.frame_runner.maths_font`)
    is merged in, every superscript the solver descriptions use (ᵀ, ⁺, ⁻¹) has a glyph, so the
    text is shown as written (it used to be spelt ^T, ^+, ^-1); kept as the one place to adapt
    text to the fonts."""
    return text


def tooltip(text: str) -> None:
    if imgui.is_item_hovered():
        imgui.set_tooltip(ui_text(text))
