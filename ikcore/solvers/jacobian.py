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
  step instead of fighting the clip, and the other joints compensate for them in the same step.

Methods (Buss 2009, "Introduction to inverse kinematics with Jacobian transpose, pseudoinverse and
damped least squares methods"; Buss & Kim 2005; Sugihara 2011):

* transpose:  ``dq = α J̃ᵀẽ`` with ``α = ⟨ẽ, J̃J̃ᵀẽ⟩ / ⟨J̃J̃ᵀẽ, J̃J̃ᵀẽ⟩`` (the step that minimises the
  linearised error along ``J̃ᵀẽ``).
* pinv: ``dq = V Σ⁺ Uᵀ ẽ`` from the SVD, singular values below ``rcond · σ_max`` treated as zero.
* dls: ``dq = J̃ᵀ (J̃J̃ᵀ + λ² I)⁻¹ ẽ`` (the m×m or nq×nq form, whichever is smaller). Fixed λ, or
  adaptive (Nakamura–Hanafusa / Chiaverini): ``λ² = λ_min² + λ² · max(0, 1 − σ_min² / ε²)``, which
  damps only near a singularity (σ_min < ε) and lets the solve be exact elsewhere.
* sdls: per singular triple ``(σ_i, u_i, v_i)`` the step ``σ_i⁻¹ (u_iᵀẽ) v_i`` is clamped to
  ``γ_i = min(1, N_i / M_i) γ_max`` where ``N_i = Σ_ℓ ‖u_i^ℓ‖`` and ``M_i = σ_i⁻¹ Σ_j |v_ji| ρ_j``,
  ``ρ_j = Σ_ℓ ‖J̃^ℓ_j‖`` (ℓ over the 3-row blocks: each goal's position and orientation); the sum is
  clamped to ``γ_max`` (max-abs clamping, as in Buss & Kim).
* lm: ``(J̃ᵀJ̃ + λ I) dq = J̃ᵀẽ`` with error-dependent damping — Sugihara: ``λ = μ (w E + λ_min)``,
  Chan & Lawrence: ``λ = μ w E``, ``E = ½ ẽᵀẽ`` — and the Levenberg–Marquardt rule: a step that
  does not decrease E is rejected and ``μ`` multiplied by ``mu_up``; an accepted one divides ``μ`` by
  ``mu_down`` (never below 1). Because λ shrinks with E, convergence is quadratic near a solution
  and strongly damped far away / near singularities. E in λ is that of the clamped error (so a
  target at 1e9 m is approached like one at ``max_target_distance``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from .base import SolverParams, param
from .evaluate import JACOBIAN_MODES
from .iterative import Context, Method

__all__ = [
    "DLSParams",
    "JacobianParams",
    "JacobianTransposeParams",
    "LMParams",
    "PseudoInverseParams",
    "SDLSParams",
]

Array = NDArray[np.float64]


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
    max_target_distance: float = param(
        0.0, min=0.0, max=100.0, help="clamp each position error to this length (m); 0 = off"
    )
    max_target_angle: float = param(
        0.0, min=0.0, max=math.pi, help="clamp each orientation error to this angle (rad); 0 = off"
    )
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
    seed: int = param(0, min=0, max=2**31 - 1, integer=True, help="seed of the restart generator")


@dataclass(frozen=True)
class JacobianTransposeParams(JacobianParams):
    """Jacobian transpose with Buss's optimal step size α (no extra parameter)."""

    max_step: float = param(
        0.2, min=0.0, max=10.0, help="largest joint change per iteration (rad / m); 0 = off"
    )
    max_target_distance: float = param(
        0.5, min=0.0, max=100.0, help="clamp each position error to this length (m); 0 = off"
    )
    max_target_angle: float = param(
        0.5, min=0.0, max=math.pi, help="clamp each orientation error to this angle (rad); 0 = off"
    )


@dataclass(frozen=True)
class PseudoInverseParams(JacobianParams):
    """SVD pseudo-inverse with a relative singular-value cut-off."""

    rcond: float = param(
        1e-3, min=1e-12, max=0.5, log=True, help="singular values below rcond·σ_max are dropped"
    )
    max_target_distance: float = param(
        0.5, min=0.0, max=100.0, help="clamp each position error to this length (m); 0 = off"
    )
    max_target_angle: float = param(
        0.5, min=0.0, max=math.pi, help="clamp each orientation error to this angle (rad); 0 = off"
    )


@dataclass(frozen=True)
class DLSParams(JacobianParams):
    """Damped least squares, fixed or singularity-adaptive λ."""

    damping: float = param(
        0.1, min=0.0, max=10.0, log=False, help="λ (m): fixed damping, or the peak adaptive damping"
    )
    adaptive: bool = param(True, help="damp only near singularities (σ_min < ε)")
    epsilon: float = param(0.1, min=1e-6, max=10.0, log=True, help="ε: singular value where damping starts")
    damping_min: float = param(1e-3, min=0.0, max=1.0, help="λ_min: damping floor of the adaptive rule")
    max_target_distance: float = param(
        0.5, min=0.0, max=100.0, help="clamp each position error to this length (m); 0 = off"
    )
    max_target_angle: float = param(
        0.5, min=0.0, max=math.pi, help="clamp each orientation error to this angle (rad); 0 = off"
    )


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
    error_weight: float = param(1.0, min=0.0, max=1e3, log=False, help="w in λ = μ(w·E + λ_min) (1/m² scale)")
    damping_min: float = param(
        1e-5, min=0.0, max=1.0, log=True, help="λ_min: damping floor (keeps the solve regular)"
    )
    mu_up: float = param(4.0, min=1.0, max=100.0, help="μ factor after a rejected step")
    mu_down: float = param(2.0, min=1.0, max=100.0, help="μ divisor after an accepted step")
    max_target_distance: float = param(
        2.0, min=0.0, max=100.0, help="clamp each position error to this length (m); 0 = off"
    )
    max_step: float = param(
        1.0, min=0.0, max=10.0, help="largest joint change per iteration (rad / m); 0 = off"
    )


# -- shared pieces --------------------------------------------------------------------------------------


def _clamp_targets(ctx: Context, W: dict[str, Any], ew: Array) -> Array:
    p = ctx.params
    dmax, amax = p.max_target_distance, p.max_target_angle  # type: ignore[attr-defined]
    if dmax <= 0 and amax <= 0:
        return ew
    res = W["res"]  # (b, 2G) unweighted norms
    lim = np.empty(res.shape[1])
    lim[0::2] = dmax if dmax > 0 else np.inf
    lim[1::2] = amax if amax > 0 else np.inf
    f = np.minimum(1.0, lim / np.maximum(res, 1e-300))
    if np.all(f >= 1.0):
        return ew
    return ew * (f @ ctx.ev.residual_matrix.T)


def _clamp_step(d: Array, max_step: float) -> Array:
    if max_step <= 0:
        return d
    a = np.abs(d).max(axis=1)
    s = np.minimum(1.0, max_step / np.maximum(a, 1e-300))
    return d * s[:, None]


def spd_solve(A: Array, b: Array) -> Array:
    """Solve ``A x = b`` for symmetric positive definite A (B, k, k), b (B, k) → (B, k).

    Small batches go to LAPACK; large ones use a Cholesky factorisation written column by column
    over the batch axis (k ≤ 8 here), ~60 element-wise numpy calls on length-B vectors instead
    of B tiny LAPACK calls — several times faster at B = 10,000.
    """
    B, k, _ = A.shape
    if B < 64 or k > 8:
        return np.linalg.solve(A, b[:, :, None])[:, :, 0]
    At = np.ascontiguousarray(A.transpose(1, 2, 0))  # (k, k, B)
    L = np.zeros_like(At)
    for j in range(k):
        s = At[j, j] - (L[j, :j] * L[j, :j]).sum(axis=0) if j else At[j, j]
        ljj = np.sqrt(np.maximum(s, 1e-300))
        L[j, j] = ljj
        if j + 1 < k:
            rest = At[j + 1 :, j]
            if j:
                rest = rest - (L[j + 1 :, :j] * L[j, :j][None]).sum(axis=1)
            L[j + 1 :, j] = rest / ljj
    bt = b.T
    y = np.empty((k, B))
    for j in range(k):
        y[j] = (bt[j] - (L[j, :j] * y[:j]).sum(axis=0)) / L[j, j] if j else bt[j] / L[j, j]
    x = np.empty((k, B))
    for j in range(k - 1, -1, -1):
        x[j] = (y[j] - (L[j + 1 :, j] * x[j + 1 :]).sum(axis=0)) / L[j, j] if j + 1 < k else y[j] / L[j, j]
    return x.T


def _damped(Jf: Array, r: Array, lam2: Array) -> Array:
    """``(JᵀJ + λ² I)⁻¹ Jᵀ r`` in the cheaper of the two equivalent forms. lam2: (b,)."""
    _b, m, n = Jf.shape
    Jt = np.swapaxes(Jf, 1, 2)
    if m <= n:
        A = Jf @ Jt
        A += lam2[:, None, None] * np.eye(m)
        return (Jt @ spd_solve(A, r)[:, :, None])[:, :, 0]
    A = Jt @ Jf
    A += lam2[:, None, None] * np.eye(n)
    return spd_solve(A, (Jt @ r[:, :, None])[:, :, 0])


def _active_set_step(
    ctx: Context, W: dict[str, Any], direction: Any, Jw: Array, ew: Array
) -> tuple[Array, Array]:
    """The limit-aware step: solve, clamp violators onto their limits, re-solve for the rest."""
    p = ctx.params
    q = W["q"]
    free_all = bool(ctx.free.all())
    d, lam = direction(Jw if free_all else Jw * ctx.free, ew)
    if not free_all:
        d = d * ctx.free
    d = _clamp_step(d, p.max_step)  # type: ignore[attr-defined]
    if not ctx.limited:
        return d, lam
    qn = q + d
    viol = (qn < ctx.lo) | (qn > ctx.hi)
    passes = p.limit_passes  # type: ignore[attr-defined]
    if passes == 0 or not viol.any():
        return d, lam
    free = np.broadcast_to(ctx.free, q.shape).copy()
    fixed = np.zeros_like(q)
    for k in range(passes):
        fixed = np.where(viol, np.clip(qn, ctx.lo, ctx.hi) - q, fixed)
        free &= ~viol
        r = ew - (Jw @ fixed[:, :, None])[:, :, 0]
        dd, lam = direction(Jw * free[:, None, :], r)
        dd = _clamp_step(dd * free, p.max_step)  # type: ignore[attr-defined]
        d = dd + fixed
        qn = q + d
        viol = free & ((qn < ctx.lo) | (qn > ctx.hi))
        if not viol.any() or k == passes - 1:
            break
    return d, lam


# -- methods ------------------------------------------------------------------------------------------------


class _JacobianMethod(Method):
    def direction(self, ctx: Context, W: dict[str, Any], Jf: Array, r: Array) -> tuple[Array, Array]:
        raise NotImplementedError

    def propose(self, ctx: Context, W: dict[str, Any]) -> tuple[Array, Array]:
        sw = ctx.ev.sqrt_w
        ew = W["e"] * sw
        Jw = W["J"] * sw[:, None]
        ew = _clamp_targets(ctx, W, ew)
        return _active_set_step(ctx, W, lambda Jf, r: self.direction(ctx, W, Jf, r), Jw, ew)


class TransposeMethod(_JacobianMethod):
    key: ClassVar[str] = "transpose"

    def direction(self, ctx: Context, W: dict[str, Any], Jf: Array, r: Array) -> tuple[Array, Array]:
        g = np.einsum("bmn,bm->bn", Jf, r)
        Jg = np.einsum("bmn,bn->bm", Jf, g)
        num = np.einsum("bm,bm->b", r, Jg)
        den = np.einsum("bm,bm->b", Jg, Jg)
        alpha = np.where(den > 1e-300, num / np.maximum(den, 1e-300), 0.0)
        return alpha[:, None] * g, alpha


class PinvMethod(_JacobianMethod):
    key: ClassVar[str] = "pinv"

    def direction(self, ctx: Context, W: dict[str, Any], Jf: Array, r: Array) -> tuple[Array, Array]:
        U, S, Vt = np.linalg.svd(Jf, full_matrices=False)
        cut = ctx.params.rcond * S[:, :1]  # type: ignore[attr-defined]
        keep = S > np.maximum(cut, 1e-12)
        Sinv = np.where(keep, 1.0 / np.where(keep, S, 1.0), 0.0)
        c = np.einsum("bmk,bm->bk", U, r) * Sinv
        return np.einsum("bkn,bk->bn", Vt, c), np.full(Jf.shape[0], np.nan)


class DLSMethod(_JacobianMethod):
    key: ClassVar[str] = "dls"

    def direction(self, ctx: Context, W: dict[str, Any], Jf: Array, r: Array) -> tuple[Array, Array]:
        p = ctx.params
        b, m, n = Jf.shape
        lam = p.damping  # type: ignore[attr-defined]
        if p.adaptive:  # type: ignore[attr-defined]
            A = Jf @ np.swapaxes(Jf, 1, 2) if m <= n else np.swapaxes(Jf, 1, 2) @ Jf
            smin2 = np.maximum(np.linalg.eigvalsh(A)[:, 0], 0.0)
            eps2 = p.epsilon**2  # type: ignore[attr-defined]
            lam2 = p.damping_min**2 + lam**2 * np.maximum(0.0, 1.0 - smin2 / eps2)  # type: ignore[attr-defined]
        else:
            lam2 = np.full(b, lam * lam)
        lam2 = np.maximum(lam2, 1e-12)
        return _damped(Jf, r, lam2), np.sqrt(lam2)


class SDLSMethod(_JacobianMethod):
    key: ClassVar[str] = "sdls"

    def direction(self, ctx: Context, W: dict[str, Any], Jf: Array, r: Array) -> tuple[Array, Array]:
        gmax = ctx.params.gamma_max  # type: ignore[attr-defined]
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


class LMMethod(_JacobianMethod):
    key: ClassVar[str] = "lm"
    rejects: ClassVar[bool] = True

    def init_memory(self, ctx: Context, W: dict[str, Any]) -> None:
        W["mu"] = np.ones(W["q"].shape[0])

    def propose(self, ctx: Context, W: dict[str, Any]) -> tuple[Array, Array]:
        sw = ctx.ev.sqrt_w
        ew = _clamp_targets(ctx, W, W["e"] * sw)
        Jw = W["J"] * sw[:, None]
        # the damping follows the (clamped) error the step aims at, so a target at 1e9 m does
        # not freeze the arm with λ ~ 1e18
        Ec = 0.5 * np.einsum("bi,bi->b", ew, ew)
        return _active_set_step(ctx, W, lambda Jf, r: self._direction(ctx, W, Jf, r, Ec), Jw, ew)

    def _direction(
        self, ctx: Context, W: dict[str, Any], Jf: Array, r: Array, E: Array
    ) -> tuple[Array, Array]:
        p = ctx.params
        if p.variant == "sugihara":  # type: ignore[attr-defined]
            lam = W["mu"] * (p.error_weight * E + p.damping_min)  # type: ignore[attr-defined]
        else:
            lam = W["mu"] * p.error_weight * E + 1e-12  # type: ignore[attr-defined]
        lam = np.maximum(lam, 1e-12)
        return _damped(Jf, r, lam), lam

    def after(self, ctx: Context, W: dict[str, Any], accepted: NDArray[np.bool_]) -> None:
        p = ctx.params
        mu = W["mu"]
        W["mu"] = np.where(
            accepted,
            np.maximum(mu / p.mu_down, 1.0),  # type: ignore[attr-defined]
            np.minimum(mu * p.mu_up, 1e12),  # type: ignore[attr-defined]
        )
