"""The analysis window's lecture parts (issue 14): the Jacobian tab's two comparisons (the naive
concatenation of local Jacobians, a ball joint's small-rotation Jacobian) and the Section tab,
θ(c) = θ₀ + c·θ* (:mod:`ikcore.analysis.lecture`)."""

from __future__ import annotations

import numpy as np
from imgui_bundle import imgui, implot

from app.base import actions as A
from app.base import solving
from app.base.palette import palette_for
from app.base.state import AppState
from app.ui.analysis_widgets import (
    ORANGE,
    SECTION_RGB,
    CSpaceView,
    cspace_map,
    dof_labels,
    heatmap,
    matrix_table,
    remember,
)
from app.ui.scale import px
from ikcore import IkError, forward_kinematics, site_jacobian, site_positions
from ikcore import analysis as an
from ikcore.analysis import lecture
from ikcore.model import JointKind
from ikcore.problem import Goal

# -- the lecture's comparisons in the Jacobian tab (issue 14) ----------------------------------------


def comparison_checkboxes(state: AppState) -> list[A.Action]:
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


def naive_comparison(state: AppState, goal: Goal) -> None:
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
    matrix_table("naive", rows, dof_labels(state))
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


def ball_comparison(state: AppState, site: str, view: CSpaceView) -> None:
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
        matrix_table(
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


def section_on_map(state: AppState, view: CSpaceView, cmap: an.CSpaceMap) -> np.ndarray | None:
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


def section_tab(state: AppState, sols: an.SolutionSet | None, view: CSpaceView) -> list[A.Action]:
    out: list[A.Action] = []
    for method, label in (
        ("newton", "θ* = J⁻¹Δp (Newton, pseudo-inverse)"),
        ("transpose", "θ* = Jᵀe (transpose)"),
    ):
        if imgui.radio_button(label, state.section_method == method) and state.section_method != method:
            out.append(A.SetSectionMethod(method))
        remember(view, f"section {method}")
        imgui.same_line()
    imgui.new_line()
    sec = section_of(state, view)
    if sec is None:
        imgui.text(view.section_error or "no section")
        return out
    two_dof = state.model.nq == 2
    cmap = cspace_map(state, view) if two_dof else None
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
    labels = ", ".join(dof_labels(state))
    imgui.text_wrapped(f"θ(c) = θ₀ + c·θ*   ({labels})")
    imgui.text_wrapped(f"θ₀ = {_vec(sec.theta0)}")
    imgui.text_wrapped(f"θ* = {_vec(sec.theta_star)}")
    imgui.text_wrapped(f"Δp = e = {_vec(sec.e)}")
    imgui.text_wrapped(f"∂p/∂c = Jθ* = {_vec(sec.dp_dc)}")
    if float(np.linalg.norm(sec.e)) < 1e-12:
        imgui.text_wrapped("the goal is met here: e = 0, so θ* = 0 — drag the target away to see the section")
    elif sec.rank < min(sec.J.shape):
        imgui.push_style_color(imgui.Col_.text, ORANGE)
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
    remember(view, "section plot")
    if imgui.is_item_hovered():
        imgui.set_tooltip(
            "true: |goal − p(θ(c))|, the arm's real error along the line\n"
            "linear: |e − c·Jθ*|, the linearisation's prediction (∂p/∂c = Jθ*)\n"
            "c*: where the prediction is smallest (1 for Newton's step)"
        )
    if cmap is not None:
        imgui.table_next_column()
        line = section_on_map(state, view, cmap)
        map_size = imgui.ImVec2(imgui.get_content_region_avail().x, size.y)
        out += heatmap(state, sols, view, cmap, "##sectionmap", map_size, line, legend=False)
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
