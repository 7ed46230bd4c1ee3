"""The ``ikplay`` command: the playground window and its headless tools.

Subcommands are resolved lazily ("module:function"), so ``ikplay bench kinematics`` never imports
OpenGL and ``ikplay --help`` works on any machine. A subcommand whose issue has not landed yet
says so instead of failing.

The subcommands live here: :mod:`~app.cli.run` (the window, ``ikplay robot``),
:mod:`~app.cli.render`, :mod:`~app.cli.lesson` (``lesson``, ``check``), :mod:`~app.cli.replay`,
:mod:`~app.cli.plot`, :mod:`~app.cli.bench` (with :mod:`~app.cli.bench_viewer` and
:mod:`~app.cli.bench_render`), :mod:`~app.cli.soak`, :mod:`~app.cli.doctor`, the render demo
:mod:`~app.cli.demo`; :mod:`~app.cli.options` parses the arguments they share. This module
itself imports only the standard library, so ``ikplay --help`` never loads numpy or OpenGL.

May import: everything in ``app`` (the commands are the top of the layering).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Callable, Sequence

# One BLAS thread unless the user chose (set before any subcommand imports numpy): ikcore's
# matrices are small (tens to a few hundred rows) and llvmpipe rasterises on the same cores, so
# OpenBLAS' thread pool only competes. Measured on this 2-core machine under load: a 75×75 eigh
# 128 ms with the default threads, 4.1 ms with one; the humanoid drag's solve 105–116 ms vs 67–91 ms.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

# name -> (module:function taking argv, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("app.cli.run:run_window", "open the playground window (the default)"),
    "render": ("app.cli.render:main", "render a scene headless to PNG (EGL, no display needed)"),
    "replay": ("app.cli.replay:main", "replay a recorded session headless, writing PNGs and a solver log"),
    "check": (
        "app.cli.lesson:check_main",
        "validate a scene, URDF, DH or lesson file and print every problem found",
    ),
    "lesson": (
        "app.cli.lesson:main",
        "open a lesson (the lecture, step by step) or --export it as PNGs + a handout",
    ),
    "bench": ("app.cli.bench:main", "benchmarks: kinematics | solvers | analysis | viewer | all"),
    "plot": ("app.cli.plot:main", "headless plots: convergence | workspace"),
    "robots": ("ikcore.robots:main", "list the robot gallery (pip install ikplay[robots])"),
    "robot": ("app.cli.run:run_robot", "open a gallery robot in the window: ikplay robot NAME"),
}


def _resolve(spec: str) -> Callable[[list[str]], int] | None:
    module, func = spec.split(":")
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name and (exc.name == module or module.startswith(exc.name + ".")):
            return None
        raise
    return getattr(mod, func, None)


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser (subcommands parse their own arguments)."""
    ap = argparse.ArgumentParser(
        prog="ikplay",
        description="An interactive playground for inverse kinematics. Without a subcommand it "
        "opens the playground window.",
        epilog="Run `ikplay COMMAND --help` for a command's own options.",
    )
    ap.add_argument(
        "--solver",
        metavar="FILE",
        action="append",
        default=[],
        help="load your own solver from a Python file (may be repeated)",
    )
    ap.add_argument(
        "--ui-scale",
        metavar="S",
        default="auto",
        help="UI size factor for HiDPI screens; auto = the screen's content scale (also `ikplay render`)",
    )
    ap.add_argument("scene", nargs="?", help="scene file or preset name to open in the window")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")
    for name, (_, help_text) in COMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ikplay`` console script."""
    args = list(sys.argv[1:] if argv is None else argv)
    if args and args[0] in COMMANDS:
        name, rest = args[0], args[1:]
    elif args and args[0] in ("-h", "--help"):
        build_parser().print_help()
        return 0
    else:
        name, rest = "run", args
    fn = _resolve(COMMANDS[name][0])
    if fn is None:
        print(f"ikplay {name}: not yet available in this build", file=sys.stderr)
        return 2
    try:
        return int(fn(rest) or 0)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # the reader of our output went away (``ikplay check F | head -c3``): exit quietly
        from ikcore.io.check import silence_stdout

        silence_stdout()
        return 1


if __name__ == "__main__":
    sys.exit(main())
