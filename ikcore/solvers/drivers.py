"""The drivers of the common loop: a batch run, a single solve, a batch solve, restarts, results.

* **A batch run** (:func:`_run`): :class:`_BatchRule` — the E rule (:class:`~ikcore.solvers.loop.ERule`)
  with the stop test :func:`~ikcore.solvers.verdicts.check` — on the one loop
  (:func:`~ikcore.solvers.loop.run_rule`); finished problems leave the batch. A single solve is a
  batch of one, traced or not. A method's compiled paths serve it when they apply:
  :meth:`~ikcore.solvers.loop.Method.solve1` (a whole single solve in the compiled kernel of
  :mod:`ikcore.compiled`, with no :class:`~ikcore.solvers.loop.IterState` unless a verdict other
  than "converged" is needed), :meth:`~ikcore.solvers.loop.Method.run_batch` (a batch) and
  :meth:`~ikcore.solvers.loop.Method.run1` (the same iterations continued from a state).
  A stopped, unconverged run that made no measurable progress returns its start (:func:`_hold`).
* **Automatic restarts** (the default of the Jacobian methods, ``auto_restarts`` with
  ``restarts = 0``): a *single* solve whose first attempt did not converge restarts from seeded
  random configurations until one converges or ``restart_budget`` (0.1 s) is spent — TRAC-IK's
  behaviour, so full-pose goals on real 7-DOF arms succeed from home; a first attempt that
  converges (the drag) never restarts, and a target outside the reach ball is not retried.
  Batches restart only with an explicit ``restarts`` count.
* **Restarts** (TRAC-IK style): when ``restarts > 0`` and a solve did not converge, it is re-run
  (each attempt with ``attempt_iterations`` iterations) from uniformly random in-limit
  configurations — the first restart, when wide-range revolute joints ended on a limit, from that
  answer with those joints sent the long way round (:func:`_wrapped_seed`) — until it converges,
  the restarts are used up or the problem's ``time_budget`` is spent; the best attempt (lowest E)
  is kept. A single solve runs its restarts side by side in rounds (4, then 8, then 16 at a time:
  one call and one verdict per round), read in draw order, so the answer is that of one restart
  at a time. In a batch only the stragglers restart, vectorised together — and when few are
  left, several random starts of each run side by side (a batch of ~256 costs little more per
  iteration than a batch of one). With restarts on, a batch's first attempt also gets
  ``attempt_iterations`` (a single solve's first attempt keeps the full budget).
* **Results**: :func:`make_result` builds every :class:`~ikcore.problem.SolveResult` of an
  iterative solve (:func:`run_single`, step mode's finish, the closed-form solvers).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..model import JointKind
from ..problem import Deferred, GoalKind, Problem, SolveResult, Status, Trace, goal_reports
from .base import BatchResult, SolverParams, on_limits
from .loop import (
    Context,
    ERule,
    IterState,
    Method,
    Rule,
    Stop,
    TracePoint,
    _evaluate,
    _init,
    made_progress,
    run_rule,
)
from .verdicts import (
    _CODE_MESSAGES,
    _CONV,
    _CONV_1,
    _DIVERGED,
    _GLOBAL_SEEDS,
    _LOCAL,
    _MINIMUM,
    _RUN,
    _STATUS,
    _UNREACH,
    _beaten_elsewhere,
    check,
    lower,
)

__all__ = ["batch_solve", "make_result", "run_single"]

Array = NDArray[np.float64]


def _confirm_minimum(
    ctx: Context, o: _Out, rows: NDArray[np.int64] | None, few: NDArray[np.bool_] | None = None
) -> None:
    """Attempts whose verdict is a confirmed local minimum (``_MINIMUM``) but which too few other
    starts were tried against (``few``; all when None): STALLED (``_LOCAL``) when a seeded
    descent from elsewhere (:func:`~ikcore.solvers.verdicts._beaten_elsewhere`) gets lower. Changes ``o.code``."""
    cand = o.code == _MINIMUM
    if few is not None:
        cand &= few
    if not cand.any():
        return
    beaten = _beaten_elsewhere(ctx, o.q, o.E, rows, cand)
    o.code = np.where(cand & beaten, _LOCAL, o.code)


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
    """The E rule of ``method`` driven over a batch on the common loop (:func:`~ikcore.solvers.loop.run_rule`): the
    stop test :func:`~ikcore.solvers.verdicts.check` before every iteration, which moves finished problems out of the
    batch into ``_Batch.out`` (a :class:`~ikcore.solvers.loop.TracePoint` of every state to ``tracer``: a batch of
    one); the iteration is the method's compiled ``run1`` (LM: iterations until the problem
    needs a verdict) when it has one and no trace is kept, else :meth:`~ikcore.solvers.loop.ERule.iterate`."""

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
    :class:`~ikcore.solvers.loop.TracePoint` of every state. ``W``: the state of Q0's problems to go on from (what a
    method's :meth:`~ikcore.solvers.loop.Method.solve1` returned when it needed a verdict), instead of starting at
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
    from a kept seed sequence whose generated state is kept too (:class:`_KeptSeed`: hashing
    the seed and generating PCG64's state are ~15 of ``default_rng``'s ~25 µs, every solve that
    restarts)."""
    if rng is not None:
        return rng
    seed = params.settings.seed
    ss = _SEEDS.get(seed)
    if ss is None:
        if len(_SEEDS) > 64:
            _SEEDS.clear()
        ss = _SEEDS[seed] = _KeptSeed(np.random.SeedSequence(seed))
    return np.random.Generator(np.random.PCG64(ss))


class _KeptSeed(np.random.bit_generator.ISeedSequence):
    """A :class:`numpy.random.SeedSequence` whose generated states are kept: the same words
    (a copy each time) for the same request, so a bit generator seeded by it starts where one
    seeded by the sequence itself does."""

    def __init__(self, ss: np.random.SeedSequence) -> None:
        self.ss = ss
        self.kept: dict[tuple[int, str], NDArray] = {}

    def generate_state(self, n_words: int, dtype: type = np.uint32) -> NDArray:
        key = (int(n_words), np.dtype(dtype).str)
        st = self.kept.get(key)
        if st is None:
            st = self.kept[key] = self.ss.generate_state(n_words, dtype)
        return st.copy()


_SEEDS: dict[int, _KeptSeed] = {}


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
                ctx, ql, e1, [rp, ro], _ST_CONVERGED, it1, time.perf_counter() - t0, method.key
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
    """Assemble a :class:`SolveResult` (copies q; the active limits and the goal reports are
    made when first read, :class:`~ikcore.problem.Deferred`: every solve ends here, and a drag
    reads only q). ``res`` (2G,): the goals' residuals, an array or a list of floats."""
    problem = ctx.problem
    q = np.array(q, dtype=float)
    rl = res if type(res) is list else res.tolist()
    pos = rl[0::2]
    ori = rl[1::2]
    if problem.use_limits:  # (on_limits with the bands precomputed, when first read; from q as
        # it is now: the result's own q may be changed by its reader)
        lo_e, hi_e = ctx.limit_bands
        active: Deferred | Array = Deferred(_on_bands, q.copy(), lo_e, hi_e)
    else:
        active = np.zeros(q.shape[0], dtype=bool)
    if closest is None and status is _ST_UNREACHABLE and ctx.ev.single is not None:
        if ctx.ev.kind in (GoalKind.POSITION, GoalKind.POSE):
            tgt = ctx.ev._target(None, 1)[0] if ctx.ev.targets is None else None
            if tgt is not None:
                p_t = tgt if ctx.ev.kind is GoalKind.POSITION else tgt[:3, 3]
                closest = p_t - e[:3]
    # built without the frozen dataclass's __init__, every field given (the deferred ones under
    # their slots)
    out = object.__new__(SolveResult)
    object.__setattr__(out, "__dict__", {
        "q": q, "status": status, "position_error": max(pos) if pos else 0.0,
        "orientation_error": max(ori) if ori else 0.0, "iterations": int(iterations),
        "wall_time": float(wall), "_active_limits": active,
        "_goals": Deferred(goal_reports, problem, pos, ori), "trace": trace, "solver": solver,
        "message": message or _MESSAGES[status], "closest_reach": closest, "solutions": (),
    })  # fmt: skip
    return out


def _on_bands(q: Array, lo_e: Array, hi_e: Array) -> NDArray[np.bool_]:
    """(nq,) True where q is at or beyond a limit band (:attr:`Context.limit_bands`)."""
    return (q <= lo_e) | (q >= hi_e)


_ST_CONVERGED, _ST_UNREACHABLE = Status.CONVERGED, Status.UNREACHABLE  # (read per solve: see problem._POSE)

_MESSAGES = {
    Status.CONVERGED: "every goal within tolerance",
    Status.MAX_ITERATIONS: "iteration budget spent while the error was still decreasing",
    Status.STALLED: "no progress although a descent direction exists (try more damping or restarts)",
    Status.UNREACHABLE: "error at a minimum above tolerance: target out of reach (closest reach reported)",
    Status.DIVERGED: "the error became non-finite",
    Status.TIME_BUDGET: "time budget spent",
}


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
