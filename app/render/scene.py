"""3D scene drawing: an instanced moderngl renderer of the draw list.

The app fills a :class:`~app.render.draw_list.SceneDrawList` each frame (numpy arrays, float32,
world metres, sRGB colours with alpha in [0, 1]; :mod:`app.render.draw_list`) and
:class:`SceneRenderer` draws it with one instanced call per primitive kind and pass. GPU buffers are persistent and grow-only; programs, meshes and vertex
arrays are created once in the constructor.

The passes are described in :class:`SceneRenderer`. (One concept, kept whole at ~630 lines: the
renderer's passes share its buffers, programs and per-frame instance rows.)
"""

from __future__ import annotations

import time

import moderngl
import numpy as np
from numpy.typing import ArrayLike

from app.base.camera import OrbitCamera
from app.render.draw_list import F32, SceneDrawList
from app.render.gpu import GEOM_COLS, GPU_MESHES_KEPT, GpuMesh, GrowBuffer
from app.render.meshes import (
    LINE_QUAD,
    GridGeometry,
    capsule_mesh,
    cylinder_mesh,
    grid_geometry,
    sphere_mesh,
)
from app.render.shaders import load_program
from app.render.target import SceneTarget
from ikcore.io.meshes import MeshData

GHOST_ALPHA = 0.999
"""Instances with alpha below this are drawn in the blended ghost pass."""
GHOST_CAPSULE = (12, 3)
GHOST_SPHERE = (12, 6)
GHOST_CYLINDER = (16,)
"""Tessellation of the ghost pass's unit capsule (segments, rings per cap), sphere (segments,
rings) and cylinder (segments): 144, 120 and 64 triangles instead of the opaque pass's 400, 360
and 96. A ghost is translucent and mostly behind or inside the opaque arm, and on a software
renderer every triangle costs (set-up and binning on the calling thread): the Panda's skeleton
ghosts (6 ghosts, 110 instances) drew 27,000 triangles, now 11,000."""
LOD_MAX_ERROR_PX = 0.3
"""An opaque capsule, sphere or cylinder is drawn with the ghost pass's coarser unit mesh when
its silhouette would move by at most this many pixels: a polygon of angular step ``a`` around a
circle of ``r`` pixels lies within ``r (1 − cos(a / 2))`` of it, so the coarse capsule and sphere
(30° steps) serve radii up to ~8.8 px and the cylinder (22.5°) up to ~15.6 px
(:func:`coarse_radius_px`). The humanoid's 19 capsules are ~7-8 px at 1280×720: its opaque
primitives went from 15,544 to ~9,000 triangles, each of which llvmpipe sets up and bins on the
calling thread. ``SceneRenderer.lod = False`` draws every opaque one fine (for comparison)."""


def coarse_radius_px(kind: str) -> float:
    """The largest on-screen radius (px) at which an opaque ``kind`` is drawn coarse: where the
    coarse unit mesh's largest angular step ``a`` keeps ``r (1 − cos(a / 2)) ≤``
    :data:`LOD_MAX_ERROR_PX` (the sagitta of a chord of the silhouette circle)."""
    if kind == "capsule":
        seg, rings = GHOST_CAPSULE
        step = max(2 * np.pi / seg, (np.pi / 2) / rings)
    elif kind == "sphere":
        seg, rings = GHOST_SPHERE
        step = max(2 * np.pi / seg, np.pi / rings)
    else:
        step = 2 * np.pi / GHOST_CYLINDER[0]
    return float(LOD_MAX_ERROR_PX / (1.0 - np.cos(step / 2)))


def radius_px(rows: F32, view: np.ndarray, proj: np.ndarray, h: int, orthographic: bool) -> np.ndarray:
    """(N,) the largest on-screen radius (px) of primitives ``rows`` (N, 11: p0, p1, radius, ...):
    the radius seen at the nearest depth any of its points can have (nearer end less the
    radius), so never an underestimate; ``inf`` for one reaching the eye's plane."""
    r = rows[:, 6].astype(np.float64)
    scale = float(proj[1, 1]) * h / 2.0
    if orthographic:
        return r * scale
    z = view[2, :3].astype(np.float64)
    d0 = -(rows[:, 0:3].astype(np.float64) @ z + float(view[2, 3]))
    d1 = -(rows[:, 3:6].astype(np.float64) @ z + float(view[2, 3]))
    depth = np.minimum(d0, d1) - r
    out = np.full(len(rows), np.inf)
    ok = depth > 1e-6
    out[ok] = r[ok] * scale / depth[ok]
    return out


# ------------------------------------------------------------------------------------------
def _mat(m: np.ndarray) -> bytes:
    """Row-major numpy (4, 4) -> column-major bytes for a GLSL mat4 uniform."""
    return np.ascontiguousarray(np.asarray(m, dtype=np.float32).T).tobytes()


def _vec(v: ArrayLike) -> tuple[float, ...]:
    return tuple(float(x) for x in np.ravel(v))


def _smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


class _Program:
    """A program plus a tolerant uniform setter (uniforms the compiler removed are ignored)."""

    def __init__(self, ctx: moderngl.Context, name: str, **kw: str) -> None:
        self.prog = load_program(ctx, name, **kw)
        self._names = set(self.prog)

    def set(self, name: str, value: object) -> None:
        if name not in self._names:
            return
        u = self.prog[name]
        if isinstance(value, bytes):
            u.write(value)  # type: ignore[union-attr]
        else:
            u.value = value  # type: ignore[union-attr]


_MESH_FMT = ("3f 3f 1f", "in_offset", "in_normal", "in_end")
_INST_FMT = ("3f 3f 1f 4f/i", "i_p0", "i_p1", "i_radius", "i_color")
_LINE_FMT = ("3f 3f 4f 1f 2f/i", "i_p0", "i_p1", "i_color", "i_width", "i_alpha")
_LINE_COLS = 13
AXIS_COLORS = ((0.91, 0.33, 0.33, 1.0), (0.45, 0.80, 0.36, 1.0), (0.36, 0.56, 0.96, 1.0))
"""World axes x, y, z (sRGB)."""


class SceneRenderer:
    """Draws a :class:`SceneDrawList` with instancing.

    Creates its programs, unit meshes, vertex arrays and grow-only buffers once; per frame it
    only uploads instance data and issues draw calls. Call :meth:`release` when done.

    Passes (see :class:`~app.render.target.SceneTarget` for the buffers):

    1. MSAA buffer (or the single-sample buffer when ``msaa == 0``), restricted to a scissor
       rectangle around the meshes' projected bounds: clear, opaque meshes (depth test +
       write, back-face culling), then ghost meshes (alpha < 1; blended, no depth write).
    2. With MSAA: the rectangle is resolved into the single-sample buffer (colour = sample
       mean, depth = sample 0).
    3. Single-sample: grid and depth-tested lines incl. world axes, translucent triangles (all
       blended, depth test, no depth write), then on-top lines without depth test.
    """

    KINDS = ("capsule", "sphere", "cylinder")

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self._mesh = _Program(ctx, "mesh")
        self._geom = _Program(ctx, "mesh_geom", fragment="mesh")
        self._gpu: dict[MeshData, GpuMesh] = {}
        self._line = _Program(ctx, "line")
        self._tri = _Program(ctx, "tri")
        self._owned: list = []

        meshes = {
            "opaque": {"capsule": capsule_mesh(), "sphere": sphere_mesh(), "cylinder": cylinder_mesh()},
            "ghost": {
                "capsule": capsule_mesh(*GHOST_CAPSULE),
                "sphere": sphere_mesh(*GHOST_SPHERE),
                "cylinder": cylinder_mesh(*GHOST_CYLINDER),
            },
        }
        self._vaos: dict[tuple[str, str], moderngl.VertexArray] = {}
        self._inst: dict[tuple[str, str], GrowBuffer] = {}
        self._unit_triangles: dict[tuple[str, str], int] = {}
        for pass_, kinds in meshes.items():
            for kind, mesh in kinds.items():
                vbo = ctx.buffer(mesh.vertices.tobytes())
                ibo = ctx.buffer(mesh.indices.tobytes())
                self._owned += [vbo, ibo]
                # the ghost pass's coarse unit mesh also draws small opaque instances ("coarse")
                for p in (pass_, "coarse") if pass_ == "ghost" else (pass_,):
                    self._unit_triangles[kind, p] = len(mesh.indices)
                    inst = GrowBuffer(ctx, 64 * 44)
                    self._inst[kind, p] = inst
                    self._vaos[kind, p] = ctx.vertex_array(
                        self._mesh.prog,
                        [(vbo, *_MESH_FMT), (inst.buffer, *_INST_FMT)],
                        index_buffer=ibo,
                        index_element_size=4,
                    )
        self.lod = True
        """draw opaque capsules, spheres and cylinders that are small on screen with the coarse
        unit meshes (:data:`LOD_MAX_ERROR_PX`); False = all with the fine ones."""
        self._n: dict[tuple[str, str], int] = {}
        quad = ctx.buffer(LINE_QUAD.tobytes())
        self._owned.append(quad)
        self._line_inst = {k: GrowBuffer(ctx, 256 * 52) for k in ("depth", "top", "grid")}
        self._line_vaos = {
            k: ctx.vertex_array(self._line.prog, [(quad, "2f", "in_corner"), (b.buffer, *_LINE_FMT)])
            for k, b in self._line_inst.items()
        }
        self._tri_buf = GrowBuffer(ctx, 1024 * 28)
        self._tri_vao = ctx.vertex_array(
            self._tri.prog, [(self._tri_buf.buffer, "3f 4f", "in_pos", "in_color")]
        )
        self._grid_key: tuple | None = None
        self._grid_geo: GridGeometry | None = None
        self._grid_rows_key: tuple | None = None
        self._grid_rows_cache: F32 | None = None
        """the last frame's grid rows and what they depend on (the camera does not move
        while a target is dragged, so the per-segment fade is not evaluated again)."""
        self._counts: dict[str, int] = {}
        self._mesh_rect_px: tuple[int, int, int, int] | None = None
        self.profile_passes = False
        """when True, :meth:`render` waits for the GPU (``ctx.finish``) after each pass and records
        the wall time of each in :attr:`last_pass_ms` (a profile: the waits cost time themselves)."""
        self.last_pass_ms: dict[str, float] = {}
        self._t_mark = 0.0

    def _mark(self, name: str) -> None:
        """End of pass ``name`` when profiling (see :attr:`profile_passes`)."""
        if not self.profile_passes:
            return
        self.ctx.finish()
        t = time.perf_counter()
        self.last_pass_ms[name] = self.last_pass_ms.get(name, 0.0) + (t - self._t_mark) * 1e3
        self._t_mark = t

    # ----------------------------------------------------------------------------- packing
    @staticmethod
    def _instances(scene: SceneDrawList, kind: str) -> F32:
        """(N, 11) rows p0, p1, radius, rgba."""
        if kind == "capsule":
            e = np.asarray(scene.capsule_ends, dtype=np.float32).reshape(-1, 6)
            r, c = scene.capsule_radius, scene.capsule_rgba
        elif kind == "sphere":
            p = np.asarray(scene.sphere_centre, dtype=np.float32).reshape(-1, 3)
            e = np.concatenate([p, p], axis=1)
            r, c = scene.sphere_radius, scene.sphere_rgba
        else:
            ctr = np.asarray(scene.cylinder_centre, dtype=np.float32).reshape(-1, 3)
            ax = np.asarray(scene.cylinder_axis, dtype=np.float32).reshape(-1, 3)
            hl = np.asarray(scene.cylinder_half_length, dtype=np.float32).reshape(-1, 1)
            e = np.concatenate([ctr - ax * hl, ctr + ax * hl], axis=1)
            r, c = scene.cylinder_radius, scene.cylinder_rgba
        r = np.asarray(r, dtype=np.float32).reshape(-1, 1)
        c = np.asarray(c, dtype=np.float32).reshape(-1, 4)
        return np.concatenate([e, r, c], axis=1)

    def _geom_instances(self, scene: SceneDrawList) -> tuple[list[tuple[GpuMesh, str, bool, F32]], F32]:
        """The mesh draws of ``scene`` — ``(gpu mesh, pass, mirrored, rows (N, 26))`` grouped by
        mesh, pass and handedness — and (M, 11) bounding-sphere rows (centre, centre, radius, 0…)
        for the scissor rectangle. Uploads meshes not yet on the GPU."""
        n = len(scene.mesh_index)
        if n == 0:
            return [], np.zeros((0, 11), dtype=np.float32)
        gpu = []
        for m in scene.meshes:
            g = self._gpu.get(m)
            if g is None:
                g = self._gpu[m] = GpuMesh(self.ctx, self._geom.prog, m)
            gpu.append(g)
        if len(self._gpu) > GPU_MESHES_KEPT:  # free meshes of scenes no longer shown
            keep = set(scene.meshes)
            for m in [m for m in self._gpu if m not in keep]:
                self._gpu.pop(m).release()
        idx = np.asarray(scene.mesh_index, dtype=np.int64).reshape(-1)
        T = np.asarray(scene.mesh_transform, dtype=np.float64).reshape(-1, 4, 4)
        A = T[:, :3, :3]
        det = np.linalg.det(A)
        normal_m = np.linalg.inv(np.where(np.abs(det)[:, None, None] > 1e-18, A, np.eye(3))).transpose(
            0, 2, 1
        )
        rgba = np.asarray(scene.mesh_rgba, dtype=np.float32).reshape(-1, 4)
        rows = np.empty((n, GEOM_COLS), dtype=np.float32)
        rows[:, 0:12] = T[:, :3, :].reshape(n, 12)
        rows[:, 12:21] = normal_m.reshape(n, 9)
        rows[:, 21:25] = rgba
        rows[:, 25] = np.asarray(scene.mesh_vertex_colors, dtype=np.float32).reshape(-1)
        centre = np.array([g.centre for g in gpu], dtype=np.float64)[idx]
        radius = np.array([g.radius for g in gpu])[idx] * np.linalg.norm(A, axis=1).max(axis=1)
        world = np.einsum("nij,nj->ni", A, centre) + T[:, :3, 3]
        bounds = np.zeros((n, 11), dtype=np.float32)
        bounds[:, 0:3] = world
        bounds[:, 3:6] = world
        bounds[:, 6] = radius
        ghost = rgba[:, 3] < GHOST_ALPHA
        mirrored = det < 0
        # one draw per (pass, mesh, handedness), in that order, its rows in drawing order
        key = (ghost.astype(np.int64) * len(gpu) + idx) * 2 + mirrored
        order = np.argsort(key, kind="stable")
        draws = []
        for group in np.split(order, np.flatnonzero(np.diff(key[order])) + 1):
            k = int(key[group[0]])
            draws.append(
                (
                    gpu[(k // 2) % len(gpu)],
                    "ghost" if k // 2 >= len(gpu) else "opaque",
                    bool(k % 2),
                    rows[group],
                )
            )
        return draws, bounds

    def _draw_geom(self, draws: list[tuple[GpuMesh, str, bool, F32]], pass_: str) -> None:
        for g, p, mirrored, rows in draws:
            if p != pass_:
                continue
            if mirrored:  # a mirroring transform turns counter-clockwise triangles clockwise
                self.ctx.front_face = "cw"
            g.draw((p, mirrored), rows)
            if mirrored:
                self.ctx.front_face = "ccw"

    @staticmethod
    def _lines(scene: SceneDrawList) -> tuple[F32, F32]:
        """(K, 13) line instance rows: depth-tested (incl. world axes) and on-top."""
        seg = np.asarray(scene.line_segments, dtype=np.float32).reshape(-1, 6)
        rows = np.ones((len(seg), _LINE_COLS), dtype=np.float32)
        rows[:, :6] = seg
        rows[:, 6:10] = np.asarray(scene.line_rgba, dtype=np.float32).reshape(-1, 4)
        rows[:, 10] = np.asarray(scene.line_width, dtype=np.float32).reshape(-1)
        top = np.asarray(scene.line_on_top, dtype=bool).reshape(-1)
        depth, on_top = rows[~top], rows[top]
        if scene.show_axes:
            axes = np.ones((3, _LINE_COLS), dtype=np.float32)
            axes[:, :6] = 0.0
            for k in range(3):
                axes[k, 3 + k] = float(scene.axes_length)
                axes[k, 6:10] = AXIS_COLORS[k]
            axes[:, 10] = 2.5
            depth = np.concatenate([depth, axes])
        return depth, on_top

    def _grid_rows(
        self, scene: SceneDrawList, camera: OrbitCamera, proj: np.ndarray, h: int, aspect: float
    ) -> F32:
        """Visible grid segments as line rows, with the fade evaluated at both end points.

        The fade combines distance from the target's foot point on the plane (minor lines fade
        out sooner than major ones) and line density: a family fades out where neighbouring lines
        would be closer than ~3-8 px on screen. Segments invisible at both ends are dropped.
        """
        k = 2 if scene.grid_plane == "xy" else 1
        foot = np.asarray(camera.target, dtype=np.float64).copy()
        foot[k] = 0.0
        if camera.orthographic:
            radius = 1.3 * camera.ortho_half_height * max(aspect, 1.0)
        else:
            radius = 1.2 * camera.distance
        radius = max(radius, 2.0 * float(scene.grid_spacing))
        extent = float(2.0 ** np.ceil(np.log2(radius)))
        spacing = float(scene.grid_spacing)
        while radius / spacing > 25:
            spacing *= 10.0
        major = 10.0 * spacing
        centre = np.round(foot / major) * major
        key = (scene.grid_plane, spacing, extent, tuple(centre))
        if key != self._grid_key or self._grid_geo is None:
            self._grid_geo = grid_geometry(scene.grid_plane, spacing, centre, extent + major)
            self._grid_key = key
        rows_key = (
            key,
            proj.tobytes(),
            camera.view_matrix().tobytes(),
            bool(camera.orthographic),
            h,
            tuple(scene.grid_major_rgba),
            tuple(scene.grid_minor_rgba),
        )
        if rows_key == self._grid_rows_key and self._grid_rows_cache is not None:
            return self._grid_rows_cache
        g = self._grid_geo
        eye = camera.eye
        _, _, fwd = camera.basis()
        px_scale = float(proj[1, 1]) * h / 2.0
        fade_r = np.where(g.major, radius, 0.6 * radius)
        alphas = []
        for p in (g.p0, g.p1):
            dist = np.linalg.norm(p - foot, axis=1)
            fade = 1.0 - _smoothstep(0.0, 1.0, (dist / fade_r - 0.3) / 0.7)
            if camera.orthographic:
                depth = np.ones(len(p))
                v = np.broadcast_to(fwd, p.shape)
            else:
                rel = p - eye
                depth = np.maximum(rel @ fwd, 1e-6)
                v = rel / np.linalg.norm(rel, axis=1, keepdims=True)
            cos_o = np.einsum("ij,ij->i", g.perp, v)
            spacing_px = g.spacing * px_scale / depth * np.sqrt(np.maximum(1.0 - cos_o**2, 0.0))
            alphas.append(fade * _smoothstep(3.0, 8.0, spacing_px))
        a0, a1 = alphas
        keep = np.maximum(a0, a1) > 1.0 / 255.0
        n = int(keep.sum())
        rows = np.empty((n, _LINE_COLS), dtype=np.float32)
        rows[:, 0:3] = g.p0[keep]
        rows[:, 3:6] = g.p1[keep]
        mk = g.major[keep]
        rows[:, 6:10] = np.where(mk[:, None], scene.grid_major_rgba, scene.grid_minor_rgba)
        rows[:, 10] = np.where(mk, 1.3, 1.0)
        rows[:, 11] = a0[keep]
        rows[:, 12] = a1[keep]
        self._grid_rows_key, self._grid_rows_cache = rows_key, rows
        return rows

    @staticmethod
    def _mesh_rect(
        rows: F32, camera: OrbitCamera, proj: np.ndarray, w: int, h: int
    ) -> tuple[int, int, int, int] | None:
        """Screen rectangle (x, y, w, h; GL bottom-left origin) bounding all mesh instances
        (``rows`` (N, 11): p0, p1, radius, ...) plus a margin; ``None`` if there are none. The
        whole screen if any instance reaches behind the near plane."""
        if len(rows) == 0:
            return None
        pts = np.concatenate([rows[:, 0:3], rows[:, 3:6]]).astype(np.float64)
        rad = np.concatenate([rows[:, 6], rows[:, 6]]).astype(np.float64)
        px, depth = camera.project(pts, w, h)
        near, _ = camera.clip_planes()
        if camera.orthographic:
            r_px = rad * float(proj[1, 1]) * h / 2.0
        else:
            if np.any(depth - rad <= near * 1.5):
                return (0, 0, w, h)
            r_px = rad * float(proj[1, 1]) * h / 2.0 / (depth - rad)
        lo = np.floor((px - r_px[:, None]).min(axis=0)) - 3
        hi = np.ceil((px + r_px[:, None]).max(axis=0)) + 3
        x0, y0 = int(max(lo[0], 0)), int(max(lo[1], 0))
        x1, y1 = int(min(hi[0], w)), int(min(hi[1], h))
        if x1 <= x0 or y1 <= y0:
            return None
        return (x0, h - y1, x1 - x0, y1 - y0)

    # ----------------------------------------------------------------------------- drawing
    def _draw_meshes(self, pass_: str) -> None:
        """The capsules, spheres and cylinders of ``pass_`` ("opaque": the fine and the coarse
        instances; "ghost")."""
        for p in ("opaque", "coarse") if pass_ == "opaque" else (pass_,):
            for kind in self.KINDS:
                n = self._n[kind, p]
                if n:
                    self._vaos[kind, p].render(moderngl.TRIANGLES, instances=n)

    def render(self, scene: SceneDrawList, camera: OrbitCamera, target: SceneTarget) -> None:
        """Draw ``scene`` seen by ``camera`` into ``target`` (already :meth:`~SceneTarget.ensure`-d).

        GL state touched here (blend, depth, cull, masks) is reset to moderngl defaults (all
        disabled, depth and colour masks on) on return.
        """
        if self.profile_passes:
            self.ctx.finish()
            self.last_pass_ms = {}
            self._t_mark = time.perf_counter()
        scene.validate()
        ctx = self.ctx
        assert target.size is not None, "SceneTarget.ensure(size) first"
        w, h = target.size
        view, proj = camera.view_matrix(), camera.projection_matrix(w / h)
        vp = proj @ view
        right, up, forward = camera.basis()
        light = 0.55 * -forward + 0.7 * up - 0.4 * right + np.array([0.0, 0.0, 0.45])
        light /= np.linalg.norm(light)

        for m in (self._mesh, self._geom):
            m.set("u_view", _mat(view))
            m.set("u_proj", _mat(proj))
            m.set("u_light_dir", _vec(light))
            m.set("u_eye", _vec(camera.eye))
            m.set("u_view_dir", _vec(forward))
            m.set("u_ortho", 1.0 if camera.orthographic else 0.0)

        counts: dict[str, int] = {}
        all_rows = []
        for kind in self.KINDS:
            rows = self._instances(scene, kind)
            all_rows.append(rows)
            ghost = rows[:, 10] < GHOST_ALPHA
            opaque = rows[~ghost]
            small = np.zeros(len(opaque), dtype=bool)
            if self.lod and len(opaque):
                small = radius_px(opaque, view, proj, h, camera.orthographic) <= coarse_radius_px(kind)
            for pass_, sel in (("opaque", opaque[~small]), ("coarse", opaque[small]), ("ghost", rows[ghost])):
                self._inst[kind, pass_].upload(sel)
                self._n[kind, pass_] = len(sel)
            counts[f"{kind}_opaque"] = len(opaque)  # (of which coarse:)
            counts[f"{kind}_coarse"] = int(small.sum())
            counts[f"{kind}_ghost"] = self._n[kind, "ghost"]
        counts["prim_triangles"] = sum(self._n[key] * n for key, n in self._unit_triangles.items())
        geom_draws, geom_bounds = self._geom_instances(scene)
        all_rows.append(geom_bounds)
        counts["mesh_opaque"] = sum(len(r) for _, p, _, r in geom_draws if p == "opaque")
        counts["mesh_ghost"] = sum(len(r) for _, p, _, r in geom_draws if p == "ghost")
        counts["mesh_triangles"] = sum(g.triangles * len(r) for g, _, _, r in geom_draws)
        blend = (moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA, moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA)
        fbo = target.fbo
        msaa_fbo = target.msaa_fbo
        view = _gl_rect(scene.view_rect, w, h)
        rect = _intersect(self._mesh_rect(np.concatenate(all_rows), camera, proj, w, h), view)
        self._mesh_rect_px = rect
        self._mark("python")

        # 1. clear; meshes go to the MSAA buffer (only inside `rect`) when enabled
        fbo.use()
        fbo.depth_mask = True
        fbo.clear(*scene.background, scene.background_alpha, depth=1.0)
        if rect is not None:
            mesh_fbo = fbo if msaa_fbo is None else msaa_fbo
            if msaa_fbo is not None:
                msaa_fbo.use()
                msaa_fbo.depth_mask = True
                msaa_fbo.scissor = rect
                msaa_fbo.clear(*scene.background, scene.background_alpha, depth=1.0)
            else:
                fbo.scissor = rect
            ctx.enable_only(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
            ctx.cull_face = "back"
            self._mark("clear")
            self._draw_meshes("opaque")
            self._mark("opaque_prims")
            self._draw_geom(geom_draws, "opaque")
            self._mark("opaque_meshes")
            ctx.enable_only(moderngl.DEPTH_TEST | moderngl.CULL_FACE | moderngl.BLEND)
            ctx.blend_func = blend
            mesh_fbo.depth_mask = False
            self._draw_meshes("ghost")
            self._mark("ghost_prims")
            self._draw_geom(geom_draws, "ghost")
            self._mark("ghost_meshes")
            mesh_fbo.depth_mask = True
            # 2. resolve colour and depth of the rectangle into the single-sample buffer
            if msaa_fbo is not None:
                msaa_fbo.scissor = None
                target.resolve(rect)
                self._mark("resolve")
        fbo.use()
        fbo.scissor = view  # None = the whole frame

        # 3. analytically anti-aliased, blended primitives
        ctx.enable_only(moderngl.DEPTH_TEST | moderngl.BLEND)
        ctx.blend_func = blend
        fbo.depth_mask = False
        depth_lines, top_lines = self._lines(scene)
        ln = self._line
        ln.set("u_view_proj", _mat(vp))
        ln.set("u_viewport", (float(w), float(h)))
        ln.set("u_depth_bias", 2e-4)
        n_grid = 0
        if scene.show_grid:
            rows = self._grid_rows(scene, camera, proj, h, w / h)
            n_grid = len(rows)
            if n_grid:
                self._line_inst["grid"].upload(rows)
                ln.set("u_grid", 1.0)
                self._line_vaos["grid"].render(moderngl.TRIANGLES, vertices=6, instances=n_grid)
        self._mark("grid")
        ln.set("u_grid", 0.0)
        if len(depth_lines):
            self._line_inst["depth"].upload(depth_lines)
            self._line_vaos["depth"].render(moderngl.TRIANGLES, vertices=6, instances=len(depth_lines))
        self._mark("depth_lines")

        ntri = len(scene.tri_vertices)
        if ntri:
            data = np.empty((ntri, 7), dtype=np.float32)
            data[:, :3] = np.asarray(scene.tri_vertices, dtype=np.float32).reshape(-1, 3)
            data[:, 3:] = np.asarray(scene.tri_rgba, dtype=np.float32).reshape(-1, 4)
            self._tri_buf.upload(data)
            self._tri.set("u_view_proj", _mat(vp))
            self._tri_vao.render(moderngl.TRIANGLES, vertices=ntri)
        self._mark("translucent_tris")

        if len(top_lines):
            ctx.enable_only(moderngl.BLEND)
            self._line_inst["top"].upload(top_lines)
            self._line_vaos["top"].render(moderngl.TRIANGLES, vertices=6, instances=len(top_lines))
        self._mark("top_lines")

        fbo.depth_mask = True
        fbo.scissor = None
        ctx.enable_only(moderngl.NOTHING)
        counts.update(
            lines=len(depth_lines), lines_on_top=len(top_lines), triangles=ntri // 3, grid_segments=n_grid
        )
        self._counts = counts

    @property
    def last_mesh_rect(self) -> tuple[int, int, int, int] | None:
        """Screen rectangle (GL origin) the meshes were drawn/resolved in by the last frame."""
        return self._mesh_rect_px

    @property
    def last_counts(self) -> dict[str, int]:
        """Instance/primitive counts drawn by the last :meth:`render` (for tests and stats):
        instances per kind and pass (``capsule_opaque``, of which ``capsule_coarse`` drawn with the
        coarse unit mesh, ``capsule_ghost`` ...), ``prim_triangles`` (the capsules',
        spheres' and cylinders' triangles), ``mesh_triangles`` (the mesh instances'), lines,
        translucent triangles and grid segments."""
        return dict(self._counts)

    def release(self) -> None:
        """Free every GL object this renderer created."""
        for vao in (*self._vaos.values(), *self._line_vaos.values(), self._tri_vao):
            vao.release()
        for b in (*self._inst.values(), *self._line_inst.values(), self._tri_buf):
            b.release()
        for o in self._owned:
            o.release()
        for g in self._gpu.values():
            g.release()
        self._gpu.clear()
        for p in (self._mesh, self._geom, self._line, self._tri):
            p.prog.release()


def _gl_rect(rect: tuple[int, int, int, int] | None, w: int, h: int) -> tuple[int, int, int, int] | None:
    """A top-left-origin (x, y, w, h) rectangle in GL's bottom-left convention, clipped to the frame."""
    if rect is None:
        return None
    x, y, rw, rh = (round(v) for v in rect)
    x0, y0 = max(x, 0), max(y, 0)
    x1, y1 = min(x + rw, w), min(y + rh, h)
    if x1 <= x0 or y1 <= y0:
        return (0, 0, 0, 0)
    return (x0, h - y1, x1 - x0, y1 - y0)


def _intersect(
    a: tuple[int, int, int, int] | None, b: tuple[int, int, int, int] | None
) -> tuple[int, int, int, int] | None:
    """Intersection of two GL rectangles (None = unbounded for ``b``; None result = empty)."""
    if a is None or b is None:
        return a
    x0, y0 = max(a[0], b[0]), max(a[1], b[1])
    x1, y1 = min(a[0] + a[2], b[0] + b[2]), min(a[1] + a[3], b[1] + b[3])
    if x1 <= x0 or y1 <= y0:
        return None
    return (x0, y0, x1 - x0, y1 - y0)
