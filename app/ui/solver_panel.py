"""The solver panel (right): the method, its parameters as widgets, the status and the goals at
this pose, the convergence plot (and its big window), race mode's table and playback."""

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
from app.features.race import race_colour, race_length
from app.ui.common import STATUS_COLOURS, fixed_window, tooltip, ui_text
from app.ui.scale import px
from ikcore.problem import Status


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
    tooltip(getattr(infos[cur], "description", ""))
    return [A.SelectSolver(names[cur])] if changed else []


def solver_panel(state: AppState, x: float, y: float, w: float, h: float) -> list[A.Action]:
    """Solver choice, parameters, status and the convergence plot."""
    out: list[A.Action] = []
    fixed_window("Solver", x, y, w, h, behind=palette_for(state.ui.present).background)
    out += solver_combo(state, "method")
    info = solving.solver_info(state.solver)
    desc = getattr(info, "description", "")
    if desc:
        imgui.push_text_wrap_pos(0.0)
        imgui.text_disabled(ui_text(desc))
        imgui.pop_text_wrap_pos()
    ch, lim = imgui.checkbox("joint limits", state.use_limits)
    tooltip("enforce joint limits while solving")
    if ch:
        out.append(A.SetUseLimits(lim))
    imgui.same_line()
    if imgui.button("Solve"):
        out.append(A.Solve())
    tooltip("solve again from the current pose (Space)")
    ch, race = imgui.checkbox("race", state.ui.race)
    tooltip("run every solver that takes these goals on the same target: ghosts and curves side by side")
    if ch:
        out.append(A.SetRace(race))
    imgui.same_line()
    ch, on = imgui.checkbox("step mode", state.ui.step_mode)
    tooltip("run the solver one iteration at a time; go back and forth through its iterations")
    if ch:
        out.append(A.SetStepMode(on))
    st = state.stepper
    if state.ui.step_mode and st is not None:
        if imgui.button("< back"):
            out.append(A.StepBack())
        tooltip("previous iteration (Left)")
        imgui.same_line()
        if imgui.button("step >"):
            out.append(A.StepForward())
        tooltip("next iteration (Right)")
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
        # (while a target is dragged, each frame brings a new answer: its message, which for
        # several goals lists the unmet ones' reasons, diagnosed on read, shows at release)
        if not paused and state.drag is None and res.message:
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
            tooltip("the convergence plot in a big window over the 3D view (for the back of the room)")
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
            tooltip(help_text)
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
    tooltip("play every solver's iterations side by side (ghosts and trail markers at iteration k)")
    imgui.same_line()
    if imgui.button("answers"):
        out.append(A.RaceSeek(None))
    tooltip("show every solver's final answer")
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
