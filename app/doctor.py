"""Checks the machine before `make run` / `make test`, and says exactly what to install.

``python -m app.doctor --gl`` verifies that a headless OpenGL 3.3+ context can be created through
EGL (Mesa's llvmpipe is enough); ``--window`` only reports whether a display is available.
Exit status 0 when everything needed is there, 1 with an explanation otherwise.
"""

from __future__ import annotations

import argparse
import os
import sys

EGL_HINT = (
    "ikplay renders headless through EGL (Mesa). Install it with:\n"
    "    sudo apt-get install -y libegl1 libgl1-mesa-dri libgles2\n"
    "(any OpenGL 3.3+ EGL driver works; Mesa's llvmpipe needs no GPU)"
)


def check_gl() -> str | None:
    """Return None when an EGL OpenGL >= 3.3 context can be created, else a message."""
    try:
        import moderngl
    except ImportError as exc:  # pragma: no cover - only on a broken install
        return f"moderngl is not importable ({exc}); run `make setup` again"
    try:
        ctx = moderngl.create_standalone_context(backend="egl")
    except Exception as exc:
        return f"cannot create an OpenGL context through EGL: {exc}\n{EGL_HINT}"
    try:
        if ctx.version_code < 330:
            return f"OpenGL {ctx.version_code} is too old (3.3 needed).\n{EGL_HINT}"
    finally:
        ctx.release()
    return None


def has_display() -> bool:
    """True when an X11 or Wayland display is available for a window."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def main(argv: list[str] | None = None) -> int:
    """Command-line entry: ``python -m app.doctor [--gl] [--window]``."""
    ap = argparse.ArgumentParser(prog="python -m app.doctor", description=__doc__)
    ap.add_argument("--gl", action="store_true", help="check headless OpenGL (EGL)")
    ap.add_argument("--window", action="store_true", help="check for a display")
    args = ap.parse_args(argv)
    if args.gl:
        problem = check_gl()
        if problem:
            print(f"ikplay: {problem}", file=sys.stderr)
            return 1
    if args.window and not has_display():
        print(
            "ikplay: no display found (DISPLAY / WAYLAND_DISPLAY unset). The playground window needs a\n"
            "desktop session; headless, render a picture instead:\n"
            "    .venv/bin/ikplay render assets/scenes/two_link.json -o two_link.png",
            file=sys.stderr,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
