"""``ikplay check FILE...``: validate scene, URDF and DH files and report every problem found.

For each file prints either ``ok: FILE: <summary>`` (bodies, DOF, sites, goals, solver), plus
any warnings as ``warning: ...`` lines, or one ``error: LOCATION: message`` line per problem
(``file:line`` for XML and text tables, ``file: $.json.path`` for JSON). Exit status: 0 when
every file is valid, 1 when any file has problems, 2 for bad usage.

Every file is opened by :func:`ikcore.io.opening.open_file`, the one loader the window and
``ikplay render`` use too: its kind is decided by :func:`~ikcore.io.opening.file_kind` (``.urdf``
/ ``.xml`` → URDF, ``.dh`` → DH text table, ``.json`` → a DH table when it says ``"format":
"dh"``, else a scene; ``.xacro`` is refused with the command that expands it; other names by
their content), only regular files are read (a FIFO or a device is refused, never waited on),
and a scene whose solver cannot take its goals is refused. Output to a closed pipe
(``ikplay check F | head -c3``) ends quietly. A bare name that is not a file is a
shipped preset (``ikplay check panda``), found where :func:`~ikcore.io.opening.preset_path` finds it.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TextIO

from ..errors import FileFormatError, IkError
from ..model import Model
from ._problems import problems_of
from .opening import file_kind, open_file, preset_path
from .scene import Scene

__all__ = ["check_file", "main", "silence_stdout"]


def _model_summary(m: Model) -> str:
    sites = ", ".join(m.site_names[:6]) + (", ..." if m.ns > 6 else "")
    return f"{m.nb} bodies, {m.nq} DOF, {m.ns} sites ({sites or 'none'})"


def _scene_summary(p: Path, scene: Scene) -> str:
    counts = Counter(
        g.kind.value if not (g.hard and g.priority == 0 and g.kind.value == "pose") else "foot_plant"
        for g in scene.goals
    )
    goals = ", ".join(f"{n} {k}" for k, n in counts.items()) or "none"
    return (
        f"ok: {p}: scene {scene.name!r}: model {scene.model.name!r}: {_model_summary(scene.model)}; "
        f"{len(scene.goals)} goal(s) ({goals}); solver {scene.solver!r}"
    )


def check_file(path: str | Path, *, root_free: bool = False) -> tuple[bool, list[str]]:
    """Validate one file (or a shipped preset by name, as ``ikplay NAME`` opens it). Returns
    ``(ok, lines)``: the report lines ``check`` prints.

    The file is opened by :func:`~ikcore.io.opening.open_file`, the loader the window and
    ``ikplay render`` use, so ``ok`` here means the window opens it, and each ``error:`` line is
    the message opening it would give.
    """
    p = Path(path)
    lines: list[str] = []
    if str(path).startswith("example-robot-data:"):  # a gallery robot by name
        return _check_gallery(str(path))
    try:
        if not p.exists() and not p.is_symlink() and not p.suffix and p.name == str(path):
            p = preset_path(str(path))  # UnknownNameError lists the presets
        scene = open_file(p, root_free=root_free)
        kind = file_kind(p)
        imp = None
        if kind == "urdf":  # for the summary's robot name and mimic joints
            from .urdf import import_urdf

            imp = import_urdf(p, root_free=root_free)
    except FileFormatError as exc:
        lines.extend(f"error: {loc}: {msg}" if loc else f"error: {msg}" for loc, msg in problems_of(exc))
        n = len(lines)
        lines.append(f"{p}: {n} problem{'s' if n != 1 else ''} found")
        return False, lines
    except IkError as exc:
        lines.append(f"error: {p}: {exc}")
        lines.append(f"{p}: 1 problem found")
        return False, lines
    if imp is not None:
        extra = f"; {len(imp.mimic)} mimic joint(s)" if imp.mimic else ""
        lines.append(f"ok: {p}: URDF robot {imp.robot_name!r}: {_model_summary(scene.model)}{extra}")
    elif kind in ("dh", "dh_json"):
        lines.append(f"ok: {p}: DH table {scene.model.name!r}: {_model_summary(scene.model)}")
    else:
        lines.append(_scene_summary(p, scene))
        if not scene.goals:
            lines.append(f"warning: {p}: $.goals: the scene has no goals (nothing to solve)")
    lines.extend(f"warning: {w}" for w in scene.warnings)
    if scene.visuals is not None:  # the window draws these links as capsules
        lines.extend(f"warning: {m}; drawn as capsules" for m in scene.visuals.missing)
    return True, lines


def _check_gallery(ref: str) -> tuple[bool, list[str]]:
    """``ikplay check example-robot-data:NAME``: the gallery robot's scene, as the window opens it."""
    from ..robots import gallery_scene, parse_reference

    try:
        scene = gallery_scene(parse_reference(ref))
    except FileFormatError as exc:
        lines = [f"error: {loc}: {msg}" if loc else f"error: {msg}" for loc, msg in problems_of(exc)]
        return False, [*lines, f"{ref}: {len(lines)} problem(s) found"]
    except IkError as exc:
        return False, [f"error: {ref}: {exc}", f"{ref}: 1 problem found"]
    return True, [_scene_summary(Path(ref), scene), *(f"warning: {w}" for w in scene.warnings)]


def main(
    argv: Sequence[str] | None = None,
    *,
    out: TextIO | None = None,
    check: Callable[..., tuple[bool, list[str]]] | None = None,
) -> int:
    """Entry point of ``ikplay check``; returns the exit status. ``check`` replaces
    :func:`check_file` per file (the app's ``ikplay check`` adds lesson files this way)."""
    check = check or check_file
    stream = out if out is not None else sys.stdout
    ap = argparse.ArgumentParser(
        prog="ikplay check",
        description="Validate scene (.json), URDF (.urdf) and DH (.dh, .json) files; print 'ok' with a "
        "summary or every problem with its location. Exit status 1 when any file has problems.",
    )
    ap.add_argument("files", nargs="+", metavar="FILE", help="files to check")
    ap.add_argument("--root-free", action="store_true", help="URDF: float the root link (6-DOF free joint)")
    ap.add_argument("-q", "--quiet", action="store_true", help="do not print warnings")
    try:
        args = ap.parse_args(list(sys.argv[1:] if argv is None else argv))
    except SystemExit as exc:
        return int(exc.code or 0)
    status = 0
    try:
        for f in args.files:
            ok, lines = check(f, root_free=args.root_free)
            for line in lines:
                if args.quiet and line.startswith("warning:"):
                    continue
                print(line, file=stream)
            if not ok:
                status = 1
        stream.flush()
    except BrokenPipeError:
        # the reader went away (``ikplay check F | head -c3``): stop quietly, as cat does.
        silence_stdout()
        return 1 if status == 0 else status
    return status


def silence_stdout() -> None:
    """After a broken pipe, point stdout at /dev/null so the interpreter's final flush of what
    is still buffered does not print a second BrokenPipeError at exit."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass


if __name__ == "__main__":
    sys.exit(main())
