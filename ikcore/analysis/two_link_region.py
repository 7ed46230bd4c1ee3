"""The exact reachable region of a 2-link planar arm: :class:`TwoLinkRegion` and its boundary arcs.

With link lengths l1, l2, the absolute angle ψ1 of link 1 and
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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError
from ..model import Model
from ._common import (
    TWO_PI,
    PlanarGeometry,
    planar_geometry,
    resolve_site,
)

__all__ = ["Arc", "TwoLinkRegion", "two_link_region"]

Array = NDArray[np.float64]


def _u(a: ArrayLike) -> Array:
    a = np.asarray(a, dtype=float)
    return np.stack([np.sin(a), np.cos(a)], axis=-1)


def _in_range(a: ArrayLike, lo: float, hi: float, tol: float) -> NDArray[np.bool_]:
    """True where angle a lies in [lo, hi] modulo 2π (± tol)."""
    if hi - lo >= TWO_PI - 1e-12:
        return np.ones(np.shape(a), dtype=bool)
    k = np.mod(np.asarray(a, dtype=float) - (lo - tol), TWO_PI)
    return k <= (hi - lo) + 2 * tol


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
