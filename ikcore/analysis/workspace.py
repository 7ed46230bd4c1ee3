"""Reachable and infeasible regions: the exact 2-link region and sampled maps for any model.

Exact region (2-link planar arm). With link lengths l1, l2, the absolute angle ψ1 of link 1 and
the relative elbow angle ψ2 (both from the +z axis towards +x, the lecture's convention; for
:func:`ikcore.presets.two_link_arm` ψ1 = θ1 and ψ2 = θ2), the tip is

    p = base + l1 u(ψ1) + l2 u(ψ1 + ψ2),    u(a) = (sin a, cos a)  in (x, z).

Without limits the reachable set is the annulus |l1 − l2| ≤ |p − base| ≤ l1 + l2. With limits
ψ1 ∈ [a1, b1], ψ2 ∈ [a2, b2] it is the image of that rectangle, whose boundary lies on

* the images of the rectangle's edges: ψ2 = a2, b2 (arcs about the base of radius
  r(ψ2) = √(l1² + l2² + 2 l1 l2 cos ψ2)) and ψ1 = a1, b1 (arcs of radius l2 about the elbow);
* the images of the singular lines ψ2 = 0 (outer circle l1 + l2) and ψ2 = π (inner circle
  |l1 − l2|) where they cross the rectangle.

:class:`TwoLinkRegion` keeps these arcs (every one lies inside the region, and the boundary is a
subset of their union, so the distance to the region is the distance to the nearest arc) and an
exact membership test: solve the elbow ``cos ψ2 = (r² − l1² − l2²) / (2 l1 l2)``, both signs,
then ``ψ1 = atan2(p_x, p_z) − atan2(l2 sin ψ2, l1 + l2 cos ψ2)`` and check both ranges (mod 2π).

Sampled maps (any model). Batched forward kinematics of many random configurations within the
limits (uniform; unlimited revolute entries in [−π, π], unlimited prismatic ones in [−1, 1] m),
binned into a 2D grid (:class:`ReachMap2D`, planar models in the x–z plane or a slice of a
spatial model) or a voxel grid (:class:`ReachVoxels`). A cell is *reachable* when a sample fell in
it; its *dexterity* is the fraction of orientation bins hit there (in-plane angle bins for planar
models, approach-direction bins — a cube map of the site's z axis — in 3D). Sampling misses thin
or rarely-hit regions: the maps are an inner approximation at the given resolution.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError
from ..kinematics.chain import serial_chain
from ..model import Model
from ._common import (
    TWO_PI,
    PlanarGeometry,
    as_point,
    mask_outline,
    planar_geometry,
    resolve_site,
    sampling_bounds,
)

__all__ = [
    "CELL_IK_REACHED",
    "CELL_NOT_SAMPLED",
    "CELL_SAMPLED",
    "CELL_UNREACHABLE",
    "Arc",
    "ReachMap2D",
    "ReachQuery",
    "ReachVoxels",
    "TwoLinkRegion",
    "enclosed_cells",
    "reach_extent",
    "reachability_map_2d",
    "reachability_query",
    "reachability_voxels",
    "sample_site_points",
    "two_link_region",
    "verify_empty_cells",
    "workspace",
]

Array = NDArray[np.float64]

#: Orientation bins: planar in-plane angles, and 6 faces × 3 × 3 approach directions in 3D.
PLANAR_ORIENTATION_BINS = 36
CUBE_BINS_PER_FACE = 3


def _u(a: ArrayLike) -> Array:
    a = np.asarray(a, dtype=float)
    return np.stack([np.sin(a), np.cos(a)], axis=-1)


def _in_range(a: ArrayLike, lo: float, hi: float, tol: float) -> NDArray[np.bool_]:
    """True where angle a lies in [lo, hi] modulo 2π (± tol)."""
    if hi - lo >= TWO_PI - 1e-12:
        return np.ones(np.shape(a), dtype=bool)
    k = np.mod(np.asarray(a, dtype=float) - (lo - tol), TWO_PI)
    return k <= (hi - lo) + 2 * tol


# ------------------------------------------------------------------------------------------------
# Exact 2-link region
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Arc:
    """A circular arc in the (x, z) plane: ``centre + radius · u(α)``, α from ``start`` to ``end``.

    ``end − start`` is in [0, 2π]; ``kind`` is ``"outer"``, ``"inner"`` (the singular circles),
    ``"elbow_limit"`` (ψ2 at a limit) or ``"shoulder_limit"`` (ψ1 at a limit).
    """

    centre: Array
    radius: float
    start: float
    end: float
    kind: str

    def points(self, n: int = 64) -> Array:
        """(n, 2) points along the arc (x, z)."""
        a = np.linspace(self.start, self.end, max(int(n), 2))
        return self.centre + self.radius * _u(a)

    def closest(self, P: Array) -> Array:
        """(..., 2) closest points of the arc to points P (..., 2)."""
        d = P - self.centre
        if self.radius <= 0.0:
            return np.broadcast_to(self.centre, P.shape).copy()
        beta = np.arctan2(d[..., 0], d[..., 1])
        on = _in_range(beta, self.start, self.end, 0.0)
        c_on = self.centre + self.radius * _u(beta)
        e0 = self.centre + self.radius * _u(self.start)
        e1 = self.centre + self.radius * _u(self.end)
        d0 = np.linalg.norm(P - e0, axis=-1)
        d1 = np.linalg.norm(P - e1, axis=-1)
        ends = np.where((d0 <= d1)[..., None], e0, e1)
        return np.where(on[..., None], c_on, ends)


def _norm_range(lo: float, hi: float) -> tuple[float, float, bool]:
    """A finite angle interval [lo, hi] (full circle for unlimited or ≥ 2π spans)."""
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi - lo >= TWO_PI:
        return -math.pi, math.pi, True
    return float(lo), float(hi), False


@dataclass(frozen=True, eq=False)
class TwoLinkRegion:
    """The exact reachable region of a 2-link planar arm (see the module docstring).

    Angles are ψ1 (absolute angle of link 1) and ψ2 (elbow, relative); ranges are in those
    angles. Points are (x, z) in the arm's plane (3-vectors are accepted: their y is ignored for
    membership and added to distances by :func:`reachability_query`).
    """

    l1: float
    l2: float
    base: Array = field(default_factory=lambda: np.zeros(2))
    range1: tuple[float, float] = (-math.pi, math.pi)
    range2: tuple[float, float] = (-math.pi, math.pi)
    full1: bool = True
    full2: bool = True
    y: float = 0.0
    """the plane's y (m)."""
    geometry: PlanarGeometry | None = None
    """the model geometry it came from (maps ψ ↔ q), if any."""

    @property
    def r_min(self) -> float:
        """Inner radius of the unlimited annulus |l1 − l2| (m)."""
        return abs(self.l1 - self.l2)

    @property
    def r_max(self) -> float:
        """Outer radius of the unlimited annulus l1 + l2 (m)."""
        return self.l1 + self.l2

    @property
    def limited(self) -> bool:
        """True when a joint limit cuts the annulus."""
        return not (self.full1 and self.full2)

    @cached_property
    def arcs(self) -> tuple[Arc, ...]:
        """Arcs containing the region's boundary (all inside the region)."""
        l1, l2, c = self.l1, self.l2, self.base
        a1, b1 = self.range1
        a2, b2 = self.range2
        arcs: list[Arc] = []

        def elbow_arc(psi2: float, kind: str) -> Arc:
            r = math.sqrt(max(l1 * l1 + l2 * l2 + 2 * l1 * l2 * math.cos(psi2), 0.0))
            g = math.atan2(l2 * math.sin(psi2), l1 + l2 * math.cos(psi2)) if r > 0 else 0.0
            return Arc(c.copy(), r, a1 + g, b1 + g, kind)

        if not self.full2:
            arcs += [elbow_arc(a2, "elbow_limit"), elbow_arc(b2, "elbow_limit")]
        if not self.full1:
            for psi1 in (a1, b1):
                arcs.append(Arc(c + l1 * _u(psi1), l2, psi1 + a2, psi1 + b2, "shoulder_limit"))
        for psi2, kind in ((0.0, "outer"), (math.pi, "inner")):
            if self.full2 or _in_range(psi2, a2, b2, 0.0):
                arcs.append(elbow_arc(psi2, kind))
        return tuple(arcs)

    # -- membership ------------------------------------------------------------------------------
    def _plane(self, points: ArrayLike) -> Array:
        P = np.asarray(points, dtype=float)
        if P.shape[-1] == 3:
            P = P[..., [0, 2]]
        if P.shape[-1] != 2:
            raise InputError(f"points must have 2 (x, z) or 3 (x, y, z) coordinates, got {P.shape}")
        return P

    def angles(self, point: ArrayLike, tol: float = 1e-9) -> Array:
        """All (ψ1, ψ2) placing the tip at ``point`` within the ranges: (k, 2), k ∈ {0, 1, 2}.

        Two elbow branches (ψ2 ≥ 0 first); one at the singular circles; none when unreachable. At
        the degenerate r = 0 of equal links every ψ1 works: the one nearest the middle of its
        range is returned.
        """
        P = self._plane(point).reshape(2)
        d = P - self.base
        r = float(np.hypot(d[0], d[1]))
        l1, l2 = self.l1, self.l2
        scale = max(l1 + l2, 1e-12)
        out = []
        if l1 * l2 <= 1e-300:
            # a link of zero length: the tip moves on the circle of radius l1 + l2 (or stays put)
            if abs(r - (l1 + l2)) > tol * scale:
                return np.zeros((0, 2))
            mid1 = 0.5 * (self.range1[0] + self.range1[1])
            mid2 = 0.5 * (self.range2[0] + self.range2[1])
            alpha = math.atan2(d[0], d[1]) if r > tol * scale else mid1 + mid2
            if l1 > 0:
                cand = [(alpha, mid2)]
            elif l2 > 0:
                cand = [(p1, alpha - p1) for p1 in (alpha - mid2, *self.range1)]
            else:
                cand = [(mid1, mid2)]
        else:
            c2 = (r * r - l1 * l1 - l2 * l2) / (2 * l1 * l2)
            if abs(c2) > 1 + tol * (r + tol) / (l1 * l2) + 1e-12:
                return np.zeros((0, 2))
            s2 = math.acos(min(max(c2, -1.0), 1.0))
            cand = []
            for psi2 in (s2, -s2) if s2 > 1e-12 and s2 < math.pi - 1e-12 else (s2,):
                if r <= tol * scale:
                    psi1 = self._mid_fit(0.0, self.range1)
                else:
                    psi1 = math.atan2(d[0], d[1]) - math.atan2(l2 * math.sin(psi2), l1 + l2 * math.cos(psi2))
                cand.append((psi1, psi2))
                if psi2 == math.pi:
                    cand.append((psi1, -math.pi))
        atol = tol / scale + 1e-12
        for psi1, psi2 in cand:
            if _in_range(psi1, *self.range1, atol) and _in_range(psi2, *self.range2, atol):
                out.append((self._fit(psi1, self.range1), self._fit(psi2, self.range2)))
        uniq: list[tuple[float, float]] = []
        for a in out:
            if all(abs(a[0] - b[0]) > 1e-12 or abs(a[1] - b[1]) > 1e-12 for b in uniq):
                uniq.append(a)
        return np.array(uniq, dtype=float).reshape(-1, 2)

    @staticmethod
    def _fit(a: float, rng: tuple[float, float]) -> float:
        """a shifted by a multiple of 2π into rng when possible (else wrapped near it)."""
        lo, hi = rng
        k = math.floor((a - lo) / TWO_PI)
        b = a - k * TWO_PI
        if b > hi + 1e-9 and b - TWO_PI >= lo - 1e-9:
            b -= TWO_PI
        return b

    @staticmethod
    def _mid_fit(a: float, rng: tuple[float, float]) -> float:
        return 0.5 * (rng[0] + rng[1]) if rng[1] - rng[0] >= TWO_PI else a

    def contains(self, points: ArrayLike, tol: float = 1e-9) -> NDArray[np.bool_]:
        """Exact membership of points (..., 2) or (..., 3) → bool (...); ``tol`` in metres."""
        P = self._plane(points)
        d = P - self.base
        r = np.hypot(d[..., 0], d[..., 1])
        l1, l2 = self.l1, self.l2
        scale = max(l1 + l2, 1e-12)
        atol = tol / scale + 1e-12
        if l1 * l2 <= 1e-300:
            on = np.abs(r - (l1 + l2)) <= tol * scale
            alpha = np.arctan2(d[..., 0], d[..., 1])
            if l1 > 0:
                ok = _in_range(alpha, *self.range1, atol)
            else:
                lo = self.range1[0] + self.range2[0]
                hi = self.range1[1] + self.range2[1]
                full = self.full1 or self.full2
                ok = _in_range(alpha, -math.pi, math.pi, 0) if full else _in_range(alpha, lo, hi, atol)
            return on & (ok | (r <= tol * scale))
        c2 = (r * r - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        ok_r = np.abs(c2) <= 1 + tol * (r + tol) / (l1 * l2) + 1e-12
        s2 = np.arccos(np.clip(c2, -1.0, 1.0))
        base_ang = np.arctan2(d[..., 0], d[..., 1])
        free1 = r <= tol * scale  # tip on the base: any ψ1
        res = np.zeros(r.shape, dtype=bool)
        for sgn in (1.0, -1.0):
            psi2 = sgn * s2
            psi1 = base_ang - np.arctan2(l2 * np.sin(psi2), l1 + l2 * np.cos(psi2))
            ok1 = free1 | _in_range(psi1, *self.range1, atol)
            ok2 = _in_range(psi2, *self.range2, atol)
            res |= ok1 & ok2
        return res & ok_r

    def closest_point(self, point: ArrayLike) -> Array:
        """The nearest point (x, z) of the region to ``point`` (itself when inside)."""
        P = self._plane(point).reshape(2)
        if bool(self.contains(P)):
            return P.copy()
        cands = np.array([a.closest(P) for a in self.arcs])
        k = int(np.argmin(np.linalg.norm(cands - P, axis=-1)))
        return cands[k]

    def outline(self, n_per_arc: int = 96) -> list[Array]:
        """The region's boundary as polylines (k, 2) in (x, z): the arc pieces on which a point
        just off the arc, on one side or the other, is outside the region."""
        scale = max(self.l1 + self.l2, 1e-9)
        delta = 1e-6 * scale
        lines: list[Array] = []
        for arc in self.arcs:
            if arc.radius <= 1e-12 * scale:
                continue
            a = np.linspace(arc.start, arc.end, n_per_arc)
            pts = arc.centre + arc.radius * _u(a)
            nrm = _u(a)
            inside_out = self.contains(pts + delta * nrm, tol=1e-12)
            inside_in = self.contains(pts - delta * nrm, tol=1e-12)
            on = ~(inside_out & inside_in)
            # split into runs of boundary samples
            idx = np.flatnonzero(on)
            if idx.size == 0:
                continue
            breaks = np.flatnonzero(np.diff(idx) > 1)
            for run in np.split(idx, breaks + 1):
                if run.size >= 2:
                    lines.append(pts[run])
        return lines

    def label_grid(
        self, extent: tuple[float, float, float, float] | None = None, resolution: int = 256
    ) -> tuple[NDArray[np.int8], tuple[float, float, float, float]]:
        """A raster of the region for a heatmap: labels (H, W) at cell centres and the extent.

        0 = outside the annulus (too far / too close), 1 = reachable, 2 = inside the annulus but
        cut away by the joint limits (the infeasible part the limits create). Row i ↔ z, column
        j ↔ x; default extent: the annulus' bounding square around the base, 5 % margin.
        """
        if extent is None:
            r = 1.05 * max(self.r_max, 1e-6)
            extent = (self.base[0] - r, self.base[0] + r, self.base[1] - r, self.base[1] + r)
        x0, x1, z0, z1 = (float(e) for e in extent)
        n = max(int(resolution), 2)
        h = max(x1 - x0, z1 - z0) / n
        W = max(math.ceil((x1 - x0) / h - 1e-9), 1)
        H = max(math.ceil((z1 - z0) / h - 1e-9), 1)
        xs = x0 + (np.arange(W) + 0.5) * h
        zs = z0 + (np.arange(H) + 0.5) * h
        X, Z = np.meshgrid(xs, zs)
        P = np.stack([X, Z], axis=-1)
        r = np.hypot(X - self.base[0], Z - self.base[1])
        annulus = (r >= self.r_min - 1e-12) & (r <= self.r_max + 1e-12)
        inside = self.contains(P)
        lab = np.where(inside, 1, np.where(annulus, 2, 0)).astype(np.int8)
        return lab, (x0, x0 + W * h, z0, z0 + H * h)

    # -- model mapping ----------------------------------------------------------------------------
    def to_q(self, psi: ArrayLike, model: Model) -> Array:
        """Configurations (k, nq) (other entries at ``model.rest``) for angles (k, 2)."""
        g = self.geometry
        if g is None:
            raise InputError("this TwoLinkRegion was not built from a model (use two_link_region)")
        psi = np.asarray(psi, dtype=float).reshape(-1, 2)
        Q = np.tile(np.asarray(model.rest, dtype=float), (psi.shape[0], 1))
        Q[:, g.qidx[0]] = (psi[:, 0] - g.psi[0]) * g.sign[0]
        Q[:, g.qidx[1]] = (psi[:, 1] - (g.psi[1] - g.psi[0])) * g.sign[1]
        return Q


def two_link_region(model: Model, site: str | int | None = None, *, use_limits: bool = True) -> TwoLinkRegion:
    """The exact :class:`TwoLinkRegion` of a site moved by two revolute joints about ±y.

    Raises :class:`~ikcore.errors.InputError` for other models (use :func:`reachability_map_2d`).
    """
    s = resolve_site(model, site)
    g = planar_geometry(model, s)
    if g is None or g.lengths.size != 2:
        raise InputError(
            f"model {model.name!r} site {model.site_names[s]!r} is not a 2-link planar arm in the x–z "
            "plane; use reachability_map_2d / reachability_voxels for a sampled map"
        )
    ranges = []
    offsets = (g.psi[0], g.psi[1] - g.psi[0])
    fulls = []
    for k in range(2):
        qi = int(g.qidx[k])
        lo, hi = (float(model.lower[qi]), float(model.upper[qi])) if use_limits else (-np.inf, np.inf)
        if math.isfinite(lo) and math.isfinite(hi) and hi - lo < TWO_PI:
            a, b = sorted((offsets[k] + g.sign[k] * lo, offsets[k] + g.sign[k] * hi))
            ranges.append((float(a), float(b)))
            fulls.append(False)
        else:
            ranges.append((-math.pi, math.pi))
            fulls.append(True)
    return TwoLinkRegion(
        l1=float(g.lengths[0]),
        l2=float(g.lengths[1]),
        base=g.base.copy(),
        range1=ranges[0],
        range2=ranges[1],
        full1=fulls[0],
        full2=fulls[1],
        y=g.y,
        geometry=g,
    )


# ------------------------------------------------------------------------------------------------
# Sampled maps
# ------------------------------------------------------------------------------------------------
def _rng(rng: np.random.Generator | int | None) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    return np.random.default_rng(0 if rng is None else rng)


def sample_site_points(
    model: Model,
    site: str | int | None = None,
    n_samples: int = 100_000,
    *,
    rng: np.random.Generator | int | None = None,
    use_limits: bool = True,
    approach: bool = False,
    Q: ArrayLike | None = None,
    time_budget: float | None = None,
) -> tuple[Array, Array | None]:
    """World positions (N, 3) (float32) of a site at N random configurations, and its z axis
    (N, 3) when ``approach``. ``Q`` (N, nq) overrides the random sampling.

    Uses the lean serial-chain evaluation when the site's path has only 1-DOF joints, else the
    general batched forward kinematics, 5,000 configurations at a time. ``time_budget`` (s):
    stop after the chunk that spends it — fewer than N points come back (at least one chunk;
    the maps report the count they used in ``n_samples``).
    """
    s = resolve_site(model, site)
    n = int(n_samples)
    if Q is None:
        if n < 1:
            raise InputError(f"n_samples must be >= 1, got {n_samples}")
        g = _rng(rng)
        lo, hi = sampling_bounds(model, use_limits=use_limits)
        Qs = g.random((n, model.nq), dtype=np.float32)
        Qs *= (hi - lo).astype(np.float32)
        Qs += lo.astype(np.float32)
    else:
        Qs = model.check_q(Q).reshape(-1, model.nq)
    ch = serial_chain(model, s)
    t_end = None if time_budget is None else time.perf_counter() + float(time_budget)
    step = 5_000 if ch is None else 100_000
    out_p, out_a = [], []
    for k in range(0, Qs.shape[0], step):
        if out_p and t_end is not None and time.perf_counter() > t_end:
            break
        Qk = Qs[k : k + step]
        if ch is not None:
            if approach:
                p, a = ch.positions(Qk, approach=True, dtype=np.float32)
            else:
                p, a = ch.positions(Qk, dtype=np.float32), None
        else:
            from ..kinematics import forward_kinematics, site_transforms

            T = site_transforms(model, forward_kinematics(model, Qk.astype(float)), [s])[:, 0]
            p, a = T[:, :3, 3].astype(np.float32), T[:, :3, 2].astype(np.float32)
        out_p.append(p)
        out_a.append(a)
    return np.concatenate(out_p), (np.concatenate(out_a) if approach else None)


def _cube_bin(a: Array, k: int = CUBE_BINS_PER_FACE) -> NDArray[np.int64]:
    """Cube-map bin (0 … 6k²−1) of directions a (N, 3)."""
    ab = np.abs(a)
    axis = np.argmax(ab, axis=1)
    m = np.take_along_axis(ab, axis[:, None], axis=1)[:, 0]
    m = np.where(m > 0, m, 1.0)
    sgn = np.take_along_axis(a, axis[:, None], axis=1)[:, 0] >= 0
    face = axis * 2 + sgn
    u_ax = (axis + 1) % 3
    v_ax = (axis + 2) % 3
    u = np.take_along_axis(a, u_ax[:, None], axis=1)[:, 0] / m
    v = np.take_along_axis(a, v_ax[:, None], axis=1)[:, 0] / m
    iu = np.clip(((u + 1) * 0.5 * k).astype(np.int64), 0, k - 1)
    iv = np.clip(((v + 1) * 0.5 * k).astype(np.int64), 0, k - 1)
    return (face * k + iu) * k + iv


def _distinct_per_cell(cell: NDArray[np.int64], obin: NDArray[np.int64], n_cells: int, nbins: int) -> Array:
    keys = cell * nbins + obin
    if n_cells * nbins <= 30_000_000:
        hit = np.zeros(n_cells * nbins, dtype=bool)
        hit[keys] = True
        return hit.reshape(n_cells, nbins).sum(axis=1) / nbins
    k = np.sort(keys)
    k = k[np.concatenate([[True], k[1:] != k[:-1]])]
    return np.bincount(k // nbins, minlength=n_cells).astype(float) / nbins


@dataclass(frozen=True, eq=False)
class ReachMap2D:
    """A sampled 2D reachability map in a plane (the x–z plane for planar models).

    Grid shape (H, W): row i ↔ coordinate v (upwards), column j ↔ coordinate u. Cell (i, j) covers
    ``[u0 + j·h, u0 + (j+1)·h] × [v0 + i·h, v0 + (i+1)·h]`` with ``extent = (u0, u1, v0, v1)`` and
    square cells of side ``h = cell_size``. World point of plane coordinates (u, v):
    ``origin + u·axis_u + v·axis_v``.
    """

    counts: NDArray[np.int64]
    """(H, W) number of samples per cell."""
    extent: tuple[float, float, float, float]
    """(u_min, u_max, v_min, v_max) of the grid's outer edges (m)."""
    cell_size: float
    dexterity: Array | None
    """(H, W) fraction of orientation bins reached per cell, in [0, 1] (None if not computed)."""
    points: NDArray[np.float32]
    """(N, 2) the sampled site points in plane coordinates (for distance queries)."""
    origin: Array = field(default_factory=lambda: np.zeros(3))
    axis_u: Array = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    axis_v: Array = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    n_samples: int = 0

    fill: int = 1
    """closing radius (cells) applied to the sampled cells to fill sampling holes (0 = none)."""
    thickness: float = 0.0
    """slab thickness (m) of a slice: samples within thickness/2 of the plane count (0: planar)."""
    cell_state: NDArray[np.int8] | None = None
    """(H, W) what is known about each cell (:data:`CELL_SAMPLED`, :data:`CELL_IK_REACHED`,
    :data:`CELL_UNREACHABLE`, :data:`CELL_NOT_SAMPLED`), set by :func:`verify_empty_cells`;
    None before (an empty cell is then only *not sampled*, never proven unreachable)."""

    @cached_property
    def reachable(self) -> NDArray[np.bool_]:
        """(H, W) cells holding a sample, closed morphologically by :attr:`fill` cells (dilate
        then erode with a 3 × 3 neighbourhood): sparse sampling near the boundary leaves speckle
        holes; a closing of 1 cell removes them but may also bridge real gaps narrower than
        2 cells. After :func:`verify_empty_cells`: plus the cells IK reached, minus the cells
        proven unreachable."""
        closed = _closing(self.counts > 0, int(self.fill))
        if self.cell_state is None:
            return closed
        return (closed & (self.cell_state != CELL_UNREACHABLE)) | (self.cell_state == CELL_IK_REACHED)

    @property
    def not_sampled(self) -> NDArray[np.bool_]:
        """(H, W) empty cells whose reachability is unknown (not proven either way)."""
        if self.cell_state is None:
            return self.counts == 0
        return self.cell_state == CELL_NOT_SAMPLED

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W)."""
        return self.counts.shape  # type: ignore[return-value]

    @property
    def u_centres(self) -> Array:
        """(W,) cell-centre u coordinates."""
        return self.extent[0] + (np.arange(self.shape[1]) + 0.5) * self.cell_size

    @property
    def v_centres(self) -> Array:
        """(H,) cell-centre v coordinates."""
        return self.extent[2] + (np.arange(self.shape[0]) + 0.5) * self.cell_size

    @cached_property
    def outline(self) -> list[Array]:
        """Boundary of the reachable cells as polylines (k, 2) of plane coordinates (u, v)."""
        return mask_outline(self.reachable, self.u_centres, self.v_centres)

    @cached_property
    def boundary_cells(self) -> NDArray[np.int64]:
        """(k, 2) (i, j) of reachable cells with an unreachable 4-neighbour (or on the border)."""
        R = np.pad(self.reachable, 1)
        inner = R[1:-1, 1:-1]
        nb_all = R[:-2, 1:-1] & R[2:, 1:-1] & R[1:-1, :-2] & R[1:-1, 2:]
        return np.argwhere(inner & ~nb_all)

    def to_plane(self, point: ArrayLike) -> tuple[Array, float]:
        """Plane coordinates (u, v) of a world point (3,) — or (u, v) given — and its offset from
        the plane (m)."""
        p = as_point(point)
        if p.shape == (2,):
            return p, 0.0
        d = p - self.origin
        n = np.cross(self.axis_u, self.axis_v)
        return np.array([d @ self.axis_u, d @ self.axis_v]), float(d @ n)

    def to_world(self, uv: ArrayLike) -> Array:
        """World points (..., 3) of plane coordinates (..., 2)."""
        uv = np.asarray(uv, dtype=float)
        return self.origin + uv[..., :1] * self.axis_u + uv[..., 1:2] * self.axis_v

    def cell_of(self, uv: ArrayLike) -> tuple[int, int] | None:
        """(i, j) of the cell containing plane point uv, None outside the grid."""
        uv = np.asarray(uv, dtype=float)
        j = math.floor((uv[0] - self.extent[0]) / self.cell_size)
        i = math.floor((uv[1] - self.extent[2]) / self.cell_size)
        H, W = self.shape
        if 0 <= i < H and 0 <= j < W:
            return i, j
        return None


CELL_NOT_SAMPLED = 0
"""an empty cell not checked (time budget spent, or no batched IK for this site): unknown."""
CELL_SAMPLED = 1
"""a sample fell in the cell: reachable."""
CELL_IK_REACHED = 2
"""no sample, but IK put the site within half a cell of the cell's centre: reachable."""
CELL_UNREACHABLE = 3
"""outside the site's reach ball, or IK from every seed ended farther than half a cell from the
cell's centre: drawn unreachable."""


def verify_empty_cells(
    model: Model,
    site: str | int | None,
    m: ReachMap2D,
    *,
    n_seeds: int = 8,
    use_limits: bool = True,
    rng: np.random.Generator | int | None = None,
    time_budget: float | None = None,
    max_iterations: int = 40,
    holes_only: bool = False,
) -> ReachMap2D:
    """``m`` with :attr:`ReachMap2D.cell_state` set: what sampling could not tell, proven.

    Sampling leaves empty cells inside a reachable region (200,000 configurations of a 7-DOF arm
    miss some); an empty cell is not evidence of unreachability. Each empty cell is settled:

    * outside the reach ball (:func:`ikcore.kinematics.reach_sphere`: centre c, radius R) — the
      cell's nearest point to c, within ½ diagonal + ½ slab of its centre, is farther than R:
      **unreachable** (certain);
    * else batched damped least squares (:func:`._refine.refine_to_points`) from ``n_seeds``
      seeds per cell — first the configurations of the 3 sampled points nearest the cell's
      centre (from a fresh batch of 4,000 samples), then, for cells not reached yet, random ones
      within the limits — towards the centre, tolerance ½ cell: a seed that gets there puts the
      site inside the cell (**reached**); none of them: **unreachable** (IK from every seed
      failed). Holes (empty cells enclosed by sampled ones) are checked first;
    * a site whose path is not a chain of 1-DOF joints (no batched path) or cells left when
      ``time_budget`` (s) runs out: **not sampled** (unknown, drawn differently). With
      ``holes_only`` only the holes are checked (cheap: a viewer's moving slice), the cells
      around the region stay "not sampled".

    Cost: tens of ms to a few hundred for a Panda slice (most empty cells lie outside the ball).
    """
    from ..kinematics import reach_sphere
    from ..problem import Problem as _Problem
    from ..problem import position_goal
    from ._refine import refine_to_points

    t_end = None if time_budget is None else time.perf_counter() + float(time_budget)
    s = resolve_site(model, site)
    state = np.where(m.counts > 0, CELL_SAMPLED, CELL_NOT_SAMPLED).astype(np.int8)
    empty = np.argwhere(m.counts == 0)
    if empty.size == 0:
        return _with_state(m, state)
    U, V = np.meshgrid(m.u_centres, m.v_centres)  # (H, W)
    centres = m.to_world(np.stack([U, V], axis=-1))  # (H, W, 3)
    c, R = reach_sphere(model, s)
    slack = 0.5 * math.sqrt(2.0) * m.cell_size + 0.5 * float(m.thickness)
    P = centres[empty[:, 0], empty[:, 1]]
    outside = np.linalg.norm(P - c, axis=1) - slack > R
    state[empty[outside, 0], empty[outside, 1]] = CELL_UNREACHABLE
    todo = empty[~outside]
    if todo.size == 0:
        return _with_state(m, state)
    # holes first (empty cells enclosed by sampled ones: the specks a person sees), then the rest
    enclosed = _enclosed(m.counts == 0)[todo[:, 0], todo[:, 1]]
    todo = todo[enclosed] if holes_only else np.concatenate([todo[enclosed], todo[~enclosed]])
    if todo.size == 0:
        return _with_state(m, state)
    name = model.site_names[s]
    problem = _Problem(
        model, (position_goal(name, np.zeros(3)),), use_limits=use_limits, tol_position=0.5 * m.cell_size
    )
    g = _rng(rng)
    lo, hi = sampling_bounds(model, use_limits=use_limits)
    Qs = g.uniform(lo, hi, size=(4000, model.nq))
    pts, _ = sample_site_points(model, s, Q=Qs)
    pts = pts.astype(float)
    p2 = (pts * pts).sum(axis=1)
    n_near = min(3, max(int(n_seeds) - 1, 1))
    n_rand = max(int(n_seeds) - n_near, 0)
    chunk = 512
    for a in range(0, todo.shape[0], chunk):
        cells = todo[a : a + chunk]
        T = centres[cells[:, 0], cells[:, 1]]
        d2 = (T * T).sum(axis=1)[:, None] - 2.0 * (T @ pts.T) + p2[None, :]  # |t − p|²
        near = np.argpartition(d2, n_near - 1, axis=1)[:, :n_near]
        # phase 1: the configurations of the nearest samples; phase 2: random seeds, only for
        # the cells phase 1 did not reach
        hit = np.zeros(cells.shape[0], dtype=bool)
        for phase in (0, 1):
            if t_end is not None and time.perf_counter() > t_end:
                return _with_state(m, state)  # the rest stay "not sampled"
            rows = np.flatnonzero(~hit)
            if phase == 0:
                seeds = [Qs[near[:, k]] for k in range(n_near)]
            else:
                seeds = [g.uniform(lo, hi, size=(rows.size, model.nq)) for _ in range(n_rand)]
            if not seeds or rows.size == 0:
                continue
            Q0 = np.concatenate(seeds, axis=0)  # seed k of cell i at row k * n_cells + i
            targets = np.tile(T[rows], (len(seeds), 1))
            left = None if t_end is None else max(t_end - time.perf_counter(), 1e-4)
            res = refine_to_points(problem, Q0, targets, max_iterations=max_iterations, time_budget=left)
            if res is None:
                return _with_state(m, state)  # no batched path for this site: "not sampled"
            hit[rows] |= res.converged.reshape(len(seeds), rows.size).any(axis=0)
            state[cells[hit, 0], cells[hit, 1]] = CELL_IK_REACHED
            if res.timed_out:  # seeds cut short prove nothing: those cells stay "not sampled"
                return _with_state(m, state)
        state[cells[~hit, 0], cells[~hit, 1]] = CELL_UNREACHABLE
    return _with_state(m, state)


def enclosed_cells(empty: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """(H, W) cells of the boolean grid ``empty`` not 4-connected through ``empty`` cells to the
    grid's border: the holes of the region around them."""
    return _enclosed(np.asarray(empty, dtype=bool))


def reach_extent(model: Model, site: str | int | None = None) -> tuple[float, float, float, float] | None:
    """(u_min, u_max, v_min, v_max) of a planar model's x–z map that holds the site's whole reach
    ball (:func:`ikcore.kinematics.reach_sphere`, 2 % margin), or None when the ball is infinite.
    A grid fitted to the samples instead cuts off what sampling rarely reaches (a stretched
    10-link chain): cells beyond it would read as unreachable."""
    from ..kinematics import reach_sphere

    s = resolve_site(model, site)
    c, R = reach_sphere(model, s)
    if not math.isfinite(R) or R <= 0:
        return None
    r = 1.02 * R
    return (float(c[0] - r), float(c[0] + r), float(c[2] - r), float(c[2] + r))


def _enclosed(empty: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """(H, W) empty cells not 4-connected through empty cells to the grid's border (holes)."""
    outside = np.zeros_like(empty)
    outside[0, :], outside[-1, :], outside[:, 0], outside[:, -1] = (
        empty[0, :],
        empty[-1, :],
        empty[:, 0],
        empty[:, -1],
    )
    while True:
        P = np.pad(outside, 1)
        grown = empty & (outside | P[:-2, 1:-1] | P[2:, 1:-1] | P[1:-1, :-2] | P[1:-1, 2:])
        if np.array_equal(grown, outside):
            return empty & ~outside
        outside = grown


def _with_state(m: ReachMap2D, state: NDArray[np.int8]) -> ReachMap2D:
    return dataclasses.replace(m, cell_state=state)


def _plane_axes(n: Array) -> tuple[Array, Array]:
    """In-plane axes ``(u, v)`` of the plane with unit normal n (3,): v = world z projected into
    the plane (world x when n is along z), u = n × v."""
    zc = np.array([0.0, 0.0, 1.0]) - n[2] * n
    if np.linalg.norm(zc) < 1e-9:
        zc = np.array([1.0, 0.0, 0.0]) - n[0] * n
    v_ax = zc / np.linalg.norm(zc)
    return np.cross(n, v_ax), v_ax


def _closing(mask: NDArray[np.bool_], r: int) -> NDArray[np.bool_]:
    """Morphological closing (r dilations, then r erosions, 3 × 3 neighbourhoods) of a 2-D mask,
    united with the mask."""
    if r <= 0:
        return mask.copy()
    out = mask
    for _ in range(r):
        out = _neighbourhood(out, grow=True)
    for _ in range(r):
        out = _neighbourhood(out, grow=False)
    return out | mask


def _neighbourhood(m: NDArray[np.bool_], *, grow: bool) -> NDArray[np.bool_]:
    """One dilation (``grow``: any cell of the 3 × 3 neighbourhood set) or erosion (every cell
    set; cells beyond the edge count as set)."""
    P = np.pad(m, 1, constant_values=not grow)
    H, W = m.shape
    out = np.zeros_like(m) if grow else np.ones_like(m)
    for di in (0, 1, 2):
        for dj in (0, 1, 2):
            if grow:
                out |= P[di : di + H, dj : dj + W]
            else:
                out &= P[di : di + H, dj : dj + W]
    return out


def _bin2d(
    uv: NDArray[np.float32],
    obin: NDArray[np.int64] | None,
    nbins: int,
    resolution: int,
    extent: tuple[float, float, float, float] | None,
) -> tuple[NDArray[np.int64], tuple[float, float, float, float], float, Array | None]:
    u_col = np.ascontiguousarray(uv[:, 0])
    v_col = np.ascontiguousarray(uv[:, 1])
    if extent is None:
        if uv.shape[0]:
            lo = np.array([u_col.min(), v_col.min()], dtype=float)
            hi = np.array([u_col.max(), v_col.max()], dtype=float)
        else:
            lo, hi = np.zeros(2), np.zeros(2)
        span = float(max(hi[0] - lo[0], hi[1] - lo[1], 1e-6))
        h = span / max(int(resolution) - 2, 1)
        mid = 0.5 * (lo + hi)
        W = H = int(resolution)
        u0 = float(mid[0] - 0.5 * W * h)
        v0 = float(mid[1] - 0.5 * H * h)
        ext = (u0, u0 + W * h, v0, v0 + H * h)
    else:
        u0, u1, v0, v1 = (float(e) for e in extent)
        if not (u1 > u0 and v1 > v0):
            raise InputError(f"extent {extent} must be (u_min, u_max, v_min, v_max) with max > min")
        h = max(u1 - u0, v1 - v0) / int(resolution)
        W = max(math.ceil((u1 - u0) / h - 1e-9), 1)
        H = max(math.ceil((v1 - v0) / h - 1e-9), 1)
        ext = (u0, u0 + W * h, v0, v0 + H * h)
    j = np.floor((u_col - np.float32(ext[0])) * np.float32(1.0 / h)).astype(np.int64)
    i = np.floor((v_col - np.float32(ext[2])) * np.float32(1.0 / h)).astype(np.int64)
    inside = (i >= 0) & (i < H) & (j >= 0) & (j < W)
    cell = (i * W + j)[inside]
    counts = np.bincount(cell, minlength=H * W).reshape(H, W)
    dex = None
    if obin is not None:
        dex = _distinct_per_cell(cell, obin[inside], H * W, nbins).reshape(H, W)
    return counts, ext, h, dex


def reachability_map_2d(
    model: Model,
    site: str | int | None = None,
    *,
    n_samples: int = 100_000,
    resolution: int | None = None,
    extent: tuple[float, float, float, float] | None = None,
    plane_origin: ArrayLike | None = None,
    plane_normal: ArrayLike = (0.0, 1.0, 0.0),
    thickness: float | None = None,
    dexterity: bool = True,
    rng: np.random.Generator | int | None = None,
    use_limits: bool = True,
    Q: ArrayLike | None = None,
    fill: int = 1,
    time_budget: float | None = None,
) -> ReachMap2D:
    """A sampled 2D reachability map: the x–z plane of a planar model, or a slice of any model.

    ``n_samples`` random configurations (seeded by ``rng``, default 0, so a map is reproducible)
    are evaluated with batched FK; site points are projected onto the plane through
    ``plane_origin`` (default: the first joint's plane for planar models, else the world origin)
    with normal ``plane_normal`` (default +y: the x–z plane, u = x, v = z). For a non-planar
    model only points within ``thickness`` / 2 of the plane count (default: 2 cells).
    ``resolution``: cells along the longer side — default 128 for a planar model and
    ≈ (4N/3)^⅓ for a slice (≈ 51 for 100,000 samples), so cells keep a few samples each.
    ``extent`` fixes the grid (else fitted to the samples). ``fill`` closes sampling holes (see
    :attr:`ReachMap2D.reachable`). Cost: ≈ 10 ms for 100,000 samples of a planar arm on 2 cores.
    """
    s = resolve_site(model, site)
    pts, ap = sample_site_points(
        model, s, n_samples, rng=rng, use_limits=use_limits, approach=dexterity, Q=Q, time_budget=time_budget
    )
    n = as_point(plane_normal, "plane_normal")
    if n.shape != (3,) or np.linalg.norm(n) < 1e-12:
        raise InputError("plane_normal must be a non-zero 3-vector")
    n = n / np.linalg.norm(n)
    geo = planar_geometry(model, s)
    if plane_origin is None:
        o = np.array([0.0, geo.y, 0.0]) if geo is not None else np.zeros(3)
    else:
        o = as_point(plane_origin, "plane_origin")
    u_ax, v_ax = _plane_axes(n)
    rel = pts - o.astype(np.float32)
    uv = np.stack([rel @ u_ax.astype(np.float32), rel @ v_ax.astype(np.float32)], axis=1)
    planar_here = (geo is not None or model.planar) and abs(abs(n[1]) - 1.0) < 1e-12
    if resolution is None:
        # planar: 128 cells; a slice keeps ~2/R of the samples, so R ≈ (4N/3)^(1/3) leaves a
        # few samples per cell
        resolution = (
            128 if planar_here else int(np.clip(round((4.0 * pts.shape[0] / 3.0) ** (1 / 3)), 8, 128))
        )
    obin = None
    nbins = PLANAR_ORIENTATION_BINS
    if not planar_here:
        off = rel @ n.astype(np.float32)
        if thickness is None:
            lo, hi = uv.min(axis=0), uv.max(axis=0)
            thickness = (
                2.0 * float(max(hi - lo)) / resolution
                if extent is None
                else 2.0 * float(max(extent[1] - extent[0], extent[3] - extent[2])) / resolution
            )
        keep = np.abs(off) <= 0.5 * float(thickness)
        uv = uv[keep]
        if ap is not None:
            ap = ap[keep]
            nbins = 6 * CUBE_BINS_PER_FACE**2
            obin = _cube_bin(ap)
    elif ap is not None:
        ang = np.arctan2(ap[:, 0] * u_ax[0] + ap[:, 2] * u_ax[2], ap[:, 0] * v_ax[0] + ap[:, 2] * v_ax[2])
        obin = np.clip(((ang + math.pi) / TWO_PI * nbins).astype(np.int64), 0, nbins - 1)
    counts, ext, h, dex = _bin2d(uv, obin, nbins, resolution, extent)
    return ReachMap2D(
        counts=counts,
        extent=ext,
        cell_size=h,
        dexterity=dex,
        points=uv,
        origin=o,
        axis_u=u_ax,
        axis_v=v_ax,
        n_samples=int(pts.shape[0]),
        fill=int(fill),
        thickness=0.0 if planar_here else float(thickness),  # type: ignore[arg-type]
    )


@dataclass(frozen=True, eq=False)
class ReachVoxels:
    """A sampled 3D reachability map: voxel counts and the sampled point cloud.

    Voxel (i, j, k) covers ``origin + [i, i+1]·h × [j, j+1]·h × [k, k+1]·h`` (x, y, z order).
    """

    counts: NDArray[np.int64]
    """(nx, ny, nz) samples per voxel."""
    origin: Array
    """(3,) the grid's minimum corner (m)."""
    voxel_size: float
    dexterity: Array | None
    """(nx, ny, nz) fraction of approach-direction bins reached per voxel, in [0, 1]."""
    points: NDArray[np.float32]
    """(N, 3) the sampled site points (a point cloud for the viewer)."""
    n_samples: int = 0

    @property
    def occupancy(self) -> NDArray[np.bool_]:
        """(nx, ny, nz) True where a sample fell."""
        return self.counts > 0

    def centres(self) -> Array:
        """(k, 3) centres of the occupied voxels."""
        return self.origin + (np.argwhere(self.occupancy) + 0.5) * self.voxel_size

    def boundary_voxels(self) -> NDArray[np.int64]:
        """(k, 3) indices of occupied voxels with an empty 6-neighbour (the outer shell)."""
        O = np.pad(self.occupancy, 1)
        c = O[1:-1, 1:-1, 1:-1]
        full = (
            O[:-2, 1:-1, 1:-1]
            & O[2:, 1:-1, 1:-1]
            & O[1:-1, :-2, 1:-1]
            & O[1:-1, 2:, 1:-1]
            & O[1:-1, 1:-1, :-2]
            & O[1:-1, 1:-1, 2:]
        )
        return np.argwhere(c & ~full)

    def voxel_of(self, point: ArrayLike) -> tuple[int, int, int] | None:
        """Index of the voxel containing a world point, None outside the grid."""
        p = as_point(point)
        idx = np.floor((p - self.origin) / self.voxel_size).astype(int)
        if np.all(idx >= 0) and np.all(idx < self.counts.shape):
            return int(idx[0]), int(idx[1]), int(idx[2])
        return None

    def slice_map(
        self,
        plane_origin: ArrayLike = (0.0, 0.0, 0.0),
        plane_normal: ArrayLike = (0.0, 1.0, 0.0),
        *,
        thickness: float | None = None,
        resolution: int | None = None,
        extent: tuple[float, float, float, float] | None = None,
        fill: int = 1,
    ) -> ReachMap2D:
        """A :class:`ReachMap2D` of the stored samples within ``thickness``/2 (default: one
        voxel each side) of a plane. Plane axes: v = world z projected into the plane,
        u = normal × v. ``resolution`` None: cells about one voxel wide (the sampling density
        supports no finer map)."""
        n = as_point(plane_normal, "plane_normal")
        n = n / max(np.linalg.norm(n), 1e-300)
        o = as_point(plane_origin, "plane_origin")
        u_ax, v_ax = _plane_axes(n)
        rel = self.points - o.astype(np.float32)
        t = 2.0 * self.voxel_size if thickness is None else float(thickness)
        keep = np.abs(rel @ n.astype(np.float32)) <= 0.5 * t
        r = rel[keep]
        uv = np.stack([r @ u_ax.astype(np.float32), r @ v_ax.astype(np.float32)], axis=1)
        if resolution is None:
            span = float(np.ptp(uv, axis=0).max()) if uv.shape[0] else self.voxel_size
            resolution = int(np.clip(round(span / self.voxel_size) + 2, 4, 512))
        counts, ext, h, _ = _bin2d(uv, None, 1, resolution, extent)
        return ReachMap2D(
            counts, ext, h, None, uv, o, u_ax, v_ax, int(keep.sum()), fill=int(fill), thickness=t
        )


def reachability_voxels(
    model: Model,
    site: str | int | None = None,
    *,
    n_samples: int = 100_000,
    resolution: int = 48,
    dexterity: bool = False,
    rng: np.random.Generator | int | None = None,
    use_limits: bool = True,
    Q: ArrayLike | None = None,
    time_budget: float | None = None,
) -> ReachVoxels:
    """A sampled 3D reachability map: ``resolution`` cubic voxels along the longest side of the
    samples' bounding box. ``dexterity`` adds approach-direction bins per voxel (+≈ 10 ms).
    ``time_budget`` (s) bounds the sampling (see :func:`sample_site_points`)."""
    s = resolve_site(model, site)
    pts, ap = sample_site_points(
        model, s, n_samples, rng=rng, use_limits=use_limits, approach=dexterity, Q=Q, time_budget=time_budget
    )
    lo = pts.min(axis=0).astype(float)
    hi = pts.max(axis=0).astype(float)
    res = max(int(resolution), 1)
    h = float(max((hi - lo).max(), 1e-6)) / max(res - 2, 1)
    dims = np.maximum(np.ceil((hi - lo) / h).astype(np.int64) + 2, 1)
    origin = 0.5 * (lo + hi) - 0.5 * dims * h
    idx = np.floor((pts - origin.astype(np.float32)) / np.float32(h)).astype(np.int64)
    idx = np.clip(idx, 0, dims - 1)
    cell = (idx[:, 0] * dims[1] + idx[:, 1]) * dims[2] + idx[:, 2]
    n_cells = int(np.prod(dims))
    counts = np.bincount(cell, minlength=n_cells).reshape(tuple(dims))
    dex = None
    if ap is not None:
        nbins = 6 * CUBE_BINS_PER_FACE**2
        dex = _distinct_per_cell(cell, _cube_bin(ap), n_cells, nbins).reshape(tuple(dims))
    return ReachVoxels(counts, origin, h, dex, pts, int(pts.shape[0]))


def workspace(
    model: Model, site: str | int | None = None, **kwargs: object
) -> TwoLinkRegion | ReachMap2D | ReachVoxels:
    """The best description available: exact for a 2-link planar arm, a 2D map for other planar
    models, voxels otherwise. ``kwargs`` go to the sampled builders."""
    s = resolve_site(model, site)
    g = planar_geometry(model, s)
    if g is not None and g.lengths.size == 2:
        return two_link_region(model, s, use_limits=bool(kwargs.get("use_limits", True)))
    if g is not None or model.planar:
        if "extent" not in kwargs and "plane_origin" not in kwargs:
            ext = reach_extent(model, s)
            if ext is not None:
                kwargs = {**kwargs, "extent": ext}
        return reachability_map_2d(model, s, **kwargs)  # type: ignore[arg-type]
    return reachability_voxels(model, s, **kwargs)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------------------------
# Queries
# ------------------------------------------------------------------------------------------------
class ReachQuery(NamedTuple):
    """Answer of :func:`reachability_query`: unpack as ``reachable, distance, closest = ...``."""

    reachable: bool
    distance: float
    """distance (m) from the point to the reachable set (0 when reachable)."""
    closest_point: Array
    """(3,) the nearest reachable point in world coordinates (the point itself when reachable)."""


def reachability_query(
    ws: TwoLinkRegion | ReachMap2D | ReachVoxels, point: ArrayLike, tol: float = 1e-9
) -> ReachQuery:
    """Is ``point`` (3,) reachable, how far is it from the reachable set, and the closest point?

    * :class:`TwoLinkRegion` — exact (the distance includes the offset from the arm's plane).
    * :class:`ReachMap2D` — reachable when the point's cell holds samples; otherwise the nearest
      sample point gives the distance (an upper bound, accurate to the sampling density).
    * :class:`ReachVoxels` — the same with voxels and the 3D point cloud.
    """
    p = as_point(point)
    p3 = np.array([p[0], 0.0, p[1]]) if p.shape == (2,) else p
    if isinstance(ws, TwoLinkRegion):
        xz = p3[[0, 2]]
        c = ws.closest_point(xz)
        dy = p3[1] - ws.y if p.shape == (3,) else 0.0
        d_in = float(np.linalg.norm(c - xz))
        inside = d_in <= tol * max(ws.r_max, 1.0)
        cp = np.array([c[0], ws.y if p.shape == (3,) else 0.0, c[1]])
        return ReachQuery(bool(inside and abs(dy) <= tol), float(math.hypot(d_in, dy)), cp)
    if isinstance(ws, ReachMap2D):
        uv, off = ws.to_plane(p3)
        cell = ws.cell_of(uv)
        if cell is not None and ws.reachable[cell]:
            cp = ws.to_world(uv)
            return ReachQuery(abs(off) <= tol, abs(off), cp)
        if ws.points.shape[0] == 0:
            return ReachQuery(False, math.inf, np.full(3, np.nan))
        d2 = ((ws.points - uv.astype(np.float32)) ** 2).sum(axis=1)
        k = int(np.argmin(d2))
        c = ws.points[k].astype(float)
        return ReachQuery(False, float(math.hypot(math.sqrt(float(d2[k])), off)), ws.to_world(c))
    if isinstance(ws, ReachVoxels):
        v = ws.voxel_of(p3)
        if v is not None and ws.counts[v] > 0:
            return ReachQuery(True, 0.0, p3.copy())
        if ws.points.shape[0] == 0:
            return ReachQuery(False, math.inf, np.full(3, np.nan))
        d2 = ((ws.points - p3.astype(np.float32)) ** 2).sum(axis=1)
        k = int(np.argmin(d2))
        return ReachQuery(False, float(math.sqrt(float(d2[k]))), ws.points[k].astype(float))
    raise InputError(
        f"reachability_query needs a TwoLinkRegion, ReachMap2D or ReachVoxels, got {type(ws).__name__}"
    )
