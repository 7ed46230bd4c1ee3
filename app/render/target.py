"""Offscreen targets for the 3D scene and its anti-aliased presentation into any framebuffer.

Buffers (all the framebuffer size, recreated only when the size changes):

* ``msaa_fbo`` (only when ``msaa > 0``): multisample colour + depth textures, for
  the opaque and ghost meshes (the only primitives with geometric edges to anti-alias). Only a
  scissor rectangle around the meshes is cleared, drawn and resolved (by a small averaging
  shader), so MSAA costs in proportion to the meshes' screen area.
* ``fbo``: single-sample colour texture + depth renderbuffer, for the resolved meshes plus the
  grid, lines and translucent triangles (which anti-alias themselves analytically; drawing them
  single-sampled is ~2.5x cheaper on llvmpipe).
* ``color_fbo``: the same colour texture without depth, used as the blit source so no depth
  is copied when presenting (a full-frame depth blit costs ~3 ms at 1280x720 on llvmpipe).

:meth:`SceneTarget.present` copies the scene into the destination (window's default
framebuffer or an FBO) with a blit, or through an FXAA pass when ``fxaa`` is on. The same path
is used for every host, so the scene is byte-identical across them.

**Direct mode.** Without MSAA and FXAA nothing needs resolving or filtering, so when the
destination has a depth buffer (``ensure(size, dst)``) the scene is drawn straight into it:
no offscreen colour / depth buffers, no copy. On llvmpipe at 1280x720 that saves a full-frame
copy and the flush it forces between the scene and the UI (the window's default framebuffer
and the headless host's FBO both have depth, so both hosts take this path).
"""

from __future__ import annotations

import moderngl

from app.render.gpu import release_framebuffers
from app.render.shaders import load_program

MSAA_CHOICES = (0, 2, 4)
"""Supported MSAA sample counts (llvmpipe supports up to 4)."""


class SceneTarget:
    """Owns the scene framebuffers (and FXAA resources); resized on demand."""

    def __init__(self, ctx: moderngl.Context, msaa: int = 2, fxaa: bool = False) -> None:
        if msaa not in MSAA_CHOICES:
            raise ValueError(f"msaa must be one of {MSAA_CHOICES}, got {msaa!r}")
        if msaa > ctx.max_samples:
            raise ValueError(f"msaa={msaa} exceeds this GL context's max_samples={ctx.max_samples}")
        self.ctx = ctx
        self.msaa = msaa
        self.fxaa = fxaa
        self.size: tuple[int, int] | None = None
        self._objs: list = []
        self.msaa_fbo: moderngl.Framebuffer | None = None
        self._fbo: moderngl.Framebuffer | None = None
        self._color_fbo: moderngl.Framebuffer | None = None
        self._color_tex: moderngl.Texture | None = None
        self._fxaa_prog: moderngl.Program | None = None
        self._fxaa_vao: moderngl.VertexArray | None = None
        self._resolve_prog: moderngl.Program | None = None
        self._resolve_vao: moderngl.VertexArray | None = None
        if msaa:
            self._resolve_prog = load_program(ctx, "resolve", vertex="fullscreen")
            self._resolve_vao = ctx.vertex_array(self._resolve_prog, [])
        self._msaa_tex: moderngl.Texture | None = None
        self._msaa_depth: moderngl.Texture | None = None
        if fxaa:
            self._fxaa_prog = load_program(ctx, "fxaa", vertex="fullscreen")
            self._fxaa_vao = ctx.vertex_array(self._fxaa_prog, [])

    @property
    def fbo(self) -> moderngl.Framebuffer:
        """Single-sample colour + depth framebuffer (valid after :meth:`ensure`)."""
        assert self._fbo is not None, "call ensure() first"
        return self._fbo

    @property
    def color_fbo(self) -> moderngl.Framebuffer:
        """Colour-only view of :attr:`fbo` (valid after :meth:`ensure`)."""
        assert self._color_fbo is not None, "call ensure() first"
        return self._color_fbo

    @property
    def direct(self) -> bool:
        """True when the scene may be drawn straight into a destination with a depth buffer (no
        MSAA to resolve, no FXAA pass): see "Direct mode" in the module docstring."""
        return self.msaa == 0 and not self.fxaa

    def ensure(self, size: tuple[int, int], dst: moderngl.Framebuffer | None = None) -> None:
        """Make the buffers ``size`` (w, h) pixels, recreating attachments if it changed.

        ``dst``: the frame's destination, when it has a depth buffer; in :attr:`direct` mode the
        scene is then drawn into it (:attr:`fbo` is ``dst``, :meth:`present` has nothing to do)."""
        size = (int(size[0]), int(size[1]))
        if dst is not None and self.direct:
            if self._objs:  # offscreen buffers of an earlier, indirect frame
                self._release_attachments()
            self._fbo, self._color_fbo, self.size = dst, None, size
            return
        if size == self.size and self._objs:
            return
        self._release_attachments()
        ctx = self.ctx
        tex = ctx.texture(size, 4)
        tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        tex.repeat_x = tex.repeat_y = False
        depth = ctx.depth_renderbuffer(size)
        self._color_tex = tex
        self._fbo = ctx.framebuffer(color_attachments=[tex], depth_attachment=depth)
        self._color_fbo = ctx.framebuffer(color_attachments=[tex])
        self._objs = [self._fbo, self._color_fbo, tex, depth]
        if self.msaa:
            mc = ctx.texture(size, 4, samples=self.msaa)
            md = ctx.depth_texture(size, samples=self.msaa)
            self._msaa_tex, self._msaa_depth = mc, md
            self.msaa_fbo = ctx.framebuffer(color_attachments=[mc], depth_attachment=md)
            self._objs += [self.msaa_fbo, mc, md]
        self.size = size

    def resolve(self, rect: tuple[int, int, int, int] | None = None) -> None:
        """Resolve the MSAA buffer into :attr:`fbo` inside ``rect`` (x, y, w, h in GL pixels,
        bottom-left origin; ``None`` = everything): colour = mean of the samples, depth =
        sample 0."""
        if self.msaa_fbo is None:
            return
        assert self._resolve_prog is not None and self._resolve_vao is not None
        assert self._msaa_tex is not None and self._msaa_depth is not None
        ctx = self.ctx
        dst = self.fbo
        dst.use()
        dst.scissor = rect
        dst.depth_mask = True
        ctx.enable_only(moderngl.DEPTH_TEST)
        ctx.depth_func = "1"  # always: copy the depth
        self._msaa_tex.use(0)
        self._msaa_depth.use(1)
        prog = self._resolve_prog
        prog["u_texture"].value = 0  # type: ignore[union-attr]
        prog["u_depth"].value = 1  # type: ignore[union-attr]
        prog["u_samples"].value = self.msaa  # type: ignore[union-attr]
        self._resolve_vao.render(moderngl.TRIANGLES, vertices=3)
        ctx.depth_func = "<"
        ctx.enable_only(moderngl.NOTHING)
        dst.scissor = None

    def present(self, dst: moderngl.Framebuffer) -> None:
        """Copy the finished scene into ``dst`` (same size), through FXAA if enabled; nothing
        when the scene was drawn into ``dst`` itself (direct mode)."""
        ctx = self.ctx
        if dst is self._fbo:
            return
        if not self.fxaa:
            ctx.copy_framebuffer(dst, self.color_fbo)
            return
        assert self._fxaa_prog is not None and self._fxaa_vao is not None
        assert self._color_tex is not None and self.size is not None
        dst.use()
        ctx.enable_only(moderngl.NOTHING)
        self._color_tex.use(0)
        self._fxaa_prog["u_texture"].value = 0  # type: ignore[union-attr]
        w, h = self.size
        self._fxaa_prog["u_inv_size"].value = (1.0 / w, 1.0 / h)  # type: ignore[union-attr]
        self._fxaa_vao.render(moderngl.TRIANGLES, vertices=3)

    def _release_attachments(self) -> None:
        release_framebuffers(self.ctx, self._objs)
        self._objs = []
        self.msaa_fbo = self._fbo = self._color_fbo = None
        self._color_tex = self._msaa_tex = self._msaa_depth = None
        self.size = None

    def release(self) -> None:
        """Free all GL objects."""
        self._release_attachments()
        for o in (self._resolve_vao, self._resolve_prog):
            if o is not None:
                o.release()
        if self._fxaa_vao is not None:
            self._fxaa_vao.release()
        if self._fxaa_prog is not None:
            self._fxaa_prog.release()
