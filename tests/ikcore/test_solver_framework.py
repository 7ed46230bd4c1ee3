"""The solver framework's typed pieces: the settings every method shares, registries as objects."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ikcore import presets
from ikcore.errors import SolverError, UnknownNameError
from ikcore.problem import Problem, Status, position_goal
from ikcore.solvers import (
    DEFAULT,
    SOLVERS,
    CCDParams,
    LMParams,
    Settings,
    SolverInfo,
    SolverParams,
    SolverRegistry,
    TwoLinkParams,
    get_solver,
    solve,
)


def test_settings_read_a_methods_fields_typed_and_default_the_rest() -> None:
    s = LMParams(restarts=3.0, stall_patience=4, restart_budget=1).settings
    assert (s.restarts, s.stall_patience, s.restart_budget) == (3, 4, 1.0)
    assert type(s.restarts) is int and type(s.restart_budget) is float
    assert s.auto_restarts is True and s.backtrack is True and s.attempt_iterations == 12
    assert TwoLinkParams().settings == Settings()  # no iteration settings: the defaults
    assert CCDParams(time_budget=2.5).settings.time_budget == 2.5
    assert CCDParams().settings.restarts == 0


def test_a_registry_of_ones_own_leaves_the_default_untouched() -> None:
    @dataclasses.dataclass(frozen=True)
    class SandboxParams(SolverParams):
        pass

    def delegate(problem, q0, params, trace, rng):
        return solve(problem, q0, "lm")

    reg = SolverRegistry.with_builtins()
    assert list(reg.solvers) == list(SOLVERS)  # the same built-ins, each registered once
    reg.register(
        SolverInfo("sandbox_ik", "Sandbox", "delegates to LM", SandboxParams, delegate, family="user")
    )
    arm = presets.two_link_arm()
    pr = Problem(arm, (position_goal("tip", [1.0, 0.0, 1.0]),))
    assert solve(pr, None, SandboxParams(), registry=reg).status is Status.CONVERGED
    assert solve(pr, None, "sandbox_ik", registry=reg).status is Status.CONVERGED
    assert "sandbox_ik" not in DEFAULT.solvers
    with pytest.raises(UnknownNameError):
        get_solver("sandbox_ik")
    with pytest.raises(SolverError, match="no registered solver takes SandboxParams"):
        solve(pr, None, SandboxParams())
    with pytest.raises(SolverError, match="already registered"):
        reg.register(reg.get("sandbox_ik"))
    reg.unregister("sandbox_ik")
    with pytest.raises(UnknownNameError):
        reg.get("sandbox_ik")
    np.testing.assert_allclose(
        solve(pr, None, "lm", registry=reg).q, solve(pr, None, "lm").q
    )  # the built-ins of a fresh registry are the default's methods


def test_a_batch_without_verdicts_stops_plainly() -> None:
    from ikcore.solvers.drivers import batch_solve
    from ikcore.solvers.jacobian import LMMethod

    arm = presets.two_link_arm()
    pr = Problem(arm, (position_goal("tip", [5.0, 0.0, 0.0]),))  # beyond the 2 m reach
    Q0 = np.array([[0.3, 0.2], [-0.4, 0.5]])
    p = LMParams(auto_restarts=False)
    proven = batch_solve(pr, LMMethod(), Q0, None, p)
    plain = batch_solve(pr, LMMethod(), Q0, None, p, verdicts=False)
    assert all(s is Status.UNREACHABLE for s in proven.status)
    assert all(s in (Status.STALLED, Status.MAX_ITERATIONS) for s in plain.status)
    np.testing.assert_allclose(plain.q, proven.q)
