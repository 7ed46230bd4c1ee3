"""The "preparing solvers (once)" screen: what the window shows while the first start compiles
ikcore's kernels (:class:`app.loop.warmup.Warmup`), instead of a frozen, empty window."""

from __future__ import annotations

from imgui_bundle import imgui

from app.base.camera import OrbitCamera
from app.base.palette import DARK, PROJECTOR
from app.loop.frame_runner import BuildFn, FrameInput, FrameOutput
from app.loop.warmup import Warmup
from app.render.scene import SceneDrawList
from app.ui.scale import px

TITLE = "Preparing solvers (once)"
"""the screen's heading (tests look for it)."""


def preparing_lines(warmup: Warmup) -> list[str]:
    """The screen's text below the title, one entry a line."""
    lines = [
        "ikplay compiles its numerical kernels on the first start on this machine.",
        "Later starts load them from the cache in under a second.",
    ]
    if warmup.error is not None:
        lines.append(f"compiling failed: {warmup.error}")
    elif warmup.total:
        step = min(warmup.done + 1, warmup.total)
        now = f": {warmup.name}" if warmup.name else ""
        lines.append(f"kernel {step} of {warmup.total}{now} ({warmup.elapsed:.0f} s)")
    else:
        lines.append(f"starting the compiler ({warmup.elapsed:.0f} s)")
    return lines


def preparing_build(warmup: Warmup, present: bool = False) -> BuildFn:
    """A frame callback that draws the screen: the title, why, which kernel, a progress bar, on
    the playground's background (the projector palette in presentation mode)."""
    palette = PROJECTOR if present else DARK

    def build(fi: FrameInput) -> FrameOutput:
        w = min(px(560.0), fi.width * 0.9)
        imgui.set_next_window_pos(
            imgui.ImVec2(fi.width * 0.5, fi.height * 0.5), imgui.Cond_.always, imgui.ImVec2(0.5, 0.5)
        )
        imgui.set_next_window_size(imgui.ImVec2(w, 0.0), imgui.Cond_.always)
        flags = (
            imgui.WindowFlags_.no_title_bar
            | imgui.WindowFlags_.no_move
            | imgui.WindowFlags_.no_resize
            | imgui.WindowFlags_.no_collapse
            | imgui.WindowFlags_.no_saved_settings
        )
        imgui.begin("##preparing", None, flags)
        imgui.text(TITLE)
        imgui.separator()
        for line in preparing_lines(warmup):
            imgui.text_wrapped(line)
        imgui.progress_bar(warmup.fraction, imgui.ImVec2(-1.0, 0.0))
        imgui.end()
        scene = SceneDrawList(show_grid=False, show_axes=False, background=palette.background)
        return FrameOutput(scene, OrbitCamera(), theme="projector" if present else "dark")

    return build
