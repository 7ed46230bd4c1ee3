"""Constrained FABRIK on a spatial serial chain of revolute and ball joints (:mod:`.fabrik` runs it).

**Spatial chains** (any other serial chain of revolute and ball joints, e.g. the tentacle, the
ball arm, the Panda, the UR5) use the paper's *constrained* FABRIK (:func:`_spatial_pass`), with
one addition (the site term below). The points are the joint centres ``P_0 … P_{n−1}`` (joint
frame origins on the root → site path; fixed joints only carry the frame) and the site ``P_n``;
link k, ``P_{k+1} − P_k``, is rigid in body k.

1. backward pass: the plain FABRIK pass on the points with ``l_k = |P_{k+1} − P_k|`` (points
   ``B_k``; a zero-length link keeps ``B_k = B_{k+1}``, coincident points keep the link's
   direction) — also for a target out of reach, where it stretches the chain towards it;
2. forward pass from the base, moving the outboard chain rigidly joint by joint: with ``P_k``
   where the joints before k put it, joint k rotates to fit the vectors ``r_i = P_i − P_k`` onto
   ``s_i = B_i − P_k`` (weights ``w_i``) for two points: its link's end i = m (normally m = k+1;
   weight 1) and the site i = n (``B_n = t``; weight ``site_weight``):

   - pin (world axis a through P_k): rotating by θ changes ``Σ w r·s`` by ``k1 cos θ + k2 sin θ``
     with ``k1 = Σ w (r·s − (a·r)(a·s))`` (= Σ w r⊥·s⊥) and ``k2 = Σ w a·(r × s)``, so the best
     angle is ``θ* = atan2(k2, k1)``; when it is not allowed, the allowed end with the larger
     ``k1 cos θ + k2 sin θ`` (the objective is unimodal on the circle; for a joint inside its
     range this is the plain clamp). k1 = k2 = 0 (r or s along a) keeps q;
   - ball: the best rotation Δ (Wahba, :func:`.ccd._best_rotation`; with one vector the minimal
     rotation taking r to s), composed into the joint rotation as in :mod:`.ccd`,
     ``exp(q') = R_wjᵀ Δ R_wj exp(q)``, then clipped per rotation-vector entry;

   and the joints after k move with the rotation actually applied (after the limits), so
   ``P_{k+1}`` comes from the real joint value.

   ``site_weight = 0`` is the paper's forward pass (each joint points its own link only). It is
   far weaker here: a pin can only follow the backward points in its own plane, so the part of
   the correction out of that plane is lost at every joint — measured from the rest pose, 0 of
   100 tentacle targets in 200 passes (error still ~1 mm), ball arm 8 %, Panda and UR5 0 %. With
   the site term (weight 1): tentacle 100 % (median 8 passes), ball arm 72 %, Panda 77 % (100 %
   from the ready pose), UR5 95 %.

   When link k is degenerate for its joint (a pin whose next centre lies on its own axis, like the
   Panda's shoulder or the UR5's base; a zero-length link before a ball joint) its link term is
   useless, so joint k uses the first later point that is off its axis (at the rest pose) instead,
   with that point's backward position as goal: ``m`` above is that point.

Like the planar passes FABRIK creeps near full stretch (targets at 98–100 % of the tentacle's
reach take 100+ passes). The per-joint loop is vectorised over the batch like the planar passes
(arrays (b, 3) and (b, 3, 3)); a batch of one runs the same formulas in Python floats
(:func:`_spatial_pass1`, ~5× faster on the tentacle). Prismatic and free joints on the path are
refused (use 'ccd' or 'lm').
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import SolverError
from ..kinematics import forward_kinematics, site_positions
from ..model import JointKind, Model
from ..problem import Problem
from ..spatial import exp_so3, log_so3
from .ccd import _TWO_PI, _best_rotation, _cross, _dot, _pin_angle
from .fabrik_planar import _EPS
from .loop import Context

__all__ = ["check_model"]

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class _Spatial:
    """A spatial serial chain of pins and balls (the root → site path), fixed for one solve."""

    model: Model
    site: int
    body: tuple[int, ...]
    """the n moving joints on the path, root first (fixed joints are left out: they carry)."""
    ball: tuple[bool, ...]
    start: tuple[int, ...]
    """q_start of each joint."""
    aim: tuple[int, ...]
    """per joint: the point m > k it points (k + 1 unless link k is degenerate for it)."""
    lengths: tuple[float, ...]
    """|P_{k+1} − P_k| (rigid in body k)."""
    lo: tuple[Any, ...]
    """per joint: pin: its lower limit (a float, maybe −inf); ball: the (3,) lower limits."""
    hi: tuple[Any, ...]
    free: tuple[Any, ...]
    """per joint: pin: bool; ball: (3,) bool array, or True when all three entries are free."""
    moving: tuple[bool, ...]
    """per joint: some entry is free."""


def _chain_path(model: Model, site: int) -> list[int]:
    """The bodies root → ``site`` (root first); SolverError for a prismatic or free joint on the
    way (FABRIK places joint positions at fixed distances: a joint that slides has none)."""
    sb = int(model.site_body[site])
    path = [j for j in range(model.nb) if model.ancestors_mask[sb, j]]  # bodies are ordered root first
    kinds = model.joint_kind.tolist()
    for j in path:
        if kinds[j] in (JointKind.PRISMATIC, JointKind.FREE):
            raise SolverError(
                f"FABRIK handles revolute and ball joints only: joint {model.joint_names[j]!r} of model "
                f"{model.name!r} is {JointKind(kinds[j]).name.lower()}; use 'ccd' or 'lm'"
            )
    return path


def check_model(problem: Problem) -> None:
    """SolverError when FABRIK cannot take the problem's model (see :func:`_chain_path`): checked
    when a scene is opened and before a solve, not first in the middle of one."""
    sel = problem.single_site()
    if sel is not None:
        _chain_path(problem.model, sel[0])


def _spatial_chain(ctx: Context, site: int) -> _Spatial:
    """The :class:`_Spatial` chain of ``site``; SolverError for a prismatic or free joint on it."""
    model = ctx.problem.model
    path = _chain_path(model, site)
    kinds = model.joint_kind.tolist()
    body = tuple(j for j in path if kinds[j] in (JointKind.REVOLUTE, JointKind.BALL))
    n = len(body)
    kin = forward_kinematics(model, model.rest)
    F = kin.T_world_frame
    pts = np.vstack([F[list(body), :3, 3].reshape(n, 3), site_positions(model, kin, [site])])
    lengths = tuple(float(x) for x in np.linalg.norm(np.diff(pts, axis=0), axis=1))
    tiny = 1e-9 * max(1.0, float(sum(lengths)))
    aim = []
    for k, j in enumerate(body):
        m = k + 1
        while m < n:  # the first point off joint k's axis (pin) or off its centre (ball), at rest
            d = pts[m] - pts[k]
            if kinds[j] == JointKind.REVOLUTE:
                a = F[j, :3, 2]
                d = d - (d @ a) * a
            if float(np.linalg.norm(d)) > tiny:
                break
            m += 1
        aim.append(m)
    lo_l, hi_l, free_l, moving = [], [], [], []
    for j in body:
        s0 = int(model.q_start[j])
        if kinds[j] == JointKind.BALL:
            sl = slice(s0, s0 + 3)
            f3 = ctx.free[sl].copy()
            lo_l.append(ctx.lo[sl].copy())
            hi_l.append(ctx.hi[sl].copy())
            free_l.append(True if f3.all() else f3)
            moving.append(bool(f3.any()))
        else:
            lo_l.append(float(ctx.lo[s0]))
            hi_l.append(float(ctx.hi[s0]))
            free_l.append(bool(ctx.free[s0]))
            moving.append(bool(ctx.free[s0]))
    return _Spatial(
        model=model,
        site=site,
        body=body,
        ball=tuple(kinds[j] == JointKind.BALL for j in body),
        start=tuple(int(model.q_start[j]) for j in body),
        aim=tuple(aim),
        lengths=lengths,
        lo=tuple(lo_l),
        hi=tuple(hi_l),
        free=tuple(free_l),
        moving=tuple(moving),
    )


def _spatial_targets(ctx: Context, rows: NDArray[np.int64] | None, b: int) -> Array:
    """(b, 3) targets of the active problems (the batch's own, followed by ``rows``, or the goal's)."""
    if rows is not None and ctx.ev.targets is not None:
        return ctx.ev.targets[rows]
    return np.broadcast_to(np.asarray(ctx.problem.goals[0].target, dtype=float), (b, 3))


def _mv(R: Array, v: Array) -> Array:
    """Batched matrix–vector product: (b, 3, 3), (b, 3) → (b, 3)."""
    return (R @ v[:, :, None])[:, :, 0]


def _ball_step(
    ch: _Spatial, k: int, Fr: Array, rq: Array, rr: Array, ss: Array, w: Array
) -> tuple[Array, Array]:
    """Ball joint k: ``(q', Δ)``, its new rotation vector (b, 3) and the world rotation (b, 3, 3)
    actually applied about its centre.

    ``Fr`` (b, 3, 3) its frame's world rotation after its motion (``R_wj exp(q)``), ``rq`` (b, 3)
    its q, ``rr`` / ``ss`` (b, M, 3) the vectors from its centre to the fitted points and to their
    goals, ``w`` (M,) weights. The best rotation Δ* (Wahba; for M = 1 the minimal one) is composed
    as in :mod:`.ccd`, ``exp(q') = R_wjᵀ Δ* R_wj exp(q)``, clipped per entry (locked entries
    keep q), and ``Δ = R_wj exp(q') (R_wj exp(q))ᵀ``.
    """
    Rd = _best_rotation(rr, ss, w)
    Rwj = Fr @ exp_so3(-rq)  # the joint frame before its motion
    rn = np.clip(log_so3(np.swapaxes(Rwj, 1, 2) @ Rd @ Fr), ch.lo[k], ch.hi[k])
    if ch.free[k] is not True:
        rn = np.where(ch.free[k], rn, rq)
    return rn, Rwj @ exp_so3(rn) @ np.swapaxes(Fr, 1, 2)


def _spatial_pass(ctx: Context, ch: _Spatial, Q: Array, T: Array, ws: float) -> Array:
    """One constrained-FABRIK iteration for b problems: ``Q`` (b, nq), targets ``T`` (b, 3) → new Q.

    Points ``P`` (b, n+1, 3) from forward kinematics; the backward pass gives ``B`` (b, n+1, 3)
    (``B_0`` is never used and not computed). The forward pass keeps the rigid motion
    ``x ↦ R x + t`` (R (b, 3, 3), t (b, 3)) that the joints handled so far applied to everything
    outboard, so joint k sees its centre ``c = R P_k + t``, axis ``R a_k`` and vectors
    ``R (P_i − P_k)`` (i = its aimed point, and the site when ``ws > 0``); its own rotation Δ about
    c (after the limits) is then composed in, ``R ← Δ R``, ``t ← Δ (t − c) + c``. ``ws`` is the
    site's weight. Every operation is elementwise over the problems.
    """
    model = ch.model
    n = len(ch.body)
    q = np.array(Q, dtype=float)
    if n == 0:
        return q
    kin = forward_kinematics(model, Q)
    Fj = kin.T_world_frame[:, list(ch.body)]  # (b, n, 4, 4) joint frames after their motion
    P = np.concatenate([Fj[:, :, :3, 3], site_positions(model, kin, [ch.site])], axis=1)
    B = P.copy()
    B[:, n] = T
    L = ch.lengths
    for k in range(n - 1, 0, -1):
        nxt = B[:, k + 1]
        if L[k] <= _EPS:
            B[:, k] = nxt
            continue
        d = B[:, k] - nxt
        r = np.sqrt(_dot(d, d))
        ok = r > _EPS
        if ok.all():
            B[:, k] = nxt + d * (L[k] / r)[:, None]
        else:  # coincident points: keep the link's direction
            u = (P[:, k + 1] - P[:, k]) / L[k]
            B[:, k] = np.where(ok[:, None], nxt + d * (L[k] / np.where(ok, r, 1.0))[:, None], nxt - L[k] * u)
    wv = np.array([1.0, ws])
    R: Array | None = None  # None: the identity (nothing moved yet)
    t: Array | None = None
    for k in range(n):
        if not ch.moving[k]:
            continue  # a locked joint carries its frame
        m, s0 = ch.aim[k], ch.start[k]
        Fr = Fj[:, k, :3, :3]
        sel = [m] if (ws <= 0.0 or m == n) else [m, n]  # the points joint k fits
        w = _ONE if len(sel) == 1 else wv
        if R is None:
            c, rr = P[:, k], P[:, sel] - P[:, k][:, None]
        else:
            c = _mv(R, P[:, k]) + t
            rr = (P[:, sel] - P[:, k][:, None]) @ np.swapaxes(R, 1, 2)
            Fr = R @ Fr
        ss = B[:, sel] - c[:, None]
        if ch.ball[k]:
            rn, D = _ball_step(ch, k, Fr, q[:, s0 : s0 + 3], rr, ss, w)
            q[:, s0 : s0 + 3] = rn
        else:
            a = Fr[:, :, 2]  # pin axis: the frame's z
            a3 = a[:, None]
            ra = _dot(rr, a3)
            k1 = (_dot(rr, ss) - ra * _dot(ss, a3)) @ w  # Σ w r⊥·s⊥
            k2 = _dot(_cross(a3, rr), ss) @ w  # Σ w a·(r × s)
            sc = np.sqrt(_dot(rr, rr) * _dot(ss, ss)) @ w
            # r or s along the axis (k1 = k2 = 0) or already aligned: keep q, so nothing drifts
            act = np.hypot(k1, k2) - k1 > 1e-12 * sc + 1e-300
            if not act.any():
                continue
            qj = q[:, s0]
            # the allowed change; θ* ∈ [−π, π], so ±2π keeps an unlimited joint's bounds finite
            a_lo = np.maximum(ch.lo[k] - qj, -_TWO_PI)
            a_hi = np.minimum(ch.hi[k] - qj, _TWO_PI)
            th = _pin_angle(k1, k2, a_lo, a_hi)
            th = np.where(act, th, 0.0)
            q[:, s0] = qj + th
            D = exp_so3(a * th[:, None])  # rotation by th about the unit axis a
        if k == n - 1:
            break  # the site's new position is not needed
        if R is None:
            R, t = D, c - _mv(D, c)
        else:
            R, t = D @ R, _mv(D, t - c) + c  # type: ignore[operator]
    return q


_ONE = np.ones(1)


def _pin_angle1(k1: float, k2: float, a_lo: float, a_hi: float) -> float:
    """:func:`_pin_angle` for one problem, in floats."""
    th = math.atan2(k2, k1)
    if a_lo <= th <= a_hi:
        return th
    for w in (th - _TWO_PI, th + _TWO_PI):
        if a_lo <= w <= a_hi:
            return w
    f_lo = k1 * math.cos(a_lo) + k2 * math.sin(a_lo)
    f_hi = k1 * math.cos(a_hi) + k2 * math.sin(a_hi)
    return a_hi if f_hi > f_lo else a_lo


def _spatial_pass1(ch: _Spatial, q: Array, t: Array, ws: float) -> Array:
    """:func:`_spatial_pass` for one problem: the same formulas with 3-vectors and 3 × 3 matrices
    as Python floats (on the 32-pin tentacle ~5× faster than the (1, …) arrays). ``q`` (nq,),
    ``t`` (3,); returns the new q (nq,). Ball joints use the shared :func:`_ball_step`."""
    n = len(ch.body)
    out = np.array(q, dtype=float)
    if n == 0:
        return out
    kin = forward_kinematics(ch.model, q)
    Fj = kin.T_world_frame[list(ch.body)]
    Pa = np.vstack([Fj[:, :3, 3], site_positions(ch.model, kin, [ch.site])])
    P = Pa.tolist()
    A0 = Fj[:, :3, 2].tolist()  # pin axes (the frames' z)
    L = ch.lengths
    B = [list(p) for p in P]
    B[n] = t.tolist()
    for k in range(n - 1, 0, -1):
        nx = B[k + 1]
        if L[k] <= _EPS:
            B[k] = nx
            continue
        d0, d1, d2 = B[k][0] - nx[0], B[k][1] - nx[1], B[k][2] - nx[2]
        r = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if r > _EPS:
            f = L[k] / r
            B[k] = [nx[0] + d0 * f, nx[1] + d1 * f, nx[2] + d2 * f]
        else:  # coincident points: keep the link's direction
            p0, p1 = P[k], P[k + 1]
            B[k] = [nx[i] - (p1[i] - p0[i]) for i in range(3)]
    ql = out.tolist()
    # the rigid motion x ↦ R x + tr of everything outboard, as nested lists (rows)
    R = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    tr = [0.0, 0.0, 0.0]
    moved = False
    for k in range(n):
        if not ch.moving[k]:
            continue
        m, s0 = ch.aim[k], ch.start[k]
        sel = [m] if (ws <= 0.0 or m == n) else [m, n]
        pk = P[k]
        if moved:
            c = [R[i][0] * pk[0] + R[i][1] * pk[1] + R[i][2] * pk[2] + tr[i] for i in range(3)]
        else:
            c = list(pk)
        rr, ss = [], []
        for i in sel:
            pi, bi = P[i], B[i]
            d = [pi[0] - pk[0], pi[1] - pk[1], pi[2] - pk[2]]
            rr.append([R[j][0] * d[0] + R[j][1] * d[1] + R[j][2] * d[2] for j in range(3)] if moved else d)
            ss.append([bi[0] - c[0], bi[1] - c[1], bi[2] - c[2]])
        if ch.ball[k]:
            Fr = np.array(R) @ Fj[k, :3, :3] if moved else Fj[k, :3, :3]
            w = _ONE if len(sel) == 1 else np.array([1.0, ws])
            rn, D1 = _ball_step(ch, k, Fr[None], out[None, s0 : s0 + 3], np.array([rr]), np.array([ss]), w)
            ql[s0 : s0 + 3] = rn[0].tolist()
            out[s0 : s0 + 3] = rn[0]
            D = D1[0].tolist()
        else:
            a0 = A0[k]
            a = [R[j][0] * a0[0] + R[j][1] * a0[1] + R[j][2] * a0[2] for j in range(3)] if moved else a0
            k1 = k2 = sc = 0.0
            for i, (r, s) in enumerate(zip(rr, ss, strict=True)):
                wi = 1.0 if i == 0 else ws
                ra = r[0] * a[0] + r[1] * a[1] + r[2] * a[2]
                sa = s[0] * a[0] + s[1] * a[1] + s[2] * a[2]
                rs = r[0] * s[0] + r[1] * s[1] + r[2] * s[2]
                x0 = a[1] * r[2] - a[2] * r[1]  # a × r
                x1 = a[2] * r[0] - a[0] * r[2]
                x2 = a[0] * r[1] - a[1] * r[0]
                k1 += wi * (rs - ra * sa)
                k2 += wi * (x0 * s[0] + x1 * s[1] + x2 * s[2])
                sc += wi * math.sqrt(
                    (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) * (s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
                )
            if not math.hypot(k1, k2) - k1 > 1e-12 * sc + 1e-300:
                continue
            qj = ql[s0]
            th = _pin_angle1(k1, k2, max(ch.lo[k] - qj, -_TWO_PI), min(ch.hi[k] - qj, _TWO_PI))
            ql[s0] = qj + th
            out[s0] = qj + th
            co, si = math.cos(th), math.sin(th)
            c1 = 1.0 - co
            ax, ay, az = a
            D = [
                [co + c1 * ax * ax, c1 * ax * ay - si * az, c1 * ax * az + si * ay],
                [c1 * ay * ax + si * az, co + c1 * ay * ay, c1 * ay * az - si * ax],
                [c1 * az * ax - si * ay, c1 * az * ay + si * ax, co + c1 * az * az],
            ]
        if k == n - 1:
            break
        # R ← D R, tr ← D (tr − c) + c
        R = [[D[i][0] * R[0][j] + D[i][1] * R[1][j] + D[i][2] * R[2][j] for j in range(3)] for i in range(3)]
        u = [tr[0] - c[0], tr[1] - c[1], tr[2] - c[2]]
        tr = [D[i][0] * u[0] + D[i][1] * u[1] + D[i][2] * u[2] + c[i] for i in range(3)]
        moved = True
    return out
