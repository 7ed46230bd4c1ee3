"""Resizing the real window (and F11 fullscreen): every size shows exactly what the headless host
renders at that size.

Before, moderngl kept the window's default framebuffer at its creation size (1280x760), so after
a resize the frame was laid out at the old size and clipped to it: black bands at the top and
right, the menu bar gone, a blank Solver panel. The window runs in a subprocess
(``resize_probe.py``) on a private Xvfb; it FAILS (never skips) without Xvfb.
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
from app.testing.golden import compare_images
from tests.render.xvfb import private_xvfb, run_probe

SIZES = ((1600, 900), (1000, 600), (1400, 800))
SCREEN = (1920, 1080)
"""the Xvfb screen: F11 makes the window this size, and F11 again gives back the last size."""
FRAMES = 4


@pytest.fixture(scope="module")
def display_env() -> Iterator[dict[str, str]]:
    env = dict(os.environ)
    with private_xvfb(f"{SCREEN[0]}x{SCREEN[1]}x24") as display:  # bigger than every size tried
        env["DISPLAY"] = display
        yield env


def test_resized_window_matches_headless(
    display_env: dict[str, str], gl_ctx: moderngl.Context, tmp_path: Path
) -> None:
    args = [str(tmp_path), str(FRAMES), *(f"{w}x{h}" for w, h in SIZES)]
    result = run_probe("tests.render.resize_probe", args, display_env, tmp_path)
    assert result["gl_error"] == "GL_NO_ERROR"
    expected = [*SIZES, SCREEN, SIZES[-1]]
    assert [tuple(s) for s in result["sizes"]] == expected, "the window took each size (F11: the screen's)"
    for w, h in expected[:-1]:
        window = np.load(tmp_path / f"window_{w}x{h}.npy")
        assert window.shape == (h, w, 3)
        app = Playground(load_preset("two_link"))
        with HeadlessHost(w, h, ctx=gl_ctx, msaa=2) as host:
            host.run(app.build, frames=FRAMES)
            headless = host.read_pixels(3)
        # the regions the old bug blanked: the top band (menu bar) and the right band (Solver panel)
        assert window[:40].mean() > 10 and window[:, -40:].mean() > 10, f"{w}x{h}: black bands"
        diff = compare_images(window, headless)
        assert diff.ok, f"window at {w}x{h} vs headless: {diff.summary()}"
