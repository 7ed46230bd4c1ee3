"""Sampled 3D reachability maps: :class:`ReachVoxels` (voxel counts, the point cloud, dexterity).

:func:`reachability_voxels` bins the sampled site positions (:mod:`~ikcore.analysis.reach_sampling`)
into voxels; a voxel is *reachable* when a sample fell in it, and its *dexterity* is the fraction of
approach-direction bins (a cube map of the site's z axis) hit there. An inner approximation at the
given resolution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..model import Model
from ._common import (
    as_point,
    resolve_site,
)
from .reach_map2d import ReachMap2D
from .reach_sampling import (
    CUBE_BINS_PER_FACE,
    _bin2d,
    _cube_bin,
    _distinct_per_cell,
    _plane_axes,
    sample_site_points,
)

__all__ = ["ReachVoxels", "reachability_voxels"]

Array = NDArray[np.float64]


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
