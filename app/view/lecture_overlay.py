"""The lecture's overlays (lesson mode) for the 3D view: angle arcs θᵢ, link lengths lᵢ, the error
e = g − p and the Jacobian's columns ∂p/∂θᵢ as arrows — lines for the draw list
(:func:`app.view.scene_view.build_draw_list`) and labels for the text layer, computed from the state.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from app.base.model_scale import model_scale
from app.base.state import AppState
from ikcore import JointKind
from ikcore.errors import IkError
from ikcore.problem import GoalKind

ANGLE_RGB = (1.0, 0.62, 0.1)
"""angle arcs and their labels (orange: readable on the dark and the projector background)."""
LENGTH_RGB = (0.55, 0.75, 1.0)
ERROR_RGB = (0.95, 0.2, 0.5)
COLUMN_RGBS = ((0.2, 0.8, 0.95), (0.45, 0.85, 0.3), (0.7, 0.45, 1.0), (0.95, 0.8, 0.2))
COLUMN_LENGTH = 0.6
"""the longest Jacobian-column arrow is this many model scales long (the others in proportion)."""
ARC_RADIUS = 0.35
"""angle arcs' radius in model scales."""


@dataclass(frozen=True)
class Arc:
    """One angle arc at a pin: from the joint's zero direction ``ref`` to its current one, about
    ``axis`` through ``centre``; ``angle`` = θ wrapped into (−π, π] (rad)."""

    symbol: str
    centre: np.ndarray
    axis: np.ndarray
    ref: np.ndarray
    angle: float
    points: np.ndarray
    """(k, 3) the arc's polyline."""


@dataclass(frozen=True)
class Column:
    """One Jacobian column drawn as an arrow at the end effector: ``base + scale·vector``."""

    symbol: str
    base: np.ndarray
    vector: np.ndarray
    """(3,) ∂p/∂θᵢ (m per rad, or m per m for a prism)."""
    scale: float
    """the arrows' common scale (s): tip = base + scale·vector."""


@dataclass
class LectureOverlay:
    """What the lecture's overlays draw for a state: lines for the 3D view, labels for the text
    layer (3D points, projected by the playground), and the geometry behind them (tests)."""

    lines: list[tuple[np.ndarray, np.ndarray, tuple, float]] = field(default_factory=list)
    labels: list[tuple[str, np.ndarray, tuple]] = field(default_factory=list)
    arcs: list[Arc] = field(default_factory=list)
    lengths: list[tuple[str, float]] = field(default_factory=list)
    error: tuple[np.ndarray, np.ndarray] | None = None
    """(p, g): the end effector and its goal; e = g − p."""
    columns: list[Column] = field(default_factory=list)
    legend: list[tuple[str, tuple]] = field(default_factory=list)
    """notes for the view's corner (text, rgba), e.g. the Jacobian arrows' scale."""


def _perp(v: np.ndarray, hint: np.ndarray | None = None) -> np.ndarray:
    """A unit vector ⟂ v (⟂ hint too when given and possible)."""
    if hint is not None:
        w = np.cross(v, hint)
        if np.linalg.norm(w) > 1e-9:
            return w / np.linalg.norm(w)
    ref = np.array([0.0, 0.0, 1.0]) if abs(v[2]) < 0.9 * np.linalg.norm(v) else np.array([1.0, 0.0, 0.0])
    w = np.cross(v, ref)
    return w / max(np.linalg.norm(w), 1e-300)


def _arrow(ov: LectureOverlay, a: np.ndarray, b: np.ndarray, rgba: tuple, normal: np.ndarray | None) -> None:
    """A line a → b with a two-stroke head at b (the strokes in the plane ⟂ ``normal``)."""
    ov.lines.append((a, b, rgba, 3.0))
    d = b - a
    n = float(np.linalg.norm(d))
    if n < 1e-12:
        return
    u = d / n
    side = _perp(u, normal) if normal is not None else _perp(u)
    head = min(0.25 * n, 0.08 * max(n, 1e-9) + 0.02)
    for sgn in (1.0, -1.0):
        ov.lines.append((b, b - head * u + sgn * 0.5 * head * side, rgba, 3.0))


def lecture_overlay(state: AppState) -> LectureOverlay | None:
    """The lecture's overlays for ``state`` (None when none is on).

    * ``show_angles``: at every pin on the way to the selected goal's end effector, an arc of
      radius ``ARC_RADIUS·s`` about the pin's axis from its *zero direction* (where the outboard
      link would point with this joint at θᵢ = 0 and the others as now: the current direction
      turned back by −θᵢ, so the arc spans exactly θᵢ), a dashed zero line, and the label
      "θᵢ = …"; each link's length "lᵢ = … m" at its middle; prisms "dᵢ = … m".
    * ``show_error``: the error vector e = g − p as an arrow from the end effector p to its
      goal g (:mod:`ikcore.problem`'s sign), labelled with e and |e|.
    * ``show_jacobian_columns``: ∂p/∂θᵢ (ikcore's site Jacobian, position rows) as arrows at p,
      all scaled by one factor so the longest is ``COLUMN_LENGTH·s`` long, labelled.
    """
    ui = state.ui
    if not (ui.show_angles or ui.show_error or ui.show_jacobian_columns):
        return None
    ov = _lecture_overlay(state)
    if ov is not None and ui.present:  # the projector's light background: darker strokes and text
        ov.lines = [(a, b, (*(0.62 * np.asarray(c[:3])), c[3]), w) for a, b, c, w in ov.lines]
        ov.labels = [(t, p, (*(0.62 * np.asarray(c[:3])), c[3])) for t, p, c in ov.labels]
        ov.legend = [(t, (0.25, 0.25, 0.25, 1.0)) for t, _ in ov.legend]
    return ov


def _lecture_overlay(state: AppState) -> LectureOverlay | None:
    ui = state.ui
    from app.base.words import dof_symbol, sub
    from app.features.formulas.context import Context, NotApplicableError, num, vec
    from ikcore import site_jacobian
    from ikcore.spatial import exp_so3

    ctx = Context(state)
    try:
        site = ctx.site
    except (NotApplicableError, IkError):
        return LectureOverlay()
    model, kin = state.model, ctx.kin
    s = model_scale(model)
    F = kin.T_world_frame
    p = ctx.p
    ov = LectureOverlay()
    normal = np.array([0.0, 1.0, 0.0]) if model.planar else None
    if ui.show_angles:
        path = ctx.path
        site_p = p
        for n_link, b in enumerate(path):
            o, a = F[b, :3, 3], F[b, :3, 2]
            nxt = F[path[n_link + 1], :3, 3] if n_link + 1 < len(path) else site_p
            kind = JointKind(int(model.joint_kind[b]))
            k = int(model.q_start[b])
            length = float(np.linalg.norm(nxt - o))
            if length > 1e-9:
                sym = f"l{sub(n_link + 1)}"
                mid = 0.5 * (o + nxt)
                off = _perp(nxt - o, normal)
                if kind is JointKind.REVOLUTE and float(state.q[k]) != 0.0:
                    # on the side away from this joint's arc (which lies towards the zero line)
                    away = np.cross(a, nxt - o) * np.sign(float(state.q[k]))
                    off = off if off @ away >= 0 else -off
                off = off * 0.12 * s
                ov.labels.append((f"{sym} = {num(length, 2)} m", mid + off, (*LENGTH_RGB, 1.0)))
                ov.lengths.append((sym, length))
            if kind is JointKind.PRISMATIC:
                ov.labels.append(
                    (f"{dof_symbol(model, k)} = {num(float(state.q[k]))} m", o, (*ANGLE_RGB, 1.0))
                )
                continue
            if kind is not JointKind.REVOLUTE:
                continue
            theta = float(state.q[k])
            cur = nxt - o
            cur = cur - (cur @ a) * a
            if np.linalg.norm(cur) < 1e-6 * s:  # the link runs along the axis: the frame's x axis
                cur = F[b, :3, 0] - (F[b, :3, 0] @ a) * a
            cur = cur / np.linalg.norm(cur)
            wrapped = float((theta + np.pi) % (2 * np.pi) - np.pi)
            if wrapped == -np.pi:
                wrapped = np.pi
            ref = exp_so3(-wrapped * a) @ cur  # the zero direction
            r = ARC_RADIUS * s
            ts = np.linspace(0.0, wrapped, max(4, int(abs(wrapped) / 0.08) + 2))
            side = np.cross(a, ref)
            pts = o + r * (np.cos(ts)[:, None] * ref + np.sin(ts)[:, None] * side)
            rgba = (*ANGLE_RGB, 1.0)
            for u, v in itertools.pairwise(pts):
                ov.lines.append((u, v, rgba, 2.5))
            zero_end = o + 1.25 * r * ref
            seg = np.linspace(0.0, 1.0, 9)
            for i in range(0, 8, 2):  # the zero direction, dashed
                ov.lines.append(
                    (o + seg[i] * (zero_end - o), o + seg[i + 1] * (zero_end - o), (*ANGLE_RGB, 0.7), 1.5)
                )
            sym = dof_symbol(model, k)
            mid = o + 1.3 * r * (np.cos(0.5 * wrapped) * ref + np.sin(0.5 * wrapped) * side)
            ov.labels.append((f"{sym} = {num(theta, 2)} ({math.degrees(theta):.0f}°)", mid, rgba))
            ov.arcs.append(Arc(sym, o.copy(), a.copy(), ref, wrapped, pts))
    if ui.show_error and ctx.goal.kind in (GoalKind.POSITION, GoalKind.POSE):
        g = ctx.target
        e = g - p
        ov.error = (p.copy(), g.copy())
        rgba = (*ERROR_RGB, 1.0)
        if float(np.linalg.norm(e)) < 1e-4 * s:  # met: one quiet label instead of a pile at p
            ov.labels.append(("e = 0 (the goal is met)", p, rgba))
        else:
            _arrow(ov, p, g, rgba, normal)
            ov.labels.append(("p", p, rgba))
            ov.labels.append(("g", g, rgba))
            ov.labels.append(
                (f"e = {vec(e, 2)}, |e| = {num(float(np.linalg.norm(e)), 3)}", 0.5 * (p + g), rgba)
            )
    if ui.show_jacobian_columns:
        J = site_jacobian(model, kin, site)[:3]
        movers = [k for k in range(model.nq) if np.linalg.norm(J[:, k]) > 1e-12]
        longest = max((float(np.linalg.norm(J[:, k])) for k in movers), default=0.0)
        if longest > 0:
            scale = COLUMN_LENGTH * s / longest
            for n_col, k in enumerate(movers[:12]):
                v = J[:, k]
                rgba = (*COLUMN_RGBS[n_col % len(COLUMN_RGBS)], 1.0)
                tip = p + scale * v
                _arrow(ov, p, tip, rgba, normal)
                sym = dof_symbol(model, k)
                ov.labels.append((f"∂p/∂{sym}", tip, rgba))
                ov.columns.append(Column(sym, p.copy(), v.copy(), scale))
            ov.legend.append((f"arrows at the tip: ∂p/∂θᵢ × {num(scale, 3)}", (0.75, 0.75, 0.75, 1.0)))
    return ov
