"""The common iteration loop of every iterative method: its state, its rules and the one loop.

A method supplies :meth:`Method.propose` — the joint step ``dq`` (b, nq) for the active problems of
a batch — and optionally an accept / reject rule (Levenberg–Marquardt). Everything else is common:

* **Context.** A :class:`Context` holds what is fixed during a solve: the evaluator, the effective
  limits, the free joints, the parameters; one per goal structure, copied per problem.
* **State.** An :class:`IterState` of arrays with a leading batch axis: ``q``, ``e``, ``J``
  (cached evaluation at q), ``E = ½ Σ w e²``, per-goal residuals ``res``, iteration, stall and
  escape counters, the last step norm and damping, and the method's memory as its own typed
  object (:class:`Memory`; Levenberg–Marquardt's multiplier μ). A single solve is a batch of one, so
  :func:`ikcore.solvers.step` and :func:`ikcore.solvers.solve` run the very same arithmetic, and a
  batch equals its elements solved one by one (to rounding: large batches use the sequential FK
  kernel and a batched Cholesky, so a marginal accept / reject can rarely differ).
* **Rules and the one loop** (:class:`Rule`): an iteration is stop → propose → evaluate →
  accept (:func:`advance`), and :func:`run_rule` is the one loop that repeats it for every
  driver. :class:`ERule` is the E rule of the Jacobian methods (:func:`iterate`; progress as
  :func:`made_progress`); :class:`ikcore.solvers.drivers._BatchRule` drives it over a batch with
  the stop test :func:`ikcore.solvers.verdicts.check` (finished problems leave the batch; a
  single solve is a batch of one, traced or not; restart rounds are batches);
  :class:`ikcore.solvers.prioritized.rule.PrioritizedRule` is the multi-goal solver's (levels, a
  lexicographic test, its own stop tests), run on the same loop.
* **Between steps** (the viewer's step mode, :mod:`ikcore.solvers.stepping`) a
  :class:`~ikcore.solvers.base.SolverState` carries the one-problem :class:`IterState` and the
  loop's status code in a :class:`Paused`.

The modules around it: :mod:`ikcore.solvers.verdicts` (the stop tests, the verdicts and the
UNREACHABLE proofs), :mod:`ikcore.solvers.drivers` (single solves, batches, restarts, results),
:mod:`ikcore.solvers.stepping` (step mode).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from ..cache import derived, derived_table
from ..kinematics import reach_sphere
from ..problem import GoalKind, Problem
from .base import SolverParams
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
    "iterate",
    "made_progress",
    "run_rule",
]

Array = NDArray[np.float64]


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
    is on its limit (:func:`~ikcore.solvers.verdicts._gradient_ratios`)."""
    free_f: Array = field(default_factory=lambda: np.zeros(0))
    """``free`` as 0.0 / 1.0 (nq,)."""
    confirm: bool = True
    """a confirmed local minimum is checked against other starts before it is called
    UNREACHABLE (:func:`~ikcore.solvers.verdicts._beaten_elsewhere`; off inside that check)."""
    verdicts: bool = True
    """stopped, unconverged problems get the proof test (:func:`~ikcore.solvers.verdicts._verdict`); False: plain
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
        # (both halves hash once: Problem.structure and the parameters' identity are Keys)
        key = (problem.structure, params.identity, confirm, verdicts)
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
            free_f = free.astype(float)
            free_f.flags.writeable = False  # (shared by every solve of the structure, as lo, hi, free)
            hit = cache[key] = (lo, hi, free, limited, can, bands, gbands, free_f)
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
    """(b,) saddle escapes so far (:func:`~ikcore.solvers.verdicts._probe_minimum`)."""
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
    on, else the verdict, whose message :func:`~ikcore.solvers.stepping.finish_state` reports)."""

    work: IterState
    code: int


@dataclass(frozen=True, eq=False)
class TracePoint:
    """One state of a traced single solve, what :func:`~ikcore.solvers.drivers._trace` reads."""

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
        """Such iterations on a batch (one problem, or the problems of a batch still running)
        until each converges or needs a verdict (stall, iteration cap, time, non-finite error)."""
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


def _evaluate(ctx: Context, Q: Array, rows: NDArray[np.int64] | None) -> tuple[Array, Array, Array, Array]:
    """``(e (b, m), J (b, m, nq), E (b,), res (b, 2G))`` at configurations Q (b, nq)."""
    ev = ctx.ev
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
      rule, or backtracked); :func:`iterate` is its iteration. :class:`~ikcore.solvers.drivers._BatchRule` runs it on
      the loop with the stop test :func:`~ikcore.solvers.verdicts.check` and the verdicts, removing finished problems
      from the batch.
    * :class:`ikcore.solvers.prioritized.rule.PrioritizedRule` — strict task priorities on one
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
    a prioritized solve (:class:`~ikcore.solvers.prioritized.rule.PrioritizedRule`, one problem), and
    the E rule's batches (:class:`~ikcore.solvers.drivers._BatchRule`: a batch, a single solve as a batch of one, a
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
        (The stop test, :func:`~ikcore.solvers.verdicts.check`, is the batch driver's: :class:`~ikcore.solvers.drivers._BatchRule`.)"""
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
