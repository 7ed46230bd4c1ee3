"""Bring-your-own solver: load by path, list, reload on edit, report a broken one and keep going.

Drives the real app (actions and headless frames). Each load starts a worker process (~0.3 s).
"""

from __future__ import annotations

import os
import textwrap
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from app.base import actions as A
from app.base import solving
from app.features import user_solver
from app.features.scenes import load_preset
from app.hosts.headless import HeadlessHost
from app.playground import Playground
from ikcore import solvers
from ikcore.problem import Status

EXAMPLES = Path(__file__).resolve().parents[2] / "assets" / "examples"

# A small solver file template: a damped least-squares loop written with ikcore's public API,
# with a hook ({body}) where a test puts a bug.
TEMPLATE = """
from dataclasses import dataclass
import numpy as np
from ikcore import forward_kinematics
from ikcore.problem import stack_goals
from ikcore.solvers import SolverInfo, SolverParams, param

@dataclass(frozen=True)
class P(SolverParams):
    damping: float = param(0.05, min=1e-4, max=1.0, help="lambda")

def solve(problem, q0, params, trace, rng):
    q = np.array(q0, float)
{body}
    for _ in range(100):
        es, Js = stack_goals(problem, forward_kinematics(problem.model, q))
        e, J = np.concatenate(es), np.concatenate(Js)
        q = np.clip(q + J.T @ np.linalg.solve(J @ J.T + params.damping**2 * np.eye(len(e)), e),
                    problem.lower, problem.upper)
    return q

SOLVER = SolverInfo(
    key="{key}", name="{name}", description="test solver", params_type=P, solve=solve, supports_multi_goal=True
)
"""


def write_solver(path: Path, key: str = "t_dls", name: str = "Test DLS", body: str = "") -> Path:
    """Write a solver file (bumping its mtime so a reload is seen even within one clock tick)."""
    text = TEMPLATE.replace("{body}", textwrap.indent(textwrap.dedent(body), "    ") or "    pass")
    path.write_text(text.replace("{key}", key).replace("{name}", name))
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 2_000_000_000))
    return path


@pytest.fixture(autouse=True)
def _unload() -> Iterator[None]:
    yield
    user_solver.unload_all()


@pytest.fixture(scope="module")
def host() -> Iterator[HeadlessHost]:
    with HeadlessHost(480, 300) as h:
        yield h


def frames(host: HeadlessHost, app: Playground, n: int = 2) -> None:
    host.run(app.build, frames=n)


def test_the_example_solver_loads_is_listed_and_solves(host: HeadlessHost) -> None:
    app = Playground(load_preset("two_link"))
    app.dispatch(A.LoadUserSolver(str(EXAMPLES / "student_transpose.py")))
    frames(host, app)
    st = app.state
    assert st.error == "", st.error
    assert "student_jt" in solving.solver_names()
    info = solvers.get_solver("student_jt")
    assert info.family == "user" and "(user)" in info.name
    assert st.solver == "student_jt"
    assert st.result is not None and st.result.status is Status.CONVERGED
    assert "gain" in st.solver_params  # its parameters become sliders
    np.testing.assert_allclose(app.end_effector(), st.target_position(0), atol=2e-4)


def test_user_code_runs_in_another_process(tmp_path: Path) -> None:
    marker = tmp_path / "pid.txt"
    f = write_solver(tmp_path / "pid_solver.py")
    f.write_text(f.read_text() + f"\nopen({str(marker)!r}, 'w').write(str(__import__('os').getpid()))\n")
    user_solver.load_solver_file(f)
    assert int(marker.read_text()) != os.getpid()


def test_an_edited_file_is_reloaded_on_the_next_frame(host: HeadlessHost, tmp_path: Path) -> None:
    path = write_solver(tmp_path / "mine.py", name="Version one")
    app = Playground(load_preset("three_link_planar"))
    app.dispatch(A.LoadUserSolver(str(path)))
    frames(host, app)
    assert app.state.solver == "t_dls" and solvers.get_solver("t_dls").name == "Version one (user)"
    write_solver(path, name="Version two")  # new content and a newer mtime
    frames(host, app)  # the menu's PollUserSolvers notices the change
    assert solvers.get_solver("t_dls").name == "Version two (user)"
    assert app.state.solver == "t_dls" and app.state.error == ""
    assert user_solver.loaded_files()[0].reloads == 1
    # a reload that breaks the file keeps the working version
    path.write_text("def solve(:\n")
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 4_000_000_000))
    frames(host, app)
    assert "Reloading your solver failed" in app.state.error and "SyntaxError" in app.state.error
    assert solvers.get_solver("t_dls").name == "Version two (user)"
    app.dispatch(A.DismissError(), A.SetTarget(0, (0.9, 0.0, 1.1)))
    frames(host, app)
    assert app.state.solver == "t_dls"
    assert app.state.result is not None and app.state.result.status is Status.CONVERGED


BROKEN = {
    "syntax": ("def solve(problem q0):\n    pass\n", "SyntaxError"),
    "raises": ("", "ZeroDivisionError"),
    "nan": ("", "non-finite q"),
    "loop": ("", "time budget"),
}


def _broken_file(tmp_path: Path, kind: str) -> Path:
    p = tmp_path / f"broken_{kind}.py"
    if kind == "syntax":
        p.write_text(BROKEN["syntax"][0])
        return p
    body = {
        "raises": "x = 1 / 0",
        "nan": "return np.full_like(q, np.nan)",
        "loop": "while True:\n    pass",
    }[kind]
    return write_solver(p, key=f"broken_{kind}", body=body)


@pytest.mark.parametrize("kind", list(BROKEN))
def test_a_broken_solver_is_reported_and_the_previous_one_stays(
    host: HeadlessHost, tmp_path: Path, kind: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(user_solver, "DEFAULT_TIME_BUDGET", 0.5)
    app = Playground(load_preset("two_link"))
    before_q = app.state.q.copy()
    path = _broken_file(tmp_path, kind)
    app.dispatch(A.LoadUserSolver(str(path)))
    frames(host, app)
    st = app.state
    assert BROKEN[kind][1] in st.error, st.error
    assert path.name in st.error
    if kind in ("syntax", "raises"):
        assert "line" in st.error  # points into the user's file
    assert st.solver == "two_link"  # the previous solver stays selected
    np.testing.assert_array_equal(st.q, before_q)
    # the app keeps running: dismiss, drag the target, it solves with the built-in solver
    app.dispatch(A.DismissError(), A.SetTarget(0, (1.0, 0.0, 0.9)))
    frames(host, app)
    assert st.result is not None and st.result.status is Status.CONVERGED
    assert st.error == ""


def test_a_solver_that_fails_later_is_replaced_by_the_previous_one(
    host: HeadlessHost, tmp_path: Path
) -> None:
    # works for targets with x > 0.5, raises for the others (a bug only some drags find)
    path = write_solver(
        tmp_path / "picky.py",
        key="picky",
        body="if problem.goals[0].target[0] < 0.5:\n    raise ValueError('oops')",
    )
    app = Playground(load_preset("two_link"))
    app.dispatch(A.SelectSolver("dls"))
    frames(host, app)
    app.dispatch(A.LoadUserSolver(str(path)))
    frames(host, app)
    assert app.state.solver == "picky", app.state.error
    app.dispatch(A.SetTarget(0, (0.2, 0.0, 1.2)))
    frames(host, app, 3)
    st = app.state
    assert "ValueError: oops" in st.error and "picky.py, line" in st.error
    assert st.solver == "dls"  # the solver selected before the user's
    assert st.result is not None and st.result.status is Status.CONVERGED


def test_keys_of_built_in_solvers_are_refused(tmp_path: Path) -> None:
    state = load_preset("two_link")
    assert not user_solver.load_user_solver(state, str(write_solver(tmp_path / "clash.py", key="dls")))
    assert "built-in" in state.error and state.solver == "two_link"
    assert solvers.get_solver("dls").family != "user"


def test_a_missing_file_and_a_non_python_file_are_clear_errors(tmp_path: Path) -> None:
    state = load_preset("two_link")
    user_solver.load_user_solver(state, str(tmp_path / "nope.py"))
    assert "not found" in state.error
    (tmp_path / "notes.txt").write_text("x")
    user_solver.load_user_solver(state, str(tmp_path / "notes.txt"))
    assert ".py" in state.error


def test_the_broken_example_is_reported(tmp_path: Path) -> None:
    state = load_preset("two_link")
    user_solver.load_user_solver(state, str(EXAMPLES / "broken_solver.py"))
    assert "LinAlgError" in state.error and "broken_solver.py, line" in state.error
    assert state.solver == "two_link"


def test_unloading_removes_the_solver_and_selects_another(host: HeadlessHost, tmp_path: Path) -> None:
    path = write_solver(tmp_path / "gone.py", key="gone")
    app = Playground(load_preset("two_link"))
    app.dispatch(A.LoadUserSolver(str(path)))
    frames(host, app)
    assert app.state.solver == "gone"
    app.dispatch(A.UnloadUserSolver(str(path)))
    frames(host, app)
    assert "gone" not in solvers.SOLVERS and app.state.solver == "two_link"


def test_the_load_popup_takes_a_typed_path(host: HeadlessHost) -> None:
    from app.base.events import Char, Key

    app = Playground(load_preset("two_link"))
    frames(host, app)
    app.scratch.show_solver = True  # what the "Solver > Load solver…" item does
    frames(host, app)
    path = str(EXAMPLES / "student_transpose.py")
    host.run(app.build, [[Char(c)] for c in path])
    host.run(app.build, [[Key("enter", True)], [Key("enter", False)], [], []])
    assert app.state.error == ""
    assert app.state.solver == "student_jt"


def test_the_student_harness_runs_against_a_solver_file(pytester: pytest.Pytester) -> None:
    """assets/examples/test_student_solver.py, as a student runs it on their own solver."""
    harness = EXAMPLES / "test_student_solver.py"
    pytester.makepyfile(test_harness=harness.read_text())
    env = {"IKPLAY_SOLVER": str(EXAMPLES / "student_transpose.py"), "PYTEST_DISABLE_PLUGIN_AUTOLOAD": "1"}
    with pytest.MonkeyPatch.context() as mp:
        for k, v in env.items():
            mp.setenv(k, v)
        r = pytester.runpytest_subprocess("-p", "app.testing.pytest_plugin", "-q", "--update-goldens")
        r.assert_outcomes(passed=6)
        assert (pytester.path / "goldens" / "drag_end.png").is_file()
        mp.setenv("IKPLAY_SOLVER", str(EXAMPLES / "broken_solver.py"))
        r = pytester.runpytest_subprocess("-p", "app.testing.pytest_plugin", "-q")
        r.assert_outcomes(failed=6)
        r.stdout.fnmatch_lines(["*LinAlgError*broken_solver.py, line*"])
