"""Typed errors raised by the hosts (no GL or window imports here)."""


class HostError(RuntimeError):
    """Base class of host errors."""


class EGLUnavailableError(HostError):
    """No headless EGL/OpenGL 3.3 context could be created."""


class NoDisplayError(HostError):
    """A window could not be opened (no display, or glfw failed to initialise)."""
