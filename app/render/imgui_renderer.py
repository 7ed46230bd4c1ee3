"""Dear ImGui renderer for moderngl (imgui-bundle 1.93 / ImGui 1.92 texture protocol).

* Textures: the renderer sets ``io.backend_flags |= RendererHasTextures`` and, every frame,
  walks ``imgui.get_platform_io().textures`` creating / updating / destroying GL textures
  whose status asks for it. A texture's ImGui id is its GL name (``moderngl.Texture.glo``).
  Extra user textures can be shown with ``imgui.image`` after :meth:`register_texture`.
* Geometry: ImGui vertices are 20 bytes (2f position in pixels, 2f uv, 4 unorm bytes colour),
  indices 32-bit. All draw lists are concatenated (indices rebased) into two persistent
  grow-only buffers, uploaded once a frame; each command is drawn with its own scissor rectangle.
* Fill cost (llvmpipe): most of the panels' pixels are flat colour — window, frame, menu and
  plot backgrounds — drawn with all three vertices at one uv inside a white block of the font
  atlas (its white pixel, or the 1.92 atlas's other white texels), where the texture reads
  exactly (1, 1, 1, 1). :func:`plan_draws` splits each command into runs, in ImGui's order: a
  run of such triangles covering at least :data:`MIN_SOLID_AREA` pixels is drawn with the
  ``imgui_solid`` program (the colour alone: no texture fetch, 4 varyings instead of 6) and, when
  every vertex is opaque, without blending (``src·1 + dst·0 = src``). Both give the same pixels as
  the textured, blended draw (tests/render/test_imgui_renderer.py compares them bit for bit); on
  llvmpipe a flat blended pixel costs about 1/2.4 of a textured one and a flat opaque one about
  1/4. What is left is mostly the glyphs: ~2,000 small textured quads a frame, whose cost is
  per triangle rather than per pixel (nearest sampling saved under 0.6 ms of CPU a frame).

Must be constructed and used while the owning ImGui context is current.
"""

from __future__ import annotations

import ctypes

import moderngl
import numpy as np
from imgui_bundle import imgui

from app.render.gpu import GrowBuffer
from app.render.shaders import load_program


def _view(address: int, nbytes: int, dtype: type) -> np.ndarray:
    """numpy view (no copy) of ``nbytes`` at ``address``."""
    if nbytes == 0:
        return np.zeros(0, dtype=dtype)
    return np.frombuffer((ctypes.c_ubyte * nbytes).from_address(address), dtype=dtype)


TEXTURED, SOLID, OPAQUE = 0, 1, 2
"""Kinds of draw in :func:`plan_draws`: textured and blended (ImGui's own); flat colour, blended;
flat opaque colour, not blended."""
MIN_SOLID_AREA = 4096.0
"""Pixels (one 64×64 llvmpipe tile) a run must cover to get a draw call of its own; smaller runs
(anti-aliased fringes, check marks) stay in the neighbouring draw, which paints them the same: a
draw call costs more than the fill it would save."""
_UV_SLACK = np.float32(1 / 64)
"""texels of slack around a uv's bilinear footprint (the rasteriser's interpolated uv may differ
from the vertex's by rounding)."""


def white_blocks(pixels: np.ndarray) -> np.ndarray:
    """(H, W) bool from an (H, W, 4) uint8 texture: True where the 2×2 block of texels from
    (y, x) to (y + 1, x + 1), clamped to the edge, is all (255, 255, 255, 255) — a bilinear sample
    whose footprint lies in such blocks is exactly white."""
    white = (pixels == 255).all(axis=2)
    right = np.concatenate([white[:, 1:], white[:, -1:]], axis=1)
    pair = white & right
    return pair & np.concatenate([pair[1:], pair[-1:]], axis=0)


def _flat_uv(u: np.ndarray, v: np.ndarray, blocks: np.ndarray) -> np.ndarray:
    """True where a bilinear (CLAMP_TO_EDGE) sample at uv ``(u, v)`` reads only white texels of
    the texture whose :func:`white_blocks` are ``blocks``, with :data:`_UV_SLACK` of margin."""
    h, w = blocks.shape
    tu, tv = u * np.float32(w) - np.float32(0.5), v * np.float32(h) - np.float32(0.5)
    # footprint: texels floor(t − slack) .. floor(t + slack) + 1, at most 3 wide, covered by the
    # 2×2 blocks at its first and at its last-but-one texel
    xa = np.clip(np.floor(tu - _UV_SLACK), 0, w - 1).astype(np.intp)
    xb = np.clip(np.floor(tu + _UV_SLACK), 0, w - 1).astype(np.intp)
    ya = np.clip(np.floor(tv - _UV_SLACK), 0, h - 1).astype(np.intp)
    yb = np.clip(np.floor(tv + _UV_SLACK), 0, h - 1).astype(np.intp)
    ok = np.isfinite(tu) & np.isfinite(tv)
    return ok & blocks[ya, xa] & blocks[ya, xb] & blocks[yb, xa] & blocks[yb, xb]


def _runs(kind: np.ndarray, cmd: np.ndarray) -> np.ndarray:
    """Start of each run of equal ``(kind, cmd)``."""
    change = (kind[1:] != kind[:-1]) | (cmd[1:] != cmd[:-1])
    return np.flatnonzero(np.concatenate(([True], change)))


def plan_draws(
    vertices: np.ndarray,
    indices: np.ndarray,
    commands: np.ndarray,
    blocks: list[np.ndarray | None],
    min_area: float = MIN_SOLID_AREA,
) -> list[tuple[int, int, int, int]]:
    """Split ImGui's draw commands into runs drawn the cheapest way that gives the same pixels.

    A triangle is *flat* when its three vertices share one uv whose bilinear footprint in the
    command's texture is all white texels (the font atlas's white pixel and its other white
    blocks, which ImGui's fills use): the textured shader then paints exactly the vertex colour.
    It is *opaque* when, besides, every vertex's colour alpha is 255: blending then gives
    ``src·1 + dst·0 = src``, the same as not blending.

    Args:
        vertices: (V, 20) uint8, ImGui's vertices (2f position in pixels, 2f uv, RGBA bytes),
            every draw list's concatenated.
        indices: (I,) uint32, the triangles (rebased to ``vertices``).
        commands: (C, 3) int: ``(first_index, index_count, texture)`` per command in draw order
            (counts multiples of 3); ``texture`` indexes ``blocks``.
        blocks: per texture, its :func:`white_blocks` (None: never flat, e.g. a user image).
        min_area: least pixel area (the triangles' areas summed) of a flat run of its own; a
            smaller one stays in the textured draw.

    Returns:
        ``(first_index, index_count, kind, command)`` in draw order: ``kind`` is
        :data:`TEXTURED`, :data:`SOLID` (flat) or :data:`OPAQUE` (flat and opaque); neighbouring
        runs of one command differ in kind. Together they cover every command's triangles once,
        in ImGui's order, so the painter's order, and the picture, are unchanged.
    """
    commands = np.asarray(commands, dtype=np.int64).reshape(-1, 3)
    n_tri = len(indices) // 3
    if n_tri == 0 or len(commands) == 0:
        return []
    kind = np.zeros(n_tri, dtype=np.int8)
    cmd = np.full(n_tri, -1, dtype=np.int64)
    tex = np.full(n_tri, -1, dtype=np.int64)
    for k, (first, count, t) in enumerate(commands.tolist()):
        cmd[first // 3 : (first + count) // 3] = k
        tex[first // 3 : (first + count) // 3] = t if blocks[t] is not None else -1
    vb = vertices.reshape(-1, 20)
    f = vb.view(np.float32)  # (V, 5): x, y, u, v, colour bits
    x, y, u, v = f[:, 0], f[:, 1], f[:, 2], f[:, 3]
    i0, i1, i2 = indices[0::3], indices[1::3], indices[2::3]
    # candidates: the three vertices share one uv (fills; glyphs and lines span texels)
    u0, v0 = u[i0], v[i0]
    cand = np.flatnonzero((tex >= 0) & (u0 == u[i1]) & (u0 == u[i2]) & (v0 == v[i1]) & (v0 == v[i2]))
    area = np.zeros(n_tri, dtype=np.float32)  # of the candidates (only flat runs are measured)
    if len(cand):
        c0, c1, c2 = i0[cand], i1[cand], i2[cand]
        x0, y0 = x[c0], y[c0]
        area[cand] = 0.5 * np.abs((x[c1] - x0) * (y[c2] - y0) - (y[c1] - y0) * (x[c2] - x0))
        alpha = vb[:, 19]
        opaque = (alpha[c0] == 255) & (alpha[c1] == 255) & (alpha[c2] == 255)
        t_c = tex[cand]
        for t in np.unique(t_c):
            mine = t_c == t
            flat = mine & _flat_uv(u0[cand], v0[cand], blocks[t])  # type: ignore[arg-type]
            kind[cand[flat]] = np.where(opaque[flat], OPAQUE, SOLID)
    # small flat runs stay in the textured draw (which paints them the same)
    starts = _runs(kind, cmd)
    small = (kind[starts] != TEXTURED) & (np.add.reduceat(area, starts) < min_area)
    kind[np.repeat(small, np.diff(np.append(starts, n_tri)))] = TEXTURED
    starts = _runs(kind, cmd)
    ends = np.append(starts[1:], n_tri)
    keep = cmd[starts] >= 0  # the triangles of skipped commands are left out
    return [
        (int(a) * 3, int(b - a) * 3, int(kind[a]), int(cmd[a]))
        for a, b in zip(starts[keep], ends[keep], strict=True)
    ]


class ImGuiRenderer:
    """Renders ``imgui.get_draw_data()`` into a moderngl framebuffer."""

    def __init__(self, ctx: moderngl.Context) -> None:
        if imgui.get_current_context() is None:
            raise RuntimeError("ImGuiRenderer needs a current ImGui context (imgui.create_context())")
        if imgui.INDEX_SIZE != 4 or imgui.VERTEX_SIZE != 20:
            raise RuntimeError(
                f"unexpected ImGui build: index size {imgui.INDEX_SIZE}, vertex size {imgui.VERTEX_SIZE}"
            )
        self.ctx = ctx
        self.prog = load_program(ctx, "imgui")
        self.solid_prog = load_program(ctx, "imgui_solid")
        self._vbo = GrowBuffer(ctx, 64 * 1024)
        self._ibo = GrowBuffer(ctx, 128 * 1024)
        self.vao = ctx.vertex_array(
            self.prog,
            [(self._vbo.buffer, "2f 2f 4f1", "in_pos", "in_uv", "in_color")],
            index_buffer=self._ibo.buffer,
            index_element_size=4,
        )
        self.solid_vao = ctx.vertex_array(
            self.solid_prog,
            [(self._vbo.buffer, "2f 8x 4f1", "in_pos", "in_color")],
            index_buffer=self._ibo.buffer,
            index_element_size=4,
        )
        self.split_flat = True
        """draw flat runs with the solid program (:func:`plan_draws`); False = one textured draw
        per command, as ImGui's reference backends do (same pixels, for comparison)."""
        self.last_counts: dict[str, int] = {}
        """the last frame's ``draws`` (of which ``solid_draws`` and ``opaque_draws``: see
        :func:`plan_draws`), ``vertices``, ``indices`` and ImGui ``commands``."""
        self._textures: dict[int, moderngl.Texture] = {}
        self._white: dict[int, np.ndarray] = {}  # ImGui's textures' white_blocks (not user images)
        self._user_ids: set[int] = set()
        io = imgui.get_io()
        io.backend_flags |= imgui.BackendFlags_.renderer_has_textures
        pio = imgui.get_platform_io()
        max_size = int(ctx.info["GL_MAX_TEXTURE_SIZE"])
        pio.renderer_texture_max_width = max_size
        pio.renderer_texture_max_height = max_size

    # --------------------------------------------------------------------------- textures
    def register_texture(self, texture: moderngl.Texture) -> int:
        """Make a moderngl texture drawable with ``imgui.image(imgui.ImTextureRef(id), ...)``."""
        self._textures[texture.glo] = texture
        self._user_ids.add(texture.glo)
        return texture.glo

    def unregister_texture(self, tex_id: int) -> None:
        """Forget a texture from :meth:`register_texture` (the caller still owns it)."""
        self._user_ids.discard(tex_id)
        self._textures.pop(tex_id, None)

    def update_textures(self) -> None:
        """Honour ImGui's texture requests (create / update / destroy)."""
        for tex in imgui.get_platform_io().textures:
            status = tex.status
            if status == imgui.ImTextureStatus.ok or status == imgui.ImTextureStatus.destroyed:
                continue
            if status == imgui.ImTextureStatus.want_create:
                if tex.format != imgui.ImTextureFormat.rgba32:
                    raise RuntimeError(f"ImGui texture format {tex.format} unsupported (need rgba32)")
                pixels = tex.get_pixels_array()
                gl_tex = self.ctx.texture((tex.width, tex.height), 4, bytes(pixels))
                gl_tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
                gl_tex.repeat_x = gl_tex.repeat_y = False
                self._textures[gl_tex.glo] = gl_tex
                self._white[gl_tex.glo] = white_blocks(np.asarray(pixels).reshape(tex.height, tex.width, 4))
                tex.set_tex_id(gl_tex.glo)
                tex.set_status(imgui.ImTextureStatus.ok)
            elif status == imgui.ImTextureStatus.want_updates:
                gl_tex = self._textures[tex.tex_id]
                img = tex.get_pixels_array().reshape(tex.height, tex.width, 4)
                for r in tex.updates:
                    sub = np.ascontiguousarray(img[r.y : r.y + r.h, r.x : r.x + r.w])
                    gl_tex.write(sub, viewport=(r.x, r.y, r.w, r.h))
                self._white[gl_tex.glo] = white_blocks(img)  # new glyphs: rare, ~0.1 ms
                tex.set_status(imgui.ImTextureStatus.ok)
            elif status == imgui.ImTextureStatus.want_destroy:
                self._white.pop(tex.tex_id, None)
                gl_tex = self._textures.pop(tex.tex_id, None)
                if gl_tex is not None:
                    gl_tex.release()
                tex.set_tex_id(0)
                tex.set_status(imgui.ImTextureStatus.destroyed)

    # --------------------------------------------------------------------------- drawing
    def render(self, draw_data: imgui.ImDrawData, fb: moderngl.Framebuffer) -> None:
        """Draw ``draw_data`` on top of ``fb``'s current contents (no clear, no depth)."""
        self.update_textures()
        fb_w, fb_h = fb.size
        dw, dh = draw_data.display_size.x, draw_data.display_size.y
        if dw <= 0 or dh <= 0 or draw_data.total_idx_count == 0:
            return
        sx, sy = draw_data.framebuffer_scale.x, draw_data.framebuffer_scale.y
        ox, oy = draw_data.display_pos.x, draw_data.display_pos.y

        vtx_parts, idx_parts = [], []
        commands: list[tuple[int, int, int]] = []  # (first index, count, texture slot) per kept command
        scissors: list[tuple[int, int, int, int]] = []
        textures: list[moderngl.Texture] = []  # per command
        slots: dict[int, int] = {}  # GL name -> index in `distinct`
        distinct: list[moderngl.Texture] = []
        vbase = ibase = 0
        for dl in draw_data.cmd_lists:
            nv, ni = dl.vtx_buffer.size(), dl.idx_buffer.size()
            vtx_parts.append(_view(dl.vtx_buffer.data_address(), nv * 20, np.uint8))
            idx = _view(dl.idx_buffer.data_address(), ni * 4, np.uint32)
            idx_parts.append(idx + np.uint32(vbase) if vbase else idx)
            for cmd in dl.cmd_buffer:
                n = cmd.elem_count
                if n == 0:
                    continue  # (user callbacks are not exposed by the bindings)
                c = cmd.clip_rect
                x1, y1 = max((c.x - ox) * sx, 0.0), max((c.y - oy) * sy, 0.0)
                x2, y2 = min((c.z - ox) * sx, fb_w), min((c.w - oy) * sy, fb_h)
                if x2 <= x1 or y2 <= y1:
                    continue
                tex_id = cmd.tex_ref.get_tex_id()
                tex = self._textures.get(tex_id)
                if tex is None:
                    continue
                if tex.glo not in slots:
                    slots[tex.glo] = len(distinct)
                    distinct.append(tex)
                commands.append((ibase + cmd.idx_offset, n, slots[tex.glo]))
                scissors.append((int(x1), int(fb_h - y2), int(x2 - x1), int(y2 - y1)))
                textures.append(tex)
            vbase += nv
            ibase += ni
        if not commands:
            return
        vertices = np.concatenate(vtx_parts)
        indices = np.concatenate(idx_parts)
        self._vbo.upload(vertices)
        self._ibo.upload(indices)
        if self.split_flat and all(first % 3 == 0 and n % 3 == 0 for first, n, _ in commands):
            blocks = [self._white.get(t.glo) for t in distinct]
            draws = plan_draws(vertices, indices, np.array(commands), blocks)
        else:
            draws = [(first, n, TEXTURED, k) for k, (first, n, _) in enumerate(commands)]
        self.last_counts = {
            "draws": len(draws),
            "solid_draws": sum(d[2] == SOLID for d in draws),
            "opaque_draws": sum(d[2] == OPAQUE for d in draws),
            "vertices": vbase,
            "indices": ibase,
            "commands": len(commands),
        }

        L, R, T, B = ox, ox + dw, oy, oy + dh
        proj = np.array(
            [
                [2 / (R - L), 0, 0, (R + L) / (L - R)],
                [0, 2 / (T - B), 0, (T + B) / (B - T)],
                [0, 0, -1, 0],
                [0, 0, 0, 1],
            ],
            dtype=np.float32,
        )
        proj_bytes = np.ascontiguousarray(proj.T).tobytes()
        fb.use()
        ctx = self.ctx
        ctx.enable_only(moderngl.BLEND)
        ctx.blend_equation = moderngl.FUNC_ADD
        ctx.blend_func = (
            moderngl.SRC_ALPHA,
            moderngl.ONE_MINUS_SRC_ALPHA,
            moderngl.ONE,
            moderngl.ONE_MINUS_SRC_ALPHA,
        )
        self.prog["u_proj"].write(proj_bytes)  # type: ignore[union-attr]
        self.prog["u_texture"].value = 0  # type: ignore[union-attr]
        self.solid_prog["u_proj"].write(proj_bytes)  # type: ignore[union-attr]
        bound_tex = bound_cmd = None
        blending = True
        vaos = (self.vao, self.solid_vao, self.solid_vao)
        try:
            for first, n, kind, k in draws:
                if k != bound_cmd:
                    fb.scissor = scissors[k]
                    bound_cmd = k
                if kind == TEXTURED and textures[k] is not bound_tex:
                    textures[k].use(0)
                    bound_tex = textures[k]
                if (kind != OPAQUE) != blending:
                    blending = kind != OPAQUE
                    ctx.enable_only(moderngl.BLEND if blending else moderngl.NOTHING)
                vaos[kind].render(moderngl.TRIANGLES, vertices=n, first=first)
        finally:
            fb.scissor = None
            ctx.enable_only(moderngl.NOTHING)

    def release(self) -> None:
        """Free GL objects; mark ImGui's textures destroyed (call with the context current)."""
        for tex in imgui.get_platform_io().textures:
            if tex.tex_id in self._textures and tex.tex_id not in self._user_ids:
                tex.set_tex_id(0)
                tex.set_status(imgui.ImTextureStatus.destroyed)
        for tid, t in self._textures.items():
            if tid not in self._user_ids:
                t.release()
        self._textures.clear()
        self._white.clear()
        self.vao.release()
        self.solid_vao.release()
        self.solid_prog.release()
        self._vbo.release()
        self._ibo.release()
        self.prog.release()
        imgui.get_io().backend_flags &= ~imgui.BackendFlags_.renderer_has_textures
