"""The degenerate-problem suite: every solver × folded / stretched / on-limit starts × generated,
full-stretch, origin, far and NaN targets.

Asserted for every case, with each solver's default parameters:

* no NaN / inf in the answer, and only typed errors (:class:`ikcore.errors.IkError`);
* no false "converged": the residual is re-measured by independent forward kinematics;
* no false "unreachable": a target made as the FK of an in-limit configuration is never
  reported UNREACHABLE (the folded start q = −π is a saddle / maximum of the error, with a
  zero gradient, which used to be taken for a minimum);
* a target outside the reach ball (3× reach, 10⁶ m) is UNREACHABLE, with a finite closest reach
  inside that ball — not STALLED / MAX_ITERATIONS.

Seeded and CI-sized (about 1,000 solves).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import ikcore as ik
from ikcore import presets
from ikcore.errors import IkError, SolverError
from ikcore.problem import Problem, Status, pose_goal, position_goal
from ikcore.solvers import SOLVERS, solve
from ikcore.spatial import log_so3

_MODELS = {
    "two_link": presets.two_link_arm,
    "three_link": presets.three_link_planar,
    "panda": presets.panda,
    "ur5": presets.ur5,
    "ball_arm": presets.ball_arm,
    "telescoping": presets.telescoping_arm,
}
_CACHE: dict[str, ik.Model] = {}


def _model(name: str) -> ik.Model:
    if name not in _CACHE:
        _CACHE[name] = _MODELS[name]()
    return _CACHE[name]


def _starts(m: ik.Model) -> dict[str, np.ndarray]:
    """Folded (every joint at −π, clipped into the limits), stretched (0) and on-limit starts."""
    lo = np.where(np.isfinite(m.lower), m.lower, -math.pi)
    return {
        "folded": np.clip(np.full(m.nq, -math.pi), m.lower, m.upper),
        "stretched": np.clip(np.zeros(m.nq), m.lower, m.upper),
        "on_limit": lo,
    }


def _site_T(m: ik.Model, site: str, q: np.ndarray) -> np.ndarray:
    return ik.site_transforms(m, ik.forward_kinematics(m, q), [m.site_index(site)])[0]


def _cases(m: ik.Model, site: str, rng: np.random.Generator):
    """(label, goal, reachable?) — reachable targets are the FK of an in-limit configuration."""
    gen = [("generated", m.random_q(rng)), ("full_stretch", np.clip(np.zeros(m.nq), m.lower, m.upper))]
    out = []
    for label, q in gen:
        T = _site_T(m, site, q)
        out.append((label + "/position", position_goal(site, T[:3, 3]), True))
        if label == "full_stretch":  # (a pose of a random configuration adds time, not cases)
            out.append((label + "/pose", pose_goal(site, T), True))
    out.append(("origin/position", position_goal(site, np.zeros(3)), None))
    c, radius = ik.reach_sphere(m, site)
    for label, d in (("far3x", 3.0 * radius), ("far1e6", 1e6)):
        out.append((label + "/position", position_goal(site, c + np.array([0.6, -0.8, 0.0]) * d), False))
    return out


def _independent_residual(m: ik.Model, goal, q: np.ndarray) -> tuple[float, float]:
    T = _site_T(m, goal.site, q)
    if goal.kind.value == "position":
        return float(np.linalg.norm(goal.target - T[:3, 3])), 0.0
    dp = float(np.linalg.norm(goal.target[:3, 3] - T[:3, 3]))
    dr = float(np.linalg.norm(log_so3(goal.target[:3, :3] @ T[:3, :3].T)))
    return dp, dr


@pytest.mark.parametrize("key", list(SOLVERS))
def test_degenerate_problems_get_honest_statuses(key: str) -> None:
    rng = np.random.default_rng(1234)
    failures: list[str] = []
    solved = 0
    for name in _MODELS:
        m = _model(name)
        site = m.site_names[-1]
        for label, goal, reachable in _cases(m, site, rng):
            problem = Problem(m, (goal,))
            try:
                SOLVERS[key].check_problem(problem)
            except SolverError:
                continue  # the method does not take this goal kind: a typed refusal is fine
            for start, q0 in _starts(m).items():
                where = f"{key} {name} {label} from {start}"
                try:
                    r = solve(problem, q0, key)
                except IkError:
                    continue  # a typed refusal (e.g. an analytic solver's structure test)
                except Exception as exc:  # the suite's point: nothing untyped escapes
                    failures.append(f"{where}: untyped {type(exc).__name__}: {exc}")
                    continue
                solved += 1
                if not (np.all(np.isfinite(r.q)) and math.isfinite(r.position_error)):
                    failures.append(f"{where}: non-finite answer")
                    continue
                dp, dr = _independent_residual(m, goal, r.q)
                if r.status is Status.CONVERGED and (
                    dp > problem.tol_position * 1.01 + 1e-12 or dr > problem.tol_orientation * 1.01 + 1e-12
                ):
                    failures.append(f"{where}: converged with an FK residual of {dp:.3g} m / {dr:.3g} rad")
                if reachable and r.status is Status.UNREACHABLE:
                    failures.append(f"{where}: reachable target called unreachable ({dp:.3g} m; {r.message})")
                if reachable is False:
                    c, radius = ik.reach_sphere(m, site)
                    if r.status is not Status.UNREACHABLE:
                        failures.append(f"{where}: target beyond the reach ball ended {r.status.value}")
                    elif r.closest_reach is None or not np.all(np.isfinite(r.closest_reach)):
                        failures.append(f"{where}: unreachable without a finite closest reach")
                    elif np.linalg.norm(r.closest_reach - c) > radius + 1e-6:
                        failures.append(f"{where}: closest reach outside the reach ball")
    assert solved > 0
    assert not failures, f"{len(failures)} of {solved} cases failed:\n" + "\n".join(failures[:40])


@pytest.mark.parametrize("key", list(SOLVERS))
def test_nan_targets_and_starts_are_typed_errors(key: str) -> None:
    m = presets.three_link_planar() if key == "three_link" else presets.two_link_arm()
    site = m.site_names[-1]
    with pytest.raises(IkError, match="not finite"):
        position_goal(site, [math.nan, 0.0, 0.0])
    with pytest.raises(IkError, match="not finite"):
        pose_goal(site, np.full((4, 4), math.nan))
    target = _site_T(m, site, np.full(m.nq, 0.3))[:3, 3]
    problem = Problem(m, (position_goal(site, target),))
    q0 = np.zeros(m.nq)
    q0[-1] = math.nan
    with pytest.raises(IkError, match="not finite"):
        solve(problem, q0, key)
