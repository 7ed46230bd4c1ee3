"""Subprocess side of ``test_window_xvfb.py``: replay a recorded event script in a real glfw
window (GLX, needs a display) and save what the window showed and what ``capture()`` returned.

Usage: ``python -m tests.render.window_probe SCRIPT.json OUT_DIR``. The script is
``{"width", "height", "dt", "msaa", "frames": [[event dicts...], ...]}``. Writes
``window.npy`` (the window's back buffer after the last scripted frame), ``capture.npy`` (one
more frame rendered offscreen) and ``result.json``. Never creates an EGL context (an EGL context
before a GLX window in one process made X fail with BadAccess).
"""

import json
import sys
from pathlib import Path

import numpy as np

from app.base.events import events_from_list
from app.cli.demo import DemoApp
from app.hosts.window import WindowHost


def main(argv: list[str]) -> int:
    script = json.loads(Path(argv[0]).read_text())
    out = Path(argv[1])
    frames = [events_from_list(f) for f in script["frames"]]
    demo = DemoApp()
    with WindowHost(
        script["width"], script["height"], "ikplay window probe", vsync=False, msaa=script["msaa"]
    ) as host:
        for i, events in enumerate(frames):
            last = i == len(frames) - 1
            host.step(demo.build, dt=script["dt"], events=events, swap=not last)
        np.save(out / "window.npy", host.read_window_pixels())
        host._glfw.swap_buffers(host.window)
        np.save(out / "capture.npy", host.capture(demo.build, dt=script["dt"]))
        error = host.ctx.error
        renderer = host.ctx.info["GL_RENDERER"]
        size = host.framebuffer_size
    result = {"clicks": demo.clicks, "gl_error": error, "renderer": renderer, "size": list(size)}
    (out / "result.json").write_text(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
