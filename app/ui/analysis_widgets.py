"""What the analysis window's tabs share: the c-space view's state (:class:`CSpaceView`) and its
map under a time budget, the heatmap with the solutions, the current pose and the iteration path,
matrix tables with DOF labels."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from imgui_bundle import imgui, implot

from app.base import actions as A
from app.base import words
from app.base.state import AppState
from app.ui.scale import px
from ikcore import IkError
from ikcore import analysis as an
from ikcore.analysis import lecture
from ikcore.problem import Problem

ORANGE = imgui.ImVec4(1.0, 0.6, 0.25, 1.0)
"""the colour of a matrix entry that differs (the comparisons, the naive Jacobian)."""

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


def cspace_map(state: AppState, view: CSpaceView) -> an.CSpaceMap | None:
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


def remember(view: CSpaceView, name: str) -> None:
    a, b = imgui.get_item_rect_min(), imgui.get_item_rect_max()
    view.hit_boxes[name] = (a.x, a.y, b.x, b.y)


def heatmap(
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


def matrix_table(
    table_id: str, rows: list[tuple[str, np.ndarray, np.ndarray | None]], cols: list[str]
) -> None:
    """A small table: per row a label and values; values where ``flag`` is True are orange."""
    flags = imgui.TableFlags_.borders_inner_v | imgui.TableFlags_.row_bg | imgui.TableFlags_.sizing_fixed_fit
    if imgui.begin_table(table_id, len(cols) + 1, flags):
        imgui.table_setup_column("", imgui.TableColumnFlags_.width_fixed, label_width([r[0] for r in rows]))
        for c in cols:
            imgui.table_setup_column(c, imgui.TableColumnFlags_.width_fixed, value_width(c))
        imgui.table_headers_row()
        for label, vals, flag in rows:
            imgui.table_next_row()
            imgui.table_next_column()
            imgui.text(label)
            for k, v in enumerate(vals):
                imgui.table_next_column()
                if flag is not None and bool(flag[k]):
                    imgui.text_colored(ORANGE, f"{v:+.3f}")
                else:
                    imgui.text(f"{v:+.3f}")
        imgui.end_table()


def label_width(labels: object) -> float:
    """Width (px) of a table's label column: its longest label."""
    return max([imgui.calc_text_size(str(t)).x for t in labels] + [px(12)]) + px(6)  # type: ignore[attr-defined]


def value_width(header: str) -> float:
    """Width (px) of a value column: "+0.000" or its header, whichever is wider."""
    return max(imgui.calc_text_size("+00.000").x, imgui.calc_text_size(header).x) + px(6)


def dof_labels(state: AppState) -> list[str]:
    """Short column names for the q entries: the lecture's θ₁ … where the model's names are only
    numbers (:func:`app.base.words.dof_label`), else the names without their common prefix."""
    m = state.model
    names = tuple(words.dof_label(m, k) for k in range(m.nq))
    prefix = _common_prefix(names) if len(names) > 1 else ""
    return [n[len(prefix) :][:12] or n[:12] for n in names]


SECTION_RGB = (0.3, 0.9, 1.0)
"""the section's colour: its line on the heatmap, the true curve, the tip's path in 3D."""
