"""Issue 18 / 13: while a drag moves the target, the multi-start solution search (12-22 ms on the
Panda and the humanoid even with its 10 ms budget; it ran in every third drag frame) waits until
the target holds still or is let go, and the view draws nothing from the set found for an
earlier target: no ghosts, a note in the Solutions tab instead of the old list."""

from __future__ import annotations

import numpy as np

from app.cli.bench_viewer import _drag_script
from app.features.scenes import open_scene
from app.hosts.headless import HeadlessHost
from app.playground import Playground
from app.view import overlays
from ikcore import analysis as an


def _counting(monkeypatch) -> list[np.ndarray]:  # type: ignore[no-untyped-def]
    """The first goal's target at each call of :func:`ikcore.analysis.find_solutions` by the view."""
    calls: list[np.ndarray] = []
    real = an.find_solutions

    def find_solutions(problem, q, *a, **kw):  # type: ignore[no-untyped-def]
        calls.append(np.array(problem.goals[0].target, dtype=float))
        return real(problem, q, *a, **kw)

    monkeypatch.setattr(overlays.an, "find_solutions", find_solutions)
    return calls


def test_the_panda_search_waits_while_the_target_moves_and_runs_when_it_holds_or_is_let_go(
    monkeypatch,
) -> None:  # type: ignore[no-untyped-def]
    calls = _counting(monkeypatch)
    with HeadlessHost(960, 600, msaa=0) as host:
        app = Playground(open_scene("panda"), live=True)
        app.overlays.time_budget = overlays.HEADLESS_SOLUTION_BUDGET_S  # (the live 10 ms: load-dependent)
        app.state.ui.show_jacobian_panel = True  # the analysis window, as in the bench row
        host.run(app.build, frames=3)
        assert app.overlays.solutions is not None and app.overlays.solutions.method == "multistart"
        assert app.pointer.ghosts, "the Panda's other solutions are drawn as ghosts"
        script = _drag_script(app, *host.size, 7)
        for ev in script[:3]:  # press, and the loop's first point: where the press grabbed
            host.frame(ev, 1 / 60, app.build)
        assert app.state.drag is not None
        del calls[:]
        for ev in script[3:-1]:
            host.frame(ev, 1 / 60, app.build)
            # before: a search in every third frame, its ghosts drawn for a target it had left
            assert not calls, "no search while the target moves"
            assert app.overlays.stale and app.pointer.ghosts == [], "no ghosts of an earlier target"
        for _ in range(overlays.DRAG_HOLD_FRAMES - 1):  # one frame without a move is no pause yet
            host.frame([], 1 / 60, app.build)
            assert not calls and app.overlays.stale
        host.frame([], 1 / 60, app.build)  # the pointer holds still: the search runs for this target
        assert len(calls) == 1 and not app.overlays.stale
        np.testing.assert_array_equal(calls[0], np.asarray(app.state.goals[0].target, dtype=float))
        assert app.pointer.ghosts, "the ghosts are back for the target held"
        host.frame(script[-2], 1 / 60, app.build)  # moves again (to where it was: a new problem)
        host.frame(script[-3], 1 / 60, app.build)
        assert len(calls) == 1 and app.overlays.stale
        host.frame(script[-1], 1 / 60, app.build)  # let go: searched at once
        assert app.state.drag is None and len(calls) == 2 and not app.overlays.stale
        np.testing.assert_array_equal(calls[1], np.asarray(app.state.goals[0].target, dtype=float))
        assert app.pointer.ghosts


def test_the_solutions_tab_says_the_search_waits_instead_of_listing_an_earlier_targets_solutions(
    monkeypatch,
) -> None:  # type: ignore[no-untyped-def]
    from app.ui import analysis_panel

    shown: list[str] = []
    real_text = analysis_panel.imgui.text_disabled
    monkeypatch.setattr(
        analysis_panel.imgui, "text_disabled", lambda t, *a: (shown.append(t), real_text(t, *a))[1]
    )
    rows: list[str] = []  # the list's rows ("1##sol0", ...)
    real_sel = analysis_panel.imgui.selectable
    monkeypatch.setattr(
        analysis_panel.imgui, "selectable", lambda label, *a: (rows.append(label), real_sel(label, *a))[1]
    )
    with HeadlessHost(960, 600, msaa=0) as host:
        app = Playground(open_scene("panda"), live=True)
        app.overlays.time_budget = overlays.HEADLESS_SOLUTION_BUDGET_S  # (the live 10 ms: load-dependent)
        app.state.ui.show_jacobian_panel = True
        host.run(app.build, frames=3)
        assert any("##sol" in r for r in rows), "the list of solutions is shown"
        script = _drag_script(app, *host.size, 3)
        for ev in script[:-1]:
            host.frame(ev, 1 / 60, app.build)
        del rows[:], shown[:]
        host.frame(script[-2], 1 / 60, app.build)  # (the previous frame left the set stale)
        assert analysis_panel.STALE_NOTE in shown and not any("##sol" in r for r in rows)


def test_a_closed_form_set_follows_the_drag_every_frame(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    calls = _counting(monkeypatch)
    with HeadlessHost(960, 600, msaa=0) as host:
        app = Playground(open_scene("two_link"), live=True)
        host.run(app.build, frames=3)
        assert app.overlays.solutions.method == "analytic"
        script = _drag_script(app, *host.size, 6)
        for ev in script[:3]:
            host.frame(ev, 1 / 60, app.build)
        del calls[:]
        for ev in script[3:-1]:
            host.frame(ev, 1 / 60, app.build)
            assert not app.overlays.stale
        assert len(calls) == 5, "closed form (~1 ms, no multi-start): every frame of the drag"
