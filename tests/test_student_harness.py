"""The student harness as the README documents it: its exact command passes on the shipped example
solver the first time, fails a solver that lies about converging, and passes a correct solver that
ends on the other elbow (whose picture the reference cannot judge: skipped, with the reason)."""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "assets" / "examples"

#: a correct solver for the 2-link arm that always answers with the elbow bent the other way
OTHER_ELBOW = '''
from dataclasses import dataclass

import numpy as np

from ikcore import solvers
from ikcore.solvers import SolverInfo, SolverParams


@dataclass(frozen=True)
class Params(SolverParams):
    """No parameters."""


def solve(problem, q0, params, trace, rng):
    q = np.array(solvers.solve(problem, q0, "dls").q, dtype=float)
    if q.shape == (2,) and q[1] > 0:  # the 2-link arm (l1 = l2): the mirrored elbow, same tip
        q = np.array([q[0] + q[1], -q[1]])
    return q


SOLVER = SolverInfo(
    key="other_elbow", name="Other elbow", description="DLS, then the q2 <= 0 elbow",
    params_type=Params, solve=solve,
)
'''


def _readme_command() -> str:
    """The harness command line of the README (the one code line naming the plugin)."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    lines = [
        ln for ln in text.splitlines() if "-p app.testing.pytest_plugin" in ln and "IKPLAY_SOLVER=" in ln
    ]
    assert len(lines) == 1, f"expected one harness command in the README, found {lines}"
    return lines[0].strip()


def _run(command: str, tmp_path: Path) -> subprocess.CompletedProcess[str]:
    assert (REPO / ".venv" / "bin" / "pytest").is_file(), (
        "run `make setup` first (the README's command uses .venv)"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("IKPLAY_SOLVER", "PYTEST_ADDOPTS")}
    # failures write their images to test-artifacts/ under the checkout: keep them out of it
    env["PYTEST_ADDOPTS"] = f"--golden-artifacts={tmp_path / 'artifacts'} -p no:cacheprovider"
    return subprocess.run(
        ["bash", "-c", command], cwd=REPO, env=env, capture_output=True, text=True, timeout=600
    )


def _counts(out: str) -> dict[str, int]:
    summary = out.strip().splitlines()[-1]
    return {k: int(n) for n, k in re.findall(r"(\d+) (passed|failed|skipped|errors?)", summary)}


def test_the_readme_command_passes_on_the_shipped_example_solver(tmp_path: Path) -> None:
    """Failed before: 1 failed, 4 passed ("no golden image …/drag_end.png … --update-goldens")."""
    command = _readme_command()
    assert "IKPLAY_SOLVER=assets/examples/student_transpose.py" in command
    before = sorted(EXAMPLES.rglob("*.png"))
    proc = _run(command, tmp_path)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert _counts(proc.stdout) == {"passed": 6}, proc.stdout[-2000:]
    assert sorted(EXAMPLES.rglob("*.png")) == before  # a plain run writes no golden


def test_the_readme_command_fails_a_solver_that_claims_convergence(tmp_path: Path) -> None:
    """The example solver with its convergence test removed: it stops after 3 iterations and says
    CONVERGED. Its own reports would pass; forward kinematics of its answers does not."""
    source = (EXAMPLES / "student_transpose.py").read_text(encoding="utf-8")
    liar = source.replace("status = Status.MAX_ITERATIONS", "status = Status.CONVERGED").replace(
        "for it in range(problem.max_iterations + 1):", "for it in range(3):"
    )
    assert liar != source and liar.count("range(3)") == 1
    (tmp_path / "liar.py").write_text(liar, encoding="utf-8")
    command = _readme_command().replace("assets/examples/student_transpose.py", str(tmp_path / "liar.py"))
    proc = _run(command, tmp_path)
    assert proc.returncode == 1, proc.stdout[-4000:]
    # every check of what it returned fails; the final picture may pass or not, depending on
    # whether three steps a frame have caught up with the target by the end of the drag
    harness = "FAILED assets/examples/test_student_solver.py::"
    for test in (
        "test_it_reaches_the_scene_target[two_link]",
        "test_it_reaches_the_scene_target[three_link_planar]",
        "test_it_reaches_the_scene_target[chain10]",
        "test_it_does_not_claim_an_unreachable_target",
        "test_it_follows_the_recorded_drag",
    ):
        assert harness + test in proc.stdout, proc.stdout[-3000:]


def test_a_correct_solver_on_the_other_elbow_passes(tmp_path: Path) -> None:
    (tmp_path / "other_elbow.py").write_text(OTHER_ELBOW, encoding="utf-8")
    command = _readme_command().replace(
        "assets/examples/student_transpose.py", str(tmp_path / "other_elbow.py")
    )
    proc = _run(command, tmp_path)
    assert proc.returncode == 0, proc.stdout[-4000:]
    assert _counts(proc.stdout) == {"passed": 5, "skipped": 1}, proc.stdout[-2000:]
    assert "your solver ended on another correct configuration" in proc.stdout
