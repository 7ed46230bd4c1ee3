"""The planar-chain description: a site on a chain of revolute joints with parallel axes.

Read from the site's :class:`~ikcore.kinematics.chain.SerialChain` at q = 0: the joint origins
``o_k`` and the site ``p`` projected on the plane ⟂ the common unit axis ``a`` give link lengths
``l_k`` and rest angles ``ψ_k``, measured from the in-plane unit ``ex`` towards ``ey = a × ex``;
joint k turns its outboard links by ``s_k q_k`` (``s_k = ±1`` when its axis is ±a). In plane
coordinates (origin at joint 1) the site is at

    (x, y)(q) = Σ_k l_k (cos θ_k, sin θ_k),   θ_k = ψ_k + Σ_{j≤k} s_j q_j,

at the constant height ``height`` along ``a``. Fixed joints are rigid offsets, never joints of the
chain. Used by the closed-form solvers (:mod:`ikcore.solvers.analytic`), planar FABRIK and the
analysis (which asks for ``normal = +y``: the x–z chains of the lecture, where ``ex = +z`` and
``ey = +x``, so ψ is the angle from +z towards +x).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..cache import derived_table
from ..model import Model
from .chain import serial_chain

__all__ = ["PlanarGeometry", "planar_geometry"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PlanarGeometry:
    """A planar revolute chain read from a model (see the module docstring)."""

    origin: Array
    """(3,) world position of joint 1."""
    axis: Array
    """(3,) common unit axis a."""
    ex: Array
    """(3,) in-plane unit x (angles are measured from it towards ey = a × ex)."""
    ey: Array
    lengths: Array
    """(n,) link lengths in the plane: joint k → joint k+1, the last one joint n → site (m)."""
    psi: Array
    """(n,) link angles at q = 0 (rad)."""
    sign: Array
    """(n,) +1 / −1: joint k turns by s_k q_k about a."""
    height: float
    """site offset along a from joint 1 (m), constant."""
    qidx: NDArray[np.int64]
    """(n,) q index of each joint, root first."""
    R0: Array
    """(3, 3) site orientation at q = 0."""

    def to_plane(self, p: ArrayLike) -> Array:
        """World point(s) (..., 3) → plane coordinates (..., 2) (along ex, ey from joint 1)."""
        d = np.asarray(p, dtype=float) - self.origin
        return np.stack([d @ self.ex, d @ self.ey], axis=-1)

    def from_plane(self, xy: ArrayLike) -> Array:
        """Plane coordinates (..., 2) → world points (..., 3) at the site's height."""
        xy = np.asarray(xy, dtype=float)
        return self.origin + self.height * self.axis + xy[..., :1] * self.ex + xy[..., 1:2] * self.ey

    def tip(self, Q: ArrayLike) -> Array:
        """(..., 2) site in plane coordinates for configurations (..., nq)."""
        Q = np.asarray(Q, dtype=float)
        ang = self.psi + np.cumsum(self.sign * Q[..., self.qidx], axis=-1)
        return np.stack([(self.lengths * np.cos(ang)).sum(-1), (self.lengths * np.sin(ang)).sum(-1)], axis=-1)

    @property
    def phi_site(self) -> float:
        """In-plane angle of the site frame's z axis at q = 0 (rad, from ex towards ey); NaN
        when that axis is not in the plane (then orientation goals have no planar closed form)."""
        z = self.R0[:, 2]
        if abs(float(z @ self.axis)) >= 1e-9:
            return math.nan
        return float(math.atan2(float(z @ self.ey), float(z @ self.ex)))

    @property
    def base(self) -> Array:
        """(2,) (x, z) of joint 1 — for the x–z chains (``normal = +y``) of the analysis."""
        return self.origin[[0, 2]].copy()

    @property
    def y(self) -> float:
        """The constant y of the plane the site moves in (m) — for x–z chains (``normal = +y``)."""
        return float(self.origin[1] + self.height * self.axis[1])


def planar_geometry(
    model: Model, site: int, n: int | None = None, normal: tuple[float, float, float] | None = None
) -> PlanarGeometry | None:
    """The planar chain of ``site``, or None when its moving joints are not all revolute with
    parallel axes (or are not ``n`` of them). ``normal``: the axis the chain must turn about
    (±normal), which then is ``a``; by default ``a`` is the first joint's axis. Kept in the
    model's derived cache."""
    table = derived_table(model, "planar_geometry")
    key = (site, n, normal)
    if key not in table:
        table[key] = _build(model, site, n, normal)
    return table[key]


def _build(
    model: Model, site: int, n: int | None, normal: tuple[float, float, float] | None
) -> PlanarGeometry | None:
    ch = serial_chain(model, site)
    if ch is None or ch.n == 0 or not ch.all_revolute or (n is not None and ch.n != n):
        return None
    frames = [ch.C[0]]  # joint k's frame at q = 0: C_0 · C_1 ⋯ C_{k−1}; the site after C_n
    for k in range(1, ch.n + 1):
        frames.append(frames[-1] @ ch.C[k])
    F = np.array(frames)
    z, o, p = F[:-1, :3, 2], F[:-1, :3, 3], F[-1, :3, 3]
    a = z[0] / np.linalg.norm(z[0]) if normal is None else np.asarray(normal, dtype=float)
    dots = z @ a
    if np.any(np.abs(np.abs(dots) - 1.0) > 1e-9):
        return None
    ref = np.array([0.0, 0.0, 1.0]) if abs(a[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    ex = ref - (ref @ a) * a
    ex /= np.linalg.norm(ex)
    ey = np.cross(a, ex)
    d = np.diff(np.vstack([o, p[None]]), axis=0)
    d2 = np.stack([d @ ex, d @ ey], axis=-1)
    return PlanarGeometry(
        origin=o[0].copy(),
        axis=a,
        ex=ex,
        ey=ey,
        lengths=np.hypot(d2[:, 0], d2[:, 1]),
        psi=np.arctan2(d2[:, 1], d2[:, 0]),
        sign=np.sign(dots),
        height=float((p - o[0]) @ a),
        qidx=np.array(ch.qidx),
        R0=F[-1, :3, :3].copy(),
    )
