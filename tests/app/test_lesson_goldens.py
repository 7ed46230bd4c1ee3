"""Goldens of lesson steps (EGL, never skipped): the lesson panel, the step's overlays and
formulas as the step sets them up, after its scripted motion. Steps whose picture does not
depend on a solver's wall-clock budget (FK sweeps and poses shown unsolved), and no analysis window.

After an intended change of the look run
``pytest tests/app/test_lesson_goldens.py --update-goldens`` and look at the new PNGs.
"""

from __future__ import annotations

import pytest

from app import lesson as L
from app.lesson_cli import prepared_state
from app.render_cli import render_state
from app.testing.pytest_plugin import GoldenChecker

SIZE = (800, 450)
GOLDEN_STEPS = (
    "joint-transform",
    "two-link-fk",
    "fk-compose",
    "error-metric",
    "jacobian",
    "singular",
    "prism-jacobian",
)


@pytest.mark.parametrize("step", GOLDEN_STEPS)
def test_golden_lesson_step(step: str, golden: GoldenChecker) -> None:
    lesson = L.load_lesson("lecture")
    state = prepared_state(lesson, lesson.index_of(step))
    golden.check(render_state(state, SIZE), f"lesson_{step}")


def test_golden_lesson_step_in_presentation_mode(golden: GoldenChecker) -> None:
    lesson = L.load_lesson("lecture")
    state = prepared_state(lesson, lesson.index_of("two-link-fk"), present=True)
    golden.check(render_state(state, (1280, 720)), "lesson_two-link-fk_present")
