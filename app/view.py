"""State → 3D draw list: links as capsules, joints by kind, targets, ghosts, frames, overlays.

Links are capsules between joint centres (a body's joint to each child's joint, and to its sites
when it has no children). Joints: pin → a disc along its axis, ball → a sphere, prism → a
sleeve along its axis spanning the current extension. Sizes scale with the model.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from app.overlays import Ghost, Overlay
from app.palette import DARK, Palette, palette_for
from app.render.scene import SceneDrawList
from app.state import AppState
from ikcore import JointKind, Kinematics, Model, center_of_mass, forward_kinematics, site_transforms
from ikcore.cache import derived
from ikcore.problem import GoalKind, Status

F32 = NDArray[np.float32]


def model_scale(model: Model) -> float:
    """A characteristic length (m): the rest pose's extent divided by a few, for glyph sizes."""
    return derived(model, "view_scale", lambda: _model_scale(model))


def _model_scale(model: Model) -> float:
    kin = forward_kinematics(model, model.rest)
    pts = kin.T_world_frame[:, :3, 3]
    if model.ns:
        pts = np.concatenate([pts, site_transforms(model, kin)[:, :3, 3]])
    extent = float(np.max(np.linalg.norm(pts - pts.mean(axis=0), axis=1))) if len(pts) > 1 else 1.0
    return max(extent, 0.05)


@dataclass
class _Parts:
    caps: list = field(default_factory=list)
    cap_r: list = field(default_factory=list)
    cap_c: list = field(default_factory=list)
    sph: list = field(default_factory=list)
    sph_r: list = field(default_factory=list)
    sph_c: list = field(default_factory=list)
    cyl: list = field(default_factory=list)
    cyl_ax: list = field(default_factory=list)
    cyl_r: list = field(default_factory=list)
    cyl_h: list = field(default_factory=list)
    cyl_c: list = field(default_factory=list)
    lines: list = field(default_factory=list)
    line_c: list = field(default_factory=list)
    line_w: list = field(default_factory=list)
    line_top: list = field(default_factory=list)

    def line(
        self, a: np.ndarray, b: np.ndarray, rgba: tuple, width: float = 2.0, on_top: bool = False
    ) -> None:
        self.lines.append((a, b))
        self.line_c.append(rgba)
        self.line_w.append(width)
        self.line_top.append(on_top)


def _arm(
    parts: _Parts,
    model: Model,
    kin: Kinematics,
    alpha: float = 1.0,
    tint: tuple | None = None,
    pal: Palette = DARK,
) -> None:
    """Capsules and joint glyphs of one configuration."""
    s = model_scale(model)
    r_link = 0.045 * s
    F = kin.T_world_frame
    origins = F[:, :3, 3]
    link_rgba = (*tint, alpha) if tint else (*pal.link[:3], alpha)
    site_T = site_transforms(model, kin) if model.ns else np.zeros((0, 4, 4))
    for b in range(model.nb):
        if (
            model.parent[b] < 0
            and np.linalg.norm(origins[b]) > 1e-9
            and JointKind(int(model.joint_kind[b])) is not JointKind.FREE
        ):
            # a base post from the world origin to a root joint placed away from it
            parts.caps.append((np.zeros(3), origins[b]))
            parts.cap_r.append(r_link * 1.3)
            parts.cap_c.append((*(tint or pal.base[:3]), alpha))
        ends = [origins[c] for c in model.children[b]]
        if not ends:
            ends = [site_T[i, :3, 3] for i in range(model.ns) if model.site_body[i] == b]
        for e in ends:
            if np.linalg.norm(e - origins[b]) > 1e-9:
                parts.caps.append((origins[b], e))
                parts.cap_r.append(r_link)
                parts.cap_c.append(link_rgba)
        kind = JointKind(int(model.joint_kind[b]))
        joint_rgba = (*(tint or pal.joint[:3]), alpha) if tint else (*pal.joint[:3], alpha)
        if kind is JointKind.REVOLUTE:
            parts.cyl.append(origins[b])
            parts.cyl_ax.append(F[b, :3, 2])
            parts.cyl_r.append(r_link * 1.9)
            parts.cyl_h.append(r_link * 0.9)
            parts.cyl_c.append(joint_rgba)
        elif kind is JointKind.BALL:
            parts.sph.append(origins[b])
            parts.sph_r.append(r_link * 1.7)
            parts.sph_c.append((*(tint or pal.ball[:3]), alpha))
        elif kind is JointKind.PRISMATIC:
            k = int(model.q_start[b])
            ext = float(kin.q[k])
            axis = F[b, :3, 2]
            start = origins[b] - axis * ext
            mid = 0.5 * (start + origins[b])
            parts.cyl.append(mid)
            parts.cyl_ax.append(axis)
            parts.cyl_r.append(r_link * 1.45)
            parts.cyl_h.append(max(abs(ext) * 0.5, r_link * 0.6))
            parts.cyl_c.append((*(tint or pal.sleeve[:3]), alpha * 0.85))
    if alpha >= 1.0:
        for i in range(model.ns):
            parts.sph.append(site_T[i, :3, 3])
            parts.sph_r.append(r_link * 0.9)
            parts.sph_c.append(pal.site)


def _dashed(parts: _Parts, a: np.ndarray, b: np.ndarray, rgba: tuple, dashes: int = 6) -> None:
    """A dashed line from a to b (``dashes`` dashes, each half of its period)."""
    t = np.linspace(0.0, 1.0, 2 * dashes + 1)
    for k in range(0, 2 * dashes, 2):
        parts.line(a + t[k] * (b - a), a + t[k + 1] * (b - a), rgba, 2.0, True)


def _frames(parts: _Parts, model: Model, kin: Kinematics) -> None:
    s = model_scale(model) * 0.18
    frames = list(kin.T_world_body) + (list(site_transforms(model, kin)) if model.ns else [])
    for T in frames:
        o = T[:3, 3]
        for k, rgba in enumerate(((0.95, 0.3, 0.3, 1.0), (0.3, 0.9, 0.35, 1.0), (0.35, 0.55, 1.0, 1.0))):
            parts.line(o, o + T[:3, k] * s, rgba, 2.0, True)


def _targets(parts: _Parts, state: AppState, pal: Palette = DARK) -> None:
    s = model_scale(state.model)
    res = state.result
    unreachable = res is not None and res.status is Status.UNREACHABLE
    for i, g in enumerate(state.goals):
        if g.kind in (GoalKind.LOOP,):
            continue
        if g.kind is GoalKind.ORIENTATION:
            continue
        p = state.target_position(i)
        if unreachable:
            rgba = pal.target_unreachable
        elif i == state.selected_goal or (state.drag is not None and state.drag.goal == i):
            rgba = pal.target_selected
        else:
            rgba = pal.target
        parts.sph.append(p)
        parts.sph_r.append(0.06 * s * pal.marker_scale)
        parts.sph_c.append(rgba)
        if g.kind is GoalKind.POSE:
            T = np.asarray(g.target)
            for k, c in enumerate(((0.95, 0.3, 0.3, 1.0), (0.3, 0.9, 0.35, 1.0), (0.35, 0.55, 1.0, 1.0))):
                parts.line(p, p + T[:3, k] * 0.25 * s, c, 3.0, True)
    if unreachable and res is not None and res.closest_reach is not None:
        c = np.asarray(res.closest_reach, dtype=float)
        parts.sph.append(c)
        parts.sph_r.append(0.045 * s)
        parts.sph_c.append(pal.closest)
        parts.line(c, state.target_position(0), (*pal.closest[:3], 0.9), 2.0, True)


def _trail(parts: _Parts, points: np.ndarray, rgb: tuple, marker: int | None, s: float) -> None:
    """A solver's end-effector path over its iterates: a polyline with a dot per iterate, and a
    bigger dot at iteration ``marker`` (race playback)."""
    for a, b in itertools.pairwise(points):
        parts.line(a, b, (*rgb, 0.95), 3.0, True)
    for p in points:
        parts.sph.append(p)
        parts.sph_r.append(0.012 * s)
        parts.sph_c.append((*rgb, 1.0))
    if marker is not None and len(points):
        parts.sph.append(points[min(marker, len(points) - 1)])
        parts.sph_r.append(0.03 * s)
        parts.sph_c.append((*rgb, 1.0))


def _in_palette(rgba: np.ndarray, pal: Palette) -> np.ndarray:
    """The workspace overlay's per-vertex colours (made with the desk palette's region and
    not-sampled fills) in ``pal``."""
    if pal is DARK or not len(rgba):
        return rgba
    out = np.array(rgba, dtype=np.float32, copy=True)
    for dark, new in ((DARK.region, pal.region), (DARK.not_sampled, pal.not_sampled)):
        out[np.all(np.isclose(rgba, np.float32(dark)), axis=1)] = new
    return out


def build_draw_list(
    state: AppState,
    ghosts: list[np.ndarray | Ghost] | None = None,
    workspace: Overlay | None = None,
    extra_lines: list[tuple[np.ndarray, np.ndarray]] | None = None,
    view_rect: tuple[int, int, int, int] | None = None,
    trails: list[tuple[np.ndarray, tuple[float, float, float], int | None]] | None = None,
) -> SceneDrawList:
    """Everything the 3D view shows for ``state``: the arm, its targets, optional ghost poses
    (alternative solutions or raced solvers, translucent, each in its own colour: the
    ghost's ``rgb`` or the palette's ghost colours in turn; a :class:`~app.overlays.Ghost` outside the
    joint limits red, fainter and dashed), trails ((k, 3) points, colour, marked iterate) of
    raced solvers' end effectors, frames, the centre of mass, the workspace overlay (translucent
    region, outline, shell points) and extra overlay lines (e.g. the manipulability ellipsoid)."""
    model = state.model
    kin = forward_kinematics(model, state.q)
    parts = _Parts()
    pal = palette_for(state.ui.present)
    _arm(parts, model, kin, pal=pal)
    for k, gh in enumerate(ghosts or []):
        g = gh if isinstance(gh, Ghost) else Ghost(np.asarray(gh))
        gkin = forward_kinematics(model, g.q)
        if g.limits_ok:
            tint = g.rgb if g.rgb is not None else pal.ghosts[k % len(pal.ghosts)]
            _arm(parts, model, gkin, alpha=pal.ghost_alpha, tint=tint, pal=pal)
        else:  # outside the joint limits: red, fainter, and a dashed centre line on top
            n0 = len(parts.caps)
            _arm(parts, model, gkin, alpha=pal.ghost_limits_alpha, tint=pal.ghost_limits, pal=pal)
            for a, b in parts.caps[n0:]:
                _dashed(parts, np.asarray(a), np.asarray(b), (*pal.ghost_limits, 0.95))
    for points, rgb, marker in trails or []:
        _trail(parts, points, rgb, marker, model_scale(model))
    _targets(parts, state, pal)
    if state.ui.show_frames:
        _frames(parts, model, kin)
    if state.ui.show_com and model.total_mass > 0:
        c = center_of_mass(model, kin)
        parts.sph.append(c)
        parts.sph_r.append(0.05 * model_scale(model))
        parts.sph_c.append(pal.com)
        ground = c.copy()
        ground[2] = 0.0
        parts.line(c, ground, (*pal.com[:3], 0.8), 1.5, False)

    def arr(xs: list, shape: tuple) -> F32:
        return np.asarray(xs, dtype=np.float32).reshape((-1, *shape))

    tri_v, tri_c = (np.zeros((0, 3), np.float32), np.zeros((0, 4), np.float32))
    if workspace is not None and state.ui.show_workspace:
        tri_v, tri_c = workspace.tri_vertices, _in_palette(workspace.tri_rgba, pal)
        outline = pal.outline if workspace.line_rgba == DARK.outline else workspace.line_rgba
        for a, b in workspace.lines:
            parts.line(a, b, outline, 1.5, False)
    for a, b in extra_lines or []:
        parts.line(a, b, pal.ellipsoid, 2.0, True)
    s = model_scale(model)
    return SceneDrawList(
        capsule_ends=arr(parts.caps, (2, 3)),
        capsule_radius=arr(parts.cap_r, ()),
        capsule_rgba=arr(parts.cap_c, (4,)),
        sphere_centre=arr(parts.sph, (3,)),
        sphere_radius=arr(parts.sph_r, ()),
        sphere_rgba=arr(parts.sph_c, (4,)),
        cylinder_centre=arr(parts.cyl, (3,)),
        cylinder_axis=arr(parts.cyl_ax, (3,)),
        cylinder_radius=arr(parts.cyl_r, ()),
        cylinder_half_length=arr(parts.cyl_h, ()),
        cylinder_rgba=arr(parts.cyl_c, (4,)),
        line_segments=arr(parts.lines, (2, 3)),
        line_rgba=arr(parts.line_c, (4,)),
        line_width=arr(parts.line_w, ()) * np.float32(pal.line_scale),
        line_on_top=np.asarray(parts.line_top, dtype=bool),
        tri_vertices=np.asarray(tri_v, np.float32),
        tri_rgba=np.asarray(tri_c, np.float32),
        view_rect=view_rect,
        grid_plane="xz" if model.planar else "xy",
        grid_spacing=float(10 ** np.floor(np.log10(max(s, 1e-3) / 2))),
        axes_length=0.3 * s,
        background=pal.background,
        grid_minor_rgba=pal.grid_minor,
        grid_major_rgba=pal.grid_major,
    )
