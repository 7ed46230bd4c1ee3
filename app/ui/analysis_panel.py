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
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from imgui_bundle import imgui, implot

from app import actions as A
from app.state import AppState
from app.ui.panels import fixed_window
from app.ui.scale import px
from ikcore import IkError
from ikcore import analysis as an
from ikcore.problem import Problem

CSPACE_RES = 96
"""grid points per axis of the live configuration-space map (cost grows with the square)."""
CSPACE_BUDGET_S = 0.3
"""seconds one recomputation of the c-space map may take in a live window: coarse maps are
timed first and the resolution lowered (down to 16) when 96 × 96 would not fit (e.g. 201 goals)."""
HEADLESS_CSPACE_BUDGET_S = 5.0
"""the same bound headless (the presets get 96 × 96 within it, so renders stay reproducible)."""


@dataclass
class CSpaceView:
    """Which two DOF the section shows, and the cached map (owned by the Playground)."""

    dof_i: int = 0
    dof_j: int = 1
    key: tuple | None = None
    cmap: an.CSpaceMap | None = None
    error: str = ""
    select_tab: str = ""
    """a tab to bring to the front on the next frame ("Solutions", "Jacobian", "C-space")."""
    budget: float = HEADLESS_CSPACE_BUDGET_S
    """seconds per map recomputation (see :func:`bounded_cspace_map`; live: CSPACE_BUDGET_S)."""
    resolution: int = 0
    """grid points per axis of the map shown (less than CSPACE_RES when the budget needed it)."""
    marker_at: tuple[float, float] | None = None
    """where the c-space pose marker was drawn last frame (plot coordinates: q[dof_i], q[dof_j])."""
    hit_boxes: dict = field(default_factory=dict)
    """screen rectangles (x0, y0, x1, y1) of clickable items drawn last frame ("solution 1",
    "cspace marker"...): lets scripted sessions and tests click them like a person would."""


def _section(state: AppState, view: CSpaceView) -> an.CSpaceMap | None:
    m = state.model
    if m.nq < 2:
        return None
    view.dof_i = min(view.dof_i, m.nq - 1)
    view.dof_j = min(view.dof_j, m.nq - 1)
    if view.dof_i == view.dof_j:
        view.dof_j = (view.dof_i + 1) % m.nq
    others = np.delete(state.q, [view.dof_i, view.dof_j]).round(3)
    targets = b"".join(np.asarray(g.target).tobytes() for g in state.goals)
    key = (m, view.dof_i, view.dof_j, others.tobytes(), targets, state.use_limits)  # m by identity
    if key != view.key:
        view.key = key
        try:
            problem = Problem(m, state.goals, use_limits=state.use_limits)
            view.cmap, view.resolution = bounded_cspace_map(
                problem, view.dof_i, view.dof_j, state.q, view.budget
            )
            view.error = ""
        except IkError as exc:
            view.cmap, view.error = None, str(exc)
    return view.cmap


def bounded_cspace_map(
    problem: Problem, dof_i: int, dof_j: int, q: np.ndarray, budget: float = CSPACE_BUDGET_S
) -> tuple[an.CSpaceMap, int]:
    """The c-space map at :data:`CSPACE_RES` per axis, or coarser so it fits ``budget`` seconds:
    16 × 16 and 24 × 24 maps are timed, the cost fitted as overhead + cells × per-cell and
    extrapolated. Returns (map, resolution used)."""
    t0 = time.perf_counter()
    coarse = an.cspace_map(problem, dof_i, dof_j, q, resolution=16)
    t1 = time.perf_counter()
    if t1 - t0 > 0.5 * budget:
        return coarse, 16
    mid = an.cspace_map(problem, dof_i, dof_j, q, resolution=24)
    t2 = time.perf_counter()
    per_cell = max((t2 - t1) - (t1 - t0), 1e-9) / (576 - 256)
    overhead = max((t1 - t0) - 256 * per_cell, 0.0)
    left = budget - (t2 - t0) - overhead
    res = int(min(CSPACE_RES, math.sqrt(max(left, 0.0) / per_cell)))
    if res <= 24:
        return mid, 24
    return an.cspace_map(problem, dof_i, dof_j, q, resolution=res), res


def analysis_window(
    state: AppState, sols: an.SolutionSet | None, view: CSpaceView, x: float, y: float, w: float, h: float
) -> list[A.Action]:
    """The window itself (placed in the free space between the side panels)."""
    out: list[A.Action] = []
    if not state.ui.show_jacobian_panel:
        return out
    opened = fixed_window("Analysis", x, y, w, h, closable=True)
    if opened is False:
        out.append(A.Toggle("show_jacobian_panel"))
    if imgui.begin_tab_bar("analysis"):
        for name in ("Solutions", "Jacobian", "C-space"):
            tab_flags = imgui.TabItemFlags_.set_selected if view.select_tab == name else 0
            if imgui.begin_tab_item(name, None, tab_flags)[0]:
                if name == "Solutions":
                    out += _solutions_tab(state, sols, view)
                elif name == "Jacobian":
                    _jacobian_tab(state)
                else:
                    out += _cspace_tab(state, sols, view)
                imgui.end_tab_item()
        view.select_tab = ""
        imgui.end_tab_bar()
    imgui.end()
    return out


def _remember(view: CSpaceView, name: str) -> None:
    a, b = imgui.get_item_rect_min(), imgui.get_item_rect_max()
    view.hit_boxes[name] = (a.x, a.y, b.x, b.y)


def _solutions_tab(state: AppState, sols: an.SolutionSet | None, view: CSpaceView) -> list[A.Action]:
    out: list[A.Action] = []
    ch, _keep = imgui.checkbox("keep branch while dragging", state.ui.keep_branch)
    if imgui.is_item_hovered():
        imgui.set_tooltip("when the solver jumps to another solution branch, stay on the nearest one")
    if ch:
        out.append(A.Toggle("keep_branch"))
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
            _remember(view, f"solution {k + 1}")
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


def _jacobian_tab(state: AppState) -> None:
    goal = state.goals[min(state.selected_goal, len(state.goals) - 1)] if state.goals else None
    if goal is None or goal.site is None:
        imgui.text_disabled("select a goal on a site")
        return
    rows = (
        "pose"
        if goal.has_orientation and goal.has_position
        else ("orientation" if goal.has_orientation else "position")
    )
    try:
        m = an.manipulability(state.model, state.q, goal.site, rows=rows)
    except IkError as exc:
        imgui.text(str(exc))
        return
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
            names = state.model.dof_names
            groups = [
                "{} ~ {}".format(names[g[0]], ", ".join(names[c] for c in g[1:])) for g in m.dependent_columns
            ]
            imgui.text_disabled("dependent columns: " + "; ".join(groups))
    J = np.asarray(m.J)
    nq = J.shape[1]
    flags = imgui.TableFlags_.borders_inner_v | imgui.TableFlags_.row_bg | imgui.TableFlags_.scroll_x
    if imgui.begin_table("J", nq + 1, flags):
        imgui.table_setup_column("")
        names = state.model.dof_names
        prefix = _common_prefix(names) if len(names) > 1 else ""
        for k in range(nq):
            imgui.table_setup_column(names[k][len(prefix) :][:12] or names[k][:12])
        imgui.table_headers_row()
        for r in range(J.shape[0]):
            imgui.table_next_row()
            imgui.table_next_column()
            imgui.text(m.row_names[r])
            for k in range(nq):
                imgui.table_next_column()
                imgui.text(f"{J[r, k]:+.3f}")
        imgui.end_table()


def _cspace_tab(state: AppState, sols: an.SolutionSet | None, view: CSpaceView) -> list[A.Action]:
    out: list[A.Action] = []
    m = state.model
    if m.nq < 2:
        imgui.text_disabled("needs at least two DOF")
        return out
    names = list(m.dof_names)
    imgui.set_next_item_width(px(140))
    _ch, view.dof_i = imgui.combo("x DOF", view.dof_i, names)
    imgui.same_line()
    imgui.set_next_item_width(px(140))
    _ch2, view.dof_j = imgui.combo("y DOF", view.dof_j, names)
    cmap = _section(state, view)
    if cmap is None:
        imgui.text(view.error or "no map")
        return out
    x0, x1, y0, y1 = cmap.extent
    if view.resolution < CSPACE_RES:
        imgui.text_colored(
            imgui.ImVec4(1.0, 0.75, 0.3, 1.0),
            f"coarse map ({view.resolution} × {view.resolution}) to stay within {view.budget:g} s",
        )
    avail = imgui.get_content_region_avail()
    if implot.begin_plot("##cspace", imgui.ImVec2(avail.x, max(avail.y, px(80)))):
        implot.setup_axes(names[cmap.dof_i], names[cmap.dof_j])
        implot.setup_axes_limits(x0, x1, y0, y1, imgui.Cond_.always)
        E = np.ascontiguousarray(np.log10(np.maximum(cmap.error, 1e-6))[::-1], dtype=np.float64)
        implot.push_colormap(implot.Colormap_.viridis.value)
        implot.plot_heatmap(
            "log10 error", E, float(E.min()), float(E.max()), "", implot.Point(x0, y0), implot.Point(x1, y1)
        )
        implot.pop_colormap()
        for c in cmap.singular_curves:
            c = np.ascontiguousarray(c, dtype=np.float64)
            implot.plot_line(
                "singular",
                c[:, 0].copy(),
                c[:, 1].copy(),
                implot.Spec(line_color=imgui.ImVec4(1, 0.3, 0.3, 1)),
            )
        lo_i, hi_i, lo_j, hi_j = cmap.limit_box
        bx = np.array([lo_i, hi_i, hi_i, lo_i, lo_i], dtype=np.float64)
        by = np.array([lo_j, lo_j, hi_j, hi_j, lo_j], dtype=np.float64)
        implot.plot_line("limits", bx, by, implot.Spec(line_color=imgui.ImVec4(1, 1, 1, 0.8)))
        if state.result is not None and state.result.trace is not None:
            for path in an.cspace_path(cmap, state.result.trace):
                p = np.ascontiguousarray(path, dtype=np.float64)
                implot.plot_line(
                    "solver path",
                    p[:, 0].copy(),
                    p[:, 1].copy(),
                    implot.Spec(line_color=imgui.ImVec4(1, 0.85, 0.3, 1)),
                )
        if sols is not None and sols.count:
            Q = sols.Q
            implot.plot_scatter(
                "solutions",
                np.ascontiguousarray(Q[:, cmap.dof_i], dtype=np.float64),
                np.ascontiguousarray(Q[:, cmap.dof_j], dtype=np.float64),
            )
        qi, qj = float(state.q[cmap.dof_i]), float(state.q[cmap.dof_j])
        pt = implot.plot_to_pixels(qi, qj)
        r = px(3)
        view.hit_boxes["cspace marker"] = (pt.x - r, pt.y - r, pt.x + r, pt.y + r)
        # the drag handle itself is invisible: ImPlot draws it where the mouse is, past a limit
        # too; the visible marker below sits at the clamped pose the arm takes
        changed, nx, ny, *_ = implot.drag_point(0, qi, qj, imgui.ImVec4(1, 1, 1, 0), px(7))
        if changed:
            q = state.q.copy()
            q[cmap.dof_i], q[cmap.dof_j] = nx, ny
            q = m.clip_to_limits(q)
            qi, qj = float(q[cmap.dof_i]), float(q[cmap.dof_j])
            out.append(A.SetPose(tuple(float(v) for v in q), source="the c-space marker"))
        spec = implot.Spec()
        spec.marker = implot.Marker_.circle
        spec.marker_size = px(5)
        spec.marker_fill_color = imgui.ImVec4(1, 1, 1, 1)
        spec.marker_line_color = imgui.ImVec4(0.1, 0.1, 0.1, 1)
        implot.plot_scatter("pose", np.array([qi]), np.array([qj]), spec)
        view.marker_at = (qi, qj)
        implot.end_plot()
    return out


def _common_prefix(names: tuple[str, ...]) -> str:
    """The longest common prefix of names, cut back to a separator ("panda_link1_joint" ...)."""
    p = names[0]
    for n in names[1:]:
        while not n.startswith(p):
            p = p[:-1]
    cut = max(p.rfind("_"), p.rfind("."))
    return p[: cut + 1] if cut >= 0 else ""
