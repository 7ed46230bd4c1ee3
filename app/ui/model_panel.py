"""The model panel (left): the preset, goals (add, weight, priority), joint sliders for forward
kinematics, and editing the model (link lengths, joint kinds, limits)."""

from __future__ import annotations

import math

import numpy as np
from imgui_bundle import imgui

from app.base import actions as A
from app.base.palette import palette_for
from app.base.state import AppState
from app.base.words import dof_label, joint_label, kind_tooltip, kind_word
from app.features.scenes import preset_menu
from app.ui.common import fixed_window, tooltip, ui_text
from app.view.scene_view import mesh_note
from ikcore import JointKind


def model_panel(state: AppState, x: float, y: float, w: float, h: float) -> list[A.Action]:
    """Preset choice and the joint sliders (forward-kinematics mode)."""
    out: list[A.Action] = []
    fixed_window("Model", x, y, w, h, behind=palette_for(state.ui.present).background)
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
    tooltip("drag a joint to move the arm directly (forward kinematics)")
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
        tooltip(f"{name}: {kind_tooltip(m.dof_kind[k])}")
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
    tooltip("change joint kinds, limits and link lengths; the workspace and solutions update")
    for b in range(m.nb):
        kind = JointKind(int(m.joint_kind[b]))
        node = imgui.tree_node(f"{joint_label(m, b)} ({kind_word(kind)})##edit{b}")
        tooltip(f"{m.joint_names[b]}: {kind_tooltip(kind)}")
        if not node:
            continue
        if kind is not JointKind.FREE:
            cur = JOINT_KIND_NAMES.index(kind.name.lower())
            words = [kind_word(JointKind[n.upper()]) for n in JOINT_KIND_NAMES]
            ch, cur = imgui.combo(f"kind##k{b}", cur, words)
            tooltip("pin = revolute (URDF's word), prism = prismatic, ball = 3 rotations, fixed = rigid")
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
            tooltip("a locked joint keeps its value while solving")
            if ch:
                out.append(A.ToggleLock(k))
        imgui.tree_pop()
    if imgui.button("add link"):
        out.append(A.AddLink())
    tooltip("one more pin (revolute) joint at the end of the chain (the end effector moves to its tip)")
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
            if not rep.met and imgui.is_item_hovered() and rep.reason:  # (read on hover: diagnosed then)
                tooltip(rep.reason)
        if i == state.selected_goal:
            imgui.push_item_width(imgui.get_window_width() * 0.45)
            ch, w = imgui.slider_float(
                "weight", float(g.weight), 0.01, 100.0, "%.2f", imgui.SliderFlags_.logarithmic
            )
            tooltip("relative importance within its priority level")
            if ch:
                out.append(A.SetGoalWeight(i, w))
            ch, p = imgui.slider_int("priority", int(g.priority), 0, 4)
            tooltip("0 is the highest; a level is pursued only in the null space of the levels above")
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
    tooltip("pull towards the rest pose in the null space of the goals (never against them)")
    if ch:
        out.append(A.SetRestWeight(rw))
    return out
