"""The real glfw window host renders the same pixels as the headless EGL host.

The window runs in a subprocess (``window_probe.py``) so its GLX context never meets this
process's EGL context. A display is needed: ``DISPLAY`` if set, otherwise this test starts its
own ``Xvfb`` on a free display number. Without either it FAILS (never skips) and says how to
install Xvfb.
"""

import json
import os
from collections.abc import Iterator
from pathlib import Path

import moderngl
import numpy as np
import pytest

from app.base.events import MouseButton, MouseMove, MouseWheel, events_to_list
from app.cli.demo import DemoApp
from app.hosts.headless import HeadlessHost
from tests.render.xvfb import private_xvfb, run_probe

REPO = Path(__file__).resolve().parents[2]
W, H = 640, 400
DT = 1 / 60
MSAA = 2


@pytest.fixture(scope="module")
def display_env() -> Iterator[dict[str, str]]:
    """Environment for the window subprocess, with a usable DISPLAY."""
    env = dict(os.environ)
    if env.get("DISPLAY"):
        yield env
        return
    hint = " or run under `xvfb-run -a pytest ...` (DISPLAY is not set)"
    with private_xvfb("1280x800x24", missing_hint=hint) as display:
        env["DISPLAY"] = display
        yield env


def _script(gl_ctx: moderngl.Context) -> list[list]:
    """Frames of input: warm-up, a click on the demo's button, an orbit drag, a zoom."""
    probe = DemoApp()
    with HeadlessHost(W, H, ctx=gl_ctx, msaa=MSAA) as h:
        h.run(probe.build, 2)
    bx, by, bw, bh = probe.button_rect  # type: ignore[misc]
    b = (bx + bw / 2, by + bh / 2)
    return [
        [],
        [],
        [MouseMove(*b)],
        [MouseButton(0, True)],
        [MouseButton(0, False)],
        [MouseMove(W * 0.7, H * 0.6)],
        [MouseButton(0, True)],
        [MouseMove(W * 0.7 + 25, H * 0.6 + 10)],
        [MouseButton(0, False)],
        [MouseWheel(0, 1)],
        [],
    ]


def _close(a: np.ndarray, b: np.ndarray, what: str) -> None:
    assert a.shape == b.shape, (what, a.shape, b.shape)
    d = np.abs(a.astype(int) - b.astype(int)).max(axis=2)
    frac = float((d <= 2).mean())
    print(f"{what}: {(d > 0).mean():.4%} of pixels differ, max diff {d.max()}")
    assert frac >= 0.995, f"{what}: only {frac:.4%} of pixels within +-2 (max diff {d.max()})"


def test_window_matches_headless(
    display_env: dict[str, str], gl_ctx: moderngl.Context, tmp_path: Path
) -> None:
    frames = _script(gl_ctx)
    script = {"width": W, "height": H, "dt": DT, "msaa": MSAA, "frames": [events_to_list(f) for f in frames]}
    (tmp_path / "script.json").write_text(json.dumps(script))
    args = [str(tmp_path / "script.json"), str(tmp_path)]
    result = run_probe("tests.render.window_probe", args, display_env, tmp_path)
    assert result["gl_error"] == "GL_NO_ERROR"
    assert result["size"] == [W, H]
    assert result["clicks"] == 1, "the scripted click reached the ImGui button in the window"

    demo = DemoApp()
    with HeadlessHost(W, H, ctx=gl_ctx, msaa=MSAA) as host:
        host.run(demo.build, frames, dt=DT)
        headless_last = host.read_pixels()
        host.frame([], DT, demo.build)
        headless_next = host.read_pixels()
    assert demo.clicks == 1
    _close(np.load(tmp_path / "capture.npy"), headless_next, "window capture() vs headless")
    _close(np.load(tmp_path / "window.npy"), headless_last, "window framebuffer vs headless")
