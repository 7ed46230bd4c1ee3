"""``ikplay check FILE...``: validate scene, URDF and DH files and report every problem found.

For each file prints either ``ok: FILE: <summary>`` (bodies, DOF, sites, goals, solver), plus
any warnings as ``warning: ...`` lines, or one ``error: LOCATION: message`` line per problem
(``file:line`` for XML and text tables, ``file: $.json.path`` for JSON). Exit status: 0 when
every file is valid, 1 when any file has problems, 2 for bad usage.

The kind of file is decided by its name (``.urdf`` / ``.xml`` / ``.xacro`` → URDF, ``.dh`` →
DH text table, ``.json`` → a DH table when it says ``"format": "dh"``, else a scene) or, for
other names, by its content. A bare name that is not a file is a shipped preset (``ikplay check
panda``), found where :func:`~ikcore.io.scene.preset_path` finds it.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

from ..errors import FileFormatError, IkError
from ..model import Model
from ._common import MAX_FILE_BYTES, parse_json, problems_of, read_text
from .dh_file import dh_from_dict, dh_from_text
from .scene import Scene, load_scene, preset_path
from .urdf import import_urdf

__all__ = ["check_file", "main"]


def _kind(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix in (".urdf", ".xml", ".xacro"):
        return "urdf"
    if suffix == ".dh":
        return "dh"
    if suffix == ".json":
        return "json"
    if suffix in (".toml", ".yaml", ".yml"):
        return "unsupported"
    try:
        with open(path, "rb") as fh:
            head = fh.read(512).lstrip()
    except OSError:
        return "json"
    if head.startswith(b"<"):
        return "urdf"
    if head.startswith(b"{"):
        return "json"
    return "dh"


def _model_summary(m: Model) -> str:
    sites = ", ".join(m.site_names[:6]) + (", ..." if m.ns > 6 else "")
    return f"{m.nb} bodies, {m.nq} DOF, {m.ns} sites ({sites or 'none'})"


def _solver_problem(scene: Scene) -> str:
    """Why the scene's solver cannot take its goals ("" when it can, or when unknown)."""
    from .scene import _solver_registry

    reg = _solver_registry()
    if reg is None or scene.solver not in reg or not scene.goals:
        return ""
    check = getattr(reg[scene.solver], "check_problem", None)
    if check is None:
        return ""
    try:
        check(scene.problem())
    except IkError as exc:
        return str(exc)
    return ""


def check_file(path: str | Path, *, root_free: bool = False) -> tuple[bool, list[str]]:
    """Validate one file (or a shipped preset by name, as ``ikplay NAME`` opens it). Returns
    ``(ok, lines)``: the report lines ``check`` prints."""
    p = Path(path)
    lines: list[str] = []
    try:
        if not p.exists() and not p.suffix and p.name == str(path):
            p = preset_path(str(path))  # UnknownNameError lists the presets
        kind = _kind(p)
        if kind == "unsupported":
            raise FileFormatError(f"{p.suffix} files are not supported; scenes are JSON (.json)", str(p))
        if kind == "urdf":
            imp = import_urdf(p, root_free=root_free)
            extra = f"; {len(imp.mimic)} mimic joint(s)" if imp.mimic else ""
            lines.append(f"ok: {p}: URDF robot {imp.robot_name!r}: {_model_summary(imp.model)}{extra}")
            lines.extend(f"warning: {w}" for w in imp.warnings)
            return True, lines
        if kind == "dh":
            m = dh_from_text(read_text(p, what="DH file"), location=str(p))
            lines.append(f"ok: {p}: DH table {m.name!r}: {_model_summary(m)}")
            return True, lines
        data = parse_json(read_text(p, max_bytes=MAX_FILE_BYTES, what="file"), str(p))
        if isinstance(data, dict) and data.get("format") == "dh":
            m = dh_from_dict(data, location=str(p))
            lines.append(f"ok: {p}: DH table {m.name!r}: {_model_summary(m)}")
            return True, lines
        scene = load_scene(p)
    except FileFormatError as exc:
        lines.extend(f"error: {loc}: {msg}" if loc else f"error: {msg}" for loc, msg in problems_of(exc))
        n = len(lines)
        lines.append(f"{p}: {n} problem{'s' if n != 1 else ''} found")
        return False, lines
    except IkError as exc:
        lines.append(f"error: {p}: {exc}")
        return False, lines
    solver_problem = _solver_problem(scene)
    if solver_problem:
        lines.append(f"error: {p}: $.solver.name: {solver_problem}")
        lines.append(f"{p}: 1 problem found")
        return False, lines
    counts = Counter(
        g.kind.value if not (g.hard and g.priority == 0 and g.kind.value == "pose") else "foot_plant"
        for g in scene.goals
    )
    goals = ", ".join(f"{n} {k}" for k, n in counts.items()) or "none"
    lines.append(
        f"ok: {p}: scene {scene.name!r}: model {scene.model.name!r}: {_model_summary(scene.model)}; "
        f"{len(scene.goals)} goal(s) ({goals}); solver {scene.solver!r}"
    )
    if not scene.goals:
        lines.append(f"warning: {p}: $.goals: the scene has no goals (nothing to solve)")
    lines.extend(f"warning: {w}" for w in scene.warnings)
    return True, lines


def main(argv: Sequence[str] | None = None, *, out: TextIO | None = None) -> int:
    """Entry point of ``ikplay check``; returns the exit status."""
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
    for f in args.files:
        ok, lines = check_file(f, root_free=args.root_free)
        for line in lines:
            if args.quiet and line.startswith("warning:"):
                continue
            print(line, file=stream)
        if not ok:
            status = 1
    return status


if __name__ == "__main__":
    sys.exit(main())
