"""ImGui panels. Each is a function ``(state, ...) -> list[Action]``; none changes the state.

Panels: main menu bar, solver panel (choice, parameters as sliders, status, convergence plot),
model panel (presets, joint sliders for forward kinematics, limits), status bar, help overlay,
error popup.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from imgui_bundle import imgui, implot

from app.base import actions as A
from app.base import solving
from app.base.palette import palette_for
from app.base.state import AppState
from app.base.words import dof_label, joint_label, kind_tooltip, kind_word
from app.features.race import race_colour, race_length
from app.features.scenes import preset_menu
from app.loop.input import CTRL_SHORTCUTS, SHORTCUTS
from app.ui import lesson_panel
from app.ui.common import Scratch, fixed_window
from app.ui.scale import px
from app.ui.user_solver import user_solver_menu
from app.view.draw_list import mesh_note
from ikcore import JointKind
from ikcore.problem import Status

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


def _tooltip(text: str) -> None:
    if imgui.is_item_hovered():
        imgui.set_tooltip(ui_text(text))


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
                _tooltip(description)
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


def _param_widget(name: str, f: dataclasses.Field, value: Any) -> tuple[bool, Any]:
    meta = dict(f.metadata or {})
    label = name.replace("_", " ")
    if isinstance(value, bool):
        return imgui.checkbox(label, value)
    choices = meta.get("choices")
    if choices:
        items = [str(c) for c in choices]
        idx = items.index(str(value)) if str(value) in items else 0
        changed, idx = imgui.combo(label, idx, items)
        return changed, list(choices)[idx]
    if isinstance(value, int):
        lo, hi = int(meta.get("min", 0)), int(meta.get("max", max(10, 4 * value)))
        if hi - lo > 100_000:  # seeds and the like: a number field, not a slider
            changed, v = imgui.input_int(label, value)
            return changed, int(np.clip(v, lo, hi))
        return imgui.slider_int(label, value, lo, hi)
    if isinstance(value, float):
        lo = float(meta.get("min", 0.0))
        hi = float(meta.get("max", max(1.0, 4 * abs(value))))
        flags = imgui.SliderFlags_.logarithmic if meta.get("log") else 0
        fmt = "%.2e" if meta.get("log") or (0 < abs(value) < 1e-2) else "%.3f"
        return imgui.slider_float(label, value, lo, hi, fmt, flags)
    imgui.text(f"{label}: {value}")
    return False, value


def convergence_curves(state: AppState) -> dict[str, np.ndarray]:
    """Error per iteration to plot: the current solve's (or the stepped solve so far), or in a
    race every raced solver's. Empty when there is nothing to plot."""
    st, res = state.stepper, state.result
    errors = None
    if state.ui.step_mode and st is not None:
        errors = np.array([h.error for h in st.history[: st.index + 1]], dtype=np.float64)
    elif res is not None and res.trace is not None:
        errors = np.asarray(res.trace.error, dtype=np.float64)
    if errors is not None:
        errors = errors[np.isfinite(errors)]  # a state before any iteration may carry NaN
    curves = {}
    if errors is not None and len(errors) > 0:
        curves[state.solver] = np.ascontiguousarray(np.maximum(errors, 1e-12), dtype=np.float64)
    if state.race:  # every raced solver, each in its race colour
        raced = {
            name: np.ascontiguousarray(np.maximum(r.trace.error, 1e-12), dtype=np.float64)
            for name, r in state.race.items()
            if r.trace is not None and len(r.trace.error)
        }
        curves = raced or curves
    return curves


def convergence_plot(state: AppState, size: imgui.ImVec2) -> bool:
    """The convergence plot (error vs iteration, log scale) at ``size``; in a race every solver
    in its race colour, without implot's legend (the race table is the legend, outside the
    curves). Returns False when there was nothing to plot."""
    curves = convergence_curves(state)
    if not curves:
        return False
    every = np.concatenate(list(curves.values()))
    pal = palette_for(state.ui.present)
    flags = implot.Flags_.no_legend if state.race else 0
    if implot.begin_plot("convergence", size, flags):
        implot.setup_axes("iteration", "error")
        implot.setup_axis_scale(implot.ImAxis_.y1, implot.Scale_.log10)
        longest = max(len(c) for c in curves.values())
        implot.setup_axis_limits(implot.ImAxis_.x1, 0, max(1.0, float(longest - 1)), imgui.Cond_.always)
        lo = math.floor(math.log10(float(every.min()))) - 0.2
        hi = math.ceil(math.log10(float(every.max()))) + 0.2
        implot.setup_axis_limits(implot.ImAxis_.y1, 10**lo, 10**hi, imgui.Cond_.always)
        for name, e in curves.items():
            spec = implot.Spec(
                line_color=imgui.ImVec4(*race_colour(name, pal), 1.0) if state.race else None,
                line_weight=px(3.0 if name == state.solver else 2.0),
            )
            implot.plot_line(name, np.arange(len(e), dtype=np.float64), e, spec)
        if state.race and state.race_step is not None:
            implot.tag_x(float(state.race_step), imgui.ImVec4(*pal.race[0], 0.9), f"k={state.race_step}")
        implot.end_plot()
    return True


def big_plot_window(state: AppState, x: float, y: float, w: float, h: float) -> list[A.Action]:
    """The convergence plot enlarged to the 3D view's region (Solver › enlarge plot), with the
    race table below it in a race."""
    out: list[A.Action] = []
    imgui.set_next_window_pos(imgui.ImVec2(x, y), imgui.Cond_.always)
    imgui.set_next_window_size(imgui.ImVec2(w, h), imgui.Cond_.always)
    flags = imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_resize | imgui.WindowFlags_.no_collapse
    visible, still_open = imgui.begin("Convergence", True, flags)
    if visible:
        table_h = (len(state.race) + 2) * imgui.get_frame_height_with_spacing() if state.race else 0.0
        if not convergence_plot(
            state, imgui.ImVec2(-1, max(imgui.get_content_region_avail().y - table_h, px(120)))
        ):
            imgui.text_disabled("no iterations to plot yet: drag the target or press Solve")
        if state.race:
            race_table(state)
    imgui.end()
    if not still_open:
        out.append(A.Toggle("show_big_plot"))
    return out


def solver_combo(state: AppState, label: str) -> list[A.Action]:
    """The solver choice (the Solver panel's and the presentation toolbar's)."""
    names = solving.offered_solver_names(state)  # not the methods that would refuse its hard goals
    infos = [solving.solver_info(n) for n in names]
    labels = [i.name for i in infos]
    cur = names.index(state.solver) if state.solver in names else 0
    changed, cur = imgui.combo(label, cur, labels)
    _tooltip(getattr(infos[cur], "description", ""))
    return [A.SelectSolver(names[cur])] if changed else []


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


def solver_panel(state: AppState, x: float, y: float, w: float, h: float) -> list[A.Action]:
    """Solver choice, parameters, status and the convergence plot."""
    out: list[A.Action] = []
    fixed_window("Solver", x, y, w, h)
    out += solver_combo(state, "method")
    info = solving.solver_info(state.solver)
    desc = getattr(info, "description", "")
    if desc:
        imgui.push_text_wrap_pos(0.0)
        imgui.text_disabled(ui_text(desc))
        imgui.pop_text_wrap_pos()
    ch, lim = imgui.checkbox("joint limits", state.use_limits)
    _tooltip("enforce joint limits while solving")
    if ch:
        out.append(A.SetUseLimits(lim))
    imgui.same_line()
    if imgui.button("Solve"):
        out.append(A.Solve())
    _tooltip("solve again from the current pose (Space)")
    ch, race = imgui.checkbox("race", state.ui.race)
    _tooltip("run every solver that takes these goals on the same target: ghosts and curves side by side")
    if ch:
        out.append(A.SetRace(race))
    imgui.same_line()
    ch, on = imgui.checkbox("step mode", state.ui.step_mode)
    _tooltip("run the solver one iteration at a time; go back and forth through its iterations")
    if ch:
        out.append(A.SetStepMode(on))
    st = state.stepper
    if state.ui.step_mode and st is not None:
        if imgui.button("< back"):
            out.append(A.StepBack())
        _tooltip("previous iteration (Left)")
        imgui.same_line()
        if imgui.button("step >"):
            out.append(A.StepForward())
        _tooltip("next iteration (Right)")
        imgui.same_line()
        imgui.text(step_label(state))
        if len(st.history) > 1:
            ch, k = imgui.slider_int("iteration", st.index, 0, len(st.history) - 1)
            if ch:
                out.append(A.StepTo(k))
    imgui.separator()
    res = state.result
    paused = state.ui.step_mode and st is not None and not st.current.done
    if res is None:
        _pose_check_lines(state)
    else:
        imgui.text("status:")
        imgui.same_line()
        colour = (0.7, 0.8, 1.0, 1.0) if paused else STATUS_COLOURS.get(res.status, (1, 1, 1, 1))
        imgui.text_colored(imgui.ImVec4(*colour), status_text(state))
        imgui.text(f"position error  {res.position_error:.2e} m")
        imgui.text(f"orientation err {res.orientation_error:.2e} rad")
        imgui.text(f"iterations      {res.iterations}")
        if res.status is Status.TIME_BUDGET and not paused:
            imgui.text_colored(
                imgui.ImVec4(*STATUS_COLOURS[Status.TIME_BUDGET]),
                f"stopped by the time budget after {res.wall_time * 1e3:.0f} ms (the window stays responsive)",
            )
        if res.closest_reach is not None and res.status is Status.UNREACHABLE and not paused:
            imgui.text_colored(
                imgui.ImVec4(1.0, 0.62, 0.12, 1.0), f"target out of reach by {res.position_error:.3f} m"
            )
        if res.message and not paused:
            imgui.push_text_wrap_pos(0.0)
            imgui.text_disabled(ui_text(res.message))
            imgui.pop_text_wrap_pos()
        for g in res.goals:
            mark = "met" if g.met else "NOT met"
            imgui.bullet_text(
                f"{g.name}: {mark}  {g.position_residual:.1e} m  {g.orientation_residual:.1e} rad"
            )
        if convergence_plot(state, imgui.ImVec2(-1, px(170))):
            if imgui.small_button("enlarge plot"):
                out.append(A.Toggle("show_big_plot"))
            _tooltip("the convergence plot in a big window over the 3D view (for the back of the room)")
        if state.race:
            out += race_playback(state)
            race_table(state)
    if not imgui.collapsing_header("parameters", imgui.TreeNodeFlags_.default_open):
        imgui.end()
        return out
    for f in dataclasses.fields(info.params_type):
        value = state.solver_params.get(f.name)
        if value is None:
            continue
        ch, new = _param_widget(f.name, f, value)
        help_text = (f.metadata or {}).get("help", "")
        if help_text:
            _tooltip(help_text)
        if ch:
            out.append(A.SetSolverParam(f.name, new))
    imgui.end()
    return out


def race_playback(state: AppState) -> list[A.Action]:
    """Race mode: play / pause every solver's iterations in step, and scrub to iteration k."""
    out: list[A.Action] = []
    n = race_length(state)
    if imgui.button("pause" if state.race_playing else "play"):
        out.append(A.RacePlay(not state.race_playing))
    _tooltip("play every solver's iterations side by side (ghosts and trail markers at iteration k)")
    imgui.same_line()
    if imgui.button("answers"):
        out.append(A.RaceSeek(None))
    _tooltip("show every solver's final answer")
    k = n if state.race_step is None else min(state.race_step, n)
    imgui.push_item_width(-1)
    changed, k = imgui.slider_int("##race_k", int(k), 0, max(n, 1), f"iteration %d of {n}")
    imgui.pop_item_width()
    if changed:
        out.append(A.RaceSeek(int(k)))
    return out


def status_text(state: AppState) -> str:
    """The solver panel's status word: the result's status, "paused (step mode)" while a stepped
    solve waits for the next step, or how the pose was set when nothing was solved."""
    st = state.stepper
    if state.ui.step_mode and st is not None and not st.current.done:
        return "paused (step mode)"
    if state.result is not None:
        return state.result.status.value
    if state.pose_check is not None:
        return f"pose from {state.pose_check.source}, not solved"
    return "no solve yet: drag the target"


def step_label(state: AppState) -> str:
    """Step mode's position: "paused at iteration k of n" (n = the iteration cap of the
    interactive problem), or how the stepped solve ended."""
    st = state.stepper
    if st is None:
        return ""
    cur = st.current
    if cur.done:
        return f"stopped at iteration {st.index}: {cur.status.value}"
    return f"paused at iteration {st.index} of {solving.INTERACTIVE_MAX_ITERATIONS}"


def _pose_check_lines(state: AppState) -> None:
    """No solve result: the goals at the current pose (set by hand), or the hint to start."""
    pc = state.pose_check
    if pc is None:
        imgui.text_disabled(status_text(state))
        return
    imgui.text(ui_text(status_text(state)))
    colour = STATUS_COLOURS[Status.CONVERGED] if pc.all_met else STATUS_COLOURS[Status.STALLED]
    imgui.text_colored(
        imgui.ImVec4(*colour),
        "every goal met at this pose" if pc.all_met else "some goals NOT met at this pose",
    )
    for name, met, pos, rot in pc.goals:
        imgui.bullet_text(f"{ui_text(name)}: {'met' if met else 'NOT met'}  {pos:.1e} m  {rot:.1e} rad")


def race_table(state: AppState) -> None:
    """Race mode: one row per solver (its colour, status, error, iterations)."""
    flags = imgui.TableFlags_.borders_inner_h | imgui.TableFlags_.row_bg
    if imgui.begin_table("race", 4, flags):
        for col in ("solver", "status", "error", "iters"):
            imgui.table_setup_column(col)
        imgui.table_headers_row()
        for name, r in state.race.items():
            imgui.table_next_row()
            imgui.table_next_column()
            imgui.text_colored(imgui.ImVec4(*race_colour(name, palette_for(state.ui.present)), 1.0), name)
            imgui.table_next_column()
            imgui.text_colored(imgui.ImVec4(*STATUS_COLOURS.get(r.status, (1, 1, 1, 1))), r.status.value)
            imgui.table_next_column()
            imgui.text(f"{r.position_error + r.orientation_error:.1e}")
            imgui.table_next_column()
            imgui.text(str(r.iterations))
        imgui.end_table()


def export_popup(scratch: Scratch) -> list[A.Action]:
    """File › Export figure: file name, size, with the panels or the 3D view alone, transparent."""
    from app.loop.export import SIZES

    out: list[A.Action] = []
    if scratch.show_export:
        imgui.open_popup("Export figure")
        scratch.show_export = False
    if imgui.begin_popup_modal("Export figure", None, imgui.WindowFlags_.always_auto_resize)[0]:
        _, scratch.export_path = imgui.input_text("file (PNG)", scratch.export_path)
        _tooltip("a bare name goes to ~/Pictures/ikplay; the status bar names the file")
        _, scratch.export_size = imgui.combo("size", scratch.export_size, [label for label, _ in SIZES])
        _, scratch.export_panels = imgui.checkbox("with the panels", scratch.export_panels)
        if scratch.export_panels:
            imgui.begin_disabled()
        _, scratch.export_transparent = imgui.checkbox("transparent background", scratch.export_transparent)
        if scratch.export_panels:
            imgui.end_disabled()
        _tooltip("the 3D view alone on a transparent background (for slides)")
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
        _tooltip("a bare name goes to ~/Pictures/ikplay; the status bar names the file")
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


def model_panel(state: AppState, x: float, y: float, w: float, h: float) -> list[A.Action]:
    """Preset choice and the joint sliders (forward-kinematics mode)."""
    out: list[A.Action] = []
    fixed_window("Model", x, y, w, h)
    names = [n for n, _ in preset_menu()]
    if state.scene_name not in names:
        names.append(state.scene_name)
    cur = names.index(state.scene_name)
    changed, cur = imgui.combo("preset", cur, names)
    if changed and names[cur] != state.scene_name:
        out.append(A.LoadPreset(names[cur]))
    imgui.push_text_wrap_pos(0.0)
    imgui.text_disabled(state.description)
    imgui.pop_text_wrap_pos()
    m = state.model
    imgui.text(f"{m.nb} bodies, {m.nq} DOF, {m.ns} sites")
    note = mesh_note(state)  # the links whose mesh is missing or unreadable (drawn as capsules)
    if note:
        imgui.push_text_wrap_pos(0.0)
        imgui.text_colored(imgui.ImVec4(1.0, 0.75, 0.3, 1.0), ui_text(note))
        imgui.pop_text_wrap_pos()
    notes = state.scene.warnings if state.scene is not None else ()
    if notes and imgui.tree_node(f"loader notes ({len(notes)})"):
        imgui.push_text_wrap_pos(0.0)
        for line in notes:
            imgui.text_disabled(ui_text(line))
        imgui.pop_text_wrap_pos()
        imgui.tree_pop()
    imgui.separator()
    out += goals_section(state)
    out += joints_section(state)
    imgui.end()
    return out


def joints_section(state: AppState) -> list[A.Action]:
    """One slider per q entry (forward-kinematics mode) and the rest-pose button."""
    out: list[A.Action] = []
    m = state.model
    flags = imgui.TreeNodeFlags_.default_open if m.nq <= 12 else 0
    if not imgui.collapsing_header("Joints", flags):
        return out
    _tooltip("drag a joint to move the arm directly (forward kinematics)")
    imgui.push_item_width(imgui.get_window_width() * 0.55)
    for k, name in enumerate(m.dof_names):
        lo = float(m.lower[k]) if np.isfinite(m.lower[k]) else -math.pi
        hi = float(m.upper[k]) if np.isfinite(m.upper[k]) else math.pi
        locked = name in state.locked
        if locked:
            imgui.begin_disabled()
        ch, v = imgui.slider_float(f"{dof_label(m, k)}##q{k}", float(state.q[k]), lo, hi, "%.3f")
        if locked:
            imgui.end_disabled()
        _tooltip(f"{name}: {kind_tooltip(m.dof_kind[k])}")
        if ch:
            out.append(A.SetJoint(k, v))
    imgui.pop_item_width()
    if imgui.button("Rest pose"):
        out.append(A.ResetPose())
    out += _edit_section(state)
    return out


JOINT_KIND_NAMES = ("revolute", "prismatic", "ball", "fixed")
"""the kinds a joint can be changed to (the names :class:`app.base.actions.SetJointKind` takes); the
combo shows the lecture's words for them (:func:`app.base.words.kind_word`: pin, prism, ball, fixed)."""


def _edit_section(state: AppState) -> list[A.Action]:
    """Model edits per joint (kind, limits, lock, link length) and adding / removing links."""
    from app.features.model_edit import link_length

    out: list[A.Action] = []
    m = state.model
    if not imgui.tree_node("edit the model"):
        return out
    _tooltip("change joint kinds, limits and link lengths; the workspace and solutions update")
    for b in range(m.nb):
        kind = JointKind(int(m.joint_kind[b]))
        node = imgui.tree_node(f"{joint_label(m, b)} ({kind_word(kind)})##edit{b}")
        _tooltip(f"{m.joint_names[b]}: {kind_tooltip(kind)}")
        if not node:
            continue
        if kind is not JointKind.FREE:
            cur = JOINT_KIND_NAMES.index(kind.name.lower())
            words = [kind_word(JointKind[n.upper()]) for n in JOINT_KIND_NAMES]
            ch, cur = imgui.combo(f"kind##k{b}", cur, words)
            _tooltip("pin = revolute (URDF's word), prism = prismatic, ball = 3 rotations, fixed = rigid")
            if ch:
                out.append(A.SetJointKind(b, JOINT_KIND_NAMES[cur]))
        if m.children[b] or any(int(m.site_body[s]) == b for s in range(m.ns)):
            length = link_length(m, b)
            ch, new = imgui.drag_float(f"link length (m)##L{b}", length, 0.005, 0.0, 10.0, "%.3f")
            if ch and new != length:
                out.append(A.SetLinkLength(b, new))
        s0 = int(m.q_start[b])
        for k in range(s0, s0 + int(m.q_width[b])):
            lo = float(m.lower[k]) if np.isfinite(m.lower[k]) else -math.pi
            hi = float(m.upper[k]) if np.isfinite(m.upper[k]) else math.pi
            ch, lo2, hi2 = imgui.drag_float_range2(f"limits##lim{k}", lo, hi, 0.01, -10.0, 10.0)
            if ch and lo2 <= hi2:
                out.append(A.SetJointLimits(k, lo2, hi2))
            ch, _ = imgui.checkbox(f"lock {dof_label(m, k)}##lock{k}", m.dof_names[k] in state.locked)
            _tooltip("a locked joint keeps its value while solving")
            if ch:
                out.append(A.ToggleLock(k))
        imgui.tree_pop()
    if imgui.button("add link"):
        out.append(A.AddLink())
    _tooltip("one more pin (revolute) joint at the end of the chain (the end effector moves to its tip)")
    imgui.same_line()
    if imgui.button("remove last link"):
        out.append(A.RemoveLink())
    imgui.tree_pop()
    return out


GOAL_KINDS = ("position", "pose", "orientation", "foot_plant", "com")


def goals_section(state: AppState) -> list[A.Action]:
    """Goals: select, weight, priority, remove; add a goal on a site; the rest-pose prior."""
    out: list[A.Action] = []
    if not imgui.collapsing_header("Goals", imgui.TreeNodeFlags_.default_open):
        return out
    reports = {r.name: r for r in state.result.goals} if state.result is not None else {}
    for i, g in enumerate(state.goals):
        imgui.push_id(f"goal{i}")
        rep = reports.get(g.label)
        colour = (0.35, 0.9, 0.5, 1.0) if rep is None or rep.met else (1.0, 0.45, 0.35, 1.0)
        clicked, _ = imgui.selectable(
            f"{g.label}  [{g.kind.value}{', hard' if g.hard else ''}]", i == state.selected_goal
        )
        if clicked:
            out.append(A.SelectGoal(i))
        if rep is not None:
            imgui.same_line()
            imgui.text_colored(imgui.ImVec4(*colour), "met" if rep.met else "not met")
            if not rep.met and rep.reason:
                _tooltip(rep.reason)
        if i == state.selected_goal:
            imgui.push_item_width(imgui.get_window_width() * 0.45)
            ch, w = imgui.slider_float(
                "weight", float(g.weight), 0.01, 100.0, "%.2f", imgui.SliderFlags_.logarithmic
            )
            _tooltip("relative importance within its priority level")
            if ch:
                out.append(A.SetGoalWeight(i, w))
            ch, p = imgui.slider_int("priority", int(g.priority), 0, 4)
            _tooltip("0 is the highest; a level is pursued only in the null space of the levels above")
            if ch:
                out.append(A.SetGoalPriority(i, p))
            imgui.pop_item_width()
            if imgui.small_button("remove"):
                out.append(A.RemoveGoal(i))
        imgui.pop_id()
    m = state.model
    if m.ns:
        imgui.separator()
        if imgui.begin_combo("##addgoal", "add a goal..."):
            for kind in GOAL_KINDS:
                if kind == "com":
                    if m.total_mass > 0 and imgui.selectable("centre of mass (ground projection)", False)[0]:
                        out.append(A.AddGoal("com"))
                    continue
                for site in m.site_names:
                    if imgui.selectable(f"{kind} on {site}", False)[0]:
                        out.append(A.AddGoal(kind, site))
            imgui.end_combo()
    ch, rw = imgui.slider_float("rest prior", float(state.rest_weight), 0.0, 1.0, "%.3f")
    _tooltip("pull towards the rest pose in the null space of the goals (never against them)")
    if ch:
        out.append(A.SetRestWeight(rw))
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
    imgui.begin("##status", None, flags)
    try:
        solver_name = solving.solver_info(state.solver).name
    except Exception:
        solver_name = state.solver
    if state.recording:
        imgui.text_colored(imgui.ImVec4(1.0, 0.3, 0.3, 1.0), "● REC")
        _tooltip(f"recording this session to {state.recording}")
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
