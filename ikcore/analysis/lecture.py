"""The lecture's Jacobian slides as numbers: the 1-D section along c, the naive concatenation of
local Jacobians, and a ball joint's small-rotation Jacobian beside the exact one.

Pure numpy, no GL; everything is computed with :mod:`ikcore.kinematics` (one implementation of
FK and of the world-frame Jacobian) and :func:`ikcore.analysis.cspace.line_section`.

**The configuration-space section** (slide ``cspace-line``). At θ₀ the error is
``e = Δp = goal − p(θ₀)`` (the problem's stacked, weighted error, m and rad) and its Jacobian
``J = ∂p/∂θ`` (m × nq). A direction θ* defines the line ``θ(c) = θ₀ + c·θ*`` through
configuration space; along it ``∂p/∂c = J θ*``, so the linearisation predicts the error
``|e − c·Jθ*|``, while the true error is ``|goal − p(θ(c))|``. Two directions:

* ``"newton"`` (default): ``θ* = J⁺ Δp``, the SVD pseudo-inverse (J⁻¹ when J is square and
  invertible; singular values below ``rcond · σ_max`` treated as zero). When Δp lies in J's range,
  ``Jθ* = Δp`` and the prediction reaches 0 at c = 1 — the Newton step.
* ``"transpose"``: ``θ* = Jᵀ e`` (steepest descent of ½|e|²); the prediction is minimal at
  ``c* = eᵀJθ* / |Jθ*|²``.

The two curves touch at c = 0 with the same slope; how fast they part shows how far the
linearisation can be trusted (slide ``linearisation``).

**The naive concatenation** (slides ``naive-concat`` / ``world-jacobian``). Joint k's *local*
Jacobian is the derivative of the end-effector position with respect to its own DOF, seen from the
joint's own frame ``T_world_joint(k) = T_world_parent(k) · T_parent_joint(k)`` (the joint frame
*before* its motion, so the frame does not depend on q_k)::

    J_local[:, k] = R_kᵀ ∂p/∂q_k,      R_k = rotation of T_world_joint(k)

The world-frame Jacobian composes each column with the rotation of the frames above it,
``J[:, k] = R_k J_local[:, k]``; concatenating the local columns as they are (``J_naive =
[J_local[:, 0] … J_local[:, nq−1]]``) mixes columns written in different frames. Its column k is
wrong by ``|(R_kᵀ − I) J[:, k]|``; for a planar arm whose pins turn about y, column k is the world
column turned by −(θ₁ + … + θ_{k−1}), an error of ``2|sin(Σθ/2)|·|J[:, k]|`` (0 for the first
joint, which sits in the world frame).

**A ball joint's Jacobian** (slides ``ball-rodrigues`` / ``ball-jacobian``). A ball joint turns its
child by ``exp([r])`` (Rodrigues), r the rotation vector in the joint frame R_j (before motion).
A point p of the child (world position, joint centre o) moves as ``p = o + R_j exp([r]) d₀``; the
lecture's small-rotation form treats r as an angular velocity::

    ∂p/∂r ≈ −[p − o]× R_j                     (small rotation, exact at r = 0)
    ∂p/∂r  = −[p − o]× R_j J_l(r)             (exact; J_l the left Jacobian of SO(3))

with ``J_l(r) = I + (1 − cos|r|)/|r|² [r] + (|r| − sin|r|)/|r|³ [r]²``. They differ by
``−[p − o]× R_j (J_l(r) − I)``, which is 0 at r = 0 and grows with |r| (first order: at most about ½|r|·|p − o| for
small |r|): additive updates r ← r + Δr with the small-rotation Jacobian are only right near r = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError
from ..kinematics import Kinematics, forward_kinematics, site_jacobian, site_positions
from ..model import JointKind, Model
from ..problem import Problem
from ..spatial import skew
from ._refine import Task
from .cspace import line_section

__all__ = [
    "SECTION_METHODS",
    "BallJacobian",
    "NaiveJacobian",
    "Section",
    "ball_jacobian",
    "ball_jacobian_gap",
    "joint_frames",
    "naive_jacobian",
    "section",
    "section_direction",
]

Array = NDArray[np.float64]

#: The section's directions θ*: Newton's J⁺Δp and the Jacobian transpose Jᵀe.
SECTION_METHODS = ("newton", "transpose")
SectionMethod = Literal["newton", "transpose"]


# ------------------------------------------------------------------------------------------------
# The 1-D configuration-space section θ(c) = θ₀ + c·θ*
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Section:
    """The line ``θ(c) = θ₀ + c·θ*`` and the error along it (module docstring). ``m`` = task rows,
    ``n`` = samples."""

    method: str
    """"newton" (θ* = J⁺Δp) or "transpose" (θ* = Jᵀe)."""
    theta0: Array
    """(nq,) θ₀, where the line starts (c = 0)."""
    theta_star: Array
    """(nq,) θ*, the line's direction."""
    e: Array
    """(m,) Δp = e = goal − p(θ₀), the problem's stacked weighted error."""
    J: Array
    """(m, nq) the task Jacobian ∂p/∂θ at θ₀ (locked entries: zero columns)."""
    dp_dc: Array
    """(m,) ∂p/∂c = J θ*."""
    sigma: Array
    """(min(m, nq),) singular values of J, largest first."""
    rank: int
    """numerical rank of J used by the pseudo-inverse (σ > rcond · σ_max)."""
    c: Array
    """(n,) sample values of c."""
    q: Array
    """(n, nq) θ(c)."""
    error: Array
    """(n,) the true error |e(θ(c))| = |goal − p(θ(c))| (same norm and weights as the prediction)."""
    linear_error: Array
    """(n,) the linear prediction |e − c·Jθ*|."""
    c_linear: float
    """c minimising the prediction (1 for a Newton step whose Δp is in J's range); NaN if Jθ* = 0."""
    c_best: float
    """the sampled c with the lowest true error."""

    @property
    def gap(self) -> Array:
        """(n,) true minus predicted error: how far the linearisation is off along the line."""
        return self.error - self.linear_error


def _check_q(model: Model, q: ArrayLike, what: str) -> Array:
    arr = model.check_q(q, what)
    if arr.ndim != 1:
        raise InputError(f"{what} must be one configuration of shape ({model.nq},), got {arr.shape}")
    return arr


def section_direction(
    J: ArrayLike, e: ArrayLike, method: str = "newton", *, rcond: float = 1e-6
) -> tuple[Array, Array, int]:
    """θ* for the error ``e`` (m,) and Jacobian ``J`` (m, nq): ``"newton"`` → J⁺e (SVD, singular
    values ≤ ``rcond · σ_max`` dropped), ``"transpose"`` → Jᵀe. Returns (θ*, σ, rank)."""
    J = np.asarray(J, dtype=float)
    e = np.asarray(e, dtype=float)
    if method not in SECTION_METHODS:
        raise InputError(f"unknown section method {method!r}; valid: {', '.join(SECTION_METHODS)}")
    if not (rcond >= 0.0 and math.isfinite(rcond)):
        raise InputError(f"rcond must be a finite number >= 0, got {rcond!r}")
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    keep = s > rcond * (float(s[0]) if s.size else 0.0)
    keep &= s > 0.0
    rank = int(keep.sum())
    if method == "transpose":
        return J.T @ e, s, rank
    # J⁺ e = V Σ⁺ Uᵀ e over the kept singular values
    coef = (U[:, keep].T @ e) / s[keep]
    return Vt[keep].T @ coef, s, rank


def section(
    problem: Problem,
    q0: ArrayLike,
    method: str = "newton",
    *,
    c_range: tuple[float, float] | None = None,
    n: int = 201,
    rcond: float = 1e-6,
) -> Section:
    """The lecture's section ``θ(c) = θ₀ + c·θ*`` from ``q0`` (module docstring).

    ``method``: "newton" (θ* = J⁺Δp, the default) or "transpose" (θ* = Jᵀe); ``c_range``:
    default [0, 2·c_linear] (so [0, 2] for a Newton step), [0, 1] when that is undefined; ``n``
    samples. Raises :class:`~ikcore.errors.InputError` for a bad method, q0 or range.
    """
    model = problem.model
    q = _check_q(model, q0, "q0")
    if c_range is not None:
        lo, hi = (float(v) for v in c_range)
        if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
            raise InputError(f"c_range must be (min, max), finite, with max > min; got {c_range!r}")
    task = Task(problem)
    e, J, _, _ = task(q[None])
    e, J = e[0], J[0]
    d, s, rank = section_direction(J, e, method, rcond=rcond)
    ls = line_section(problem, q, d, c_range=c_range, n=n)
    # the true error in the prediction's own norm (stacked weighted error), so the curves meet at 0
    e_line, _, _, _ = task(ls.q)
    return Section(
        method=method,
        theta0=q.copy(),
        theta_star=d,
        e=e,
        J=J,
        dp_dc=J @ d,
        sigma=s,
        rank=rank,
        c=ls.c,
        q=ls.q,
        error=np.linalg.norm(e_line, axis=-1),
        linear_error=ls.linear_error,
        c_linear=ls.c_linear,
        c_best=float(ls.c[int(np.argmin(np.linalg.norm(e_line, axis=-1)))]),
    )


# ------------------------------------------------------------------------------------------------
# Local Jacobians concatenated naively vs the world-frame composition
# ------------------------------------------------------------------------------------------------
def joint_frames(model: Model, kin: Kinematics) -> Array:
    """(..., nb, 4, 4) every joint's frame before its motion, in world coordinates:
    ``T_world_joint(i) = T_world_parent(i) · T_parent_joint(i)`` (world for root joints)."""
    Tb = kin.T_world_body
    par = np.asarray(model.parent)
    eye = np.broadcast_to(np.eye(4), (*Tb.shape[:-3], 1, 4, 4))
    Tp = np.concatenate([eye, Tb], axis=-3)[..., par + 1, :, :]  # index 0 = the world
    return Tp @ model.T_parent_joint


@dataclass(frozen=True, eq=False)
class NaiveJacobian:
    """The world-frame position Jacobian beside the naive concatenation of local ones."""

    world: Array
    """(3, nq) ∂p/∂q in the world frame (the correct composition)."""
    naive: Array
    """(3, nq) the local columns R_kᵀ ∂p/∂q_k concatenated as they are."""
    frames: Array
    """(nq, 3, 3) R_k, the rotation of the frame each column is local to."""
    column_error: Array
    """(nq,) |naive[:, k] − world[:, k]| (m per rad, or m per m)."""

    @property
    def error(self) -> float:
        """‖J_naive − J‖_F, the whole error as one number."""
        return float(np.linalg.norm(self.naive - self.world))

    @property
    def relative_error(self) -> float:
        """‖J_naive − J‖_F / ‖J‖_F (0 when J = 0)."""
        n = float(np.linalg.norm(self.world))
        return self.error / n if n > 0.0 else 0.0

    def newton_steps(self, e: ArrayLike, rcond: float = 1e-6) -> tuple[Array, Array, Array]:
        """The Newton step for the position error ``e`` (3,) with each Jacobian, and where the
        naive one really moves the tip: ``(Δθ = J⁺e, Δθ_naive = J_naive⁺e, J·Δθ_naive)``. The
        true linear motion of the naive step ``J·Δθ_naive`` misses ``e`` (the world step's
        ``J·Δθ`` reaches it when e is in J's range)."""
        e = np.asarray(e, dtype=float).reshape(3)
        dq, _, _ = section_direction(self.world, e, "newton", rcond=rcond)
        dq_naive, _, _ = section_direction(self.naive, e, "newton", rcond=rcond)
        return dq, dq_naive, self.world @ dq_naive


def naive_jacobian(model: Model, q: ArrayLike, site: int | str) -> NaiveJacobian:
    """Local Jacobians concatenated naively against the world-frame composition, for the position
    of ``site`` at one configuration ``q`` (module docstring)."""
    qq = _check_q(model, q, "q")
    s = model.site_index(site)
    kin = forward_kinematics(model, qq)
    J = site_jacobian(model, kin, s)[:3]
    R = joint_frames(model, kin)[model.dof_joint, :3, :3]  # (nq, 3, 3)
    local = np.einsum("kji,jk->ik", R, J)  # column k: R_kᵀ J[:, k]
    return NaiveJacobian(world=J, naive=local, frames=R, column_error=np.linalg.norm(local - J, axis=0))


# ------------------------------------------------------------------------------------------------
# A ball joint: the small-rotation Jacobian −[p]× dr against the exact derivative
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class BallJacobian:
    """One ball joint's three position-Jacobian columns, small-rotation and exact."""

    joint: int
    """the joint (body) index."""
    dofs: slice
    """its three q entries (the rotation vector r)."""
    r: Array
    """(3,) the rotation vector at q (rad)."""
    lever: Array
    """(3,) p − o: the site's world position minus the joint centre (m)."""
    small: Array
    """(3, 3) −[p − o]× R_j: the lecture's small-rotation form."""
    exact: Array
    """(3, 3) −[p − o]× R_j J_l(r): the exact ∂p/∂r (the columns of ikcore's site Jacobian)."""

    @property
    def difference(self) -> Array:
        """(3, 3) small − exact."""
        return self.small - self.exact

    @property
    def error(self) -> float:
        """‖small − exact‖_F (m per rad)."""
        return float(np.linalg.norm(self.difference))

    @property
    def relative_error(self) -> float:
        """‖small − exact‖_F / ‖exact‖_F (0 when both vanish: the site at the joint centre)."""
        n = float(np.linalg.norm(self.exact))
        return self.error / n if n > 0.0 else 0.0

    @property
    def angle(self) -> float:
        """|r| (rad)."""
        return float(np.linalg.norm(self.r))


def _ball_joint(model: Model, site: int, joint: int | str | None) -> int:
    on_path = [
        b for b in range(model.nb) if model.ancestors_mask[model.site_body[site], b]
    ]  # bodies whose joint moves the site
    balls = [b for b in on_path if int(model.joint_kind[b]) == int(JointKind.BALL)]
    if joint is None:
        if not balls:
            raise InputError(
                f"site {model.site_names[site]!r} of model {model.name!r} is moved by no ball joint; "
                "choose a model with one (e.g. the ball_joint preset)"
            )
        return balls[0]
    j = model.joint_index(joint)
    if j not in balls:
        names = ", ".join(repr(model.joint_names[b]) for b in balls) or "none"
        raise InputError(
            f"joint {model.joint_names[j]!r} is not a ball joint moving site {model.site_names[site]!r}; "
            f"ball joints that do: {names}"
        )
    return j


def ball_jacobian(
    model: Model, q: ArrayLike, site: int | str, joint: int | str | None = None
) -> BallJacobian:
    """The small-rotation and the exact position Jacobian of ``site`` with respect to a ball
    joint's rotation vector (module docstring). ``joint``: a ball joint moving the site, default
    the first one from the root. Raises :class:`~ikcore.errors.InputError` when there is none."""
    qq = _check_q(model, q, "q")
    s = model.site_index(site)
    j = _ball_joint(model, s, joint)
    sl = model.joint_slice(j)
    kin = forward_kinematics(model, qq)
    p = site_positions(model, kin, [s])[0]
    o = kin.T_world_frame[j, :3, 3]
    Rj = joint_frames(model, kin)[j, :3, :3]
    lever = p - o
    exact = site_jacobian(model, kin, s)[:3, sl]
    return BallJacobian(
        joint=j, dofs=sl, r=qq[sl].copy(), lever=lever, small=-skew(lever) @ Rj, exact=exact.copy()
    )


def ball_jacobian_gap(
    model: Model,
    q: ArrayLike,
    site: int | str,
    angles: ArrayLike,
    joint: int | str | None = None,
    axis: ArrayLike | None = None,
) -> Array:
    """Relative gap ‖small − exact‖_F / ‖exact‖_F when the ball joint's rotation vector is set to
    ``angle · axis`` for each of ``angles`` (rad; the other entries of q kept): (len(angles),).

    ``axis`` (3,) defaults to the direction of the joint's r in q (or x when r = 0). Where the
    curve stays small the lecture's small-rotation Jacobian is good enough.
    """
    qq = _check_q(model, q, "q")
    s = model.site_index(site)
    j = _ball_joint(model, s, joint)
    sl = model.joint_slice(j)
    a = np.asarray(angles, dtype=float).reshape(-1)
    if not np.all(np.isfinite(a)):
        raise InputError("angles must be finite (rad)")
    if axis is None:
        r = qq[sl]
        nr = float(np.linalg.norm(r))
        u = r / nr if nr > 1e-12 else np.array([1.0, 0.0, 0.0])
    else:
        u = np.asarray(axis, dtype=float).reshape(3)
        nu = float(np.linalg.norm(u))
        if not (math.isfinite(nu) and nu > 0.0):
            raise InputError(f"axis must be a finite nonzero 3-vector, got {axis!r}")
        u = u / nu
    out = np.empty(a.shape[0])
    for i, ang in enumerate(a):
        qi = qq.copy()
        qi[sl] = ang * u
        out[i] = ball_jacobian(model, qi, s, j).relative_error
    return out
