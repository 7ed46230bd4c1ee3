"""Every solution of a target: analytic branches, batched multi-start, clustering.

**Analytic.** A position goal on a 2-link planar arm has the two elbow branches of
:meth:`TwoLinkRegion.angles` (one on the singular circles, none outside the annulus); a pose goal
on a 3-link planar arm fixes the wrist point ``w = p − l3 u(ψ3)`` (ψ3 from the target's in-plane
angle), leaving the same two branches for links 1–2.

**Multi-start.** Otherwise ``n_seeds`` diverse seeds — the current pose, the rest pose and
uniform random configurations within the limits (unlimited revolute entries in [−π, π]) — are
refined together by a batched damped least-squares solver (:mod:`._refine`, vectorised over
seeds; the solver package's ``solve_batch`` can replace it). Converged seeds (every residual within
the problem's tolerances) are clustered greedily, best residual first: a seed joins the first
cluster whose representative is within ``cluster_tol`` in the *wrapped* ∞-norm — revolute
differences are taken modulo 2π into [−π, π), so θ and θ + 2π are the same solution; other entries
(prismatic, ball / free rotation vectors) compare directly. Default ``cluster_tol`` = 1e-2 (rad or
m): converged seeds of one isolated solution agree to ≈ tol_position / σ_min, far below it.

Whether the solutions found are isolated or lie on a common self-motion manifold is
:mod:`~ikcore.analysis.self_motion`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError
from ..model import Model
from ..problem import Goal, GoalKind, Problem, Status, pose_goal
from ._common import (
    TWO_PI,
    config_delta,
    planar_geometry,
    revolute_mask,
    sampling_bounds,
    wrap_angle,
)
from ._refine import Task, refine
from .manipulability import svd_measures, task_rows
from .two_link_region import TwoLinkRegion

__all__ = [
    "Solution",
    "SolutionSet",
    "analytic_solutions",
    "find_solutions",
    "fit_to_limits",
]

Array = NDArray[np.float64]

DEFAULT_CLUSTER_TOL = 1e-2


@dataclass(frozen=True)
class Solution:
    """One distinct solution."""

    q: Array
    """(nq,) the configuration (revolute entries shifted by 2π into the limits when possible)."""
    position_error: float
    """largest position residual over the goals (m)."""
    orientation_error: float
    """largest orientation residual over the goals (rad)."""
    converged: bool
    """every residual within the problem's tolerances."""
    limits_ok: bool
    """q within the model's joint limits."""
    distance: float
    """wrapped Euclidean distance from the current pose (rad / m)."""
    manipulability: float
    """Yoshikawa measure √det(J Jᵀ) of the task Jacobian at q."""
    inverse_condition: float
    """σ_min / σ_max of the task Jacobian (0 = singular)."""
    seeds: int = 1
    """how many seeds converged to it (multi-start), 0 for analytic branches."""
    branch: str = ""
    """analytic branch name ("elbow_up": the elbow above the line shoulder → target, "elbow_down",
    "singular" for the one solution on the annulus' edge), empty for multi-start solutions."""


@dataclass(frozen=True, eq=False)
class SolutionSet:
    """All distinct solutions found for a problem, nearest to the current pose first."""

    problem: Problem
    q_current: Array
    solutions: tuple[Solution, ...]
    method: str
    """"analytic" or "multistart"."""
    n_seeds: int
    n_converged: int
    cluster_tol: float
    self_motion_dim: int
    """0: isolated solutions; k > 0: each lies on a k-dimensional self-motion manifold."""
    seeds_q: Array = field(default_factory=lambda: np.zeros((0, 0)))
    """(n_converged, nq) every converged seed (samples of the manifolds when self_motion_dim > 0)."""
    timed_out: bool = False
    """True when ``time_budget`` stopped seeds still iterating: solutions may be missing."""

    @property
    def count(self) -> int:
        """Number of distinct solutions found."""
        return len(self.solutions)

    @property
    def Q(self) -> Array:
        """(count, nq) the solutions' configurations."""
        if not self.solutions:
            return np.zeros((0, self.problem.model.nq))
        return np.array([s.q for s in self.solutions])

    @property
    def kind(self) -> str:
        """ "none", "discrete" or "manifold"."""
        if not self.solutions:
            return "none"
        return "manifold" if self.self_motion_dim > 0 else "discrete"

    @property
    def nearest(self) -> Solution | None:
        """The solution closest to the current pose (None when there is none)."""
        return self.solutions[0] if self.solutions else None


def fit_to_limits(model: Model, Q: ArrayLike) -> Array:
    """Revolute entries shifted by multiples of 2π into [lower, upper] where possible, else
    wrapped into [−π, π). (..., nq) → (..., nq), a new array."""
    Q = np.array(Q, dtype=float)
    rev = revolute_mask(model)
    if not rev.any():
        return Q
    lo = np.where(np.isfinite(model.lower), model.lower, -math.pi)[rev]
    hi = np.where(np.isfinite(model.upper), model.upper, math.pi)[rev]
    x = Q[..., rev]
    k = np.floor((x - lo) / TWO_PI)
    y = x - k * TWO_PI  # in [lo, lo + 2π)
    fits = y <= hi + 1e-9
    y = np.where(fits, y, wrap_angle(x))
    # keep an already-valid value (avoid jumping between equivalent in-range values)
    inside = (x >= lo - 1e-9) & (x <= hi + 1e-9)
    Q[..., rev] = np.where(inside, x, y)
    return Q


def _reduced_rows(problem: Problem) -> NDArray[np.int64] | None:
    """Row indices of the stacked task that are not structurally zero (planar models)."""
    model = problem.model
    out: list[int] = []
    off = 0
    any_planar = False
    for g in problem.goals:
        rows = list(range(g.rows))
        if g.site is not None and g.kind in (GoalKind.POSITION, GoalKind.ORIENTATION, GoalKind.POSE):
            if planar_geometry(model, model.site_index(g.site)) is not None:
                any_planar = True
                base = {GoalKind.POSITION: (0, 1, 2), GoalKind.ORIENTATION: (3, 4, 5)}.get(
                    g.kind, (0, 1, 2, 3, 4, 5)
                )
                keep = task_rows(g.kind.value, True)
                rows = [base.index(k) for k in keep]
        out += [off + r for r in rows]
        off += g.rows
    return np.array(out, dtype=np.int64) if any_planar else None


def _measures(problem: Problem, task: Task, Q: Array) -> tuple[Array, Array, Array, Array, Array]:
    _, J, pos, rot = task(Q)
    rows = _reduced_rows(problem)
    Jr = J if rows is None else J[:, rows]
    free = ~task.locked
    meas = svd_measures(Jr[..., free])
    return pos, rot, meas["yoshikawa"], meas["inverse_condition"], meas["rank"]


def _self_motion_dim(task: Task, rank: Array) -> int:
    if rank.size == 0:
        return 0
    nfree = int((~task.locked).sum())
    return int(max(nfree - int(rank.max()), 0))


def _make_set(
    problem: Problem,
    task: Task,
    q_current: Array,
    Q: Array,
    seeds: NDArray[np.int64],
    branches: list[str],
    method: str,
    n_seeds: int,
    n_conv: int,
    cluster_tol: float,
    seeds_q: Array,
) -> SolutionSet:
    model = problem.model
    Q = fit_to_limits(model, Q)
    if Q.shape[0]:
        pos, rot, yosh, inv, rank = _measures(problem, task, Q)
        dist = np.linalg.norm(config_delta(model, q_current, Q, problem.use_limits), axis=-1)
        ok = task.ok(pos, rot)
        lim = model.within_limits(Q, tol=1e-9)
        dim = _self_motion_dim(task, rank)
    else:
        dim = 0
    sols = []
    for k in range(Q.shape[0]):
        sols.append(
            Solution(
                q=Q[k],
                position_error=float(pos[k]),
                orientation_error=float(rot[k]),
                converged=bool(ok[k]),
                limits_ok=bool(lim[k]),
                distance=float(dist[k]),
                manipulability=float(yosh[k]),
                inverse_condition=float(inv[k]),
                seeds=int(seeds[k]),
                branch=branches[k],
            )
        )
    sols.sort(key=lambda s: (not s.converged, s.distance))
    return SolutionSet(
        problem=problem,
        q_current=q_current,
        solutions=tuple(sols),
        method=method,
        n_seeds=n_seeds,
        n_converged=n_conv,
        cluster_tol=cluster_tol,
        self_motion_dim=dim,
        seeds_q=seeds_q,
    )


# ------------------------------------------------------------------------------------------------
# Analytic branches
# ------------------------------------------------------------------------------------------------
def analytic_solutions(problem: Problem, q_current: ArrayLike | None = None) -> SolutionSet | None:
    """All branches in closed form, or None when the problem has no closed form here.

    Covered: one position goal on a 2-link planar arm; one pose goal (or a position and an
    orientation goal on the same site) on a 3-link planar arm (target rotation about y). Branches outside the joint limits are kept, flagged
    ``limits_ok=False``; an unreachable target gives an empty set. Other DOF stay at q_current.
    """
    model = problem.model
    qc = model.rest.copy() if q_current is None else model.check_q(q_current).reshape(model.nq).copy()
    if problem.locked:
        return None
    goal = _single_pose_goal(problem)
    if goal is None:
        return None
    s, kind = model.site_index(goal.site), goal.kind
    g = planar_geometry(model, s)
    if g is None:
        return None
    n = g.lengths.size
    if kind is GoalKind.POSITION and n == 2:
        target = goal.target
        if abs(target[1] - g.y) > problem.tol_position:
            return _empty(problem, qc, "analytic")
        wrist = target[[0, 2]]
        S = None
    elif kind is GoalKind.POSE and n == 3 and math.isfinite(g.phi_site):
        T = goal.target
        R = T[:3, :3]
        if abs(T[1, 3] - g.y) > problem.tol_position or abs(R[1, 1] - 1.0) > 0.5 * problem.tol_orientation**2:
            return _empty(problem, qc, "analytic")
        omega = math.atan2(R[0, 2], R[2, 2])
        S = omega - g.phi_site  # Σ s_j q_j
        psi3 = g.psi[2] + S
        wrist = T[[0, 2], 3] - g.lengths[2] * np.array([math.sin(psi3), math.cos(psi3)])
    else:
        return None
    region = TwoLinkRegion(float(g.lengths[0]), float(g.lengths[1]), g.base.copy())
    tol = problem.tol_position * 1e-3
    psi = region.angles(wrist, tol=tol)
    Q = np.tile(qc, (psi.shape[0], 1))
    sq1 = psi[:, 0] - g.psi[0]
    sq2 = psi[:, 1] - (g.psi[1] - g.psi[0])
    Q[:, g.qidx[0]] = g.sign[0] * sq1
    Q[:, g.qidx[1]] = g.sign[1] * sq2
    if S is not None:
        Q[:, g.qidx[2]] = g.sign[2] * (S - sq1 - sq2)
    # the solvers' names (one definition): elbow_up = the elbow above the line shoulder → wrist;
    # ψ is measured from +z towards +x, i.e. plane axes ex = +z, ey = +x
    from ..solvers.analytic import ELBOW_DOWN, ELBOW_UP, elbow_up_sign

    d = np.asarray(wrist, dtype=float) - g.base  # (x, z) from the shoulder
    up = float(elbow_up_sign(np.array([d[1], d[0]]), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])))
    branches = [ELBOW_UP if (p2 >= 0) == (up > 0) else ELBOW_DOWN for p2 in psi[:, 1]]
    if psi.shape[0] == 1:
        branches = ["singular"]
    task = Task(problem)
    seeds = np.zeros(psi.shape[0], dtype=np.int64)
    return _make_set(
        problem, task, qc, Q, seeds, branches, "analytic", 0, psi.shape[0], 0.0, fit_to_limits(model, Q)
    )


def _single_pose_goal(problem: Problem) -> Goal | None:
    """The problem as one site goal, when it is one: a single position / orientation / pose goal,
    or a position goal and an orientation goal on the same site (together a pose goal: weights
    do not change exact solutions). None otherwise."""
    goals = problem.goals
    if len(goals) == 1:
        return goals[0] if problem.single_site() is not None else None
    if len(goals) == 2 and goals[0].site is not None and goals[0].site == goals[1].site:
        by_kind = {g.kind: g for g in goals}
        if set(by_kind) == {GoalKind.POSITION, GoalKind.ORIENTATION}:
            T = np.eye(4)
            T[:3, :3] = by_kind[GoalKind.ORIENTATION].target
            T[:3, 3] = by_kind[GoalKind.POSITION].target
            return pose_goal(goals[0].site, T)
    return None


def _empty(problem: Problem, qc: Array, method: str) -> SolutionSet:
    return SolutionSet(problem, qc, (), method, 0, 0, 0.0, 0, np.zeros((0, problem.model.nq)))


# ------------------------------------------------------------------------------------------------
# Multi-start
# ------------------------------------------------------------------------------------------------
def _cluster(
    model: Model, Q: Array, score: Array, tol: float, use_limits: bool
) -> tuple[list[int], NDArray[np.int64]]:
    """Greedy leader clustering (best score first); returns representative indices and counts."""
    order = np.argsort(score, kind="stable")
    A = np.abs(config_delta(model, Q[:, None, :], Q[None, :, :], use_limits)).max(axis=-1) <= tol
    near = [np.flatnonzero(row).tolist() for row in A]  # includes itself
    reps: list[int] = []
    counts: list[int] = []
    assigned = [False] * Q.shape[0]
    for i in order.tolist():
        if assigned[i]:
            continue
        reps.append(i)
        c = 0
        for j in near[i]:
            if not assigned[j]:
                assigned[j] = True
                c += 1
        counts.append(c)
    return reps, np.array(counts, dtype=np.int64)


def find_solutions(
    problem: Problem,
    q_current: ArrayLike,
    n_seeds: int = 64,
    rng: np.random.Generator | int | None = None,
    *,
    cluster_tol: float = DEFAULT_CLUSTER_TOL,
    method: str = "auto",
    seeds: ArrayLike | None = None,
    max_iterations: int = 15,
    solver: object | None = None,
    time_budget: float | None = None,
) -> SolutionSet:
    """Distinct solutions of ``problem``, nearest to ``q_current`` first.

    ``method``: "auto" (closed form when available, else multi-start), "analytic" or
    "multistart". ``rng`` (Generator or seed; default 0, so a dragged target sees the same seeds
    every frame) draws the random seeds; ``seeds`` (k, nq) adds your own (e.g. last frame's
    solutions). Returns a :class:`SolutionSet` (see the module docstring for the clustering rule).
    Cost on the Panda (position goal, 64 seeds): a few ms.

    ``solver`` None refines with this package's batched DLS (``max_iterations`` per seed, tuned
    for enumeration: a seed that is slow to converge is dropped rather than waited for); a solver
    key or ``SolverParams`` of :mod:`ikcore.solvers` uses its ``solve_batch`` instead.
    ``time_budget`` (s) caps the refinement (for a per-frame call): seeds still iterating when it
    runs out count as not converged, and :attr:`SolutionSet.timed_out` says so.
    """
    model = problem.model
    qc = np.array(model.check_q(q_current), dtype=float)  # a copy: the result keeps it
    if qc.ndim != 1:
        raise InputError(f"q_current must be one configuration of shape ({model.nq},)")
    if method not in ("auto", "analytic", "multistart"):
        raise InputError(f"method {method!r} invalid; valid: 'auto', 'analytic', 'multistart'")
    if not (math.isfinite(cluster_tol) and cluster_tol > 0):
        raise InputError(f"cluster_tol must be a finite number > 0, got {cluster_tol!r}")
    if method != "multistart":
        res = analytic_solutions(problem, qc)
        if res is not None:
            return res
        if method == "analytic":
            raise InputError(
                "no closed form for this problem (covered: a position goal on a 2-link planar arm, "
                "a pose goal on a 3-link planar arm); use method='multistart'"
            )
    n = int(n_seeds)
    if n < 1:
        raise InputError(f"n_seeds must be >= 1, got {n_seeds}")
    g = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(0 if rng is None else rng)
    lo, hi = sampling_bounds(model, use_limits=problem.use_limits)
    fixed = [qc, np.asarray(model.rest, dtype=float)]
    if seeds is not None:
        fixed += list(model.check_q(seeds).reshape(-1, model.nq))
    fixed_arr = np.array(fixed)[:n]
    Q0 = np.vstack([fixed_arr, g.uniform(lo, hi, size=(max(n - fixed_arr.shape[0], 0), model.nq))])
    if problem.locked:
        Q0[:, list(problem.locked)] = qc[list(problem.locked)]
    task = Task(problem)
    if solver is None:
        res = refine(problem, Q0, task=task, max_iterations=max_iterations, time_budget=time_budget)
        Q_end, pos_end, rot_end, ok_end = res.Q, res.position_error, res.orientation_error, res.converged
        timed_out = res.timed_out
    else:
        from ..solvers import solve_batch

        if time_budget is not None:
            problem = dataclasses.replace(problem, time_budget=float(time_budget))
        br = solve_batch(problem, Q0, params=solver)  # type: ignore[arg-type]
        timed_out = bool(np.any(br.status == Status.TIME_BUDGET))
        Q_end, pos_end, rot_end = br.q, br.position_error, br.orientation_error
        ok_end = task.ok(pos_end, rot_end)
    conv = np.flatnonzero(ok_end)
    Qc = Q_end[conv]
    if conv.size == 0:
        out = _make_set(
            problem,
            task,
            qc,
            np.zeros((0, model.nq)),
            np.zeros(0, np.int64),
            [],
            "multistart",
            n,
            0,
            cluster_tol,
            Qc,
        )
        return dataclasses.replace(out, timed_out=timed_out)
    score = pos_end[conv] + rot_end[conv]
    reps, counts = _cluster(model, Qc, score, cluster_tol, problem.use_limits)
    out = _make_set(
        problem,
        task,
        qc,
        Qc[reps],
        counts,
        [""] * len(reps),
        "multistart",
        n,
        int(conv.size),
        cluster_tol,
        fit_to_limits(model, Qc),
    )
    return dataclasses.replace(out, timed_out=timed_out)
