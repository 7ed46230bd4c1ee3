"""Cyclic coordinate descent: one joint at a time, each moved to its exact optimum.

One iteration is one sweep over the joints that move a goal site, from the tip towards the root
(so each joint's frame is still valid when it is visited: only outboard joints moved before it).
With goal sites at ``p_g`` (targets ``t_g``, weights ``w_g``) and, for pose / orientation goals,
site axes ``u_gc`` (target axes ``v_gc``, c = x, y, z, weighted by ``w_g · orientation_weight`` m²):

* **pin** (revolute, axis a through o): with ``r = p − o``, ``s = t − o`` and ``⊥`` the part
  perpendicular to a, rotating by θ changes the objective by ``k1 cos θ + k2 sin θ`` where
  ``k1 = Σ w r⊥·s⊥ + Σ w' u⊥·v⊥`` and ``k2 = a · (Σ w r×s + Σ w' u×v)``; the exact optimum is
  ``θ* = atan2(k2, k1)``. The change is restricted to ``[−max_joint_step, max_joint_step]`` and the
  limits; the objective is unimodal on the circle, so the best allowed change is θ* if allowed,
  else the end of the allowed interval with the larger objective (exact, and without flipping
  from one limit to the other across the gap of a nearly full-turn joint).
* **prism** (prismatic, axis a): ``d* = Σ w a·(t − p) / Σ w`` (least squares along the axis),
  clipped to the limits; orientation is unaffected.
* **ball**: the rotation Δ that best maps the current vectors ``{r_g, u_gc}`` onto ``{s_g, v_gc}``
  (Wahba's problem, solved by SVD; for a single position goal the minimal rotation taking r to s),
  composed correctly with the joint's own rotation: ``exp(q') = R_wjᵀ Δ R_wj exp(q)``, then
  clipped to the limits per rotation-vector entry. Free joints are left alone.

A sweep is vectorised over the problems of a batch: the loops run over joints and goals only,
every quantity above is an array with a leading batch axis (each problem with its own target when
the batch carries per-element targets), so a single solve and the step mode (a batch of one) run
the very same code as :func:`ikcore.solvers.drivers.batch_solve`.

CCD is simple and never singular but converges linearly and tends to curl chains; the viewer shows
it sweep by sweep.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from ..compiled import lazy_kernels
from ..kinematics import forward_kinematics, site_transforms
from ..model import JointKind
from ..problem import GoalKind
from ..spatial import exp_so3, log_so3
from .base import SolverParams, param
from .loop import Context, IterState, Method

__all__ = ["CCDMethod", "CCDParams"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class CCDParams(SolverParams):
    """Cyclic coordinate descent."""

    orientation_weight: float = param(
        0.1, min=0.0, max=100.0, help="weight (m²) of orientation against position in each joint's optimum"
    )
    max_joint_step: float = param(
        1.0, min=0.01, max=math.pi, help="largest change of one joint per sweep (rad / m)"
    )
    stall_tol: float = param(1e-7, min=0.0, max=0.1, log=True, help="relative decrease that counts as none")
    stall_patience: int = param(
        10, min=1, max=1_000_000, integer=True, help="sweeps without progress before stopping"
    )
    grad_tol: float = param(
        1e-2, min=0.0, max=0.5, log=True, help="relative gradient below which a stall means: unreachable"
    )
    # a sweep costs O(joints) array operations whatever the number of goals, but on the humanoid
    # it is still ~10–40 ms, and 200 sweeps that do not converge took seconds (14.7 s with 201
    # goals before the sweep was vectorised over goals): bound a solve, so a frame cannot freeze
    time_budget: float = param(
        1.0, min=0.0, max=600.0, help="wall-time budget of one solve (s); 0 = none; ends TIME_BUDGET"
    )


def _einsum_dot(x: Array, y: Array) -> Array:
    """Dot product over the last axis, broadcasting the leading ones."""
    return np.einsum("...i,...i->...", x, y)


#: Dot product over the last axis, broadcasting: (..., 3), (..., 3) → (...). ``np.vecdot`` (numpy ≥ 2)
#: is one cheap ufunc call, which matters for a batch of one; numpy 1.26 uses einsum.
_dot = getattr(np, "vecdot", _einsum_dot)

_I1 = np.array([1, 2, 0])
_I2 = np.array([2, 0, 1])


def _cross(x: Array, y: Array) -> Array:
    """Cross product over the last axis, broadcasting (fewer numpy calls than ``np.cross``)."""
    return x[..., _I1] * y[..., _I2] - x[..., _I2] * y[..., _I1]


class CCDMethod(Method):
    """One CCD sweep per iteration, vectorised over the batch (see the module docstring).

    A batch of one (a single solve, the step mode) runs the very same array code as a batch of B.
    """

    key: ClassVar[str] = "ccd"

    def propose(self, ctx: Context, W: IterState) -> tuple[Array, Array]:
        Q = W.q
        return _sweep(ctx, Q, W.rows) - Q, np.full(Q.shape[0], np.nan)


def _sweep(ctx: Context, Q: Array, rows: NDArray[np.int64] | None) -> Array:
    """One sweep, tip to root, for every problem of a batch: Q (b, nq) → the new Q (b, nq).

    Per goal g the site position ``P[g]`` (b, 3) and axes ``U[g]`` (b, 3, 3) — *rows* u_x, u_y, u_z,
    i.e. the site rotation transposed — are moved along with each joint, so the joint frames
    ``Fr`` (b, nb, 4, 4) of one forward-kinematics pass stay valid (a joint's frame depends only on
    inboard joints, which are visited later). A pin joint rotates vectors by Rodrigues' formula
    ``v' = v cos θ + (a × v) sin θ + a (a·v)(1 − cos θ)``; it also gives the objective's
    coefficients without forming r⊥, s⊥: ``r⊥·s⊥ = r·s − (a·r)(a·s)``, ``a·(r×s) = (a×r)·s``.
    """
    problem = ctx.problem
    model = problem.model
    p: CCDParams = ctx.params  # type: ignore[assignment]
    b = Q.shape[0]
    q = Q.copy()
    kin = forward_kinematics(model, Q)
    Fr = kin.T_world_frame  # (b, nb, 4, 4) joint frames after their motion
    sites = [model.site_index(g.site) for g in problem.goals]  # type: ignore[arg-type]
    T = site_transforms(model, kin, sites)  # (b, G, 4, 4)
    # per goal: weights and what it reads (None: not used); targets are (b, ...) with per-element
    # targets, else (1, ...) broadcast over the batch. Per-element targets exist only for a single
    # goal (the Evaluator enforces it).
    per_row = ctx.ev.targets is not None and rows is not None
    # every goal's site position / axes stacked on one goal axis (position goals: Pp (b, Gp, 3);
    # orientation goals: Uo (b, Go, 3, 3)), so a joint's optimum is a few array operations over
    # the goals it moves, whatever their number (a loop over 201 goals took 14.7 s per solve)
    ip_of: list[int] = []
    io_of: list[int] = []
    Pl, tpl, wpl, Ul, tUl, wol = [], [], [], [], [], []
    for gi, g in enumerate(problem.goals):
        t = ctx.ev.targets[rows] if per_row else np.asarray(g.target, dtype=float)[None]  # type: ignore[index]
        if g.kind is not GoalKind.ORIENTATION and g.weight > 0:
            ip_of.append(gi)
            Pl.append(T[:, gi, :3, 3])
            tpl.append(t if g.kind is GoalKind.POSITION else t[:, :3, 3])
            wpl.append(g.weight)
        if g.kind is not GoalKind.POSITION and g.weight * p.orientation_weight > 0:
            io_of.append(gi)
            Ul.append(np.swapaxes(T[:, gi, :3, :3], 1, 2))
            tUl.append(np.swapaxes(t if g.kind is GoalKind.ORIENTATION else t[:, :3, :3], 1, 2))
            wol.append(g.weight * p.orientation_weight)
    Pp = np.stack(Pl, axis=1) if Pl else np.zeros((b, 0, 3))
    tpp = np.stack([np.broadcast_to(x, (b, 3)) for x in tpl], axis=1) if tpl else np.zeros((b, 0, 3))
    wpp = np.array(wpl, dtype=float)
    Uo = np.stack(Ul, axis=1) if Ul else np.zeros((b, 0, 3, 3))
    tUo = np.stack([np.broadcast_to(x, (b, 3, 3)) for x in tUl], axis=1) if tUl else np.zeros((b, 0, 3, 3))
    wo = np.array(wol, dtype=float)
    anc = model.ancestors_mask[model.site_body[sites]]  # (G, nb): joint j moves goal g's site
    movesP = [np.flatnonzero(anc[ip_of, j]) if ip_of else np.zeros(0, np.int64) for j in range(model.nb)]
    movesO = [np.flatnonzero(anc[io_of, j]) if io_of else np.zeros(0, np.int64) for j in range(model.nb)]
    kinds = model.joint_kind.tolist()
    starts = model.q_start.tolist()
    lo, hi = ctx.lo, ctx.hi
    step = p.max_joint_step
    for j in range(model.nb - 1, -1, -1):
        ip, io = movesP[j], movesO[j]
        kind, s0 = kinds[j], starts[j]
        if (
            (not ip.size and not io.size)
            or kind == JointKind.FIXED
            or kind == JointKind.FREE
            or not ctx.free[s0]
        ):
            continue
        a = Fr[:, j, :3, 2]  # (b, 3) axis
        o = Fr[:, j, :3, 3]  # (b, 3) centre
        a2, o2 = a[:, None, :], o[:, None, :]
        if kind == JointKind.REVOLUTE:
            a4 = a[:, None, None, :]
            k1: Any = 0.0
            k2: Any = 0.0
            scale: Any = 0.0
            if ip.size:
                w = wpp[ip]
                r = Pp[:, ip] - o2  # (b, k, 3)
                sv = tpp[:, ip] - o2
                ra, axr = _dot(r, a2), _cross(a2, r)
                k1 = k1 + (w * (_dot(r, sv) - ra * _dot(sv, a2))).sum(axis=1)
                k2 = k2 + (w * _dot(axr, sv)).sum(axis=1)
                scale = scale + (w * np.sqrt(_dot(r, r) * _dot(sv, sv))).sum(axis=1)
            if io.size:
                w = wo[io]
                Ug = Uo[:, io]  # (b, k, 3, 3) rows: site axes
                V = tUo[:, io]  # rows: target axes
                ua, axu = _dot(Ug, a4), _cross(a4, Ug)  # (b, k, 3), (b, k, 3, 3)
                k1 = k1 + (w * (_dot(Ug, V).sum(axis=2) - _dot(ua, _dot(V, a4)))).sum(axis=1)
                k2 = k2 + (w * _dot(axu, V).sum(axis=2)).sum(axis=1)
                scale = scale + 3.0 * float(w.sum())
            # the best gain is hypot(k1, k2) − k1; skip joints that cannot help measurably
            # (a site on the joint's axis, a flat direction), so nothing drifts
            act = np.hypot(k1, k2) - k1 > 1e-12 * scale + 1e-300
            if not act.any():
                continue
            every = bool(act.all())
            qj = q[:, s0]
            a_lo = np.maximum(-step, lo[s0] - qj)
            a_hi = np.minimum(step, hi[s0] - qj)
            # the one coding of the pin rule (FABRIK's too): ikcore.compiled._rotations._pin_angle
            th = np.empty(b)
            lazy_kernels("_rotations").pin_angles(
                np.ascontiguousarray(k1, dtype=float), np.ascontiguousarray(k2, dtype=float), a_lo, a_hi, th
            )
            if not every:
                th = np.where(act, th, 0.0)
            q[:, s0] = qj + th
            c, sn = np.cos(th), np.sin(th)
            c1 = 1.0 - c
            if ip.size:
                Pn = o2 + (
                    r * c[:, None, None] + axr * sn[:, None, None] + a2 * (ra * c1[:, None])[:, :, None]
                )
                # problems whose joint stays put keep their sites bit for bit
                Pp[:, ip] = Pn if every else np.where(act[:, None, None], Pn, Pp[:, ip])
            if io.size:
                c4 = c[:, None, None, None]
                Un = Ug * c4 + axu * sn[:, None, None, None] + a4 * (ua * c1[:, None, None])[..., None]
                Uo[:, io] = Un if every else np.where(act[:, None, None, None], Un, Ug)
        elif kind == JointKind.PRISMATIC:
            if not ip.size:
                continue  # orientation is unaffected
            w = wpp[ip]
            d = (w * _dot(a2, tpp[:, ip] - Pp[:, ip])).sum(axis=1) / float(w.sum())
            d = np.minimum(np.maximum(d, -step), step)
            qj = q[:, s0]
            d = np.minimum(np.maximum(qj + d, lo[s0]), hi[s0]) - qj
            q[:, s0] = qj + d
            Pp[:, ip] = Pp[:, ip] + d[:, None, None] * a2
        elif kind == JointKind.BALL:
            X = np.concatenate([Pp[:, ip] - o2, Uo[:, io].reshape(b, -1, 3)], axis=1)
            Y = np.concatenate([tpp[:, ip] - o2, tUo[:, io].reshape(b, -1, 3)], axis=1)
            wv = np.concatenate([wpp[ip], np.repeat(wo[io], 3)])
            Rd = _best_rotation(X, Y, wv)
            r = q[:, s0 : s0 + 3]
            Rwj = Fr[:, j, :3, :3] @ exp_so3(-r)
            RwjT = np.swapaxes(Rwj, 1, 2)
            M = RwjT @ Rd @ Rwj @ exp_so3(r)
            rn = np.clip(log_so3(M), lo[s0 : s0 + 3], hi[s0 : s0 + 3])
            # the rotation actually applied (after clipping), to move the sites consistently
            Rd = Rwj @ exp_so3(rn) @ exp_so3(-r) @ RwjT
            q[:, s0 : s0 + 3] = rn
            if ip.size:
                Pp[:, ip] = o2 + np.einsum("bij,bkj->bki", Rd, Pp[:, ip] - o2)
            if io.size:
                Uo[:, io] = Uo[:, io] @ np.swapaxes(Rd, 1, 2)[:, None]  # rows: u' = Rd u
    return q


def _best_rotation(X: Array, Y: Array, w: Array) -> Array:
    """Per problem, the rotation R maximising Σ_k w_k y_k·(R x_k) (Wahba); X, Y (b, n, 3), w (n,).

    For a single pair (n = 1) the minimal rotation taking x to y (about x × y; a half turn about
    an axis ⊥ x when y is opposite; the identity for a zero vector): the compiled
    :func:`ikcore.compiled._rotations.minimal_rotations`, FABRIK's rule too. Otherwise the SVD solution
    ``R = U diag(1, 1, det(U Vᵀ)) Vᵀ`` of ``H = Σ w y xᵀ = U S Vᵀ``. Returns (b, 3, 3).
    """
    b = X.shape[0]
    if X.shape[1] == 1:  # the one coding: ikcore.compiled._rotations._minimal_rotation
        x, y = X[:, 0], Y[:, 0]
        # a site within 1e-12 m of the ball's centre (or its target there) has no direction:
        # zeroed, so that the rule keeps the joint (its own threshold is relative to |x| and |y|,
        # and would turn the ball after a rounding-noise vector)
        zero = (_dot(x, x) < 1e-24) | (_dot(y, y) < 1e-24)
        if zero.any():
            x = np.where(zero[:, None], 0.0, x)
        out = np.empty((b, 3, 3))
        lazy_kernels("_rotations").minimal_rotations(
            np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(y, dtype=float), out
        )
        return out
    H = np.swapaxes(Y * w[None, :, None], 1, 2) @ X  # (b, 3, 3) Σ w y xᵀ
    Us, _, Vt = np.linalg.svd(H)
    sgn = np.sign(np.linalg.det(Us @ Vt))
    sgn[sgn == 0] = 1.0
    D = np.ones((b, 3))
    D[:, 2] = sgn
    return (Us * D[:, None, :]) @ Vt
