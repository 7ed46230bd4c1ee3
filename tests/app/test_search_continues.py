"""Issue 18: a solution search cut short by its time budget (the ghosts of the other solutions,
:meth:`app.view.overlays.OverlayCache.solution_set`) is continued over the next idle frames:
before, it was not retried until the target changed, so after a release on a loaded machine
the ghosts could stay missing. The budget's bite is simulated (a count, not a clock): the
search's first call returns the set as a timed-out search would, one solution found."""

from __future__ import annotations

import dataclasses

from app.features.scenes import open_scene
from app.hosts.headless import HeadlessHost
from app.playground import Playground
from app.view import overlays
from ikcore import analysis as an


def _cut_short(monkeypatch, calls_cut: int) -> list[int]:  # type: ignore[no-untyped-def]
    """Make the view's first ``calls_cut`` searches end as if their budget ran out with one
    solution (the current pose's) found; returns each call's ``rng``."""
    calls: list[int] = []
    real = an.find_solutions

    def find_solutions(problem, q, *a, **kw):  # type: ignore[no-untyped-def]
        calls.append(kw.get("rng"))
        out = real(problem, q, *a, **kw)
        if len(calls) <= calls_cut:
            return dataclasses.replace(out, solutions=out.solutions[:1], timed_out=True)
        return out

    monkeypatch.setattr(overlays.an, "find_solutions", find_solutions)
    return calls


def _panda(host: HeadlessHost) -> Playground:
    app = Playground(open_scene("panda"), live=True)
    app.overlays.time_budget = overlays.HEADLESS_SOLUTION_BUDGET_S  # the real search finishes
    app.state.ui.show_jacobian_panel = True  # the analysis window wants the solutions
    host.run(app.build, frames=1)
    return app


def test_a_timed_out_search_is_continued_on_the_next_idle_frame_and_its_ghosts_appear(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    calls = _cut_short(monkeypatch, 1)
    with HeadlessHost(960, 600, msaa=0) as host:
        app = _panda(host)
        assert calls == [0] and app.overlays.solutions.timed_out
        assert app.pointer.ghosts == [], "only the current pose's solution: no ghost yet"
        host.run(app.build, frames=1)  # the target has not moved
        assert len(calls) == 2, "before: no new search until the target changed"
        assert calls[1] != calls[0], "a continuation draws fresh random seeds"
        assert not app.overlays.solutions.timed_out and app.overlays.solutions.count > 1
        assert app.pointer.ghosts, "the other solutions are drawn"
        host.run(app.build, frames=3)
        assert len(calls) == 2, "a finished search is not repeated"


def test_continuations_are_bounded_and_never_lose_solutions_found(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    calls = _cut_short(monkeypatch, 10**6)  # a machine so loaded that no search ever finishes
    with HeadlessHost(960, 600, msaa=0) as host:
        app = _panda(host)
        first = app.overlays.solutions
        host.run(app.build, frames=overlays.SEARCH_CONTINUATIONS + 4)
        assert calls == list(range(overlays.SEARCH_CONTINUATIONS + 1)), "each continuation, once, then none"
        assert app.overlays.solutions.count >= first.count and app.overlays.solutions.timed_out
        # a new problem starts a new search with its own continuations
        g0, *rest = app.state.goals
        app.state.goals = (dataclasses.replace(g0, weight=0.5), *rest)
        host.run(app.build, frames=2)
        assert calls[-2:] == [0, 1]
