"""The window's bars: the presentation toolbar, the status bar, the help overlay (F1)."""

from __future__ import annotations

from imgui_bundle import imgui

from app.base import actions as A
from app.base import solving
from app.base.palette import palette_for
from app.base.state import AppState
from app.loop.input import CTRL_SHORTCUTS, SHORTCUTS
from app.ui.common import STATUS_COLOURS_PROJECTOR, docked_background, tooltip
from app.ui.scale import px
from app.ui.solver_panel import solver_combo


def toolbar(state: AppState, y: float, w: float, h: float) -> list[A.Action]:
    """Presentation mode's one row instead of the side panels: the solver, Solve, step mode
    (with previous / next), race (with play / pause), reset view, the status, and the way out."""
    out: list[A.Action] = []
    imgui.set_next_window_pos(imgui.ImVec2(0, y), imgui.Cond_.always)
    imgui.set_next_window_size(imgui.ImVec2(w, h), imgui.Cond_.always)
    flags = (
        imgui.WindowFlags_.no_decoration
        | imgui.WindowFlags_.no_move
        | imgui.WindowFlags_.no_saved_settings
        | imgui.WindowFlags_.no_scroll_with_mouse
    )
    imgui.begin("##toolbar", None, flags)
    imgui.push_item_width(px(230))
    out += solver_combo(state, "##solver")
    imgui.pop_item_width()
    imgui.same_line()
    if imgui.button("Solve"):
        out.append(A.Solve())
    imgui.same_line()
    ch, step = imgui.checkbox("step", state.ui.step_mode)
    if ch:
        out.append(A.SetStepMode(step))
    if state.ui.step_mode:
        imgui.same_line()
        if imgui.arrow_button("##back", imgui.Dir.left):
            out.append(A.StepBack())
        imgui.same_line()
        if imgui.arrow_button("##next", imgui.Dir.right):
            out.append(A.StepForward())
    imgui.same_line()
    ch, race = imgui.checkbox("race", state.ui.race)
    if ch:
        out.append(A.SetRace(race))
    if state.race:
        imgui.same_line()
        if imgui.button("pause" if state.race_playing else "play"):
            out.append(A.RacePlay(not state.race_playing))
    imgui.same_line()
    if imgui.button("plot"):
        out.append(A.Toggle("show_big_plot"))
    imgui.same_line()
    if imgui.button("reset view"):
        out.append(A.ResetView())
    res = state.result
    if res is not None:
        imgui.same_line()
        imgui.text_colored(
            imgui.ImVec4(*STATUS_COLOURS_PROJECTOR.get(res.status, (0, 0, 0, 1))), res.status.value
        )
    imgui.same_line()
    if imgui.button("exit (P)"):
        out.append(A.Toggle("present"))
    imgui.end()
    return out


def status_bar(state: AppState, w: float, h: float, live: bool) -> None:
    """One line at the bottom: scene, solver, status message, and (live hosts only) timings."""
    bar_h = px(26.0)
    imgui.set_next_window_pos(imgui.ImVec2(0, h - bar_h), imgui.Cond_.always)
    imgui.set_next_window_size(imgui.ImVec2(w, bar_h), imgui.Cond_.always)
    flags = (
        imgui.WindowFlags_.no_decoration
        | imgui.WindowFlags_.no_move
        | imgui.WindowFlags_.no_saved_settings
        | imgui.WindowFlags_.no_focus_on_appearing
        | imgui.WindowFlags_.no_nav
    )
    with docked_background(palette_for(state.ui.present).background):
        imgui.begin("##status", None, flags)
    try:
        solver_name = solving.solver_info(state.solver).name
    except Exception:
        solver_name = state.solver
    if state.recording:
        imgui.text_colored(imgui.ImVec4(1.0, 0.3, 0.3, 1.0), "● REC")
        tooltip(f"recording this session to {state.recording}")
        imgui.same_line()
    text = f"{state.scene_name}  |  {solver_name}"
    if live:
        fps = 1000.0 / state.frame_ms if state.frame_ms > 0 else 0.0
        text += f"  |  {fps:.0f} fps  |  solve {state.solve_ms:.2f} ms"
    if state.branch_note:
        text += f"  |  {state.branch_note}"
    if state.message:
        text += f"  |  {state.message}"
    imgui.text(text)
    imgui.end()


def help_overlay(state: AppState, w: float, h: float) -> list[A.Action]:
    """Mouse and keyboard controls (F1)."""
    out: list[A.Action] = []
    if not state.ui.show_help:
        return out
    imgui.set_next_window_pos(imgui.ImVec2(w * 0.5, h * 0.5), imgui.Cond_.always, imgui.ImVec2(0.5, 0.5))
    opened = imgui.begin(
        "Help", True, imgui.WindowFlags_.always_auto_resize | imgui.WindowFlags_.no_collapse
    )[1]
    imgui.text("Mouse")
    for a, b in (
        ("left-drag a target", "move it; the arm follows"),
        ("left-drag elsewhere", "orbit (pan in the 2D view)"),
        ("right / middle drag, shift+left", "pan"),
        ("wheel", "zoom"),
    ):
        imgui.bullet_text(f"{a}: {b}")
    imgui.separator()
    imgui.text("Keys")
    for key, (desc, _) in SHORTCUTS.items():
        imgui.bullet_text(f"{key.upper()}: {desc}")
    for key, (desc, _) in CTRL_SHORTCUTS.items():
        imgui.bullet_text(f"Ctrl+{key.upper()}: {desc}")
    imgui.end()
    if opened is False:
        out.append(A.Toggle("show_help"))
    return out
