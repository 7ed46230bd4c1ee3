"""Hosts run the frame code: :mod:`app.hosts.headless` (EGL, offscreen) and
:mod:`app.hosts.window` (glfw). Both drive the same :class:`app.loop.frame_runner.FrameRunner`.

Import the submodules explicitly; this package only re-exports the error types so callers can
catch them without importing glfw or creating GL contexts.

May import: :mod:`app.loop` (the frame runner), :mod:`app.render`, :mod:`app.base`; not the UI,
the playground or the commands (a host runs any ``build`` callback it is given).
"""

from app.hosts.errors import EGLUnavailableError, HostError, NoDisplayError

__all__ = ["EGLUnavailableError", "HostError", "NoDisplayError"]
