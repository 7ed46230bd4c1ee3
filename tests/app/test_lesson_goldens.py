"""Goldens of lesson steps (EGL, never skipped): the lesson panel, the step's overlays and
formulas as the step sets them up, after its scripted motion. Steps whose picture does not
depend on a solver's wall-clock budget (FK sweeps and poses shown unsolved), and no analysis window.

After an intended change of the look run
``pytest tests/app/test_lesson_goldens.py --update-goldens`` and look at the new PNGs.
"""

from __future__ import annotations

import pytest

from app.cli.render import prepared_state, render_state
from app.features import lesson as L
from app.testing.pytest_plugin import GoldenChecker

SIZE = (1280, 720)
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


@pytest.mark.parametrize("present", [False, True])
@pytest.mark.parametrize("step", ["two-link-fk", "jacobian", "fk-compose"])
def test_the_lecture_labels_stay_inside_the_3d_view(step: str, present: bool) -> None:
    """Every label of the lecture overlays (θᵢ, lᵢ, e, ∂p/∂θᵢ) is drawn inside the 3D view: the
    framing leaves room for them (it clipped "θ₂ = 0.90 (52°)" at the view's right edge before)."""
    from imgui_bundle import imgui

    from app.hosts.headless import HeadlessHost
    from app.playground import Playground

    lesson = L.load_lesson("lecture")
    app = Playground(prepared_state(lesson, lesson.index_of(step), present=present))
    widths: list[tuple[str, float, float, float]] = []
    rect: list[tuple[int, int, int, int] | None] = [None]

    def build(frame):  # type: ignore[no-untyped-def]
        out = app.build(frame)
        widths[:] = [(t, x, y, imgui.calc_text_size(t).x) for t, x, y in app.lecture_labels]
        rect[0] = app._view_rect(frame.width, frame.height, frame.ui_scale)
        return out

    with HeadlessHost(*SIZE, msaa=0) as host:
        host.run(build, frames=3)
    x0, y0, w, h = rect[0] or (0, 0, *SIZE)
    assert widths, "the step draws lecture labels"
    for text, x, y, tw in widths:
        assert x0 <= x and x + tw <= x0 + w, (
            f"{text!r} at x = {x:.0f}..{x + tw:.0f} leaves the view {x0}..{x0 + w}"
        )
        assert y0 <= y <= y0 + h, f"{text!r} at y = {y:.0f} leaves the view {y0}..{y0 + h}"
