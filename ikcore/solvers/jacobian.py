"""Jacobian methods: transpose, SVD pseudo-inverse, damped least squares, SDLS, Levenberg–Marquardt.

Notation (per problem of a batch): ``ẽ = W^½ e`` (m,) the weighted stacked goal error,
``J̃ = W^½ J`` (m, nq), ``W`` = each goal's ``weight`` on its rows. Every method proposes a joint
step ``dq``; all of them share three safeguards (each a parameter, 0 = off):

* **target clamping** (Buss): each goal's position error is shortened to at most
  ``max_target_distance`` (m) and its orientation error to ``max_target_angle`` (rad) before the
  step is computed, so a far or unreachable target does not make the chain lunge and oscillate;
* **step clamping**: the step is scaled so that ``max |dq_k| ≤ max_step`` (rad or m);
* **joint limits inside the step** (an active set, "clamp and re-solve"): entries whose step would
  cross a limit are set to land exactly on it and removed from the free set; the method is re-solved
  for the remaining entries with the error left over, ``ẽ − J̃_fixed dq_fixed``, up to
  ``limit_passes`` times. Joints already on a limit and pushed outwards therefore stop taking the
  step instead of fighting the clip, and the other joints compensate for them in the same step;
* **rest pull**: with ``problem.rest_weight = ρ > 0`` the step gains ``(I − J̃⁺J̃) ρ (q_rest − q)``,
  a pull towards the rest pose in the null space of the goals (so it never fights them);
* **monotone steps** (``backtrack``): a step that would increase E is halved up to 6 times and
  otherwise not taken, so holding an unreachable target cannot make the chain oscillate.

Methods (Buss 2009, "Introduction to inverse kinematics with Jacobian transpose, pseudoinverse and
damped least squares methods"; Buss & Kim 2005; Sugihara 2011):

* transpose:  ``dq = α J̃ᵀẽ`` with ``α = ⟨ẽ, J̃J̃ᵀẽ⟩ / ⟨J̃J̃ᵀẽ, J̃J̃ᵀẽ⟩`` (the step that minimises the
  linearised error along ``J̃ᵀẽ``).
* pinv: ``dq = V Σ⁺ Uᵀ ẽ`` from the SVD, singular values below ``rcond · σ_max`` treated as zero.
* dls: ``dq = J̃ᵀ (J̃J̃ᵀ + λ² I)⁻¹ ẽ`` (the m×m or nq×nq form, whichever is smaller). Fixed λ, or
  adaptive (Nakamura–Hanafusa / Chiaverini): ``λ² = λ_min² + λ² · max(0, 1 − σ_min² / ε²)``, which
  damps only near a singularity (σ_min < ε) and lets the solve be exact elsewhere; optionally
  ``+ error_gain · |ẽ|²`` so the damping also grows with the (clamped) error.
* sdls: per singular triple ``(σ_i, u_i, v_i)`` the step ``σ_i⁻¹ (u_iᵀẽ) v_i`` is clamped to
  ``γ_i = min(1, N_i / M_i) γ_max`` where ``N_i = Σ_ℓ ‖u_i^ℓ‖`` and ``M_i = σ_i⁻¹ Σ_j |v_ji| ρ_j``,
  ``ρ_j = Σ_ℓ ‖J̃^ℓ_j‖`` (ℓ over the 3-row blocks: each goal's position and orientation); the sum is
  clamped to ``γ_max`` (max-abs clamping, as in Buss & Kim).
* lm: ``(J̃ᵀJ̃ + λ I) dq = J̃ᵀẽ`` with error-dependent damping — Sugihara: ``λ = μ (w E + λ_min)``,
  Chan & Lawrence: ``λ = μ w E``, ``E = ½ ẽᵀẽ`` — and the Levenberg–Marquardt rule: a step that
  does not decrease E is rejected and ``μ`` multiplied by ``mu_up``; an accepted one divides ``μ`` by
  ``mu_down`` (never below 1). Because λ shrinks with E, convergence is quadratic near a solution
  and strongly damped far away / near singularities. E in λ is that of the clamped error (so a
  target at 1e9 m is approached like one at ``max_target_distance``). LM runs, for every problem,
  in the compiled kernel (:mod:`ikcore.compiled._lm`), the one place its rule is written; the
  other methods run the batched numpy code here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, cast

import numpy as np
from numpy.typing import NDArray

from ..cache import derived_table
from . import _lmkernel
from ._soa import chol_solve_soa, damped_soa
from .base import SolverParams, param
from .evaluate import JACOBIAN_MODES
from .loop import Context, IterState, Memory, Method

__all__ = [
    "DLSParams",
    "JacobianParams",
    "JacobianTransposeParams",
    "LMParams",
    "PseudoInverseParams",
    "SDLSParams",
]

Array = NDArray[np.float64]


def _target_distance(default: float) -> Any:
    """The ``max_target_distance`` field (each method picks its own default)."""
    return param(default, min=0.0, max=100.0, help="clamp each position error to this length (m); 0 = off")


def _target_angle(default: float) -> Any:
    """The ``max_target_angle`` field (each method picks its own default)."""
    return param(
        default, min=0.0, max=math.pi, help="clamp each orientation error to this angle (rad); 0 = off"
    )


def _attempt_iterations(default: int) -> Any:
    """The ``attempt_iterations`` field (each method picks its own default)."""
    return param(
        default,
        min=0,
        max=100_000,
        integer=True,
        help="iteration budget of each random restart; 0 = the problem's",
    )


@dataclass(frozen=True)
class JacobianParams(SolverParams):
    """Parameters every Jacobian method shares (see the module docstring)."""

    jacobian: str = param(
        "analytic", choices=JACOBIAN_MODES, help="analytic Jacobian, or central finite differences"
    )
    fd_eps: float = param(1e-6, min=1e-9, max=1e-2, log=True, help="finite-difference step h (rad / m)")
    max_step: float = param(
        0.5, min=0.0, max=10.0, help="largest joint change per iteration (rad / m); 0 = off"
    )
    max_target_distance: float = _target_distance(0.0)
    max_target_angle: float = _target_angle(0.0)
    limit_passes: int = param(
        3, min=0, max=20, integer=True, help="active-set re-solves for joints that hit a limit"
    )
    stall_tol: float = param(
        1e-7, min=0.0, max=0.1, log=True, help="relative error decrease that counts as no progress"
    )
    stall_patience: int = param(
        10, min=1, max=1_000_000, integer=True, help="iterations without progress before stopping"
    )
    grad_tol: float = param(
        1e-2,
        min=0.0,
        max=0.5,
        log=True,
        help="relative projected gradient below which a stall means: unreachable",
    )
    backtrack: bool = param(
        True, help="halve a step that would increase the error (monotone: no oscillation); LM always does"
    )
    restarts: int = param(
        0, min=0, max=100_000, integer=True, help="random restarts after a failed attempt (TRAC-IK style)"
    )
    # TRAC-IK's default: a single solve that fails restarts from random configurations until a
    # time budget is spent — full-pose goals on real 7-DOF arms from home went from 18/30
    # (Panda URDF, LM) to 30/30. Only after a failed first attempt: tracking stays as fast.
    auto_restarts: bool = param(
        True, help="with restarts = 0, a failed single solve restarts until restart_budget is spent"
    )
    restart_budget: float = param(
        0.1, min=0.0, max=60.0, help="wall-time budget of a single solve's automatic restarts (s); 0 = none"
    )
    attempt_iterations: int = _attempt_iterations(30)
    seed: int = param(0, min=0, max=2**31 - 1, integer=True, help="seed of the restart generator")


@dataclass(frozen=True)
class JacobianTransposeParams(JacobianParams):
    """Jacobian transpose with Buss's optimal step size α (no extra parameter)."""

    max_step: float = param(
        0.2, min=0.0, max=10.0, help="largest joint change per iteration (rad / m); 0 = off"
    )
    max_target_distance: float = _target_distance(0.5)
    max_target_angle: float = _target_angle(0.5)


@dataclass(frozen=True)
class PseudoInverseParams(JacobianParams):
    """SVD pseudo-inverse with a relative singular-value cut-off."""

    rcond: float = param(
        1e-3, min=1e-12, max=0.5, log=True, help="singular values below rcond·σ_max are dropped"
    )
    max_target_distance: float = _target_distance(0.5)
    max_target_angle: float = _target_angle(0.5)


@dataclass(frozen=True)
class DLSParams(JacobianParams):
    """Damped least squares, fixed or singularity-adaptive λ."""

    damping: float = param(
        0.1, min=0.0, max=10.0, log=False, help="λ (m): fixed damping, or the peak adaptive damping"
    )
    adaptive: bool = param(True, help="damp only near singularities (σ_min < ε)")
    epsilon: float = param(0.1, min=1e-6, max=10.0, log=True, help="ε: singular value where damping starts")
    damping_min: float = param(1e-3, min=0.0, max=1.0, help="λ_min: damping floor of the adaptive rule")
    error_gain: float = param(
        0.0, min=0.0, max=10.0, help="adds error_gain·|e|² to λ² (damping that grows with the error)"
    )
    max_target_distance: float = _target_distance(0.5)
    max_target_angle: float = _target_angle(0.5)


@dataclass(frozen=True)
class SDLSParams(JacobianParams):
    """Selectively damped least squares (Buss & Kim 2005)."""

    gamma_max: float = param(
        math.pi / 4, min=1e-3, max=math.pi, help="γ_max: largest joint change per iteration (rad)"
    )
    max_step: float = param(0.0, min=0.0, max=10.0, help="extra step clamp (rad / m); 0 = off (γ_max rules)")


@dataclass(frozen=True)
class LMParams(JacobianParams):
    """Levenberg–Marquardt with error-dependent damping (Sugihara 2011 or Chan & Lawrence 1988)."""

    variant: str = param("sugihara", choices=("sugihara", "chan"), help="damping rule")
    error_weight: float = param(0.1, min=0.0, max=1e3, log=False, help="w in λ = μ(w·E + λ_min) (1/m² scale)")
    damping_min: float = param(
        1e-6, min=0.0, max=1.0, log=True, help="λ_min: damping floor (keeps the solve regular)"
    )
    mu_up: float = param(10.0, min=1.0, max=100.0, help="μ factor after a rejected step")
    mu_down: float = param(2.0, min=1.0, max=100.0, help="μ divisor after an accepted step")
    max_target_distance: float = _target_distance(2.0)
    max_step: float = param(
        1.0, min=0.0, max=10.0, help="largest joint change per iteration (rad / m); 0 = off"
    )
    stall_patience: int = param(
        6, min=1, max=1_000_000, integer=True, help="iterations without progress before stopping"
    )
    # two active-set re-solves: a third changed no outcome over 10,000 Panda targets; one let a
    # chain pinned on its limits creep instead of stalling (tests/ikcore/test_solver_honesty.py)
    limit_passes: int = param(
        2, min=0, max=20, integer=True, help="active-set re-solves for joints that hit a limit"
    )
    # LM converges in ~8 iterations when it will: short attempts, more of them (12 gave the most
    # solves per second over 10,000 Panda targets)
    attempt_iterations: int = _attempt_iterations(12)


# -- shared pieces --------------------------------------------------------------------------------------


def _clamp_targets(ctx: Context, W: IterState, ew: Array) -> Array:
    p = cast(JacobianParams, ctx.params)
    dmax, amax = p.max_target_distance, p.max_target_angle
    if dmax <= 0 and amax <= 0:
        return ew
    res = W.res  # (b, 2G) unweighted norms
    lim = ctx.scratch.get("clamp_lim")
    if lim is None:
        lim = np.empty(res.shape[1])
        lim[0::2] = dmax if dmax > 0 else np.inf
        lim[1::2] = amax if amax > 0 else np.inf
        ctx.scratch["clamp_lim"] = lim
    if not (res > lim).any():
        return ew
    f = np.minimum(1.0, lim / np.maximum(res, 1e-300))
    return ew * (f @ ctx.ev.residual_matrix.T)


def _clamp_step(d: Array, max_step: float) -> Array:
    if max_step <= 0:
        return d
    a = np.abs(d).max(axis=1)
    if a.max() <= max_step:
        return d
    s = np.minimum(1.0, max_step / np.maximum(a, 1e-300))
    return d * s[:, None]


try:  # the LAPACK gufunc behind np.linalg.solve, without its per-call Python checks (~5 µs)
    from numpy.linalg import _umath_linalg

    _solve1 = _umath_linalg.solve1
except (ImportError, AttributeError):  # pragma: no cover - other numpy builds
    _solve1 = None


def spd_solve(A: Array, b: Array) -> Array:
    """Solve ``A x = b`` for symmetric positive definite A (B, k, k), b (B, k) → (B, k)."""
    B, k, _ = A.shape
    if B < _SOA_MIN_BATCH or k > 8:
        if _solve1 is not None:
            return _solve1(A, b)
        return np.linalg.solve(A, b[:, :, None])[:, :, 0]
    return chol_solve_soa(A.transpose(1, 2, 0), np.ascontiguousarray(b.T)).T


_SOA_MIN_BATCH = 64


def damped_step(Jf: Array, r: Array, lam2: Array) -> Array:
    """``(JᵀJ + λ² I)⁻¹ Jᵀ r`` in the cheaper of the two equivalent forms. lam2: (b,).

    Large batches with few rows (m ≤ 8 ≤ ... the usual 3 or 6) work in struct-of-arrays layout:
    numpy's batched matmul of tiny matrices costs ~0.1 µs per product, element-wise products
    over the batch axis far less.
    """
    b, m, n = Jf.shape
    if b >= _SOA_MIN_BATCH and m <= min(n, 8):
        Jt = np.ascontiguousarray(Jf.transpose(1, 2, 0))  # (m, n, B)
        return damped_soa(Jt, np.ascontiguousarray(r.T), lam2).T
    Jt = np.swapaxes(Jf, 1, 2)
    if m <= n:
        A = Jf @ Jt
        A.reshape(b, m * m)[:, :: m + 1] += lam2[:, None]
        return (Jt @ spd_solve(A, r)[:, :, None])[:, :, 0]
    A = Jt @ Jf
    A.reshape(b, n * n)[:, :: n + 1] += lam2[:, None]
    return spd_solve(A, (Jt @ r[:, :, None])[:, :, 0])


def _active_set_step(ctx: Context, W: IterState, direction: Any, Jw: Array, ew: Array) -> tuple[Array, Array]:
    """The limit-aware step: solve, clamp violators onto their limits, re-solve for the rest.

    ``direction(Jf, r, sel)`` computes the unconstrained step for the problems ``sel`` (an index
    array, or None for all). Only the problems that hit a limit are re-solved.
    """
    p = cast(JacobianParams, ctx.params)
    q = W.q
    free_all = bool(ctx.free.all())
    d, lam = direction(Jw if free_all else Jw * ctx.free, ew, None)
    rho = ctx.problem.rest_weight
    if rho > 0:
        d = d + null_space_pull(Jw if free_all else Jw * ctx.free, rho * (ctx.rest - q))
    if not free_all:
        d = d * ctx.free
    d = _clamp_step(d, p.max_step)
    if not ctx.limited:
        return d, lam
    qn = q + d
    viol = (qn < ctx.lo) | (qn > ctx.hi)
    passes = p.limit_passes
    hit = viol.any(axis=1)
    if passes == 0 or not hit.any():
        return d, lam
    sel = np.flatnonzero(hit)
    d, lam = d.copy(), np.array(lam, dtype=float, copy=True)
    qs, Js, es = q[sel], Jw[sel], ew[sel]
    vs, ds = viol[sel], d[sel]
    free = np.broadcast_to(ctx.free, qs.shape).copy()
    fixed = np.zeros_like(qs)
    for k in range(passes):
        fixed = np.where(vs, np.minimum(np.maximum(qs + ds, ctx.lo), ctx.hi) - qs, fixed)
        free &= ~vs
        r = es - (Js @ fixed[:, :, None])[:, :, 0]
        dd, ls = direction(Js * free[:, None, :], r, sel)
        dd = _clamp_step(dd * free, p.max_step)
        ds = dd + fixed
        qn = qs + ds
        vs = free & ((qn < ctx.lo) | (qn > ctx.hi))
        if not vs.any() or k == passes - 1:
            break
    d[sel] = ds
    lam[sel] = ls
    return d, lam


def null_space_pull(Jf: Array, z: Array) -> Array:
    """``(I − J⁺J) z``: the part of the joint motion z that leaves the goals unchanged to first
    order (``J⁺`` the slightly damped pseudo-inverse ``Jᵀ(JJᵀ + 1e-9 I)⁻¹``). It carries
    ``problem.rest_weight``'s pull towards the rest pose, ``z = ρ (q_rest − q)``."""
    return z - damped_step(Jf, np.einsum("bmn,bn->bm", Jf, z), np.full(Jf.shape[0], 1e-9))


# -- methods ------------------------------------------------------------------------------------------------


class _JacobianMethod(Method):
    def direction(self, ctx: Context, W: IterState, Jf: Array, r: Array) -> tuple[Array, Array]:
        raise NotImplementedError

    def propose(self, ctx: Context, W: IterState) -> tuple[Array, Array]:
        sw = ctx.ev.sqrt_w
        ew = W.e if ctx.unit_w else W.e * sw
        Jw = W.J if ctx.unit_w else W.J * sw[:, None]
        ew = _clamp_targets(ctx, W, ew)
        return _active_set_step(ctx, W, lambda Jf, r, sel: self.direction(ctx, W, Jf, r), Jw, ew)


class TransposeMethod(_JacobianMethod):
    key: ClassVar[str] = "transpose"

    def direction(self, ctx: Context, W: IterState, Jf: Array, r: Array) -> tuple[Array, Array]:
        g = np.einsum("bmn,bm->bn", Jf, r)
        Jg = np.einsum("bmn,bn->bm", Jf, g)
        num = np.einsum("bm,bm->b", r, Jg)
        den = np.einsum("bm,bm->b", Jg, Jg)
        alpha = np.where(den > 1e-300, num / np.maximum(den, 1e-300), 0.0)
        return alpha[:, None] * g, alpha


class PinvMethod(_JacobianMethod):
    key: ClassVar[str] = "pinv"

    def direction(self, ctx: Context, W: IterState, Jf: Array, r: Array) -> tuple[Array, Array]:
        U, S, Vt = np.linalg.svd(Jf, full_matrices=False)
        cut = cast(PseudoInverseParams, ctx.params).rcond * S[:, :1]
        keep = S > np.maximum(cut, 1e-12)
        Sinv = np.where(keep, 1.0 / np.where(keep, S, 1.0), 0.0)
        c = np.einsum("bmk,bm->bk", U, r) * Sinv
        return np.einsum("bkn,bk->bn", Vt, c), np.full(Jf.shape[0], np.nan)


class DLSMethod(_JacobianMethod):
    key: ClassVar[str] = "dls"

    def propose(self, ctx: Context, W: IterState) -> tuple[Array, Array]:
        sw = ctx.ev.sqrt_w
        ew = W.e if ctx.unit_w else W.e * sw
        Jw = W.J if ctx.unit_w else W.J * sw[:, None]
        ew = _clamp_targets(ctx, W, ew)
        # error_gain damps with the iteration's clamped error |ẽ|², also in the limit re-solves
        # (whose right-hand side is only the error left over after the fixed joints)
        e2 = np.einsum("bm,bm->b", ew, ew)
        return _active_set_step(
            ctx, W, lambda Jf, r, sel: self._direction(ctx, Jf, r, e2 if sel is None else e2[sel]), Jw, ew
        )

    def direction(self, ctx: Context, W: IterState, Jf: Array, r: Array) -> tuple[Array, Array]:
        return self._direction(ctx, Jf, r, np.einsum("bm,bm->b", r, r))

    def _direction(self, ctx: Context, Jf: Array, r: Array, e2: Array) -> tuple[Array, Array]:
        p = cast(DLSParams, ctx.params)
        b, m, n = Jf.shape
        lam = p.damping
        if p.adaptive:
            A = Jf @ np.swapaxes(Jf, 1, 2) if m <= n else np.swapaxes(Jf, 1, 2) @ Jf
            # σ_min of the directions the goals can move in at all: a planar chain's position
            # goal has a row no configuration moves (the off-plane one), which is not a
            # singularity to damp (skip the structurally zero eigenvalues)
            k = min(m, n) - _structural_rank(ctx)  # (a goal nothing moves: rank 0, the last)
            smin2 = np.maximum(np.linalg.eigvalsh(A)[:, min(max(k, 0), min(m, n) - 1)], 0.0)
            eps2 = p.epsilon**2
            lam2 = p.damping_min**2 + lam**2 * np.maximum(0.0, 1.0 - smin2 / eps2)
        else:
            lam2 = np.full(b, lam * lam)
        gain = p.error_gain
        if gain > 0:
            lam2 = lam2 + gain * e2
        lam2 = np.maximum(lam2, 1e-12)
        return damped_step(Jf, r, lam2), np.sqrt(lam2)


def _structural_rank(ctx: Context) -> int:
    """The largest rank of the weighted, free-joint goal Jacobian over a few random in-limit
    configurations: the number of error directions the joints can move at all (a planar chain's
    3-D position goal: 2). Kept in the model's derived table (ikcore.cache) per goal structure and free set."""
    problem = ctx.problem
    key = (
        tuple((g.kind, g.site, g.other_site, g.axes, g.loop_pose) for g in problem.goals),
        ctx.free.tobytes(),
    )
    cache = derived_table(problem.model, "solver_structural_rank")
    rank = cache.get(key)
    if rank is None:
        model = problem.model
        Q = np.clip(model.random_q(np.random.default_rng(12345), 6), ctx.lo, ctx.hi)
        # J does not depend on the targets; a batch's evaluator needs a row of its targets each
        _, J = ctx.ev(Q, None if ctx.ev.targets is None else np.zeros(6, dtype=np.int64))
        S = np.linalg.svd(J * ctx.ev.sqrt_w[:, None] * ctx.free, compute_uv=False)
        rank = cache[key] = int((S > 1e-9 * max(float(S.max()), 1e-300)).sum(axis=1).max())
    return rank


class SDLSMethod(_JacobianMethod):
    key: ClassVar[str] = "sdls"

    def direction(self, ctx: Context, W: IterState, Jf: Array, r: Array) -> tuple[Array, Array]:
        gmax = cast(SDLSParams, ctx.params).gamma_max
        U, S, Vt = np.linalg.svd(Jf, full_matrices=False)  # U (b,m,k) S (b,k) Vt (b,k,n)
        Bm = ctx.ev.residual_matrix  # (m, 2G) blocks: each goal's position / orientation rows
        N = np.sqrt(np.einsum("bmk,ml->blk", U * U, Bm)).sum(axis=1)  # (b, k)
        rho = np.sqrt(np.einsum("bmn,ml->bln", Jf * Jf, Bm)).sum(axis=1)  # (b, n)
        ok = S > 1e-10 * np.maximum(S[:, :1], 1e-300)
        Sinv = np.where(ok, 1.0 / np.where(ok, S, 1.0), 0.0)
        M = Sinv * np.einsum("bkn,bn->bk", np.abs(Vt), rho)
        gamma = np.minimum(1.0, N / np.maximum(M, 1e-300)) * gmax
        alpha = np.einsum("bmk,bm->bk", U, r)
        phi = (Sinv * alpha)[:, :, None] * Vt  # (b, k, n)
        mx = np.abs(phi).max(axis=2)
        phi = phi * np.minimum(1.0, gamma / np.maximum(mx, 1e-300))[:, :, None]
        d = phi.sum(axis=1)
        return _clamp_step(d, gmax), gamma.min(axis=1)


@dataclass(frozen=True, eq=False)
class LMMemory(Memory):
    """Levenberg–Marquardt's memory: the damping multiplier μ (b,) (the kernel's state)."""

    mu: Array

    def take(self, keep: NDArray[np.int64]) -> LMMemory:
        return LMMemory(self.mu[keep])


class LMMethod(Method):
    """Levenberg–Marquardt, run by the compiled kernel (:mod:`ikcore.compiled._lm`, driven by
    :mod:`ikcore.solvers._lmkernel`) for every problem — one goal on a serial chain or several
    goals on a tree, the rest prior, finite differences — one problem, a batch, tracking, the
    traced run and step mode: its damping and accept / reject rule (the module docstring) is
    written once, in the kernel."""

    key: ClassVar[str] = "lm"
    rejects: ClassVar[bool] = True

    def memory(self, ctx: Context, b: int) -> LMMemory:
        return LMMemory(np.ones(b))

    def run_batch(
        self, ctx: Context, Q0: Array, rows: Any, max_iterations: int, deadline: float | None
    ) -> IterState | None:
        """The whole batch in the compiled kernel (threads over large batches)."""
        return (
            _lmkernel.run_batch(ctx, Q0, rows, max_iterations, deadline) if _lmkernel.applies(ctx) else None
        )

    def iterate1(self, ctx: Context, W: IterState) -> IterState | None:
        """Exactly one iteration of every problem of W (the viewer's step mode, a batch after a
        saddle escape) in the kernel."""
        return self.run1(ctx, W, 0, None, once=True)

    def run1(
        self,
        ctx: Context,
        W: IterState,
        max_iterations: int,
        deadline: float | None,
        *,
        once: bool = False,
    ) -> IterState | None:
        """LM iterations from the state W until it converges, stalls (``stall_patience``), runs
        out of iterations or time, or its error stops being finite; returns the new state (W is
        not modified)."""
        if not _lmkernel.applies(ctx):
            return None
        return _lmkernel.run1(ctx, W, max_iterations, deadline, once=once)

    def solve1(
        self,
        ctx: Context,
        q0: Array,
        max_iterations: int,
        deadline: float | None,
        tracer: list | None = None,
    ) -> tuple[Array, Array, Array, float, float, int] | IterState | None:
        """A whole single solve from q0 (nq,) in the kernel, without an iteration state while it
        goes well: ``(q, e, J, position residual, orientation residual, iterations)`` when one goal
        ends within tolerance, else the :class:`IterState` for the caller's verdict (stall,
        iteration cap, ...; :func:`~ikcore.solvers.iterative.check`). ``tracer``: a trace's list;
        each state gets a :class:`~ikcore.solvers.iterative.TracePoint` — all of them when the
        tuple is returned, all but the last otherwise (the caller records that one after its
        verdict)."""
        if not _lmkernel.applies(ctx):
            return None
        return _lmkernel.solve1(ctx, q0, max_iterations, deadline, tracer)
