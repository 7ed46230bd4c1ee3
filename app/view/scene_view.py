"""State → 3D draw list: the robot's meshes or its skeleton, targets, ghosts, frames, overlays.

A robot opened from a URDF with visuals (:attr:`ikcore.io.scene.Scene.visuals`) is drawn with
its meshes and primitives (:func:`robot_meshes`), each placed by its link's frame; a link whose
mesh is missing or unreadable falls back to the skeleton, and :func:`mesh_note` is the UI line
saying which. Without visuals, or with the skeleton toggle on (key K), links are capsules between
joint centres (a body's joint to each child's joint, and to its sites when it has no children)
and joints are drawn by kind: pin → a disc along its axis, ball → a sphere, prism → a sleeve
along its axis spanning the current extension. Sizes scale with the model. The lecture's
overlays (arcs, lengths, the error, J's columns) are :mod:`app.view.lecture_overlay`.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from app.base.model_scale import model_scale
from app.base.palette import DARK, Palette, palette_for
from app.base.state import AppState
from app.render.draw_list import SceneDrawList
from app.view.lecture_overlay import lecture_overlay
from app.view.overlays import Ghost, Overlay
from ikcore import JointKind, Kinematics, Model, center_of_mass, forward_kinematics, site_transforms
from ikcore.io.meshes import LoadedVisuals, MeshData, load_visuals
from ikcore.problem import GoalKind, Status

F32 = NDArray[np.float32]

GHOST_MESH_TRIANGLES = 10_000
"""ghosts (other solutions, raced solvers) are drawn with the robot's meshes, translucent and
simplified to :data:`GHOST_TRIANGLE_BUDGET`, while its meshes have at most this many triangles;
heavier robots' ghosts are skeletons (clustered that far, their meshes would be blobs)."""


VIEW_TRIANGLE_BUDGET = 20_000
"""triangles a robot's meshes keep in the 3D view (each drawn instance counts): heavier robots
are simplified at load to it (:func:`ikcore.io.meshes.load_visuals`: vertex clustering, each
file's share in proportion). On llvmpipe a triangle costs about 0.2-0.4 µs of the frame: the
gallery's Talos (159,380 triangles in its files, 120,322 at the loader's default budget) drew
its meshes in 25-57 ms, at 30,000 in 8-14 ms; 20,000 (20,216 drawn) saved another 2.5 ms of
CPU a drag frame (30,000 / 20,000 / 15,000 in paired blocks of one run at load ~6: 32.4 / 29.9
/ 28.7 ms) and looks the same at the desk layout's size (a close-up shows a few more facets at
the neck); at 15,000 its chest turns coarse. Robots under it (the Panda's 7,068, UR5, Solo,
SO-101) are drawn as loaded."""
GHOST_TRIANGLE_BUDGET = 800
"""triangles one mesh ghost keeps: a robot's meshes are simplified again for its ghosts
(:func:`ikcore.io.meshes.load_visuals` with this budget: vertex clustering, each file's share
in proportion). A ghost is translucent and mostly behind or inside the opaque arm, so a third
of the Panda's 2,364 collision triangles looks the same there, and on a software renderer every
triangle costs: six Panda ghosts drew 14,200 triangles, now 4,700."""


def robot_meshes(state: AppState, budget: int | None = None) -> LoadedVisuals | None:
    """The loaded visuals of the state's robot within ``budget`` triangles in all (default
    :data:`VIEW_TRIANGLE_BUDGET`; cached per scene and budget), or None when it has none."""
    sc = state.scene
    if sc is None or sc.visuals is None or not sc.visuals.shapes:
        return None
    return load_visuals(sc.visuals, budget=VIEW_TRIANGLE_BUDGET if budget is None else budget)


def mesh_note(state: AppState) -> str:
    """One line naming the links drawn as capsules because their mesh is missing or unreadable
    ("" when every mesh loaded, or the robot has no visuals)."""
    lv = robot_meshes(state)
    return lv.note if lv is not None else ""


@dataclass
class _Parts:
    caps: list = field(default_factory=list)
    cap_r: list = field(default_factory=list)
    cap_c: list = field(default_factory=list)
    sph: list = field(default_factory=list)
    sph_r: list = field(default_factory=list)
    sph_c: list = field(default_factory=list)
    mesh_reg: dict = field(default_factory=dict)
    """MeshData -> its index in the draw list's meshes."""
    cyl: list = field(default_factory=list)
    cyl_ax: list = field(default_factory=list)
    cyl_r: list = field(default_factory=list)
    cyl_h: list = field(default_factory=list)
    cyl_c: list = field(default_factory=list)
    lines: list = field(default_factory=list)
    line_c: list = field(default_factory=list)
    line_w: list = field(default_factory=list)
    line_top: list = field(default_factory=list)
    line_chunks: list = field(default_factory=list)
    """finished runs of lines as arrays (segments (K, 2, 3), rgba (K, 4), width (K,), on top (K,)),
    in drawing order; :meth:`line` appends to the lists, :meth:`segments` adds a whole run."""
    mesh_chunks: list = field(default_factory=list)
    """mesh instances as arrays (index (M,), transform (M, 4, 4), rgba (M, 4), vertex colours (M,))."""

    def line(
        self, a: np.ndarray, b: np.ndarray, rgba: tuple, width: float = 2.0, on_top: bool = False
    ) -> None:
        self.lines.append((a, b))
        self.line_c.append(rgba)
        self.line_w.append(width)
        self.line_top.append(on_top)

    def _flush_lines(self) -> None:
        if self.lines:
            n = len(self.lines)
            self.line_chunks.append(
                (
                    np.asarray(self.lines, dtype=np.float32).reshape(n, 2, 3),
                    np.asarray(self.line_c, dtype=np.float32).reshape(n, 4),
                    np.asarray(self.line_w, dtype=np.float32).reshape(n),
                    np.asarray(self.line_top, dtype=bool).reshape(n),
                )
            )
            self.lines, self.line_c, self.line_w, self.line_top = [], [], [], []

    def segments(self, seg: np.ndarray, rgba: tuple, width: float, on_top: bool) -> None:
        """A run of segments ``seg`` (K, 2, 3) in one colour and width (one array, not K calls)."""
        seg = np.asarray(seg, dtype=np.float32).reshape(-1, 2, 3)
        if not len(seg):
            return
        self._flush_lines()  # keep the drawing order
        k = len(seg)
        self.line_chunks.append(
            (
                seg,
                np.broadcast_to(np.asarray(rgba, dtype=np.float32), (k, 4)),
                np.full(k, width, dtype=np.float32),
                np.full(k, bool(on_top)),
            )
        )

    def line_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every line so far: segments (L, 2, 3), rgba (L, 4), width (L,), on top (L,)."""
        self._flush_lines()
        if not self.line_chunks:
            z = np.zeros(0, dtype=np.float32)
            return z.reshape(0, 2, 3), z.reshape(0, 4), z, np.zeros(0, dtype=bool)
        return tuple(np.concatenate(c) for c in zip(*self.line_chunks, strict=True))  # type: ignore[return-value]

    def mesh_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every mesh instance: index (M,), transform (M, 4, 4), rgba (M, 4), vertex colours (M,)."""
        if not self.mesh_chunks:
            return (
                np.zeros(0, dtype=np.int32),
                np.zeros((0, 4, 4), np.float32),
                np.zeros((0, 4), np.float32),
                np.zeros(0, np.float32),
            )
        idx, T, c, v = (np.concatenate(x) for x in zip(*self.mesh_chunks, strict=True))
        return idx.astype(np.int32), T.astype(np.float32), c.astype(np.float32), v.astype(np.float32)


@dataclass(frozen=True, eq=False)
class _Placed:
    """What :func:`_meshes` needs of one robot's visuals for one model, prepared once (the arrays
    are read-only views shared by every frame)."""

    bodies: NDArray[np.intp]
    """(P,) the body each drawn part hangs on."""
    T_link_mesh: NDArray[np.float64]
    """(P, 4, 4) each part's placement in its link's frame."""
    meshes: tuple[MeshData, ...]
    """the distinct meshes, in first-use order."""
    mesh_of: NDArray[np.intp]
    """(P,) each part's index into :attr:`meshes`."""
    parts: tuple
    """the drawn parts (:class:`ikcore.io.meshes.LinkMesh`)."""
    failed: frozenset[int]
    """bodies whose mesh failed to load (drawn as the skeleton instead)."""
    colours: dict = field(default_factory=dict)
    """(alpha, palette) -> (rgba (P, 4), vertex colours (P,)) of the untinted parts."""


_PLACED: dict[tuple[int, int], tuple[LoadedVisuals, Model, _Placed]] = {}
"""per (visuals, model) identity: the prepared parts (the pair is kept alive with them, so an
id is never reused while its entry stays; a few entries: one per scene and budget shown)."""


def _placed(model: Model, lv: LoadedVisuals) -> _Placed:
    key = (id(lv), id(model))
    hit = _PLACED.get(key)
    if hit is not None and hit[0] is lv and hit[1] is model:
        return hit[2]
    index = {n: i for i, n in enumerate(model.body_names)}
    keep = [(index[p.link], p) for p in lv.parts if p.link in index]
    meshes = tuple(dict.fromkeys(p.mesh for _, p in keep))
    at = {m: i for i, m in enumerate(meshes)}
    placed = _Placed(
        bodies=np.array([b for b, _ in keep], dtype=np.intp),
        T_link_mesh=np.stack([p.T_link_mesh for _, p in keep]) if keep else np.zeros((0, 4, 4)),
        meshes=meshes,
        mesh_of=np.array([at[p.mesh] for _, p in keep], dtype=np.intp),
        parts=tuple(p for _, p in keep),
        failed=frozenset(index[n] for n in lv.failed if n in index),
    )
    if len(_PLACED) >= 16:
        _PLACED.pop(next(iter(_PLACED)))
    _PLACED[key] = (lv, model, placed)
    return placed


def _meshes(
    parts: _Parts,
    model: Model,
    kin: Kinematics,
    lv: LoadedVisuals,
    alpha: float = 1.0,
    tint: tuple | None = None,
    pal: Palette = DARK,
) -> set[int]:
    """The robot's visual meshes at one configuration; returns the bodies that need the skeleton
    instead (their mesh failed to load)."""
    pl = _placed(model, lv)
    n = len(pl.bodies)
    if n:
        T = np.matmul(kin.T_world_body[pl.bodies], pl.T_link_mesh)
        reg = parts.mesh_reg
        local = np.array([reg.setdefault(m, len(reg)) for m in pl.meshes], dtype=np.intp)
        idx = local[pl.mesh_of]
        if tint is not None:
            rgba = np.empty((n, 4))
            rgba[:, :3], rgba[:, 3] = tint[:3], alpha
            vcol = np.zeros(n)
        else:
            key = (alpha, pal)
            if key not in pl.colours:
                pl.colours[key] = _part_colours(pl.parts, alpha, pal)
            rgba, vcol = pl.colours[key]
        parts.mesh_chunks.append((idx, T, rgba, vcol))
    return set(pl.failed)


def _part_colours(parts: tuple, alpha: float, pal: Palette) -> tuple[np.ndarray, np.ndarray]:
    """(rgba (P, 4), vertex colours (P,)) of untinted mesh parts: the URDF material, else the
    mesh's own vertex colours (white × colours), else the palette's link colour."""
    rgba, vcol = [], []
    for p in parts:
        mesh: MeshData = p.mesh
        if p.rgba is not None:
            rgba.append((*p.rgba[:3], alpha * p.rgba[3]))
            vcol.append(0.0)
        elif mesh.colors is not None:
            rgba.append((1.0, 1.0, 1.0, alpha))
            vcol.append(1.0)
        else:
            rgba.append((*pal.link[:3], alpha))
            vcol.append(0.0)
    return np.array(rgba), np.array(vcol)


def _drawn_meshes(state: AppState) -> LoadedVisuals | None:
    """The visuals the 3D view draws the robot with, or None when it draws the skeleton (the
    skeleton toggle, no visuals, or none of its meshes loaded)."""
    lv = None if state.ui.skeleton else robot_meshes(state)
    return lv if lv is not None and lv.parts else None


def figure_spheres(state: AppState, kin: Kinematics) -> tuple[np.ndarray, np.ndarray]:
    """Bounding spheres of the primitives the 3D view draws for the figure at the pose ``kin``:
    ``(centres (N, 3), radii (N,))`` in metres — the skeleton's capsule ends, joint glyphs and
    site markers (of every body when it is drawn as a skeleton, else of those whose mesh failed)
    and the targets' markers, made by the code that draws them (:func:`_arm`, :func:`_targets`),
    so the camera's framing (:mod:`app.view.framing`) sees their size, not only their centres."""
    model = state.model
    parts = _Parts()
    pal = palette_for(state.ui.present)
    lv = _drawn_meshes(state)
    _arm(parts, model, kin, pal=pal, bodies=None if lv is None else set(_placed(model, lv).failed))
    _targets(parts, state, pal)
    ends = [p for ab in parts.caps for p in ab]
    centres = np.array([*ends, *parts.sph, *parts.cyl], dtype=np.float64).reshape(-1, 3)
    cyl = np.hypot(np.asarray(parts.cyl_r, dtype=float), np.asarray(parts.cyl_h, dtype=float))
    radii = np.concatenate(
        [np.repeat(np.asarray(parts.cap_r, dtype=float), 2), np.asarray(parts.sph_r, float), cyl]
    )
    return centres, radii


def _arm(
    parts: _Parts,
    model: Model,
    kin: Kinematics,
    alpha: float = 1.0,
    tint: tuple | None = None,
    pal: Palette = DARK,
    bodies: set[int] | None = None,
    sites: bool = True,
) -> None:
    """Capsules and joint glyphs of one configuration (of ``bodies`` only, when given: the links
    whose mesh failed), and the site markers of an opaque arm."""
    s = model_scale(model)
    r_link = 0.045 * s
    F = kin.T_world_frame
    origins = F[:, :3, 3]
    link_rgba = (*tint, alpha) if tint else (*pal.link[:3], alpha)
    site_T = site_transforms(model, kin) if model.ns else np.zeros((0, 4, 4))
    for b in range(model.nb):
        if bodies is not None and b not in bodies:
            continue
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
    if alpha >= 1.0 and sites:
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
    extra_lines: np.ndarray | list[tuple[np.ndarray, np.ndarray]] | None = None,
    view_rect: tuple[int, int, int, int] | None = None,
    trails: list[tuple[np.ndarray, tuple[float, float, float], int | None]] | None = None,
) -> SceneDrawList:
    """Everything the 3D view shows for ``state``: the arm, its targets, optional ghost poses
    (alternative solutions or raced solvers, translucent, each in its own colour: the
    ghost's ``rgb`` or the palette's ghost colours in turn; a :class:`~app.view.overlays.Ghost` outside the
    joint limits red, fainter and dashed), trails ((k, 3) points, colour, marked iterate) of
    raced solvers' end effectors, frames, the centre of mass, the workspace overlay (translucent
    region, outline, shell points) and extra overlay lines (e.g. the manipulability ellipsoid)."""
    model = state.model
    kin = forward_kinematics(model, state.q)
    parts = _Parts()
    pal = palette_for(state.ui.present)
    lv = _drawn_meshes(state)
    if lv is None:
        _arm(parts, model, kin, pal=pal)
    else:
        _arm(parts, model, kin, pal=pal, bodies=_meshes(parts, model, kin, lv, pal=pal))
    ghost_lv = None
    if lv is not None and lv.triangles <= GHOST_MESH_TRIANGLES and ghosts:
        ghost_lv = robot_meshes(state, GHOST_TRIANGLE_BUDGET)
    for k, gh in enumerate(ghosts or []):
        g = gh if isinstance(gh, Ghost) else Ghost(np.asarray(gh))
        gkin = forward_kinematics(model, g.q)
        if g.limits_ok:
            tint = g.rgb if g.rgb is not None else pal.ghosts[k % len(pal.ghosts)]
            if ghost_lv is not None:
                fallback = _meshes(parts, model, gkin, ghost_lv, alpha=pal.ghost_alpha, tint=tint, pal=pal)
                _arm(parts, model, gkin, alpha=pal.ghost_alpha, tint=tint, pal=pal, bodies=fallback)
            else:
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
        parts.segments(workspace.segments(), outline, 1.5, False)
    if extra_lines is not None and len(extra_lines):
        parts.segments(np.asarray(extra_lines, dtype=np.float32), pal.ellipsoid, 2.0, True)
    lecture = lecture_overlay(state)
    for a, b, rgba, width in lecture.lines if lecture is not None else ():
        parts.line(a, b, rgba, width, True)
    s = model_scale(model)
    seg, seg_c, seg_w, seg_top = parts.line_arrays()
    mesh_idx, mesh_T, mesh_c, mesh_v = parts.mesh_arrays()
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
        line_segments=seg,
        line_rgba=seg_c,
        line_width=seg_w * np.float32(pal.line_scale),
        line_on_top=seg_top,
        tri_vertices=np.asarray(tri_v, np.float32),
        tri_rgba=np.asarray(tri_c, np.float32),
        meshes=tuple(parts.mesh_reg),
        mesh_index=mesh_idx,
        mesh_transform=mesh_T,
        mesh_rgba=mesh_c,
        mesh_vertex_colors=mesh_v,
        view_rect=view_rect,
        grid_plane="xz" if model.planar else "xy",
        grid_spacing=float(10 ** np.floor(np.log10(max(s, 1e-3) / 2))),
        axes_length=0.3 * s,
        background=pal.background,
        grid_minor_rgba=pal.grid_minor,
        grid_major_rgba=pal.grid_major,
    )
