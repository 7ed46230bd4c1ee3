"""The drivers of the compiled LM kernel (:mod:`ikcore.compiled._lm`): a solve's context as the
kernel's arrays, and the kernel's state back as the framework's states.

What is fixed per model — the serial chain's arrays, the limits / free-joint table — is prepared
once and kept in the model's derived cache (:mod:`ikcore.cache`); per call only the target, the
parameter vector and the state are built. The kernel returns q and how it stopped; a problem that
did not converge goes back to :func:`ikcore.solvers.iterative.check` as an
:class:`~ikcore.solvers.iterative.IterState`, whose verdict code is the same as for every other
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
from ..problem import GoalKind
from .iterative import IterState, TracePoint

Array = NDArray[np.float64]

__all__ = ["applies", "run1", "run_batch", "solve1"]

#: Iterations per kernel call when a deadline or a trace needs the caller in between ...
CHUNK = 64
#: ... and at most this many problem-iterations per call (~10 ms), so a large batch checks its
#: deadline as often.
_CHUNK_WORK = 8192
#: Smallest batch split over threads.
_THREAD_MIN = 256
_KIND = {GoalKind.POSITION: 0, GoalKind.ORIENTATION: 1, GoalKind.POSE: 2}
_ROWS = {GoalKind.POSITION: (0, 3), GoalKind.ORIENTATION: (3, 3), GoalKind.POSE: (0, 6)}
_POOL: list[ThreadPoolExecutor] = []


def applies(ctx: Any) -> bool:
    """The kernel serves this solve: one position / orientation / pose goal on a serial chain of
    revolute / prismatic / fixed joints, analytic Jacobian, no rest prior."""
    ev = ctx.ev
    return ev.kernel is not None and not ev.fd and ctx.problem.rest_weight <= 0 and ev.single is not None


def _prep(ctx: Any) -> tuple[tuple, Array, Array]:
    """``((C, jq, jr, kind), L, P)`` of the context: the chain's, the limits' and the parameters'
    arrays, kept in the context's ``shared`` values (every solve of the structure shares them)
    and made from the model-keyed tables below."""
    hit = ctx.shared.get("lm_kernel")
    if hit is None:
        hit = ctx.shared["lm_kernel"] = ((*_chain(ctx), _KIND[ctx.ev.kind]), _limits(ctx), _params(ctx))
    return hit


def _chain(ctx: Any) -> tuple[Array, NDArray[np.int64], NDArray[np.bool_]]:
    """The chain's arrays (:attr:`~ikcore.kinematics.chain.SerialChain.arrays`, made once per
    (model, site))."""
    return ctx.ev.kernel.arrays


def _limits(ctx: Any) -> Array:
    """L (3, nq): lower, upper limits and the free mask (1 / 0) of the context, made once per
    model and set of limits (the context's arrays come from the model's derived cache)."""
    table = derived_table(ctx.problem.model, "lm_kernel_limits")
    key = (id(ctx.lo), id(ctx.hi), id(ctx.free))
    hit = table.get(key)
    if hit is None or hit[0] is not ctx.lo or hit[1] is not ctx.hi or hit[2] is not ctx.free:
        L = np.stack([ctx.lo, ctx.hi, ctx.free.astype(float)]).astype(np.float64)
        if len(table) > 64:
            table.clear()
        hit = table[key] = (ctx.lo, ctx.hi, ctx.free, L)
    return hit[3]


def _params(ctx: Any) -> Array:
    """P (:data:`~ikcore.compiled._lm.P_FIELDS`) of the context, made once per parameters object
    and problem structure (a small table: a drag keeps both)."""
    p = ctx.params
    key = (id(p), ctx.ev.kind, ctx.tol2, float(ctx.ev.sqrt_w[0]), ctx.abs_progress, ctx.limited)
    hit = _P_CACHE.get(key)
    if hit is not None and hit[0] is p:
        return hit[1]
    from .jacobian import LMRule  # (jacobian imports this module)

    rule = LMRule.of(p)  # the one rule's parameters (its formulas are compiled in the kernel)
    r0, m = _ROWS[ctx.ev.kind]
    tolp, tolo = ctx.tol2
    P = np.array(
        [
            key[3], tolp, tolo, p.max_target_distance, p.max_target_angle,
            1.0 if rule.sugihara else 0.0, rule.error_weight, rule.damping_min, rule.mu_up,
            rule.mu_down, p.max_step, p.stall_tol, ctx.abs_progress, p.limit_passes,
            p.stall_patience, 1.0 if ctx.limited else 0.0, r0, m,
        ],
        dtype=np.float64,
    )  # fmt: skip
    if len(_P_CACHE) > 64:
        _P_CACHE.clear()
    _P_CACHE[key] = (p, P)  # (holding p: its id is not reused while the entry lives)
    return P


_P_CACHE: dict[tuple, tuple[Any, Array]] = {}


def _targets(ctx: Any, rows: NDArray[np.int64] | None, B: int) -> Array:
    """TG (B or 1, 3, 4): ``[R_target | p_target]`` of each problem's goal."""
    ev = ctx.ev
    tgt = ev._target(rows, B)
    kind = ev.kind
    if kind is GoalKind.POSE:
        return tgt[:, :3, :].copy()  # (a contiguous copy)
    TG = np.zeros((tgt.shape[0], 3, 4))
    if kind is GoalKind.POSITION:
        TG[:, :, 3] = tgt
    elif kind is GoalKind.ORIENTATION:
        TG[:, :, :3] = tgt
    return TG


def _call(
    ctx: Any,
    TG: Array,
    Q: Array,
    S: Array,
    E6: Array,
    J6: Array,
    max_it: int,
    deadline: float | None,
    once: bool,
    start: bool,
    tr: Array | None = None,
    on_chunk: Any = None,
) -> None:
    """Run the kernel until every problem stops, or the deadline passes (checked every
    :data:`CHUNK` iterations); ``on_chunk(rows)`` gets each call's trace rows."""
    model, L, P = _prep(ctx)
    trace = _no_trace(Q.shape[1]) if tr is None else tr
    chunked = deadline is not None or tr is not None
    first = True
    while True:
        if once:
            stop = int(S[0, 6]) + 1
        elif chunked:
            done = int(S[0, 6]) if S.shape[0] == 1 else int(S[:, 6].max())
            stop = done + max(1, min(CHUNK, _CHUNK_WORK // S.shape[0]))
        else:
            stop = max_it
        flags = (max_it, stop, int(once), int(start and first), trace)
        _kernel(model, TG, L, P, Q, S, E6, J6, flags)
        if on_chunk is not None:
            on_chunk(trace[: int(S[0, 10])])
        first = False
        if once or (S[0, 9] != 0.0 if S.shape[0] == 1 else (S[:, 9] != 0.0).all()):
            return
        if deadline is not None and time.perf_counter() > deadline:
            return


def _no_trace(nq: int) -> Array:
    """The empty trace array (0, 7·nq + 4) of an untraced call (one per nq)."""
    t = _NO_TRACE.get(nq)
    if t is None:
        t = _NO_TRACE[nq] = np.empty((0, 7 * nq + 4))
    return t


_NO_TRACE: dict[int, Array] = {}


def _kernel(model: tuple, TG: Array, L: Array, P: Array, Q: Array, S: Array, E6: Array, J6: Array,
            flags: tuple) -> None:  # fmt: skip
    """One kernel call; a large batch split over threads (the kernel releases the GIL)."""
    lm = _ENTRY[0] if _ENTRY else _entry()
    B = Q.shape[0]
    threads = 1 if B < _THREAD_MIN else _threads()
    if threads < 2:
        lm(*model, TG, L, P, Q, S, E6, J6, *flags)
        return
    cuts = np.linspace(0, B, threads + 1).astype(int).tolist()
    pool = _pool(threads)
    futs = [
        pool.submit(
            lm, *model, TG if TG.shape[0] == 1 else TG[a:b], L, P, Q[a:b], S[a:b], E6[a:b], J6[a:b], *flags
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


def _state(B: int, nq: int) -> tuple[Array, Array, Array]:
    """Fresh S (μ = 1, λ = NaN), E6, J6 for B problems."""
    S = np.repeat(_S0, B, axis=0) if B > 1 else _S0.copy()
    return S, np.zeros((B, 6)), np.zeros((B, 6, nq))


_S0 = np.zeros((1, 11))
_S0[0, 3] = 1.0  # μ
_S0[0, 4] = math.nan  # λ


def _work(ctx: Any, Q: Array, S: Array, E6: Array, J6: Array, rows: Any, kicks: Any) -> IterState:
    """The framework's state of the kernel's problems (``rows`` / ``kicks`` carried over)."""
    from .jacobian import LMMemory  # (jacobian imports this module)

    r0, m = _ROWS[ctx.ev.kind]
    # views of the kernel's arrays, which nothing touches again
    return IterState(
        q=Q,
        e=E6 if m == 6 else E6[:, r0 : r0 + m],
        J=J6 if m == 6 else J6[:, r0 : r0 + m],
        E=S[:, 0],
        res=S[:, 1:3],
        rows=rows,
        it=S[:, 6].astype(np.int64),
        stall=S[:, 7].astype(np.int64),
        step=S[:, 5],
        lam=S[:, 4],
        kicks=np.zeros(Q.shape[0], dtype=np.int64) if kicks is None else kicks,
        diverged=S[:, 8] != 0.0,
        memory=LMMemory(S[:, 3]),
    )


def _from_work(ctx: Any, W: IterState) -> tuple[Array, Array, Array, Array]:
    """The kernel's arrays (copies) from the framework's state."""
    r0, m = _ROWS[ctx.ev.kind]
    B, nq = W.q.shape
    S, E6, J6 = _state(B, nq)
    S[:, 0] = W.E
    S[:, 1:3] = W.res
    S[:, 3] = W.memory.mu  # type: ignore[attr-defined]
    S[:, 4] = W.lam
    S[:, 5] = W.step
    S[:, 6] = W.it
    S[:, 7] = W.stall
    E6[:, r0 : r0 + m] = W.e
    J6[:, r0 : r0 + m] = W.J
    return np.array(W.q, dtype=np.float64), S, E6, J6


def _trace_rows(ctx: Any, rows: Array, tracer: list) -> None:
    """Trace rows of the kernel (q, rp, ro, step, λ, J) as the trace's points."""
    r0, m = _ROWS[ctx.ev.kind]
    nq = ctx.ev.nq
    for row in rows:
        J = row[nq + 4 :].reshape(6, nq)[r0 : r0 + m].copy()
        tracer.append(
            TracePoint(row[:nq].copy(), row[nq : nq + 2].copy(), float(row[nq + 2]), float(row[nq + 3]), J)
        )


# -- the three uses -----------------------------------------------------------------------------------


def solve1(
    ctx: Any, q0: Array, max_iterations: int, deadline: float | None, tracer: list | None = None
) -> tuple[Array, Array, Array, float, float, int] | IterState:
    """One attempt from q0 (nq,): ``(q, e, J, rp, ro, iterations)`` when it ends within
    tolerance, else the state for the verdict. ``tracer`` gets every state as a
    :class:`~ikcore.solvers.iterative.TracePoint` (all but the last when a state is returned: the
    caller records that one after its verdict)."""
    nq = q0.shape[0]
    Q = np.array(q0, dtype=np.float64).reshape(1, nq)
    S, E6, J6 = _state(1, nq)
    TG = _targets(ctx, None, 1)
    tr = None if tracer is None else np.empty((CHUNK + 1, 7 * nq + 4))
    _call(ctx, TG, Q, S, E6, J6, max_iterations, deadline, False, True, tr,
          None if tracer is None else (lambda rows: _trace_rows(ctx, rows, tracer)))  # fmt: skip
    s = S[0].tolist()
    rp, ro = s[1], s[2]
    tolp, tolo = ctx.tol2
    if rp <= tolp and ro <= tolo and s[8] == 0.0:
        r0, m = _ROWS[ctx.ev.kind]
        # (views: Q, E6 and J6 were made for this call and nothing else holds them)
        return Q[0], E6[0, r0 : r0 + m], J6[0, r0 : r0 + m], rp, ro, int(s[6])
    if tracer is not None:
        tracer.pop()  # the caller records the last state after its verdict
    return _work(ctx, Q, S, E6, J6, None, None)


def run1(
    ctx: Any, W: IterState, max_iterations: int, deadline: float | None, *, once: bool = False
) -> IterState:
    """Iterations continued from the state W of one problem (W is not modified); ``once``:
    exactly one."""
    Q, S, E6, J6 = _from_work(ctx, W)
    TG = _targets(ctx, W.rows, 1)
    _call(ctx, TG, Q, S, E6, J6, max_iterations, deadline, once, False)
    return _work(ctx, Q, S, E6, J6, W.rows, W.kicks)


def run_batch(
    ctx: Any, Q0: Array, rows: NDArray[np.int64] | None, max_iterations: int, deadline: float | None
) -> IterState:
    """B problems from Q0 (B, nq) until each converges or needs a verdict: the state of all B."""
    B, nq = Q0.shape
    Q = np.array(Q0, dtype=np.float64, order="C")
    S, E6, J6 = _state(B, nq)
    TG = _targets(ctx, rows, B)
    _call(ctx, TG, Q, S, E6, J6, max_iterations, deadline, False, True)
    return _work(ctx, Q, S, E6, J6, rows, None)
