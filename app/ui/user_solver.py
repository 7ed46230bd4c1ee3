"""The "Solver" menu of the main menu bar: load your own solver file, see its status, reload it.

:func:`user_solver_menu` is called between ``imgui.begin_main_menu_bar()`` and
``imgui.end_main_menu_bar()`` (from :func:`app.ui.menus.main_menu`). A file dialog is not
available in every host (headless, tests), so "Load solver…" opens a small popup with a text
field for the path. Errors of the user's code are shown by the app's error popup
(``state.error``); this menu only lists the files and their last error.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from imgui_bundle import imgui

from app.base import actions as A
from app.base.state import AppState
from app.features import user_solver
from app.ui.scale import px

if TYPE_CHECKING:
    from app.ui.common import Scratch

POPUP = "Load solver file"


def user_solver_menu(state: AppState, scratch: Scratch) -> list[A.Action]:
    """The "Solver" menu and the load popup; returns the actions asked for. The path being typed
    lives in ``scratch`` (transient UI text owned by the Playground, not scene state).

    The playground polls loaded solver files every frame itself, panels shown or not, so a
    changed file is reloaded (and a failing user solver is replaced) on the next update step.
    """
    out: list[A.Action] = []
    files = user_solver.loaded_files()
    if imgui.begin_menu("Solver"):
        if imgui.menu_item("Load solver…", "", False)[0]:
            scratch.show_solver = True
        if imgui.is_item_hovered():
            imgui.set_tooltip("load your own solver from a Python file (see assets/examples/)")
        if files:
            imgui.separator()
        for f in files:
            label = f"{f.path.name}: {', '.join(f.keys) or '(no solver)'}"
            if imgui.begin_menu(label):
                if f.error:
                    imgui.push_text_wrap_pos(px(420.0))
                    imgui.text_colored(imgui.ImVec4(1.0, 0.45, 0.35, 1.0), f.error)
                    imgui.pop_text_wrap_pos()
                else:
                    imgui.text_disabled(f"loaded; reloaded {f.reloads}×; budget {f.time_budget:g} s per call")
                for key in f.keys:
                    if imgui.menu_item(f"Use {key}", "", state.solver == key)[0]:
                        out.append(A.SelectSolver(key))
                if imgui.menu_item("Reload now", "", False)[0]:
                    out.append(A.LoadUserSolver(str(f.path), select=False))
                if imgui.menu_item("Unload", "", False)[0]:
                    out.append(A.UnloadUserSolver(str(f.path)))
                imgui.end_menu()
        imgui.end_menu()
    if scratch.show_solver:
        scratch.show_solver = False
        imgui.open_popup(POPUP)
    if imgui.begin_popup_modal(POPUP, None, imgui.WindowFlags_.always_auto_resize)[0]:
        imgui.text("Path of your solver file (.py):")
        imgui.set_next_item_width(px(420.0))
        if imgui.is_window_appearing():
            imgui.set_keyboard_focus_here()
        enter = imgui.InputTextFlags_.enter_returns_true
        entered, text = imgui.input_text("##solver_path", scratch.solver_path, enter)
        scratch.solver_path = text
        imgui.text_disabled("e.g. assets/examples/student_transpose.py; it runs in its own process")
        if (imgui.button("Load") or entered) and text.strip():
            out.append(A.LoadUserSolver(text.strip()))
            imgui.close_current_popup()
        imgui.same_line()
        if imgui.button("Cancel"):
            imgui.close_current_popup()
        imgui.end_popup()
    return out
