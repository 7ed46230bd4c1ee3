"""Issue 18 / 13: a live window bounds each frame's drag solve (``LIVE_DRAG_TIME_BUDGET``) so the
humanoid's prioritized solve does not take the whole frame; a solve cut short keeps its hard goals,
goes on while the pointer holds still, and is finished when the drag ends."""

from __future__ import annotations

import pytest

from app import playground
from app.base import state as app_state
from app.cli.bench_viewer import _DRAG_GOAL, _drag_script, _hard_error
from app.features.scenes import open_scene
from app.hosts.headless import HeadlessHost
from app.playground import Playground
from ikcore.problem import Status


def _grab(host: HeadlessHost, app: Playground, moves: int) -> list:  # type: ignore[type-arg]
    for _ in range(3):
        host.frame([], 1 / 60, app.build)
    script = _drag_script(app, *host.size, moves, _DRAG_GOAL["humanoid"], (200.0, 150.0))
    for ev in script[:2]:
        host.frame(ev, 1 / 60, app.build)
    assert app.state.drag is not None
    return script


def test_a_drag_makes_progress_when_set_up_alone_spends_the_frame_budget(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    # a loaded machine: the solver's set-up takes longer than the frame's budget, so the solve
    # would end before its first iteration, every frame; it is redone with the drag budget
    monkeypatch.setattr(playground, "LIVE_DRAG_TIME_BUDGET", 1e-9)
    with HeadlessHost(640, 400, msaa=0) as host:
        app = Playground(open_scene("humanoid"), live=True)
        script = _grab(host, app, 6)
        moved = 0
        for ev in script[2:-1]:
            host.frame(ev, 1 / 60, app.build)
            res = app.state.result
            # (the loop's first point is where the press grabbed: met at once)
            assert res.iterations >= 1 or res.status is Status.CONVERGED, "the hand follows the target"
            assert _hard_error(res) <= 1e-6, "the feet stay planted"
            moved += res.iterations >= 1
        assert moved >= 4


def test_a_cut_short_drag_solve_goes_on_while_held_and_is_finished_at_release(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    # every drag solve runs out (no time at all), so only the catch-up solves can finish it
    monkeypatch.setattr(playground, "LIVE_DRAG_TIME_BUDGET", 1e-9)
    monkeypatch.setattr(app_state, "DRAG_TIME_BUDGET", 1e-9)
    with HeadlessHost(640, 400, msaa=0) as host:
        app = Playground(open_scene("humanoid"), live=True)
        app.state.time_budget = 30.0  # the release's solve: generous on a loaded machine
        script = _grab(host, app, 3)
        for ev in script[2:-1]:
            host.frame(ev, 1 / 60, app.build)
        assert app.state.result.status is Status.TIME_BUDGET
        held = app.state.result
        host.frame([], 1 / 60, app.build)  # the pointer holds still: the solve goes on
        assert app.state.result is not held and app.state.drag is not None
        host.frame(script[-1], 1 / 60, app.build)  # release
        assert app.state.drag is None
        res = app.state.result
        assert res.status is not Status.TIME_BUDGET, res.status
        assert _hard_error(res) <= 1e-6


@pytest.mark.parametrize("live", [False, True])
def test_only_a_live_window_uses_the_frame_budget(live: bool) -> None:
    with HeadlessHost(640, 400, msaa=0) as host:
        app = Playground(open_scene("humanoid"), live=live)
        _grab(host, app, 1)
        expected = playground.LIVE_DRAG_TIME_BUDGET if live else app_state.DRAG_TIME_BUDGET
        assert app.state.drag_time_budget == expected
