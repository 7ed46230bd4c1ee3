"""Lesson commands: ``ikplay lesson [NAME] [--step K] [--export DIR]``, the lesson part of
``ikplay render --lesson NAME --step K`` and of ``ikplay check LESSON.json``.

``ikplay lesson`` opens the window on a lesson (default: the shipped lecture) at step K (1-based,
or a step id). ``--export DIR`` draws every step headless instead (EGL, no display needed) to
``DIR/NN-ID.png`` and writes ``DIR/NAME.md``, a Markdown handout with every step's title, text,
formulas and picture. Pictures show a step after its scripted motion has played (the same
motion ticks the window runs, 20 per second), so they are reproducible.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

from app.cli.options import parse_size, parse_step
from app.cli.render import prepared_state, render_step
from app.features import lesson as L


def _formula_text(state: Any, fid: str) -> str:
    """A formula as handout text with the step's numbers (:meth:`app.features.formulas.context.Formula.text`:
    the title, the lecture's form, today's numbers)."""
    from app.features import formulas

    return formulas.formula(fid, state).text()


def export_lesson(lesson: L.Lesson, folder: str | Path, size: tuple[int, int] = (1280, 720)) -> Path:
    """Every step as ``NN-ID.png`` plus the Markdown handout ``NAME.md`` in ``folder``; returns
    the handout's path."""
    from app.hosts.headless import HeadlessHost

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    lines = [f"# {lesson.title}", ""]
    if lesson.description:
        lines += [lesson.description, ""]
    concept_text = dict(L.CONCEPTS)
    with HeadlessHost(*size) as host:
        for k, step in enumerate(lesson.steps):
            png = f"{k + 1:02d}-{step.id}.png"
            state = prepared_state(lesson, k)
            formulas = [_formula_text(state, fid) for fid in step.formulas]  # before the frames
            render_step(lesson, k, out / png, size, host=host, state=state)
            lines += [f"## {k + 1}. {step.title}", ""]
            for para in step.text:
                lines += [f"- {para[2:]}" if para.startswith(("• ", "- ", "* ")) else para, ""]
            for text in formulas:  # its title, then the formula and today's numbers as code
                title, *rest = text.splitlines() or [""]
                lines += [f"**{title}**", "", *(f"    {line}" for line in rest), ""]
            lines += [f"![{step.title}]({png})", ""]
            if step.concepts:
                lines += ["*Lecture:* " + "; ".join(concept_text[c] for c in step.concepts), ""]
    handout = out / f"{lesson.name}.md"
    handout.write_text("\n".join(lines), encoding="utf-8")
    return handout


def main(argv: Sequence[str]) -> int:
    """``ikplay lesson``: the window on a lesson, or ``--export DIR`` headless."""
    ap = argparse.ArgumentParser(prog="ikplay lesson", description=__doc__)
    ap.add_argument("lesson", nargs="?", default=L.DEFAULT_LESSON, help="shipped lesson name or lesson file")
    ap.add_argument("--step", default=None, help="step to open: 1-based number or step id")
    ap.add_argument(
        "--export", metavar="DIR", default=None, help="write every step as PNG + a Markdown handout"
    )
    ap.add_argument("--size", default=None, help="WxH pixels (window, or the exported pictures: 1280x720)")
    ap.add_argument(
        "--present", action="store_true", help="presentation mode (projector colours, large text)"
    )
    args = ap.parse_args(list(argv))
    from app.hosts.errors import HostError
    from ikcore import IkError

    try:
        lesson = L.load_lesson(args.lesson)
        index = parse_step(lesson, args.step)
        if args.export:
            handout = export_lesson(lesson, args.export, parse_size(args.size or "1280x720"))
            print(f"wrote {len(lesson.steps)} pictures and {handout}")
            return 0
    except (IkError, HostError, ValueError, OSError) as exc:
        print(f"ikplay lesson: {exc}", file=sys.stderr)
        return 1
    from app.cli.run import run_window

    window_args = ["--lesson", str(lesson.source or args.lesson), "--step", str(index + 1)]
    if args.size:
        window_args += ["--size", args.size]
    if args.present:
        window_args.append("--present")
    return run_window(window_args)


# ------------------------------------------------------------------------------- ikplay check


def check_lesson_file(path: str | Path) -> tuple[bool, list[str]]:
    """``ikplay check`` for a lesson file: ``ok`` with a summary, or one located ``error:`` line
    per problem (the same messages opening the lesson gives)."""
    from ikcore.errors import FileFormatError, IkError
    from ikcore.io import problems_of

    p = Path(path)
    try:
        lesson = L.load_lesson(p)
    except FileFormatError as exc:
        lines = [f"error: {loc}: {msg}" if loc else f"error: {msg}" for loc, msg in problems_of(exc)]
        n = len(lines)
        return False, [*lines, f"{p}: {n} problem{'s' if n != 1 else ''} found"]
    except IkError as exc:
        return False, [f"error: {p}: {exc}", f"{p}: 1 problem found"]
    covered = {c for s in lesson.steps for c in s.concepts}
    lines = [
        f"ok: {p}: lesson {lesson.title!r}: {len(lesson.steps)} steps; "
        f"{len(covered)} of {len(L.CONCEPT_IDS)} lecture concepts; "
        f"{sum(s.motion is not None for s in lesson.steps)} scripted motions"
    ]
    return True, lines


def check_any(path: str | Path, *, root_free: bool = False) -> tuple[bool, list[str]]:
    """``ikplay check``'s per-file check: a lesson file here, anything else as ikcore checks it."""
    from ikcore.io.check import check_file

    if L.is_lesson_file(path):
        return check_lesson_file(path)
    return check_file(path, root_free=root_free)


def check_main(argv: Sequence[str] | None = None, *, out: TextIO | None = None) -> int:
    """``ikplay check FILE...`` with lesson files too (the ikcore command, which knows no app)."""
    from ikcore.io.check import main as ikcore_check

    return ikcore_check(argv, out=out, check=check_any)
