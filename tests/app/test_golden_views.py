"""Goldens of the main views and deterministic headless rendering (EGL, never skipped).

The goldens live in ``tests/app/goldens/``. After an intended change of the viewer's look run
``pytest tests/app/test_golden_views.py --update-goldens`` and look at the new PNGs.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from app.base.camera import view_camera
from app.base.state import AppState
from app.cli.render import render_state
from app.features.scenes import load_preset
from app.testing.pytest_plugin import GoldenChecker

SIZE = (640, 400)


def _render(args: list[str], out: Path) -> bytes:
    r = subprocess.run(
        [sys.executable, "-m", "app.cli", "render", *args, "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    return out.read_bytes()


def test_render_twice_in_separate_processes_gives_identical_bytes(tmp_path: Path) -> None:
    args = ["panda", "--size", "320x200", "--view", "front"]
    a = _render(args, tmp_path / "a.png")
    b = _render(args, tmp_path / "b.png")
    assert a == b and len(a) > 1000


def _state(name: str, panels: bool = True) -> AppState:
    state = load_preset(name)
    state.ui.panels = panels
    return state


def test_golden_two_link_with_panels(golden: GoldenChecker) -> None:
    golden.check(render_state(_state("two_link"), SIZE), "two_link_panels")


def test_golden_panda_3d(golden: GoldenChecker) -> None:
    golden.check(render_state(_state("panda", panels=False), SIZE), "panda_3d")


def test_golden_panda_top_view(golden: GoldenChecker) -> None:
    state = _state("panda", panels=False)
    state.camera = view_camera(state.camera, "top")
    golden.check(render_state(state, SIZE), "panda_top")


def test_golden_humanoid_framed_at_start(golden: GoldenChecker) -> None:
    """The humanoid as it opens: the whole figure (its head and raised hand are balls) framed
    with the margin (the head touched the top edge before the framing counted the balls' size).
    Without the ghosts and the workspace: their searches run within time budgets."""
    state = _state("humanoid", panels=False)
    state.ui.show_solutions = state.ui.show_workspace = False
    golden.check(render_state(state, SIZE), "humanoid_start")
