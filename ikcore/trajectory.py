"""Smoothness over time: solving target trajectories, and joint-space splines fitted to goals.

Two ways to turn a sequence of goals into a joint trajectory ``q`` of shape (T, nq):

**Tracking** (:func:`track`) — solve frame after frame with the multi-goal solver
(:mod:`ikcore.solvers.prioritized`), with three continuity devices:

* a *warm start*: frame t starts from the answer of frame t − 1;
* a *bound on the joint velocity per step*: ``|q_t − q_{t−1}|_∞ ≤ max_joint_step`` (rad or m per
  frame), imposed as extra box bounds ``[q_{t−1} − v, q_{t−1} + v] ∩ [lower, upper]`` handled by
  the solver's clamping loop — so it holds exactly, and a goal that would need a faster motion
  lags behind (reported unmet for that frame) instead of jumping;
* a *penalty on the change from the previous solution*: the posture task
  ``change_weight · (q_{t−1} − q)`` in the null space of every goal — among the configurations
  that meet the goals, the one nearest the previous frame (no drift along redundant directions).

**Spline control points** (:func:`fit_spline`) — the lecture's "DOF determined by control
points of a curve". The joint trajectory is a clamped uniform cubic B-spline

    q(s) = Σ_k B_k(s) c_k,   s ∈ [0, 1],   control points C = (c_0 … c_{K−1}) of shape (K, nq),

and the unknowns are the control points. Sample t (time s_t, its own goals) has error
``e_t(q(s_t))``; by the chain rule its Jacobian with respect to control point k is

    ∂e_t / ∂c_k = J_t(q(s_t)) · B_k(s_t)          (m_t × nq, J_t the ordinary goal Jacobian),

so the stacked Jacobian over all samples is the block matrix ``[B_k(s_t) J_t]`` of shape
(Σ m_t, K·nq). It is solved with the same strictly prioritized damped step as single poses (hard
goals of every sample first, then each priority level), accepted or rejected lexicographically
(Levenberg–Marquardt style). Joint limits hold on the *whole* curve, not only at the samples:
each control point is kept within the limits and a B-spline lies in the convex hull of its
control points. A smoothness prior (the second differences of the control points, pulled towards
zero in the null space of the goals) and ``fix_start`` (c_0 = q0, so q(0) = q0) are optional.

Both return a :class:`JointTrajectory` that reports its maximum per-step joint change.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InputError, ShapeError
from .problem import Goal, GoalReport, Problem, SolveResult, Status, goal_reports
from .solvers.nullspace import prioritized_direction
from .solvers.prioritized import solve
from .solvers.prioritized.levels import _context, _level_norms
from .solvers.prioritized.params import PrioritizedParams
from .solvers.prioritized.rule import _lex_compare

__all__ = [
    "JointTrajectory",
    "SplineParams",
    "SplineResult",
    "TrackParams",
    "TrackResult",
    "bspline_basis",
    "curve_points",
    "fit_spline",
    "spline_errors",
    "track",
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class JointTrajectory:
    """A sampled joint trajectory and its continuity figures."""

    q: Array
    """(T, nq) configurations."""
    times: Array
    """(T,) sample times (frame index for tracking; s ∈ [0, 1] for splines)."""

    @property
    def steps(self) -> Array:
        """(T−1,) largest joint change between consecutive samples, ``max_j |q_{t+1,j} − q_{t,j}|``."""
        if self.q.shape[0] < 2:
            return np.zeros(0)
        return np.max(np.abs(np.diff(self.q, axis=0)), axis=1)

    @property
    def max_step(self) -> float:
        """The maximum per-step joint change (rad or m): the figure the issue asks for."""
        s = self.steps
        return float(s.max()) if s.size else 0.0


def _check_frames(problem: Problem, frames: Sequence[Sequence[Goal]], what: str) -> list[tuple[Goal, ...]]:
    if not isinstance(problem, Problem):
        raise InputError(f"expected a Problem (its settings are used for every {what}), got {type(problem)}")
    out = []
    for t, f in enumerate(frames):
        goals = tuple(f)
        if not goals or not all(isinstance(g, Goal) for g in goals):
            raise InputError(f"{what} {t}: needs a non-empty sequence of Goal objects")
        out.append(goals)
    if not out:
        raise InputError(f"no {what}s given; pass at least one sequence of goals")
    return out


# ------------------------------------------------------------------------------------------------
# tracking
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TrackParams:
    """Continuity settings of :func:`track`.

    ``max_joint_step`` (rad or m per frame; None = unbounded) bounds ``|q_t − q_{t−1}|_∞``;
    ``change_weight`` ∈ [0, 1] is the null-space pull towards the previous frame's answer;
    ``solver`` the multi-goal solver's parameters.
    """

    max_joint_step: float | None = 0.05
    change_weight: float = 0.2
    solver: PrioritizedParams = field(default_factory=PrioritizedParams)

    def __post_init__(self) -> None:
        v = self.max_joint_step
        if v is not None and not (math.isfinite(v) and v > 0):
            raise InputError(
                f"TrackParams.max_joint_step must be > 0 (rad or m per frame) or None, got {v!r}"
            )
        if not (0.0 <= self.change_weight <= 1.0):
            raise InputError(f"TrackParams.change_weight must lie in [0, 1], got {self.change_weight!r}")


@dataclass(frozen=True)
class TrackResult:
    """The tracked trajectory, one :class:`SolveResult` per frame, and the overall verdict."""

    trajectory: JointTrajectory
    results: tuple[SolveResult, ...]
    wall_time: float

    @property
    def converged(self) -> NDArray[np.bool_]:
        """(T,) True for the frames whose goals were all met."""
        return np.array([r.status is Status.CONVERGED for r in self.results], dtype=bool)

    @property
    def max_step(self) -> float:
        """Maximum per-step joint change of the trajectory (rad or m), the start pose included."""
        return self.trajectory.max_step


def track(
    problem: Problem,
    frames: Sequence[Sequence[Goal]],
    q0: ArrayLike,
    params: TrackParams | None = None,
) -> TrackResult:
    """Solve a target trajectory frame by frame (warm start, velocity bound, change penalty).

    ``problem`` supplies the model and the settings (tolerances, limits, rest weight, budget);
    ``frames[t]`` the goals of frame t (e.g. the same goals with moving targets, see
    :meth:`ikcore.problem.Goal.with_target`). ``q0`` (nq,) is the pose before the first frame
    (not modified). Returns the trajectory ``q`` of shape (T + 1, nq) — row 0 is q0, so the
    first step is bounded too — and the per-frame results.
    """
    params = params or TrackParams()
    goals = _check_frames(problem, frames, "frame")
    model = problem.model
    q = model.check_q(q0, "q0")
    if q.ndim != 1:
        raise ShapeError(f"q0 must have shape ({model.nq},), got {q.shape}")
    q = np.clip(q, problem.lower, problem.upper)
    sp = replace(params.solver, reference_weight=params.change_weight)
    v = params.max_joint_step
    t0 = time.perf_counter()
    qs = [q.copy()]
    results = []
    for g in goals:
        pr = problem.with_goals(g)
        lo = None if v is None else q - v
        hi = None if v is None else q + v
        r = solve(pr, q, sp, lower=lo, upper=hi, reference=q)
        results.append(r)
        q = r.q
        qs.append(q.copy())
    traj = JointTrajectory(np.array(qs), np.arange(len(qs), dtype=float))
    return TrackResult(traj, tuple(results), time.perf_counter() - t0)


# ------------------------------------------------------------------------------------------------
# splines
# ------------------------------------------------------------------------------------------------
def bspline_basis(n_control: int, s: ArrayLike, degree: int = 3) -> Array:
    """Clamped uniform B-spline basis on [0, 1]: (len(s), n_control), rows sum to 1.

    Knots: ``degree + 1`` copies of 0 and of 1 around ``n_control − degree − 1`` uniform inner
    knots (so q(0) = c_0 and q(1) = c_{K−1}). Cox–de Boor recursion; s outside [0, 1] is clipped.
    """
    K, p = int(n_control), int(degree)
    if p < 0 or K < p + 1:
        raise InputError(f"a degree-{p} B-spline needs at least {p + 1} control points, got {K}")
    s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, 1.0)
    inner = np.linspace(0.0, 1.0, K - p + 1)[1:-1]
    knots = np.concatenate([np.zeros(p + 1), inner, np.ones(p + 1)])
    # degree 0: the half-open span [t_i, t_{i+1}), with s = 1 in the last non-empty span
    N = ((knots[None, :-1] <= s[:, None]) & (s[:, None] < knots[None, 1:])).astype(float)
    last = K - 1  # index of the last non-empty span for clamped knots
    N[s >= 1.0, :] = 0.0
    N[s >= 1.0, last] = 1.0
    for d in range(1, p + 1):
        n = N.shape[1] - 1
        out = np.zeros((s.size, n))
        for i in range(n):
            den1 = knots[i + d] - knots[i]
            den2 = knots[i + d + 1] - knots[i + 1]
            if den1 > 0:
                out[:, i] += (s - knots[i]) / den1 * N[:, i]
            if den2 > 0:
                out[:, i] += (knots[i + d + 1] - s) / den2 * N[:, i + 1]
        N = out
    return N


def curve_points(control: ArrayLike, n: int, degree: int = 3) -> Array:
    """``n`` points (n, d) evenly spaced in s on the clamped B-spline with control points (K, d).

    A *target* curve given by control points: e.g. ``[(goal.with_target(p),) for p in
    curve_points(P, 60)]`` is a list of frames for :func:`track`.
    """
    P = np.asarray(control, dtype=float)
    if P.ndim != 2 or not np.all(np.isfinite(P)):
        raise InputError(f"control points must be a finite (K, d) array, got shape {P.shape}")
    if int(n) < 1:
        raise InputError(f"need at least 1 point, got {n}")
    return bspline_basis(P.shape[0], np.linspace(0.0, 1.0, int(n)), degree) @ P


@dataclass(frozen=True)
class SplineParams:
    """Settings of :func:`fit_spline`.

    ``n_control`` control points K (≥ 4 for a cubic); ``fix_start``: c_0 = q0 (the curve starts at
    q0); ``smoothness`` ∈ [0, 1]: null-space pull of the control points' second differences towards
    0; ``n_out``: samples of the returned dense trajectory; ``max_iterations``; ``settle_tol``: once
    every goal is met, stop when a step is below this (rad or m per control-point entry); ``solver``: damping
    and tolerances of the prioritized step (its ``mode`` chooses priority or weighted levels).
    """

    n_control: int = 6
    fix_start: bool = True
    smoothness: float = 0.0
    n_out: int = 101
    max_iterations: int = 100
    settle_tol: float = 1e-3
    solver: PrioritizedParams = field(default_factory=PrioritizedParams)

    def __post_init__(self) -> None:
        if int(self.n_control) < 4:
            raise InputError(
                f"SplineParams.n_control must be >= 4 for a cubic B-spline, got {self.n_control}"
            )
        if not (0.0 <= self.smoothness <= 1.0):
            raise InputError(f"SplineParams.smoothness must lie in [0, 1], got {self.smoothness!r}")
        if int(self.n_out) < 2:
            raise InputError(f"SplineParams.n_out must be >= 2, got {self.n_out}")
        if not (math.isfinite(self.settle_tol) and self.settle_tol > 0):
            raise InputError(f"SplineParams.settle_tol must be > 0, got {self.settle_tol!r}")
        if int(self.max_iterations) < 1:
            raise InputError(f"SplineParams.max_iterations must be >= 1, got {self.max_iterations}")


@dataclass(frozen=True)
class SplineResult:
    """The fitted control points, the dense trajectory and a per-sample, per-goal report."""

    control: Array
    """(K, nq) control points."""
    trajectory: JointTrajectory
    """the curve sampled at ``n_out`` uniform times in [0, 1]."""
    sample_q: Array
    """(T, nq) the curve at the goal samples' times."""
    reports: tuple[tuple[GoalReport, ...], ...]
    """per sample, per goal: met, residuals, level."""
    status: Status
    iterations: int
    wall_time: float
    message: str = ""

    @property
    def max_step(self) -> float:
        """Maximum per-step joint change of the dense trajectory (rad or m)."""
        return self.trajectory.max_step


class _SplineProblem:
    """Samples sharing one goal structure: targets stacked per goal with a leading T axis."""

    def __init__(self, problem: Problem, samples: Sequence[Sequence[Goal]], times: ArrayLike | None, K: int):
        goals = _check_frames(problem, samples, "sample")
        T = len(goals)
        base = goals[0]

        def key(g: Goal) -> tuple:
            return (g.kind, g.site, g.other_site, g.axes, g.loop_pose, g.weight, int(g.priority), g.hard)

        for t, gs in enumerate(goals):
            if len(gs) != len(base) or any(key(a) != key(b) for a, b in zip(gs, base, strict=True)):
                raise InputError(
                    f"sample {t}: its goals must match sample 0's (same kinds, sites, weights and "
                    "priorities; only targets may differ)"
                )
        if times is None:
            s = np.linspace(0.0, 1.0, T + 1)[1:] if T else np.zeros(0)
        else:
            s = np.asarray(times, dtype=float).reshape(-1)
            if s.shape != (T,) or not np.all(np.isfinite(s)) or np.any((s < 0) | (s > 1)):
                raise InputError(
                    f"times must be {T} finite numbers in [0, 1], got {np.asarray(times).tolist()}"
                )
        self.problem = problem.with_goals(base)
        self.goals = goals
        self.times = s
        self.B = bspline_basis(K, s)
        self.K = K
        self.targets = [np.stack([gs[i].target for gs in goals]) for i in range(len(base))]


def spline_errors(
    problem: Problem,
    samples: Sequence[Sequence[Goal]],
    control: ArrayLike,
    times: ArrayLike | None = None,
) -> tuple[Array, Array]:
    """Stacked errors (T, m) of the samples on the spline with ``control`` (K, nq), and their
    Jacobian with respect to the control points by the chain rule: (T, m, K, nq) with
    ``∂e_t/∂c_k = B_k(s_t) J_t``. (Exposed so tests can check the chain rule numerically.)"""
    C = np.asarray(control, dtype=float)
    if C.ndim != 2 or C.shape[1] != problem.model.nq:
        raise ShapeError(f"control must have shape (K, {problem.model.nq}), got {C.shape}")
    sp = _SplineProblem(problem, samples, times, C.shape[0])
    ctx = _context(sp.problem, "priority")
    e, kin = ctx.stack.errors(sp.B @ C, sp.targets)
    J = ctx.stack.jacobian(kin)  # (T, m, nq)
    return e, sp.B[:, None, :, None] * J[:, :, None, :]


def fit_spline(
    problem: Problem,
    samples: Sequence[Sequence[Goal]],
    q0: ArrayLike,
    params: SplineParams | None = None,
    *,
    times: ArrayLike | None = None,
) -> SplineResult:
    """Optimise the control points of a joint-space cubic B-spline so its samples meet the goals.

    ``samples[t]`` are the goals at time ``times[t]`` ∈ [0, 1] (default: uniform in (0, 1]); every
    sample must have the same goal structure (only targets differ). ``q0`` (nq,) initialises every
    control point (and is the start of the curve when ``fix_start``). ``problem`` supplies the
    model and settings (tolerances, limits, rest weight; its ``time_budget``, when set, bounds
    the whole fit: the fit stops after the iteration that spends it, with status TIME_BUDGET
    unless every goal is met). Returns control points, the dense trajectory (with its maximum
    per-step joint change) and per-sample reports.
    """
    params = params or SplineParams()
    model = problem.model
    q0 = model.check_q(q0, "q0")
    if q0.ndim != 1:
        raise ShapeError(f"q0 must have shape ({model.nq},), got {q0.shape}")
    K, n = int(params.n_control), model.nq
    sp = _SplineProblem(problem, samples, times, K)
    pr = sp.problem
    sop = params.solver
    ctx = _context(pr, sop.mode)
    t_start = time.perf_counter()
    q0c = np.clip(q0, pr.lower, pr.upper)
    C = np.tile(q0c, (K, 1))
    lo = np.tile(pr.lower, K)
    hi = np.tile(pr.upper, K)
    free = np.tile(ctx.free, K)
    if params.fix_start:
        free[:n] = False
    Tn = sp.B.shape[0]
    L = ctx.levels
    lam = np.full(L, sop.damping)
    # second-difference operator on control points (K−2, K)
    D = np.zeros((max(K - 2, 0), K))
    for i in range(K - 2):
        D[i, i : i + 3] = (1.0, -2.0, 1.0)
    DtD = D.T @ D
    if K > 2:
        DtD /= np.linalg.eigvalsh(DtD).max()  # eigenvalues in [0, 1]: a stable step for gains ≤ 1

    targets = ctx.stack.prepare(sp.targets)

    def evaluate(Cm: Array) -> tuple[Array, object]:
        return ctx.stack.errors(sp.B @ Cm, targets)

    def level_E(e: Array) -> Array:
        return ((e * e) @ ctx.level_matrix).sum(axis=0)

    def met(e: Array) -> tuple[bool, Array, Array]:
        pos, ori = ctx.stack.residuals(e)
        ok = bool(np.all(pos <= pr.tol_position) and np.all(ori <= pr.tol_orientation))
        return ok, pos, ori

    e, kin = evaluate(C)
    status: Status | None = None
    pscale = 1.0  # posture gain scale: halved on a rejected step, restored on acceptance
    stall = 0
    it = 0
    for it in range(1, params.max_iterations + 1):  # noqa: B007 - `it` is reported
        ok, _, _ = met(e)
        J = ctx.stack.jacobian(kin)  # (T, m, nq)
        ew = ctx.sw * e[:, ctx.perm]  # (T, m)
        Jw = ctx.sw[None, :, None] * J[:, ctx.perm, :]  # (T, m, nq)
        errs, jacs = [], []
        for a, b in ctx.bounds:
            errs.append(ew[:, a:b].reshape(-1))
            big = sp.B[:, None, :, None] * Jw[:, a:b, None, :]  # (T, m_k, K, nq)
            jacs.append(big.reshape(Tn * (b - a), K * n))
        z = None
        x = C.reshape(-1)
        if params.smoothness > 0 and K > 2:
            z = -params.smoothness * (DtD @ C).reshape(-1)
        if pr.rest_weight > 0:
            zr = min(pr.rest_weight, 1.0) * (np.tile(model.rest, K) - x)
            z = zr if z is None else z + zr
        if z is not None:
            z = pscale * z
        dx, _, _ = prioritized_direction(
            errs, jacs, lam, free=free, lower=lo - x, upper=hi - x, posture=z, sv_tol=sop.sv_tol
        )
        size = float(np.max(np.abs(dx))) if dx.size else 0.0
        if size > sop.max_step:
            dx *= sop.max_step / size
            size = sop.max_step
        if ok and size <= params.settle_tol:
            status = Status.CONVERGED
            break
        if size <= sop.step_tol:
            status = Status.CONVERGED if ok else Status.STALLED
            break
        C_new = np.clip(x + dx, lo, hi).reshape(K, n)
        e_new, kin_new = evaluate(C_new)
        finite = bool(np.all(np.isfinite(e_new)))
        E_old = level_E(e)
        E_new = level_E(e_new) if finite else E_old
        pred = np.array([float(np.sum((r - Jk @ dx) ** 2)) for r, Jk in zip(errs, jacs, strict=True)])
        if finite:
            n_old, n_met = _level_norms(pr, ctx, e, sop)
            n_new, _ = _level_norms(pr, ctx, e_new, sop)
            band = ctx.band * Tn
            cmp = _lex_compare(E_old, E_new, pred, band, n_old, n_new, n_met <= 1.0, ctx.band_f, ctx.cap_f)
        else:
            cmp = 1
        if cmp <= 0:
            progress = bool(np.any(E_old - E_new > 1e-12 * np.maximum(E_old, 1e-300)))
            stall = 0 if progress else stall + 1
            C, e, kin = C_new, e_new, kin_new
            lam = np.maximum(lam / 3.0, sop.min_damping)
            pscale = min(1.0, 2.0 * pscale)
        else:
            k = cmp - 1
            lam[k:] *= 4.0
            pscale *= 0.5
            stall += 1
            if lam[k] > sop.max_damping:
                status = Status.CONVERGED if ok else Status.STALLED
                break
        if stall >= sop.stall_patience:
            status = Status.CONVERGED if met(e)[0] else Status.STALLED
            break
        if pr.time_budget is not None and time.perf_counter() - t_start > pr.time_budget:
            # the whole fit's budget is spent: the best control points so far, honestly labelled
            status = Status.CONVERGED if met(e)[0] else Status.TIME_BUDGET
            break
    ok, pos, ori = met(e)
    if status is None:
        status = Status.CONVERGED if ok else Status.MAX_ITERATIONS
    if status is Status.CONVERGED and not ok:
        status = Status.STALLED
    why = ["unmet at this sample"] * len(pr.goals)
    reports = [goal_reports(pr, pos[t], ori[t], levels=ctx.goal_level, reasons=why) for t in range(Tn)]
    s_out = np.linspace(0.0, 1.0, int(params.n_out))
    dense = JointTrajectory(bspline_basis(K, s_out) @ C, s_out)
    n_unmet = sum(not r.met for row in reports for r in row)
    msg = (
        f"all goals met at all {Tn} samples"
        if n_unmet == 0
        else f"{n_unmet} goal-samples unmet of {Tn * len(pr.goals)}"
    )
    return SplineResult(
        control=C.copy(),
        trajectory=dense,
        sample_q=sp.B @ C,
        reports=tuple(reports),
        status=status,
        iterations=it,
        wall_time=time.perf_counter() - t_start,
        message=msg,
    )
