"""``ikplay render SCENE [-o out.png] [--size WxH] [--panels on|off]``: a headless picture.

Renders through EGL (no display needed) after solving the scene's default goals. Deterministic:
the same scene and build give the same pixels on the same renderer (no clock is read; timings
are left out of the status bar).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def parse_size(text: str) -> tuple[int, int]:
    """``"1280x720"`` → (1280, 720); raises ValueError with the expected form."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"size must look like 1280x720, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise ValueError(f"size {w}x{h} out of range (16..8192 per side)")
    return w, h


def render_scene(
    scene: str, out: Path, size: tuple[int, int] = (1280, 720), panels: bool = True, frames: int = 3
) -> Path:
    """Render ``scene`` (a preset name) to ``out`` and return the path."""
    from app.hosts.headless import HeadlessHost
    from app.playground import Playground
    from app.scenes import open_scene

    state = open_scene(scene)
    state.ui.panels = panels
    app = Playground(state)
    with HeadlessHost(*size) as host:
        host.run(app.build, frames=frames)
        return host.save_png(out)


def main(argv: list[str]) -> int:
    """Command-line entry."""
    ap = argparse.ArgumentParser(prog="ikplay render", description=__doc__)
    ap.add_argument("scene", help="preset name or scene file")
    ap.add_argument("-o", "--output", default=None, help="PNG path (default: SCENE.png)")
    ap.add_argument("--size", default="1280x720", help="WxH pixels")
    ap.add_argument("--panels", choices=["on", "off"], default="on")
    args = ap.parse_args(argv)
    from app.hosts.errors import HostError
    from ikcore import IkError

    try:
        size = parse_size(args.size)
        out = Path(args.output or f"{Path(args.scene).stem}.png")
        path = render_scene(args.scene, out, size, args.panels == "on")
    except (IkError, HostError, ValueError) as exc:
        print(f"ikplay render: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {path}")
    return 0
