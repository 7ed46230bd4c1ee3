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
   - ball: the best rotation Δ (Wahba, as :func:`.ccd._best_rotation`; with one vector the
     minimal rotation taking r to s; with two whose r's or s's are parallel — a straight arm —
     every rotation taking the one line onto the other fits as well, and the minimal one is taken),
     composed into the joint rotation as in :mod:`.ccd`,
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
reach take 100+ passes). The passes are coded once, compiled
(:func:`ikcore.compiled._fabrik.spatial_pass`), for every active problem of a batch; a single
solve, a drag and the step mode are a batch of one. This module builds the chain's arrays (once
per solve). Prismatic and free joints on the path are refused (use 'ccd' or 'lm').
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..compiled import lazy_kernels
from ..errors import SolverError
from ..goals import tree_arrays
from ..kinematics import forward_kinematics, site_positions
from ..model import JointKind, Model
from ..problem import Problem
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
    aim: tuple[int, ...]
    """per joint: the point m > k it points (k + 1 unless link k is degenerate for it)."""
    arrays: tuple[Any, ...]
    """the compiled pass's data (:func:`ikcore.compiled._fabrik.spatial_pass`): the tree's MI,
    MK, SK, SB (:func:`ikcore.goals.tree_arrays`), JI (5, n) (body, ball, q start, aim, moving
    per joint), the lengths |P_{k+1} − P_k| (n,) (rigid in body k), L (3, nq) (lower, upper,
    free per q entry), the site."""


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
    ball = [kinds[j] == JointKind.BALL for j in body]
    start = [int(model.q_start[j]) for j in body]
    free = ctx.free
    moving = [
        bool(free[s0 : s0 + 3].any()) if bl else bool(free[s0]) for s0, bl in zip(start, ball, strict=True)
    ]
    JI = np.array([body, ball, start, aim, moving], dtype=np.int64).reshape(5, n)
    L = np.ascontiguousarray(np.stack([ctx.lo, ctx.hi, free]), dtype=float)
    arrays = (*tree_arrays(model)[:4], JI, np.array(lengths, dtype=float), L, int(site))
    return _Spatial(model=model, site=site, body=body, aim=tuple(aim), arrays=arrays)


def _spatial_targets(ctx: Context, rows: NDArray[np.int64] | None) -> Array:
    """(b, 3) targets of the active problems (the batch's own, followed by ``rows``), or (1, 3)
    the goal's."""
    if rows is not None and ctx.ev.targets is not None:
        return np.ascontiguousarray(ctx.ev.targets[rows], dtype=float)
    return np.array(ctx.problem.goals[0].target, dtype=float).reshape(1, 3)


def _spatial_pass(ch: _Spatial, Q: Array, T: Array, ws: float) -> Array:
    """One constrained-FABRIK iteration of b problems: ``Q`` (b, nq), targets ``T`` (b or 1, 3)
    → the new Q (b, nq); ``ws`` the site's weight — :func:`ikcore.compiled._fabrik.spatial_pass`."""
    out = np.empty_like(Q, order="C")
    lazy_kernels("_fabrik").spatial_pass(*ch.arrays, float(ws), np.ascontiguousarray(Q), T, out)
    return out
