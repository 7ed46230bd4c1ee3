"""A batch's kernel calls split over threads (:func:`ikcore.solvers._lmkernel._kernel`): the late
restart rounds of a large batch (tens of stragglers × their fan of random starts) are split too."""

from __future__ import annotations

import numpy as np
import pytest

import ikcore as ik
from ikcore import presets
from ikcore.problem import Problem, pose_goal
from ikcore.solvers import LMParams
from ikcore.solvers import _lmkernel as K
from ikcore.solvers.loop import Context

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def test_a_round_of_64_problems_is_split_over_two_threads(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("IKPLAY_THREADS", "2")
    m = presets.panda()
    B = 64
    T = ik.site_transforms(m, ik.forward_kinematics(m, m.random_q(np.random.default_rng(2), B)), [0])[:, 0]
    ctx = Context.make(Problem(m, (pose_goal(m.site_names[0], T[0]),)), LMParams(), T)
    inner = K._ENTRY[0] if K._ENTRY else K._entry()
    sizes: list[int] = []

    def counted(*a):
        sizes.append(a[13].shape[0])  # (Q, the problems of this call)
        return inner(*a)

    monkeypatch.setattr(K, "_ENTRY", [counted])
    W = K.run_batch(ctx, np.tile(READY, (B, 1)), np.arange(B), 30, None)
    assert sorted(sizes) == [32, 32]
    assert (W.it > 0).all()
