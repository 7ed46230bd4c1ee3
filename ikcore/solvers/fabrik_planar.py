"""FABRIK on a planar chain: the chain in its plane, complex in-plane targets, the two passes.

FABRIK works on joint *positions*, not angles. On a planar chain it runs in the chain's plane (see
:func:`ikcore.solvers.analytic.planar_geometry`: revolute joints with parallel axes, which covers
the 2-link arm, the 3-link arm and the n-link planar chains), on the points ``P_0`` (joint 1) …
``P_n`` (the site), with link lengths ``l_k``. One iteration:

1. if the target is farther than ``Σ l_k`` the chain is stretched straight at it (exactly the
   closest reachable point) and the solve ends as UNREACHABLE;
2. backward pass: ``P_n ← t``, then each ``P_k ← P_{k+1} + l_k (P_k − P_{k+1}) / |P_k − P_{k+1}|``;
3. forward pass: ``P_0 ←`` base, then each link is pointed at the moved ``P_{k+1}``. The forward
   pass reads the joint angle directly (``q_k = s_k (θ_k − θ_{k−1} − (ψ_k − ψ_{k−1}))``) and, when
   limits are on, clamps it to its range before placing the next point — so the result is a real
   configuration that respects the limits (FABRIK's "limits where possible").

Zero-length links keep their current direction. A target off the plane is reached as closely as
the plane allows (and reported unmet).

Both passes run for every active problem of a batch at once (each with its own target when the
batch has per-element targets), looping over the joints only; a single solve and the step mode
are a batch of one, so :func:`~ikcore.solvers.drivers.batch_solve` gives what solving the
elements one by one gives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .loop import Context

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class _Chain:
    """The planar chain and the limits of one solve, as Python scalars for the per-joint loops."""

    lengths: tuple[float, ...]
    psi: tuple[float, ...]
    positive: tuple[bool, ...]
    """s_k = +1 (else −1); multiplying by ±1 is exact, so the sign is applied as + / −."""
    qidx: tuple[int, ...]
    total: float
    """Σ l_k, summed left to right (the stretch test)."""
    plane: Array
    """(3, 3): rows origin, ex, ey (a target's in-plane coordinates)."""
    lo: tuple[float | None, ...]
    """per chain joint: its lower limit, None when −inf (no clamp needed)."""
    hi: tuple[float | None, ...]
    free: tuple[bool, ...]


def _plane_targets(ctx: Context, ch: _Chain, rows: NDArray[np.int64] | None, b: int) -> Array:
    """(b,) complex in-plane targets ``x + i y`` of the active problems: the batch's own targets
    (``ctx.ev.targets``, followed through the shrinking batch by ``rows``) or the goal's."""
    own = rows is not None and ctx.ev.targets is not None
    key = "fabrik_targets_own" if own else "fabrik_target"
    hit = ctx.scratch.get(key)
    if hit is None:  # converted once per solve
        hit = ctx.scratch[key] = _to_plane(ch, ctx.ev.targets if own else ctx.problem.goals[0].target[None])
    return hit[rows] if own else np.broadcast_to(hit, (b,))


def _to_plane(ch: _Chain, target: Array) -> Array:
    """(k,) complex in-plane coordinates of targets (k, 3). The offset along the axis is dropped:
    a target off the plane is aimed at through its projection (and reported unmet)."""
    o, ex, ey = ch.plane
    d = np.asarray(target, dtype=float) - o
    # written out rather than ``d @ ex``: elementwise, so a row's value does not depend on k
    x = d[:, 0] * ex[0] + d[:, 1] * ex[1] + d[:, 2] * ex[2]
    y = d[:, 0] * ey[0] + d[:, 1] * ey[1] + d[:, 2] * ey[2]
    return x + 1j * y


_TWO_PI = 2.0 * math.pi
_EPS = 1e-12  # lengths and distances at or below this count as zero


def _pass1(ch: _Chain, q: list[float], t: complex) -> list[float]:
    """:func:`_pass` for one problem in Python floats and complex numbers: the same formulas,
    step by step (on a 100-link chain a batch of one spends ~3 ms per iteration in numpy calls;
    this ~0.5 ms). ``q`` (nq,) as a list, ``t`` the in-plane target; returns the new q."""
    L, psi, pos, idx = ch.lengths, ch.psi, ch.positive, ch.qidx
    n = len(L)
    th: list[float] = []
    acc = 0.0
    for k in range(n):  # absolute link angles θ_k = ψ_k + Σ_{i≤k} s_i q_i
        acc = acc + q[idx[k]] if pos[k] else acc - q[idx[k]]
        th.append(psi[k] + acc)
    U = [complex(math.cos(a), math.sin(a)) for a in th]
    far = abs(t) >= ch.total
    B: list[complex] | None = None
    if not far:
        F = [0j]
        for k in range(n):
            F.append(F[-1] + L[k] * U[k])
        B = F  # the backward pass, in place: P_n ← t, then each P_k towards P_{k+1}
        B[n] = t
        for k in range(n - 1, -1, -1):
            nxt = B[k + 1]
            if L[k] <= _EPS:
                B[k] = nxt
                continue
            d = B[k] - nxt
            r = abs(d)
            B[k] = nxt + L[k] * d / r if r > _EPS else nxt - L[k] * U[k]
    aim = math.atan2(t.imag, t.real) if far else 0.0
    keep = far and abs(t) <= _EPS  # only when Σ l_k ≈ 0: keep the directions
    out = list(q)
    c = 0j  # P_k of the new configuration
    acc = 0.0  # Σ_{i<k} s_i q'_i
    for k in range(n):
        j = idx[k]
        qj = q[j]
        if ch.free[k]:
            if far:
                ang = th[k] if keep else aim
            elif L[k] <= _EPS:
                ang = th[k]
            else:
                g = B[k + 1] - c  # type: ignore[index]
                ang = th[k] if abs(g) <= _EPS else math.atan2(g.imag, g.real)
            x = ang - psi[k] - acc - (qj if pos[k] else -qj)
            w = (x + math.pi) % _TWO_PI - math.pi  # wrap to [−π, π)
            qk = qj + w if pos[k] else qj - w
            lo, hi = ch.lo[k], ch.hi[k]
            if lo is not None and qk < lo:
                qk = lo
            if hi is not None and qk > hi:
                qk = hi
        else:
            qk = qj  # a locked joint stays
        out[j] = qk
        if k == n - 1:
            break
        acc = acc + qk if pos[k] else acc - qk
        a = psi[k] + acc
        c = c + L[k] * complex(math.cos(a), math.sin(a))
    return out


def _pass(ch: _Chain, Q: Array, T: Array) -> Array:
    """One FABRIK iteration for b problems at once: ``Q`` (b, nq) → the new configurations (b, nq).

    ``T`` (b,) targets in the plane as complex numbers ``x + i y``. Points are complex too and
    stored joint-major, ``P`` (n+1, b) (the (b, n+1, 2) point arrays, laid out so that each
    joint's row is contiguous): ``P_0 = 0``, ``P_{k+1} = P_k + l_k e^{iθ_k}`` with
    ``θ_k = ψ_k + Σ_{i≤k} s_i q_i``. Problems with ``|t| ≥ Σ l_k`` point every link at ``t``
    (stretched); the others get the backward pass (:func:`_backward`) and the forward pass
    (:func:`_forward`). Python loops run over the joints only; every operation is elementwise
    over the b problems, so a problem's result does not depend on the batch it is in.
    """
    n = len(ch.lengths)
    idx = list(ch.qidx)
    ordered = idx == list(range(n))  # q is in chain order (every chain preset): no gather / scatter
    Qc = np.ascontiguousarray(Q.T if ordered else Q[:, idx].T)  # (n, b), chain order
    S = Qc if all(ch.positive) else np.where(np.array(ch.positive)[:, None], Qc, -Qc)  # s_k q_k
    th = np.asarray(ch.psi)[:, None] + np.cumsum(S, axis=0)  # (n, b) absolute link angles
    U = np.exp(1j * th)  # e^{iθ_k}: cos θ_k + i sin θ_k
    Lc = np.asarray(ch.lengths)[:, None]
    dist = np.abs(T)
    far = dist >= ch.total
    all_far = bool(far.all())
    B = None
    if not all_far:
        F = np.zeros((n + 1, T.shape[0]), dtype=complex)
        np.cumsum(Lc * U, axis=0, out=F[1:])
        with np.errstate(divide="ignore", invalid="ignore"):  # 0 / 0 marks a degenerate link
            B = _backward(ch, F, T, U, careful=False)
            if B is None:  # coincident points somewhere: redo with the where-guarded formula
                B = _backward(ch, F, T, U, careful=True)
    Qn = _forward(ch, Qc, S, th, B, T, far, careful=False)
    if Qn is None:
        Qn = _forward(ch, Qc, S, th, B, T, far, careful=True)
    if ordered:
        return Qn.T
    out = Q.copy()
    out[:, idx] = Qn.T
    return out


def _backward(ch: _Chain, F: Array, T: Array, U: Array, *, careful: bool) -> Array | None:
    """Backward pass on the points ``F`` (n+1, b): ``P_n ← t``, then
    ``P_k ← P_{k+1} + l_k (P_k − P_{k+1}) / |P_k − P_{k+1}|``; a zero-length link puts ``P_k`` on
    ``P_{k+1}``, and where the two points coincide the link keeps its direction,
    ``P_k ← P_{k+1} − l_k e^{iθ_k}``. ``careful=False`` skips that last guard (it is rare) and
    returns None when it would have been needed."""
    L = ch.lengths
    n = len(L)
    P = F.copy()
    P[n] = T
    R = np.ones(F.shape)  # |P_k − P_{k+1}| of each link (the degeneracy check, done once)
    for k in range(n - 1, -1, -1):
        nxt = P[k + 1]
        if L[k] <= _EPS:
            P[k] = nxt
            continue
        d = P[k] - nxt
        r = np.abs(d, out=R[k])
        if careful:
            ok = r > _EPS
            P[k] = np.where(ok, nxt + L[k] * d / np.where(ok, r, 1.0), nxt - L[k] * U[k])
        else:
            P[k] = nxt + L[k] * d / r
    if not careful and bool((R <= _EPS).any()):
        return None
    return P


def _forward(
    ch: _Chain, Qc: Array, S: Array, th: Array, B: Array | None, T: Array, far: NDArray[np.bool_], *,
    careful: bool,
) -> Array | None:  # fmt: skip
    """Forward pass from the base: ``(n, b)`` new joint values, chain order.

    Link k is pointed at its goal (the backward point ``B_{k+1}`` seen from the new ``P_k``, or
    the target itself for a stretched chain); the joint angle is read from the wanted absolute
    angle φ_k as ``q_k ← q_k + s_k wrap(φ_k − ψ_k − Σ_{i<k} s_i q'_i − s_k q_k)``, clamped to the
    limits (a locked joint keeps q_k), and ``P_{k+1} = P_k + l_k e^{i(ψ_k + Σ_{i≤k} s_i q'_i)}``
    is placed from the clamped value. Where ``P_k`` coincides with the goal point (or l_k = 0)
    the link keeps its direction θ_k; ``careful=False`` skips that guard and returns None when it
    would have been needed.
    """
    L, psi, pos = ch.lengths, ch.psi, ch.positive
    n = len(L)
    any_far = B is None or bool(far.any())
    if any_far:
        aim = np.arctan2(T.imag, T.real)  # a stretched chain points every link at the target
        at_base = far & (np.abs(T) <= _EPS)  # only when Σ l_k ≈ 0: keep the directions
        if not at_base.any():
            at_base = None
    G = None if (careful or B is None) else np.ones(Qc.shape, dtype=complex)
    Qn = np.empty_like(Qc)
    c: Array | complex = 0j  # P_k of the new configuration
    acc: Array | float = 0.0  # Σ_{i<k} s_i q'_i
    for k in range(n):
        qj = Qc[k]
        if ch.free[k]:
            if B is None:
                ang = aim
            elif L[k] <= _EPS:
                ang = th[k]
            else:
                g = B[k + 1] - c
                ang = np.arctan2(g.imag, g.real)
                if careful:
                    ang = np.where(np.abs(g) <= _EPS, th[k], ang)
                else:
                    G[k] = g  # type: ignore[index]
            if any_far:
                if B is not None:
                    ang = np.where(far, aim, ang)
                if at_base is not None:
                    ang = np.where(at_base, th[k], ang)
            x = ang - psi[k] - acc - S[k]
            w = (x + math.pi) % _TWO_PI - math.pi  # wrap to [−π, π)
            qk = qj + w if pos[k] else qj - w
            lo, hi = ch.lo[k], ch.hi[k]
            if lo is not None:
                qk = np.maximum(qk, lo)
            if hi is not None:
                qk = np.minimum(qk, hi)
        else:
            qk = qj  # a locked joint stays
        Qn[k] = qk
        if k == n - 1:
            break  # the site's new position is not needed
        acc = acc + qk if pos[k] else acc - qk
        c = c + L[k] * np.exp(1j * (psi[k] + acc))
    if G is not None and bool((np.abs(G) <= _EPS).any()):
        return None
    return Qn
