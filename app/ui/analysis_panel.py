"""The analysis window (key J): every solution of the target, the Jacobian inspector and the
configuration-space section — what the other IK tools hide.

* Solutions: the distinct solutions (analytic branches, or a batched multi-start clustered in
  configuration space), whether they form a self-motion manifold, and for each its error,
  limits, distance from the current pose and manipulability. Click a row to jump to it.
* Jacobian: the live task Jacobian, its singular values, condition number, Yoshikawa measure,
  the near-singularity warning with the directions lost and the dependent columns; the velocity
  ellipsoid is drawn at the site in the 3D view while this window is open.
* C-space: the goal error over two chosen DOF (heatmap), the singular curves, the joint-limit
  box, the solutions, the current pose (drag it: forward kinematics from configuration space)
  and the solver's iteration path.
* Section (the lecture's ``cspace-line``): the 1-D section θ(c) = θ₀ + c·θ* with θ* = J⁻¹Δp
  (pseudo-inverse) or Jᵀe, the true error along c beside its linear prediction |e − c·Jθ*|
  (∂p/∂c = Jθ*), and for 2-DOF models the heatmap beside it with the section's line.
  (:mod:`ikcore.analysis.lecture`.)

The Jacobian tab also shows the lecture's two comparisons when their toggles are on: the naive
concatenation of local Jacobians against the world-frame composition (``ui.naive_jacobian``),
and a ball joint's small-rotation Jacobian −[p]× beside the exact one (``ui.ball_small_rotation``).
The window is open while ``ui.show_jacobian_panel`` or one of ``ui.show_section``,
``ui.naive_jacobian``, ``ui.ball_small_rotation`` is on; turning one of those on brings its tab
to the front.

This module is the window and its Solutions, Jacobian and C-space tabs; the comparisons and the
Section tab are :mod:`app.ui.analysis_lecture`, what the tabs share :mod:`app.ui.analysis_widgets`.
"""

from __future__ import annotations

import numpy as np
from imgui_bundle import imgui

from app.base import actions as A
from app.base import words
from app.base.palette import palette_for
from app.base.state import AppState, UiToggles
from app.ui.analysis_lecture import (
    ball_comparison,
    comparison_checkboxes,
    naive_comparison,
    section_on_map,
    section_tab,
)
from app.ui.analysis_widgets import (
    CSPACE_RES,
    CSpaceView,
    cspace_map,
    dof_labels,
    heatmap,
    label_width,
    remember,
    value_width,
)
from app.ui.common import fixed_window
from app.ui.scale import px
from ikcore import IkError
from ikcore import analysis as an

WINDOW_TOGGLES = ("show_jacobian_panel", "show_section", "naive_jacobian", "ball_small_rotation")
"""any of these on opens the analysis window."""
_TAB_OF = {"show_section": "Section", "naive_jacobian": "Jacobian", "ball_small_rotation": "Jacobian"}
TABS = ("Solutions", "Jacobian", "C-space", "Section")


def window_open(ui: UiToggles) -> bool:
    """True when the analysis window shows (see the module docstring)."""
    return any(getattr(ui, name) for name in WINDOW_TOGGLES)


def analysis_window(
    state: AppState,
    sols: an.SolutionSet | None,
    view: CSpaceView,
    x: float,
    y: float,
    w: float,
    h: float,
    *,
    stale: bool = False,
) -> list[A.Action]:
    """The window itself (placed in the free space between the side panels). ``stale``: ``sols``
    was found for an earlier target (the search waits while a drag moves it,
    :meth:`app.view.overlays.OverlayCache.solution_set`): the tabs show none of it."""
    out: list[A.Action] = []
    seen = tuple(name for name in WINDOW_TOGGLES if getattr(state.ui, name))
    turned_on = [name for name in seen if name not in view.seen and name in _TAB_OF]
    view.seen = seen
    if not seen:
        return out
    if turned_on and not view.select_tab:
        view.select_tab = _TAB_OF[turned_on[-1]]
    opened = fixed_window(
        "Analysis", x, y, w, h, closable=True, behind=palette_for(state.ui.present).background
    )
    if opened is False:  # the close box turns off everything that keeps the window open
        out += [A.Toggle(name) for name in seen]
    if imgui.begin_tab_bar("analysis"):
        for name in TABS:
            tab_flags = imgui.TabItemFlags_.set_selected if view.select_tab == name else 0
            if imgui.begin_tab_item(name, None, tab_flags)[0]:
                if name == "Solutions":
                    out += _solutions_tab(state, sols, view, stale)
                elif name == "Jacobian":
                    out += _jacobian_tab(state, view)
                elif name == "C-space":
                    out += _cspace_tab(state, None if stale else sols, view)
                else:
                    out += section_tab(state, None if stale else sols, view)
                imgui.end_tab_item()
        view.select_tab = ""
        imgui.end_tab_bar()
    imgui.end()
    return out


STALE_NOTE = "the target is moving: its solutions are searched when it holds still or is let go"
"""what the Solutions tab says while a drag moves the target (the search waits)."""


def _solutions_tab(
    state: AppState, sols: an.SolutionSet | None, view: CSpaceView, stale: bool = False
) -> list[A.Action]:
    out: list[A.Action] = []
    ch, _keep = imgui.checkbox("keep branch while dragging", state.ui.keep_branch)
    if imgui.is_item_hovered():
        imgui.set_tooltip("when the solver jumps to another solution branch, stay on the nearest one")
    if ch:
        out.append(A.Toggle("keep_branch"))
    if stale:
        imgui.text_disabled(STALE_NOTE)
        return out
    if sols is None:
        imgui.text_disabled("no position / pose goal to solve for")
        return out
    kind = {
        "none": "no solution found",
        "discrete": "discrete solutions",
        "manifold": f"a {sols.self_motion_dim}-D family per solution (self-motion: redundant arm)",
    }
    n_goals = len(sols.problem.goals)
    imgui.text(
        f"{sols.count} distinct meeting {'the goal' if n_goals == 1 else f'all {n_goals} goals'} "
        f"({sols.method}, {sols.n_converged}/{sols.n_seeds} seeds) — {kind[sols.kind]}"
    )
    if sols.timed_out:
        imgui.text_colored(
            imgui.ImVec4(1.0, 0.75, 0.3, 1.0),
            "time budget spent: seeds still iterating were dropped (list may be short)",
        )
    flags = imgui.TableFlags_.borders_inner_h | imgui.TableFlags_.row_bg | imgui.TableFlags_.scroll_y
    if imgui.begin_table("solutions", 6, flags, imgui.ImVec2(0, 0)):
        for col in ("#", "error", "limits", "distance", "manipulability", "branch"):
            imgui.table_setup_column(col)
        imgui.table_headers_row()
        for k, s in enumerate(sols.solutions):
            imgui.table_next_row()
            imgui.table_next_column()
            if imgui.selectable(f"{k + 1}##sol{k}", False, imgui.SelectableFlags_.span_all_columns)[0]:
                out.append(A.SetPose(tuple(float(v) for v in s.q), source=f"solution {k + 1} (list)"))
            remember(view, f"solution {k + 1}")
            imgui.table_next_column()
            imgui.text(f"{s.position_error + s.orientation_error:.1e}")
            imgui.table_next_column()
            if s.limits_ok:
                imgui.text("ok")
            else:
                imgui.text_colored(imgui.ImVec4(1.0, 0.45, 0.4, 1.0), "violates limits")
            imgui.table_next_column()
            imgui.text(f"{s.distance:.3f}")
            imgui.table_next_column()
            imgui.text(f"{s.manipulability:.3g}")
            imgui.table_next_column()
            imgui.text(s.branch or "-")
        imgui.end_table()
    return out


def _jacobian_tab(state: AppState, view: CSpaceView) -> list[A.Action]:
    out = comparison_checkboxes(state)
    goal = state.goals[min(state.selected_goal, len(state.goals) - 1)] if state.goals else None
    if goal is None or goal.site is None:
        imgui.text_disabled("select a goal on a site")
        return out
    # the lecture's comparisons first (they are what a step that turns them on is about)
    if state.ui.naive_jacobian:
        naive_comparison(state, goal)
    if state.ui.ball_small_rotation:
        ball_comparison(state, goal.site, view)
    if state.ui.naive_jacobian or state.ui.ball_small_rotation:
        imgui.separator_text("the task Jacobian")
    rows = (
        "pose"
        if goal.has_orientation and goal.has_position
        else ("orientation" if goal.has_orientation else "position")
    )
    try:
        m = an.manipulability(state.model, state.q, goal.site, rows=rows)
    except IkError as exc:
        imgui.text(str(exc))
        return out
    sv = np.asarray(m.singular_values)
    imgui.text(f"site {goal.site}: singular values " + "  ".join(f"{v:.3g}" for v in sv))
    cond = float(m.condition_number)
    imgui.text(
        f"condition {cond:.3g}   Yoshikawa {float(m.yoshikawa):.3g}   σmin/σmax {float(m.inverse_condition):.3g}"
    )
    if bool(m.singular) or float(m.inverse_condition) < 1e-2:
        imgui.text_colored(
            imgui.ImVec4(1.0, 0.55, 0.2, 1.0),
            "near a singularity: the arm cannot move (or resist) along some task directions",
        )
        if m.dependent_columns:
            names = [words.dof_label(state.model, k) for k in range(state.model.nq)]
            groups = [
                "{} ~ {}".format(names[g[0]], ", ".join(names[c] for c in g[1:])) for g in m.dependent_columns
            ]
            imgui.text_disabled("dependent columns: " + "; ".join(groups))
    J = np.asarray(m.J)
    nq = J.shape[1]
    flags = imgui.TableFlags_.borders_inner_v | imgui.TableFlags_.row_bg | imgui.TableFlags_.scroll_x
    table_h = (J.shape[0] + 2.2) * imgui.get_text_line_height_with_spacing()
    if imgui.begin_table("J", nq + 1, flags, imgui.ImVec2(0, table_h)):
        # fixed widths: a fitted width needs a frame to measure, and a one-frame render (a
        # lesson step's picture) drew columns a few pixels wide
        imgui.table_setup_column("", imgui.TableColumnFlags_.width_fixed, label_width(m.row_names))
        for label in dof_labels(state):
            imgui.table_setup_column(label, imgui.TableColumnFlags_.width_fixed, value_width(label))
        imgui.table_headers_row()
        for r in range(J.shape[0]):
            imgui.table_next_row()
            imgui.table_next_column()
            imgui.text(m.row_names[r])
            for k in range(nq):
                imgui.table_next_column()
                imgui.text(f"{J[r, k]:+.3f}")
        imgui.end_table()
    return out


def _cspace_tab(state: AppState, sols: an.SolutionSet | None, view: CSpaceView) -> list[A.Action]:
    out: list[A.Action] = []
    m = state.model
    if m.nq < 2:
        imgui.text_disabled("needs at least two DOF")
        return out
    names = [words.dof_label(m, k) for k in range(m.nq)]
    imgui.set_next_item_width(px(140))
    _ch, view.dof_i = imgui.combo("x DOF", view.dof_i, names)
    imgui.same_line()
    imgui.set_next_item_width(px(140))
    _ch2, view.dof_j = imgui.combo("y DOF", view.dof_j, names)
    cmap = cspace_map(state, view)
    if cmap is None:
        imgui.text(view.error or "no map")
        return out
    if view.resolution < CSPACE_RES:
        imgui.text_colored(
            imgui.ImVec4(1.0, 0.75, 0.3, 1.0),
            f"coarse map ({view.resolution} × {view.resolution}) to stay within {view.budget:g} s",
        )
    avail = imgui.get_content_region_avail()
    line = section_on_map(state, view, cmap) if state.ui.show_section else None
    out += heatmap(state, sols, view, cmap, "##cspace", imgui.ImVec2(avail.x, max(avail.y, px(80))), line)
    return out
