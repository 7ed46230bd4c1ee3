"""Subprocess side of ``test_window_resize_xvfb.py``: open the playground (the 2-link preset) in a
real glfw window, resize the window to each size given, then press F11 (fullscreen) and F11
again, and save what reached the window's own framebuffer after each change
(``window_WxH.npy``) plus ``result.json`` (the sizes seen).

Usage: ``python -m tests.render.resize_probe OUT_DIR FRAMES W1xH1 W2xH2 ...``. Never creates an
EGL context (an EGL context before a GLX window in one process made X fail with BadAccess).
"""

import json
import sys
from pathlib import Path

import numpy as np

from app.base.events import Key
from app.cli.run import follow_window_toggles
from app.features.scenes import load_preset
from app.hosts.window import WindowHost
from app.playground import Playground


def main(argv: list[str]) -> int:
    out, frames = Path(argv[0]), int(argv[1])
    sizes = [tuple(int(v) for v in s.split("x")) for s in argv[2:]]
    app = Playground(load_preset("two_link"))
    seen = []
    with WindowHost(1280, 760, "ikplay resize probe", vsync=False, msaa=2, ui_scale=1.0) as host:

        def settle() -> None:  # frames at the new size, then what reached the window
            for i in range(frames):
                host.step(app.build, dt=1 / 60, swap=i < frames - 1)
            w, h = host.framebuffer_size
            np.save(out / f"window_{w}x{h}.npy", host.read_window_pixels())
            host._glfw.swap_buffers(host.window)
            seen.append([w, h])

        for _ in range(frames):
            host.step(app.build, dt=1 / 60)
        for w, h in sizes:
            host._glfw.set_window_size(host.window, w, h)
            settle()
        for _ in range(2):  # F11: fullscreen, then back to the last window size
            host.step(app.build, dt=1 / 60, events=[Key("f11", True)])
            host.step(app.build, dt=1 / 60, events=[Key("f11", False)])
            follow_window_toggles(host, app)
            settle()
        error = host.ctx.error
    (out / "result.json").write_text(json.dumps({"sizes": seen, "gl_error": error}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
