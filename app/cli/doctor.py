"""Checks the machine before `make run` / `make test`, and says exactly what to install.

``python -m app.cli.doctor --gl`` verifies that a headless OpenGL 3.3+ context can be created through
EGL (Mesa's llvmpipe is enough); ``--xvfb`` that the window tests can run: the ``Xvfb`` X server
(the tests start a private one; the HiDPI test always does), Xlib (glfw's X11 backend) and the
GLX library (the window's OpenGL context); ``--window`` only reports whether a display is
available. ``make test`` runs ``--gl --xvfb`` first, so a machine without them stops in a second
with one ``apt-get`` line for everything missing, instead of failing the window tests minutes in.
Every missing piece is listed at once, with one install command for all of them. Exit status 0
when everything needed is there, 1 with the explanation otherwise.
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import os
import shutil
import sys
from dataclasses import dataclass

#: Debian/Ubuntu packages of headless rendering through EGL (Mesa)
EGL_PACKAGES = ("libegl1", "libgl1-mesa-dri", "libgles2")


@dataclass(frozen=True)
class Missing:
    """Something the machine lacks: what it is and needs it, and the Debian/Ubuntu packages."""

    what: str
    packages: tuple[str, ...]


def check_gl() -> Missing | None:
    """None when an EGL OpenGL >= 3.3 context can be created, else what is wrong (EGL/Mesa)."""
    try:
        import moderngl
    except ImportError as exc:  # pragma: no cover - only on a broken install
        return Missing(f"moderngl is not importable ({exc}); run `make setup` again", ())
    try:
        ctx = moderngl.create_standalone_context(backend="egl")
    except Exception as exc:
        return Missing(f"cannot create an OpenGL context through EGL: {exc}", EGL_PACKAGES)
    try:
        if ctx.version_code < 330:
            return Missing(f"OpenGL {ctx.version_code} is too old (3.3 needed)", EGL_PACKAGES)
    finally:
        ctx.release()
    return None


def _loadable(soname: str, short: str) -> bool:
    """True when the shared library ``soname`` (e.g. ``libX11.so.6``) can be loaded."""
    try:
        ctypes.CDLL(soname)
        return True
    except OSError:
        return ctypes.util.find_library(short) is not None


def check_window_tests() -> list[Missing]:
    """What the window tests (a real glfw window under a private Xvfb) need and do not find."""
    out = []
    if shutil.which("Xvfb") is None:
        out.append(Missing("Xvfb is not installed (the window tests run a private X server)", ("xvfb",)))
    if not _loadable("libX11.so.6", "X11"):
        out.append(Missing("Xlib (libX11.so.6) is missing (glfw's X11 window backend)", ("libx11-6",)))
    if not _loadable("libGL.so.1", "GL"):
        out.append(Missing("libGL.so.1 is missing (the window's GLX OpenGL context)", ("libgl1",)))
    return out


def install_line(missing: list[Missing]) -> str:
    """The one ``sudo apt-get install -y ...`` command for everything in ``missing``."""
    packages = dict.fromkeys(p for m in missing for p in m.packages)
    return "sudo apt-get install -y " + " ".join(packages)


def has_display() -> bool:
    """True when an X11 or Wayland display is available for a window."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def main(argv: list[str] | None = None) -> int:
    """Command-line entry: ``python -m app.cli.doctor [--gl] [--xvfb] [--window]``."""
    ap = argparse.ArgumentParser(prog="python -m app.cli.doctor", description=__doc__)
    ap.add_argument("--gl", action="store_true", help="check headless OpenGL (EGL)")
    ap.add_argument("--xvfb", action="store_true", help="check what the window tests need (Xvfb, Xlib, GLX)")
    ap.add_argument("--window", action="store_true", help="check for a display")
    args = ap.parse_args(argv)
    missing: list[Missing] = []
    gl = check_gl() if args.gl else None
    if gl is not None:
        missing.append(gl)
    if args.xvfb:
        missing += check_window_tests()
    if missing:
        lines = "\n".join(f"  - {m.what}" for m in missing)
        fix = (
            f"Install what is missing with:\n    {install_line(missing)}\n"
            if any(m.packages for m in missing)
            else ""
        )
        egl = (
            "(any OpenGL 3.3+ EGL driver works; Mesa's llvmpipe needs no GPU)\n" if gl and gl.packages else ""
        )
        print(
            f"ikplay: this machine cannot run the tests yet:\n{lines}\n{fix}{egl}then run `make test` again.",
            file=sys.stderr,
        )
        return 1
    if args.window and not has_display():
        print(
            "ikplay: no display found (DISPLAY / WAYLAND_DISPLAY unset). The playground window needs a\n"
            "desktop session; headless, render a picture instead:\n"
            "    .venv/bin/ikplay render two_link -o two_link.png",
            file=sys.stderr,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
