"""Batched task evaluation and a small batched damped-least-squares refinement (analysis-private).

The multi-start enumeration of :mod:`ikcore.analysis.solutions` solves the same problem from
many seeds at once. Until the solver package's vectorised ``solve_batch`` is available this module
does it itself, vectorised over seeds (no Python loop over the batch):

    dq = Jᵀ (J Jᵀ + λ I)⁻¹ e,    λ = ½ |e|² + λ̄          (Sugihara's damping, λ̄ = 1e-6 ℓ²)

with ``e`` the stacked (weighted) goal error, ``J`` its Jacobian, ℓ a length scale of the model,
the step clipped to ``max_step`` rad (or m) per entry and the result clamped into the joint limits
(when the problem uses them) inside every step. Locked entries get zero Jacobian columns.
Each seed stops when it is *polished* (every residual ≤ ``polish`` × tolerance), or stalls.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..cache import derived
from ..errors import ShapeError
from ..kinematics import forward_kinematics
from ..kinematics.chain import SerialChain, serial_chain
from ..model import Model
from ..problem import GoalKind, Problem, goal_residuals, stack_goals
from ..spatial import log_so3

Array = NDArray[np.float64]


class Task:
    """Evaluates a problem's stacked error and Jacobian for a batch of configurations.

    ``__call__(Q)`` returns ``e`` (B, m), ``J`` (B, m, nq), and the largest position residual
    (B,) (m) and orientation residual (B,) (rad) over the goals, like :class:`SolveResult`.
    One site goal on a serial path of 1-DOF joints takes the lean :mod:`ikcore.kinematics.chain` path.
    """

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        self.model = problem.model
        self.nq = self.model.nq
        self.chain: SerialChain | None = None
        self.kind: GoalKind | None = None
        single = problem.single_site()
        if single is not None:
            self.chain = serial_chain(self.model, single[0])
            self.kind = single[1]
            self.goal = problem.goals[0]
        self.rows = problem.rows
        lock = np.zeros(self.nq, dtype=bool)
        lock[list(problem.locked)] = True
        self.locked = lock
        self.lower = np.asarray(problem.lower, dtype=float)
        self.upper = np.asarray(problem.upper, dtype=float)

    def __call__(self, Q: Array) -> tuple[Array, Array, Array, Array]:
        if self.chain is not None:
            g = self.goal
            B = Q.shape[0]
            if self.kind is GoalKind.POSITION:
                p, J = self.chain.position_jacobian(Q)
                e = g.target - p
                pos = np.sqrt(np.einsum("bi,bi->b", e, e))
                rot = np.zeros(B)
            elif self.kind is GoalKind.ORIENTATION:
                R, p, J6 = self.chain.jacobian(Q)
                e = log_so3(g.target @ np.swapaxes(R, -1, -2))
                J = J6[:, 3:]
                pos = np.zeros(B)
                rot = np.linalg.norm(e, axis=-1)
            else:
                R, p, J6 = self.chain.jacobian(Q)
                ep = g.target[:3, 3] - p
                er = log_so3(g.target[:3, :3] @ np.swapaxes(R, -1, -2))
                e = np.concatenate([ep, er], axis=-1)
                J = J6
                pos = np.linalg.norm(ep, axis=-1)
                rot = np.linalg.norm(er, axis=-1)
            if g.weight != 1.0:
                e = e * g.weight
                J = J * g.weight
        else:
            kin = forward_kinematics(self.model, Q)
            errs, jacs = stack_goals(self.problem, kin)
            pos = np.zeros(Q.shape[0])
            rot = np.zeros(Q.shape[0])
            for goal, eg in zip(self.problem.goals, errs, strict=True):
                pr, rr = goal_residuals(goal, eg)
                pos = np.maximum(pos, pr)
                rot = np.maximum(rot, rr)
            w = [goal.weight for goal in self.problem.goals]
            e = np.concatenate([eg * wg for wg, eg in zip(w, errs, strict=True)], -1)
            J = np.concatenate([Jg * wg for wg, Jg in zip(w, jacs, strict=True)], -2)
        if self.locked.any():
            J = J.copy()
            J[..., self.locked] = 0.0
        return e, J, pos, rot

    def ok(self, pos: Array, rot: Array, factor: float = 1.0) -> NDArray[np.bool_]:
        """True where every residual is within ``factor`` × the problem's tolerances."""
        return (pos <= self.problem.tol_position * factor) & (rot <= self.problem.tol_orientation * factor)


def length_scale(problem: Problem) -> float:
    """A characteristic length of the model (m): total distance between successive body origins
    at rest, at least 1e-3 (kept in the model's derived table)."""
    return derived(problem.model, "analysis_length_scale", lambda: _length_scale(problem.model))


def _length_scale(model: Model) -> float:
    kin = forward_kinematics(model, model.rest)
    P = kin.T_world_body[:, :3, 3]
    par = np.asarray(model.parent)
    d = np.linalg.norm(P[par >= 0] - P[par[par >= 0]], axis=-1).sum() if np.any(par >= 0) else 0.0
    d += float(np.linalg.norm(P[par < 0], axis=-1).sum())
    return max(float(d), 1e-3)


def dls_step(e: Array, J: Array, lam: Array) -> Array:
    """Batched ``Jᵀ (J Jᵀ + λ I)⁻¹ e`` for e (B, m), J (B, m, n), λ (B,).

    With more rows than columns (many goals: m > n) the same step is computed as
    ``(Jᵀ J + λ I)⁻¹ Jᵀ e`` — an n × n system instead of m × m (identical for λ > 0; a scene
    with 201 position goals on 10 joints solves 10 × 10, not 603 × 603)."""
    m, n = J.shape[1], J.shape[2]
    Jt = np.swapaxes(J, 1, 2)
    if m > n:
        A = Jt @ J
        A[:, np.arange(n), np.arange(n)] += lam[:, None]
        return np.linalg.solve(A, (Jt @ e[..., None]))[..., 0]
    A = J @ Jt
    A[:, np.arange(m), np.arange(m)] += lam[:, None]
    y = np.linalg.solve(A, e[..., None])
    return (Jt @ y)[..., 0]


@dataclass(frozen=True)
class RefineResult:
    """Per-seed outcome of :func:`refine`. Shapes (B, nq) / (B,)."""

    Q: Array
    position_error: Array
    orientation_error: Array
    converged: NDArray[np.bool_]
    iterations: NDArray[np.int64]
    timed_out: bool = False
    """True when the time budget stopped seeds that were still iterating."""


def refine(
    problem: Problem,
    Q0: Array,
    *,
    task: Task | None = None,
    max_iterations: int = 60,
    polish: float = 1e-2,
    max_step: float = 0.6,
    scale: float | None = None,
    time_budget: float | None = None,
) -> RefineResult:
    """Batched damped least squares from every row of Q0 (B, nq); see the module docstring.

    ``time_budget`` (s): stop iterating once it is spent (the seeds still running keep their
    current configuration and residuals)."""
    t_end = None if time_budget is None else time.perf_counter() + float(time_budget)
    task = task or Task(problem)
    if task.chain is not None and task.kind is GoalKind.POSITION:
        return _refine_position_chain(
            problem, task, Q0, max_iterations, polish, max_step, scale, time_budget, None
        )
    lo, hi = task.lower, task.upper
    Q = np.clip(np.array(Q0, dtype=float), lo, hi)
    B = Q.shape[0]
    ell = length_scale(problem) if scale is None else scale
    lam_bar = 1e-6 * ell * ell
    tp = problem.tol_position * polish
    tr = problem.tol_orientation * polish
    pos = np.full(B, np.inf)
    rot = np.full(B, np.inf)
    iters = np.zeros(B, dtype=np.int64)
    # compact state of the seeds still iterating (scattered back when they leave)
    idx = np.arange(B)
    Qa = Q.copy()
    best = np.full(B, np.inf)
    stall = np.zeros(B, dtype=np.int64)
    n_it = 0
    pa = ra = np.zeros(0)
    timed_out = False
    for n_it in range(int(max_iterations) + 1):
        e, J, pa, ra = task(Qa)
        total = pa + ra
        improved = total < best * (1 - 1e-3)
        stall = np.where(improved, 0, stall + 1)
        best = np.minimum(best, total)
        keep = (stall < 6) & ((pa > tp) | (ra > tr))
        if n_it < max_iterations and keep.any() and t_end is not None and time.perf_counter() > t_end:
            timed_out = True
        if n_it == max_iterations or timed_out:
            keep[:] = False
        if not keep.all():
            out = ~keep
            sel = idx[out]
            Q[sel] = Qa[out]
            pos[sel] = pa[out]
            rot[sel] = ra[out]
            iters[sel] = n_it
            if not keep.any():
                idx = idx[:0]
                break
            idx, Qa, e, J, best, stall = idx[keep], Qa[keep], e[keep], J[keep], best[keep], stall[keep]
        lam = 0.5 * np.einsum("bi,bi->b", e, e) + lam_bar
        dq = dls_step(e, J, lam)
        big = np.abs(dq).max(axis=1)
        dq *= np.minimum(1.0, max_step / np.maximum(big, 1e-300))[:, None]
        Qa = np.clip(Qa + dq, lo, hi)
    return RefineResult(Q, pos, rot, task.ok(pos, rot), iters, timed_out)


def _refine_position_chain(
    problem: Problem,
    task: Task,
    Q0: Array,
    max_iterations: int,
    polish: float,
    max_step: float,
    scale: float | None,
    time_budget: float | None,
    targets: Array | None,
) -> RefineResult:
    """:func:`refine` for one position goal on a serial chain, in the batch-last layout of
    :meth:`SerialChain.position_jacobian_bl` (same algorithm, fewer microseconds per iteration).
    ``targets`` (B, 3): row b of Q0 aims at targets[b] instead of the goal's target."""
    t_end = None if time_budget is None else time.perf_counter() + float(time_budget)
    ch = task.chain
    assert ch is not None
    cols = ch.qidx
    lo, hi = task.lower, task.upper
    free = (~task.locked[cols]).astype(float)[:, None]  # (n, 1) zero for locked joints
    Q = np.clip(np.array(Q0, dtype=float), lo, hi)
    B = Q.shape[0]
    ell = length_scale(problem) if scale is None else scale
    lam_bar = 1e-6 * ell * ell
    w = float(task.goal.weight)
    target = task.goal.target[:, None] if targets is None else np.array(targets, dtype=float).T  # (3, B)
    per_row = targets is not None
    tp = problem.tol_position * polish
    pos = np.full(B, np.inf)
    rot = np.zeros(B)
    iters = np.zeros(B, dtype=np.int64)
    idx = np.arange(B)
    Qa = Q.copy()
    best = np.full(B, np.inf)
    stall = np.zeros(B, dtype=np.int64)
    eye = np.eye(3)[:, :, None]
    timed_out = False
    for n_it in range(int(max_iterations) + 1):
        p, J = ch.position_jacobian_bl(Qa)
        e = target - p  # (3, B)
        pa = np.sqrt(np.einsum("ib,ib->b", e, e))
        improved = pa < best * (1 - 1e-3)
        stall = np.where(improved, 0, stall + 1)
        best = np.minimum(best, pa)
        keep = (stall < 6) & (pa > tp)
        if n_it < max_iterations and keep.any() and t_end is not None and time.perf_counter() > t_end:
            timed_out = True
        if n_it == max_iterations or timed_out:
            keep[:] = False
        if not keep.all():
            out = ~keep
            sel = idx[out]
            Q[sel] = Qa[out]
            pos[sel] = pa[out]
            iters[sel] = n_it
            if not keep.any():
                break
            idx, Qa, e, J, best, stall, pa = (
                idx[keep],
                Qa[keep],
                e[:, keep],
                J[:, :, keep],
                best[keep],
                stall[keep],
                pa[keep],
            )
            if per_row:
                target = target[:, keep]
        J = J * (free * w)
        e = e * w
        A = np.einsum("inb,jnb->bij", J, J)
        A += (0.5 * (pa * w) ** 2 + lam_bar)[:, None, None] * eye[:, :, 0]
        y = np.linalg.solve(A, e.T[..., None])[..., 0]  # (B, 3)
        dq = np.einsum("inb,bi->bn", J, y)  # (B, n)
        big = np.abs(dq).max(axis=1)
        dq *= np.minimum(1.0, max_step / np.maximum(big, 1e-300))[:, None]
        Qn = Qa.copy()
        Qn[:, cols] += dq
        Qa = np.clip(Qn, lo, hi)
    return RefineResult(Q, pos, rot, task.ok(pos, rot), iters, timed_out)


def refine_to_points(
    problem: Problem,
    Q0: Array,
    targets: Array,
    *,
    max_iterations: int = 40,
    polish: float = 1.0,
    time_budget: float | None = None,
) -> RefineResult | None:
    """Batched DLS where row b of Q0 (B, nq) aims its site at ``targets[b]`` (B, 3): many
    position targets at once (e.g. checking the empty cells of a reachability map). ``problem``
    has one position goal (its target is ignored) on a serial chain of 1-DOF joints; None when
    it has not (no batched per-row path for that model)."""
    task = Task(problem)
    if task.chain is None or task.kind is not GoalKind.POSITION:
        return None
    T = np.asarray(targets, dtype=float).reshape(-1, 3)
    if T.shape[0] != np.asarray(Q0).shape[0]:
        raise ShapeError(
            f"refine_to_points: {T.shape[0]} targets for {np.asarray(Q0).shape[0]} rows of Q0; give one per row"
        )
    return _refine_position_chain(problem, task, Q0, max_iterations, polish, 0.6, None, time_budget, T)
