"""The solver menu offers only methods that take the scene's goals as they are (issue 13, item 2):
a scene with a hard goal among several (the humanoid's foot plants, the four-bar's loop closure)
lists the solvers that hold hard goals, and opens with one of them."""

from __future__ import annotations

import pytest

from app.base import solving
from app.features.scenes import load_preset
from ikcore import solvers


@pytest.mark.parametrize("name", ["humanoid", "four_bar"])
def test_hard_goal_scenes_open_with_and_offer_only_solvers_that_hold_them(name: str) -> None:
    state = load_preset(name)
    assert any(g.hard for g in state.goals) and len(state.goals) > 1
    offered = solving.offered_solver_names(state)
    assert state.solver in offered
    assert solvers.SOLVERS[state.solver].supports_hard_goals
    assert "prioritized" in offered and "weighted" in offered
    for key in ("dls", "lm", "pinv", "transpose", "sdls", "ccd"):
        assert key not in offered
    for key in offered:  # every offered method accepts the problem
        solvers.SOLVERS[key].check_problem(solving.make_problem(state))


def test_scenes_without_hard_goals_still_offer_every_solver() -> None:
    state = load_preset("two_link")
    assert solving.offered_solver_names(state) == solving.solver_names()


def test_a_refusing_solver_selected_anyway_says_which_solver_to_use() -> None:
    # e.g. an older humanoid scene file that still names "dls": the solve is refused with the
    # typed error, the pose is kept and the message names the goal and the solver to use
    from app.base.solving import solve_now

    state = load_preset("humanoid")
    q = state.q.copy()
    state.solver = "dls"
    state.solver_params = solving.default_params(solving.solver_info("dls"))
    assert "dls" in solving.offered_solver_names(state)  # the selected one stays listed
    solve_now(state)
    assert "left foot" in state.message and "prioritized" in state.message
    assert (state.q == q).all()
