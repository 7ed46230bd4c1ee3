"""The real glfw window on a 200 % screen: the UI scale comes from the content scale and the
window draws what the headless host draws at UI scale 2 into a framebuffer twice as big.

The screen is a private ``Xvfb`` whose resource database says ``Xft.dpi: 192`` (set by the
probe subprocess, so this test never touches a real display's settings). Without Xvfb it FAILS
(never skips) and says how to install it.
"""

import os
from collections.abc import Iterator
from pathlib import Path

import moderngl
import numpy as np
import pytest

from app.features.scenes import load_preset
from app.hosts.headless import HeadlessHost
from app.playground import Playground
from tests.render.test_window_xvfb import _close
from tests.render.xvfb import private_xvfb, run_probe

W, H = 480, 300
"""the window size asked for, in screen coordinates at scale 1."""


@pytest.fixture(scope="module")
def private_display() -> Iterator[dict[str, str]]:
    with private_xvfb("1600x1000x24") as display:
        env = dict(os.environ, DISPLAY=display)
        env.pop("WAYLAND_DISPLAY", None)
        yield env


def test_window_on_a_200_percent_screen_scales_the_ui(
    private_display: dict[str, str], gl_ctx: moderngl.Context, tmp_path: Path
) -> None:
    args = [str(W), str(H), str(tmp_path)]
    result = run_probe("tests.render.hidpi_window_probe", args, private_display, tmp_path)
    assert result["gl_error"] == "GL_NO_ERROR"
    assert result["content_scale"] == 2.0
    assert result["ui_scale"] == 2.0  # automatic: the content scale
    # X11: window coordinates are pixels; SCALE_TO_MONITOR made the window twice the request
    assert result["window_size"] == result["framebuffer_size"] == [2 * W, 2 * H]

    app = Playground(load_preset("two_link"))
    with HeadlessHost(2 * W, 2 * H, ctx=gl_ctx, msaa=2, ui_scale=2.0) as host:
        host.run(app.build, frames=4)
        headless = host.read_pixels()
    _close(np.load(tmp_path / "capture.npy"), headless, "hidpi window capture() vs headless at scale 2")
