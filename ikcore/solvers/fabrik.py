"""FABRIK — forward and backward reaching IK (Aristidou & Lasenby 2011), for planar revolute chains.

FABRIK works on joint *positions*, not angles. Here it runs in the chain's plane (see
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
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from ..errors import SolverError
from .analytic import PlanarGeometry, planar_geometry
from .base import SolverParams, param
from .iterative import Context, Method

__all__ = ["FABRIKMethod", "FABRIKParams"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class FABRIKParams(SolverParams):
    """FABRIK on a planar chain."""

    stall_tol: float = param(1e-7, min=0.0, max=0.1, log=True, help="relative decrease that counts as none")
    stall_patience: int = param(
        10, min=1, max=1_000_000, integer=True, help="passes without progress before stopping"
    )
    grad_tol: float = param(
        1e-2, min=0.0, max=0.5, log=True, help="relative gradient below which a stall means: unreachable"
    )


def _geometry(ctx: Context) -> PlanarGeometry:
    cache = ctx.__dict__.get("_fabrik_geo")
    if cache is not None:
        return cache
    sel = ctx.problem.single_site()
    geo = None if sel is None else planar_geometry(ctx.problem.model, sel[0])
    if geo is None or ctx.problem.model.nq != len(geo.lengths):
        raise SolverError(
            "FABRIK here needs a planar chain of revolute joints with parallel axes and one position "
            f"goal (model {ctx.problem.model.name!r}); use 'ccd' or 'lm' for 3D arms"
        )
    ctx.__dict__["_fabrik_geo"] = geo
    return geo


class FABRIKMethod(Method):
    key: ClassVar[str] = "fabrik"

    def propose(self, ctx: Context, W: dict[str, Any]) -> tuple[Array, Array]:
        geo = _geometry(ctx)
        Q = W["q"]
        out = np.empty_like(Q)
        rows = W["rows"]
        for i in range(Q.shape[0]):
            t = (
                ctx.problem.goals[0].target
                if (ctx.ev.targets is None or rows is None)
                else ctx.ev.targets[rows[i]]
            )
            out[i] = _pass(geo, Q[i], t, ctx.lo, ctx.hi, ctx.free) - Q[i]
        return out, np.full(Q.shape[0], np.nan)


def _pass(geo: PlanarGeometry, q: Array, target: Array, lo: Array, hi: Array, free: Array) -> Array:
    L = [float(x) for x in geo.lengths]
    psi = [float(x) for x in geo.psi]
    sg = [float(x) for x in geo.sign]
    n = len(L)
    tx, ty = (float(v) for v in geo.to_plane(target))
    qv = [float(x) for x in q]
    idx = [int(k) for k in geo.qidx]
    # current absolute link angles and points
    th, acc = [], 0.0
    for k in range(n):
        acc += sg[k] * qv[idx[k]]
        th.append(psi[k] + acc)
    px, py = [0.0], [0.0]
    for k in range(n):
        px.append(px[-1] + L[k] * math.cos(th[k]))
        py.append(py[-1] + L[k] * math.sin(th[k]))
    total = sum(L)
    dist = math.hypot(tx, ty)
    if dist >= total:
        goal_dirs = [math.atan2(ty, tx)] * n if dist > 1e-12 else th
        want = goal_dirs
    else:
        # backward pass
        bx, by = px[:], py[:]
        bx[n], by[n] = tx, ty
        for k in range(n - 1, -1, -1):
            dx, dy = bx[k] - bx[k + 1], by[k] - by[k + 1]
            r = math.hypot(dx, dy)
            if L[k] <= 1e-12:
                bx[k], by[k] = bx[k + 1], by[k + 1]
            elif r > 1e-12:
                bx[k], by[k] = bx[k + 1] + L[k] * dx / r, by[k + 1] + L[k] * dy / r
            else:
                bx[k] = bx[k + 1] - L[k] * math.cos(th[k])
                by[k] = by[k + 1] - L[k] * math.sin(th[k])
        want = bx, by  # type: ignore[assignment]
    # forward pass: point each link at its goal, reading (and clamping) the joint angles
    qn = list(qv)
    cx, cy, prev = 0.0, 0.0, 0.0
    acc = 0.0
    for k in range(n):
        if dist >= total:
            ang = want[k]  # type: ignore[index]
        else:
            gx, gy = want[0][k + 1] - cx, want[1][k + 1] - cy  # type: ignore[index]
            ang = math.atan2(gy, gx) if (L[k] > 1e-12 and math.hypot(gx, gy) > 1e-12) else th[k]
        # joint k's signed angle: ang = psi_k + acc + s_k q_k
        qk = sg[k] * _wrap(ang - psi[k] - acc - sg[k] * qv[idx[k]]) + qv[idx[k]]
        j = idx[k]
        qk = min(max(qk, float(lo[j])), float(hi[j])) if free[j] else qv[j]  # locked joints stay
        qn[j] = qk
        acc += sg[k] * qk
        a = psi[k] + acc
        cx += L[k] * math.cos(a)
        cy += L[k] * math.sin(a)
        prev = a
    del prev
    return np.array(qn)


def _wrap(x: float) -> float:
    return (x + math.pi) % (2 * math.pi) - math.pi
