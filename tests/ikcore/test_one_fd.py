"""The finite-difference Jacobian exists once, in the compiled LM kernel (:mod:`ikcore.compiled._lm`,
its ``fd`` / ``fd_eps`` parameters): DLS, pseudo-inverse, SDLS and transpose read it through the
kernel's evaluation of a start (:meth:`ikcore.solvers.evaluate.Evaluator.__call__`, one call with
no iteration for the batch), as the LM iterates on it. Changing the kernel's step h changes what
every one of them sees."""

from __future__ import annotations

import numpy as np
import pytest

import ikcore as ik
from ikcore import presets
from ikcore.compiled import kernels
from ikcore.compiled._lm import P_FIELDS
from ikcore.problem import Problem, pose_goal, position_goal
from ikcore.solvers import DLSParams, JacobianTransposeParams, PseudoInverseParams, SDLSParams, solve
from ikcore.solvers.evaluate import Evaluator

_FD, _H = P_FIELDS.index("fd"), P_FIELDS.index("fd_eps")
_METHODS = {
    "dls": DLSParams,
    "pinv": PseudoInverseParams,
    "sdls": SDLSParams,
    "transpose": JacobianTransposeParams,
}


def _chain() -> Problem:
    """One pose goal on the Panda: the serial chain's kinematics in the kernel."""
    m = presets.panda()
    T = ik.site_transforms(m, ik.forward_kinematics(m, m.rest + 0.3), [0])[0]
    return Problem(m, (pose_goal(m.site_names[0], T),))


def _tree() -> Problem:
    """Two goals on the humanoid: the tree evaluator in the kernel."""
    h = presets.humanoid()
    T = ik.site_transforms(h, ik.forward_kinematics(h, h.rest + 0.1), [1, 2])
    return Problem(h, (position_goal("l_palm", T[0][:3, 3]), pose_goal("l_sole", T[1])))


def _coarse_kernel(monkeypatch: pytest.MonkeyPatch, h: float) -> list[tuple[int, int]]:
    """Replace the kernel's entry point by one whose FD step is ``h`` whenever its ``fd`` flag is
    set; returns the (max_it, batch size) of each such call."""
    lm = kernels().lm_batch
    calls: list[tuple[int, int]] = []

    def coarse(*args):
        P = args[11]
        if P[_FD] != 0.0:
            P = P.copy()
            P[_H] = h
            calls.append((args[18], args[13].shape[0]))
        return lm(*args[:11], P, *args[12:])

    monkeypatch.setattr(kernels(), "lm_batch", coarse)
    return calls


def _first_step(problem: Problem, params) -> np.ndarray:
    r = solve(problem, problem.model.rest, params, trace=True)
    assert r.trace is not None
    return r.trace.q[1] - r.trace.q[0]


@pytest.mark.parametrize("problem", [_chain, _tree], ids=["chain", "tree"])
@pytest.mark.parametrize("key", list(_METHODS))
def test_the_jacobian_methods_differentiate_through_the_kernel(
    monkeypatch: pytest.MonkeyPatch, key: str, problem
) -> None:
    """A coarse step h = 1e-2 put into the kernel's FD shows in each method's first step (it
    did not before: their FD Jacobian was a numpy copy of the kernel's), and every FD Jacobian
    they read is one kernel call with no iteration."""
    pr = problem()
    params = _METHODS[key](jacobian="finite_difference", auto_restarts=False)
    fine = _first_step(pr, params)
    calls = _coarse_kernel(monkeypatch, 1e-2)
    coarse = _first_step(pr, params)
    assert calls and all(it == 0 for it, _ in calls), calls
    assert np.abs(coarse - fine).max() > 1e-7, (key, np.abs(coarse - fine).max())


@pytest.mark.parametrize("problem", [_chain, _tree], ids=["chain", "tree"])
def test_the_kernels_fd_jacobian_is_the_central_difference_of_the_error(problem) -> None:
    """The kernel's J of a batch (with the batch's per-row evaluation) against central
    differences of the evaluator's error computed here, column by column; h is the one asked."""
    pr = problem()
    m = pr.model
    Q = np.clip(m.rest + np.random.default_rng(4).normal(0, 0.3, (5, m.nq)), pr.lower, pr.upper)
    for h in (1e-6, 1e-3):
        ev = Evaluator(pr, jacobian="finite_difference", fd_eps=h)
        e, J = ev(Q)
        np.testing.assert_allclose(e, Evaluator(pr).error(Q), atol=1e-12)
        ref = np.empty_like(J)
        for k in range(m.nq):
            d = np.zeros(m.nq)
            d[k] = h
            ref[:, :, k] = -(ev.error(Q + d) - ev.error(Q - d)) / (2 * h)
        np.testing.assert_allclose(J, ref, atol=2e-15 / h)
    _, Ja = Evaluator(pr)(Q)
    assert np.abs(J - Ja).max() > 1e-8  # (h = 1e-3 really is used)


def test_a_batchs_own_targets_reach_the_kernels_fd_row_by_row() -> None:
    """A batch with a target per element (``Evaluator(problem, targets)``, the rows of a shrinking
    batch): each row's FD error and Jacobian are those of its own one-target problem."""
    pr = _chain()
    m = pr.model
    rng = np.random.default_rng(6)
    Q = np.clip(m.rest + rng.normal(0, 0.3, (6, m.nq)), pr.lower, pr.upper)
    T = ik.site_transforms(m, ik.forward_kinematics(m, Q[::-1] + 0.1), [0])[:, 0]
    ev = Evaluator(pr, T, jacobian="finite_difference")
    rows = np.array([4, 1, 5])
    e, J = ev(Q[rows], rows)
    for k, i in enumerate(rows):
        own = Problem(m, (pose_goal(m.site_names[0], T[i]),))
        e1, J1 = Evaluator(own, jacobian="finite_difference")(Q[i][None])
        np.testing.assert_array_equal(e[k], e1[0])
        np.testing.assert_array_equal(J[k], J1[0])
