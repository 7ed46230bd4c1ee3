"""``ikplay`` (no subcommand): open the playground window."""

from __future__ import annotations

import argparse
import sys

from app.doctor import has_display


def run_window(argv: list[str]) -> int:
    """Open the playground on a preset; without a display, say so and suggest ``ikplay render``."""
    ap = argparse.ArgumentParser(prog="ikplay", description="open the playground window")
    ap.add_argument("scene", nargs="?", default="two_link", help="preset name (see the File menu)")
    ap.add_argument("--solver", metavar="FILE", action="append", default=[], help="load your own solver file")
    ap.add_argument("--size", default="1280x760", help="window size WxH")
    args = ap.parse_args(argv)
    if not has_display():
        print(
            "ikplay: no display found (DISPLAY / WAYLAND_DISPLAY unset), so the playground window cannot\n"
            "open here. Render a picture headless instead:\n"
            f"    ikplay render {args.scene} -o {args.scene}.png",
            file=sys.stderr,
        )
        return 1
    from app.hosts.errors import HostError
    from app.playground import Playground
    from app.scenes import open_scene
    from ikcore import IkError

    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        print(f"ikplay: --size must look like 1280x760, got {args.size!r}", file=sys.stderr)
        return 2
    try:
        state = open_scene(args.scene)
    except IkError as exc:
        print(f"ikplay: {exc}", file=sys.stderr)
        return 2
    try:
        from app.hosts.window import WindowHost

        with WindowHost(w, h, title=f"ikplay — {args.scene}") as host:
            app = Playground(state, live=True)
            host.run(app.build)
    except HostError as exc:
        print(
            f"ikplay: {exc}\nHeadless instead: ikplay render {args.scene} -o {args.scene}.png",
            file=sys.stderr,
        )
        return 1
    return 0
