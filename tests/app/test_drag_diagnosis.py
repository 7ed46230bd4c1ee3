"""Issue 13 / 18: while the humanoid's hand is dragged, no frame pays for the prioritized
solver's "why" diagnosis (its reasons are made when read, and the panels read them only when
they show them: a goal row's tooltip on hover, the solver panel's message after the release)."""

from __future__ import annotations

from app.cli.bench_viewer import _DRAG_GOAL, _drag_script, _hard_error
from app.features.scenes import open_scene
from app.hosts.headless import HeadlessHost
from app.playground import Playground
from ikcore.solvers.prioritized import diagnosis


def test_dragging_far_diagnoses_nothing_and_the_release_shows_the_reasons(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    calls: list[int] = []
    real = diagnosis._diagnose
    monkeypatch.setattr(diagnosis, "_diagnose", lambda *a: calls.append(1) or real(*a))
    with HeadlessHost(640, 400, msaa=0) as host:
        app = Playground(open_scene("humanoid"), live=True)
        app.state.time_budget = 30.0  # the release's solve: generous on a loaded machine
        for _ in range(3):
            host.frame([], 1 / 60, app.build)
        script = _drag_script(app, *host.size, 40, _DRAG_GOAL["humanoid"], (200.0, 150.0))
        for ev in script[:2]:
            host.frame(ev, 1 / 60, app.build)
        assert app.state.drag is not None
        unmet = 0
        for ev in script[2:-1]:
            host.frame(ev, 1 / 60, app.build)
            res = app.state.result
            assert _hard_error(res) <= 1e-6  # the feet stay planted
            unmet += not all(g.met for g in res.goals)
        assert unmet >= 10, unmet  # the hand was dragged out of reach: answers with reasons
        assert calls == []  # ... and none was diagnosed while dragging
        host.frame(script[-1], 1 / 60, app.build)  # release: the solve is finished
        host.frame([], 1 / 60, app.build)  # ... and the panel shows its message
        res = app.state.result
        assert app.state.drag is None
        if not all(g.met for g in res.goals):
            assert calls, "the solver panel's message lists the reasons after the release"
            assert all(g.reason for g in res.goals if not g.met)


def test_a_drag_keeps_its_parameters_and_every_frame_keeps_its_trace() -> None:
    """Each drag frame solves with equal parameters, and every answer keeps the convergence
    plot's per-iteration record, so the plot follows the drag. A changed value builds new
    parameters, and a bad one still raises."""
    import pytest

    from app.base import solving
    from ikcore.errors import InputError

    with HeadlessHost(640, 400, msaa=0) as host:
        app = Playground(open_scene("humanoid"), live=True)
        state = app.state
        assert solving.make_params(state.solver, state.solver_params) == solving.make_params(
            state.solver, dict(state.solver_params)
        )
        changed = {**state.solver_params, "damping": 0.5}
        assert solving.make_params(state.solver, changed).damping == 0.5
        with pytest.raises(InputError):
            solving.make_params(state.solver, {**state.solver_params, "damping": -1.0})
        for _ in range(3):
            host.frame([], 1 / 60, app.build)
        script = _drag_script(app, *host.size, 6, _DRAG_GOAL["humanoid"], (200.0, 150.0))
        for ev in script[:2]:
            host.frame(ev, 1 / 60, app.build)
        for ev in script[2:-1]:
            before = state.result
            host.frame(ev, 1 / 60, app.build)
            assert state.result is not before and state.result.trace is not None
            assert len(state.result.trace.error) >= 1
        host.frame(script[-1], 1 / 60, app.build)
        assert state.drag is None and state.result.trace is not None
        assert len(state.result.trace.error) >= 1
        assert _hard_error(state.result) <= 1e-6


def test_make_params_uses_the_registered_parameters_class(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """A user solver loaded again registers a new parameters class under the same name: its
    parameters must be of that class, not the cached ones of the class before (the registry
    refuses those: test_user_solver failed in the whole suite's order)."""
    import dataclasses
    from types import SimpleNamespace

    from app.base import solving

    def cls():
        @dataclasses.dataclass(frozen=True)
        class StudentParams:
            gain: float = 1.0

        return StudentParams

    first, second = cls(), cls()
    monkeypatch.setattr(solving, "solver_info", lambda name: SimpleNamespace(params_type=first))
    a = solving.make_params("student", {"gain": 2.0})
    assert type(a) is first and a.gain == 2.0
    monkeypatch.setattr(solving, "solver_info", lambda name: SimpleNamespace(params_type=second))
    b = solving.make_params("student", {"gain": 2.0})
    assert type(b) is second and b.gain == 2.0
