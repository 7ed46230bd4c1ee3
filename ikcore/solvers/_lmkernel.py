"""The drivers of the compiled LM kernel (:mod:`ikcore.compiled._lm`): a solve's context as the
kernel's arrays, and the kernel's state back as the framework's states.

What is fixed per model — the serial chain's or the tree evaluator's arrays, the limits /
free-joint / rest table — is prepared once and kept in the model's derived cache
(:mod:`ikcore.cache`); per call only the targets, the parameter vector and the state are built.
Every Levenberg–Marquardt solve runs here: one goal on a serial chain, several goals, a tree,
the centre of mass, the rest prior, finite differences. The kernel returns q and how it stopped; a problem that
did not converge goes back to :func:`ikcore.solvers.verdicts.check` as an
:class:`~ikcore.solvers.loop.IterState`, whose verdict code is the same as for every other
path.

Three uses, one kernel:

* :func:`solve1` — a whole attempt from q0 (the drag, a single solve, each restart), optionally
  traced (every state, as the trace's points);
* :func:`run1` — iterations continued from the state of one problem (after a saddle escape, the
  viewer's step mode with ``once``);
* :func:`run_batch` — B problems from Q0 (B, nq), split over threads when B is large.
"""

from __future__ import annotations

import itertools
import math
import os
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..cache import derived_table
from ..compiled import kernels
from .loop import IterState, TracePoint

Array = NDArray[np.float64]

__all__ = ["applies", "run1", "run_batch", "solve1"]

#: Iterations per kernel call when a deadline or a trace needs the caller in between ...
CHUNK = 64
#: ... and at most this many problem-iterations per call (~10 ms), so a large batch checks its
#: deadline as often.
_CHUNK_WORK = 8192
#: Smallest batch split over threads: 64 problems of ~10 iterations are ~1 ms of kernel, against
#: ~0.05 ms to hand half of them to a thread (a batch's late restart rounds are this size).
_THREAD_MIN = 64
_POOL: list[ThreadPoolExecutor] = []


def applies(ctx: Any) -> bool:
    """The kernel serves this solve: any goals (one on a serial chain through the chain's
    kinematics, else through the compiled tree evaluator), analytic or finite-difference
    Jacobian, with or without the rest prior."""
    ev = ctx.ev
    return ev.kernel is not None or ev.stack is not None


def _prep(ctx: Any) -> tuple[tuple, Array, Array, Array]:
    """``(model, L, P, RW)`` of the context: the goals' evaluation arrays (the chain's or the
    tree's), the limits', the parameters' and the rows' arrays, kept in the context's ``shared``
    values (every solve of the structure shares them) and made from the model-keyed tables below."""
    hit = ctx.shared.get("lm_kernel")
    if hit is None:
        hit = ctx.shared["lm_kernel"] = (_model(ctx), _limits(ctx), _params(ctx), _rows(ctx))
    return hit


def _model(ctx: Any) -> tuple:
    """``(C, jq, jr, MI, MK, SK, SB, mask, GI)``: the serial chain's arrays
    (:attr:`~ikcore.kinematics.chain.SerialChain.arrays`, made once per (model, site)) or the
    tree evaluator's (:attr:`ikcore.goals.GoalStack.kernel_model`), the other half empty — the
    evaluator's :attr:`~ikcore.solvers.evaluate.Evaluator.kernel_model`."""
    return ctx.ev.kernel_model


def _limits(ctx: Any) -> Array:
    """L (4, nq): lower, upper limits, the free mask (1 / 0) and the rest pose of the context,
    made once per model and set of limits (the context's arrays come from the model's derived
    cache)."""
    table = derived_table(ctx.problem.model, "lm_kernel_limits")
    key = (id(ctx.lo), id(ctx.hi), id(ctx.free), id(ctx.rest))
    hit = table.get(key)
    if (
        hit is None
        or hit[0] is not ctx.lo
        or hit[1] is not ctx.hi
        or hit[2] is not ctx.free
        or hit[3] is not ctx.rest
    ):
        L = np.stack([ctx.lo, ctx.hi, ctx.free.astype(float), ctx.rest]).astype(np.float64)
        if len(table) > 64:
            table.clear()
        hit = table[key] = (ctx.lo, ctx.hi, ctx.free, ctx.rest, L)
    return hit[4]


def _params(ctx: Any) -> Array:
    """P (:data:`~ikcore.compiled._lm.P_FIELDS`) of the context, made once per parameters object
    and problem structure (a small table: a drag keeps both). The LM rule's parameters —
    Sugihara or Chan & Lawrence damping, w, λ_min, μ_up, μ_down — are read here; its formulas
    exist once, in the kernel."""
    p = ctx.params
    ev = ctx.ev
    chain = ev.chain_code
    tolp, tolo = float(ev.tol[0]), float(ev.tol[1])
    rho = float(ctx.problem.rest_weight)
    key = (id(p), chain, tolp, tolo, ctx.abs_progress, ctx.limited, ev.fd, ev.fd_eps, rho)
    hit = _P_CACHE.get(key)
    if hit is not None and hit[0] is p:
        return hit[1]
    P = np.array(
        [
            tolp, tolo, p.max_target_distance, p.max_target_angle,
            1.0 if p.variant == "sugihara" else 0.0, p.error_weight, p.damping_min, p.mu_up,
            p.mu_down, p.max_step, p.stall_tol, ctx.abs_progress, p.limit_passes,
            p.stall_patience, 1.0 if ctx.limited else 0.0, chain, 1.0 if ev.fd else 0.0, ev.fd_eps,
            max(rho, 0.0), 0.0,
        ],
        dtype=np.float64,
    )  # fmt: skip
    if len(_P_CACHE) > 64:
        _P_CACHE.clear()
    assert P.shape[0] == len(_lm_fields()), "P must follow P_FIELDS"
    _P_CACHE[key] = (p, P)  # (holding p: its id is not reused while the entry lives)
    return P


_P_CACHE: dict[tuple, tuple[Any, Array]] = {}


def _lm_fields() -> tuple[str, ...]:
    from ..compiled._lm import P_FIELDS

    return P_FIELDS


def _rows(ctx: Any) -> Array:
    """RW (2, m): each row's weight √w and its residual column (2g for a length row of goal g,
    2g + 1 for an angle row), made once per problem structure
    (:attr:`~ikcore.solvers.evaluate.Evaluator.kernel_rows`)."""
    return ctx.ev.kernel_rows


def _targets(ctx: Any, rows: NDArray[np.int64] | None, B: int) -> Array:
    """TG (B or 1, G, 3, 4): ``[R_target | p_target]`` of each problem's goals
    (:meth:`~ikcore.solvers.evaluate.Evaluator.kernel_targets`)."""
    return ctx.ev.kernel_targets(rows, B)


def _call(
    ctx: Any,
    TG: Array,
    Q: Array,
    S: Array,
    ER: tuple[Array, Array, Array],
    max_it: int,
    deadline: float | None,
    once: bool,
    start: bool,
    tr: Array | None = None,
    on_chunk: Any = None,
) -> None:
    """Run the kernel until every problem stops, or the deadline passes (checked every
    :data:`CHUNK` iterations); ``on_chunk(rows)`` gets each call's trace rows. ``ER``: the
    problems' errors (B, m), Jacobians (B, m, nq) and residuals (B, 2G)."""
    model, L, P, RW = _prep(ctx)
    trace = _no_trace(Q.shape[1]) if tr is None else tr
    chunked = deadline is not None or tr is not None
    first = True
    while True:
        if once:
            stop = int(S[:, _IT].max()) + 1
        elif chunked:
            done = int(S[0, _IT]) if S.shape[0] == 1 else int(S[:, _IT].max())
            stop = done + max(1, min(CHUNK, _CHUNK_WORK // S.shape[0]))
        else:
            stop = max_it
        flags = (max_it, stop, int(once), int(start and first), trace)
        _kernel(model, TG, L, P, RW, Q, S, ER, flags)
        if on_chunk is not None:
            on_chunk(trace[: int(S[0, _TRACED])])
        first = False
        if once or (S[0, _DONE] != 0.0 if S.shape[0] == 1 else (S[:, _DONE] != 0.0).all()):
            return
        if deadline is not None and time.perf_counter() > deadline:
            return


#: columns of the kernel's state S (:data:`ikcore.compiled._lm.S_FIELDS`)
_E, _MU, _LAM, _STEP, _IT, _STALL, _DIV, _DONE, _TRACED = range(9)


def _no_trace(nq: int) -> Array:
    """The empty trace array (0, ·) of an untraced call (one per nq)."""
    t = _NO_TRACE.get(nq)
    if t is None:
        t = _NO_TRACE[nq] = np.empty((0, nq + 4))
    return t


_NO_TRACE: dict[int, Array] = {}


def _kernel(model: tuple, TG: Array, L: Array, P: Array, RW: Array, Q: Array, S: Array,
            ER: tuple[Array, Array, Array], flags: tuple) -> None:  # fmt: skip
    """One kernel call; a large batch split over threads (the kernel releases the GIL)."""
    lm = _ENTRY[0] if _ENTRY else _entry()
    E, J, R = ER
    B = Q.shape[0]
    threads = 1 if B < _THREAD_MIN else _threads()
    if threads < 2:
        lm(*model, TG, L, P, RW, Q, S, E, J, R, *flags)
        return
    cuts = np.linspace(0, B, threads + 1).astype(int).tolist()
    pool = _pool(threads)
    futs = [
        pool.submit(
            lm,
            *model,
            TG if TG.shape[0] == 1 else TG[a:b],
            L,
            P,
            RW,
            Q[a:b],
            S[a:b],
            E[a:b],
            J[a:b],
            R[a:b],
            *flags,
        )
        for a, b in itertools.pairwise(cuts)
    ]
    for f in futs:
        f.result()


def _entry() -> Any:
    """The kernel ``lm_batch``'s compiled entry point for its one signature, called without the
    dispatcher's type resolution (~4 µs of a ~10 µs call: each of its 16 arguments is typed on
    every call). Every argument is an array this module made (float64 / int64 / bool, C order:
    the signature's types), so the resolution would pick that one signature anyway. The
    dispatcher itself where numba does not expose the entry point."""
    disp = kernels().lm_batch
    fn = disp
    sigs = getattr(disp, "signatures", ())
    if len(sigs) == 1:
        fn = getattr(disp.overloads.get(sigs[0]), "entry_point", None) or disp
    _ENTRY.append(fn)
    return fn


_ENTRY: list[Any] = []


def _threads() -> int:
    """Threads a large batch is split over: ``$IKPLAY_THREADS``, else the CPUs (at most 8)."""
    n = os.environ.get("IKPLAY_THREADS")
    if n:
        return max(1, int(n))
    return _CPUS


_CPUS = max(1, min(os.cpu_count() or 1, 8))  # (os.cpu_count costs ~20 µs: asked once)


def _pool(threads: int) -> ThreadPoolExecutor:
    if not _POOL:
        _POOL.append(ThreadPoolExecutor(threads, thread_name_prefix="ikplay-lm"))
    return _POOL[0]


# -- the framework's state --------------------------------------------------------------------------


def _state(ctx: Any, B: int, nq: int) -> tuple[Array, tuple[Array, Array, Array]]:
    """Fresh S (μ = 1, λ = NaN) and (errors, Jacobians, residuals) for B problems."""
    S = np.repeat(_S0, B, axis=0) if B > 1 else _S0.copy()
    ev = ctx.ev
    return S, (np.zeros((B, ev.m)), np.zeros((B, ev.m, nq)), np.zeros((B, ev.tol.shape[0])))


_S0 = np.zeros((1, 9))
_S0[0, _MU] = 1.0
_S0[0, _LAM] = math.nan


def _work(Q: Array, S: Array, ER: tuple[Array, Array, Array], rows: Any, kicks: Any) -> IterState:
    """The framework's state of the kernel's problems (``rows`` / ``kicks`` carried over)."""
    from .jacobian import LMMemory  # (jacobian imports this module)

    E, J, R = ER
    # views of the kernel's arrays, which nothing touches again; built without the dataclass
    # __init__ (every field given: this runs for each attempt that needs a verdict)
    St = S.T
    out = object.__new__(IterState)
    out.__dict__ = {
        "q": Q, "e": E, "J": J, "E": St[_E], "res": R, "rows": rows,
        "it": St[_IT].astype(np.int64), "stall": St[_STALL].astype(np.int64), "step": St[_STEP],
        "lam": St[_LAM], "kicks": np.zeros(Q.shape[0], dtype=np.int64) if kicks is None else kicks,
        "diverged": St[_DIV] != 0.0, "memory": LMMemory(St[_MU]),
    }  # fmt: skip
    return out


def _from_work(ctx: Any, W: IterState) -> tuple[Array, Array, tuple[Array, Array, Array]]:
    """The kernel's arrays (copies) from the framework's state."""
    B, nq = W.q.shape
    S, _ = _state(ctx, B, nq)
    S[:, _E] = W.E
    S[:, _MU] = W.memory.mu  # type: ignore[attr-defined]
    S[:, _LAM] = W.lam
    S[:, _STEP] = W.step
    S[:, _IT] = W.it
    S[:, _STALL] = W.stall
    ER = (np.array(W.e, dtype=np.float64, order="C"), np.array(W.J, dtype=np.float64, order="C"),
          np.array(W.res, dtype=np.float64, order="C"))  # fmt: skip
    return np.array(W.q, dtype=np.float64, order="C"), S, ER


def _trace_width(ctx: Any) -> int:
    """Floats of one trace row: q, the residuals, step, λ, J."""
    ev = ctx.ev
    return ev.nq + ev.tol.shape[0] + 2 + ev.m * ev.nq


def _trace_rows(ctx: Any, rows: Array, tracer: list) -> None:
    """Trace rows of the kernel (q, residuals, step, λ, J) as the trace's points."""
    ev = ctx.ev
    nq, nc, m = ev.nq, ev.tol.shape[0], ev.m
    o = nq + nc
    for row in rows:
        J = row[o + 2 :].reshape(m, nq).copy()
        tracer.append(TracePoint(row[:nq].copy(), row[nq:o].copy(), float(row[o]), float(row[o + 1]), J))


# -- the three uses -----------------------------------------------------------------------------------


def solve1(
    ctx: Any, q0: Array, max_iterations: int, deadline: float | None, tracer: list | None = None
) -> tuple[Array, Array, Array, float, float, int] | IterState:
    """One attempt from q0 (nq,): ``(q, e, J, rp, ro, iterations)`` when one goal ends within
    tolerance, else the state (for the verdict, or several goals' convergence). ``tracer`` gets
    every state as a :class:`~ikcore.solvers.loop.TracePoint` (all but the last when a
    state is returned: the caller records that one after its verdict)."""
    nq = q0.shape[0]
    Q = np.array(q0, dtype=np.float64, ndmin=2)  # (1, nq), a copy
    S, ER = _state(ctx, 1, nq)
    TG = _targets(ctx, None, 1)
    tr = None if tracer is None else np.empty((CHUNK + 1, _trace_width(ctx)))
    _call(ctx, TG, Q, S, ER, max_iterations, deadline, False, True, tr,
          None if tracer is None else (lambda rows: _trace_rows(ctx, rows, tracer)))  # fmt: skip
    E, J, R = ER
    if R.shape[1] == 2 and S[0, _DIV] == 0.0:
        rp, ro = float(R[0, 0]), float(R[0, 1])
        tolp, tolo = ctx.tol2
        if rp <= tolp and ro <= tolo:
            return Q[0], E[0], J[0], rp, ro, int(S[0, _IT])
    if tracer is not None:
        tracer.pop()  # the caller records the last state after its verdict
    return _work(Q, S, ER, None, None)


def run1(
    ctx: Any, W: IterState, max_iterations: int, deadline: float | None, *, once: bool = False
) -> IterState:
    """Iterations continued from the state W (W is not modified); ``once``: exactly one of each
    problem."""
    Q, S, ER = _from_work(ctx, W)
    TG = _targets(ctx, W.rows, Q.shape[0])
    _call(ctx, TG, Q, S, ER, max_iterations, deadline, once, False)
    return _work(Q, S, ER, W.rows, W.kicks)


def run_batch(
    ctx: Any, Q0: Array, rows: NDArray[np.int64] | None, max_iterations: int, deadline: float | None
) -> IterState:
    """B problems from Q0 (B, nq) until each converges or needs a verdict: the state of all B."""
    B, nq = Q0.shape
    Q = np.array(Q0, dtype=np.float64, order="C")
    S, ER = _state(ctx, B, nq)
    TG = _targets(ctx, rows, B)
    _call(ctx, TG, Q, S, ER, max_iterations, deadline, False, True)
    return _work(Q, S, ER, rows, None)
