"""The null-space maths of strict task priorities, in matrix terms (no goals, no models).

:func:`prioritized_direction` is one damped, strictly prioritized step — the recursive
null-space projection of Siciliano & Slotine 1991 / Baerlocher & Boulic 2004: with ``n`` free
joint entries, ``P_{-1} = I`` and ``dq = 0``, for each level k (rows ``e_k``, Jacobian ``J_k``)::

    J̃_k = J_k P_{k−1}                                     (the part level k can still move)
    dq  ← dq + J̃_kᵀ (J̃_k J̃_kᵀ + λ_k² I)⁻¹ (e_k − J_k dq)   (damped pseudo-inverse, per level)
    P_k = P_{k−1} − V_r V_rᵀ                              (V_r: right singular vectors of J̃_k
                                                           with σ > sv_tol)

with a clamping loop for box bounds on the step and a ``|dq|_∞`` budget spent in priority order.
:func:`level_projectors` is the same chain of projectors on its own, from SVDs (what each level
may still move and the rank it uses: the diagnosis of an answer and the viewer's level table).
The multi-goal solver (:mod:`ikcore.solvers.prioritized`) drives it with levels built from the
common goal evaluator; the spline optimiser (:mod:`ikcore.trajectory`) uses it too.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

try:  # the gufunc behind np.linalg.eigh (see _eigh)
    from numpy.linalg._umath_linalg import eigh_lo as _EIGH_LO
except ImportError:  # pragma: no cover - another numpy layout: the public wrapper

    def _EIGH_LO(G: Array, signature: str = "") -> tuple[Array, Array]:
        return np.linalg.eigh(G)


__all__ = ["level_projectors", "prioritized_direction"]


def prioritized_direction(
    errors: Sequence[Array],
    jacobians: Sequence[Array],
    damping: ArrayLike,
    *,
    free: NDArray[np.bool_] | None = None,
    lower: Array | None = None,
    upper: Array | None = None,
    posture: Array | None = None,
    sv_tol: float = 1e-6,
    max_step: float | None = None,
    increments: list[float] | None = None,
    gradients: list[float] | None = None,
) -> tuple[Array, NDArray[np.bool_], list[int]]:
    """One strictly prioritized, damped step with a clamping loop for box bounds on the step.

    ``errors[k]`` (m_k,) and ``jacobians[k]`` (m_k, n) are level k's (already weighted) rows,
    level 0 highest; ``damping`` (L,) the λ of each level. ``free`` (n,) marks the entries that may
    move (default all); ``lower`` ≤ dq ≤ ``upper`` (n,) bound the step (they must contain 0;
    default unbounded). ``posture`` (n,) is the lowest-level task, projected onto the null space of
    all levels. Returns ``(dq, clamped, ranks)``: the step (n,), which entries were clamped onto a
    bound, and the rank each level used (σ > sv_tol). When ``increments`` is a list it receives
    ``|δ_k|_∞`` of every level's increment (and the posture task's last), for the caller's
    trust-region bookkeeping. When ``gradients`` is a list it receives, per level, the relative
    size of the level's own gradient in the motion left to it, ``|J̃_kᵀ r_k| / (‖J̃_k‖_F |r_k|)``
    (r_k: the level's rows minus what the levels above already did; clamped entries excluded;
    ``inf`` for a level the step budget cut off): ≈ 0 means level k is at a stationary point of
    its own error within the null space of the levels above (the caller's "settled" test).

    ``max_step`` (optional) is a budget on ``|dq|_∞`` spent in priority order: when level k's
    increment would exceed it, that increment is shortened to fit and the levels below k (and the
    posture task) get nothing this iteration — a big lower-level step can never throttle a higher
    level's progress, as uniformly scaling the whole step would.

    Guarantee (when nothing is clamped or budget-limited): ``J_k dq`` does not depend on any level
    below k.
    Per level, with ``J̃ = J_k P``: ``G = J̃ J̃ᵀ = U diag(σ²) Uᵀ`` (eigh of an m_k × m_k matrix,
    cheaper than an SVD of J̃); damped step ``P J̃ᵀ U diag(1/(σ² + λ²)) Uᵀ r`` (the leading P is
    1 in exact arithmetic; in floating point it keeps the increment in the null space of the
    levels above to rounding); the projector loses ``V_r V_rᵀ`` with ``V_r = J̃ᵀ U_r / σ_r`` for
    σ_r > sv_tol.
    """
    L = len(errors)
    lam = np.asarray(damping, dtype=float)
    lam2 = lam * lam if lam.shape == (L,) else np.broadcast_to(lam, (L,)) ** 2
    n = jacobians[0].shape[1] if L else (posture.shape[0] if posture is not None else 0)
    free = np.ones(n, dtype=bool) if free is None else np.asarray(free, dtype=bool)
    clamped = np.zeros(n, dtype=bool)
    dq_fixed = np.zeros(n)
    ranks: list[int] = [0] * L
    dq = dq_fixed
    any_fixed = False
    sv2 = sv_tol * sv_tol
    for _ in range(n + 1):
        use = free & ~clamped
        cols = None if use.all() else np.flatnonzero(use)
        na = n if cols is None else cols.size
        dq = dq_fixed.copy()
        if na:
            x = np.zeros(na)
            P: Array | None = None  # None = identity (reduced coordinates)
            exhausted = False
            incs = [0.0] * (L + 1)
            grads = [math.inf] * L
            for k in range(L):
                J = jacobians[k]
                Ja = J if cols is None else J[:, cols]
                r = errors[k] - J @ dq_fixed if any_fixed else errors[k]
                if k:
                    r = r - Ja @ x
                Jt = Ja if P is None else Ja @ P
                w, U = _eigh(Jt @ Jt.T)
                np.maximum(w, 0.0, out=w)
                JtU = Jt.T @ U
                Utr = U.T @ r
                if gradients is not None:  # |J̃ᵀ r| = |diag(σ) Uᵀ r| (J̃ᵀ U has orthogonal columns)
                    gn = math.sqrt(float(w @ (Utr * Utr)))
                    sc = math.sqrt(float(w.sum())) * math.sqrt(float(r @ r))
                    grads[k] = gn / sc if sc > 0 else 0.0
                delta = JtU @ (Utr / (w + lam2[k]))
                if P is not None:
                    # back into the null space of the levels above: a weak direction (σ ~ λ)
                    # gains up to 1/(2λ), and the rounding error of its vector with it (without
                    # this, up to 1e-3 of a higher level's task-space step leaked on random
                    # trees; with it ≤ 3e-13)
                    delta = P @ delta
                inc = 0.0 if increments is None or not delta.size else float(np.abs(delta).max())
                xd = x + delta
                if max_step is not None and float(np.abs(xd).max()) > max_step:
                    alpha = _budget(x, delta, max_step)
                    if alpha < 1.0:
                        x = x + alpha * delta
                        incs[k] = alpha * inc
                        exhausted = True
                        break
                incs[k] = inc
                x = xd
                keep = w > sv2
                nk = int(np.count_nonzero(keep))
                ranks[k] = nk
                if nk and (k < L - 1 or posture is not None):  # (the last projector is unused)
                    Vr = JtU / np.sqrt(w) if nk == w.size else JtU[:, keep] / np.sqrt(w[keep])
                    P = (np.eye(na) if P is None else P) - Vr @ Vr.T
            if posture is not None and not exhausted:
                z = posture if cols is None else posture[cols]
                delta = z if P is None else P @ z
                xd = x + delta
                if max_step is not None and float(np.abs(xd).max()) > max_step:
                    delta = _budget(x, delta, max_step) * delta
                    xd = x + delta
                if increments is not None:
                    incs[L] = float(np.abs(delta).max()) if delta.size else 0.0
                x = xd
            if increments is not None:
                increments[:] = incs
            if gradients is not None:
                gradients[:] = grads
            if cols is None:
                dq = dq + x
            else:
                dq[cols] += x
        if lower is None and upper is None:
            break
        if lower is not None:
            viol = dq < lower - 1e-12
            if upper is not None:
                viol |= dq > upper + 1e-12
        else:
            viol = dq > upper + 1e-12
        viol &= ~clamped
        if not viol.any():
            break
        clamped |= viol
        any_fixed = True
        lo = -np.inf if lower is None else lower
        hi = np.inf if upper is None else upper
        dq_fixed[viol] = np.clip(dq, lo, hi)[viol]
    return dq, clamped, ranks


def level_projectors(jacobians: Sequence[Array], sv_tol: float) -> tuple[list[Array], list[int]]:
    """The projector each level sees and the rank it uses, level 0 highest.

    ``jacobians[k]`` (m_k, n) are level k's (weighted) rows. With ``P_{-1} = I`` (n × n): the SVD
    ``J_k P_{k−1} = U Σ Vᵀ``, ``V_r`` the right singular vectors with σ > ``sv_tol``, and
    ``P_k = P_{k−1} − V_r V_rᵀ``. Returns ``(projectors, ranks)``: ``projectors[k]`` is
    ``P_{k−1}`` (n, n), the motion the levels above leave level k, and ``ranks[k]`` the number of
    directions level k takes from it (so ``n − Σ_{j≤k} ranks[j]`` are left below it). The
    projectors of :func:`prioritized_direction`, from the SVD (its step takes them from an eigh
    of ``J̃J̃ᵀ``, with ``σ² > sv_tol²``), for callers that want the projectors themselves."""
    n = jacobians[0].shape[1] if jacobians else 0
    P = np.eye(n)
    projectors: list[Array] = []
    ranks: list[int] = []
    for J in jacobians:
        projectors.append(P.copy())
        _, s, Vt = np.linalg.svd(J @ P, full_matrices=False)
        Vr = Vt[s > sv_tol]
        P = P - Vr.T @ Vr
        ranks.append(int(Vr.shape[0]))
    return projectors, ranks


def _eigh(G: Array) -> tuple[Array, Array]:
    """``np.linalg.eigh(G)`` of one real symmetric matrix (lower triangle), without the wrapper's
    checks (the same LAPACK call: identical values; about half the cost at 12 × 12)."""
    return _EIGH_LO(G, signature="d->dd")


def _budget(x: Array, delta: Array, limit: float) -> float:
    """Largest α ∈ [0, 1] with ``|x + α δ|_∞ ≤ limit`` (given ``|x|_∞ ≤ limit``)."""
    if not x.size or float(np.abs(x + delta).max()) <= limit:
        return 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(delta > 0, (limit - x) / delta, np.where(delta < 0, (-limit - x) / delta, np.inf))
    return float(np.clip(np.min(a), 0.0, 1.0))
