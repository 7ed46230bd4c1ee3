"""What the panels share: the popups' typed text (:class:`Scratch`) and docked windows."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from imgui_bundle import imgui


def fixed_window(title: str, x: float, y: float, w: float, h: float, closable: bool = False) -> bool | None:
    """Begin a docked panel at a fixed place and size; returns ``begin``'s "still open" flag."""
    imgui.set_next_window_pos(imgui.ImVec2(x, y), imgui.Cond_.always)
    imgui.set_next_window_size(imgui.ImVec2(w, h), imgui.Cond_.always)
    flags = imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_resize | imgui.WindowFlags_.no_collapse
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
