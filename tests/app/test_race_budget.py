"""Issue 18: a race drag frame shares one solve's budget among the racers (it gave each racer at
least 10 ms, so transpose and CCD alone took ~25 ms of a Panda race frame), and a race whose
racers ran out of their share during a drag is run again with the full budget at release."""

from __future__ import annotations

import numpy as np

from app import playground
from app.base import actions as A
from app.base import solving
from app.cli.bench_viewer import _drag_script
from app.features.scenes import open_scene
from app.hosts.headless import HeadlessHost
from app.playground import Playground
from ikcore.problem import Status


def _racers(monkeypatch) -> list[tuple[float, np.ndarray]]:  # type: ignore[no-untyped-def]
    """(time budget, start) of every solve made inside :func:`solving.run_race`."""
    calls: list[tuple[float, np.ndarray]] = []
    racing = [False]
    real_solve, real_race = solving.solvers.solve, solving.run_race

    def solve(problem, q0, params=None, **kw):  # type: ignore[no-untyped-def]
        if racing[0]:
            calls.append((float(problem.time_budget), np.array(q0, dtype=float)))
        return real_solve(problem, q0, params, **kw)

    def run_race(state, q_start):  # type: ignore[no-untyped-def]
        racing[0] = True
        try:
            real_race(state, q_start)
        finally:
            racing[0] = False

    monkeypatch.setattr(solving.solvers, "solve", solve)
    monkeypatch.setattr(solving, "run_race", run_race)
    return calls


def test_a_race_drag_frame_shares_one_solve_budget_and_the_release_races_again(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    # a frame budget so small that the slow racers (transpose, CCD) run out of their share
    budget = 1e-6
    monkeypatch.setattr(playground, "LIVE_DRAG_TIME_BUDGET", budget)
    calls = _racers(monkeypatch)
    n = len(solving.solver_names())
    with HeadlessHost(640, 400, msaa=0) as host:
        app = Playground(open_scene("panda"), live=True)
        app.state.time_budget = 30.0  # the release's race: generous on a loaded machine
        app.dispatch(A.SetRace(True))
        host.run(app.build, frames=3)
        assert len(app.state.race) >= 6
        script = _drag_script(app, *host.size, 4)
        for ev in script[:2]:
            host.frame(ev, 1 / 60, app.build)
        assert app.state.drag is not None
        del calls[:]
        for ev in script[2:-1]:
            host.frame(ev, 1 / 60, app.build)
        assert len(calls) >= 4 * 6, "the race ran in every drag frame"
        # before: max(budget / n, 10 ms) = 10 ms for every racer, n times the frame's budget
        assert max(b for b, _ in calls) <= budget / n * (1 + 1e-9)
        assert any(r.status is Status.TIME_BUDGET for r in app.state.race.values())
        start = app.state.race_start.copy()
        del calls[:]
        host.frame(script[-1], 1 / 60, app.build)  # release
        assert app.state.drag is None
        assert len(calls) >= 6, "the release raced again"
        assert all(abs(b - 30.0 / n) < 1e-9 for b, _ in calls), "each racer with its share of the full budget"
        assert all(np.array_equal(q, start) for _, q in calls), "from the race's own start"
        assert not any(r.status is Status.TIME_BUDGET for r in app.state.race.values())
