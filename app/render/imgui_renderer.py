"""Dear ImGui renderer for moderngl (imgui-bundle 1.93 / ImGui 1.92 texture protocol).

* Textures: the renderer sets ``io.backend_flags |= RendererHasTextures`` and, every frame,
  walks ``imgui.get_platform_io().textures`` creating / updating / destroying GL textures
  whose status asks for it. A texture's ImGui id is its GL name (``moderngl.Texture.glo``).
  Extra user textures can be shown with ``imgui.image`` after :meth:`register_texture`.
* Geometry: ImGui vertices are 20 bytes (2f position in pixels, 2f uv, 4 unorm bytes colour),
  indices 32-bit. All draw lists are concatenated (indices rebased) into two persistent
  grow-only buffers; each command is one indexed draw with its own scissor rectangle.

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
        self._vbo = GrowBuffer(ctx, 64 * 1024)
        self._ibo = GrowBuffer(ctx, 128 * 1024)
        self.vao = ctx.vertex_array(
            self.prog,
            [(self._vbo.buffer, "2f 2f 4f1", "in_pos", "in_uv", "in_color")],
            index_buffer=self._ibo.buffer,
            index_element_size=4,
        )
        self._textures: dict[int, moderngl.Texture] = {}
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
                tex.set_tex_id(gl_tex.glo)
                tex.set_status(imgui.ImTextureStatus.ok)
            elif status == imgui.ImTextureStatus.want_updates:
                gl_tex = self._textures[tex.tex_id]
                img = tex.get_pixels_array().reshape(tex.height, tex.width, 4)
                for r in tex.updates:
                    sub = np.ascontiguousarray(img[r.y : r.y + r.h, r.x : r.x + r.w])
                    gl_tex.write(sub, viewport=(r.x, r.y, r.w, r.h))
                tex.set_status(imgui.ImTextureStatus.ok)
            elif status == imgui.ImTextureStatus.want_destroy:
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

        vtx_parts, idx_parts, list_starts = [], [], []
        vbase = ibase = 0
        for dl in draw_data.cmd_lists:
            nv, ni = dl.vtx_buffer.size(), dl.idx_buffer.size()
            vtx_parts.append(_view(dl.vtx_buffer.data_address(), nv * 20, np.uint8))
            idx = _view(dl.idx_buffer.data_address(), ni * 4, np.uint32)
            idx_parts.append(idx + np.uint32(vbase) if vbase else idx)
            list_starts.append(ibase)
            vbase += nv
            ibase += ni
        self._vbo.upload(np.concatenate(vtx_parts))
        self._ibo.upload(np.concatenate(idx_parts))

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
        self.prog["u_proj"].write(np.ascontiguousarray(proj.T).tobytes())  # type: ignore[union-attr]
        self.prog["u_texture"].value = 0  # type: ignore[union-attr]
        bound = None
        try:
            for dl, start in zip(draw_data.cmd_lists, list_starts, strict=True):
                for cmd in dl.cmd_buffer:
                    if cmd.elem_count == 0:
                        continue  # (user callbacks are not exposed by the bindings)
                    c = cmd.clip_rect
                    x1, y1 = max((c.x - ox) * sx, 0.0), max((c.y - oy) * sy, 0.0)
                    x2, y2 = min((c.z - ox) * sx, fb_w), min((c.w - oy) * sy, fb_h)
                    if x2 <= x1 or y2 <= y1:
                        continue
                    tex_id = cmd.tex_ref.get_tex_id()
                    if tex_id != bound:
                        tex = self._textures.get(tex_id)
                        if tex is None:
                            continue
                        tex.use(0)
                        bound = tex_id
                    fb.scissor = (int(x1), int(fb_h - y2), int(x2 - x1), int(y2 - y1))
                    self.vao.render(moderngl.TRIANGLES, vertices=cmd.elem_count, first=start + cmd.idx_offset)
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
        self.vao.release()
        self._vbo.release()
        self._ibo.release()
        self.prog.release()
        imgui.get_io().backend_flags &= ~imgui.BackendFlags_.renderer_has_textures
