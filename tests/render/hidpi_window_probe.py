"""Subprocess side of ``test_window_hidpi_xvfb.py``: make the X display report 192 dpi (a 200 %
screen: ``Xft.dpi`` in the root window's ``RESOURCE_MANAGER``, where glfw reads the content
scale on X11), open the playground window with the automatic UI scale, draw a few frames and
save what ``capture()`` returned.

Usage: ``python -m tests.render.hidpi_window_probe WIDTH HEIGHT OUT_DIR``. Writes ``capture.npy``
and ``result.json`` (content scale, UI scale, window and framebuffer sizes, GL error). Only for a
private Xvfb display (it changes the display's resource database). Never creates an EGL context.
"""

import ctypes
import ctypes.util
import json
import sys
from pathlib import Path

import numpy as np

from app.features.scenes import load_preset
from app.hosts.window import WindowHost
from app.playground import Playground


def set_xft_dpi(dpi: int) -> None:
    """Put ``Xft.dpi: DPI`` in the root window's RESOURCE_MANAGER property (what xrdb does)."""
    x11 = ctypes.CDLL(ctypes.util.find_library("X11") or "libX11.so.6")
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XDefaultRootWindow.restype = ctypes.c_ulong
    x11.XDefaultRootWindow.argtypes = [ctypes.c_void_p]
    x11.XInternAtom.restype = ctypes.c_ulong
    x11.XInternAtom.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int]
    x11.XChangeProperty.argtypes = [
        ctypes.c_void_p,
        ctypes.c_ulong,
        ctypes.c_ulong,
        ctypes.c_ulong,
        ctypes.c_int,
        ctypes.c_int,
        ctypes.c_char_p,
        ctypes.c_int,
    ]
    x11.XFlush.argtypes = [ctypes.c_void_p]
    d = x11.XOpenDisplay(None)
    if not d:
        raise RuntimeError("cannot open the X display")
    data = f"Xft.dpi:\t{dpi}\n".encode()
    xa_string, prop_mode_replace = 31, 0
    atom = x11.XInternAtom(d, b"RESOURCE_MANAGER", 0)
    x11.XChangeProperty(d, x11.XDefaultRootWindow(d), atom, xa_string, 8, prop_mode_replace, data, len(data))
    x11.XFlush(d)  # the connection stays open: when its last client leaves, Xvfb resets the property


def main(argv: list[str]) -> int:
    w, h, out = int(argv[0]), int(argv[1]), Path(argv[2])
    set_xft_dpi(192)
    app = Playground(load_preset("two_link"))
    with WindowHost(w, h, "ikplay hidpi probe", vsync=False, msaa=2) as host:
        for _ in range(3):
            host.step(app.build, dt=1 / 60, events=[])
        np.save(out / "capture.npy", host.capture(app.build, dt=1 / 60))
        result = {
            "content_scale": host.content_scale(),
            "ui_scale": host.ui_scale,
            "window_size": list(host._glfw.get_window_size(host.window)),
            "framebuffer_size": list(host.framebuffer_size),
            "gl_error": host.ctx.error,
        }
    (out / "result.json").write_text(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
