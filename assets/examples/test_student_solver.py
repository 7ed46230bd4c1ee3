"""The regression harness for your own solver: numeric checks, a replayed drag and its picture.

Run it against your solver file (default: ``student_transpose.py`` beside this file)::

    IKPLAY_SOLVER=my_solver.py pytest -p app.testing.pytest_plugin assets/examples/test_student_solver.py

A correct solver passes on the first run; nothing has to be generated first. The drag recorded in
``sessions/two_link_drag.session`` is replayed twice, with your solver and with the built-in
analytic solver it was recorded with (the reference), and compared:

* every frame, by forward kinematics of the configuration your solver returned (not by what it
  reports about itself): the tip is where the reference's tip is — the dragged target — and a
  frame the reference solved your solver calls converged, within the joint limits;
* the final picture. Two configurations of the 2-link arm reach the final target (elbow up and
  elbow down); both are correct answers, and the picture shows which one was taken. When your arm
  ends in the reference's configuration, your final frame must match the reference's final frame
  (rendered now, on this machine) under the golden-image criterion; a mismatch writes the actual,
  expected and highlighted diff images to ``test-artifacts/goldens/``. When it ends on the other
  elbow, the reference picture cannot be compared and the check says so (skipped, with the
  reason) — unless you keep your own golden.

Your own golden (optional): ``--update-goldens`` writes ``goldens/drag_end.png`` beside this
file (or your copy of it) from your solver's final frame; later runs compare with it too, so a
change to your solver that changes the picture is caught. Copy this file next to your solver and
add your own checks.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from app.base import solving
from app.cli.replay import ReplayResult, replay
from app.features import user_solver
from app.features.scenes import load_preset
from app.loop.session import Session, load_session
from app.testing.golden import GoldenMismatchError, compare_images, write_diff_artifacts
from app.testing.pytest_plugin import GoldenChecker
from ikcore import forward_kinematics, site_positions, solvers
from ikcore.problem import Problem, Status, position_goal
from ikcore.resources import shipped_dir

HERE = Path(__file__).resolve().parent
ASSETS = shipped_dir("assets")
SOLVER_FILE = Path(os.environ.get("IKPLAY_SOLVER", HERE / "student_transpose.py"))
SESSION = ASSETS / "sessions" / "two_link_drag.session"

#: two configurations draw the same picture when no body or site origin moves more than this (m);
#: 1 mm is a fifth of a pixel in the session's 640×400 view of the 2-link arm
SAME_POSE = 1e-3


@pytest.fixture(scope="module")
def key() -> Iterator[str]:
    """Load the solver file (in its own process) and yield its first solver's key."""
    f = user_solver.load_solver_file(SOLVER_FILE)
    try:
        yield f.keys[0]
    finally:
        user_solver.unload_all()


@pytest.fixture(scope="module")
def session() -> Session:
    return load_session(SESSION)


@pytest.fixture(scope="module")
def reference(session: Session) -> ReplayResult:
    """The drag replayed as recorded, with the built-in analytic solver (exact answers)."""
    return replay(session, keep=(len(session.frames) - 1,))


@pytest.fixture(scope="module")
def drag(key: str, session: Session) -> ReplayResult:
    """The same drag replayed with your solver."""
    return replay(session.with_solver(key), keep=(len(session.frames) - 1,))


def _q(row: dict, nq: int) -> np.ndarray:
    return np.array([row[f"q{k}"] for k in range(nq)])


def _origins(model, q: np.ndarray) -> np.ndarray:
    """Every body and site origin (m): what the picture of the arm is made of."""
    kin = forward_kinematics(model, q)
    return np.concatenate([kin.T_world_body[:, :3, 3], site_positions(model, kin)])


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


def test_it_follows_the_recorded_drag(
    key: str, session: Session, drag: ReplayResult, reference: ReplayResult
) -> None:
    """Frame by frame, the tip of your solver's arm is at the reference's tip (the target)."""
    state = session.build_state()
    model, tol = state.model, 2 * solving.make_problem(state).tol_position
    site = model.site_index(state.goals[0].site)
    assert len(drag.log) == len(reference.log)
    for mine, ref in zip(drag.log, reference.log, strict=True):
        where = f"frame {mine['frame']}"
        assert mine["solver"] == key, f"{where}: the viewer fell back to {mine['solver']!r}"
        if ref["status"] != "converged":
            continue
        assert mine["status"] == "converged", (where, mine)
        q, q_ref = _q(mine, model.nq), _q(ref, model.nq)
        assert np.all(np.isfinite(q)) and model.within_limits(q), (where, q)
        tip = site_positions(model, forward_kinematics(model, q), [site])[0]
        tip_ref = site_positions(model, forward_kinematics(model, q_ref), [site])[0]
        assert np.linalg.norm(tip - tip_ref) <= tol, (
            f"{where}: the tip is {np.linalg.norm(tip - tip_ref):.3g} m from the target "
            f"(tolerance {tol:g} m) though the solver said converged"
        )


def test_its_final_frame_looks_like_the_reference(
    key: str, session: Session, drag: ReplayResult, reference: ReplayResult, golden: GoldenChecker
) -> None:
    """The final picture: the reference's when the pose is the reference's; your own golden
    when you keep one (``--update-goldens``)."""
    last = len(session.frames) - 1
    state = session.build_state()
    model = state.model
    site = model.site_index(state.goals[0].site)
    q, q_ref = _q(drag.log[-1], model.nq), _q(reference.log[-1], model.nq)
    # the pose must be a correct answer before its picture means anything
    assert drag.log[-1]["status"] == "converged" and model.within_limits(q), drag.log[-1]
    tip = site_positions(model, forward_kinematics(model, q), [site])[0]
    tip_ref = site_positions(model, forward_kinematics(model, q_ref), [site])[0]
    assert np.linalg.norm(tip - tip_ref) <= 2 * solving.make_problem(state).tol_position
    image = drag.images[last]
    own = golden.path("drag_end").is_file() or golden.update
    if own:
        golden.check(image, "drag_end")
    moved = float(np.max(np.linalg.norm(_origins(model, q) - _origins(model, q_ref), axis=1)))
    if moved > SAME_POSE:
        if own:
            return
        pytest.skip(
            f"your solver ended on another correct configuration (q = {np.round(q, 4).tolist()}, the "
            f"reference's q = {np.round(q_ref, 4).tolist()}: a body moved {moved:.3g} m), so the "
            "reference picture shows another arm; run once with --update-goldens to keep your own"
        )
    result = compare_images(image, reference.images[last])
    if not result.ok:
        arts = write_diff_artifacts(image, reference.images[last], golden.artifacts, "drag_end", result)
        raise GoldenMismatchError(
            f"the final frame differs from the reference's though the pose is the same: "
            f"{result.summary()}. Actual, expected and diff images in {arts['actual'].parent}/"
        )
