"""The regression harness for your own solver: numeric checks, a replayed drag and a golden.

Run it against your solver file (default: ``student_transpose.py`` beside this file)::

    IKPLAY_SOLVER=my_solver.py pytest -p app.testing.pytest_plugin assets/examples/test_student_solver.py

The first run has no golden of your solver's final frame yet: add ``--update-goldens`` once
(it writes ``goldens/drag_end.png`` beside this file, or beside your copy of it); later runs
compare with it and, on a change, write the actual image and a highlighted diff to
``test-artifacts/goldens/``. Copy this file next to your solver and add your own checks.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from app import user_solver
from app.replay import replay
from app.scenes import load_preset
from app.session import load_session
from app.testing.pytest_plugin import GoldenChecker
from ikcore import forward_kinematics, site_positions, solvers
from ikcore.problem import Problem, Status, position_goal

HERE = Path(__file__).resolve().parent
ASSETS = Path(user_solver.__file__).resolve().parents[1] / "assets"
SOLVER_FILE = Path(os.environ.get("IKPLAY_SOLVER", HERE / "student_transpose.py"))
SESSION = ASSETS / "sessions" / "two_link_drag.session"


@pytest.fixture(scope="module")
def key() -> Iterator[str]:
    """Load the solver file (in its own process) and yield its first solver's key."""
    f = user_solver.load_solver_file(SOLVER_FILE)
    try:
        yield f.keys[0]
    finally:
        user_solver.unload_all()


@pytest.mark.parametrize("scene", ["two_link", "three_link_planar", "chain10"])
def test_it_reaches_the_scene_target(key: str, scene: str) -> None:
    state = load_preset(scene)
    problem = Problem(state.model, state.goals[:1], max_iterations=500)
    r = solvers.solve(problem, state.q, key)
    assert r.status is Status.CONVERGED, (r.status, r.position_error)
    assert np.all(np.isfinite(r.q)) and state.model.within_limits(r.q)
    site = state.model.site_index(state.goals[0].site)
    p = site_positions(state.model, forward_kinematics(state.model, r.q), [site])[0]
    np.testing.assert_allclose(p, state.target_position(0), atol=2 * problem.tol_position)


def test_it_does_not_claim_an_unreachable_target(key: str) -> None:
    state = load_preset("two_link")
    far = position_goal(state.goals[0].site, [5.0, 0.0, 5.0])
    r = solvers.solve(Problem(state.model, (far,), max_iterations=200), state.q, key)
    assert r.status is not Status.CONVERGED


def test_it_follows_the_recorded_drag(key: str, golden: GoldenChecker) -> None:
    session = load_session(SESSION).with_solver(key)
    last = len(session.frames) - 1
    result = replay(session, keep=(last,))
    assert result.log[-1]["solver"] == key
    assert result.log[-1]["status"] == "converged", result.log[-1]
    golden.check(result.images[last], "drag_end")
