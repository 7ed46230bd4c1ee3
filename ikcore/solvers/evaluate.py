"""Goal errors and Jacobians of a problem for a batch of configurations — what every solver reads.

An :class:`Evaluator` turns configurations ``Q`` (B, nq) into the stacked, *unweighted* goal
error ``e`` (B, m) and Jacobian ``J`` (B, m, nq) of :func:`ikcore.problem.stack_goals` (same row
order and conventions: ``e = desired − current``, so ``J dq ≈ −Δe``... i.e. a step ``dq`` changes
the current value by ``J dq`` and the error by ``−J dq``). Solvers weight rows with
:attr:`Evaluator.sqrt_w` (``√goal.weight`` per row).

Two paths give the same numbers:

* the *fast path*: one position / orientation / pose goal on a site whose path from the world has
  only revolute, prismatic or fixed joints — :mod:`ikcore.solvers._fast`;
* the *generic path*: any goals (several sites, centre of mass, loops), any joints — through
  :mod:`ikcore.kinematics` and :func:`~ikcore.problem.stack_goals`.

A batch may carry its own targets for the single goal (``targets`` of shape (B, 3), (B, 3, 3) or
(B, 4, 4)); row ``i`` of ``Q`` is then paired with target ``rows[i]``.

``jacobian="finite_difference"`` replaces ``J`` by central differences of the error,
``J[:, k] = −(e(q + h e_k) − e(q − h e_k)) / 2h`` (h = ``fd_eps``), one batched evaluation of
2·nq configurations per Jacobian — the lecture's quick-and-dirty path, for comparison. (For
orientation rows this is the derivative of the log error itself, which equals the geometric
``J_ω`` up to O(|e|); near a rotation error of π the log is discontinuous and so is this.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError, ShapeError
from ..kinematics import forward_kinematics, site_jacobians, site_transforms
from ..problem import GoalKind, Problem, stack_goals
from ..spatial import log_so3
from ._fast import ChainKernel, chain_kernel

__all__ = ["JACOBIAN_MODES", "Evaluator", "fast_log_so3"]

Array = NDArray[np.float64]

#: Valid values of every Jacobian method's ``jacobian`` parameter.
JACOBIAN_MODES = ("analytic", "finite_difference")


def fast_log_so3(R: Array) -> Array:
    """``log`` of rotation matrices (B, 3, 3) → (B, 3) in few numpy calls (exact near 0 and π).

    Falls back to :func:`ikcore.spatial.log_so3` for the rare entries within 1e-3 rad of π.
    """
    tr = R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2]
    c = np.clip((tr - 1.0) * 0.5, -1.0, 1.0)
    th = np.arccos(c)
    v = np.empty((R.shape[0], 3))
    v[:, 0] = R[:, 2, 1] - R[:, 1, 2]
    v[:, 1] = R[:, 0, 2] - R[:, 2, 0]
    v[:, 2] = R[:, 1, 0] - R[:, 0, 1]
    s = np.sqrt(np.maximum(1.0 - c * c, 1e-300))
    scale = np.where(th < 1e-4, 0.5 + th * th / 12.0, th / (2.0 * s))
    out = v * scale[:, None]
    near = th > np.pi - 1e-3
    if near.any():
        out[near] = log_so3(R[near])
    return out


def _log1(M: Array) -> Array:
    """:func:`fast_log_so3` for a single rotation (1, 3, 3), in Python floats (same formulas)."""
    (a, b, c), (d, e, f), (g, h, i) = M[0].tolist()
    cs = min(1.0, max(-1.0, (a + e + i - 1.0) * 0.5))
    th = math.acos(cs)
    if th > math.pi - 1e-3:
        return log_so3(M)
    if th < 1e-4:
        scale = 0.5 + th * th / 12.0
    else:
        scale = th / (2.0 * math.sqrt(max(1.0 - cs * cs, 1e-300)))
    return np.array([[(h - f) * scale, (c - g) * scale, (d - b) * scale]])


@dataclass(frozen=True, eq=False)
class _Structure:
    m: int
    sqrt_w: Array
    row_angle: NDArray[np.bool_]
    residual_matrix: Array
    tol: Array
    single: tuple[int, GoalKind] | None
    kernel: ChainKernel | None


def _structure(problem: Problem) -> _Structure:
    """Row layout, weights and tolerances of a problem's goals — everything but the targets.

    Cached on the (immutable) model, keyed by the goals' structure, so a drag that builds a new
    problem per frame with a moved target does not rebuild it.
    """
    key = (
        tuple((g.kind, g.site, g.other_site, g.axes, g.loop_pose, g.weight) for g in problem.goals),
        problem.tol_position,
        problem.tol_orientation,
    )
    cache = problem.model.__dict__.setdefault("_solver_structures", {})
    hit = cache.get(key)
    if hit is not None:
        return hit
    goals = problem.goals
    m = problem.rows
    w, ang, R, tol = [], [], np.zeros((m, 2 * len(goals))), []
    r0 = 0
    for gi, g in enumerate(goals):
        rows = g.rows
        if g.kind is GoalKind.ORIENTATION:
            a = [True] * rows
        elif g.kind is GoalKind.POSE or (g.kind is GoalKind.LOOP and g.loop_pose):
            a = [False, False, False, True, True, True]
        else:
            a = [False] * rows
        for k in range(rows):
            R[r0 + k, 2 * gi + (1 if a[k] else 0)] = 1.0
        w += [np.sqrt(g.weight)] * rows
        ang += a
        tol += [problem.tol_position, problem.tol_orientation]
        r0 += rows
    single = problem.single_site()
    st = _Structure(
        m=m,
        sqrt_w=np.array(w),
        row_angle=np.array(ang, dtype=bool),
        residual_matrix=R,
        tol=np.array(tol),
        single=single,
        kernel=chain_kernel(problem.model, single[0]) if single else None,
    )
    for a_ in (st.sqrt_w, st.row_angle, st.residual_matrix, st.tol):
        a_.flags.writeable = False
    if len(cache) > 256:
        cache.clear()
    cache[key] = st
    return st


class Evaluator:
    """Stacked goal errors / Jacobians of ``problem`` for batches of configurations.

    Attributes: ``m`` rows, ``nq`` columns; ``sqrt_w`` (m,) row weights; ``row_angle`` (m,) True for
    orientation rows (rad), False for length rows (m); ``residual_matrix`` (m, 2G) sums squared rows
    into each goal's position / orientation residual; ``tol`` (2G,) the matching tolerances.
    """

    def __init__(
        self,
        problem: Problem,
        targets: Array | None = None,
        *,
        jacobian: str = "analytic",
        fd_eps: float = 1e-6,
    ) -> None:
        if jacobian not in JACOBIAN_MODES:
            raise InputError(f"jacobian={jacobian!r} invalid; valid: {', '.join(JACOBIAN_MODES)}")
        self.problem = problem
        self.model = problem.model
        self.nq = self.model.nq
        self.fd = jacobian == "finite_difference"
        self.fd_eps = float(fd_eps)
        goals = problem.goals
        st = _structure(problem)
        self.m = st.m
        self.sqrt_w = st.sqrt_w
        self.row_angle = st.row_angle
        self.residual_matrix = st.residual_matrix
        self.tol = st.tol
        self.single = st.single
        self.kind = self.single[1] if self.single else None
        self.kernel: ChainKernel | None = st.kernel
        self.targets: Array | None = None
        if targets is not None:
            if self.single is None:
                raise InputError(
                    "per-element targets need a problem with exactly one position / orientation / "
                    f"pose goal; this one has {len(goals)} goal(s): " + ", ".join(g.label for g in goals)
                )
            t = np.array(targets, dtype=float)  # a copy: never alias the caller's array
            shape = {GoalKind.POSITION: (3,), GoalKind.ORIENTATION: (3, 3), GoalKind.POSE: (4, 4)}[
                self.kind  # type: ignore[index]
            ]
            if t.ndim != 1 + len(shape) or t.shape[1:] != shape:
                raise ShapeError(f"targets must have shape (B, {', '.join(map(str, shape))}), got {t.shape}")
            if not np.all(np.isfinite(t)):
                bad = int(np.argwhere(~np.isfinite(t.reshape(t.shape[0], -1)))[0, 0])
                raise InputError(f"targets[{bad}] is not finite; give finite numbers")
            if self.kind is not GoalKind.POSITION:
                Rt = t[..., :3, :3]
                orth = np.abs(Rt @ np.swapaxes(Rt, -1, -2) - np.eye(3)).max(axis=(-1, -2)) < 1e-6
                det = np.linalg.det(Rt) > 0
                if not np.all(orth & det):
                    bad = int(np.flatnonzero(~(orth & det))[0])
                    raise InputError(f"targets[{bad}]: rotation is not orthonormal with det +1")
            self.targets = t

    # -- the single-goal target for a batch -----------------------------------------------------------
    def _target(self, rows: NDArray[np.int64] | None, B: int) -> Array:
        if self.targets is None:
            return self.problem.goals[0].target[None]
        return self.targets if rows is None else self.targets[rows]

    def _single_error(self, T: Array, tgt: Array) -> Array:
        kind = self.kind
        if kind is GoalKind.POSITION:
            return tgt - T[:, :3, 3]
        Rt = tgt if kind is GoalKind.ORIENTATION else tgt[:, :3, :3]
        M = Rt @ np.swapaxes(T[:, :3, :3], 1, 2)
        er = _log1(M) if M.shape[0] == 1 else fast_log_so3(M)
        if kind is GoalKind.ORIENTATION:
            return er
        return np.concatenate([tgt[:, :3, 3] - T[:, :3, 3], er], axis=1)

    def _single_jac(self, J6: Array) -> Array:
        if self.kind is GoalKind.POSITION:
            return J6[:, :3]
        if self.kind is GoalKind.ORIENTATION:
            return J6[:, 3:]
        return J6

    # -- public -------------------------------------------------------------------------------------------
    def error(self, Q: Array, rows: NDArray[np.int64] | None = None) -> Array:
        """Stacked unweighted error (B, m) at configurations Q (B, nq)."""
        return self._goal_error(Q, rows)

    def _goal_error(self, Q: Array, rows: NDArray[np.int64] | None) -> Array:
        B = Q.shape[0]
        if self.single is not None:
            if self.kernel is not None:
                T = self.kernel.transforms(Q)
            else:
                kin = forward_kinematics(self.model, Q)
                T = site_transforms(self.model, kin, [self.single[0]])[:, 0]
            return self._single_error(T, self._target(rows, B))
        errs, _ = stack_goals(self.problem, forward_kinematics(self.model, Q))
        return np.concatenate(errs, axis=-1)

    def __call__(self, Q: Array, rows: NDArray[np.int64] | None = None) -> tuple[Array, Array]:
        """``(e (B, m), J (B, m, nq))`` at configurations Q (B, nq), unweighted."""
        if self.fd:
            return self.error(Q, rows), self._fd_jacobian(Q, rows)
        return self._goal_eval(Q, rows)

    def _goal_eval(self, Q: Array, rows: NDArray[np.int64] | None) -> tuple[Array, Array]:
        B = Q.shape[0]
        if self.single is not None:
            if self.kernel is not None:
                T, J6 = self.kernel.evaluate(Q)
            else:
                kin = forward_kinematics(self.model, Q)
                s = [self.single[0]]
                T = site_transforms(self.model, kin, s)[:, 0]
                J6 = site_jacobians(self.model, kin, s)[:, 0]
            return self._single_error(T, self._target(rows, B)), self._single_jac(J6)
        errs, jacs = stack_goals(self.problem, forward_kinematics(self.model, Q))
        return np.concatenate(errs, axis=-1), np.concatenate(jacs, axis=-2)

    def _fd_jacobian(self, Q: Array, rows: NDArray[np.int64] | None) -> Array:
        B, n = Q.shape
        h = self.fd_eps
        H = np.eye(n) * h
        Qs = np.concatenate([Q[:, None, :] + H, Q[:, None, :] - H], axis=1).reshape(B * 2 * n, n)
        r = None
        if self.targets is not None:
            r = np.repeat(np.arange(B) if rows is None else rows, 2 * n)
        E = self.error(Qs, r).reshape(B, 2, n, self.m)
        return -np.swapaxes(E[:, 0] - E[:, 1], 1, 2) / (2 * h)

    def residuals(self, e: Array) -> Array:
        """Per-goal residual norms (B, 2G): columns (position of goal 0, orientation of goal 0, ...)."""
        return np.sqrt((e * e) @ self.residual_matrix)

    def converged(self, res: Array) -> NDArray[np.bool_]:
        """(B,) True where every goal is within its tolerances."""
        return np.all(res <= self.tol, axis=-1)
