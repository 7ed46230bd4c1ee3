"""The LM driver calls the compiled kernel's entry point without numba's argument typing
(:func:`ikcore.solvers._lmkernel._entry`, ~4 µs of a ~10 µs call). That is only safe while every
argument is exactly what the one signature says: an array of another dtype, rank or layout (a
strided view, an int32, a read-only array) would then be read wrongly instead of raising. Here
every kernel-served path runs with the entry point replaced by a checker of each argument
against the dispatcher's signature, which then calls the dispatcher itself (that raises on a
mismatch too)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numba.core import types

from ikcore import forward_kinematics, presets
from ikcore.compiled import kernels
from ikcore.kinematics import site_transforms
from ikcore.problem import Problem, com_goal, pose_goal, position_goal
from ikcore.solvers import LMParams, _lmkernel, solve, solve_batch, start, step


def _checker(calls: list[int]):
    disp = kernels().lm_batch
    (sig,) = disp.signatures

    def check(*args):
        assert len(args) == len(sig), (len(args), len(sig))
        for i, (a, ty) in enumerate(zip(args, sig, strict=True)):
            if isinstance(ty, types.Array):
                assert isinstance(a, np.ndarray), (i, type(a))
                assert a.dtype == np.dtype(str(ty.dtype)), (i, a.dtype, ty)
                assert a.ndim == ty.ndim, (i, a.shape, ty)
                if ty.layout == "C":
                    assert a.flags.c_contiguous, (i, a.strides, ty)
                if ty.mutable:
                    assert a.flags.writeable, (i, ty)
            elif isinstance(ty, types.Boolean):
                assert isinstance(a, (bool, np.bool_)), (i, type(a), ty)
            elif isinstance(ty, types.Integer):
                assert isinstance(a, (int, np.integer)) and not isinstance(a, bool), (i, type(a), ty)
            elif isinstance(ty, types.Float):
                assert isinstance(a, (float, np.floating)), (i, type(a), ty)
        calls.append(1)
        return disp(*args)

    return check


@pytest.fixture
def checked_kernel(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    calls: list[int] = []
    monkeypatch.setattr(_lmkernel, "_ENTRY", [_checker(calls)])
    return calls


def _panda_problem() -> Problem:
    m = presets.panda()
    q = m.rest + 0.3
    T = site_transforms(m, forward_kinematics(m, q))[0]
    return Problem(m, (pose_goal(m.site_names[0], T),))


def _humanoid_problem() -> Problem:
    m = presets.humanoid()
    T = {n: t for n, t in zip(m.site_names, site_transforms(m, forward_kinematics(m, m.rest)), strict=True)}
    goals = (
        pose_goal("l_sole", T["l_sole"]),  # (soft: LM blends goals, it takes no hard ones)
        pose_goal("r_sole", T["r_sole"]),
        position_goal("l_palm", T["l_palm"][:3, 3] + [0.1, 0.05, 0.1]),
        com_goal([0.0, 0.0, 0.9], axes="xy"),
    )
    return Problem(m, goals)


@pytest.mark.parametrize(
    "params",
    [LMParams(), LMParams(jacobian="finite_difference"), LMParams(auto_restarts=False, variant="sugihara")],
    ids=["lm", "lm-fd", "lm-sugihara"],
)
def test_single_tracking_traced_and_stepped_calls_pass_the_signature(checked_kernel, params) -> None:
    p = _panda_problem()
    m = p.model
    r = solve(p, m.rest, params)
    solve(p, r.q + 0.01, params)  # tracking from near the answer
    solve(p, m.rest, params, trace=True)
    s = start(p, m.rest, params)
    for _ in range(3):
        s = step(p, s, params)
    far = np.eye(4)
    far[:3, 3] = [3.0, 0.0, 0.5]  # beyond reach
    solve(Problem(m, (pose_goal(m.site_names[0], far),)), m.rest, params)  # verdicts
    solve(Problem(m, (pose_goal(m.site_names[0], _folded_pose(m)),)), m.rest, params)  # restarts
    assert len(checked_kernel) >= 6


def _folded_pose(m) -> np.ndarray:
    """A reachable pose far from home (a solve from home may need restarts)."""
    q = np.clip(m.rest + np.array([2.5, 1.5, -2.5, -0.3, 2.5, 3.0, -2.5, 0, 0])[: m.nq], m.lower, m.upper)
    return site_transforms(m, forward_kinematics(m, q))[0]


def test_batches_with_per_sample_targets_pass_the_signature(checked_kernel) -> None:
    p = _panda_problem()
    m = p.model
    rng = np.random.default_rng(3)
    Q = np.stack([m.random_q(rng, span=0.5) for _ in range(40)])
    targets = site_transforms(m, forward_kinematics(m, Q))[:, 0]  # (B, 4, 4)
    Q0 = np.repeat(m.rest[None], 40, axis=0)
    r = solve_batch(p, Q0, targets, LMParams())
    assert r.q.shape == (40, m.nq) and np.isfinite(r.q).all()
    # a strided start array from the caller is copied, not passed as a view
    solve_batch(p, np.asfortranarray(Q0)[::1], targets[:, :, :], LMParams())
    assert checked_kernel


def test_trees_and_several_goals_pass_the_signature(checked_kernel) -> None:
    p = _humanoid_problem()
    m = p.model
    solve(p, m.rest, LMParams())
    solve(p, m.rest, LMParams(), trace=True)
    solve(dataclasses.replace(p, rest_weight=0.1), m.rest, LMParams())  # the rest prior's rows
    Q0 = np.repeat(m.rest[None], 8, axis=0) + np.random.default_rng(1).normal(0, 0.05, (8, m.nq))
    solve_batch(p, Q0, None, LMParams())
    assert checked_kernel
