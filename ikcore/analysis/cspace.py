"""Configuration-space sections: error heatmaps over two DOF, singular curves, solver paths,
and the lecture's line section θ = θ0 + c·θ*.

**Error map.** For two chosen q entries (θi, θj) — the others fixed at ``q_base`` — the goal
error ``|f(θ) − target|`` on a W × H grid over their ranges (position residual in m plus
orientation residual in rad, summed over goals like :class:`ikcore.problem.Trace`). Grid layout:
``error[r, c]`` is at ``θi = theta_i[c]``, ``θj = theta_j[r]`` (row 0 = the lowest θj), sample
points include both ends of each range, ``extent = (θi_min, θi_max, θj_min, θj_max)``.

**Singularities.** ``sigma_min`` is the smallest singular value of the task Jacobian over all free
DOF (planar models: their x–z rows) at each grid point; ``singular_mask`` marks
``sigma_min ≤ singular_rel · max(sigma_min)``. When the task has two rows (a planar position goal)
the section map (θi, θj) ↦ task is 2 → 2 and ``det`` is the determinant of its 2 × 2 Jacobian (the
chosen columns); ``singular_curves`` are the exact ``det = 0`` iso-lines (for the 2-link arm, the
stretched and folded arm θ2 = 0, ±π; zero runs lying exactly on the map border are included).
Otherwise rank loss is generically isolated points in a 2D section and the curves outline the
mask.

**Fast path.** For one site goal on a serial chain the grid is separable: with
``T(θi, θj) = L(θi) · V(θj)`` (L the product up to joint j's frame, V from joint j to the site)
every position, joint axis and origin on the grid is one BLAS matmul of a (W·3, 4) by a (4, H)
array — a 256 × 256 map of a 2-link arm costs ≈ 6 ms in all. Other problems use batched FK on the
flattened grid.

**Line section.** The Jacobian-transpose step direction ``θ* = Jᵀ e`` (steepest descent of ½|e|²)
and the 1D section ``θ(c) = θ0 + c·θ*``: the true error against the linearisation
``|e − c J θ*|`` whose minimiser ``c* = (eᵀ J θ*) / |J θ*|²`` is the classic step length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError
from ..kinematics.chain import serial_chain
from ..model import JointKind, Model
from ..problem import GoalKind, Problem, Trace
from ..spatial import log_so3
from ._common import TWO_PI, contour
from ._refine import Task
from .solutions import _reduced_rows

__all__ = ["CSpaceMap", "LineSection", "cspace_map", "cspace_path", "default_range", "line_section"]

Array = NDArray[np.float64]


def default_range(model: Model, k: int) -> tuple[float, float]:
    """Default plotting range of q entry k: revolute → [−π, π] widened to its limits; prismatic →
    its limits padded by 10 % (or [−1, 1] m when unlimited)."""
    lo, hi = float(model.lower[k]), float(model.upper[k])
    if int(model.dof_kind[k]) == int(JointKind.REVOLUTE):
        a = min(lo, -math.pi) if math.isfinite(lo) else -math.pi
        b = max(hi, math.pi) if math.isfinite(hi) else math.pi
        return a, b
    if math.isfinite(lo) and math.isfinite(hi):
        pad = 0.1 * max(hi - lo, 1e-3)
        return lo - pad, hi + pad
    return (lo if math.isfinite(lo) else -1.0), (hi if math.isfinite(hi) else 1.0)


@dataclass(frozen=True, eq=False)
class CSpaceMap:
    """A 2-DOF section of configuration space (see the module docstring for the layout)."""

    dof_i: int
    dof_j: int
    names: tuple[str, str]
    theta_i: Array
    """(W,) sample values of q[dof_i] (columns)."""
    theta_j: Array
    """(H,) sample values of q[dof_j] (rows)."""
    error: Array
    """(H, W) goal error (m + rad)."""
    position_error: Array
    """(H, W) largest position residual over goals (m)."""
    orientation_error: Array
    """(H, W) largest orientation residual over goals (rad)."""
    sigma_min: Array
    """(H, W) smallest singular value of the task Jacobian (free DOF)."""
    det: Array | None
    """(H, W) determinant of the 2 × 2 section Jacobian (two-row tasks only)."""
    singular_mask: NDArray[np.bool_]
    """(H, W) near-singular grid points."""
    singular_curves: list[Array]
    """polylines (k, 2) of (θi, θj) where the Jacobian loses rank."""
    limit_box: tuple[float, float, float, float]
    """(lo_i, hi_i, lo_j, hi_j): the joint limits, clipped to the extent."""
    q_base: Array
    """(nq,) the configuration of the other DOF."""

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(θi_min, θi_max, θj_min, θj_max) of the sample grid."""
        return (
            float(self.theta_i[0]),
            float(self.theta_i[-1]),
            float(self.theta_j[0]),
            float(self.theta_j[-1]),
        )

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W)."""
        return self.error.shape  # type: ignore[return-value]

    def minima(self, max_error: float | None = None) -> Array:
        """Local minima of the error map: (k, 3) rows (θi, θj, error), lowest error first.

        A grid point is a minimum when no 8-neighbour is lower; positions are refined by a
        parabola through the neighbours along each axis. ``max_error`` (default: 2 % of the map's
        error range above its minimum, at least 2 grid steps times the largest slope) filters out
        shallow local minima that are not solutions.
        """
        E = self.error
        H, W = E.shape
        P = np.pad(E, 1, constant_values=np.inf)
        c = P[1:-1, 1:-1]
        is_min = np.ones_like(c, dtype=bool)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                if di == 0 and dj == 0:
                    continue
                nb = P[1 + di : H + 1 + di, 1 + dj : W + 1 + dj]
                is_min &= c <= nb
        if max_error is None:
            lo, hi = float(np.nanmin(E)), float(np.nanmax(E))
            hi_i = float(np.abs(np.diff(self.theta_i)).max()) if W > 1 else 0.0
            hi_j = float(np.abs(np.diff(self.theta_j)).max()) if H > 1 else 0.0
            gi = np.abs(np.diff(E, axis=1)).max() if W > 1 else 0.0
            gj = np.abs(np.diff(E, axis=0)).max() if H > 1 else 0.0
            max_error = max(lo + 0.02 * (hi - lo), lo + 2.0 * float(max(gi, gj)))
            del hi_i, hi_j
        rows, cols = np.nonzero(is_min & (c <= max_error))
        out = []
        for r, k in zip(rows.tolist(), cols.tolist(), strict=True):
            ti = float(self.theta_i[k])
            tj = float(self.theta_j[r])
            if 0 < k < W - 1:
                a, b, d = E[r, k - 1], E[r, k], E[r, k + 1]
                den = a - 2 * b + d
                if den > 0:
                    ti += 0.5 * (a - d) / den * float(self.theta_i[1] - self.theta_i[0])
            if 0 < r < H - 1:
                a, b, d = E[r - 1, k], E[r, k], E[r + 1, k]
                den = a - 2 * b + d
                if den > 0:
                    tj += 0.5 * (a - d) / den * float(self.theta_j[1] - self.theta_j[0])
            out.append((ti, tj, float(E[r, k])))
        out.sort(key=lambda t: t[2])
        return np.array(out, dtype=float).reshape(-1, 3)


# ------------------------------------------------------------------------------------------------
def _motion(revolute: bool, theta: Array) -> Array:
    """(N, 4, 4) joint motions: Rz(θ) or Tz(θ)."""
    N = theta.shape[0]
    M = np.zeros((N, 4, 4))
    M[:, 3, 3] = 1.0
    if revolute:
        c, s = np.cos(theta), np.sin(theta)
        M[:, 0, 0] = c
        M[:, 0, 1] = -s
        M[:, 1, 0] = s
        M[:, 1, 1] = c
        M[:, 2, 2] = 1.0
    else:
        M[:, 0, 0] = M[:, 1, 1] = M[:, 2, 2] = 1.0
        M[:, 2, 3] = theta
    return M


def _separable(
    problem: Problem, q_base: Array, di: int, dj: int, ti: Array, tj: Array, need_R: bool, rows6: list[int]
) -> tuple[Array, Array | None, dict[tuple[int, int], Array]] | None:
    """The grid by the separable fast path, or None when it does not apply.

    Returns site position planes (3, H, W), rotations (H, W, 3, 3) (when ``need_R``) and the
    Jacobian entries ``J[(row, q index)]`` as (H, W) planes (or broadcastable constants) for the
    rows ``rows6`` of ``[vx, vy, vz, wx, wy, wz]``.
    """
    single = problem.single_site()
    if single is None:
        return None
    ch = serial_chain(problem.model, single[0])
    if ch is None:
        return None
    qidx = [int(k) for k in ch.qidx]
    if di not in qidx or dj not in qidx or di == dj:
        return None
    a, b = qidx.index(di), qidx.index(dj)
    swap = a > b
    if swap:
        a, b = b, a
        ta, tb = tj, ti
    else:
        ta, tb = ti, tj
    n = ch.n
    C = ch.C
    Mb = [_motion(bool(ch.revolute[k]), np.array([q_base[qidx[k]]]))[0] for k in range(n)]
    F = [C[0]]  # F[k]: frame of joint k before its motion, at q_base
    for k in range(n):
        F.append(F[-1] @ Mb[k] @ C[k + 1])
    PMa = F[a] @ _motion(bool(ch.revolute[a]), ta)  # (Wa, 4, 4)
    K = [C[a + 1]]  # K[k − a − 1] = C[a+1] M_{a+1} … C[k]  for a < k ≤ b
    for k in range(a + 1, b):
        K.append(K[-1] @ Mb[k] @ C[k + 1])
    S = [C[b + 1]]  # S[k − b − 1] = C[b+1] M_{b+1} … C[k]  for k > b (k = n: the site)
    for k in range(b + 1, n):
        S.append(S[-1] @ Mb[k] @ C[k + 1])
    Mbv = _motion(bool(ch.revolute[b]), tb)  # (Hb, 4, 4)
    La = (PMa @ K[-1])[:, :3, :]  # (Wa, 3, 4): joint b's frame as a function of θa
    LaT = [np.ascontiguousarray(La[:, r, :].T) for r in range(3)]  # (4, Wa)

    def planes(V: Array, col: int) -> list[Array]:
        # (Hb, Wa) planes of (La[w] @ V[h])[r, col] for r = 0, 1, 2: three small BLAS calls
        Vc = np.ascontiguousarray(V[:, :, col])
        return [Vc @ LaT[r] for r in range(3)]

    Vsite = Mbv @ S[-1]
    p = planes(Vsite, 3)
    R = None
    if need_R:
        Rc = [planes(Vsite, c) for c in range(3)]  # Rc[c][r]
        R = np.stack([np.stack([Rc[c][r] for c in range(3)], axis=-1) for r in range(3)], axis=-2)
    Jp: dict[tuple[int, int], Array] = {}
    lin_rows = [r for r in rows6 if r < 3]
    ang_rows = [r - 3 for r in rows6 if r >= 3]
    for k in range(n):
        if k <= a:
            z = [F[k][r, 2] for r in range(3)]
            o = [F[k][r, 3] for r in range(3)]
        elif k <= b:
            Fk = PMa @ K[k - a - 1]
            z = [Fk[None, :, r, 2] for r in range(3)]
            o = [Fk[None, :, r, 3] for r in range(3)]
        else:
            Vk = Mbv @ S[k - b - 1]
            z = planes(Vk, 2)
            o = planes(Vk, 3)
        q = qidx[k]
        if ch.revolute[k]:
            v0 = (o[1] * z[2] - o[2] * z[1], o[2] * z[0] - o[0] * z[2], o[0] * z[1] - o[1] * z[0])
            for r in lin_rows:
                r1, r2 = (r + 1) % 3, (r + 2) % 3
                # (z × p)_r + v0_r, skipping exact zeros of constant axes (planar arms)
                Jp[(r, q)] = _lin_term(z[r1], p[r2], z[r2], p[r1], v0[r])
            for r in ang_rows:
                Jp[(r + 3, q)] = z[r]
        else:
            for r in lin_rows:
                Jp[(r, q)] = z[r]
            for r in ang_rows:
                Jp[(r + 3, q)] = 0.0
    Hb, Wa = tb.shape[0], ta.shape[0]
    P3 = np.stack(p)
    for key, v in Jp.items():
        Jp[key] = np.broadcast_to(v, (Hb, Wa))
    if swap:
        P3 = np.ascontiguousarray(np.swapaxes(P3, 1, 2))
        R = None if R is None else np.ascontiguousarray(np.swapaxes(R, 0, 1))
        Jp = {key: np.ascontiguousarray(v.T) for key, v in Jp.items()}
    return P3, R, Jp


def _lin_term(a: Array | float, x: Array, b: Array | float, y: Array, c: Array | float) -> Array:
    """``a x − b y + c`` on (H, W) planes, skipping products with a constant exactly 0."""
    out: Array | None = None
    if not (np.ndim(a) == 0 and float(a) == 0.0):
        out = a * x
    if not (np.ndim(b) == 0 and float(b) == 0.0):
        out = -(b * y) if out is None else out - b * y
    if out is None:
        return np.broadcast_to(np.asarray(c, dtype=float), x.shape)
    if np.ndim(c) == 0:
        if float(c) != 0.0:
            out += c
        return out
    return out + c


def _sigma_min_planes(G: list[list[Array]]) -> Array:
    """Smallest singular value from the Gram matrix planes ``G[r][s]`` (m × m, symmetric, each
    (H, W)): closed forms for m ≤ 3 (the trigonometric solution of the characteristic cubic),
    eigvalsh otherwise."""
    m = len(G)
    if m == 1:
        return np.sqrt(np.maximum(G[0][0], 0.0))
    if m == 2:
        a, b, c = G[0][0], G[0][1], G[1][1]
        tr = 0.5 * (a + c)
        disc = np.sqrt(np.maximum(0.25 * (a - c) ** 2 + b * b, 0.0))
        return np.sqrt(np.maximum(tr - disc, 0.0))
    if m == 3:
        a11, a12, a13 = G[0][0], G[0][1], G[0][2]
        a22, a23, a33 = G[1][1], G[1][2], G[2][2]
        q = (a11 + a22 + a33) / 3.0
        p1 = a12 * a12 + a13 * a13 + a23 * a23
        b11, b22, b33 = a11 - q, a22 - q, a33 - q
        p2 = b11 * b11 + b22 * b22 + b33 * b33 + 2.0 * p1
        pp = np.sqrt(np.maximum(p2 / 6.0, 0.0))
        safe = np.where(pp > 1e-300, pp, 1.0)
        detB = (
            b11 * (b22 * b33 - a23 * a23) - a12 * (a12 * b33 - a23 * a13) + a13 * (a12 * a23 - b22 * a13)
        ) / (safe**3)
        r = np.clip(0.5 * detB, -1.0, 1.0)
        phi = np.arccos(r) / 3.0
        lam_min = q + 2.0 * pp * np.cos(phi + 2.0 * math.pi / 3.0)
        lam_min = np.where(pp > 1e-300, lam_min, q)
        return np.sqrt(np.maximum(lam_min, 0.0))
    A = np.stack([np.stack(row, axis=-1) for row in G], axis=-2)
    w = np.linalg.eigvalsh(A)
    return np.sqrt(np.maximum(w[..., 0], 0.0))


def _border_zeros(det: Array, ti: Array, tj: Array) -> list[Array]:
    """Runs of the grid border where det vanishes (e.g. θ2 = ±π on a [−π, π] map): the contour
    tracer cannot see a zero line that lies exactly on the border."""
    tol = 1e-9 * max(float(np.abs(det).max()), 1e-300)
    out: list[Array] = []
    for vals, xs, ys in (
        (det[0], ti, np.full_like(ti, tj[0])),
        (det[-1], ti, np.full_like(ti, tj[-1])),
        (det[:, 0], np.full_like(tj, ti[0]), tj),
        (det[:, -1], np.full_like(tj, ti[-1]), tj),
    ):
        z = np.abs(vals) <= tol
        if z.sum() < 2:
            continue
        idx = np.flatnonzero(z)
        for run in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1):
            if run.size >= 2:
                out.append(np.stack([xs[run], ys[run]], axis=1))
    return out


def cspace_map(
    problem: Problem,
    dof_i: int | str,
    dof_j: int | str,
    q_base: ArrayLike,
    resolution: int | tuple[int, int] = 256,
    ranges: tuple[tuple[float, float], tuple[float, float]] | None = None,
    *,
    singular_rel: float = 0.02,
) -> CSpaceMap:
    """Error heatmap, singularities and limit box of a 2-DOF section (module docstring).

    ``dof_i`` / ``dof_j``: q indices or DOF names (``model.dof_names``); ``resolution``: W = H, or
    (W, H); ``ranges``: ((θi_min, θi_max), (θj_min, θj_max)), default :func:`default_range`.
    """
    model = problem.model
    di, dj = _dof(model, dof_i), _dof(model, dof_j)
    if di == dj:
        raise InputError(f"dof_i and dof_j must differ (both are {model.dof_names[di]!r})")
    qb = model.check_q(q_base)
    if qb.ndim != 1:
        raise InputError(f"q_base must be one configuration of shape ({model.nq},)")
    if isinstance(resolution, tuple):
        W, H = int(resolution[0]), int(resolution[1])
    else:
        W = H = int(resolution)
    if W < 2 or H < 2 or W * H > 4_000_000:
        raise InputError(f"resolution {resolution!r} must be >= 2 per axis and at most 4e6 cells")
    ri, rj = ranges if ranges is not None else (default_range(model, di), default_range(model, dj))
    for r, k in ((ri, di), (rj, dj)):
        if not (len(r) == 2 and math.isfinite(r[0]) and math.isfinite(r[1]) and r[1] > r[0]):
            raise InputError(f"range for {model.dof_names[k]!r} must be (min, max) finite with max > min")
    ti = np.linspace(float(ri[0]), float(ri[1]), W)
    tj = np.linspace(float(rj[0]), float(rj[1]), H)
    need_R = any(g.has_orientation for g in problem.goals)
    task = Task(problem)
    rows = _reduced_rows(problem)
    n_rows = problem.rows
    row_list = list(range(n_rows)) if rows is None else [int(r) for r in rows]
    free = [int(k) for k in np.flatnonzero(~task.locked)]
    g0 = problem.goals[0]
    offset6 = {GoalKind.POSITION: 0, GoalKind.ORIENTATION: 3, GoalKind.POSE: 0}.get(g0.kind, 0)
    sep = (
        _separable(problem, qb, di, dj, ti, tj, need_R, [offset6 + r for r in row_list])
        if problem.single_site() is not None
        else None
    )
    Jrows: list[list[Array]]
    if sep is not None:
        P3, R, Jp = sep
        zero = np.zeros((H, W))
        if g0.kind is GoalKind.POSITION:
            d = [g0.target[r] - P3[r] for r in range(3)]
            pos = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
            rot = zero
        elif g0.kind is GoalKind.ORIENTATION:
            rot = np.linalg.norm(log_so3(g0.target @ np.swapaxes(R, -1, -2)), axis=-1)
            pos = zero
        else:
            d = [g0.target[r, 3] - P3[r] for r in range(3)]
            pos = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
            rot = np.linalg.norm(log_so3(g0.target[:3, :3] @ np.swapaxes(R, -1, -2)), axis=-1)
        zq = np.zeros((H, W))
        Jrows = [[Jp.get((offset6 + r, k), zq) * math.sqrt(g0.weight) for k in free] for r in row_list]
    else:
        Q = np.tile(qb, (H * W, 1))
        TI, TJ = np.meshgrid(ti, tj)
        Q[:, di] = TI.ravel()
        Q[:, dj] = TJ.ravel()
        pos_l, rot_l, J_l = [], [], []
        for k in range(0, Q.shape[0], 16_384):
            _, Jc, pc, rc = task(Q[k : k + 16_384])
            pos_l.append(pc)
            rot_l.append(rc)
            J_l.append(Jc)
        pos = np.concatenate(pos_l).reshape(H, W)
        rot = np.concatenate(rot_l).reshape(H, W)
        J = np.concatenate(J_l)
        Jrows = [[np.ascontiguousarray(J[:, r, k]).reshape(H, W) for k in free] for r in row_list]
    m = len(Jrows)
    nf = len(free)
    det = None
    if m == 2 and di in free and dj in free:
        ci, cj = free.index(di), free.index(dj)
        det = Jrows[0][ci] * Jrows[1][cj] - Jrows[0][cj] * Jrows[1][ci]
    if m == 2 and nf == 2 and det is not None:
        # square 2 × 2: σ_min σ_max = |det|, σ_min² + σ_max² = |J|_F²
        f = Jrows[0][0] ** 2 + Jrows[0][1] ** 2 + Jrows[1][0] ** 2 + Jrows[1][1] ** 2
        smin = np.sqrt(np.maximum(0.5 * (f - np.sqrt(np.maximum(f * f - 4.0 * det * det, 0.0))), 0.0))
        G = []
    elif m <= nf:
        G = [[sum(Jrows[r][k] * Jrows[s][k] for k in range(nf)) for s in range(m)] for r in range(m)]
    else:
        G = [[sum(Jrows[r][k] * Jrows[r][l] for r in range(m)) for l in range(nf)] for k in range(nf)]
    if G:
        smin = _sigma_min_planes(G)
    elif not (m == 2 and nf == 2 and det is not None):
        smin = np.zeros((H, W))
    thr = singular_rel * max(float(smin.max()), 1e-300)
    mask = smin <= thr
    if det is not None:
        curves = contour(det, 0.0, ti, tj) + _border_zeros(det, ti, tj)
    else:
        curves = contour(-smin, -thr, ti, tj)
    lo_i = max(float(model.lower[di]), float(ti[0]))
    hi_i = min(float(model.upper[di]), float(ti[-1]))
    lo_j = max(float(model.lower[dj]), float(tj[0]))
    hi_j = min(float(model.upper[dj]), float(tj[-1]))
    return CSpaceMap(
        dof_i=di,
        dof_j=dj,
        names=(model.dof_names[di], model.dof_names[dj]),
        theta_i=ti,
        theta_j=tj,
        error=pos + rot,
        position_error=pos,
        orientation_error=rot,
        sigma_min=smin,
        det=det,
        singular_mask=mask,
        singular_curves=curves,
        limit_box=(lo_i, hi_i, lo_j, hi_j),
        q_base=qb.copy(),
    )


def _dof(model: Model, d: int | str) -> int:
    if isinstance(d, str):
        if d in model.dof_names:
            return model.dof_names.index(d)
        raise InputError(f"unknown DOF {d!r}; valid: {', '.join(model.dof_names)}")
    k = int(d)
    if not 0 <= k < model.nq:
        raise InputError(f"DOF index {d} out of range 0..{model.nq - 1} ({', '.join(model.dof_names)})")
    return k


def cspace_path(cmap: CSpaceMap, trace: Trace | ArrayLike, *, wrap: bool = True) -> list[Array]:
    """A solver's iterates in the map's coordinates: polylines (k, 2) of (θi, θj).

    ``trace`` is a :class:`~ikcore.problem.Trace` or an array (k, nq) of configurations. With
    ``wrap``, an axis whose range spans at least 2π maps angles into the range modulo 2π and the
    path is split where it jumps across (so it is drawn without a line across the map).
    """
    Q = np.asarray(trace.q if isinstance(trace, Trace) else trace, dtype=float)
    if Q.ndim != 2 or Q.shape[1] <= max(cmap.dof_i, cmap.dof_j):
        raise InputError(f"trace must be (k, nq) configurations, got shape {Q.shape}")
    xy = Q[:, [cmap.dof_i, cmap.dof_j]].copy()
    if xy.shape[0] == 0:
        return []
    cuts = np.zeros(xy.shape[0], dtype=bool)
    if wrap:
        for ax, t in ((0, cmap.theta_i), (1, cmap.theta_j)):
            lo, hi = float(t[0]), float(t[-1])
            if hi - lo >= TWO_PI - 1e-9:
                xy[:, ax] = lo + np.mod(xy[:, ax] - lo, TWO_PI)
                jumps = np.abs(np.diff(xy[:, ax])) > math.pi
                cuts[1:] |= jumps
    starts = np.flatnonzero(cuts)
    return [seg for seg in np.split(xy, starts) if seg.shape[0] > 0]


# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LineSection:
    """The 1D section θ(c) = θ0 + c·θ* (see the module docstring). Shapes (n,) / (n, nq)."""

    c: Array
    q: Array
    error: Array
    """(n,) true error (m + rad) along the line."""
    linear_error: Array
    """(n,) error predicted by the linearisation |e − c J θ*|."""
    direction: Array
    """(nq,) θ*: Jᵀ e by default."""
    c_linear: float
    """minimiser of the linearised error (the Jacobian-transpose step length); NaN if J θ* = 0."""
    c_best: float
    """the sampled c with the lowest true error."""


def line_section(
    problem: Problem,
    q0: ArrayLike,
    direction: ArrayLike | None = None,
    *,
    c_range: tuple[float, float] | None = None,
    n: int = 201,
) -> LineSection:
    """Error along ``θ0 + c·θ*`` for c in ``c_range`` (default [0, 2 c*], or [0, 1] when c* is
    undefined); ``direction`` θ* defaults to the Jacobian-transpose direction Jᵀ e."""
    model = problem.model
    q = model.check_q(q0)
    if q.ndim != 1:
        raise InputError(f"q0 must be one configuration of shape ({model.nq},)")
    task = Task(problem)
    e, J, _, _ = task(q[None])
    e, J = e[0], J[0]
    d = J.T @ e if direction is None else np.asarray(direction, dtype=float).reshape(model.nq)
    if not np.all(np.isfinite(d)):
        raise InputError("direction must be finite")
    Jd = J @ d
    den = float(Jd @ Jd)
    c_lin = float(e @ Jd) / den if den > 1e-300 else math.nan
    if c_range is None:
        c_range = (0.0, 2.0 * c_lin) if math.isfinite(c_lin) and c_lin > 0 else (0.0, 1.0)
    c = np.linspace(float(c_range[0]), float(c_range[1]), max(int(n), 2))
    Q = q + c[:, None] * d
    _, _, pos, rot = task(Q)
    lin = np.linalg.norm(e[None, :] - c[:, None] * Jd[None, :], axis=-1)
    err = pos + rot
    return LineSection(c, Q, err, lin, d, c_lin, float(c[int(np.argmin(err))]))
