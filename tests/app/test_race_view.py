"""Race mode you can see (issue 15): one colour per solver in the ghosts, trails, plot and
table; each solver's end-effector trail drawn; playback shows every solver at iteration k."""

from __future__ import annotations

import numpy as np
import pytest

from app.base import actions as A
from app.features import race
from app.features.scenes import load_preset
from app.hosts.headless import HeadlessHost
from app.playground import Playground

W, H = 1280, 720


def _raced(host: HeadlessHost) -> Playground:
    app = Playground(load_preset("two_link"))
    host.run(app.build, frames=2)
    app.dispatch(A.SetRace(True), A.SetTarget(0, (1.2, 0.0, 0.9)))
    host.run(app.build, frames=3)
    assert len(app.state.race) >= 8, "every solver that takes a 2-link position goal raced"
    return app


def test_every_solver_has_its_own_colour_and_a_trail_in_it() -> None:
    with HeadlessHost(W, H, msaa=0) as host:
        app = _raced(host)
        names = list(app.state.race)
        colours = [race.race_colour(n) for n in names]
        assert len(set(colours)) == len(colours), "distinct colours"
        trails = app.trails.trails(app.state)
        iterative = [n for n in names if len(trails[n]) > 2]
        assert len(iterative) >= 6
        # the trails differ: the solvers took different paths to the same target
        ends = {n: trails[n][1] for n in iterative}
        assert max(np.linalg.norm(ends[a] - ends[b]) for a in iterative for b in iterative) > 0.05
        px = host.read_pixels(3).astype(int)
        x0, y0, rw, rh = app._view_rect(W, H)
        view = px[y0 : y0 + rh, x0 : x0 + rw]
        # solvers that took the same path (pinv, DLS with a small λ, the multi-goal solvers on
        # one goal) draw one trail over the other: each distinct path shows one of its colours
        groups: list[list[str]] = []
        for n in iterative:
            for g in groups:
                t, u = trails[g[0]], trails[n]
                if len(t) == len(u) and np.abs(t - u).max() < 1e-3:
                    g.append(n)
                    break
            else:
                groups.append([n])
        assert len(groups) >= 4, groups
        for g in groups:
            drawn = [
                int((np.abs(view - np.array(race.race_colour(n)) * 255).max(axis=2) <= 12).sum()) for n in g
            ]
            assert max(drawn) >= 5, f"the trail of {g} is drawn in its colour ({drawn} px)"


def test_playback_shows_every_solver_at_iteration_k() -> None:
    with HeadlessHost(W, H, msaa=0) as host:
        app = _raced(host)
        app.dispatch(A.RaceSeek(1))
        host.run(app.build, frames=1)
        st = app.state
        for r in st.race.values():
            at_1 = r.q if r.trace is None else r.trace.q[min(1, len(r.trace.q) - 1)]  # no trace: its answer
            np.testing.assert_array_equal(race.race_pose(r, 1), at_1)
        assert app.pointer.ghosts and len(app.pointer.ghosts) == len(st.race), (
            "every solver, the selected one too"
        )
        n = race.race_length(st)
        app.dispatch(A.RacePlay(True))
        host.run(app.build, frames=1)
        assert st.race_playing and st.race_step == 1
        for _ in range(n + 2):  # frames of one iteration's time each, to the end
            host.frame([], 1 / race.PLAYBACK_ITERATIONS_PER_S, app.build)
        assert st.race_step == n and not st.race_playing, "playback stops at the last iteration"
        app.dispatch(A.RacePlay(True))  # at the end: play again from the start
        host.run(app.build, frames=1)
        assert st.race_step == 0 and st.race_playing
        app.dispatch(A.RaceSeek(None))
        host.run(app.build, frames=1)
        assert st.race_step is None and len(app.pointer.ghosts) == len(st.race) - 1
        np.testing.assert_array_equal(
            app.pointer.ghosts[0], next(r.q for n, r in st.race.items() if n != st.solver)
        )


@pytest.mark.parametrize("enabled", [False])
def test_turning_the_race_off_clears_the_playback(enabled: bool) -> None:
    with HeadlessHost(W, H, msaa=0) as host:
        app = _raced(host)
        app.dispatch(A.RaceSeek(2), A.SetRace(enabled))
        host.run(app.build, frames=1)
        assert (
            app.state.race == {} and app.state.race_step is None and app.pointer.ghosts != []
        )  # solutions again


def test_the_ghost_legend_says_what_the_colours_mean() -> None:
    with HeadlessHost(W, H, msaa=0) as host:
        app = Playground(load_preset("two_link"))
        host.run(app.build, frames=3)
        assert app.pointer.ghosts, "the other elbow branch is a ghost"
        assert app.ghost_legend == ["current pose", "other solutions"]
        app.dispatch(A.SetRace(True))
        host.run(app.build, frames=2)
        assert app.ghost_legend == [], "in a race the race table is the legend"


def test_the_convergence_plot_enlarges_over_the_3d_view() -> None:
    from imgui_bundle.imgui import internal as imgui_internal

    from app.loop.frame_runner import FrameInput, FrameOutput

    with HeadlessHost(W, H, msaa=0) as host:
        app = _raced(host)
        app.dispatch(A.Toggle("show_big_plot"))
        seen: list[tuple[float, ...]] = []

        def build(frame: FrameInput) -> FrameOutput:
            out = app.build(frame)
            win = imgui_internal.find_window_by_name("Convergence")
            seen[:] = (
                [] if win is None or not win.active else [(win.pos.x, win.pos.y, win.size.x, win.size.y)]
            )
            return out

        host.run(build, frames=2)
        assert seen and seen[0] == pytest.approx(tuple(float(v) for v in app._view_rect(W, H)))
        app.dispatch(A.Toggle("show_big_plot"))
        host.run(build, frames=2)
        assert not seen, "closed again"
