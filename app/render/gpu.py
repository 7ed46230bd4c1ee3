"""Small GPU resource helpers shared by the renderers."""

from __future__ import annotations

import moderngl
import numpy as np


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
