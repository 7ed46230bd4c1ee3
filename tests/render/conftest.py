"""Fixtures for the render tests: one EGL context per session and a GL-error check per test.

These tests need EGL + Mesa (``apt-get install libegl1 libgl1-mesa-dri``); they are never
skipped: a machine that cannot create the context fails them with the reason.
"""

from collections.abc import Iterator

import moderngl
import pytest

from app.cli.demo import DemoApp
from app.hosts.headless import HeadlessHost, create_egl_context

W, H = 960, 540


@pytest.fixture(scope="session")
def gl_ctx() -> Iterator[moderngl.Context]:
    """A standalone EGL context shared by the session (raises, never skips, if unavailable)."""
    ctx = create_egl_context()
    yield ctx
    ctx.release()


@pytest.fixture(autouse=True)
def gl_no_error(gl_ctx: moderngl.Context) -> Iterator[None]:
    """Every test starts and ends without a pending GL error."""
    assert gl_ctx.error == "GL_NO_ERROR", "a previous test left a GL error"
    yield
    assert gl_ctx.error == "GL_NO_ERROR"


@pytest.fixture
def host(gl_ctx: moderngl.Context) -> Iterator[HeadlessHost]:
    """A 960x540 headless host on the session context (MSAA 2, the default)."""
    with HeadlessHost(W, H, ctx=gl_ctx) as h:
        yield h


@pytest.fixture
def demo() -> DemoApp:
    """A fresh demo app state."""
    return DemoApp()
