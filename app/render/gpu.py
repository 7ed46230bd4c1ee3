"""Small GPU resource helpers shared by the renderers: grow-only buffers, a mesh on the GPU."""

from __future__ import annotations

import moderngl
import numpy as np
from numpy.typing import NDArray

from ikcore.io.meshes import MeshData


class GrowBuffer:
    """A persistent GPU buffer that only grows.

    ``upload(data)`` writes ``data`` at offset 0, first re-allocating the *same* GL buffer
    object with ``orphan(new_size)`` if it is too small (capacity doubles), so vertex arrays
    bound to it stay valid and no GL object is created per frame.
    """

    def __init__(self, ctx: moderngl.Context, initial_bytes: int = 4096) -> None:
        self.buffer = ctx.buffer(reserve=max(int(initial_bytes), 16), dynamic=True)

    @property
    def capacity(self) -> int:
        """Current size in bytes."""
        return self.buffer.size

    def upload(self, data: np.ndarray | bytes | memoryview) -> int:
        """Write ``data`` (C-contiguous) at offset 0; returns the number of bytes written."""
        if isinstance(data, np.ndarray):
            data = np.ascontiguousarray(data)
            nbytes = data.nbytes
        else:
            nbytes = memoryview(data).nbytes
        if nbytes == 0:
            return 0
        if nbytes > self.buffer.size:
            size = self.buffer.size
            while size < nbytes:
                size *= 2
            self.buffer.orphan(size)
        self.buffer.write(data)
        return nbytes

    def release(self) -> None:
        """Free the GL buffer."""
        self.buffer.release()


def release_framebuffers(ctx: moderngl.Context, objects: list) -> None:
    """Release ``objects`` (framebuffers and their attachments), binding framebuffer 0 first.

    moderngl remembers the bound framebuffer and re-binds it after creating the next one; if
    that one was released, the re-bind raises GL_INVALID_OPERATION. Parking on framebuffer 0
    (the window's, or none on a surfaceless EGL context) avoids it.
    """
    if not objects:
        return
    ctx.detect_framebuffer(0).use()
    for o in objects:
        o.release()


GEOM_FMT = ("3f 3f 4f", "in_pos", "in_normal", "in_color")
GEOM_INST_FMT = (
    "4f 4f 4f 3f 3f 3f 4f 1f/i",
    "i_m0",
    "i_m1",
    "i_m2",
    "i_n0",
    "i_n1",
    "i_n2",
    "i_color",
    "i_vcol",
)
GEOM_COLS = 26
GPU_MESHES_KEPT = 64
"""meshes kept on the GPU when no longer drawn (a scene switch frees the older ones)."""


class GpuMesh:
    """One :class:`~ikcore.io.meshes.MeshData` on the GPU: its vertex and index buffers, and per
    (pass, mirrored) an instance buffer with its vertex array (created when first needed)."""

    def __init__(self, ctx: moderngl.Context, prog: moderngl.Program, mesh: MeshData) -> None:
        self.ctx, self.prog = ctx, prog
        v = np.ones((len(mesh.vertices), 10), dtype=np.float32)
        v[:, 0:3] = mesh.vertices
        v[:, 3:6] = mesh.normals
        if mesh.colors is not None:
            v[:, 6:10] = mesh.colors
        self.triangles = len(mesh.indices)
        # a mesh simplified away to nothing (a tiny file under a small budget) draws nothing; GL
        # buffers cannot be empty, so it gets placeholders
        self.vbo = ctx.buffer(v.tobytes() if len(v) else b"\0" * 40)
        self.ibo = ctx.buffer(
            np.ascontiguousarray(mesh.indices, dtype=np.uint32).tobytes() if self.triangles else b"\0" * 12
        )
        self.centre = mesh.centre.astype(np.float32)
        self.radius = float(mesh.radius)
        self._inst: dict[tuple[str, bool], tuple[GrowBuffer, moderngl.VertexArray]] = {}

    def draw(self, key: tuple[str, bool], rows: NDArray[np.float32]) -> None:
        """Draw ``rows`` (N, 26) instances."""
        if not self.triangles:
            return
        if key not in self._inst:
            buf = GrowBuffer(self.ctx, max(rows.nbytes, 16 * GEOM_COLS * 4))
            vao = self.ctx.vertex_array(
                self.prog,
                [(self.vbo, *GEOM_FMT), (buf.buffer, *GEOM_INST_FMT)],
                index_buffer=self.ibo,
                index_element_size=4,
            )
            self._inst[key] = (buf, vao)
        buf, vao = self._inst[key]
        buf.upload(rows)
        vao.render(moderngl.TRIANGLES, instances=len(rows))

    def release(self) -> None:
        for buf, vao in self._inst.values():
            vao.release()
            buf.release()
        self.vbo.release()
        self.ibo.release()
