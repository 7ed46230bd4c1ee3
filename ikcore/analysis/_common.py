"""Shared helpers of :mod:`ikcore.analysis`: angle wrapping, configuration distances, task rows,
contour extraction (marching squares) and the planar-chain geometry of x–z models."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..cache import derived
from ..errors import InputError
from ..kinematics.chain import serial_chain
from ..kinematics.planar import PlanarGeometry
from ..kinematics.planar import planar_geometry as kin_planar_geometry
from ..model import JointKind, Model

Array = NDArray[np.float64]

TWO_PI = 2.0 * math.pi


def wrap_angle(a: ArrayLike) -> Array:
    """Angles wrapped into [−π, π)."""
    return (np.asarray(a, dtype=float) + math.pi) % TWO_PI - math.pi


def revolute_mask(model: Model) -> NDArray[np.bool_]:
    """(nq,) True for q entries of revolute joints (the entries that wrap by 2π)."""
    return np.asarray(model.dof_kind) == int(JointKind.REVOLUTE)


def wrap_mask(model: Model, use_limits: bool = True) -> NDArray[np.bool_]:
    """(nq,) the q entries whose differences wrap modulo 2π: revolute entries, except (when
    ``use_limits``) those whose limits span less than 2π — between two values inside such
    limits the joint must travel the plain difference, it cannot go round."""
    rev = revolute_mask(model)
    if not use_limits:
        return rev
    span = np.asarray(model.upper, dtype=float) - np.asarray(model.lower, dtype=float)
    return rev & ~(span < TWO_PI)


def config_delta(model: Model, qa: ArrayLike, qb: ArrayLike, use_limits: bool = True) -> Array:
    """``qb − qa`` with the :func:`wrap_mask` entries wrapped into [−π, π): (..., nq).

    A revolute joint at θ and at θ + 2π puts every body in the same place, so the two are the same
    solution. Ball / free rotation entries are compared as plain rotation-vector differences.
    """
    d = np.array(np.asarray(qb, dtype=float) - np.asarray(qa, dtype=float))
    w = wrap_mask(model, use_limits)
    if w.any():
        d[..., w] = wrap_angle(d[..., w])
    return d


def config_distance(
    model: Model, qa: ArrayLike, qb: ArrayLike, ord: float = 2, use_limits: bool = True
) -> Array:
    """Norm (``ord`` 2 or ``np.inf``) of :func:`config_delta` over the last axis (rad / m)."""
    return np.linalg.norm(config_delta(model, qa, qb, use_limits), ord=ord, axis=-1)


def sampling_bounds(model: Model, span: float = math.pi, use_limits: bool = True) -> tuple[Array, Array]:
    """Finite per-entry bounds: the limits (unless ``use_limits`` is False), or ±span (rad) for an
    unlimited revolute / ball / free-rotation entry and ±1 m for an unlimited prismatic /
    free-translation entry."""
    kind = np.asarray(model.dof_kind)
    lin = kind == int(JointKind.PRISMATIC)
    free = np.flatnonzero(kind == int(JointKind.FREE))
    if free.size:
        # the first three entries of each free joint are its translation
        starts = np.asarray(model.q_start)[np.asarray(model.dof_joint)[free]]
        lin[free[(free - starts) < 3]] = True
    half = np.where(lin, 1.0, span)
    lo = np.where(np.isfinite(model.lower) & use_limits, model.lower, -half)
    hi = np.where(np.isfinite(model.upper) & use_limits, model.upper, half)
    return lo, hi


def as_point(point: ArrayLike, what: str = "point") -> Array:
    """A finite float point of shape (2,) or (3,)."""
    p = np.asarray(point, dtype=float).reshape(-1)
    if p.shape not in ((2,), (3,)) or not np.all(np.isfinite(p)):
        raise InputError(f"{what} must be 2 or 3 finite numbers, got {np.asarray(point).tolist()}")
    return p


def resolve_site(model: Model, site: str | int | None) -> int:
    """A site index; None means the model's first site (its end effector by convention)."""
    if site is None:
        if model.ns == 0:
            raise InputError(f"model {model.name!r} has no sites; add one with ModelBuilder.add_site")
        return 0
    return model.site_index(site)


# ------------------------------------------------------------------------------------------------
# Contours (marching squares)
# ------------------------------------------------------------------------------------------------
# cell corners: bit 1 = (i, j), 2 = (i, j+1), 4 = (i+1, j+1), 8 = (i+1, j); edges: 0 bottom
# (i, j)-(i, j+1), 1 right (i, j+1)-(i+1, j+1), 2 top (i+1, j)-(i+1, j+1), 3 left (i, j)-(i+1, j)
_CASES: dict[int, tuple[tuple[int, int], ...]] = {
    1: ((3, 0),),
    2: ((0, 1),),
    3: ((3, 1),),
    4: ((1, 2),),
    5: ((3, 0), (1, 2)),
    6: ((0, 2),),
    7: ((3, 2),),
    8: ((2, 3),),
    9: ((0, 2),),
    10: ((0, 1), (2, 3)),
    11: ((1, 2),),
    12: ((3, 1),),
    13: ((0, 1),),
    14: ((3, 0),),
}


def contour(field: ArrayLike, level: float, x: ArrayLike, y: ArrayLike) -> list[Array]:
    """Iso-lines ``field == level`` of a sampled field as polylines.

    ``field`` is (H, W) with ``field[i, j]`` sampled at ``(x[j], y[i])``. Returns a list of
    (k, 2) arrays of (x, y) points, linearly interpolated along the grid edges; closed curves
    repeat their first point at the end. NaN samples count as below the level.
    """
    F = np.asarray(field, dtype=float)
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    H, W = F.shape
    if H < 2 or W < 2:
        return []
    has_nan = bool(np.isnan(F).any())
    above = (np.nan_to_num(F, nan=-np.inf) if has_nan else F) > level
    code = (above[:-1, :-1] * 1 + above[:-1, 1:] * 2 + above[1:, 1:] * 4 + above[1:, :-1] * 8).astype(
        np.int64
    )
    ii, jj = np.nonzero((code > 0) & (code < 15))
    if ii.size == 0:
        return []
    Fv = np.nan_to_num(F, nan=level - 1.0) if has_nan else F
    cc = code[ii, jj]
    seg_i, seg_j, e0s, e1s = [], [], [], []
    for s in (0, 1):
        sel = _NSEG[cc] > s
        seg_i.append(ii[sel])
        seg_j.append(jj[sel])
        e0s.append(_E0[cc[sel], s])
        e1s.append(_E1[cc[sel], s])
    si = np.concatenate(seg_i)
    sj = np.concatenate(seg_j)

    def edge_points(e: NDArray[np.int64]) -> tuple[NDArray[np.int64], Array, Array]:
        horiz = (e == 0) | (e == 2)
        r = si + (e == 2)  # row of a horizontal edge
        c = sj + (e == 1)  # column of a vertical edge
        ah = Fv[r, sj]
        bh = Fv[r, np.minimum(sj + 1, W - 1)]
        av = Fv[si, c]
        bv = Fv[np.minimum(si + 1, H - 1), c]
        A = np.where(horiz, ah, av)
        Bv = np.where(horiz, bh, bv)
        den = Bv - A
        t = np.clip(np.where(den != 0, (level - A) / np.where(den != 0, den, 1.0), 0.5), 0.0, 1.0)
        xj = x[sj]
        xj1 = x[np.minimum(sj + 1, W - 1)]
        yi = y[si]
        yi1 = y[np.minimum(si + 1, H - 1)]
        px = np.where(horiz, xj + t * (xj1 - xj), x[c])
        py = np.where(horiz, y[r], yi + t * (yi1 - yi))
        ids = np.where(horiz, 2 * (r * W + sj), 2 * (si * W + c) + 1)
        return ids, px, py

    k0, x0, y0 = edge_points(np.concatenate(e0s))
    k1, x1, y1 = edge_points(np.concatenate(e1s))
    ids, inv = np.unique(np.concatenate([k0, k1]), return_inverse=True)
    S = k0.shape[0]
    n0, n1 = inv[:S], inv[S:]  # compact node of each segment end
    px = np.empty(ids.shape[0])
    py = np.empty(ids.shape[0])
    px[inv] = np.concatenate([x0, x1])
    py[inv] = np.concatenate([y0, y1])
    # each node (a grid edge crossing) touches one or two segments
    ends = np.concatenate([n0, n1])
    segi = np.concatenate([np.arange(S), np.arange(S)])
    order = np.argsort(ends, kind="stable")
    deg = np.bincount(ends, minlength=ids.shape[0])
    first = np.concatenate([[0], np.cumsum(deg)[:-1]])
    slot_a = segi[order][first].tolist()
    slot_b = np.where(deg > 1, segi[order][np.minimum(first + 1, 2 * S - 1)], -1).tolist()
    seg0, seg1 = n0.tolist(), n1.tolist()
    used = [False] * S
    lines: list[Array] = []
    # start at open ends first (nodes with one segment), then close the loops
    starts = np.concatenate([np.flatnonzero(deg == 1), np.flatnonzero(deg > 1)]).tolist()
    for start in starts:
        for s0 in (slot_a[start], slot_b[start]):
            if s0 < 0 or used[s0]:
                continue
            chain = [start]
            cur, s_cur = start, s0
            while True:
                used[s_cur] = True
                nxt = seg1[s_cur] if seg0[s_cur] == cur else seg0[s_cur]
                chain.append(nxt)
                cur = nxt
                a_, b_ = slot_a[cur], slot_b[cur]
                if not used[a_]:
                    s_cur = a_
                elif b_ >= 0 and not used[b_]:
                    s_cur = b_
                else:
                    break
            c = np.array(chain)
            lines.append(np.stack([px[c], py[c]], axis=1))
    return lines


_NSEG = np.array([len(_CASES.get(c, ())) for c in range(16)], dtype=np.int64)
_E0 = np.array([[(*_CASES.get(c, ()), (0, 0), (0, 0))[s][0] for s in (0, 1)] for c in range(16)])
_E1 = np.array([[(*_CASES.get(c, ()), (0, 0), (0, 0))[s][1] for s in (0, 1)] for c in range(16)])


def mask_outline(mask: ArrayLike, x: ArrayLike, y: ArrayLike) -> list[Array]:
    """Outline polylines of a boolean (H, W) mask sampled at cell centres ``(x[j], y[i])``.

    The curve runs half way between reachable and unreachable cell centres (the 0.5 level of the
    mask, padded with one empty ring so regions touching the border are closed too).
    """
    M = np.asarray(mask, dtype=float)
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    dx = x[1] - x[0] if x.size > 1 else 1.0
    dy = y[1] - y[0] if y.size > 1 else 1.0
    P = np.pad(M, 1)
    xp = np.concatenate([[x[0] - dx], x, [x[-1] + dx]])
    yp = np.concatenate([[y[0] - dy], y, [y[-1] + dy]])
    return contour(P, 0.5, xp, yp)


# ------------------------------------------------------------------------------------------------
# Planar chains (x–z plane)
# ------------------------------------------------------------------------------------------------
def planar_geometry(model: Model, site: int) -> PlanarGeometry | None:
    """The :class:`~ikcore.kinematics.planar.PlanarGeometry` of a site whose chain turns about ±y
    in one x–z plane (angles ψ from +z towards +x, :attr:`~PlanarGeometry.base` and
    :attr:`~PlanarGeometry.y` in world x, z and y), or None.

    Checked numerically: the closed form must reproduce the kinematics at a few random poses.
    """
    return derived(model, f"analysis_planar_{site}", lambda: _planar(model, site))


def _planar(model: Model, site: int) -> PlanarGeometry | None:
    geo = kin_planar_geometry(model, site, normal=(0.0, 1.0, 0.0))
    ch = serial_chain(model, site)
    if geo is None or ch is None:
        return None
    scale = max(1.0, float(geo.lengths.sum()))
    if abs(geo.height) > 1e-9 * scale:  # every joint and the site in one plane y = const
        return None
    rng = np.random.default_rng(12345)
    Q = rng.uniform(-3, 3, (4, model.nq))
    T, _ = ch.evaluate(Q)
    if not np.allclose(geo.tip(Q), geo.to_plane(T[:, :3, 3]), atol=1e-9 * scale):
        return None
    if not np.allclose(T[:, 1, 3], geo.y, atol=1e-9 * scale):
        return None
    ang = geo.phi_site + Q[:, geo.qidx] @ geo.sign
    ok_sin = np.allclose(np.sin(ang), T[:, 0, 2], atol=1e-9)
    if math.isfinite(geo.phi_site) and not (ok_sin and np.allclose(np.cos(ang), T[:, 2, 2], atol=1e-9)):
        return None
    return geo
