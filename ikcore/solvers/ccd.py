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

CCD is simple and never singular but converges linearly and tends to curl chains; the viewer shows
it sweep by sweep.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from ..kinematics import forward_kinematics, site_transforms
from ..model import JointKind
from ..problem import GoalKind
from ..spatial import exp_so3, log_so3
from .base import SolverParams, param
from .iterative import Context, Method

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


def _rot(axis: Array, ang: float) -> Array:
    return exp_so3(axis * ang)


class CCDMethod(Method):
    key: ClassVar[str] = "ccd"

    def propose(self, ctx: Context, W: dict[str, Any]) -> tuple[Array, Array]:
        Q = W["q"]
        out = np.empty_like(Q)
        for i in range(Q.shape[0]):
            rows = W["rows"]
            out[i] = self._sweep(ctx, Q[i], None if rows is None else int(rows[i])) - Q[i]
        return out, np.full(Q.shape[0], np.nan)

    def _sweep(self, ctx: Context, q: Array, row: int | None) -> Array:
        problem = ctx.problem
        model = problem.model
        p: CCDParams = ctx.params  # type: ignore[assignment]
        q = q.copy()
        kin = forward_kinematics(model, q)
        Fr = kin.T_world_frame  # (nb, 4, 4) joint frames after their motion
        sites = [model.site_index(g.site) for g in problem.goals]  # type: ignore[arg-type]
        T = site_transforms(model, kin, sites)
        P = T[:, :3, 3].copy()
        R = T[:, :3, :3].copy()
        tgt_p, tgt_R, wp, wo = [], [], [], []
        for gi, g in enumerate(problem.goals):
            t = g.target if (ctx.ev.targets is None or row is None) else ctx.ev.targets[row]
            if g.kind is GoalKind.POSITION:
                tgt_p.append(t), tgt_R.append(None), wp.append(g.weight), wo.append(0.0)
            elif g.kind is GoalKind.ORIENTATION:
                (
                    tgt_p.append(P[gi]),
                    tgt_R.append(t),
                    wp.append(0.0),
                    wo.append(g.weight * p.orientation_weight),
                )
            else:
                tgt_p.append(t[:3, 3]), tgt_R.append(t[:3, :3]), wp.append(g.weight)
                wo.append(g.weight * p.orientation_weight)
        anc = model.ancestors_mask  # (nb, nb): anc[b, j] joint j moves body b
        site_body = [int(model.site_body[s]) for s in sites]
        lo, hi = ctx.lo, ctx.hi
        for j in range(model.nb - 1, -1, -1):
            moved = [gi for gi, b in enumerate(site_body) if anc[b, j]]
            if not moved:
                continue
            kind = int(model.joint_kind[j])
            s0 = int(model.q_start[j])
            if kind == JointKind.FIXED or kind == JointKind.FREE or not ctx.free[s0]:
                continue
            a = Fr[j, :3, 2]
            o = Fr[j, :3, 3]
            if kind == JointKind.REVOLUTE:
                k1 = k2 = scale = 0.0
                for gi in moved:
                    if wp[gi] > 0:
                        r = P[gi] - o
                        s = tgt_p[gi] - o
                        rp = r - (r @ a) * a
                        sp = s - (s @ a) * a
                        k1 += wp[gi] * float(rp @ sp)
                        k2 += wp[gi] * float(a @ np.cross(rp, sp))
                        scale += wp[gi] * float(np.linalg.norm(r) * np.linalg.norm(s))
                    if wo[gi] > 0 and tgt_R[gi] is not None:
                        U, V = R[gi], tgt_R[gi]  # columns: current / target axes
                        Up = U - np.outer(a, a @ U)
                        Vp = V - np.outer(a, a @ V)
                        k1 += wo[gi] * float(np.sum(Up * Vp))
                        k2 += wo[gi] * float(a @ np.cross(U.T, V.T).sum(axis=0))
                        scale += 3.0 * wo[gi]
                # the best gain is hypot(k1, k2) − k1; skip joints that cannot help measurably
                # (a site on the joint's axis, a flat direction), so nothing drifts
                if math.hypot(k1, k2) - k1 <= 1e-12 * scale + 1e-300:
                    continue
                th = math.atan2(k2, k1)
                a_lo = max(-p.max_joint_step, float(lo[s0]) - q[s0])
                a_hi = min(p.max_joint_step, float(hi[s0]) - q[s0])
                if not a_lo <= th <= a_hi:
                    # f(d) = k1 cos d + k2 sin d is unimodal on the circle: the best allowed
                    # change is the end of [a_lo, a_hi] with the larger f
                    th = max((a_lo, a_hi), key=lambda d: k1 * math.cos(d) + k2 * math.sin(d))
                q[s0] += th
                Rd = _rot(a, th)
                for gi in moved:
                    P[gi] = o + Rd @ (P[gi] - o)
                    R[gi] = Rd @ R[gi]
            elif kind == JointKind.PRISMATIC:
                num = sum(wp[gi] * float(a @ (tgt_p[gi] - P[gi])) for gi in moved)
                den = sum(wp[gi] for gi in moved)
                if den <= 0:
                    continue
                d = num / den
                d = max(-p.max_joint_step, min(p.max_joint_step, d))
                d = min(max(q[s0] + d, lo[s0]), hi[s0]) - q[s0]
                q[s0] += d
                for gi in moved:
                    P[gi] = P[gi] + d * a
            elif kind == JointKind.BALL:
                X, Y, w = [], [], []
                for gi in moved:
                    if wp[gi] > 0:
                        X.append(P[gi] - o), Y.append(tgt_p[gi] - o), w.append(wp[gi])
                    if wo[gi] > 0 and tgt_R[gi] is not None:
                        for c in range(3):
                            X.append(R[gi][:, c]), Y.append(tgt_R[gi][:, c]), w.append(wo[gi])
                Rd = _best_rotation(np.array(X), np.array(Y), np.array(w))
                r = q[s0 : s0 + 3]
                Rwj = Fr[j, :3, :3] @ exp_so3(-r)
                M = Rwj.T @ Rd @ Rwj @ exp_so3(r)
                rn = np.clip(log_so3(M), lo[s0 : s0 + 3], hi[s0 : s0 + 3])
                # the rotation actually applied (after clipping), to move the sites consistently
                Rd = Rwj @ exp_so3(rn) @ exp_so3(-r) @ Rwj.T
                q[s0 : s0 + 3] = rn
                for gi in moved:
                    P[gi] = o + Rd @ (P[gi] - o)
                    R[gi] = Rd @ R[gi]
        return q


def _best_rotation(X: Array, Y: Array, w: Array) -> Array:
    """The rotation R maximising Σ w yᵢ·(R xᵢ) (Wahba); minimal rotation for a single pair."""
    if X.shape[0] == 1:
        x, y = X[0], Y[0]
        nx, ny = np.linalg.norm(x), np.linalg.norm(y)
        if nx < 1e-12 or ny < 1e-12:
            return np.eye(3)
        c = np.cross(x, y)
        sn = np.linalg.norm(c)
        ang = math.atan2(sn, float(x @ y))
        if sn < 1e-12:
            if x @ y > 0:
                return np.eye(3)
            perp = np.cross(x, [1.0, 0, 0])
            if np.linalg.norm(perp) < 1e-9:
                perp = np.cross(x, [0, 1.0, 0])
            return exp_so3(perp / np.linalg.norm(perp) * math.pi)
        return exp_so3(c / sn * ang)
    H = (Y * w[:, None]).T @ X  # Σ w y xᵀ
    U, _, Vt = np.linalg.svd(H)
    D = np.eye(3)
    D[2, 2] = np.sign(np.linalg.det(U @ Vt)) or 1.0
    return U @ D @ Vt
