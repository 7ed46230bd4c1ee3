"""The analysis' view of a problem's goals, and its multi-start refinement (analysis-private).

* :class:`Task` — the stacked goal error and Jacobian of a batch of configurations, through the
  solvers' one goal evaluator (:class:`ikcore.solvers.evaluate.Evaluator`), rows weighted by
  ``√w`` (so ``|e|² = Σ w_i |e_i|²``, the objective every solver minimises), locked entries with
  zero Jacobian columns, and the largest position / orientation residual over the goals.
* :func:`refine` / :func:`refine_to_points` — the multi-start refinement of
  :mod:`ikcore.analysis.solutions` and :mod:`ikcore.analysis.reach_map2d`: a thin driver of the
  solvers' damped least squares (:func:`ikcore.solvers.drivers.batch_solve`, what
  :func:`~ikcore.solvers.solve_batch` runs: one vectorised batch over the seeds, the Jacobian
  methods' one per-iteration rule; without the proof test of stopped seeds) with the analysis' settings —
  ``dq = J̃ᵀ(J̃J̃ᵀ + λ I)⁻¹ ẽ`` with Sugihara's damping ``λ = ½|ẽ|² + λ̄``, λ̄ = 1e-6 ℓ² (ℓ a
  length scale of the model), the step scaled to ``max_step`` rad (or m) per entry, the result
  clipped into the joint limits, no target clamping, no restarts — until each seed is
  *polished* (every residual ≤ ``polish`` × tolerance), stalls (6 iterations without a relative
  decrease of 1e-3), or runs out of iterations or time.
* :func:`dls_step` — the damped least-squares step of the Jacobian methods
  (:func:`ikcore.solvers.jacobian.damped_step`), for the null-space walks.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..cache import derived
from ..errors import ShapeError
from ..kinematics import forward_kinematics
from ..model import Model
from ..problem import GoalKind, Problem, Status
from ..solvers.evaluate import Evaluator
from ..solvers.jacobian import damped_step

Array = NDArray[np.float64]


def dls_step(e: Array, J: Array, lam: Array) -> Array:
    """``Jᵀ (J Jᵀ + λ I)⁻¹ e`` for e (B, m), J (B, m, n), λ (B,): the Jacobian methods' damped
    step (:func:`ikcore.solvers.jacobian.damped_step`, the n × n form when m > n)."""
    return damped_step(J, e, lam)


class Task:
    """Evaluates a problem's stacked weighted error and Jacobian for a batch of configurations.

    ``__call__(Q)`` returns ``e`` (B, m) and ``J`` (B, m, nq) — the evaluator's rows times ``√w``,
    locked columns zero — and the largest position residual (B,) (m) and orientation residual
    (B,) (rad) over the goals (unweighted), like :class:`SolveResult`.
    """

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        self.model = problem.model
        self.nq = self.model.nq
        self.ev = Evaluator(problem)
        self.kind: GoalKind | None = self.ev.kind
        self.chain = self.ev.kernel
        """the compiled chain of a single site goal (:mod:`ikcore.kinematics.chain`), or None."""
        self.rows = problem.rows
        lock = np.zeros(self.nq, dtype=bool)
        lock[list(problem.locked)] = True
        self.locked = lock
        self.lower = np.asarray(problem.lower, dtype=float)
        self.upper = np.asarray(problem.upper, dtype=float)

    def __call__(self, Q: Array) -> tuple[Array, Array, Array, Array]:
        ev = self.ev
        e, J = ev(Q)
        res = ev.residuals(e)
        pos, rot = res[:, 0::2].max(axis=1), res[:, 1::2].max(axis=1)
        if not ev.unit_weights:
            e = e * ev.sqrt_w
            J = J * ev.sqrt_w[:, None]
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
    targets: Array | None = None,
) -> RefineResult:
    """Damped least squares from every row of Q0 (B, nq) at once; see the module docstring.

    ``time_budget`` (s): stop iterating once it is spent (the seeds still running keep their
    current configuration and residuals). ``targets`` (B, ...): row b aims the problem's single
    goal at ``targets[b]`` (as in :func:`ikcore.solvers.solve_batch`). ``converged`` is judged
    against the problem's own tolerances."""
    from ..solvers.drivers import batch_solve
    from ..solvers.jacobian import DLSMethod, DLSParams

    task = task or Task(problem)
    ell = length_scale(problem) if scale is None else scale
    # every goal blended by its weight and no rest pull: the refinement finds solutions of the
    # goals alone (no hard-goal level, no posture prior)
    polished = dataclasses.replace(
        problem,
        goals=tuple(dataclasses.replace(g, hard=False) if g.hard else g for g in problem.goals),
        rest_weight=0.0,
        tol_position=problem.tol_position * polish,
        tol_orientation=problem.tol_orientation * polish,
        max_iterations=max(int(max_iterations), 1),
        time_budget=None if time_budget is None else max(float(time_budget), 1e-12),
    )
    # λ² = λ̄ + ½|ẽ|²: fixed damping √λ̄ plus error_gain·|ẽ|²; limits clipped after the step
    params = DLSParams(
        adaptive=False,
        damping=min(1e-3 * ell, 10.0),
        error_gain=0.5,
        max_step=max_step,
        max_target_distance=0.0,
        max_target_angle=0.0,
        limit_passes=0,
        backtrack=False,
        stall_tol=2e-3,  # E = ½|ẽ|²: a relative decrease of |ẽ| by 1e-3 counts as progress
        stall_patience=6,
        auto_restarts=False,
    )
    Q0 = np.asarray(Q0, dtype=float)
    if int(max_iterations) <= 0:  # nothing to iterate: the residuals at the (clipped) starts
        Q = np.clip(Q0, task.lower, task.upper)
        _, _, pos, rot = task(Q)
        return RefineResult(Q, pos, rot, task.ok(pos, rot), np.zeros(Q.shape[0], dtype=np.int64))
    # the framework's batch loop without the proof test of stopped seeds (only q is read)
    br = batch_solve(polished, DLSMethod(), Q0, targets, params, verdicts=False)
    pos, rot = br.position_error, br.orientation_error
    timed_out = bool(np.any(br.status == Status.TIME_BUDGET))
    return RefineResult(br.q, pos, rot, task.ok(pos, rot), br.iterations, timed_out)


def refine_to_points(
    problem: Problem,
    Q0: Array,
    targets: Array,
    *,
    max_iterations: int = 40,
    polish: float = 1.0,
    time_budget: float | None = None,
) -> RefineResult | None:
    """:func:`refine` where row b of Q0 (B, nq) aims its site at ``targets[b]`` (B, 3): many
    position targets at once (e.g. checking the empty cells of a reachability map). ``problem``
    has one position goal (its target is ignored) on a serial chain of 1-DOF joints; None when
    it has not (no batched per-row path for that model)."""
    task = Task(problem)
    if task.ev.kernel is None or task.kind is not GoalKind.POSITION:
        return None
    T = np.asarray(targets, dtype=float).reshape(-1, 3)
    if T.shape[0] != np.asarray(Q0).shape[0]:
        raise ShapeError(
            f"refine_to_points: {T.shape[0]} targets for {np.asarray(Q0).shape[0]} rows of Q0; give one per row"
        )
    return refine(
        problem,
        Q0,
        task=task,
        max_iterations=max_iterations,
        polish=polish,
        time_budget=time_budget,
        targets=T,
    )
