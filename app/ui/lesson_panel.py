"""The lesson panel (title, text, step k of n, previous / next / reset, the step list) and the
File › Lessons menu. Each is a function state -> actions (:mod:`app.features.lesson` applies them)."""

from __future__ import annotations

from imgui_bundle import imgui

from app.base import actions as A
from app.base.state import AppState
from app.features.lesson import CONCEPTS, LessonState, list_lessons

PANEL_FRACTION = 0.5
"""the lesson panel's share of the left column's height (the model panel keeps the rest)."""
PRESENT_FRACTION = 0.3
"""presentation mode: the lesson panel's share of the frame's width (there are no side panels)."""
_CONCEPT_TEXT = dict(CONCEPTS)


def lessons_menu(state: AppState) -> list[A.Action]:
    """File › Lessons: every shipped lesson (opens at its first step), and Close lesson."""
    out: list[A.Action] = []
    if not imgui.begin_menu("Lessons"):
        return out
    open_name = state.lesson.lesson.name if state.lesson is not None else None
    for name, title in list_lessons():
        if imgui.menu_item(f"{title}##{name}", "", name == open_name)[0]:
            out.append(A.OpenLesson(name))
    if state.lesson is not None:
        imgui.separator()
        if imgui.menu_item("Reset this step", "", False)[0]:
            out.append(A.LessonReset())
        if imgui.menu_item("Close lesson", "", False)[0]:
            out.append(A.CloseLesson())
    imgui.end_menu()
    return out


def _paragraph(text: str) -> None:
    if text.startswith(("• ", "- ", "* ")):
        imgui.bullet()
        imgui.text_wrapped(text[2:])
    else:
        imgui.text_wrapped(text)


def lesson_panel(state: AppState, x: float, y: float, w: float, h: float) -> list[A.Action]:
    """The open lesson's step: its title, text and navigation, docked at (x, y, w, h) pixels."""
    out: list[A.Action] = []
    ls: LessonState | None = state.lesson
    if ls is None:
        return out
    lesson, step, k, n = ls.lesson, ls.step, ls.index, len(ls.lesson.steps)
    imgui.set_next_window_pos(imgui.ImVec2(x, y), imgui.Cond_.always)
    imgui.set_next_window_size(imgui.ImVec2(w, h), imgui.Cond_.always)
    flags = imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_resize | imgui.WindowFlags_.no_collapse
    imgui.begin(f"Lesson: {lesson.title}###lesson", None, flags)
    imgui.text_disabled(f"step {k + 1} of {n}")
    imgui.same_line()
    imgui.begin_disabled(k == 0)
    if imgui.arrow_button("##prev", imgui.Dir.left):
        out.append(A.LessonPrev())
    imgui.end_disabled()
    if imgui.is_item_hovered(imgui.HoveredFlags_.allow_when_disabled):
        imgui.set_tooltip("previous step (PageUp, or Left when step mode is off)")
    imgui.same_line()
    imgui.begin_disabled(k + 1 >= n)
    if imgui.arrow_button("##next", imgui.Dir.right):
        out.append(A.LessonNext())
    imgui.end_disabled()
    if imgui.is_item_hovered(imgui.HoveredFlags_.allow_when_disabled):
        imgui.set_tooltip("next step (PageDown, or Right when step mode is off)")
    imgui.same_line()
    if imgui.small_button("reset step"):
        out.append(A.LessonReset())
    if imgui.is_item_hovered():
        imgui.set_tooltip("set this step up again exactly as it opened (its motion plays again)")
    imgui.same_line()
    imgui.set_next_item_width(max(imgui.get_content_region_avail().x, 40.0))
    if imgui.begin_combo("##steps", f"{k + 1}. {step.title}", imgui.ComboFlags_.height_large):
        for i, s in enumerate(lesson.steps):
            if imgui.selectable(f"{i + 1}. {s.title}##step{i}", i == k)[0] and i != k:
                out.append(A.LessonGo(i))
        imgui.end_combo()
    imgui.separator()
    imgui.text(step.title)
    if ls.motion_running and step.motion is not None:
        m = step.motion
        imgui.progress_bar(
            ls.clock / m.duration, imgui.ImVec2(-1, 0), f"{m.kind}: {ls.clock:.1f} / {m.duration:.1f} s"
        )
    imgui.begin_child("##text", imgui.ImVec2(0, 0))
    for para in step.text:
        _paragraph(para)
        imgui.spacing()
    if step.concepts:
        imgui.separator()
        imgui.push_text_wrap_pos(0.0)
        imgui.text_disabled("lecture: " + "; ".join(_CONCEPT_TEXT[c] for c in step.concepts))
        imgui.pop_text_wrap_pos()
    imgui.end_child()
    imgui.end()
    return out
