"""Closed-form IK: the lecture's 2-segment arm (every branch) and a 3-link planar arm with an end angle.

Both work on any model whose site path is a chain of revolute joints with *parallel* world axes
(a planar arm; the presets :func:`~ikcore.presets.two_link_arm` / :func:`three_link_planar`, or a
user's own), described by :class:`ikcore.kinematics.planar.PlanarGeometry`: joint origins ``o_k``
and the site ``p`` at q = 0, projected on the plane ⟂ the common axis ``a``, give link lengths
``l_k`` and rest angles ``ψ_k``; joint k turns its outboard links by ``s_k q_k`` (``s_k = ±1`` when
its axis is ±a). The site's height along ``a`` is constant, so a target off the plane is
unreachable.

2-segment arm (in the plane, origin at joint 1, d = |t|):

* reachable iff ``|l1 − l2| ≤ d ≤ l1 + l2`` (within ``tol_position``); otherwise the closest
  reachable point is ``t`` pulled radially onto the nearer boundary circle, ``d_c t / d`` with
  ``d_c = clip(d, |l1 − l2|, l1 + l2)``, and the solution reaches exactly that point;
* ``cos β = (d_c² − l1² − l2²) / (2 l1 l2)``, ``β = ±acos`` (the two *elbow* branches),
  ``θ1 = atan2(t) − atan2(l2 sin β, l1 + l2 cos β)``. The branch named "elbow_up" is the one whose
  elbow lies above the line shoulder → target (world +z), whichever side of the shoulder the
  target is on: β > 0 for a target on one side, β < 0 on the other (:func:`elbow_up_sign`);
  "elbow_down" is the other one;
* boundary cases: stretched (β = 0) and folded (β = π) give one branch; a target at the origin of
  an arm with ``l1 = l2`` keeps the current shoulder angle; a zero-length link keeps the current
  elbow angle; nothing divides by zero.

3-link arm with end angle Φ (sum of the signed joint angles, from a pose goal's rotation about
``a``; for a position goal the current one, or, when the wrist cannot reach with it, the nearest Φ
on a 0.5° grid that can): the wrist ``w = t − l3 (cos(ψ3 + Φ), sin(ψ3 + Φ))`` is solved as a
2-segment arm and ``q3`` closes the angle sum. A position target beyond the outer circle
``l1 + l2 + l3`` is reached exactly at its closest point (the arm stretched at it); inside an
inner hole the reported closest reach is the best point the Φ grid found.

Joint limits: each branch is wrapped by ±2π into the limits where possible; branches that still
violate them are dropped (a target reachable only outside the limits is UNREACHABLE).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import ShapeError, SolverError
from ..kinematics.planar import PlanarGeometry, planar_geometry
from ..problem import GoalKind, Problem, SolveResult, Status
from .base import BatchResult, SolverInfo, SolverParams, on_limits, param
from .drivers import make_result
from .loop import Context

__all__ = [
    "ELBOW_DOWN",
    "ELBOW_UP",
    "PlanarGeometry",
    "ThreeLinkParams",
    "TwoLinkParams",
    "elbow_up_sign",
    "planar_geometry",
    "solve_three_link",
    "solve_two_link",
]

Array = NDArray[np.float64]

ELBOW_UP = "elbow_up"
"""the branch whose elbow lies above the line shoulder → target (world +z)."""
ELBOW_DOWN = "elbow_down"
"""the other branch: the elbow below that line."""
_BRANCHES = ("closest", ELBOW_UP, ELBOW_DOWN)


def elbow_up_sign(target_plane: Array, ex: Array, ey: Array) -> Array:
    """The sign of β (the relative elbow angle, positive from ``ex`` towards ``ey``) that puts the
    elbow *above* the line shoulder → target: +1 or −1 per target, shape ``target_plane[..., 0]``.

    ``target_plane`` (..., 2) is the target (or wrist) in the arm's plane coordinates (origin at
    the shoulder, axes ``ex``, ``ey``: world unit vectors (3,)). With t = d (cos φ, sin φ), the
    branch β > 0 turns link 1 by −δ (δ ∈ (0, π)) from the line, so its elbow lies on the side
    ``sin φ ex − cos φ ey``, whose world height is ``(t_y ex_z − t_x ey_z) / d``: that sign is
    the answer. Where it is 0 — the target straight above or below the shoulder, or an arm in a
    horizontal plane — "above" means nothing and β > 0 is called elbow_up (+1).

    This is the one definition of the branch names: the analytic solvers' ``branch`` parameter
    and the solution list (:func:`ikcore.analysis.analytic_solutions`) both use it.
    """
    t = np.asarray(target_plane, dtype=float)
    up = t[..., 1] * float(ex[2]) - t[..., 0] * float(ey[2])
    d = np.hypot(t[..., 0], t[..., 1])
    return np.where(up < -1e-12 * np.maximum(d, 1e-300), -1.0, 1.0)


@dataclass(frozen=True)
class TwoLinkParams(SolverParams):
    """Analytic 2-segment arm."""

    branch: str = param(
        "closest", choices=_BRANCHES, help="which solution to return: nearest to q0, or a named elbow"
    )


@dataclass(frozen=True)
class ThreeLinkParams(SolverParams):
    """Analytic 3-link planar arm with an end orientation."""

    branch: str = param(
        "closest", choices=_BRANCHES, help="which solution to return: nearest to q0, or a named elbow"
    )


def _wrap(x: Array) -> Array:
    return (np.asarray(x) + np.pi) % (2 * np.pi) - np.pi


def _into_limits(q: Array, lo: Array, hi: Array) -> Array:
    """Shift each entry by a multiple of 2π into [lo, hi] where one exists (else keep wrapped)."""
    q = _wrap(q)
    for shift in (2 * np.pi, -2 * np.pi, 4 * np.pi, -4 * np.pi):
        bad = (q < lo - 1e-12) | (q > hi + 1e-12)
        if not bad.any():
            break
        cand = q + shift
        okc = (cand >= lo - 1e-12) & (cand <= hi + 1e-12)
        q = np.where(bad & okc, cand, q)
    return q


def _two_link_plane(
    t2: Array, l1: float, l2: float, th1_cur: float, beta_cur: float, up: float = 1.0
) -> tuple[list[tuple[float, float, float]], Array, bool]:
    """Branches ``(θ1_abs, β, sign)`` for the in-plane target t2 (sign +1 = elbow_up: β has the
    sign ``up`` of :func:`elbow_up_sign`); closest point; reachable flag."""
    d = float(math.hypot(t2[0], t2[1]))
    rmin, rmax = abs(l1 - l2), l1 + l2
    dc = min(max(d, rmin), rmax)
    u = t2 / d if d > 1e-12 else np.array([math.cos(th1_cur), math.sin(th1_cur)])
    closest = dc * u
    reach = rmin - 1e-12 <= d <= rmax + 1e-12
    if l1 * l2 <= 1e-12 * max(1.0, rmax * rmax):
        # a zero-length link: the arm is a single link; keep the current elbow angle
        betas = [beta_cur]
    else:
        c = (dc * dc - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        c = min(1.0, max(-1.0, c))
        b = math.acos(c)
        betas = [b, -b] if 1e-9 < b < math.pi - 1e-9 else [b]
    out = []
    for beta in betas:
        vx, vy = l1 + l2 * math.cos(beta), l2 * math.sin(beta)
        if dc <= 1e-12 or math.hypot(vx, vy) <= 1e-12:
            th1 = th1_cur  # folded onto the origin: any shoulder angle works; keep the current one
        else:
            th1 = math.atan2(closest[1], closest[0]) - math.atan2(vy, vx)
        out.append((th1, beta, 1.0 if (beta >= 0) == (up > 0) or beta == 0 else -1.0))
    return out, closest, reach


def _check_chain(problem: Problem, n: int, key: str) -> tuple[PlanarGeometry, int]:
    sel = problem.single_site()
    if sel is None or sel[1] is GoalKind.ORIENTATION or (n == 2 and sel[1] is not GoalKind.POSITION):
        want = "one position goal" if n == 2 else "one position or pose goal"
        raise SolverError(f"solver {key!r} takes {want}; use 'lm' for other goals")
    geo = planar_geometry(problem.model, sel[0], n)
    if geo is None or problem.model.nq != n:
        raise SolverError(
            f"solver {key!r} needs a planar chain of exactly {n} revolute joints with parallel axes "
            f"(fixed joints do not count; model {problem.model.name!r} has {problem.model.nq} DOF); "
            "use 'lm' or 'ccd' instead"
        )
    return geo, sel[0]


def _pick(cands: list[Array], branches: list[float], q0: Array, how: str) -> int:
    if how == ELBOW_UP:
        for i, s in enumerate(branches):
            if s >= 0:
                return i
    if how == ELBOW_DOWN:
        for i, s in enumerate(branches):
            if s <= 0:
                return i
    dist = [float(np.abs(_wrap(c - q0)).sum()) for c in cands]
    return int(np.argmin(dist))


def _finish(
    problem: Problem,
    key: str,
    q: Array,
    sols: list[Array],
    reachable: bool,
    closest: Array | None,
    t0: float,
    message: str = "",
) -> SolveResult:
    ctx = Context.make(problem, SolverParams())
    e = ctx.ev.error(q[None])[0]
    res = ctx.ev.residuals(e[None])[0]
    conv = bool(ctx.ev.converged(res[None])[0])
    if conv:
        status = Status.CONVERGED
    elif not reachable:
        status = Status.UNREACHABLE
    else:
        status = Status.STALLED
    r = make_result(ctx, q, e, res, status, 1, time.perf_counter() - t0, key, None, message, closest)
    from dataclasses import replace

    return replace(r, solutions=tuple(s.copy() for s in sols))


def _solve_two_link(
    problem: Problem, q0: Array, params: TwoLinkParams, trace: bool, rng: object
) -> SolveResult:
    t0 = time.perf_counter()
    geo, _ = _check_chain(problem, 2, "two_link")
    q0 = problem.model.check_q(q0, "q0")
    g = problem.goals[0]
    return _two_link_core(problem, geo, q0, g.target, params.branch, t0)


def _two_link_core(
    problem: Problem, geo: PlanarGeometry, q0: Array, target: Array, branch: str, t0: float
) -> SolveResult:
    l1, l2 = float(geo.lengths[0]), float(geo.lengths[1])
    s, psi = geo.sign, geo.psi
    th1_cur = psi[0] + s[0] * q0[0]
    beta_cur = (psi[1] + s[0] * q0[0] + s[1] * q0[1]) - th1_cur
    t2 = geo.to_plane(target)
    off = float((np.asarray(target) - geo.origin) @ geo.axis) - geo.height
    up = float(elbow_up_sign(t2, geo.ex, geo.ey))
    branches, closest2, reach = _two_link_plane(t2, l1, l2, th1_cur, beta_cur, up)
    reach = reach and abs(off) <= problem.tol_position
    lo, hi = problem.lower, problem.upper
    cands, signs = [], []
    for th1, beta, sg in branches:
        q = np.empty(2)
        q[0] = s[0] * (th1 - psi[0])
        q[1] = s[1] * (beta - (psi[1] - psi[0]))
        q = _into_limits(q, lo, hi) if problem.use_limits else _wrap(q)
        cands.append(q)
        signs.append(sg)
    ok = [i for i, c in enumerate(cands) if problem.model.within_limits(c) or not problem.use_limits]
    msg = ""
    if not ok:
        # reachable only outside the joint limits: clip the nearest branch, report honestly
        i = _pick(cands, signs, q0, "closest")
        q = np.clip(cands[i], lo, hi)
        sols: list[Array] = []
        reach = False
        closest = None
        msg = "the target needs joint angles outside the limits"
    else:
        good = [cands[i] for i in ok]
        sols = good
        q = good[_pick(good, [signs[i] for i in ok], q0, branch)]
        closest = None if reach else geo.from_plane(closest2)
    return _finish(problem, "two_link", q, sols, reach, closest, t0, msg)


def _solve_three_link(
    problem: Problem, q0: Array, params: ThreeLinkParams, trace: bool, rng: object
) -> SolveResult:
    t0 = time.perf_counter()
    geo, _ = _check_chain(problem, 3, "three_link")
    q0 = problem.model.check_q(q0, "q0")
    g = problem.goals[0]
    s, psi, L = geo.sign, geo.psi, geo.lengths
    l1, l2, l3 = (float(x) for x in L)
    if g.kind is GoalKind.POSE:
        p_t = g.target[:3, 3]
        M = g.target[:3, :3] @ geo.R0.T  # should be a rotation about a by Φ
        Mx = M @ geo.ex
        phis = [math.atan2(float(Mx @ geo.ey), float(Mx @ geo.ex))]
        # a planar arm only turns about its axis a: the angle between M·a and a is the part of
        # the target orientation no configuration reaches (Φ above is its closest rotation)
        tilt = math.acos(max(-1.0, min(1.0, float(geo.axis @ (M @ geo.axis)))))
    else:
        p_t = g.target
        tilt = 0.0
        phi_cur = float(s @ q0)
        phis = [
            phi_cur,
            *(phi_cur + np.linspace(-np.pi, np.pi, 721)[np.argsort(np.abs(np.linspace(-1, 1, 721)))]),
        ]
    t2 = geo.to_plane(p_t)
    off = float((p_t - geo.origin) @ geo.axis) - geo.height
    th1_cur = psi[0] + s[0] * q0[0]
    beta_cur = s[1] * q0[1] + (psi[1] - psi[0])
    best = None
    for phi in phis:
        a3 = psi[2] + phi
        w2 = t2 - l3 * np.array([math.cos(a3), math.sin(a3)])
        branches, closest2, reach = _two_link_plane(
            w2, l1, l2, th1_cur, beta_cur, float(elbow_up_sign(w2, geo.ex, geo.ey))
        )
        if best is None or reach:
            best = (phi, branches, closest2, reach)
        if reach:
            break
    assert best is not None
    phi, branches, closest2, reach = best
    if g.kind is not GoalKind.POSE and not reach:
        # outside the annulus: stretch towards the target (radial closest point), exact
        d = float(np.hypot(*t2))
        Lsum = l1 + l2 + l3
        if d > Lsum:
            u = math.atan2(t2[1], t2[0])
            phi = u - psi[2]
            w2 = t2 * (Lsum - l3) / d
            branches, closest2, _ = _two_link_plane(
                w2, l1, l2, th1_cur, beta_cur, float(elbow_up_sign(w2, geo.ex, geo.ey))
            )
    lo, hi = problem.lower, problem.upper
    cands, signs = [], []
    for th1, beta, sg in branches:
        q = np.empty(3)
        q[0] = s[0] * (th1 - psi[0])
        q[1] = s[1] * (beta - (psi[1] - psi[0]))
        q[2] = s[2] * (phi - s[0] * q[0] - s[1] * q[1])
        q = _into_limits(q, lo, hi) if problem.use_limits else _wrap(q)
        cands.append(q)
        signs.append(sg)
    ok = [i for i, c in enumerate(cands) if problem.model.within_limits(c) or not problem.use_limits]
    reach = reach and abs(off) <= problem.tol_position and tilt <= problem.tol_orientation
    msg = ""
    if tilt > problem.tol_orientation:
        msg = (
            f"the target orientation tilts {tilt:.3g} rad out of the arm's plane (a planar arm only "
            "turns about its axis): unreachable; the end turns to the closest rotation about the axis"
        )
    if not ok:
        q = np.clip(cands[_pick(cands, signs, q0, "closest")], lo, hi)
        sols: list[Array] = []
        reach = False
        msg = "the target needs joint angles outside the limits"
    else:
        sols = [cands[i] for i in ok]
        q = sols[_pick(sols, [signs[i] for i in ok], q0, params.branch)]
    closest = None
    if not reach and g.kind is GoalKind.POSITION:
        closest = None  # reported by make_result from the final site position
    return _finish(problem, "three_link", q, sols, reach, closest, t0, msg)


def _start_analytic(fn):
    from .base import SolverState

    def start(problem: Problem, q0: Array, params: SolverParams) -> SolverState:
        q = problem.model.check_q(q0, "q0").copy()
        q.flags.writeable = False
        return SolverState(q=q, iteration=0, damping=math.nan, error=math.nan, step_norm=0.0, solver=fn.key)

    def step(problem: Problem, state: SolverState, params: SolverParams) -> SolverState:
        if state.done:
            return state
        r = fn(problem, np.array(state.q), params, False, None)
        q = r.q.copy()
        q.flags.writeable = False
        return SolverState(
            q=q,
            iteration=1,
            damping=math.nan,
            error=r.position_error + r.orientation_error,
            step_norm=float(np.linalg.norm(r.q - state.q)),
            solver=fn.key,
            status=r.status,
            memory={"result": r},
        )

    def finish(problem: Problem, state: SolverState, params: SolverParams) -> SolveResult:
        r = state.memory.get("result")
        return r if r is not None else fn(problem, np.array(state.q), params, False, None)

    return start, step, finish


class _Fn:
    def __init__(self, key: str, f) -> None:
        self.key = key
        self.f = f

    def __call__(self, *a):
        return self.f(*a)


def _batch_two_link(
    problem: Problem, Q0: Array, targets: Array | None, params: TwoLinkParams, rng: object
) -> BatchResult:
    """The 2-segment closed form for B targets at once (no Python loop over B).

    Same rules as the single solve: both branches, wrapped into the limits, the one nearest q0
    (or the named elbow) among those within limits; out-of-reach targets get the arm pointed at
    their radially closest reachable point and status UNREACHABLE.
    """
    t0 = time.perf_counter()
    geo, _ = _check_chain(problem, 2, "two_link")
    Q0 = problem.model.check_q(Q0, "Q0")
    if Q0.ndim != 2:
        raise ShapeError(f"Q0 must have shape (B, 2), got {Q0.shape}")
    B = Q0.shape[0]
    ctx = Context.make(problem, SolverParams(), targets)
    if ctx.ev.targets is not None and ctx.ev.targets.shape[0] != B:
        raise ShapeError(f"targets has {ctx.ev.targets.shape[0]} entries but Q0 has {B}")
    tgt = ctx.ev.targets if ctx.ev.targets is not None else np.broadcast_to(problem.goals[0].target, (B, 3))
    l1, l2 = float(geo.lengths[0]), float(geo.lengths[1])
    s, psi = geo.sign, geo.psi
    th1_cur = psi[0] + s[0] * Q0[:, 0]
    beta_cur = (psi[1] - psi[0]) + s[1] * Q0[:, 1]
    t2 = geo.to_plane(tgt)
    off = (tgt - geo.origin) @ geo.axis - geo.height
    d = np.hypot(t2[:, 0], t2[:, 1])
    rmin, rmax = abs(l1 - l2), l1 + l2
    dc = np.clip(d, rmin, rmax)
    safe = d > 1e-12
    ux = np.where(safe, t2[:, 0] / np.where(safe, d, 1.0), np.cos(th1_cur))
    uy = np.where(safe, t2[:, 1] / np.where(safe, d, 1.0), np.sin(th1_cur))
    cx, cy = dc * ux, dc * uy
    reach = (d >= rmin - 1e-12) & (d <= rmax + 1e-12) & (np.abs(off) <= problem.tol_position)
    if l1 * l2 <= 1e-12 * max(1.0, rmax * rmax):
        betas = beta_cur[:, None]
    else:
        c = np.clip((dc * dc - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1.0, 1.0)
        b = np.arccos(c)
        betas = np.stack([b, -b], axis=1)  # (B, 2): β > 0, β < 0
    vx, vy = l1 + l2 * np.cos(betas), l2 * np.sin(betas)
    degenerate = (dc[:, None] <= 1e-12) | (np.hypot(vx, vy) <= 1e-12)
    th1 = np.where(degenerate, th1_cur[:, None], np.arctan2(cy, cx)[:, None] - np.arctan2(vy, vx))
    cand = np.stack([s[0] * (th1 - psi[0]), s[1] * (betas - (psi[1] - psi[0]))], axis=-1)  # (B, k, 2)
    lo, hi = problem.lower, problem.upper
    cand = _into_limits(cand, lo, hi) if problem.use_limits else _wrap(cand)
    valid = problem.model.within_limits(cand) if problem.use_limits else np.ones(cand.shape[:2], bool)
    dist = np.abs(_wrap(cand - Q0[:, None, :])).sum(axis=2)
    if params.branch == "closest" or cand.shape[1] == 1:
        score = dist
    else:
        # column 0 has β > 0: elbow_up where elbow_up_sign is +1, elbow_down where it is −1
        up = elbow_up_sign(np.stack([cx, cy], axis=-1), geo.ex, geo.ey) > 0
        want = np.where(up == (params.branch == ELBOW_UP), 0, 1)
        score = np.where(np.arange(cand.shape[1])[None, :] == want[:, None], 0.0, 1.0) + 1e-9 * dist
    score = np.where(valid, score, np.inf)
    pick = np.argmin(score, axis=1)
    none = ~valid.any(axis=1)
    pick = np.where(none, np.argmin(dist, axis=1), pick)
    q = cand[np.arange(B), pick]
    q = np.clip(q, lo, hi)
    e = ctx.ev.error(q, None if ctx.ev.targets is None else np.arange(B))
    res = ctx.ev.residuals(e)
    conv = ctx.ev.converged(res)
    status = np.empty(B, dtype=object)
    status[:] = Status.STALLED
    status[~(reach & ~none)] = Status.UNREACHABLE
    status[conv] = Status.CONVERGED
    return BatchResult(
        q=q,
        status=status,
        position_error=res[:, 0::2].max(axis=1),
        orientation_error=res[:, 1::2].max(axis=1),
        iterations=np.ones(B, dtype=np.int64),
        within_limits=problem.model.within_limits(q),
        wall_time=time.perf_counter() - t0,
        solver="two_link",
        active_limits=on_limits(problem, q),
    )


def _info(key: str, name: str, desc: str, ptype: type[SolverParams], f, kinds, batch=None) -> SolverInfo:
    fn = _Fn(key, f)
    st, sp, fi = _start_analytic(fn)
    return SolverInfo(
        batch=batch,
        supports_batch=batch is not None,
        key=key,
        name=name,
        description=desc,
        params_type=ptype,
        solve=fn,
        start=st,
        step=sp,
        finish=fi,
        analytic=True,
        needs_chain=True,
        goal_kinds=kinds,
        family="analytic",
    )


solve_two_link = _Fn("two_link", _solve_two_link)
solve_two_link.info = _info(  # type: ignore[attr-defined]
    "two_link",
    "Analytic 2-segment arm",
    "the lecture's closed form: both elbow branches, exact reachability and closest reach",
    TwoLinkParams,
    _solve_two_link,
    (GoalKind.POSITION,),
    _batch_two_link,
)
solve_three_link = _Fn("three_link", _solve_three_link)
solve_three_link.info = _info(  # type: ignore[attr-defined]
    "three_link",
    "Analytic 3-link planar arm",
    "closed form with an end angle: the wrist solved as a 2-segment arm",
    ThreeLinkParams,
    _solve_three_link,
    (GoalKind.POSITION, GoalKind.POSE),
)
