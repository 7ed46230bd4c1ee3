"""Lesson mode through the real frame (EGL): every step of the shipped lecture opens, plays its
scripted motion without a solver error and renders a picture that is not blank; a walk through
the whole lesson with PageDown / arrow key events; ``ikplay render --lesson`` and
``ikplay lesson --export``."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import moderngl
import numpy as np
import pytest

from app.base.events import Key
from app.base.state import UiToggles
from app.features import lesson as L
from app.hosts.headless import HeadlessHost
from app.loop import update
from app.loop.session import seed_everything
from app.playground import Playground

SIZE = (640, 400)
LECTURE = L.load_lesson("lecture")
_SOLVER_TROUBLE = ("solver ", "IkError", "Error:", "internal error", "step mode:", "could not")


@pytest.fixture(scope="module")
def lesson_host(gl_ctx: moderngl.Context) -> Iterator[HeadlessHost]:
    with HeadlessHost(*SIZE, ctx=gl_ctx) as h:
        yield h


def _trouble(state: object) -> str:
    msg = f"{state.message} {state.error}"  # type: ignore[attr-defined]
    return msg if any(t in msg for t in _SOLVER_TROUBLE) else ""


@pytest.mark.parametrize("index", range(len(LECTURE.steps)), ids=[s.id for s in LECTURE.steps])
def test_every_step_opens_plays_its_motion_and_renders(index: int, lesson_host: HeadlessHost) -> None:
    step = LECTURE.steps[index]
    state = L.step_state(LECTURE, index, UiToggles())
    assert not _trouble(state), _trouble(state)
    assert state.result is not None or state.pose_check is not None or state.stepper is not None
    ticks = 0
    while state.lesson.motion_running:  # the motion's ticks, each checked for solver trouble
        update.apply(state, L.motion_actions(state, 1 / 20))
        ticks += 1
        assert not _trouble(state), f"tick {ticks}: {_trouble(state)}"
    if step.motion is not None:
        assert ticks >= 1 and state.lesson.clock == step.motion.duration
    seed_everything(0)
    app = Playground(state)
    lesson_host.run(app.build, frames=2)
    assert not _trouble(app.state), _trouble(app.state)
    img = lesson_host.read_pixels(3)
    x, y, w, h = app._view_rect(*SIZE)
    view = img[y : y + h, x : x + w].reshape(-1, 3)
    colours = len(np.unique(view.astype(np.uint32) @ np.array([1, 256, 65536], dtype=np.uint32)))
    assert colours > 150, f"the 3D view looks blank ({colours} colours)"
    panel = img[y : y + h // 2, : max(x, 1)]
    assert panel.std() > 10, "the lesson panel is blank"


def _press(host: HeadlessHost, app: Playground, key: str, dt: float = 1 / 30) -> None:
    host.frame([Key(key, True), Key(key, False)], dt, app.build)
    while host.runner.pending_events:
        host.frame([], dt, app.build)


def test_walk_through_the_whole_lesson_with_key_events(lesson_host: HeadlessHost) -> None:
    app = Playground(L.step_state(LECTURE, 0, UiToggles()))
    lesson_host.run(app.build, frames=2)
    n = len(LECTURE.steps)
    for k in range(1, n):
        prev_step_mode = app.state.ui.step_mode
        key = "page_down" if prev_step_mode or k % 2 else "right"  # a clicker sends either
        _press(lesson_host, app, key)
        st = app.state
        step = LECTURE.steps[k]
        assert st.lesson is not None and st.lesson.index == k, f"{key} did not open step {k + 1}"
        assert st.model is step.scene.model and st.formulas == step.formulas
        assert all(getattr(st.ui, t) == v for t, v in step.view.items()), step.id
        if step.motion is not None and step.motion.kind != "timeline":
            assert st.lesson.clock > 0  # the motion runs from the frames' dt
        assert not _trouble(st), f"step {step.id}: {_trouble(st)}"
    _press(lesson_host, app, "page_down")
    assert app.state.lesson.index == n - 1 and "last step" in app.state.message
    _press(lesson_host, app, "page_up")
    assert app.state.lesson.index == n - 2
    newton = LECTURE.index_of("newton")  # a step-mode step: Right steps the solver there
    app.dispatch(__import__("app.base.actions", fromlist=["LessonGo"]).LessonGo(newton))
    lesson_host.run(app.build, frames=1)
    it = app.state.stepper.index
    _press(lesson_host, app, "right")
    assert app.state.lesson.index == newton and app.state.stepper.index >= it


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_render_a_lesson_step_from_the_command_line(tmp_path: Path) -> None:
    out = tmp_path / "step.png"
    r = _cli("render", "--lesson", "lecture", "--step", "two-link-fk", "--size", "320x200", "-o", str(out))
    assert r.returncode == 0, r.stderr
    from PIL import Image

    assert Image.open(out).size == (320, 200)
    r = _cli("render", "--lesson", "lecture", "--step", "99", "-o", str(out))
    assert r.returncode == 1 and "steps 1.." in r.stderr


def test_export_writes_every_step_and_a_handout(tmp_path: Path) -> None:
    src = {
        "format": "ikplay-lesson",
        "version": 1,
        "title": "Handout test",
        "steps": [
            {
                "id": "fk",
                "title": "FK",
                "scene": "two_link",
                "q": [0.0, 0.0],
                "solve": False,
                "text": ["The tip of the arm.", "• θ₁ first"],
                "formulas": ["two_link_fk"],
                "concepts": ["two-link-fk"],
            },
            {"id": "ik", "title": "IK", "targets": [[1.0, 0.0, 1.0]], "text": "Solved."},
        ],
    }
    f = tmp_path / "mine.json"
    f.write_text(json.dumps(src), encoding="utf-8")
    out = tmp_path / "handout"
    r = _cli("lesson", str(f), "--export", str(out), "--size", "320x200")
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.glob("*.png")) == ["01-fk.png", "02-ik.png"]
    md = (out / "mine.md").read_text(encoding="utf-8")
    assert "# Handout test" in md and "## 1. FK" in md and "![FK](01-fk.png)" in md
    assert "- θ₁ first" in md and "## 2. IK" in md
    # the formula with the step's numbers (θ₁ = θ₂ = 0: the arm straight up, p_z = 2 m)
    assert "**The 2-link arm's forward kinematics" in md and "p_x = l₁ sin θ₁ + l₂ sin(θ₁+θ₂)" in md
    assert "= 2.000 m" in md
