"""The shared loop of every iterative method: batched iterations, honest stopping, restarts.

A method supplies :meth:`Method.propose` — the joint step ``dq`` (b, nq) for the active problems of
a batch — and optionally an accept / reject rule (Levenberg–Marquardt). Everything else is common:

* **State.** An :class:`IterState` of arrays with a leading batch axis: ``q``, ``e``, ``J``
  (cached evaluation at q), ``E = ½ Σ w e²``, per-goal residuals ``res``, iteration, stall and
  escape counters, the last step norm and damping, and the method's memory as its own typed
  object (:class:`Memory`; Levenberg–Marquardt's multiplier μ). A single solve is a batch of one, so
  :func:`ikcore.solvers.step` and :func:`ikcore.solvers.solve` run the very same arithmetic, and a
  batch equals its elements solved one by one (to rounding: large batches use the sequential FK
  kernel and a batched Cholesky, so a marginal accept / reject can rarely differ).
* **Stopping** (checked before every iteration, per problem):

  - CONVERGED when every goal's position residual ≤ ``tol_position`` and orientation residual
    ≤ ``tol_orientation``;
  - otherwise, after ``max_iterations`` iterations, or after ``stall_patience`` consecutive
    iterations without progress (relative decrease of E ≤ ``stall_tol`` and decrease of the
    weighted error norm ≤ 1 % of the smaller tolerance; a rejected step counts), or
    when the time budget is spent, the verdict is decided by the *stationarity* test below.

* **Unreachable vs stalled** (the documented criterion, decided in one place, :func:`_verdict`;
  the prioritized solvers use the same test through :func:`proven_unreachable`). UNREACHABLE
  needs proof, one of:

  1. the target lies outside the reach ball of the site (:func:`ikcore.kinematics.reach_sphere`:
     the sum of the link lengths and prismatic travels from the first moving joint, a sound
     upper bound) — certain, whatever the start and the limits, so a far target (3× reach,
     10⁶ m) is UNREACHABLE however the iterations ended, with ``closest_reach`` = where the site
     ended;
  2. a *confirmed* minimum: with the weighted error ``ẽ`` and Jacobian ``J̃``, the projected
     gradient ``g = P(J̃ᵀ ẽ)`` (dropping locked joints and joints on a limit pushed outwards),
     ``ρ = |g| / (‖J̃‖_F |ẽ|) ≤ grad_tol`` (``0.01 · grad_tol`` when the iterations ran out) with
     and without the limits; then the second-order test :func:`_probe_minimum` (a
     finite-difference Hessian and probes along its negative directions, the singular
     direction and every joint axis) finds no descent — a zero gradient at a saddle, a folded
     (q = −π) or stretched singular start is *not* a minimum: the probe moves the arm off it and
     the solve goes on; and ``_GLOBAL_SEEDS`` seeded short LM descents from other starts
     (:func:`_beaten_elsewhere`) get no lower (else STALLED: a local minimum, not a dead end).

  A minimum only the limits make is STALLED ("not proof"), as is a stationary point the test
  could not confirm. Otherwise the solver stopped while a descent direction still existed:
  STALLED (no progress), MAX_ITERATIONS or TIME_BUDGET. Statuses are decided from these values,
  never from message strings.
* **Automatic restarts** (the default of the Jacobian methods, ``auto_restarts`` with
  ``restarts = 0``): a *single* solve whose first attempt did not converge restarts from seeded
  random configurations until one converges or ``restart_budget`` (0.1 s) is spent — TRAC-IK's
  behaviour, so full-pose goals on real 7-DOF arms succeed from home; a first attempt that
  converges (the drag) never restarts, and a target outside the reach ball is not retried.
  Batches restart only with an explicit ``restarts`` count.
* **Restarts** (TRAC-IK style): when ``restarts > 0`` and a solve did not converge, it is re-run
  (each attempt with ``attempt_iterations`` iterations) from uniformly random in-limit
  configurations — the first restart, when wide-range revolute joints ended on a limit, from that
  answer with those joints sent the long way round (:func:`_wrapped_seed`) — until it converges, the restarts are used up or the problem's ``time_budget`` is
  spent; the best attempt (lowest E) is kept. A single solve runs its restarts side by side in
  rounds (4, then 8, then 16 at a time: one call and one verdict per round), read in draw
  order, so the answer is that of one restart at a time. In a batch only the stragglers restart, vectorised
  together — and when few are left, several random starts of each run side by side (a batch of
  ~256 costs little more per iteration than a batch of one). With restarts on, a batch's first
  attempt also gets ``attempt_iterations`` (a single solve's first attempt keeps the full budget).
* **A batch of one** (the viewer's case) takes :meth:`Method.solve1` when a method has it (LM on a
  serial chain): the whole attempt in the compiled kernel (:mod:`ikcore.compiled`), with no
  :class:`IterState` unless a verdict other than "converged" is needed,
  which :func:`check` then gives as for every other path (a trace records each state on the way).
  :meth:`Method.run1` is the same loop continued from an :class:`IterState` (a batch's stragglers).
* **Rules and the one loop** (:class:`Rule`): an iteration is stop → propose → evaluate →
  accept (:func:`advance`), and :func:`run_rule` is the one loop that repeats it for every
  driver. :class:`ERule` is the E rule above (:func:`iterate`); :class:`_BatchRule` drives it
  over a batch with the stop test :func:`check` (finished problems leave the batch; a single
  solve is a batch of one, traced or not; restart rounds are batches);
  :class:`ikcore.solvers.prioritized.PrioritizedRule` is the multi-goal solver's (levels, a
  lexicographic test, its own stop tests), run on the same loop.
* **Between steps** (the viewer's step mode) a :class:`~ikcore.solvers.base.SolverState` carries
  the one-problem :class:`IterState` and the loop's status code in a :class:`Paused`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from ..cache import derived, derived_table
from ..kinematics import reach_sphere
from ..model import JointKind
from ..problem import GoalKind, Problem, SolveResult, Status, Trace, goal_reports
from .base import BatchResult, SolverParams, SolverState, on_limits
from .evaluate import Evaluator

__all__ = [
    "Context",
    "ERule",
    "IterState",
    "Memory",
    "Method",
    "Paused",
    "Rule",
    "Stop",
    "TracePoint",
    "advance",
    "batch_solve",
    "finish_state",
    "proven_unreachable",
    "run_rule",
    "run_single",
    "start_state",
    "step_state",
]

Array = NDArray[np.float64]

# status codes inside the loop
_RUN, _CONV, _MAXIT, _STALL, _UNREACH, _DIVERGED, _TIME, _LIMIT, _UNPROVEN, _MINIMUM, _LOCAL = range(11)
#: per verdict code: the status it reports, and its own message ("": the status's, ``_MESSAGES``)
_VERDICTS: dict[int, tuple[Status, str]] = {
    _CONV: (Status.CONVERGED, ""),
    _MAXIT: (Status.MAX_ITERATIONS, ""),
    _STALL: (Status.STALLED, ""),
    _DIVERGED: (Status.DIVERGED, ""),
    _TIME: (Status.TIME_BUDGET, ""),
    # the two proofs of UNREACHABLE: the reach ball (_UNREACH), a confirmed minimum (_MINIMUM)
    _UNREACH: (
        Status.UNREACHABLE,
        "target outside the reach of the chain (beyond its reach ball): closest reach reported",
    ),
    _MINIMUM: (
        Status.UNREACHABLE,
        "error at a confirmed local minimum above tolerance (stationary, and the second-order test "
        "found no descent): no motion from here reduces it; closest reach reported",
    ),
    # a minimum that only the joint limits create: STALLED, never UNREACHABLE (the target may
    # well be reachable from another start, as restarts often show)
    _LIMIT: (
        Status.STALLED,
        "stopped against joint limits at a local minimum: the limits block every descent direction "
        "from here; this is not proof the target is out of reach (try restarts or another start pose)",
    ),
    # a stationary point the second-order test did not confirm as a minimum (a saddle it could
    # not leave, or its escapes ran out): STALLED, never UNREACHABLE
    _UNPROVEN: (
        Status.STALLED,
        "stopped at a stationary point (a saddle or a singular pose, e.g. a folded or stretched arm) "
        "that the second-order test could not confirm as a minimum: not proof the target is out of "
        "reach (try restarts or another start pose)",
    ),
    # a confirmed local minimum that another start beats: STALLED (the target may well be reachable)
    _LOCAL: (
        Status.STALLED,
        "stopped at a local minimum of the error (no motion from here reduces it), but another start "
        "gets closer to the target: not out of reach (restarts or another start pose find it)",
    ),
}
_STATUS = {c: s for c, (s, _) in _VERDICTS.items()}
_CODE_MESSAGES = {c: m for c, (_, m) in _VERDICTS.items() if m}
_CONV_1 = np.array([_CONV])
_RUN_1 = np.array([_RUN])
_CONV_1.flags.writeable = False
_RUN_1.flags.writeable = False


@dataclass(eq=False, kw_only=True)
class Context:
    """Everything fixed during a solve: the evaluator, effective limits, free joints, parameters."""

    problem: Problem
    ev: Evaluator
    lo: Array
    hi: Array
    free: NDArray[np.bool_]
    """(nq,) False for locked entries."""
    limited: bool
    params: SolverParams
    rest: Array
    abs_progress: float = 0.0
    can_move: bool = True
    unit_w: bool = False
    """every row weight is 1 (the weighting multiplications are skipped)."""
    reach: tuple[Array, float] | None = None
    """single position / pose goal: a ball containing every reachable site position
    (:func:`ikcore.kinematics.reach_sphere`), for the certain "out of reach" test."""
    tol2: tuple[float, float] = (0.0, 0.0)
    """(position, orientation) tolerance of the first goal (the single-goal fast checks)."""
    limit_bands: tuple[Array, Array] = (np.zeros(0), np.zeros(0))
    """``(lo + 1e-9, hi − 1e-9)``: q at or beyond these is reported on its limit."""
    grad_bands: tuple[Array, Array] = (np.zeros(0), np.zeros(0))
    """``(lo + 1e-12, hi − 1e-12)``: a joint at or beyond these with the gradient pushing outwards
    is on its limit (:func:`_gradient_ratios`)."""
    free_f: Array = field(default_factory=lambda: np.zeros(0))
    """``free`` as 0.0 / 1.0 (nq,)."""
    confirm: bool = True
    """a confirmed local minimum is checked against other starts before it is called
    UNREACHABLE (:func:`_beaten_elsewhere`; off inside that check)."""
    verdicts: bool = True
    """stopped, unconverged problems get the proof test (:func:`_verdict`); False: plain
    STALLED / MAX_ITERATIONS / TIME_BUDGET by what ran out (a refinement that only reads
    the configurations, :func:`ikcore.analysis._refine.refine`)."""
    scratch: dict[str, Any] = field(default_factory=dict)
    """values a method derives once per solve, under the method's own keys (FABRIK's chain, the
    Jacobian methods' clamp lengths)."""
    shared: dict[str, Any] = field(default_factory=dict)
    """values derived from the structure alone (model, goal layout, settings, parameters — never
    the targets), shared by every context of that structure: the compiled kernel's prepared
    arrays (:mod:`ikcore.solvers._lmkernel`)."""

    @classmethod
    def make(
        cls,
        problem: Problem,
        params: SolverParams,
        targets: Array | None = None,
        *,
        confirm: bool = True,
        verdicts: bool = True,
    ) -> Context:
        """The context of a solve of ``problem`` (with a batch's own ``targets``, (B, ...));
        ``confirm`` / ``verdicts``: the fields of those names.

        Everything but the targets depends on the problem's structure only, so a context is
        made once per structure (kept in the model's derived table, :mod:`ikcore.cache`: a new
        or edited model starts empty) and copied for each problem of that structure with its
        own targets — a drag builds a new problem every frame."""
        if targets is not None:
            return cls._build(problem, params, targets, confirm, verdicts)
        key = (
            tuple([g.structure for g in problem.goals]),
            problem.tol_position, problem.tol_orientation, problem.use_limits, problem.locked,
            problem.rest_weight, params.identity, confirm, verdicts,
        )  # fmt: skip
        table = derived_table(problem.model, "solver_contexts")
        hit = table.get(key)
        # (an equal parameters object shares the context; an identity key holds its object, so
        # the id is not reused while the entry lives)
        if hit is None:
            if len(table) > 64:
                table.clear()
            hit = table[key] = cls._build(problem, params, None, confirm, verdicts)
        if hit.problem is problem:
            return hit._copy(problem, hit.ev)
        return hit._copy(problem, hit.ev.for_problem(problem))

    def _copy(self, problem: Problem, ev: Evaluator) -> Context:
        """This context for ``problem`` (of the same structure) with evaluator ``ev`` and an empty
        scratch (``shared`` is shared)."""
        out = object.__new__(Context)
        d = out.__dict__
        d.update(self.__dict__)
        d["problem"] = problem
        d["ev"] = ev
        d["scratch"] = {}
        return out

    @classmethod
    def _build(
        cls, problem: Problem, params: SolverParams, targets: Array | None, confirm: bool, verdicts: bool
    ) -> Context:
        st = params.settings
        ev = Evaluator(problem, targets, jacobian=st.jacobian, fd_eps=st.fd_eps)
        model = problem.model
        key = (problem.use_limits, tuple(problem.locked))
        cache = derived_table(model, "solver_limits")
        hit = cache.get(key)
        if hit is None:
            lo, hi = problem.lower, problem.upper
            free = np.ones(model.nq, dtype=bool)
            free[list(problem.locked)] = False
            for a in (lo, hi, free):
                a.flags.writeable = False
            limited = bool(np.any(np.isfinite(lo)) or np.any(np.isfinite(hi)))
            bands = (lo + 1e-9, hi - 1e-9)
            gbands = (lo + 1e-12, hi - 1e-12)
            can = bool(model.nq > 0 and free.any())
            hit = cache[key] = (lo, hi, free, limited, can, bands, gbands, free.astype(float))
        lo, hi, free, limited, can, bands, gbands, free_f = hit
        tol = 0.01 * min(problem.tol_position, problem.tol_orientation)
        unit = ev.unit_weights
        reach = None
        if ev.single is not None and ev.kind in (GoalKind.POSITION, GoalKind.POSE) and not problem.locked:
            site = ev.single[0]
            reach = derived(model, f"solver_reach_{site}", lambda: reach_sphere(model, site))
        tol2 = (problem.tol_position, problem.tol_orientation)
        return cls(
            problem=problem, ev=ev, lo=lo, hi=hi, free=free, limited=limited, params=params,
            rest=model.rest, abs_progress=tol, can_move=can, unit_w=unit, reach=reach, tol2=tol2,
            limit_bands=bands, grad_bands=gbands, free_f=free_f, confirm=confirm, verdicts=verdicts,
        )  # fmt: skip


class Memory:
    """A method's own per-problem memory between iterations (leading axis b); the base class is
    "no memory". A subclass (a dataclass of (b,) arrays, e.g. :class:`~ikcore.solvers.jacobian.LMMemory`)
    implements :meth:`take`, which the loop calls when a batch shrinks or is copied."""

    def take(self, keep: NDArray[np.int64]) -> Memory:
        """The memory of the problems ``keep`` (an index array, entries may repeat)."""
        return self


_NO_MEMORY = Memory()


@dataclass(eq=False, kw_only=True)
class IterState:
    """The state of b problems between two iterations (every array has the leading batch axis b).

    Iterations never modify a state's arrays in place: :func:`iterate` returns a new state, and
    code that changes a few rows (a saddle escape) copies the array first.
    """

    q: Array
    """(b, nq) configurations (within the limits)."""
    e: Array
    """(b, m) stacked goal error at q (unweighted)."""
    J: Array
    """(b, m, nq) its Jacobian."""
    E: Array
    """(b,) ``½ Σ w |e|²``."""
    res: Array
    """(b, 2G) per-goal position / orientation residual norms (m, rad)."""
    rows: NDArray[np.int64] | None
    """(b,) each problem's row in a batch's own targets (``Context.ev.targets``); None: the goal's."""
    it: NDArray[np.int64]
    """(b,) iterations done."""
    stall: NDArray[np.int64]
    """(b,) consecutive iterations without progress (:func:`made_progress`)."""
    step: Array
    """(b,) norm of the last joint change (rad / m; 0 before the first iteration)."""
    lam: Array
    """(b,) damping of the last iteration (NaN: none)."""
    kicks: NDArray[np.int64]
    """(b,) saddle escapes so far (:func:`_probe_minimum`)."""
    diverged: NDArray[np.bool_] | None = None
    """(b,) the last trial step's error was not finite; None: no iteration yet."""
    memory: Memory = _NO_MEMORY
    """the method's own memory (:meth:`Method.memory`)."""

    def but(self, **changes: Any) -> IterState:
        """A copy with the fields ``changes`` (field name = value) replaced; the arrays are shared.
        (:func:`dataclasses.replace` does the same at three times the cost: this runs every
        iteration.)"""
        d = self.__dict__.copy()
        d.update(changes)
        out = object.__new__(IterState)
        out.__dict__ = d
        return out

    def take(self, keep: NDArray[np.int64]) -> IterState:
        """The problems ``keep`` (an index array; entries may repeat) as a new state."""
        return IterState(
            q=self.q[keep], e=self.e[keep], J=self.J[keep], E=self.E[keep], res=self.res[keep],
            rows=None if self.rows is None else self.rows[keep], it=self.it[keep],
            stall=self.stall[keep], step=self.step[keep], lam=self.lam[keep], kicks=self.kicks[keep],
            diverged=None if self.diverged is None else self.diverged[keep], memory=self.memory.take(keep),
        )  # fmt: skip


@dataclass(frozen=True, eq=False)
class Paused:
    """What a :class:`~ikcore.solvers.base.SolverState` of an iterative method carries between two
    steps: the one-problem :class:`IterState` and the loop's status code (``_RUN`` while it goes
    on, else the verdict, whose message :func:`finish_state` reports)."""

    work: IterState
    code: int


@dataclass(frozen=True, eq=False)
class TracePoint:
    """One state of a traced single solve, what :func:`_trace` reads."""

    q: Array
    """(nq,)"""
    res: Array
    """(2G,) residuals."""
    step: float
    lam: float
    J: Array
    """(m, nq) unweighted Jacobian."""

    @staticmethod
    def of(W: IterState) -> TracePoint:
        """The first (only) problem of a batch of one."""
        return TracePoint(W.q[0], W.res[0], float(W.step[0]), float(W.lam[0]), W.J[0])


class Method:
    """One iterative method. Subclasses set ``key`` and implement :meth:`propose`; the fast paths
    (:meth:`iterate1`, :meth:`run1`, :meth:`solve1`, :meth:`run_batch`) return None here, which
    means "not applicable: use the batched code"."""

    key: ClassVar[str] = ""
    rejects: ClassVar[bool] = False
    """True when a step that increases the error is rejected (the LM rule)."""

    def memory(self, ctx: Context, b: int) -> Memory:
        """The memory of b fresh problems (none by default)."""
        return _NO_MEMORY

    def propose(self, ctx: Context, W: IterState) -> tuple[Array, Array]:
        """``(dq (b, nq), damping (b,))`` for the active problems; dq must respect the limits."""
        raise NotImplementedError

    def after(self, ctx: Context, W: IterState, accepted: NDArray[np.bool_]) -> None:
        """Update ``W.memory`` after the accept / reject decision (W already holds the new arrays)."""

    def iterate1(self, ctx: Context, W: IterState) -> IterState | None:
        """The same iteration written for speed (a compiled kernel); None: use :meth:`propose`."""
        return None

    def run1(
        self, ctx: Context, W: IterState, max_iterations: int, deadline: float | None
    ) -> IterState | None:
        """Such iterations on a batch of one until the problem converges or needs a verdict
        (stall, iteration cap, time, non-finite error)."""
        return None

    def solve1(
        self, ctx: Context, q0: Array, max_iterations: int, deadline: float | None, tracer: list | None
    ) -> tuple[list[float], Array, Array, float, float, int] | IterState | None:
        """A whole single solve from q0 (nq,): ``(q, e, J, position residual, orientation residual,
        iterations)`` when it ends within tolerance, else the state for the verdict; a tracer list
        gets a :class:`TracePoint` of every state on the way (all but the last one when it
        returns a state)."""
        return None

    def run_batch(
        self,
        ctx: Context,
        Q0: Array,
        rows: NDArray[np.int64] | None,
        max_iterations: int,
        deadline: float | None,
    ) -> IterState | None:
        """The same as :meth:`run1` for a large batch (every problem's state at the end), e.g. in
        struct-of-arrays layout."""
        return None


# -- iteration states ------------------------------------------------------------------------------------


def _evaluate(ctx: Context, Q: Array, rows: NDArray[np.int64] | None) -> tuple[Array, Array, Array, Array]:
    """``(e (b, m), J (b, m, nq), E (b,), res (b, 2G))`` at configurations Q (b, nq)."""
    ev = ctx.ev
    if Q.shape[0] == 1 and rows is None and ev.code is not None and not ev.fd:
        # one problem on a serial chain: the generated code in floats (Evaluator.eval_flat), the
        # kinematics and residuals the compiled LM kernel computes
        e1, J1, rp, ro = ev.eval_flat(Q[0])
        E1 = 0.5 * float(ev.sqrt_w[0]) ** 2 * (rp * rp + ro * ro)
        return e1[None], J1[None], np.array([E1]), np.array([[rp, ro]])  # type: ignore[index]
    e, J = ev(Q, rows)
    ew = e if ctx.unit_w else e * ev.sqrt_w
    E = 0.5 * np.einsum("bi,bi->b", ew, ew)
    return e, J, E, ev.residuals(e)


def _init(ctx: Context, method: Method, Q0: Array, rows: NDArray[np.int64] | None) -> IterState:
    Q = np.minimum(np.maximum(Q0, ctx.lo), ctx.hi) if ctx.limited else np.array(Q0, dtype=float)
    b = Q.shape[0]
    e, J, E, res = _evaluate(ctx, Q, rows)
    return IterState(
        q=Q, e=e, J=J, E=E, res=res, rows=rows, it=np.zeros(b, dtype=np.int64),
        stall=np.zeros(b, dtype=np.int64), step=np.zeros(b), lam=np.full(b, np.nan),
        kicks=np.zeros(b, dtype=np.int64), memory=method.memory(ctx, b),
    )  # fmt: skip


class Rule:
    """One iterative method's rules on the common loop (:func:`advance`, :func:`run_rule`).

    An iteration is ``stop`` (the end tests before it) → ``propose`` (the step) → ``evaluate``
    (the goals at the trial point) → ``accept`` (keep or reject it, adapt the method's memory,
    return the next state). ``stop`` and ``propose`` return a :class:`Stop` with the final
    state when the solve ends there; ``ended`` says whether a state is final. Two rules:

    * :class:`ERule` — the E rule of every Jacobian method on an :class:`IterState` batch: a
      step is judged by ``E = ½ Σ w |e|²`` alone (kept, rejected when it rises with the LM
      rule, or backtracked); :func:`iterate` is its iteration. :class:`_BatchRule` runs it on
      the loop with the stop test :func:`check` and the verdicts, removing finished problems
      from the batch.
    * :class:`ikcore.solvers.prioritized.PrioritizedRule` — strict task priorities on one
      problem: levels, a lexicographic accept test, damping per level, the hard goals restored
      at every trial point, its own stop tests (settled, stationary, budgets) and proofs.
    """

    def stop(self, W: Any) -> Stop | None:
        """Before an iteration: :class:`Stop` when the solve ends here (None: go on)."""
        return None

    def propose(self, W: Any) -> Any:
        """The step from W (what :meth:`evaluate` and :meth:`accept` read), or :class:`Stop`."""
        raise NotImplementedError

    def evaluate(self, W: Any, step: Any) -> Any:
        """The goals at the trial point of ``step``."""
        raise NotImplementedError

    def accept(self, W: Any, step: Any, trial: Any) -> Any:
        """The next state: the trial point accepted or rejected, the method's memory updated."""
        raise NotImplementedError

    def ended(self, W: Any) -> bool:
        """W is a final state (:func:`run_rule` stops there)."""
        return False

    def iterate(self, W: Any) -> Any:
        """One iteration after the stop tests: propose → evaluate → accept (a :class:`Stop` from
        ``propose`` ends it). A rule with a faster equivalent (a compiled kernel) overrides it."""
        step = self.propose(W)
        if type(step) is Stop:
            return step.state
        return self.accept(W, step, self.evaluate(W, step))


@dataclass(frozen=True, eq=False)
class Stop:
    """What :meth:`Rule.stop` / :meth:`Rule.propose` return when the solve ends: its final state."""

    state: Any


def advance(rule: Rule, W: Any) -> Any:
    """One iteration of the common loop: ``rule``'s stop tests, then its iteration
    (:meth:`Rule.iterate`: propose → evaluate → accept)."""
    end = rule.stop(W)
    if end is not None:
        return end.state
    return rule.iterate(W)


def run_rule(rule: Rule, W: Any) -> Any:
    """The common loop: :func:`advance` from W until ``rule.ended``. Every driver runs on it:
    a prioritized solve (:class:`~ikcore.solvers.prioritized.PrioritizedRule`, one problem), and
    the E rule's batches (:class:`_BatchRule`: a batch, a single solve as a batch of one, a
    traced one, restart rounds)."""
    while not rule.ended(W):
        W = advance(rule, W)
    return W


class ERule(Rule):
    """The E rule of :class:`Method` ``method`` on an :class:`IterState` batch (see :class:`Rule`).

    propose: ``method.propose`` (a non-finite step becomes no step); evaluate: the goals at
    ``q + dq`` clipped into the limits; accept: a finite trial is kept — unless it raises E and
    the method rejects such steps (LM), or, with ``backtrack``, after up to ``_HALVINGS``
    halvings — then the stall counter (:func:`made_progress`), the step norm and
    ``method.after``."""

    __slots__ = ("ctx", "method")

    def __init__(self, ctx: Context, method: Method) -> None:
        self.ctx = ctx
        self.method = method

    def propose(self, W: IterState) -> tuple[Array, Array]:
        dq, lam = self.method.propose(self.ctx, W)
        if not np.isfinite(dq).all():  # a degenerate Jacobian produced NaN: take no step there
            bad = ~np.all(np.isfinite(dq), axis=1)
            dq = np.where(bad[:, None], 0.0, dq)
        return dq, lam

    def evaluate(self, W: IterState, step: tuple[Array, Array]) -> tuple[Array, ...]:
        ctx = self.ctx
        qn = W.q + step[0]
        if ctx.limited:
            qn = np.minimum(np.maximum(qn, ctx.lo), ctx.hi)
        return (qn, *_evaluate(ctx, qn, W.rows))

    def accept(self, W: IterState, step: tuple[Array, Array], trial: tuple[Array, ...]) -> IterState:
        ctx, method = self.ctx, self.method
        dq, lam = step
        q = W.q
        qn, e, J, E, res = trial
        finite = np.isfinite(E)
        if method.rejects:
            accepted = finite & (E <= W.E)
        elif ctx.params.settings.backtrack:
            qn, e, J, E, res = _backtrack(ctx, W, dq, qn, e, J, E, res)
            finite = np.isfinite(E)
            accepted = finite & (E <= W.E)
        else:
            accepted = finite
        if not accepted.all():
            # keep the old values of rejected problems (the fresh arrays are ours to overwrite;
            # qn / e / J may alias nothing the caller holds)
            rej = ~accepted
            qn, e, J, E, res = qn.copy(), e.copy(), J.copy(), E.copy(), res.copy()
            qn[rej], e[rej], J[rej], E[rej], res[rej] = q[rej], W.e[rej], W.J[rej], W.E[rej], W.res[rej]
        oldE = W.E
        # progress: a relative decrease of E, or an absolute decrease of the weighted error norm
        # above 1 % of the tolerance (far targets: E ~ 1e18 changes little relatively)
        tol = ctx.params.settings.stall_tol
        if q.shape[0] == 1:  # the interactive case: plain floats are cheaper than array calls
            prog = made_progress(float(oldE[0]), float(E[0]), tol, ctx.abs_progress)
            stall = np.zeros(1, np.int64) if prog else W.stall + 1
            dqa = qn[0] - q[0]
            step_norm = np.array([math.sqrt(float(dqa @ dqa))])
        else:
            stall = np.where(made_progress(oldE, E, tol, ctx.abs_progress), 0, W.stall + 1)
            step_norm = np.sqrt(np.einsum("bi,bi->b", qn - q, qn - q))
        N = W.but(
            q=qn, e=e, J=J, E=E, res=res, stall=stall, step=step_norm, it=W.it + 1, lam=lam, diverged=~finite
        )
        method.after(ctx, N, accepted)
        return N

    def iterate(self, W: IterState) -> IterState:
        """propose → evaluate → accept, or the method's compiled iteration (``iterate1``: LM).
        (The stop test, :func:`check`, is the batch driver's: :class:`_BatchRule`.)"""
        N = self.method.iterate1(self.ctx, W)
        return N if N is not None else Rule.iterate(self, W)


def iterate(ctx: Context, method: Method, W: IterState) -> IterState:
    """One iteration of the E rule (:class:`ERule`) for every problem in W; returns a new state
    (W is not modified). A compiled method iterates any batch itself (``method.iterate1``: LM)."""
    return ERule(ctx, method).iterate(W)


def made_progress(E: Any, En: Any, stall_tol: float, abs_tol: float) -> Any:
    """An iteration from E to E_n made progress: a relative decrease of E above ``stall_tol``,
    or a decrease of the weighted error norm ``√(2E)`` above ``abs_tol`` (far targets: E ~ 1e18
    changes little relatively). Floats (one problem) or (b,) arrays alike; the one progress
    rule of every iterative method and LM driver (``stall_patience`` counts iterations without)."""
    if type(E) is float:
        return (E - En) > stall_tol * E or (math.sqrt(2 * E) - math.sqrt(2 * max(En, 0.0))) > abs_tol
    return ((E - En) > stall_tol * E) | (np.sqrt(2 * E) - np.sqrt(2 * np.maximum(En, 0.0)) > abs_tol)


def _backtrack(
    ctx: Context, W: IterState, dq: Array, qn: Array, e: Array, J: Array, E: Array, res: Array
) -> tuple[Array, Array, Array, Array, Array]:
    """Halve steps that increased E (up to ``_HALVINGS`` times); a step that still increases it
    is then rejected by the caller. Keeps every Jacobian method monotone, so holding an
    unreachable target cannot make the chain oscillate."""
    worse = ~(E <= W.E)
    if not worse.any():
        return qn, e, J, E, res
    qn, e, J, E, res = qn.copy(), e.copy(), J.copy(), E.copy(), res.copy()
    rows = W.rows
    scale = 1.0
    for _ in range(_HALVINGS):
        idx = np.flatnonzero(worse)
        if idx.size == 0:
            break
        scale *= 0.5
        qi = W.q[idx] + scale * dq[idx]
        if ctx.limited:
            qi = np.clip(qi, ctx.lo, ctx.hi)
        ei, Ji, Ei, ri = _evaluate(ctx, qi, None if rows is None else rows[idx])
        qn[idx], e[idx], J[idx], E[idx], res[idx] = qi, ei, Ji, Ei, ri
        worse[idx] = ~(Ei <= W.E[idx])
    return qn, e, J, E, res


_HALVINGS = 6


def _stationary(ctx: Context, W: IterState, grad_tol: float) -> NDArray[np.bool_]:
    """Stationary with the limits *and* without them: a true minimum, not one the limits make."""
    rho, rho_free = _gradient_ratios(ctx, W)
    return (rho <= grad_tol) & (rho_free <= grad_tol)


def _gradient_ratio(ctx: Context, W: IterState, *, limits: bool = True) -> Array:
    """ρ = |P(J̃ᵀẽ)| / (‖J̃‖_F |ẽ|) per problem (0 when the error is 0). ``limits=False`` keeps
    the gradient of joints sitting on a limit (only locked joints are dropped)."""
    return _gradient_ratios(ctx, W)[0 if limits else 1]


def _gradient_ratios(ctx: Context, W: IterState) -> tuple[Array, Array]:
    """(ρ with the limits, ρ without them) per problem (b,), one gradient for both:
    ``g = J̃ᵀẽ``; P drops locked joints, and with the limits also joints on a limit that g
    pushes outwards; ``ρ = |P g| / (‖J̃‖_F |ẽ|)``. (Few array calls, matrix products rather
    than einsum: this runs for every stopped attempt, a single solve's too, where each call's
    overhead is most of the cost.)"""
    ew, Jw = W.e, W.J
    if not ctx.unit_w:
        sw = ctx.ev.sqrt_w
        ew = ew * sw
        Jw = Jw * sw[:, None]
    b, m, n = Jw.shape
    g = (ew[:, None, :] @ Jw).reshape(b, n)
    g2 = g * g
    # kept with the limits: inside the band on the side g pushes towards (g = 0 adds nothing)
    lo_t, hi_t = ctx.grad_bands
    inside = np.where(g < 0, W.q > lo_t, W.q < hi_t)
    ff = ctx.free_f
    jj = Jw.reshape(b, 1, m * n) @ Jw.reshape(b, m * n, 1)
    ee = ew.reshape(b, 1, m) @ ew.reshape(b, m, 1)
    scale = np.maximum(np.sqrt(jj.reshape(b) * ee.reshape(b)), 1e-300)
    return np.sqrt((g2 * inside) @ ff) / scale, np.sqrt(g2 @ ff) / scale


def _out_of_reach(ctx: Context, W: IterState) -> NDArray[np.bool_]:
    """Per problem: the target is certainly out of reach (outside :attr:`Context.reach`). The
    goal's own target (no batch rows) is tested once per solve."""
    B = W.q.shape[0]
    if ctx.reach is None:
        return np.zeros(B, dtype=bool)
    if W.rows is None:
        far = ctx.scratch.get("out_of_reach")
        if far is None:
            far = ctx.scratch["out_of_reach"] = bool(_far(ctx, ctx.ev._target(None, 1))[0])
        return np.full(B, far)
    return _far(ctx, ctx.ev._target(W.rows, B))


def _far(ctx: Context, tgt: Array) -> NDArray[np.bool_]:
    """(k,) targets (k, 3) or (k, 4, 4) outside the reach ball by more than the tolerance."""
    centre, radius = ctx.reach  # type: ignore[misc]
    p = tgt if ctx.ev.kind is GoalKind.POSITION else tgt[..., :3, 3]
    d = np.sqrt(((p - centre) ** 2).sum(axis=-1))
    return d > radius + ctx.problem.tol_position


def _probe_minimum(
    ctx: Context, W: IterState, cand: NDArray[np.bool_], *, move: bool = True
) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]]:
    """The second-order test of apparent minima: ``(escaped, verified, limit_held)`` per problem.

    A stationary point of ``E = ½|ẽ|²`` with e ≠ 0 may be a saddle or a maximum rather than a
    minimum — a folded arm (q = −π: the site on the base, the gradient exactly 0, every bend
    of the elbow helps), or a stretched arm whose target lies inside the workspace (J has lost
    rank, Jᵀe = 0, yet bending helps). For each candidate (at most ``_MAX_KICKS`` escapes per
    solve):

    1. the Hessian ``H = ∂²E/∂q²`` over the free joints by central differences of the gradient
       ``−J̃ᵀẽ`` (step ``_HESS_H``; 2·nq evaluations), symmetrised; λ_min its smallest eigenvalue;
    2. E at ``q ± s·v`` for s in ``_PROBE_STEPS`` and v each of: the eigenvectors of H with
       negative eigenvalues (two most negative), the right singular vector of J̃'s smallest
       singular value (null space included), and — for nq ≤ ``_AXIS_PROBE_MAX_NQ`` — every free
       joint axis; probes are clipped into the limits.

    If a probe lowers E by more than a relative ``_PROBE_GAIN`` the point is not a minimum: with
    ``move`` the problem moves to the best probe and continues (its stall counter reset), and it
    is ``escaped``. Otherwise it is ``verified`` a minimum when ``λ_min ≥ −_CURV_TOL · max|λ|``
    (no descent to second order either); when H has a clearly negative direction that the
    probes could not use because joints sit on a limit, it is ``limit_held`` (a minimum the
    limits make, not evidence of an unreachable target). A candidate with neither flag is an
    unconfirmed stationary point: never reported UNREACHABLE.
    """
    B = cand.shape[0]
    escaped = np.zeros(B, dtype=bool)
    verified = np.zeros(B, dtype=bool)
    held = np.zeros(B, dtype=bool)
    c = np.flatnonzero(cand & (W.kicks < _MAX_KICKS))
    if c.size == 0:
        return escaped, verified, held
    n = W.q.shape[1]
    free = np.asarray(ctx.free, dtype=bool)
    fidx = np.flatnonzero(free)
    rows = W.rows
    sw = ctx.ev.sqrt_w
    q = W.q[c]
    k = c.size
    E0 = W.E[c]
    # 1. Hessian of E by central differences of the gradient −J̃ᵀẽ (free joints only)
    nf = fidx.size
    h = _HESS_H
    steps = np.zeros((nf, n))
    steps[np.arange(nf), fidx] = h
    Qh = np.concatenate(
        [(q[:, None, :] + steps[None]).reshape(-1, n), (q[:, None, :] - steps[None]).reshape(-1, n)]
    )
    rh = None if rows is None else np.tile(np.repeat(rows[c], nf), 2)
    eh, Jh = ctx.ev(Qh, rh)
    gh = -np.einsum("bmn,bm->bn", Jh * (sw * sw)[:, None], eh)[:, fidx]  # ∇E at each probe
    gp, gm = gh[: k * nf].reshape(k, nf, nf), gh[k * nf :].reshape(k, nf, nf)
    H = (gp - gm) / (2.0 * h)
    H = 0.5 * (H + np.swapaxes(H, 1, 2))
    H = np.where(np.isfinite(H), H, 0.0)
    lam, V = np.linalg.eigh(H)
    lam_min = lam[:, 0]
    scale = np.maximum(np.abs(lam).max(axis=1), 1e-300)
    negative = lam_min < -_CURV_TOL * scale
    # 2. probe directions (k, d, n)
    dirs = []
    for j in range(min(2, nf)):
        d = np.zeros((k, n))
        d[:, fidx] = V[:, :, j]
        dirs.append(d)
    Jw = W.J[c] * sw[:, None] * free
    _, _, Vt = np.linalg.svd(Jw, full_matrices=True)
    dirs.append(Vt[:, -1, :])
    if n <= _AXIS_PROBE_MAX_NQ:
        for j in fidx:
            d = np.zeros((k, n))
            d[:, j] = 1.0
            dirs.append(d)
    D = np.stack(dirs, axis=1)  # (k, d, n)
    S = np.array([s * sign for s in _PROBE_STEPS for sign in (1.0, -1.0)])
    P = q[:, None, None, :] + S[None, :, None, None] * D[:, None, :, :]  # (k, s, d, n)
    ns, nd = S.size, D.shape[1]
    Qp = P.reshape(-1, n)
    if ctx.limited:
        Qp = np.clip(Qp, ctx.lo, ctx.hi)
    rp = None if rows is None else np.repeat(rows[c], ns * nd)
    e, J, E, res = _evaluate(ctx, Qp, rp)
    E = np.where(np.isfinite(E), E, np.inf).reshape(k, ns * nd)
    best = np.argmin(E, axis=1)
    Eb = E[np.arange(k), best]
    ok = Eb < E0 * (1.0 - _PROBE_GAIN)
    on_lim = (
        ((q <= ctx.lo + 1e-9) | (q >= ctx.hi - 1e-9))[:, free].any(axis=1)
        if ctx.limited
        else np.zeros(k, dtype=bool)
    )
    verified[c] = ~ok & ~negative
    held[c] = ~ok & negative & on_lim
    kicks = W.kicks.copy()
    if move and ok.any():
        sel = c[ok]
        pk = np.arange(k)[ok] * (ns * nd) + best[ok]
        for key, val in (("q", Qp), ("e", e), ("J", J), ("E", E.reshape(-1)), ("res", res)):
            arr = getattr(W, key).copy()
            arr[sel] = val[pk]
            setattr(W, key, arr)
        W.stall = W.stall.copy()
        W.stall[sel] = 0
        kicks[sel] += 1
        escaped[sel] = True
    W.kicks = kicks
    return escaped, verified, held


_MAX_KICKS = 8
_HESS_H = 1e-5
_PROBE_STEPS = (1e-3, 0.05, 0.3)
_PROBE_GAIN = 1e-7
_CURV_TOL = 1e-6
_AXIS_PROBE_MAX_NQ = 24


def check(
    ctx: Context, W: IterState, max_iterations: int, out_of_time: bool
) -> tuple[NDArray[np.int64], IterState]:
    """Status code per problem (_RUN to continue, else the verdict) and the state, which a
    saddle escape (see :func:`_probe_minimum`) may have changed. The verdict of a stopped,
    unconverged problem is :func:`_verdict`'s."""
    p = ctx.params
    res = W.res
    if res.shape[0] == 1 and res.shape[1] == 2:  # one goal, one problem: floats are cheaper
        (rp, ro), (tp, to) = res[0].tolist(), ctx.tol2
        conv = np.array([rp <= tp and ro <= to])
    else:
        conv = ctx.ev.converged(res)
    if not ctx.can_move:
        return np.where(conv, _CONV, np.where(_out_of_reach(ctx, W), _UNREACH, _STALL)), W
    patience = p.settings.stall_patience
    div = W.diverged
    if conv.shape[0] == 1 and not out_of_time and (div is None or not div[0]):
        if conv[0]:
            return _CONV_1, W
        if W.stall[0] < patience and W.it[0] < max_iterations:
            return _RUN_1, W
    code = np.where(conv, _CONV, _RUN)
    stop = ~conv & ((W.stall >= patience) | (W.it >= max_iterations))
    if out_of_time:
        stop = ~conv
    if not ctx.verdicts:
        plain = np.where(W.stall >= patience, _STALL, _TIME if out_of_time else _MAXIT)
        code = np.where(stop, plain, code)
        return (code if div is None else np.where(div & ~conv, _DIVERGED, code)), W
    if np.count_nonzero(stop) or (div is not None and np.count_nonzero(div)):
        W = W.but()  # a saddle escape changes the copy, not the caller's state
        verdict, escaped = _verdict(ctx, W, stop, max_iterations, out_of_time)
        stop &= ~escaped
        code = np.where(stop, verdict, code)
        if div is not None:
            code = np.where(div & ~conv, _DIVERGED, code)
    return code, W


def _verdict(
    ctx: Context,
    W: IterState,
    stop: NDArray[np.bool_],
    max_iterations: int,
    out_of_time: bool,
    *,
    move: bool = True,
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """The one place that decides why a stopped, unconverged solve stopped (every iterative
    method: the Jacobian ones, CCD, FABRIK; :func:`goal_unreachable` gives the same test to the
    prioritized solvers). Returns ``(code, escaped)`` per problem; ``escaped`` problems were
    moved off a saddle (W changed) and go on.

    * UNREACHABLE with proof only: the target lies outside the reach ball (certain, whatever
      the start and the limits — a far target is UNREACHABLE however the iterations ended), or
      the solve is at a minimum that the second-order test :func:`_probe_minimum` confirmed
      (stationary with and without the limits, no probe lowers E, no negative curvature).
    * STALLED (``_LIMIT``) when the limits make the minimum; STALLED (``_UNPROVEN``) when the
      point looks stationary but the test could not confirm a minimum (or its escapes ran out);
    * else STALLED / MAX_ITERATIONS / TIME_BUDGET by what ran out.
    """
    p = ctx.params
    patience, gt = p.settings.stall_patience, p.settings.grad_tol
    stalled = W.stall >= patience
    other = np.where(stalled, _STALL, _TIME if out_of_time else _MAXIT)
    far = stop & _out_of_reach(ctx, W)
    code = np.where(far, _UNREACH, other)
    escaped = np.zeros(stop.shape[0], dtype=bool)
    rest = stop & ~far
    if not np.count_nonzero(rest):
        return code, escaped
    thr = np.where(stalled, gt, 1e-2 * gt)
    rho, rho_free = _gradient_ratios(ctx, W)
    stat = rest & (rho <= thr)
    if not np.count_nonzero(stat):
        return code, escaped
    free_stat = rho_free <= thr
    code = np.where(stat & ~free_stat, _LIMIT, code)  # the limits block every descent direction
    cand = stat & free_stat
    if np.count_nonzero(cand) and not out_of_time:  # out of time: no probing, the verdict is TIME_BUDGET
        esc, ver, held = _probe_minimum(ctx, W, cand & (W.it < max_iterations) if move else cand, move=move)
        unproven = cand & ~esc & ~ver & ~held
        if ctx.confirm and (cand & ver).any():
            # a confirmed local minimum is still no proof when another start gets lower
            beaten = _beaten_elsewhere(ctx, W.q, W.E, W.rows, cand & ver)
            code = np.where(cand & ver & beaten, _LOCAL, code)
            ver = ver & ~beaten
        code = np.where(cand & ver, _MINIMUM, code)
        code = np.where(cand & held, _LIMIT, code)
        code = np.where(unproven, np.where(stalled, _UNPROVEN, other), code)
        escaped = esc
    return code, escaped


def _beaten_elsewhere(
    ctx: Context, q: Array, E: Array, rows: NDArray[np.int64] | None, cand: NDArray[np.bool_]
) -> NDArray[np.bool_]:
    """Per problem (configurations q (b, nq), their E (b,), target rows): some other start
    reaches a lower error than this confirmed local minimum.

    For each candidate, ``_GLOBAL_SEEDS`` seeded uniformly random in-limit configurations (the
    same ones every time: repeated verdicts at a held target agree) each get
    ``_GLOBAL_ITERATIONS`` Levenberg–Marquardt iterations, run side by side as one batch; the
    candidate is beaten when one of them ends with E below ``(1 − 1e-6)·E``. This does not make
    a local minimum a proof (nothing short of an exact solver does), but it turns the classic
    false verdict — a 6-DOF arm in a local minimum of the pose error, for a target it reaches
    from elsewhere — into STALLED.
    """
    from .jacobian import LMMethod, LMParams

    out = np.zeros(cand.shape[0], dtype=bool)
    c = np.flatnonzero(cand)
    if c.size == 0:
        return out
    k = _GLOBAL_SEEDS
    sub = Context.make(ctx.problem, LMParams(), ctx.ev.targets, confirm=False)  # no nested check
    g = np.random.default_rng(0)
    Q = np.clip(ctx.problem.model.random_q(g, k), ctx.lo, ctx.hi)
    Q = np.tile(Q, (c.size, 1))
    src = np.repeat(c, k)
    Q[:, ~ctx.free] = q[src][:, ~ctx.free]
    rr = None if rows is None else rows[src]
    o = _run(sub, LMMethod(), Q, rr, _GLOBAL_ITERATIONS, None)
    best = o.E.reshape(c.size, k).min(axis=1)
    out[c] = lower(best, E[c])
    return out


def lower(E_new: Any, E_old: Any) -> Any:
    """True where ``E_new`` is lower than ``E_old`` by more than rounding: ``E_new < E_old (1 −
    1e-6)`` (E = ½|√w e|², so |e| lower by about 5e-7 relative). Another start that ends in the
    same minimum differs from it by rounding only (q by ~1e-9 rad); such an answer is not
    "better", so a re-solve at a held target keeps its q (the viewer re-solves every frame) and
    a minimum is not "beaten elsewhere" by itself."""
    return E_new < E_old * (1.0 - 1e-6)


_GLOBAL_SEEDS = 8
_GLOBAL_ITERATIONS = 40


def _confirm_minimum(
    ctx: Context, o: _Out, rows: NDArray[np.int64] | None, few: NDArray[np.bool_] | None = None
) -> None:
    """Attempts whose verdict is a confirmed local minimum (``_MINIMUM``) but which too few other
    starts were tried against (``few``; all when None): STALLED (``_LOCAL``) when a seeded
    descent from elsewhere (:func:`_beaten_elsewhere`) gets lower. Changes ``o.code``."""
    cand = o.code == _MINIMUM
    if few is not None:
        cand &= few
    if not cand.any():
        return
    beaten = _beaten_elsewhere(ctx, o.q, o.E, rows, cand)
    o.code = np.where(cand & beaten, _LOCAL, o.code)


@dataclass(frozen=True)
class _ProofParams(SolverParams):
    """The settings :func:`proven_unreachable` judges with (a stalled solve, a strict gradient)."""

    grad_tol: float = 1e-3
    stall_patience: int = 1
    stall_tol: float = 0.0


def proven_unreachable(problem: Problem, q: Array, *, grad_tol: float = 1e-3) -> NDArray[np.bool_]:
    """(G,) per goal of ``problem``: True when goal i is unmet at ``q`` and provably cannot be
    met from here — its target is outside the reach ball of its site, or ``q`` is a confirmed
    minimum of that goal's own error (:func:`_verdict`, the test every iterative method uses:
    stationary with and without the limits at relative gradient ≤ ``grad_tol``, and no probe of
    the second-order test lowers it). A met goal, a saddle, a singular start or a minimum the
    limits make give False. The prioritized / weighted solvers decide UNREACHABLE with this.
    """
    q = problem.model.check_q(q, "q")
    out = np.zeros(len(problem.goals), dtype=bool)
    params = _ProofParams(grad_tol=grad_tol)
    for i, g in enumerate(problem.goals):
        sub = problem.with_goals((g,))
        ctx = Context.make(sub, params)
        W = _init(ctx, Method(), np.asarray(q, dtype=float)[None].copy(), None)
        if ctx.ev.converged(W.res)[0]:
            continue
        W.stall = np.ones(1, dtype=np.int64)
        if not ctx.can_move:
            out[i] = bool(_out_of_reach(ctx, W)[0])
            continue
        code, _ = _verdict(ctx, W, np.ones(1, dtype=bool), 1 << 30, False, move=False)
        out[i] = int(code[0]) in (_UNREACH, _MINIMUM)
    return out


# -- running ---------------------------------------------------------------------------------------------


@dataclass
class _Out:
    q: Array
    e: Array
    J: Array
    E: Array
    res: Array
    it: NDArray[np.int64]
    code: NDArray[np.int64]

    def one(self, j: int) -> _Out:
        """Problem j alone (a batch of one; views)."""
        s = slice(j, j + 1)
        return _Out(self.q[s], self.e[s], self.J[s], self.E[s], self.res[s], self.it[s], self.code[s])


class _Batch:
    """The state of :class:`_BatchRule`'s loop: the problems still running (``W``, the batch
    rows ``idx`` they came from) and the finished ones (``out``; ``done`` when every one is)."""

    __slots__ = ("W", "done", "idx", "out")

    def __init__(self, W: IterState) -> None:
        self.W = W
        self.idx: NDArray[np.int64] | None = None  # None: every row, in order
        self.out: _Out | None = None
        self.done = False


class _BatchRule(Rule):
    """The E rule of ``method`` driven over a batch on the common loop (:func:`run_rule`): the
    stop test :func:`check` before every iteration, which moves finished problems out of the
    batch into ``_Batch.out`` (a :class:`TracePoint` of every state to ``tracer``: a batch of
    one); the iteration is the method's compiled ``run1`` (LM: iterations until the problem
    needs a verdict) when it has one and no trace is kept, else :meth:`ERule.iterate`."""

    __slots__ = ("deadline", "max_iterations", "rule", "tracer")

    def __init__(
        self, ctx: Context, method: Method, max_iterations: int, deadline: float | None, tracer: list | None
    ) -> None:
        self.rule = ERule(ctx, method)
        self.max_iterations = max_iterations
        self.deadline = deadline
        self.tracer = tracer

    def stop(self, S: _Batch) -> Stop | None:
        ctx = self.rule.ctx
        late = self.deadline is not None and time.perf_counter() > self.deadline
        code, W = check(ctx, S.W, self.max_iterations, late)
        if self.tracer is not None:
            self.tracer.append(TracePoint.of(W))
        S.W = W
        fin = code != _RUN
        nf = np.count_nonzero(fin)
        if not nf:
            return None
        b = fin.shape[0]
        if S.out is None and nf == b:  # every problem finished at once: its state is the answer
            S.out, S.done = _Out(W.q, W.e, W.J, W.E, W.res, W.it, code), True
            return Stop(S)
        if S.out is None:
            n = W.q.shape[1]
            S.idx = np.arange(b)
            S.out = _Out(
                q=np.empty((b, n)), e=np.empty((b, ctx.ev.m)), J=np.empty((b, ctx.ev.m, n)), E=np.empty(b),
                res=np.empty((b, W.res.shape[1])), it=np.zeros(b, dtype=np.int64), code=np.zeros(b, dtype=np.int64),
            )  # fmt: skip
        out, idx = S.out, S.idx
        assert idx is not None
        f = np.flatnonzero(fin)
        dst = idx[f]
        out.q[dst], out.e[dst], out.J[dst] = W.q[f], W.e[f], W.J[f]
        out.E[dst], out.res[dst], out.it[dst], out.code[dst] = W.E[f], W.res[f], W.it[f], code[f]
        if nf == b:
            S.done = True
            return Stop(S)
        keep = np.flatnonzero(~fin)
        S.W = W.take(keep)
        S.idx = idx[keep]
        return None

    def iterate(self, S: _Batch) -> _Batch:
        rule = self.rule
        N = None
        if self.tracer is None:  # (a trace needs every iteration's state)
            N = rule.method.run1(rule.ctx, S.W, self.max_iterations, self.deadline)
        S.W = N if N is not None else rule.iterate(S.W)
        return S

    def ended(self, S: _Batch) -> bool:
        return S.done


def _run(
    ctx: Context,
    method: Method,
    Q0: Array,
    rows: NDArray[np.int64] | None,
    max_iterations: int,
    deadline: float | None,
    tracer: list | None = None,
    W: IterState | None = None,
    hold: bool = True,
) -> _Out:
    """Iterate a batch until every problem has a verdict (:class:`_BatchRule` on the common
    loop); finished problems leave the batch. ``tracer`` (a batch of one only) gets a
    :class:`TracePoint` of every state. ``W``: the state of Q0's problems to go on from (what a
    method's :meth:`~Method.solve1` returned when it needed a verdict), instead of starting at
    Q0. ``hold``: apply :func:`_hold` (a restart from a random seed has no start to hold: the
    caller keeps its earlier answer unless this one is lower)."""
    B = Q0.shape[0]
    if W is None and tracer is None and B >= _BATCH_FAST_MIN:
        # a method's struct-of-arrays path iterates the whole batch until each problem
        # converges or needs a verdict (None: it does not apply to this problem)
        W = method.run_batch(ctx, Q0, rows, max_iterations, deadline)
        if W is not None:
            ctx.scratch["run_batch"] = True  # (a batch's restart rounds are sized for it)
    elif W is None and B == 1 and rows is None:
        # a method's solve1 runs a whole single solve without iteration states while it goes well
        r = method.solve1(ctx, Q0[0], max_iterations, deadline, tracer)
        if type(r) is tuple:  # within tolerance
            ql, e1, J1, rp, ro, it1 = r
            w2 = float(ctx.ev.sqrt_w[0]) ** 2
            return _Out(
                ql[None], e1[None], J1[None], np.array([0.5 * w2 * (rp * rp + ro * ro)]),
                np.array([[rp, ro]]), np.array([it1], dtype=np.int64), _CONV_1,
            )  # fmt: skip
        W = r
    if W is None:
        W = _init(ctx, method, Q0, rows)
    out = run_rule(_BatchRule(ctx, method, max_iterations, deadline, tracer), _Batch(W)).out
    assert out is not None
    return _hold(ctx, method, out, Q0, rows) if hold else out


def _hold(ctx: Context, method: Method, out: _Out, Q0: Array, rows: NDArray[np.int64] | None) -> _Out:
    """No creeping at a held target: a solve that stopped unconverged without measurable progress
    over its whole run returns its start unchanged.

    A method may keep taking steps that each lower E by less than the stall threshold (SDLS
    holding a pose beyond reach moved ~1e-4 rad per call, for ever, as the viewer re-solved
    from each answer). When the final E is not below the start's by more than
    ``stall_patience`` × the per-iteration progress threshold (relative ``stall_tol``, or an
    absolute ``abs_progress`` of the weighted error norm), the start (clipped into the limits)
    is returned, with its error — so repeated solves from the previous answer at the same
    target leave q unchanged after they stall.
    """
    cand = (out.code != _CONV) & (out.code != _DIVERGED)
    n = np.count_nonzero(cand)
    if not n:
        return out
    whole = n == cand.shape[0]  # (a single solve's case: no rows to pick)
    Q = Q0 if whole else Q0[cand]
    Q = np.minimum(np.maximum(Q, ctx.lo), ctx.hi) if ctx.limited else Q.copy()
    if (Q == (out.q if whole else out.q[cand])).all():
        return out
    e, J, E0, res = _evaluate(ctx, Q, rows if rows is None or whole else rows[cand])
    st = ctx.params.settings
    k = float(st.stall_patience)
    # the whole run's progress by the per-iteration rule with stall_patience × its thresholds
    E1 = out.E if whole else out.E[cand]
    keep = np.isfinite(E0) & ~made_progress(E0, E1, k * st.stall_tol, k * ctx.abs_progress)
    nk = np.count_nonzero(keep)
    if not nk:
        return out
    if whole and nk == n:  # every problem goes back to its start
        return _Out(Q, e, J, E0, res, out.it, out.code)
    sel = np.flatnonzero(cand)[keep]
    for name, val in (("q", Q), ("e", e), ("J", J), ("E", E0), ("res", res)):
        arr = getattr(out, name)
        arr = arr.copy() if not arr.flags.writeable else arr
        arr[sel] = val[keep]
        setattr(out, name, arr)
    return out


#: Problems per restart round of a batch (several random starts per straggler when few are left).
_RESTART_BATCH = 256
#: ... when the method's ``run_batch`` serves the batch (the compiled kernel: its cost grows with
#: the problems, not with the rounds): fanning each of a few stragglers out to 16 starts wasted
#: iterations (Panda full pose, 1,000 targets: 21.9 iterations a problem with 256,
#: 19.3 with 64, the same 100 % converged; 16 left more stragglers unsolved at 50 restarts).
_RESTART_BATCH_FAST = 64

#: Smallest batch handed to a method's ``run_batch`` (LM's compiled kernel serves any batch).
_BATCH_FAST_MIN = 2


#: Restarts of a single solve run side by side in rounds of this many, doubling up to
#: ``_RESTART_ROUND_MAX`` (LM's attempts are ~12 kernel iterations, ~20 µs: a round of 16 costs
#: about what the Python around one attempt does).
_RESTART_ROUND = 4
_RESTART_ROUND_MAX = 16

#: Restarts of a single solve with ``auto_restarts`` (``restart_budget`` bounds them first).
_AUTO_RESTARTS = 100_000


def _deadline(problem: Problem, params: SolverParams, t0: float, B: int) -> float | None:
    """When a solve of B problems started at ``t0`` must stop: ``problem.time_budget`` (s), and a
    method's own ``time_budget`` parameter per problem (× B for a batch), whichever is sooner;
    None without either. A solve that runs out ends TIME_BUDGET (unless converged or proven
    unreachable)."""
    out = math.inf
    if problem.time_budget is not None:
        out = t0 + problem.time_budget
    own = params.settings.time_budget
    if own:
        out = min(out, t0 + float(own) * max(1, B))
    return None if out == math.inf else out


def _attempt_iterations(problem: Problem, params: SolverParams, first: bool) -> int:
    """Iteration budget of one attempt: ``problem.max_iterations``, or, when restarts are on,
    ``params.attempt_iterations`` (if > 0) for the restarts — TRAC-IK's short random restarts.
    The first attempt (from the caller's q0) keeps the full budget."""
    st = params.settings
    cap = st.attempt_iterations
    if first or cap <= 0 or not st.restarts:
        return problem.max_iterations
    return min(cap, problem.max_iterations)


def _restart_rng(params: SolverParams, rng: np.random.Generator | None) -> np.random.Generator:
    """``rng``, else a fresh generator of the parameters' seed: ``default_rng(seed)``'s stream,
    from a kept seed sequence (hashing the seed is half of ``default_rng``'s ~25 µs)."""
    if rng is not None:
        return rng
    seed = params.settings.seed
    ss = _SEEDS.get(seed)
    if ss is None:
        if len(_SEEDS) > 64:
            _SEEDS.clear()
        ss = _SEEDS[seed] = np.random.SeedSequence(seed)
    return np.random.Generator(np.random.PCG64(ss))


_SEEDS: dict[int, np.random.SeedSequence] = {}


def _random_q(ctx: Context, rng: np.random.Generator, size: int) -> Array:
    # uniform within the model's limits (±π where unlimited), which ctx.lo / ctx.hi (the
    # model's limits, or ±inf without them) contain: no clip needed. Locked entries keep the
    # start value of the first attempt (filled in by the caller)
    return ctx.problem.model.random_q(rng, size)


def _wrapped_seed(ctx: Context, Q: Array) -> tuple[Array, NDArray[np.bool_]]:
    """Restart seeds that send joints stuck on a limit the long way round.

    A revolute joint whose range spans more than π and that ended on a limit (the Panda's
    flange joint, ±2.9 rad) often stopped there because the orientation error's shortest
    rotation pointed at the limit, while the same angle lies within reach the other way round:
    ``q ← clip(q − 2π·sign(q))``. Returns the seeds (k, nq) and which rows changed (k,).
    """
    lo, hi = ctx.lo, ctx.hi
    wide = ctx.shared.get("wide_revolute")  # (per structure: the limits and the locked joints)
    if wide is None:
        model = ctx.problem.model
        rev = np.zeros(model.nq, dtype=bool)
        for j in range(model.nb):
            if int(model.joint_kind[j]) == int(JointKind.REVOLUTE):
                rev[int(model.q_start[j])] = True
        wide = ctx.shared["wide_revolute"] = rev & ((hi - lo) > math.pi) & ctx.free
    lo_b, hi_b = ctx.limit_bands
    on = wide & ((Q <= lo_b) | (Q >= hi_b))
    S = np.where(on, np.clip(Q - 2.0 * math.pi * np.sign(Q), lo, hi), Q)
    return S, on.any(axis=1)


def run_single(
    problem: Problem,
    method: Method,
    q0: Array,
    params: SolverParams,
    *,
    trace: bool = False,
    rng: np.random.Generator | None = None,
) -> SolveResult:
    """Solve one problem (a batch of one), with restarts and an optional trace."""
    t0 = time.perf_counter()
    q0 = problem.model.check_q(q0, "q0")
    if q0.ndim != 1:
        from ..errors import ShapeError

        raise ShapeError(f"q0 must have shape ({problem.model.nq},), got {q0.shape}; use solve_batch")
    st = params.settings
    restarts = st.restarts
    auto = not restarts and st.auto_restarts and st.restart_budget > 0
    if auto:
        restarts = _AUTO_RESTARTS  # bounded by restart_budget (TRAC-IK's default behaviour)
    # with restarts the other starts are the restarts themselves (no extra seeded descents)
    ctx = Context.make(problem, params, confirm=not restarts)
    deadline = _deadline(problem, params, t0, 1)
    tracer: list | None = [] if trace else None
    first_it = _attempt_iterations(problem, params, True)
    W0 = None
    if tracer is None:
        # the whole attempt in the method's fast path (the compiled kernel); a converged one is
        # the result at once (the drag's case: no restart, no verdict, no state)
        r = method.solve1(ctx, q0, first_it, deadline, None)
        if type(r) is tuple:
            ql, e1, _, rp, ro, it1 = r
            return make_result(
                ctx, ql, e1, [rp, ro], Status.CONVERGED, it1, time.perf_counter() - t0, method.key
            )
        W0 = r
    best = _run(ctx, method, q0[None].copy(), None, first_it, deadline, tracer, W0)
    total_it = int(best.it[0])
    used = 0
    # no restart can help a target outside the reach ball (the verdict is certain)
    if restarts and best.code[0] not in (_CONV, _UNREACH):
        g = _restart_rng(params, rng)
        rb = st.restart_budget if auto else 0.0
        cap = st.attempt_iterations  # TRAC-IK's short attempts
        rit = min(cap, problem.max_iterations) if cap > 0 else problem.max_iterations
        rdl = deadline if rb <= 0 else min(deadline or math.inf, t0 + rb)
        size = _RESTART_ROUND
        while used < restarts and (rdl is None or time.perf_counter() < rdl):
            # a round of restarts side by side (one call, one verdict for all: the Python around
            # an attempt costs more than its dozen kernel iterations); read in draw order, so
            # the answer is the sequential loop's: the first converged, else the lowest E
            n = min(size, restarts - used)
            Q = _random_q(ctx, g, n)  # (the stream of n draws of one)
            if used == 0:  # first: joints stuck on a limit go the long way round (if any)
                S, moved = _wrapped_seed(ctx, best.q[:1])
                if moved[0]:
                    Q[0] = S[0]
            Q[:, ~ctx.free] = q0[~ctx.free]
            o = _run(ctx, method, Q, None, rit, rdl, None, hold=False)
            best_E, done = float(best.E[0]), False
            for j, (it_j, code_j, E_j) in enumerate(
                zip(o.it.tolist(), o.code.tolist(), o.E.tolist(), strict=True)
            ):
                used += 1
                total_it += it_j
                if code_j == _CONV or lower(E_j, best_E):
                    best, best_E, done = o.one(j), E_j, code_j == _CONV
                if done:
                    break
            if done:
                break
            size = min(2 * size, _RESTART_ROUND_MAX)
    tr = _trace(ctx, tracer) if tracer is not None else None
    if restarts and used < _GLOBAL_SEEDS and int(best.code[0]) == _MINIMUM:
        # a local minimum too few other starts were tried against (the restart budget ran out):
        # the seeded descents of every verdict decide
        _confirm_minimum(ctx, best, None)
    code = int(best.code[0])
    msg = _CODE_MESSAGES.get(code, "")
    if used:
        msg = f"{used} random restart(s); " + (msg or _MESSAGES[_STATUS[code]])
        if tracer is not None:
            msg += " (the trace shows the first attempt, from q0)"
    return make_result(
        ctx, best.q[0], best.e[0], best.res[0], _STATUS[int(best.code[0])], total_it,
        time.perf_counter() - t0, method.key, tr, msg,
    )  # fmt: skip


def _trace(ctx: Context, points: list[TracePoint]) -> Trace:
    """The trace of a single solve from the states it went through."""
    sw = ctx.ev.sqrt_w
    err = np.array([float(t.res.sum()) for t in points])
    q = np.array([t.q for t in points])
    step = np.array([t.step for t in points])
    lam = np.array([t.lam for t in points])
    Js = np.array([t.J for t in points]) * sw[:, None]
    sv = np.linalg.svd(Js, compute_uv=False)  # one batched call for every iterate
    return Trace(error=err, q=q, step=step, damping=lam, singular_values=sv)


def make_result(
    ctx: Context,
    q: Array,
    e: Array,
    res: Array,
    status: Status,
    iterations: int,
    wall: float,
    solver: str,
    trace: Trace | None = None,
    message: str = "",
    closest: Array | None = None,
) -> SolveResult:
    """Assemble a :class:`SolveResult` (copies q; computes active limits and goal reports).
    ``res`` (2G,): the goals' residuals, an array or a list of floats."""
    problem = ctx.problem
    q = np.array(q, dtype=float)
    rl = res if type(res) is list else res.tolist()
    pos = rl[0::2]
    ori = rl[1::2]
    if problem.use_limits:  # (on_limits, with the bands precomputed: this runs every solve)
        lo_e, hi_e = ctx.limit_bands
        active = (q <= lo_e) | (q >= hi_e)
    else:
        active = np.zeros(q.shape[0], dtype=bool)
    if closest is None and status is Status.UNREACHABLE and ctx.ev.single is not None:
        if ctx.ev.kind in (GoalKind.POSITION, GoalKind.POSE):
            tgt = ctx.ev._target(None, 1)[0] if ctx.ev.targets is None else None
            if tgt is not None:
                p_t = tgt if ctx.ev.kind is GoalKind.POSITION else tgt[:3, 3]
                closest = p_t - e[:3]
    if not message:
        message = _MESSAGES[status]
    # every solve ends here: built without the frozen dataclass's __init__, every field given
    out = object.__new__(SolveResult)
    out.__dict__.update(
        q=q, status=status, position_error=max(pos) if pos else 0.0,
        orientation_error=max(ori) if ori else 0.0, iterations=int(iterations), wall_time=float(wall),
        active_limits=active, goals=goal_reports(problem, pos, ori), trace=trace, solver=solver,
        message=message, closest_reach=closest, solutions=(),
    )  # fmt: skip
    return out


_MESSAGES = {
    Status.CONVERGED: "every goal within tolerance",
    Status.MAX_ITERATIONS: "iteration budget spent while the error was still decreasing",
    Status.STALLED: "no progress although a descent direction exists (try more damping or restarts)",
    Status.UNREACHABLE: "error at a minimum above tolerance: target out of reach (closest reach reported)",
    Status.DIVERGED: "the error became non-finite",
    Status.TIME_BUDGET: "time budget spent",
}


# -- stepping ---------------------------------------------------------------------------------------------


def start_state(problem: Problem, method: Method, q0: Array, params: SolverParams) -> SolverState:
    """The state before the first iteration (q0 clipped into the limits; its error evaluated)."""
    q0 = problem.model.check_q(q0, "q0")
    ctx = Context.make(problem, params)
    W = _init(ctx, method, q0[None].copy(), None)
    code, W = check(ctx, W, problem.max_iterations, False)
    return _to_state(method, W, code)


def _to_state(method: Method, W: IterState, code: NDArray[np.int64]) -> SolverState:
    q = W.q[0].copy()
    q.flags.writeable = False
    c = int(code[0])
    return SolverState(
        q=q,
        iteration=int(W.it[0]),
        damping=float(W.lam[0]),
        error=float(W.res[0].sum()),
        step_norm=float(W.step[0]),
        solver=method.key,
        status=None if c == _RUN else _STATUS[c],
        e=W.e[0].copy(),
        J=W.J[0].copy(),
        paused=Paused(W, c),
    )


def _from_state(state: SolverState, paused: Paused) -> IterState:
    """The one-problem state to continue from: ``paused.work`` with the configuration, error,
    Jacobian, counters and damping the public fields of ``state`` hold."""
    return paused.work.but(
        q=np.array(state.q, dtype=float)[None],
        e=np.array(state.e)[None],
        J=np.array(state.J)[None],
        it=np.array([state.iteration], dtype=np.int64),
        step=np.array([state.step_norm]),
        lam=np.array([state.damping]),
    )


def step_state(problem: Problem, method: Method, state: SolverState, params: SolverParams) -> SolverState:
    """One iteration from ``state`` (a finished state is returned unchanged).

    The error and Jacobian are re-evaluated for ``problem`` at ``state.q`` first, so stepping
    stays right when the target moved between steps (the viewer's step mode during a drag); for
    an unchanged problem that gives the very numbers the state cached.
    """
    if state.done:
        return state
    if state.e is None or state.J is None or state.paused is None:
        return start_state(problem, method, state.q, params)
    ctx = Context.make(problem, params)
    W = _from_state(state, state.paused)
    if W.e.shape[1] != ctx.ev.m:
        return start_state(problem, method, state.q, params)  # the goals changed shape
    e, J, E, res = _evaluate(ctx, W.q, None)
    W = iterate(ctx, method, W.but(e=e, J=J, E=E, res=res))
    code, W = check(ctx, W, problem.max_iterations, False)
    return _to_state(method, W, code)


def finish_state(problem: Problem, method: Method, state: SolverState, params: SolverParams) -> SolveResult:
    """A :class:`SolveResult` for the configuration a (possibly unfinished) state holds."""
    ctx = Context.make(problem, params)
    e = state.e if state.e is not None else ctx.ev.error(np.asarray(state.q)[None])[0]
    res = ctx.ev.residuals(e[None])[0]
    status = state.status
    message = ""
    paused = state.paused
    code = None if paused is None or paused.code == _RUN else paused.code
    if status is None and ctx.ev.converged(res[None])[0]:
        status = Status.CONVERGED
    elif status is None:  # paused before a verdict: what the solve would say if it stopped here
        if state.J is not None and paused is not None:
            W = _from_state(state, paused)
        else:
            W = _init(ctx, method, np.asarray(state.q)[None], None)
        c, _ = _verdict(ctx, W, np.ones(1, dtype=bool), state.iteration, True)
        code = int(c[0])
        status = Status.MAX_ITERATIONS if code == _TIME else _STATUS[code]
    if code is not None:
        message = _CODE_MESSAGES.get(int(code), "")
    return make_result(ctx, state.q, e, res, status, state.iteration, 0.0, method.key, message=message)


# -- batches ---------------------------------------------------------------------------------------------


def batch_solve(
    problem: Problem,
    method: Method,
    Q0: Array,
    targets: Array | None,
    params: SolverParams,
    rng: np.random.Generator | None = None,
    *,
    verdicts: bool = True,
) -> BatchResult:
    """B problems at once (vectorised over B; converged ones leave the working set each iteration).
    ``verdicts=False``: no proof test for stopped problems (:attr:`Context.verdicts`)."""
    t0 = time.perf_counter()
    Q0 = problem.model.check_q(Q0, "Q0")
    if Q0.ndim != 2:
        from ..errors import ShapeError

        raise ShapeError(f"Q0 must have shape (B, {problem.model.nq}), got {Q0.shape}")
    B = Q0.shape[0]
    restarts = params.settings.restarts
    # the restarts are the other starts
    ctx = Context.make(problem, params, targets, confirm=not restarts, verdicts=verdicts)
    if ctx.ev.targets is not None and ctx.ev.targets.shape[0] != B:
        from ..errors import ShapeError

        raise ShapeError(f"targets has {ctx.ev.targets.shape[0]} entries but Q0 has {B}")
    rows = np.arange(B) if ctx.ev.targets is not None else None
    deadline = _deadline(problem, params, t0, B)
    # with restarts on, a batch gives the first attempt the restarts' short budget too: the few
    # problems that creep along for hundreds of iterations are cheaper to restart than to wait for
    first_it = _attempt_iterations(problem, params, not restarts)
    o = _run(ctx, method, np.array(Q0, dtype=float), rows, first_it, deadline)
    its = o.it.copy()
    used = np.zeros(B, dtype=np.int64)
    if restarts:
        g = _restart_rng(params, rng)
        while True:
            todo = np.flatnonzero((o.code != _CONV) & (used < restarts))
            if todo.size == 0 or (deadline is not None and time.perf_counter() > deadline):
                break
            # few stragglers: try several random starts of each at once (an iteration of a batch
            # costs a fixed ~1 ms plus ~1.5 µs per problem), keep each one's best
            per_round = _RESTART_BATCH_FAST if ctx.scratch.get("run_batch") else _RESTART_BATCH
            fan = int(min(16, max(1, -(-per_round // todo.size)), int((restarts - used[todo]).min())))
            src = np.repeat(todo, fan)
            Q = _random_q(ctx, g, src.size)
            first = used[todo] == 0
            if first.any():  # a straggler's first restart: stuck joints go the long way round
                S, moved = _wrapped_seed(ctx, o.q[todo])
                pick = first & moved
                Q[np.flatnonzero(pick) * fan] = S[pick]
            Q[:, ~ctx.free] = Q0[src][:, ~ctx.free]
            rr = None if rows is None else rows[src]
            r = _run(ctx, method, Q, rr, _attempt_iterations(problem, params, False), deadline)
            used[todo] += fan
            np.add.at(its, src, r.it)
            # per straggler: the first converged attempt, else the lowest E
            score = np.where(r.code == _CONV, -np.inf, r.E).reshape(todo.size, fan)
            pick = np.argmin(score, axis=1)
            k = np.arange(todo.size) * fan + pick
            better = (r.code[k] == _CONV) | lower(r.E[k], o.E[todo])
            t, kb = todo[better], k[better]
            o.q[t], o.e[t], o.res[t], o.E[t], o.code[t] = r.q[kb], r.e[kb], r.res[kb], r.E[kb], r.code[kb]
    if restarts:  # local minima too few other starts were tried against: the seeded descents
        _confirm_minimum(ctx, o, rows, used < _GLOBAL_SEEDS)
    status = np.empty(B, dtype=object)
    for c, s in _STATUS.items():
        status[o.code == c] = s
    pos = o.res[:, 0::2].max(axis=1)
    ori = o.res[:, 1::2].max(axis=1)
    return BatchResult(
        q=o.q,
        status=status,
        position_error=pos,
        orientation_error=ori,
        iterations=its,
        within_limits=problem.model.within_limits(o.q),
        wall_time=time.perf_counter() - t0,
        solver=method.key,
        restarts=used if restarts else None,
        active_limits=on_limits(problem, o.q),
    )
