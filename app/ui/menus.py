"""The main menu bar and what it opens: the File popups (open, save, export figure / clip, load a
solver, the unsaved-edits question) and the error popup."""

from __future__ import annotations

from imgui_bundle import imgui

from app.base import actions as A
from app.base.state import AppState
from app.features.scenes import preset_menu
from app.ui import lesson_panel
from app.ui.common import Scratch, tooltip, ui_text
from app.ui.scale import px
from app.ui.user_solver import user_solver_menu


def main_menu(state: AppState, scratch: Scratch) -> list[A.Action]:
    """The menu bar: File (presets, open, save, screenshot, quit), View (toggles), Edit, Help."""
    out: list[A.Action] = []
    if not imgui.begin_main_menu_bar():
        return out
    if imgui.begin_menu("File"):
        if imgui.menu_item("Open scene file...", "", False)[0]:
            scratch.show_open = True
        if imgui.menu_item("Save", "Ctrl+S", False)[0]:
            if state.scene_path:
                out.append(A.SaveScene())
            else:
                scratch.show_save = True
                scratch.save_path = scratch.save_path or f"{state.scene_name}.json"
        if imgui.menu_item("Save as...", "", False)[0]:
            scratch.show_save = True
            scratch.save_path = state.scene_path or f"{state.scene_name}.json"
        imgui.separator()
        if imgui.begin_menu("Open preset"):
            for name, description in preset_menu():
                clicked, _ = imgui.menu_item(name, "", name == state.scene_name)
                tooltip(description)
                if clicked:
                    out.append(A.LoadPreset(name))
            imgui.end_menu()
        if imgui.menu_item("Robots...", "", scratch.show_robots)[0]:  # the gallery (app/ui/gallery.py)
            scratch.show_robots = True
        out += lesson_panel.lessons_menu(state)  # File › Lessons (issue 14)
        if imgui.menu_item("Screenshot", "F12", False)[0]:
            out.append(A.Screenshot())
        if imgui.menu_item("Export figure...", "", False)[0]:
            scratch.show_export = True
            scratch.export_path = scratch.export_path or f"{state.scene_name}-figure.png"
        if imgui.menu_item("Export clip...", "", False)[0]:
            scratch.show_clip = True
            scratch.clip_path = scratch.clip_path or f"{state.scene_name}-clip.gif"
        imgui.separator()
        if imgui.menu_item("Quit", "", False)[0]:
            out.append(A.RequestQuit())
        imgui.end_menu()
    if imgui.begin_menu("View"):
        for label, name, key in (
            ("Workspace (reachable region)", "show_workspace", "W"),
            ("All solutions (ghosts)", "show_solutions", "G"),
            ("Joint and site frames", "show_frames", "F"),
            ("Centre of mass", "show_com", "C"),
            ("Skeleton (capsules, not meshes)", "skeleton", "K"),
            ("Jacobian inspector", "show_jacobian_panel", "J"),
            # the lecture's overlays and the formula panel (lesson mode; no keys)
            ("Formulas (live numbers)", "show_formulas", ""),
            ("Angles θᵢ and link lengths lᵢ", "show_angles", ""),
            ("Error vector e = g − p", "show_error", ""),
            ("Jacobian columns ∂p/∂θᵢ", "show_jacobian_columns", ""),
            ("Panels", "panels", "Tab"),
            ("Presentation mode", "present", "P"),
        ):
            if imgui.menu_item(label, key, getattr(state.ui, name))[0]:
                out.append(A.Toggle(name))
        if imgui.menu_item("Orthographic (2D) view", "O", state.camera.orthographic)[0]:
            out.append(A.ToggleOrtho())
        if imgui.menu_item("Reset view", "R", False)[0]:
            out.append(A.ResetView())
        # issue 14 (section, L3): the c-space section, the two Jacobian comparisons, the timeline
        imgui.separator()
        for label, name in (
            ("C-space section θ(c) = θ₀ + c·θ*", "show_section"),
            ("Naive local Jacobians vs world", "naive_jacobian"),
            ("Ball joint: small rotation vs exact", "ball_small_rotation"),
            ("Timeline", "show_timeline"),
        ):
            if imgui.menu_item(label, "", getattr(state.ui, name))[0]:
                out.append(A.Toggle(name))
        imgui.end_menu()
    if imgui.begin_menu("Edit"):
        if imgui.menu_item("Undo", "Ctrl+Z", False, bool(state.undo_stack))[0]:
            out.append(A.Undo())
        if imgui.menu_item("Redo", "Ctrl+Y", False, bool(state.redo_stack))[0]:
            out.append(A.Redo())
        if imgui.menu_item("Rest pose", "Backspace", False)[0]:
            out.append(A.ResetPose())
        imgui.end_menu()
    out += user_solver_menu(state, scratch)  # issue 8: "Solver" menu (app/ui/user_solver.py)
    if imgui.begin_menu("Help"):
        if imgui.menu_item("Keyboard and mouse", "F1", state.ui.show_help)[0]:
            out.append(A.Toggle("show_help"))
        imgui.end_menu()
    imgui.end_main_menu_bar()
    return out


def export_popup(scratch: Scratch) -> list[A.Action]:
    """File › Export figure: file name, size, with the panels or the 3D view alone, transparent."""
    from app.loop.export import SIZES

    out: list[A.Action] = []
    if scratch.show_export:
        imgui.open_popup("Export figure")
        scratch.show_export = False
    if imgui.begin_popup_modal("Export figure", None, imgui.WindowFlags_.always_auto_resize)[0]:
        _, scratch.export_path = imgui.input_text("file (PNG)", scratch.export_path)
        tooltip("a bare name goes to ~/Pictures/ikplay; the status bar names the file")
        _, scratch.export_size = imgui.combo("size", scratch.export_size, [label for label, _ in SIZES])
        _, scratch.export_panels = imgui.checkbox("with the panels", scratch.export_panels)
        if scratch.export_panels:
            imgui.begin_disabled()
        _, scratch.export_transparent = imgui.checkbox("transparent background", scratch.export_transparent)
        if scratch.export_panels:
            imgui.end_disabled()
        tooltip("the 3D view alone on a transparent background (for slides)")
        if imgui.button("Export"):
            out.append(
                A.ExportFigure(
                    scratch.export_path,
                    SIZES[scratch.export_size][1],
                    scratch.export_panels,
                    scratch.export_transparent and not scratch.export_panels,
                )
            )
            imgui.close_current_popup()
        imgui.same_line()
        if imgui.button("Cancel"):
            imgui.close_current_popup()
        imgui.end_popup()
    return out


def clip_popup(scratch: Scratch, seconds: float) -> list[A.Action]:
    """File › Export clip: a GIF of the last motion (``seconds`` long), its size and panels."""
    from app.loop.clip import SIZES

    out: list[A.Action] = []
    if scratch.show_clip:
        imgui.open_popup("Export clip")
        scratch.show_clip = False
    if imgui.begin_popup_modal("Export clip", None, imgui.WindowFlags_.always_auto_resize)[0]:
        if seconds > 0:
            imgui.text(f"the last motion: {seconds:.1f} s (a drag, a step or race playback)")
        else:
            imgui.text_disabled("nothing has moved yet: drag a target, step or play a race first")
        _, scratch.clip_path = imgui.input_text("file (GIF)", scratch.clip_path)
        tooltip("a bare name goes to ~/Pictures/ikplay; the status bar names the file")
        _, scratch.clip_size = imgui.combo("size", scratch.clip_size, [label for label, _ in SIZES])
        _, scratch.clip_panels = imgui.checkbox("with the panels", scratch.clip_panels)
        if seconds <= 0:
            imgui.begin_disabled()
        if imgui.button("Export"):
            out.append(A.ExportClip(scratch.clip_path, SIZES[scratch.clip_size][1], scratch.clip_panels))
            imgui.close_current_popup()
        if seconds <= 0:
            imgui.end_disabled()
        imgui.same_line()
        if imgui.button("Cancel"):
            imgui.close_current_popup()
        imgui.end_popup()
    return out


def _unsaved_question(
    state: AppState,
    scratch: Scratch,
    title: str,
    question: str,
    verb: str,
    confirm: type[A.ConfirmQuit] | type[A.ConfirmOpen],
    cancel: A.Action,
) -> list[A.Action]:
    """The unsaved-edits question before quitting or opening another scene: "Save and <verb>"
    (Save as... first when the scene has no file yet), "<Verb> without saving", "Cancel"."""
    out: list[A.Action] = []
    if imgui.begin_popup_modal(title, None, imgui.WindowFlags_.always_auto_resize)[0]:
        imgui.text(question)
        if imgui.button(f"Save and {verb}"):
            if not state.scene_path:
                scratch.show_save = True
                out.append(cancel)
            else:
                out.append(confirm(save=True))
            imgui.close_current_popup()
        imgui.same_line()
        if imgui.button(f"{verb.capitalize()} without saving"):
            out.append(confirm(save=False))
            imgui.close_current_popup()
        imgui.same_line()
        if imgui.button("Cancel"):
            out.append(cancel)
            imgui.close_current_popup()
        imgui.end_popup()
    return out


def file_popups(state: AppState, scratch: Scratch, clip_seconds: float = 0.0) -> list[A.Action]:
    """Open / Save-as path popups, the figure and clip exports, the unsaved-edits question and
    the recovery offer."""
    out: list[A.Action] = export_popup(scratch) + clip_popup(scratch, clip_seconds)
    for show, title, attr, make in (
        ("show_open", "Open scene file", "open_path", A.OpenSceneFile),
        ("show_save", "Save scene as", "save_path", A.SaveScene),
    ):
        if getattr(scratch, show):
            imgui.open_popup(title)
            setattr(scratch, show, False)
        if imgui.begin_popup_modal(title, None, imgui.WindowFlags_.always_auto_resize)[0]:
            imgui.set_next_item_width(px(420))
            _, text = imgui.input_text("path", getattr(scratch, attr))
            setattr(scratch, attr, text)
            if imgui.button("OK") and text.strip():
                out.append(make(text.strip()))
                imgui.close_current_popup()
            imgui.same_line()
            if imgui.button("Cancel"):
                imgui.close_current_popup()
            imgui.end_popup()
    if state.quit_asked:
        imgui.open_popup("Unsaved changes")
    out += _unsaved_question(
        state,
        scratch,
        "Unsaved changes",
        "The scene has unsaved edits.",
        "quit",
        A.ConfirmQuit,
        A.CancelQuit(),
    )
    if state.open_asked is not None:
        imgui.open_popup("Unsaved changes##open")
        pending = state.open_asked
        what = getattr(pending, "name", None) or getattr(pending, "path", "another scene")
        scratch.open_question = f"The scene has unsaved edits. Open {ui_text(str(what))}?"
    out += _unsaved_question(
        state, scratch, "Unsaved changes##open", scratch.open_question, "open", A.ConfirmOpen, A.CancelOpen()
    )
    if state.recovery_offer:
        imgui.open_popup("Restore autosave")
    if imgui.begin_popup_modal("Restore autosave", None, imgui.WindowFlags_.always_auto_resize)[0]:
        imgui.text("ikplay did not close cleanly last time.")
        imgui.text(f"Restore the autosaved scene? ({state.recovery_offer})")
        if imgui.button("Restore"):
            out.append(A.RestoreRecovery())
            imgui.close_current_popup()
        imgui.same_line()
        if imgui.button("Discard"):
            out.append(A.DiscardRecovery())
            imgui.close_current_popup()
        imgui.end_popup()
    return out


def error_popup(state: AppState) -> list[A.Action]:
    """A modal for errors the user must see (bad file, broken solver); the scene is kept."""
    out: list[A.Action] = []
    if not state.error:
        return out
    imgui.open_popup("Problem")
    if imgui.begin_popup_modal("Problem", None, imgui.WindowFlags_.always_auto_resize)[0]:
        imgui.text(state.error)
        imgui.text_disabled("Your scene is unchanged.")
        if imgui.button("OK"):
            out.append(A.DismissError())
            imgui.close_current_popup()
        imgui.end_popup()
    return out
