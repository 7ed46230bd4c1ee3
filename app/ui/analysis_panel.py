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
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from imgui_bundle import imgui, implot

from app.base import actions as A
from app.base import solving, words
from app.base.palette import palette_for
from app.base.state import AppState, UiToggles
from app.ui.common import fixed_window
from app.ui.scale import px
from ikcore import IkError, forward_kinematics, site_jacobian, site_positions
from ikcore import analysis as an
from ikcore.analysis import lecture
from ikcore.model import JointKind
from ikcore.problem import Goal, Problem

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
    section_key: tuple | None = None
    section: lecture.Section | None = None
    """the 1-D section θ₀ + c·θ* shown (recomputed when the pose, targets or method change)."""
    section_error: str = ""
    gap_key: tuple | None = None
    gap: tuple | None = None
    """(angles, relative gap) of the ball comparison's curve, cached."""
    seen: tuple = ()
    """the window's toggles last frame (a toggle turned on brings its tab to the front)."""


WINDOW_TOGGLES = ("show_jacobian_panel", "show_section", "naive_jacobian", "ball_small_rotation")
"""any of these on opens the analysis window."""
_TAB_OF = {"show_section": "Section", "naive_jacobian": "Jacobian", "ball_small_rotation": "Jacobian"}
TABS = ("Solutions", "Jacobian", "C-space", "Section")


def window_open(ui: UiToggles) -> bool:
    """True when the analysis window shows (see the module docstring)."""
    return any(getattr(ui, name) for name in WINDOW_TOGGLES)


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
    seen = tuple(name for name in WINDOW_TOGGLES if getattr(state.ui, name))
    turned_on = [name for name in seen if name not in view.seen and name in _TAB_OF]
    view.seen = seen
    if not seen:
        return out
    if turned_on and not view.select_tab:
        view.select_tab = _TAB_OF[turned_on[-1]]
    opened = fixed_window("Analysis", x, y, w, h, closable=True)
    if opened is False:  # the close box turns off everything that keeps the window open
        out += [A.Toggle(name) for name in seen]
    if imgui.begin_tab_bar("analysis"):
        for name in TABS:
            tab_flags = imgui.TabItemFlags_.set_selected if view.select_tab == name else 0
            if imgui.begin_tab_item(name, None, tab_flags)[0]:
                if name == "Solutions":
                    out += _solutions_tab(state, sols, view)
                elif name == "Jacobian":
                    out += _jacobian_tab(state, view)
                elif name == "C-space":
                    out += _cspace_tab(state, sols, view)
                else:
                    out += _section_tab(state, sols, view)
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


def _jacobian_tab(state: AppState, view: CSpaceView) -> list[A.Action]:
    out = _comparison_checkboxes(state)
    goal = state.goals[min(state.selected_goal, len(state.goals) - 1)] if state.goals else None
    if goal is None or goal.site is None:
        imgui.text_disabled("select a goal on a site")
        return out
    # the lecture's comparisons first (they are what a step that turns them on is about)
    if state.ui.naive_jacobian:
        _naive_comparison(state, goal)
    if state.ui.ball_small_rotation:
        _ball_comparison(state, goal.site, view)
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
        imgui.table_setup_column("", imgui.TableColumnFlags_.width_fixed, _label_w(m.row_names))
        for label in _dof_labels(state):
            imgui.table_setup_column(label, imgui.TableColumnFlags_.width_fixed, _value_w(label))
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
    cmap = _section(state, view)
    if cmap is None:
        imgui.text(view.error or "no map")
        return out
    if view.resolution < CSPACE_RES:
        imgui.text_colored(
            imgui.ImVec4(1.0, 0.75, 0.3, 1.0),
            f"coarse map ({view.resolution} × {view.resolution}) to stay within {view.budget:g} s",
        )
    avail = imgui.get_content_region_avail()
    line = _section_on_map(state, view, cmap) if state.ui.show_section else None
    out += _heatmap(state, sols, view, cmap, "##cspace", imgui.ImVec2(avail.x, max(avail.y, px(80))), line)
    return out


def _heatmap(
    state: AppState,
    sols: an.SolutionSet | None,
    view: CSpaceView,
    cmap: an.CSpaceMap,
    plot_id: str,
    size: imgui.ImVec2,
    line: np.ndarray | None = None,
    legend: bool = True,
) -> list[A.Action]:
    """The c-space heatmap with its overlays and the draggable pose marker; ``line`` (k, 2):
    the section's line in the map's coordinates (drawn when given); ``legend`` off for the
    small map beside the section."""
    out: list[A.Action] = []
    m = state.model
    names = [words.dof_label(m, k) for k in range(m.nq)]
    x0, x1, y0, y1 = cmap.extent
    if implot.begin_plot(plot_id, size, 0 if legend else implot.Flags_.no_legend):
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
        if line is not None:  # the section θ₀ + c·θ* (2-DOF models: it lies in the map's plane)
            xy = np.ascontiguousarray(line, dtype=np.float64)
            implot.plot_line(
                "section θ₀ + c·θ*",
                xy[:, 0].copy(),
                xy[:, 1].copy(),
                implot.Spec(line_color=imgui.ImVec4(*SECTION_RGB, 1.0), line_weight=px(2)),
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


# -- the lecture's comparisons in the Jacobian tab (issue 14) ----------------------------------------
_ORANGE = imgui.ImVec4(1.0, 0.6, 0.25, 1.0)


def _comparison_checkboxes(state: AppState) -> list[A.Action]:
    out: list[A.Action] = []
    for label, name, tip in (
        (
            "naive local Jacobians",
            "naive_jacobian",
            "each column written in its own joint's frame and concatenated as it is,\n"
            "against the world-frame composition J[:, k] = R_k · J_local[:, k]",
        ),
        (
            "ball: small rotation vs exact",
            "ball_small_rotation",
            "a ball joint's columns: the lecture's small-rotation form −[p − o]× R_j\n"
            "beside the exact derivative −[p − o]× R_j J_l(r) of Rodrigues' formula",
        ),
    ):
        if imgui.checkbox(label, getattr(state.ui, name))[0]:
            out.append(A.Toggle(name))
        if imgui.is_item_hovered():
            imgui.set_tooltip(tip)
        imgui.same_line()
    imgui.new_line()
    return out


def _matrix_table(
    table_id: str, rows: list[tuple[str, np.ndarray, np.ndarray | None]], cols: list[str]
) -> None:
    """A small table: per row a label and values; values where ``flag`` is True are orange."""
    flags = imgui.TableFlags_.borders_inner_v | imgui.TableFlags_.row_bg | imgui.TableFlags_.sizing_fixed_fit
    if imgui.begin_table(table_id, len(cols) + 1, flags):
        imgui.table_setup_column("", imgui.TableColumnFlags_.width_fixed, _label_w([r[0] for r in rows]))
        for c in cols:
            imgui.table_setup_column(c, imgui.TableColumnFlags_.width_fixed, _value_w(c))
        imgui.table_headers_row()
        for label, vals, flag in rows:
            imgui.table_next_row()
            imgui.table_next_column()
            imgui.text(label)
            for k, v in enumerate(vals):
                imgui.table_next_column()
                if flag is not None and bool(flag[k]):
                    imgui.text_colored(_ORANGE, f"{v:+.3f}")
                else:
                    imgui.text(f"{v:+.3f}")
        imgui.end_table()


def _label_w(labels: object) -> float:
    """Width (px) of a table's label column: its longest label."""
    return max([imgui.calc_text_size(str(t)).x for t in labels] + [px(12)]) + px(6)  # type: ignore[attr-defined]


def _value_w(header: str) -> float:
    """Width (px) of a value column: "+0.000" or its header, whichever is wider."""
    return max(imgui.calc_text_size("+00.000").x, imgui.calc_text_size(header).x) + px(6)


def _dof_labels(state: AppState) -> list[str]:
    """Short column names for the q entries: the lecture's θ₁ … where the model's names are only
    numbers (:func:`app.base.words.dof_label`), else the names without their common prefix."""
    m = state.model
    names = tuple(words.dof_label(m, k) for k in range(m.nq))
    prefix = _common_prefix(names) if len(names) > 1 else ""
    return [n[len(prefix) :][:12] or n[:12] for n in names]


def _naive_comparison(state: AppState, goal: Goal) -> None:
    site = str(goal.site)
    try:
        nj = lecture.naive_jacobian(state.model, state.q, site)
    except IkError as exc:
        imgui.text(str(exc))
        return
    imgui.separator_text("naive concatenation of local Jacobians vs the world frame")
    imgui.text_wrapped(
        "local column k = R_kᵀ ∂p/∂θ_k (seen from joint k's own frame); world column = R_k · local. "
        "Concatenating the local columns as they are mixes frames:"
    )
    wrong = nj.column_error > 1e-9 * max(float(np.abs(nj.world).max()), 1e-12)
    axes = [(0, "x"), (2, "z")] if state.model.planar else [(0, "x"), (1, "y"), (2, "z")]
    rows: list[tuple[str, np.ndarray, np.ndarray | None]] = []
    rows += [(f"world ∂p{a}", nj.world[r], None) for r, a in axes]
    rows += [(f"naive ∂p{a}", nj.naive[r], wrong) for r, a in axes]
    rows.append(("|column error|", nj.column_error, wrong))
    _matrix_table("naive", rows, _dof_labels(state))
    imgui.text(
        f"‖J_naive − J‖ = {nj.error:.3g}  ({100 * nj.relative_error:.1f} % of ‖J‖); "
        f"{int(wrong.sum())} of {len(wrong)} columns wrong"
    )
    if goal.has_position:  # the step it would give: Newton with each Jacobian on today's error
        kin = forward_kinematics(state.model, state.q)
        e = (
            state.target_position(state.goals.index(goal))
            - site_positions(state.model, kin, [state.model.site_index(site)])[0]
        )
        if float(np.linalg.norm(e)) > 1e-9:
            _dq, dq_naive, moved = nj.newton_steps(e)
            miss = float(np.linalg.norm(moved - e))
            imgui.text_wrapped(
                f"Newton's step with J_naive, Δθ = {_vec(dq_naive)}, moves the tip by J·Δθ = {_vec(moved[[r for r, _ in axes]])} "
                f"instead of e = {_vec(e[[r for r, _ in axes]])}: off by {miss:.3g} m ({100 * miss / float(np.linalg.norm(e)):.0f} % of |e|)"
            )


def _ball_joints(state: AppState, site: str) -> list[int]:
    m = state.model
    body = m.site_body[m.site_index(site)]
    return [
        j for j in range(m.nb) if m.ancestors_mask[body, j] and int(m.joint_kind[j]) == int(JointKind.BALL)
    ]


def _ball_comparison(state: AppState, site: str, view: CSpaceView) -> None:
    imgui.separator_text("ball joint: small-rotation Jacobian vs exact")
    joints = _ball_joints(state, site)
    if not joints:
        imgui.text_disabled(f"no ball joint moves {site!r}: open a model with one (ball_joint, ball_arm)")
        return
    m = state.model
    for j in joints:
        try:
            bj = lecture.ball_jacobian(m, state.q, site, j)
        except IkError as exc:
            imgui.text(str(exc))
            continue
        imgui.text(
            f"{m.joint_names[j]}: r = ({', '.join(f'{v:+.2f}' for v in bj.r)}), |r| = {bj.angle:.3f} rad   "
            f"‖small − exact‖ = {bj.error:.3g} m/rad ({100 * bj.relative_error:.1f} %)"
        )
        diff = np.abs(bj.difference) > 1e-9 * max(float(np.abs(bj.exact).max()), 1e-12)
        rows: list[tuple[str, np.ndarray, np.ndarray | None]] = []
        for r, axis in enumerate("xyz"):
            rows.append((f"∂p{axis}/∂r", np.concatenate([bj.small[r], bj.exact[r]]), np.tile(diff[r], 2)))
        _matrix_table(
            f"ball{j}", rows, ["small rx", "small ry", "small rz", "exact rx", "exact ry", "exact rz"]
        )
    # where they differ: the relative gap as the first ball joint's rotation grows along its axis
    j = joints[0]
    key = (m, j, site, state.q.round(3).tobytes())
    if key != view.gap_key:
        view.gap_key = key
        angles = np.linspace(0.0, max(np.pi, float(np.linalg.norm(state.q[m.joint_slice(j)]))), 33)
        try:
            view.gap = (angles, lecture.ball_jacobian_gap(m, state.q, site, angles, j))
        except IkError:
            view.gap = None
    if view.gap is not None:
        angles, gap = view.gap
        if implot.begin_plot(
            "##ballgap", imgui.ImVec2(min(imgui.get_content_region_avail().x, px(460)), px(130))
        ):
            implot.setup_axes("|r| (rad) along r's axis", "relative gap", 0, implot.AxisFlags_.auto_fit)
            r_now = float(np.linalg.norm(state.q[m.joint_slice(j)]))
            implot.setup_axis_limits(implot.ImAxis_.x1, 0.0, max(float(np.pi), r_now), imgui.Cond_.always)
            implot.plot_line(
                "‖small − exact‖ / ‖exact‖",
                np.ascontiguousarray(angles, dtype=np.float64),
                np.ascontiguousarray(gap, dtype=np.float64),
            )
            implot.plot_inf_lines("|r| now", np.array([r_now]))
            implot.end_plot()


# -- the Section tab: θ(c) = θ₀ + c·θ* (issue 14) -------------------------------------------------------
SECTION_SAMPLES = 161
"""samples of c along the section."""
SECTION_TRAIL_EVERY = 5
"""every how many samples of c the 3D view draws a point of the tip's path."""
SECTION_RGB = (0.3, 0.9, 1.0)
"""the section's colour: its line on the heatmap, the true curve, the tip's path in 3D."""


def section_of(state: AppState, view: CSpaceView) -> lecture.Section | None:
    """The section at the current pose (cached on the pose, targets, limits and method)."""
    if not state.goals:
        view.section, view.section_error = None, "no goal: add one to see the section"
        return None
    targets = b"".join(np.asarray(g.target).tobytes() for g in state.goals)
    key = (state.model, state.q.tobytes(), targets, state.use_limits, state.locked, state.section_method)
    if key != view.section_key:
        view.section_key = key
        try:
            problem = solving.make_problem(state)
            view.section = lecture.section(problem, state.q, state.section_method, n=SECTION_SAMPLES)
            view.section_error = ""
        except IkError as exc:
            view.section, view.section_error = None, str(exc)
    return view.section


def _section_on_map(state: AppState, view: CSpaceView, cmap: an.CSpaceMap) -> np.ndarray | None:
    """The section's line in the map's (θi, θj) plane, when it lies there (θ* moves no other DOF:
    every 2-DOF model), else None."""
    sec = section_of(state, view)
    if sec is None:
        return None
    d = sec.theta_star
    others = np.delete(d, [cmap.dof_i, cmap.dof_j])
    if others.size and float(np.abs(others).max()) > 1e-9 * max(float(np.abs(d).max()), 1e-300):
        return None
    return sec.q[:, [cmap.dof_i, cmap.dof_j]]


def _vec(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{x:+.3f}" for x in v) + ")"


def _section_tab(state: AppState, sols: an.SolutionSet | None, view: CSpaceView) -> list[A.Action]:
    out: list[A.Action] = []
    for method, label in (
        ("newton", "θ* = J⁻¹Δp (Newton, pseudo-inverse)"),
        ("transpose", "θ* = Jᵀe (transpose)"),
    ):
        if imgui.radio_button(label, state.section_method == method) and state.section_method != method:
            out.append(A.SetSectionMethod(method))
        _remember(view, f"section {method}")
        imgui.same_line()
    imgui.new_line()
    sec = section_of(state, view)
    if sec is None:
        imgui.text(view.section_error or "no section")
        return out
    two_dof = state.model.nq == 2
    cmap = _section(state, view) if two_dof else None
    # three columns: the numbers (wrapped), the plot, the 2-DOF map — the window is short
    weights = (0.34, 0.40, 0.26) if cmap is not None else (0.38, 0.62)
    # a little under the space left, so the window never needs a scrollbar (it took the map's edge)
    avail_h = max(imgui.get_content_region_avail().y - px(6), px(80))
    flags = imgui.TableFlags_.sizing_stretch_prop | imgui.TableFlags_.borders_inner_v
    if not imgui.begin_table("section layout", len(weights), flags, imgui.ImVec2(0, avail_h)):
        return out
    for k, wgt in enumerate(weights):
        imgui.table_setup_column(f"c{k}", imgui.TableColumnFlags_.width_stretch, wgt)
    imgui.table_next_row()
    imgui.table_next_column()
    imgui.begin_child("section numbers", imgui.ImVec2(0, avail_h - px(8)))  # scrolls, never grows
    labels = ", ".join(_dof_labels(state))
    imgui.text_wrapped(f"θ(c) = θ₀ + c·θ*   ({labels})")
    imgui.text_wrapped(f"θ₀ = {_vec(sec.theta0)}")
    imgui.text_wrapped(f"θ* = {_vec(sec.theta_star)}")
    imgui.text_wrapped(f"Δp = e = {_vec(sec.e)}")
    imgui.text_wrapped(f"∂p/∂c = Jθ* = {_vec(sec.dp_dc)}")
    if float(np.linalg.norm(sec.e)) < 1e-12:
        imgui.text_wrapped("the goal is met here: e = 0, so θ* = 0 — drag the target away to see the section")
    elif sec.rank < min(sec.J.shape):
        imgui.push_style_color(imgui.Col_.text, _ORANGE)
        imgui.text_wrapped(
            f"J is singular here (rank {sec.rank} of {min(sec.J.shape)}, σ_min = {float(sec.sigma[-1]):.2g}): "
            "the pseudo-inverse drops the lost direction"
        )
        imgui.pop_style_color()
    k_best = int(np.argmin(sec.error))
    c_lin = "undefined" if not np.isfinite(sec.c_linear) else f"{sec.c_linear:.3f}"
    imgui.text_wrapped(
        f"prediction's minimum at c = {c_lin}; true error lowest at c = {sec.c_best:.3f} "
        f"(|e| {float(sec.error[0]):.3g} → {float(sec.error[k_best]):.3g})"
    )
    imgui.text_wrapped(
        "3D view: the tip along θ(c) and the straight prediction p₀ + c·Jθ*, in the plot's colours"
    )
    imgui.end_child()
    imgui.table_next_column()
    size = imgui.ImVec2(imgui.get_content_region_avail().x, avail_h - px(8))
    if implot.begin_plot("##section", size):
        implot.setup_axes("c", "error", implot.AxisFlags_.auto_fit, implot.AxisFlags_.auto_fit)
        implot.setup_legend(implot.Location_.north_east)
        c = np.ascontiguousarray(sec.c, dtype=np.float64)
        # the colours of the two paths in the 3D view (section_trails)
        yellow = palette_for(state.ui.present).ellipsoid
        implot.plot_line(
            "true",
            c,
            np.ascontiguousarray(sec.error, dtype=np.float64),
            implot.Spec(line_color=imgui.ImVec4(*SECTION_RGB, 1.0), line_weight=px(2)),
        )
        implot.plot_line(
            "linear",
            c,
            np.ascontiguousarray(sec.linear_error, dtype=np.float64),
            implot.Spec(line_color=imgui.ImVec4(*yellow[:3], 1.0), line_weight=px(2)),
        )
        if np.isfinite(sec.c_linear):
            implot.plot_inf_lines("c*", np.array([sec.c_linear], dtype=np.float64))
        implot.end_plot()
    _remember(view, "section plot")
    if imgui.is_item_hovered():
        imgui.set_tooltip(
            "true: |goal − p(θ(c))|, the arm's real error along the line\n"
            "linear: |e − c·Jθ*|, the linearisation's prediction (∂p/∂c = Jθ*)\n"
            "c*: where the prediction is smallest (1 for Newton's step)"
        )
    if cmap is not None:
        imgui.table_next_column()
        line = _section_on_map(state, view, cmap)
        map_size = imgui.ImVec2(imgui.get_content_region_avail().x, size.y)
        out += _heatmap(state, sols, view, cmap, "##sectionmap", map_size, line, legend=False)
    imgui.end_table()
    return out


def section_trails(state: AppState, view: CSpaceView, rgb_true: tuple, rgb_linear: tuple) -> list:
    """The section in the 3D view (``ui.show_section``): the path the end effector really takes
    along θ(c) = θ₀ + c·θ*, and the straight line the linearisation predicts, p₀ + c·Jθ*
    (every :data:`SECTION_TRAIL_EVERY`-th sample, as trails: (points, colour, marker))."""
    if not state.ui.show_section or not state.goals or state.goals[0].site is None:
        return []
    sec = section_of(state, view)
    if sec is None or not np.any(sec.theta_star):
        return []
    m = state.model
    site = m.site_index(state.goals[0].site)
    Q = sec.q[::SECTION_TRAIL_EVERY]
    kin = forward_kinematics(m, Q)
    true = site_positions(m, kin, [site])[:, 0]
    J = site_jacobian(m, forward_kinematics(m, sec.theta0), site)[:3]
    c = sec.c[::SECTION_TRAIL_EVERY]
    line = true[0] + c[[0, -1], None] * (J @ sec.theta_star)[None, :]  # a straight line: its ends
    return [(true, rgb_true, None), (line, rgb_linear, None)]
