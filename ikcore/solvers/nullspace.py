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

from ..compiled import kernels

Array = NDArray[np.float64]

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
    Per level, with ``J̃ = J_k P``: ``G = J̃ J̃ᵀ = U diag(σ²) Uᵀ`` (eigen-decomposition of an
    m_k × m_k matrix, cheaper than an SVD of J̃); damped step ``P J̃ᵀ U diag(1/(σ² + λ²)) Uᵀ r`` (the leading P is
    1 in exact arithmetic; in floating point it keeps the increment in the null space of the
    levels above to rounding); the projector loses ``V_r V_rᵀ`` with ``V_r = J̃ᵀ U_r / σ_r`` for
    σ_r > sv_tol. Computed by the compiled kernel :func:`ikcore.compiled._nullspace.direction`
    (its one coding; this function packs the levels for it).
    """
    L = len(errors)
    lam = np.asarray(damping, dtype=float)
    lam2 = lam * lam if lam.shape == (L,) else np.full(L, float(lam.reshape(-1)[0]) ** 2)
    n = jacobians[0].shape[1] if L else (posture.shape[0] if posture is not None else 0)
    rows = np.zeros(L + 1, dtype=np.int64)
    for k, e in enumerate(errors):
        rows[k + 1] = rows[k] + e.shape[0]
    E = np.concatenate(errors) if L > 1 else (np.array(errors[0], float) if L else np.zeros(0))
    Jm = np.concatenate(jacobians) if L > 1 else (jacobians[0] if L else np.zeros((0, n)))
    dq = np.empty(n)
    clamped = np.empty(n, dtype=bool)
    ranks = np.empty(L, dtype=np.int64)
    incs = np.empty(L + 1)
    grads = np.empty(L)
    flags = np.zeros(1, dtype=np.int64)
    kernels().direction(
        _arr(E, np.float64), _arr(Jm, np.float64), rows, lam2,
        np.ones(n, dtype=bool) if free is None else _arr(free, np.bool_),
        _vector(lower, -math.inf, n), _vector(upper, math.inf, n), _vector(posture, 0.0, n),
        posture is not None, float(sv_tol) ** 2, math.inf if max_step is None else float(max_step),
        gradients is not None, dq, clamped, ranks, incs, grads, flags,
    )  # fmt: skip
    if flags[0]:  # (a pass had free entries: its increments and gradients were written)
        if increments is not None:
            increments[:] = incs.tolist()
        if gradients is not None:
            gradients[:] = grads.tolist()
    return dq, clamped, ranks.tolist()


def _arr(v: ArrayLike, dtype: type) -> NDArray:
    """``v`` as the kernel takes it: C-contiguous, writeable (numba types a read-only array as
    another signature), of ``dtype`` — itself when it already is."""
    a = np.asarray(v)
    if a.dtype == dtype and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=dtype, order="C")


def _vector(v: ArrayLike | None, fill: float, n: int) -> Array:
    """``v`` as a float (n,) array for the kernel, or ``fill`` everywhere when None."""
    return np.full(n, fill) if v is None else _arr(v, np.float64)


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
